"""Self-gravitating collapses (Sec. 5b, 5c) through the whole Simulation, against references."""

import numpy as np
import pytest

from warpsph.analysis.spherical_collapse import measure_pressureless
from warpsph.config import resolve
from warpsph.run_folder import read_log
from warpsph.simulation import Simulation

from conftest import device, scene


def small_collapse(tmp_path, name, n, h, **changes):
    config = scene(name, **{"initial.n_particles": n, "smoothing_length.h": h, **changes})
    Simulation(config, device=device(), out=tmp_path).run(figure=False)
    return config


def test_small_pressureless_collapse_follows_free_fall(tmp_path):
    """N = 500 to 0.7 t_ff (t_ff = 1.0026e12 s), errors by quarter of the mass (inner to outer).

    What limits the agreement: the softening and the lattice weaken gravity by 2-5% (measured on
    the initial particles against G M(r)/r^2), so shells lag the exact fall by a few percent in
    radius (5% allowed, inner three quarters); the inner quarter, within ~h of the centre, feels
    the softening most in its velocity (10% allowed outside it); and in the outer half the
    spacing exceeds the single h, where a particle's density is mostly its own kernel's
    (density checked, against the exact profile smoothed with h, in the inner half: 10%)."""
    config = small_collapse(tmp_path, "pressureless_collapse_paper", 500, 1.1e14,
                            **{"run.end_time": 7.0e11, "run.output_interval": 3.5e11})
    errors = measure_pressureless(tmp_path, config)["errors"]
    assert max(errors["radius"][:3]) < 0.05, errors
    assert max(errors["velocity"][1:3]) < 0.10, errors
    assert max(errors["smoothed_density"][:2]) < 0.10, errors


def test_small_pressureless_collapse_with_h_per_particle(tmp_path):
    """The default scene's numerics (h per particle, kernel-softened gravity), N = 500 to 0.7 t_ff:
    radii within 2% of free fall in every quarter of the mass (measured 1.3%, 0.6%, 0.7%, 0.8%),
    where the single h of the paper's rule lags by up to 5%; densities within 12% of the exact
    profile smoothed with each particle's h (measured 9.2%, 5.3%, 2.4%, 6.3%; the outer quarter
    too, where a single h leaves each particle at its own kernel's density)."""
    config = small_collapse(tmp_path, "pressureless_collapse", 500, 1.1e14,
                            **{"run.end_time": 7.0e11, "run.output_interval": 3.5e11})
    errors = measure_pressureless(tmp_path, config)["errors"]
    assert max(errors["radius"]) < 0.02, errors
    assert max(errors["smoothed_density"]) < 0.12, errors


def energy_drift(tmp_path, courant, name="isothermal_collapse_paper"):
    changes = {"run.courant": courant}
    if name == "isothermal_collapse_paper":
        changes.update({"smoothing_length.grad_h_terms": True, "sph.pressure_force": "symmetric"})
    small_collapse(tmp_path, name, 400, 1.2e14, **changes)
    log = read_log(tmp_path)
    return np.max(np.abs(log["energy"] - log["energy"][0])) / np.max(np.abs(log["gravitational"]))


def test_isothermal_collapse_conserves_energy_and_drift_falls_with_the_step(tmp_path):
    """N = 400 to 1.5 t_ff, global h (4.1) with its grad-h terms (2.26): better than 1% (the
    paper's claim for N >= 400), and smaller with a smaller step (the leapfrog's error; the kernel
    is continuous at its cut, so no floor). Without the terms, as in the paper's equations, the
    drift is ~11% here: the h-dependence of the internal energy is not small at this N."""
    coarse = energy_drift(tmp_path / "coarse", 0.4)
    fine = energy_drift(tmp_path / "fine", 0.1)
    assert coarse < 0.01 and fine < 0.01
    assert fine < 0.6 * coarse, (coarse, fine)


def test_default_isothermal_collapse_keeps_energy(tmp_path):
    """The default scene's numerics (h per particle with Omega, kernel-softened gravity with zeta),
    N = 400 to 1.5 t_ff: energy kept to 1e-3 of |W|max (measured 9.6e-5 at lambda = 0.2,
    6.8e-6 at 0.05), where the paper's single h without its grad-h terms loses 11%."""
    coarse = energy_drift(tmp_path / "coarse", 0.2, "isothermal_collapse")
    fine = energy_drift(tmp_path / "fine", 0.05, "isothermal_collapse")
    assert coarse < 1e-3
    assert fine < 0.25 * coarse, (coarse, fine)


