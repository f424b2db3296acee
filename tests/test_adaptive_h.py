"""The h rule 'adaptive' (h = eta (m/rho)^(1/d) with rho) and the kernel softening of gravity:
the solve against brute-force sums, the softened potential against the kernel's own, and energy
conserved to the leapfrog's second order with the grad-h (Omega) and gravity's h (zeta) terms."""

import math

import numpy as np
import pytest

from warpsph.config import resolve
from warpsph.kernels import evaluate, kernel_spec
from warpsph.io import load_snapshot
from warpsph.simulation import Simulation

from conftest import device, on_cuda, scene, tolerance

ETA = 1.2


def cloud(gravity=False, end_time=1.0, courant=0.25, n=200, eos="polytropic"):
    """A 3D random cloud: polytropic gas expanding into vacuum, or isothermal and self-gravitating."""
    return resolve({
        "scene": {"name": "cloud"},
        "run": {"end_time": end_time, "output_interval": end_time, "device": device(), "courant": courant},
        "sph": {"dimension": 3, "kernel": "gaussian", "pressure_force": "symmetric"},
        "smoothing_length": {"rule": "adaptive", "h": 0.3, "eta": ETA},
        "gravity": {"enabled": gravity, "softening": "kernel"},
        "eos": {"type": eos, "sound_speed": 0.3, "K": 1.0, "gamma": 5.0 / 3.0},
        "initial": {"builder": "random_blob", "n_particles": n, "radius": 1.0, "seed": 3,
                    "velocity_dispersion": 0.1},
    })


def brute_force_density(x, m, h, spec):
    """rho_i = sum_j m_j W(|x_i - x_j|, h_i), every pair, W from kernels.evaluate."""
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    return np.array([np.sum(m * evaluate(spec, r[i], h[i], device=device())[0]) for i in range(len(m))])


def test_solve_ties_h_to_density_and_omega_to_its_derivative():
    sim = Simulation(cloud())
    sim.step.evaluate_forces()
    p = sim.particles
    x, m, h, rho = (a.numpy() for a in (p.position, p.mass, p.smoothing_length, p.density))
    spec = sim.step.kernel
    # The solve's tolerance is 1e-12 on rho against m (eta/h)^3.
    np.testing.assert_allclose(h, ETA * (m / rho) ** (1.0 / 3.0), rtol=1e-12)
    np.testing.assert_allclose(rho, brute_force_density(x, m, h, spec), rtol=1e-12)
    # Omega = 1 + (h/(3 rho)) drho/dh, drho/dh by central differences of the brute-force sum.
    eps = 1e-5 * h
    drho = (brute_force_density(x, m, h + eps, spec) - brute_force_density(x, m, h - eps, spec)) / (2 * eps)
    np.testing.assert_allclose(p.omega.numpy(), 1.0 + h / (3.0 * rho) * drho, rtol=1e-7)
    assert sim.step.smoothing.adaptive.failures() == 0


def test_solve_converges_in_float32():
    """float32's sums round at ~1e-7 per term: the solve's float32 tolerance (2e-6) is still met,
    step after step (a particle that missed it would stop the run)."""
    config = cloud()
    config["run"]["precision"] = "float32"
    sim = Simulation(config)
    for _ in range(5):
        sim.step.evaluate_forces()
        assert sim.step.smoothing.adaptive.failures() == 0
        sim.step.advance(1.0)
    p = sim.particles
    m, h, rho = (a.numpy().astype(float) for a in (p.mass, p.smoothing_length, p.density))
    np.testing.assert_allclose(h, ETA * (m / rho) ** (1.0 / 3.0), rtol=tolerance("float32", 2e-6, fast_math=True))


