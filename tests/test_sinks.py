"""Sink particles (warpsph/sinks.py): who joins which point mass, what a join keeps, and a dust
collapse whose sink takes in the mass the exact free fall brings inside its accretion radius."""

import numpy as np
import warp as wp
import pytest

from warpsph.analysis.spherical_collapse import reference_cloud
from warpsph.cli import main
from warpsph.config import ConfigError, resolve
from warpsph.io import load_snapshot
from warpsph.run_folder import RunFolder, read_log
from warpsph.simulation import Simulation
from warpsph.sinks import SinkRule, joined_rows, joined_spins, plan_joins
from warpsph.units import Units

from conftest import device, scene

RULE = SinkRule(radius=1.0, threshold=0.0, q_max=3.0)


def rows(position, velocity, mass, density, points):
    """numpy rows as a state carries them, the last `points` rows point masses."""
    n = len(mass)
    position = np.asarray(position, float).reshape(n, 3)
    velocity = np.asarray(velocity, float).reshape(n, 3)
    return {"position": position, "velocity": velocity, "velocity_half_step": velocity.copy(),
            "mass": np.asarray(mass, float), "density": np.asarray(density, float),
            "smoothing_length": np.full(n, 0.3), "fixed": np.zeros(n, np.int32),
            "id": np.arange(n, dtype=np.int32), "acceleration": np.zeros((n, 3)),
            "pressure": np.zeros(n), "sound_speed": np.zeros(n),
            "potential": -np.asarray(density, float)}, n - points  # the densest the deepest


