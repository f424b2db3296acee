"""The adiabatic gas (physics/hydro.py): Sod's shock tube against the exact Riemann solution of an
ideal gas (reference/ideal_riemann.py), with energy and momentum conserved by the pair sums."""

import numpy as np
import pytest
import tomli_w

from warpsph.analysis.shock_tube import measure
from warpsph.config import ConfigError, load_scene, tomllib  # tomllib, or tomli before Python 3.11
from warpsph.io import load_snapshot
from warpsph.run_folder import RunFolder, read_log
from warpsph.simulation import Simulation

from conftest import SCENES, device, scene


def tube(tmp_path, n_left, **changes):
    out = tmp_path / f"n{n_left}"
    Simulation(scene("shock_tube_1d", **{"initial.n_left": n_left, **changes}), device=device(), out=out).run(
        figure=False)
    return measure(out), out


@pytest.fixture(scope="module")
def resolutions(tmp_path_factory):
    base = tmp_path_factory.mktemp("sod")
    return {n: tube(base, n)[0] for n in (160, 320, 640)}


def test_sod_density_converges_to_the_exact_solution(resolutions):
    """L1(rho) over |x| < 1/2 at t = 0.2 falls with resolution as a shock-capturing scheme's does,
    about as N^-0.8 (measured: 1.30e-2, 7.39e-3, 4.24e-3 at 90, 180, 360 particles in the unit
    tube: x1.75, x1.74 a doubling; a first-order scheme's shocks give x2 at best, x1.4 is asked),
    and at 360 particles it is within 1.4 times PySPH's Sod figure at twice that resolution
    (720 particles: 3.5e-3 at t = 0.15, whose fan and shock have moved less)."""
    l1 = [resolutions[n]["errors"]["rho"] for n in (160, 320, 640)]
    assert l1[0] / l1[1] > 1.4 and l1[1] / l1[2] > 1.4, l1
    assert l1[2] < 1.4 * 3.5e-3, l1


def test_sod_conserves_energy_and_momentum(resolutions):
    """The energy equation's pair sum heats exactly what the viscosity slows: E = sum m (v^2/2 + u)
    changes only by the time integration's error, which falls with the step (measured 1.1e-5,
    5.4e-6, 2.7e-6: x2 a halving of h and dt, the predictor of v and u being first order in the
    dissipative terms); the pair forces are antisymmetric, so momentum stays at rounding."""
    drift = [resolutions[n]["energy_drift"] for n in (160, 320, 640)]
    assert drift[1] < 1e-5 and drift[0] / drift[1] > 1.6 and drift[1] / drift[2] > 1.6, drift
    assert max(resolutions[n]["momentum"] for n in resolutions) < 1e-13


def test_individual_time_steps_follow_the_global_step(resolutions, tmp_path):
    """Individual time steps (block_steps.py) in the 1D tube, 180 particles: the same flow as the
    global step, L1(rho) against the exact solution within 2% of the global step's (measured 0.02%
    apart: 1.2968e-2 against 1.2971e-2), energy kept to 2e-4 (measured 6.3e-5 against the global
    step's 1.1e-5: a pair's two particles are kicked at different times) and momentum to 1e-13
    (measured 1.3e-16: the tube's steps hardly differ; a block of output_interval/16)."""
    individual, _ = tube(tmp_path, 160, **{"run.time_steps": "individual", "run.block_step": 0.05 / 16})
    assert abs(individual["errors"]["rho"] / resolutions[160]["errors"]["rho"] - 1.0) < 0.02, individual["errors"]
    assert individual["energy_drift"] < 2e-4 and individual["momentum"] < 1e-13, individual