@pytest.mark.parametrize("rule,softening", [("global", "single"), ("per_particle", "per_particle"),
                                            ("adaptive", "kernel")])
def test_momentum_and_angular_momentum_with_gravity(rule, softening):
    sim = Simulation(resolve({
        "run": {"end_time": 1.0, "device": device()},
        "sph": {"dimension": 3},
        "smoothing_length": {"rule": rule, "h": 0.3},
        "gravity": {"enabled": True, "softening": softening},
        "eos": {"type": "isothermal", "sound_speed": 0.3},
        "initial": {"builder": "random_blob", "n_particles": 200, "seed": 2, "velocity_dispersion": 0.3},
    }))
    first = None
    for _ in range(15):
        sim.step.evaluate_forces()
        d = sim.step.diagnostics.measure(sim.step.integrator.clock)
        now = np.array([d[k] for k in ("momentum_x", "momentum_y", "momentum_z",
                                       "angular_x", "angular_y", "angular_z")])
        first = now if first is None else first
        sim.step.advance(np.inf)
    # Scales: sum m |v| ~ 0.5 and sum m |r x v| ~ 0.3; rounding of ~1e4 pair terms in float64.
    assert np.max(np.abs(now - first)) < 1e-13


def test_relaxed_placement_settles_on_the_smoothed_profile():
    """placement = "relaxed": (3.6) with n = 1 settles where grad ln(rho_sN / D_s) = 0, i.e. on
    rho_sN = C D_s: the shape of the profile smoothed with h, to a constant set by how the few
    outermost particles meet D_s's tail. In the inner half of the mass rho_sN/D_s must be flat to
    1% (the stretched lattice alone scatters by 6% at this N) and C within 10% of one (measured:
    1.06 at N = 400, 1.05 at N = 2000)."""
    from warpsph.reference.shells import smoothed_profile
    from warpsph.scenes.spherical_cloud import cloud

    config = scene("pressureless_collapse_paper", **{"initial.n_particles": 400, "initial.placement": "relaxed",
                                               "smoothing_length.h": 1.2e14})
    sim = Simulation(config, device=device())
    sim.step.evaluate_forces()
    initial = sim.code["initial"]
    profile = cloud(initial)
    x = sim.particles.position.numpy()
    d_s, _ = smoothed_profile(profile.enclosed_mass, profile.R, sim.code["smoothing_length"]["h"])(x)
    inner = profile.enclosed_mass(np.linalg.norm(x, axis=1)) < 0.5 * profile.mass
    ratio = sim.particles.density.numpy()[inner] / d_s[inner]
    assert np.std(ratio) < 0.01 * np.mean(ratio)
    assert abs(np.mean(ratio) - 1) < 0.1


def test_matched_placement_starts_on_the_profile():
    """placement = "matched": the lattice stretched to a corrected profile, so that the run's first
    density (h = eta (m/rho)^(1/3), solved with rho) follows the Sec. 5c cloud inside 0.8 R. On the
    plain stretched lattice the kernel's smoothing of the profile's curvature leaves the gas there
    thin, at N = 500 a signed median of rho/profile - 1 of -4.7%; five passes of the correction
    bring it to -1.9% (measured; each pass closes part of the gap, the interior's level limited
    by the mass the outer fifth gives up). Asserted: at most 2.5%, and under half the lattice's."""
    from warpsph.scenes.spherical_cloud import cloud

    medians = {}
    for placement in ("lattice", "matched"):
        config = scene("isothermal_collapse", **{"initial.n_particles": 500, "initial.placement": placement,
                                                 "initial.match_passes": 5})
        sim = Simulation(config, device=device())
        sim.step.evaluate_forces()
        profile = cloud(sim.code["initial"])
        r = np.linalg.norm(sim.particles.position.numpy(), axis=1)
        inside = r < 0.8 * profile.R
        medians[placement] = float(np.median(sim.particles.density.numpy()[inside] / profile.rho0(r[inside]) - 1))
    assert medians["lattice"] < -0.04, medians
    assert abs(medians["matched"]) < min(0.025, 0.5 * abs(medians["lattice"])), medians


def test_matched_placement_needs_the_adaptive_rule():
    """The matched placement estimates the density as the rule 'adaptive' does: another rule is a
    ConfigError that names what is allowed."""
    from warpsph.config import ConfigError

    config = scene("isothermal_collapse_paper", **{"initial.n_particles": 100, "initial.placement": "matched"})
    with pytest.raises(ConfigError, match="placement = 'matched'.*allowed"):
        Simulation(config, device=device())