def test_bound_gas_within_the_radius_joins_its_nearest_point_mass():
    """A point mass of mass 1 at the origin, another of mass 1 at x = 10 (G = 1, r_acc = 1): gas
    at r = 0.5 moving at 1 (v^2/2 = 0.5 < m/r = 2: bound) joins the first; at r = 0.5 moving at 3
    (4.5 > 2) does not; at r = 1.5 (outside) does not; at x = 9.2 (0.8 from the second) joins the
    second; a fixed particle at r = 0.1 never joins."""
    state, gas = rows([[0.5, 0, 0], [0, 0.5, 0], [1.5, 0, 0], [9.2, 0, 0], [0.1, 0, 0], [0, 0, 0], [10, 0, 0]],
                      [[0, 1, 0], [3, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
                      [0.01] * 5 + [1.0, 1.0], np.ones(7), points=2)
    state["fixed"][4] = 1
    assert plan_joins(state, gas, RULE).tolist() == [0, -1, -1, 1, -1, 0, 1]
    state["velocity"][0] = [0, 2.1, 0]  # 2.205 > 2: unbound, and nothing else joins
    state["position"][3] = [8.9, 0, 0]
    assert plan_joins(state, gas, RULE) is None


def test_a_sink_forms_at_the_densest_particle_above_the_threshold():
    """Threshold 5: the densest (6) forms a sink with the gas within r_acc of it (0.9 away: in;
    1.1 away: out), where it is the potential's minimum among them; a particle above the threshold
    but within r_acc of a point mass forms none."""
    rule = SinkRule(radius=1.0, threshold=5.0, q_max=3.0)
    state, gas = rows([[0, 0, 0], [0.9, 0, 0], [0, 1.1, 0], [5, 5, 5]], np.zeros(12), [0.1] * 4, [6, 1, 1, 2], 0)
    assert plan_joins(state, gas, rule).tolist() == [0, 0, -1, -1]
    assert plan_joins(state, gas, SinkRule(1.0, 7.0, 3.0)) is None  # below the threshold
    state["potential"][1] = -7.0  # the densest is not the potential's minimum within r_acc: none forms
    assert plan_joins(state, gas, rule) is None
    state, gas = rows([[0, 0, 0], [0.9, 0, 0], [0.5, 0, 0]], [[10, 0, 0]] * 2 + [[0, 0, 0]], [0.1, 0.1, 1.0],
                      [6, 1, 0], 1)  # both gas particles unbound to the point mass (50 > 1/0.5)
    assert plan_joins(state, gas, rule) is None
    state["velocity"][:] = 0  # now both would join: a run keeps its gas, so neither does
    assert plan_joins(state, gas, rule) is None


def test_bound_point_masses_within_the_radius_merge():
    """Point masses of mass 1 (G = 1, r_acc = 1) at x = 0, 0.5, 0.9 and 5 moving at 0, 1, 2.5 and 0,
    gas far away: 0 and 0.5 are bound (v^2/2 = 0.5 < 2/0.5), 0.5 and 0.9 too (1.125 < 2/0.4), 0 and
    0.9 not (3.125 > 2/0.9), yet the chain makes the three one; the one at 5 stays. With 0.5 and 0.9
    both at 3 only they merge (0 and 0.5: 4.5 > 4). With 0.9 moved to 1.6, beyond r_acc of 0.5,
    nothing joins. The merged point mass keeps its first member's id."""
    state, gas = rows([[20, 0, 0], [0, 0, 0], [0.5, 0, 0], [0.9, 0, 0], [5, 0, 0]],
                      [[0, 0, 0], [0, 0, 0], [1, 0, 0], [2.5, 0, 0], [0, 0, 0]], [0.01] + [1.0] * 4, np.ones(5), 4)
    assert plan_joins(state, gas, RULE).tolist() == [-1, 0, 0, 0, 1]
    state["velocity"][2] = [3, 0, 0]
    state["velocity"][3] = [3, 0, 0]  # 0.5 and 0.9 at rest to each other: they merge, 0 stays
    assert plan_joins(state, gas, RULE).tolist() == [-1, 0, 1, 1, 2]
    state["position"][3] = [1.6, 0, 0]
    assert plan_joins(state, gas, RULE) is None
    out, points = joined_rows(state, np.array([-1, 0, 0, 0, 1]), gas, RULE)
    assert points == 2 and out["id"].tolist() == [0, 1, 4] and out["mass"].tolist() == [0.01, 3.0, 1.0]


def test_a_join_keeps_mass_momentum_and_centre_of_mass():
    """Two gas particles join an existing point mass, three others form a new sink: the totals of
    mass, momentum (half-step velocities) and m x are those before, to rounding; the point masses
    come last, the existing one first, the new one with an id above every other and h = r_acc/q_max."""
    rng = np.random.default_rng(3)
    n = 8
    state, gas = rows(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.uniform(0.5, 2, n), rng.uniform(1, 2, n), 1)
    target = np.array([0, -1, 1, 1, -1, 0, 1, 0])  # row 7 is the point mass 0
    out, points = joined_rows(state, target, gas, RULE)
    assert points == 2 and len(out["mass"]) == 2 + 2
    for name in ("mass",):
        assert np.isclose(out[name].sum(), state[name].sum(), rtol=1e-15)
    for moment in ("position", "velocity_half_step"):
        before = np.sum(state["mass"][:, None] * state[moment], axis=0)
        after = np.sum(out["mass"][:, None] * out[moment], axis=0)
        assert np.allclose(after, before, rtol=0, atol=1e-14 * np.abs(before).max()), moment
    assert out["id"].tolist() == [1, 4, 7, 8]
    assert out["smoothing_length"][2:].tolist() == [0.3, 1.0 / 3.0]
    assert np.array_equal(out["position"][:2], state["position"][[1, 4]])


def test_sinks_need_gravity_and_global_steps():
    config = scene("pressureless_collapse")
    data = {name: dict(table) for name, table in config.items()}
    data["gravity"]["enabled"] = False
    data["smoothing_length"]["rule"] = "fixed"
    data["sinks"] = {"accretion_radius": 1e13}
    with pytest.raises(ConfigError, match=r"\[sinks\] accretion_radius > 0 needs \[gravity\] enabled = true"):
        resolve(data)
    data["sinks"] = {"density_threshold": 1e-13}
    with pytest.raises(ConfigError, match="required with it: accretion_radius > 0"):
        resolve(data)


def exact_mass_inside(config, r0, mass, t, radius):
    """The mass the exact free fall holds inside `radius` at time t, of particles starting at r0:
    those whose shells have reached the centre, and those still falling inside it."""
    cloud = reference_cloud(config)
    arrived = cloud.collapse_time(r0) <= t
    inside = arrived.copy()
    inside[~arrived] = cloud.radius(r0[~arrived], t) < radius
    return float(mass[inside].sum())


def dust_collapse_with_sink(out, n, courant):
    """The dust collapse of N particles to 1.1 t_ff (t_ff = 1.0026e12 s) with a sink of r_acc =
    6e13 m (0.08 R) formed at 20 times the initial central density; per snapshot after the first,
    the sink's mass less the exact free fall's inside r_acc (exact_mass_inside, over the run's own
    particles from their initial radii) in units of the cloud's mass, and the run's log."""
    config = scene("pressureless_collapse", **{"initial.n_particles": n, "smoothing_length.h": 1.5e14 * (300 / n) ** (1 / 3),
                                              "run.end_time": 1.1e12, "run.output_interval": 1.1e11,
                                              "run.courant": courant, "sinks.accretion_radius": 6e13,
                                              "sinks.density_threshold": 8.8e-14})
    Simulation(config, device=device(), out=out).run(figure=False)
    paths = RunFolder(out).snapshot_paths()
    first = load_snapshot(paths[0]).particles
    total = first["mass"].sum()
    start = np.linalg.norm(first["position"], axis=1)
    differences = []
    for path in paths[1:]:
        snap = load_snapshot(path)
        p = snap.particles
        point = p["point_mass"] == 1
        assert np.isclose(p["mass"].sum(), total, rtol=1e-14)  # gas + sink: all the mass
        assert point.sum() <= 1
        exact = exact_mass_inside(config, start, first["mass"], snap.time, 6e13)
        differences.append((p["mass"][point].sum() - exact) / total)
    return np.array(differences), read_log(out), total


def test_dust_collapse_sink_takes_in_the_free_fall_mass(tmp_path, capsys):
    """N = 1200: the sink's mass follows the exact free fall's mass inside r_acc, counted over the
    same particles (so that both count whole particles). The shells lag the exact fall by a few
    percent in radius (test_collapse.py), so the sink takes the shells in a little late, the more
    so the faster they arrive: at 1.1 t_ff it holds 0.195 of the cloud against the exact 0.210
    (at N = 300: 0.167; the lag falls with N). Allowed 0.03 of the cloud's mass at every snapshot
    (measured at most 0.015; a particle is 0.0008). `warpsph compare`, whose profiles are the
    exact free fall's before its shells cross, says in one line that this run went past it."""
    differences, log, _total = dust_collapse_with_sink(tmp_path, 1200, 0.1)
    assert np.max(np.abs(differences)) < 0.03, differences
    last = load_snapshot(RunFolder(tmp_path).snapshot_paths()[-1]).particles
    assert log["sink_mass"][0] == 0 and np.isclose(log["sink_mass"][-1], last["mass"][last["point_mass"] == 1].sum(),
                                                   rtol=1e-12)  # the log's sink_mass, that of the snapshot
    assert np.all(np.diff(log["sink_mass"]) >= 0)
    assert differences[-1] < -0.005  # the lag is there, and it is a lag
    assert main(["compare", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds until its shells cross at t = 1.00259e+12" in err and err.count("\n") == 1


def test_dust_collapse_with_sink_conserves_energy_and_momentum(tmp_path):
    """N = 300: with the accreted energy booked the total is conserved to second order in the
    step, as without sinks: its largest error over the run falls from 1.0e-3 to 2.3e-4 of |W| as
    the courant number halves from 0.1 to 0.05 (asked: at least 3x, and below 1e-3), while the
    sink books 2.8% of |W|; the momentum is kept to rounding."""
    drifts = []
    for courant in (0.1, 0.05):
        _differences, log, total = dust_collapse_with_sink(tmp_path / str(courant), 300, courant)
        assert abs(log["accreted"][-1]) > 0.01 * np.max(np.abs(log["gravitational"]))
        drifts.append(np.max(np.abs(log["energy"] - log["energy"][0])) / np.max(np.abs(log["gravitational"])))
        momentum = np.sqrt(sum(log[f"momentum_{a}"] ** 2 for a in "xyz"))
        assert np.max(momentum) / np.sqrt(2 * total * np.max(log["kinetic"])) < 1e-12
    assert drifts[0] > 3 * drifts[1] and drifts[1] < 1e-3, drifts


def angular_momentum(mass, position, velocity):
    return np.sum(mass[:, None] * np.cross(position, velocity), axis=0)


def test_a_join_leaves_its_members_angular_momentum_to_the_sinks_spin():
    """Two unit masses at x = +-1 moving at y = +-1 form a new sink: its spin is their angular
    momentum about their centre, 2 z (worked by hand). With random rows, a point mass of spin s
    already, and a merge: sum m x x v of the rows plus the spins is the same after the join as
    before, to rounding (1e-14 of the largest term)."""
    state, gas = rows([[1, 0, 0], [-1, 0, 0], [5, 5, 5]], [[0, 1, 0], [0, -1, 0], [0, 0, 0]], [1.0, 1.0, 1.0],
                      np.ones(3), points=1)
    spins = joined_spins(state, np.array([1, 1, 0]), gas, np.zeros((1, 3)))
    assert spins.tolist() == [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]
    rng = np.random.default_rng(7)
    n = 9
    state, gas = rows(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.uniform(0.5, 2, n), rng.uniform(1, 2, n), 2)
    before = rng.normal(size=(2, 3))
    target = np.array([0, -1, 1, 0, -1, 1, 1, 0, 0])  # the point masses (rows 7, 8) merge as 0
    out, points = joined_rows(state, target, gas, RULE)
    after = joined_spins(state, target, gas, before)
    assert points == 2 and after.shape == (2, 3)
    total_before = angular_momentum(state["mass"], state["position"], state["velocity"]) + before.sum(axis=0)
    total_after = angular_momentum(out["mass"], out["position"], out["velocity_half_step"]) + after.sum(axis=0)
    scale = np.max(np.abs(state["mass"][:, None] * np.cross(state["position"], state["velocity"])))
    assert np.max(np.abs(total_after - total_before)) < 1e-14 * scale


def test_a_rotating_collapse_keeps_its_angular_momentum_in_the_sinks_spin(tmp_path):
    """The dust cloud of N = 300 in solid-body rotation (Omega = 4.3e-13 /s, E_rot/|W| = 0.11) to
    1.1 t_ff with a sink: the sink takes in 9% of the mass and with it angular momentum, which its
    spin keeps, so the log's L_z (sum m x x v plus the spins) stays at its start to rounding
    (measured 3e-16 of L_z(0); asked 1e-12: the leapfrog and the direct sum of central forces keep
    it exactly), while the spin holds 8.3e-3 of L_z(0) (asked at least 1e-3: a spin lost would
    show 8e12 times over). The snapshot's rows' sum m x x v plus its sink_spin is the log's last L
    (measured 5e-16 of L_z(0))."""
    config = scene("pressureless_collapse", **{"initial.n_particles": 300, "smoothing_length.h": 1.5e14,
                                              "initial.angular_velocity": 4.3e-13, "run.end_time": 1.1e12,
                                              "run.output_interval": 5.5e11, "sinks.accretion_radius": 6e13,
                                              "sinks.density_threshold": 8.8e-14})
    Simulation(config, device=device(), out=tmp_path).run(figure=False)
    log = read_log(tmp_path)
    last = load_snapshot(RunFolder(tmp_path).snapshot_paths()[-1])
    spin = np.reshape(last.integrator["sink_spin"], (-1, 3)) * Units.from_config(config).factor("angular_momentum")
    assert len(spin) == 1 and log["sink_mass"][-1] > 0
    lz0 = log["angular_z"][0]
    assert np.max(np.abs(log["angular_z"] - lz0)) < 1e-12 * abs(lz0), np.max(np.abs(log["angular_z"] - lz0)) / lz0
    assert spin[0, 2] > 1e-3 * lz0, spin[0, 2] / lz0
    p = last.particles
    rows_l = angular_momentum(p["mass"], p["position"], p["velocity"])
    assert np.allclose(rows_l + spin[0], [log[f"angular_{a}"][-1] for a in "xyz"], rtol=0, atol=1e-12 * abs(lz0))


def test_may_join_is_false_only_where_nothing_joins():
    """sinks.may_join, the device's check that lets a step skip the read back, against plan_joins on
    400 random states (gas and 0-3 point masses in a box of side 4 around r_acc = 1, densities
    around the threshold, some fixed rows): where plan_joins finds a join, may_join says so (a
    False there would lose the join), and says False in most of the others (measured 203 of 258;
    asked a fifth)."""
    from warpsph.sinks import may_join
    from warpsph.state import Particles

    rng = np.random.default_rng(11)
    rule = SinkRule(radius=1.0, threshold=5.0, q_max=3.0)
    skipped = cases = 0
    for _ in range(400):
        points = int(rng.integers(0, 4))
        n = int(rng.integers(2, 12)) + points
        x, v = rng.uniform(-2, 2, (n, 3)), rng.normal(0, 1, (n, 3))
        m = np.concatenate([np.full(n - points, 0.01), rng.uniform(0.1, 2.0, points)])
        rho = rng.uniform(0.5, 6.0, n) * (rng.random() < 0.5)  # half the cases under the threshold
        state, gas = rows(x, v, m, np.where(rho > 0, rho, 1.0), points)
        state["fixed"][: n - points] = rng.random(n - points) < 0.1
        p = Particles(x, v, m, np.full(n, 0.3), state["fixed"], device=device(), point_masses=points)
        p.density.assign(wp.array(state["density"], dtype=p.scalar, device=device()))
        planned = plan_joins(state, gas, rule) is not None
        maybe = may_join(p, gas, rule)
        assert maybe or not planned, (points, n)
        cases += not planned
        skipped += not maybe
    assert skipped > 0.2 * cases