def test_kernel_softening_is_the_potential_of_the_kernel():
    """A unit mass spread as the continuous Gaussian W(r, h): its potential -[M(<r)/r + 4 pi int_r
    rho r' dr'] by quadrature of kernels.evaluate, against the pair potential of physics/gravity.py
    (both h equal), and the force against its finite-difference gradient."""
    from warpsph.physics.gravity import compute_gravity
    from warpsph.state import Particles

    h = 0.7
    spec = kernel_spec("gaussian", 3)
    s = np.linspace(0.0, spec.q_max * h, 300_001)
    rho = evaluate(spec, s, h, device=device())[0]
    shell = 4.0 * np.pi * s ** 2 * rho
    mass_inside = np.concatenate([[0.0], np.cumsum(0.5 * (shell[1:] + shell[:-1]) * np.diff(s))])
    outer = 4.0 * np.pi * s * rho
    beyond = np.concatenate([[0.0], np.cumsum(0.5 * (outer[1:] + outer[:-1]) * np.diff(s))])
    beyond = beyond[-1] - beyond
    radii = np.array([1e-3, 0.3, 0.9, 1.5, 1.8, 1.95, 2.05, 2.5, 3.5])
    expected = -(np.interp(radii, s, mass_inside) / radii + np.interp(radii, s, beyond))
    expected[radii >= spec.q_max * h] = -1.0 / radii[radii >= spec.q_max * h]
    assert mass_inside[-1] == pytest.approx(1.0, abs=1e-9)
    for eps in (0.0, 1e-6):
        x = np.zeros((len(radii) + 1, 3))
        x[1:, 0] = radii + eps
        m = np.zeros(len(x))
        m[0] = 1.0
        p = Particles(x, None, m, np.full(len(x), h), device=device())
        acc = p.acceleration
        phi = p.pressure  # any scalar array of the right size
        compute_gravity(p, acc, 1.0, "kernel", accumulate=False, potential=phi, kernel=spec)
        if eps == 0.0:
            potential, force = phi.numpy()[1:], acc.numpy()[1:, 0]
        else:
            gradient = (phi.numpy()[1:] - potential) / eps
    np.testing.assert_allclose(potential, expected, rtol=2e-9)
    # Measured agreement of -dphi/dr (forward difference, eps = 1e-6) with the force: 5e-7.
    np.testing.assert_allclose(force, -gradient, rtol=3e-6, atol=3e-6 * np.abs(force).max())


def energy_error(config):
    sim = Simulation(config)
    end = config["run"]["end_time"]
    energies, scale = [], 0.0
    while True:
        sim.step.evaluate_forces()
        d = sim.step.diagnostics.measure(sim.step.integrator.clock)
        energies.append(d["energy"])
        scale = max(scale, abs(d["gravitational"]), abs(d["kinetic"]))
        if sim.time >= end:
            break
        sim.step.advance(end)
    return np.max(np.abs(np.array(energies) - energies[0])) / scale