def test_switch_concentrates_viscosity_at_the_shock(tmp_path):
    """Morris & Monaghan's switch: alpha stays at alpha_min = 0.1 where the gas is not compressed and
    rises toward alpha_max = 1 in the shock (measured at 360 particles a unit tube: 0.48 at the
    shock, at most 0.103 in the unshocked gas between it and the mirror interface's shock)."""
    m, out = tube(tmp_path, 320, **{"viscosity.switch": "morris_monaghan", "viscosity.alpha": 0.1})
    last = load_snapshot(RunFolder(out).snapshot_paths()[-1])
    p = last.particles
    x, alpha = p["position"][:, 0], p["alpha"]
    shock = 0.35  # the exact shock at t = 0.2 (Sod: speed 1.7522)
    near = np.abs(x - shock) < 0.03
    quiet = (x > 0.42) & (x < 0.58)  # between the shock and the mirror interface's, never shocked
    assert alpha[near].max() > 0.4 and np.all(alpha[quiet] < 0.11), (alpha[near].max(), alpha[quiet].max())
    assert m["errors"]["rho"] < 1.2 * 7.39e-3  # within 20% of alpha = 1's L1 at this resolution


@pytest.mark.parametrize("scene_name, changes, message", [
    ("isothermal_shock", {"viscosity": {"type": "signal_velocity"}}, r"\[viscosity\] type = 'signal_velocity' acts"),
    ("shock_tube_1d", {"smoothing_length": {"rule": "global"}}, r"allowed: \[smoothing_length\] rule = 'adaptive'"),
    ("shock_tube_1d", {"sph": {"lax_alpha": 0.5}}, r"Lax damping"),
    ("shock_tube_1d", {"eos": {"type": "isothermal"}}, r"\[viscosity\] type"),
    ("isothermal_shock", {"run": {"time_steps": "individual"}},
     r"time_steps = 'individual' needs \[eos\] type = 'adiabatic' and \[smoothing_length\] rule = 'adaptive'"),
    ("shock_tube_1d", {"run": {"time_steps": "individual", "graph": "on"}}, r"needs \[run\] graph = 'auto' or 'off'"),
])
def test_bad_combinations_are_one_line_errors(tmp_path, scene_name, changes, message):
    data = tomllib.loads((SCENES / f"{scene_name}.toml").read_text())
    for section, values in changes.items():
        data.setdefault(section, {}).update(values)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(ConfigError, match=message) as error:
        load_scene(path)
    assert "\n" not in str(error.value)


def test_3d_tube_matches_the_1d_one(tmp_path):
    """The 3D tube (cubic lattices of 1/32 and 1/16 in a periodic box 6/16 wide, cubic spline, ~58
    neighbours) is the 1D tube's flow: its L1(rho) at t = 0.2 is no worse than the 1D tube's at the
    same spacing along x (measured 0.026 against 0.037: the 3D kernel averages over more
    neighbours), energy is kept to the step's order (measured 2.3e-5) and momentum to rounding."""
    changes = {"initial.n_left": 32, "initial.cross_section": 6, "sph.kernel": "cubic_spline",
               "smoothing_length.eta": 1.2, "domain.size": [2.0, 0.375, 0.375]}
    out = tmp_path / "tube3d"
    Simulation(scene("shock_tube_cubic", **changes), device=device(), out=out).run(figure=False)
    three = measure(out)
    one, _ = tube(tmp_path, 32)
    assert three["n_particles"] == 32 * 12 ** 2 + 16 * 6 ** 2
    assert three["errors"]["rho"] < one["errors"]["rho"], (three["errors"], one["errors"])
    assert three["energy_drift"] < 1e-4 and three["momentum"] < 1e-13


def test_the_1d_star_state_converges_to_the_exact_one(resolutions):
    """The star state left of the contact (analysis/shock_tube.star_bias: the mean density and
    pressure over the middle half of the region between the fan's tail and the contact) comes
    closer to the exact rho*_L and P* with resolution: measured rho -1.64%, -0.46%, -0.045% and P
    -2.39%, -0.77%, -0.14% at n_left 160, 320, 640 (7, 13 and 27 particles in the window), where
    the 3D tube's stays biased (README). Asked: each doubling at least halves |bias|, and at 640 both within 0.3%."""
    rho = [abs(resolutions[n]["star_bias"]["rho"]) for n in (160, 320, 640)]
    p = [abs(resolutions[n]["star_bias"]["p"]) for n in (160, 320, 640)]
    assert rho[0] > 2 * rho[1] > 4 * rho[2] and p[0] > 2 * p[1] > 4 * p[2], (rho, p)
    assert rho[2] < 3e-3 and p[2] < 3e-3, (rho, p)