@pytest.mark.parametrize("gravity", [False, True])
def test_energy_error_is_second_order_in_the_step(gravity):
    """With the Omega terms (and zeta with self-gravity) the force is the gradient of E = sum m
    (v^2/2 + U(rho)) + W: the leapfrog's error falls as dt^2, ~4x per halving (accepted 3 to 5.5).
    A force that was not the gradient would leave a drift that no step removes."""
    errors = [energy_error(cloud(gravity, end_time=0.5, courant=c, n=150,
                                 eos="isothermal" if gravity else "polytropic")) for c in (0.2, 0.1, 0.05)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert errors[0] < 1e-2
    for ratio in ratios:
        assert 3.0 < ratio < 5.5, (errors, ratios)


def test_relaxed_polytrope_stays_in_equilibrium():
    """The n = 1.5 star of Sec. 5d (N = 300), h per particle and kernel-softened gravity, settled by
    the damping of Appendix b to t = 60 (~8 dynamical times), then free to t = 100: its mean and
    rms radii stay within 0.2% (measured: 0.04%, 0.05%), its kinetic energy below 1e-3 of |W|
    (measured 6e-5), and its energy to 1e-6 of |W| (measured 7e-9)."""

    config = scene("polytrope_relax", **{"initial.n_particles": 300, "smoothing_length.rule": "adaptive",
                                         "gravity.softening": "kernel"})
    sim = Simulation(config, device=device())

    def radii():
        x, m = sim.particles.position.numpy(), sim.particles.mass.numpy()
        r = np.linalg.norm(x - (m[:, None] * x).sum(axis=0) / m.sum(), axis=1)
        return np.array([r.mean(), np.sqrt(np.mean(r * r))])

    def run_to(t):
        while sim.time < t:
            sim.step.advance(t)
            sim.step.evaluate_forces()
        return sim.step.diagnostics.measure(sim.step.integrator.clock)

    sim.step.evaluate_forces()
    settled = run_to(60.0)
    sim.step.integrator.damping = 0.0
    start, drift = radii(), []
    while sim.time < 100.0:
        free = run_to(min(sim.time + 5.0, 100.0))
        drift.append(np.abs(radii() / start - 1.0))
    assert np.max(drift) < 2e-3, np.max(drift, axis=0)
    assert free["kinetic"] < 1e-3 * abs(free["gravitational"])
    assert abs(free["energy"] - settled["energy"]) < 1e-6 * abs(free["gravitational"])


def test_solve_from_a_perturbed_h_finds_the_same_root_in_few_steps():
    """From the root's h scaled per particle by 0.9-1.1 the solve comes back to the same root (h to
    the tolerance's 1e-12 over d Omega ~ 3e-13; we ask 1e-12), and zeta with it (its b summed at the
    final h whatever the iterations; both measured equal bit for bit on the CPU; on CUDA, whose sums
    run in another order, zeta came within 1.15e-12, inside tolerance()'s 2e-12), in at most 3.5 Newton steps a particle on
    average: measured 2.95 with the step in logarithms (4.07 with Newton on f itself, the solve
    before it, which this bound refuses)."""
    sim = Simulation(cloud(gravity=True, n=300))
    sim.step.evaluate_forces()
    p, adaptive = sim.particles, sim.step.smoothing.adaptive
    h_root, zeta_root = p.smoothing_length.numpy(), p.zeta.numpy()
    scale = np.random.default_rng(7).uniform(0.9, 1.1, p.count)
    p.smoothing_length.assign(h_root * scale)
    before = adaptive.iterations()
    adaptive.solve()
    steps = (adaptive.iterations() - before) / p.count
    assert adaptive.failures() == 0
    np.testing.assert_allclose(p.smoothing_length.numpy(), h_root, rtol=1e-12)
    np.testing.assert_allclose(p.zeta.numpy(), zeta_root, rtol=tolerance("float64", 1e-12))
    assert steps <= 3.5, steps


LISTED_CASES = {
    # a grid of few cells, whose queries cover whole axes or not as h shrinks
    "dust": ("pressureless_collapse", {"initial.n_particles": 100, "smoothing_length.h": 1.8e14,
                                       "run.end_time": 4e11, "run.output_interval": 1e11}),
    # the adiabatic gas: div v and curl v (the switch's) and the search reach summed at the root too
    "evrard": ("evrard_collapse", {"initial.n_particles": 300, "run.end_time": 0.2, "run.output_interval": 0.05}),
}


@pytest.mark.parametrize("case", LISTED_CASES)
def test_the_listed_solve_is_the_grid_solve_bit_for_bit(monkeypatch, tmp_path, case):
    """The CPU's solve sums its Newton steps over its first sum's list (physics/adaptive_h.py). A
    dust collapse of 100 particles run to 0.4 t_ff, and an Evrard sphere of 300 to t = 0.2, with the
    listed solve and with the grid's (a GPU's), on the session's device: every snapshot the same bit
    for bit (a list summed in another order fails here, at the first snapshot's acceleration)."""
    from warpsph.physics import adaptive_h

    name, changes = LISTED_CASES[case]
    runs = {}
    for listed in (True, False):
        monkeypatch.setitem(adaptive_h.SOLVE_KERNELS, not on_cuda(), adaptive_h.SOLVE_KERNELS[listed])
        sim = Simulation(scene(name, **changes), out=tmp_path / str(listed))
        sim.run(progress=False, figure=False)
        runs[listed] = sim.out.snapshot_paths()
    assert len(runs[True]) == 5
    for a, b in zip(runs[True], runs[False]):
        one, other = load_snapshot(a), load_snapshot(b)
        for name, values in one.particles.items():
            assert np.array_equal(values, other.particles[name]), (a.name, name)


def test_a_lone_particle_is_a_one_line_error():
    """One particle has no h of the rule (its density is its own kernel's, m W(0, h), so rho h^3 does
    not depend on h): the solve doubles h each iteration, and the grid's query of that radius once
    overflowed its cell count and crashed the process (a fuzzed n_particles = 1). Now the query
    covers the table and the run ends with the solve's one-line error."""
    from warpsph.simulation import SimulationError

    sim = Simulation(scene("pressureless_collapse", **{"initial.n_particles": 1, "run.max_steps": 2}), device=device())
    with pytest.raises(SimulationError, match="the h solve did not converge for 1 particles") as error:
        sim.run(figure=False)
    assert "\n" not in str(error.value)