def stretched_lattice_force(monkeypatch, tmp_path, eta: float, stretch: int = 2,
                            lattice: str = "cubic") -> tuple[float, float]:
    """The 3D tube's sums on a lattice (the builder's `lattice`) stretched `stretch` times along x
    (as the rarefaction stretches it), density 1, u = 2.5 (1 + 0.01 sin(pi x)): the mean SPH density
    over the nominal one, and the x-acceleration at t = 0 projected on the exact -grad P/rho =
    -(gamma - 1) 2.5 0.01 pi cos(pi x)."""
    import warpsph.scenes.shock_tube as builder

    n, across = 32, 12
    dx = 1.0 / n
    spacing = dx * builder.VOLUME[lattice] ** (1 / 3)  # (m/rho)^(1/3) before the stretch

    def build(initial, config):
        x = builder.points(lattice, np.array([-1.0, 0.0, 0.0]), [2 * n // stretch, across, across], dx)
        x[:, 0] = -1.0 + (x[:, 0] + 1.0) * stretch
        m = np.full(len(x), spacing ** 3)
        u = 2.5 * (1.0 + 0.01 * np.sin(np.pi * x[:, 0]))
        return {"position": x, "velocity": np.zeros_like(x), "mass": m,
                "smoothing_length": np.full(len(x), eta * spacing * stretch ** (1 / 3)), "internal_energy": u}

    monkeypatch.setattr(builder, "build", build)
    pitch = builder.ROW_PITCH if lattice == "hexagonal" else np.ones(3)
    config = scene("shock_tube", **{"initial.n_left": n, "domain.size": [2.0, *(across * dx * pitch[1:])],
                                    "smoothing_length.eta": eta, "run.end_time": 1e-9, "run.output_interval": 1e-9})
    out = tmp_path / f"stretched_{lattice}_{eta}"
    Simulation(config, device=device(), out=out).run(figure=False)
    p = load_snapshot(RunFolder(out).snapshot_paths()[0]).particles
    exact = -0.4 * 2.5 * 0.01 * np.pi * np.cos(np.pi * p["position"][:, 0])
    a = p["acceleration"][:, 0]
    return float(p["density"].mean() * stretch), float(np.sum(a * exact) / np.sum(exact * exact))


def test_sums_on_a_stretched_lattice_need_enough_neighbours(monkeypatch, tmp_path):
    """Why the 3D tube takes h = 1.2 (m/rho)^(1/3) with the quintic spline: on a lattice stretched 2x
    along x alone (the rarefaction's, at rho/rho_left = 1/2) the sums sample the kernel at 1.6 h
    along x with h = 1.0 (m/rho)^(1/3): measured density 1.031 of the nominal and a pressure force
    0.77 of -grad P/rho, resolution-independent errors that put the 3D tube's star state off (L1(rho)
    2.3e-2 and 2.2e-2 at 18 432 and 82 944 particles); with 1.2: 1.0025 and 0.965. Asked: the 1.2
    force within 5%, the 1.0 force more than 15% weak."""
    density, force = stretched_lattice_force(monkeypatch, tmp_path, 1.2)
    assert abs(density - 1.0) < 0.005 and abs(force - 1.0) < 0.05, (density, force)
    density, force = stretched_lattice_force(monkeypatch, tmp_path, 1.0)
    assert density > 1.02 and force < 0.85, (density, force)


def test_a_stretched_close_packed_lattice_keeps_its_sums(monkeypatch, tmp_path):
    """The same stretch on the close-packed lattice (`lattice = "close_packed"`: twelve nearest
    neighbours at dx/sqrt(2), no column of particles along x): measured density 1.0009 and force
    0.986 of -grad P/rho at h = 1.0 (m/rho)^(1/3), where the cubic lattice gives 1.031 and 0.77, and
    1.0000004 and 0.997 at 1.2. Asked: at 1.0, density within 0.3% and force within 3%."""
    density, force = stretched_lattice_force(monkeypatch, tmp_path, 1.0, lattice="close_packed")
    assert abs(density - 1.0) < 0.003 and abs(force - 1.0) < 0.03, (density, force)


def test_the_close_packed_tube_holds_four_particles_a_cell_of_its_states_density():
    """Four particles a cubic cell, of equal mass; each state's mass over its volume is its density."""
    import warpsph.scenes.shock_tube as builder

    config = scene("shock_tube", **{"initial.n_left": 16, "initial.cross_section": 5, "initial.lattice": "close_packed",
                                    "domain.size": [2.0, 0.625, 0.625]})
    p = builder.build(config["initial"], config)
    x, m = p["position"], p["mass"]
    assert len(x) == 4 * (16 * 10 ** 2 + 8 * 5 ** 2) and np.all(m == m[0])
    area = 0.625 ** 2
    assert abs(m[x[:, 0] < 0].sum() / area - 1.0) < 1e-12 and abs(m[x[:, 0] > 0].sum() / area - 0.125) < 1e-12
    assert np.all((x >= [-1.0, 0.0, 0.0]) & (x < [1.0, 0.625, 0.625]))


def test_a_close_packed_1d_tube_is_one_line():
    with pytest.raises(ConfigError, match="lattice = 'close_packed' is a 3D lattice; allowed in 1D: 'cubic'"):
        Simulation(scene("shock_tube_1d", **{"initial.lattice": "close_packed"}), device=device())


def test_the_1d_star_state_right_of_the_contact_and_the_l1_by_region(resolutions):
    """Right of the contact (analysis/shock_tube.star_states' "right": the middle half between the
    contact and the shock, against rho*_R and P*) the 1D star state comes closer too: measured rho
    +-4.1%, 1.2%, 0.14% and P 3.5%, 0.29%, 0.047% off at n_left 160, 320, 640; asked, as on the
    left, each doubling at least halves |bias|, within 0.3% at 640. And the L1 by region adds up
    to the L1 itself (the regions tile |x| < 1/2; measured equal to the last digit or two)."""
    rho = [abs(resolutions[n]["star_right"]["rho"]) for n in (160, 320, 640)]
    p = [abs(resolutions[n]["star_right"]["p"]) for n in (160, 320, 640)]
    assert rho[0] > 2 * rho[1] > 4 * rho[2] and p[0] > 2 * p[1] > 4 * p[2], (rho, p)
    assert rho[2] < 3e-3 and p[2] < 3e-3, (rho, p)
    for n in (160, 320, 640):
        shares = sum(share for _name, share, _mean, _count in resolutions[n]["regions"])
        assert abs(shares - resolutions[n]["errors"]["rho"]) <= 1e-12 * resolutions[n]["errors"]["rho"]


def test_the_tube_has_no_length_but_the_spacing(tmp_path):
    """Sod's problem has no length scale, and the tube's only one is the lattice spacing: the run
    at spacing dx to time t is the run at dx/2 to t/2 with x doubled (the same number of steps,
    each dt halved). Measured, 1D, n_left 160 to t = 0.1 against 320 to t = 0.05, the particles
    in |x| < 1/2 of the first (beyond it the wrap's waves differ): dt the same to 1.4e-12, positions
    to 1.7e-6 (3e-4 of a spacing), density to 5.8e-5, pressure to 8.1e-5 (the h solve stops at a
    tolerance, not at the root); asked: 1e-3. This is why the 3D tube's star-state error, measured
    at one t, moves with resolution as it moves in time (docs/physics.md, "Stretched lattices")."""
    snaps, logs = [], []
    for n_left, end in ((160, 0.1), (320, 0.05)):
        _, out = tube(tmp_path, n_left, **{"run.end_time": end, "run.output_interval": end})
        snaps.append(load_snapshot(RunFolder(out).snapshot_paths()[-1]))
        logs.append(read_log(out))
    assert len(logs[0]["dt"]) == len(logs[1]["dt"])
    np.testing.assert_allclose(logs[0]["dt"], 2.0 * logs[1]["dt"], rtol=1e-10, atol=0.0)  # measured 1.4e-12
    coarse, fine = (s.particles for s in snaps)
    x_coarse, x_fine = coarse["position"][:, 0], 2.0 * fine["position"][:, 0]
    inner = [np.abs(x) < 0.5 for x in (x_coarse, x_fine)]
    order = [np.argsort(x[m]) for x, m in zip((x_coarse, x_fine), inner)]
    pick = lambda q, k: (coarse, fine)[k][q][inner[k]][order[k]]  # noqa: E731
    assert inner[0].sum() == inner[1].sum() > 80
    assert np.max(np.abs(np.sort(x_coarse[inner[0]]) - np.sort(x_fine[inner[1]]))) < 1e-3 / 160
    for q in ("density", "pressure"):
        assert np.max(np.abs(pick(q, 0) / pick(q, 1) - 1.0)) < 1e-3, q


def test_a_stretched_hexagonal_lattice_keeps_its_sums_best(monkeypatch, tmp_path):
    """The same stretch on the hexagonal close-packed lattice with its rows along x (`lattice =
    "hexagonal"`, Phantom's start): measured density 1.00007 and pressure force 0.9964 of -grad P/rho
    at h = 1.0 (m/rho)^(1/3), where the face-centred lattice gives 1.0009 and 0.986 and the cubic one
    (at 1.2) 1.0025 and 0.965. Asked: density within 0.03%, force within 1%."""
    density, force = stretched_lattice_force(monkeypatch, tmp_path, 1.0, lattice="hexagonal")
    assert abs(density - 1.0) < 3e-4 and abs(force - 1.0) < 0.01, (density, force)


def test_the_hexagonal_tube_has_twelve_neighbours_at_its_spacing_and_its_states_density():
    """The hexagonal lattice: each state's mass over its volume is its density; every particle has
    its twelve nearest neighbours at the state's spacing (1/16 on the left, 1/8 on the right, across
    the periodic box), the next ones farther; an odd cross_section is refused in one line."""
    import warpsph.scenes.shock_tube as builder

    initial = {"n_left": 16, "cross_section": 4, "lattice": "hexagonal", "rho_left": 1.0, "rho_right": 0.125}
    size = builder.box_size(initial)
    config = scene("shock_tube", **{f"initial.{k}": v for k, v in initial.items()} | {"domain.size": [2.0, *size]})
    p = builder.build(config["initial"], config)
    x, m = p["position"], p["mass"]
    assert len(x) == 16 * 8 ** 2 + 8 * 4 ** 2 and np.all(m == m[0])
    area = size[0] * size[1]
    assert abs(m[x[:, 0] < 0].sum() / area - 1.0) < 1e-12 and abs(m[x[:, 0] > 0].sum() / area - 0.125) < 1e-12
    box = np.array([2.0, *size])
    for side, spacing in ((x[:, 0] < 0, 1 / 16), (x[:, 0] > 0, 1 / 8)):
        own = x[side]
        inner = own[np.abs(own[:, 0] + (0.5 if spacing < 0.1 else -0.5)) < 0.2]  # away from the interfaces
        d = inner[:, None, :] - own[None, :, :]
        d -= box * np.round(d / box)
        r = np.sort(np.linalg.norm(d, axis=2), axis=1)[:, 1:14] / spacing
        assert np.allclose(r[:, :12], 1.0, atol=1e-9) and np.all(r[:, 12] > 1.4)
    with pytest.raises(ConfigError, match="cross_section = 5: the hexagonal lattice's rows and layers alternate; "
                                          "allowed: an even number"):
        Simulation(scene("shock_tube", **{"initial.lattice": "hexagonal", "initial.cross_section": 5}), device=device())


def test_a_wrong_box_is_refused_with_the_size_that_fits():
    """A hexagonal tube in a box of the wrong size: one line naming the size it needs, digits enough
    that the size pasted back into the scene builds."""
    import re

    import warpsph.scenes.shock_tube as builder

    changes = {"initial.n_left": 16, "initial.cross_section": 4, "domain.size": [2.0, 0.2, 0.2]}
    with pytest.raises(ConfigError) as refused:
        builder.build(scene("shock_tube", **changes)["initial"], scene("shock_tube", **changes))
    size = [float(v) for v in re.search(r"size = \[([^\]]*)\]", str(refused.value)).group(1).split(",")]
    fixed = scene("shock_tube", **{**changes, "domain.size": size})
    assert len(builder.build(fixed["initial"], fixed)["position"]) == 16 * 8 ** 2 + 8 * 4 ** 2
