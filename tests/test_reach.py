"""The search reach (warpsph/reach.py): H_i = max{h_j : |r_ij| < q_max h_j} as a brute-force search
finds it, and the passes that query q_max H_i give the sums of the q_max h_max query."""

import numpy as np
import pytest
import warp as wp

from warpsph.domain import Domain
from warpsph.launch import set_cpu_threads
from warpsph.neighbors import NeighbourGrid
from warpsph.physics.density import compute_density
from warpsph.reach import SearchReach
from warpsph.simulation import Simulation
from warpsph.state import Particles

from conftest import device, scene

Q_MAX = 3.0


def brute_force_reach(x: np.ndarray, h: np.ndarray, period: np.ndarray) -> np.ndarray:
    """max h_j over the j whose sphere q_max h_j holds i (the minimum image on axes of period > 0)."""
    d = x[:, None, :] - x[None, :, :]  # [j, i]
    d = np.where(period > 0.0, d - period * np.round(d / np.where(period > 0.0, period, 1.0)), d)
    inside = np.einsum("jik,jik->ji", d, d) < (Q_MAX * h[:, None]) ** 2
    return np.max(np.where(inside, h[:, None], 0.0), axis=0)


def random_particles(n: int, seed: int, box: float = 1.0):
    """n points in a box of side `box`, h varying 5x (0.02 ... 0.1)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, box, (n, 3))
    h = 0.02 * 5.0 ** rng.uniform(0.0, 1.0, n)
    return x, h


@pytest.mark.parametrize("periodic", [False, True])
def test_reach_is_the_brute_force_reach(periodic):
    """1500 points (above launch.SPLIT_SMALLEST, so two threads split the pass) with h from 0.02 to
    0.1: H_i equals numpy's maximum exactly (a maximum of h values, no rounding), open and periodic,
    one thread and two alike; every H_i >= h_i and some far above it (measured: up to 4.97 h_i)."""
    x, h = random_particles(1500, seed=3)
    domain = Domain((True, True, True), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) if periodic else Domain()
    p = Particles(x, None, np.ones(len(x)), h, precision="float64", device=device())
    grid = NeighbourGrid(p.position, 3, Q_MAX * h.max(), count=p.gas_count, domain=domain,
                         cell_radius=Q_MAX * np.median(h))
    grid.build(Q_MAX * h.max(), Q_MAX * np.median(h))
    reach = SearchReach(p, Q_MAX)
    expected = brute_force_reach(x, h, np.array(domain.size))
    try:
        for threads in (1, 2):
            set_cpu_threads(threads)
            reach.compute(grid)  # the first launch of a kernel is one launch: the second may split
            found = reach.compute(grid).numpy()
            assert np.array_equal(found, expected), threads
    finally:
        set_cpu_threads(1)
    assert np.all(found >= h) and np.max(found / h) > 3.0


def test_median_cells_keep_equal_h_bit_for_bit():
    """Every h equal: the median's cells and the reach's radius q_max H_i = q_max h are the h_max
    grid's bit for bit, so the density (4.5) is the same array as without a reach."""
    x, _ = random_particles(400, seed=5)
    h = np.full(len(x), 0.07)
    p = Particles(x, None, np.ones(len(x)), h, precision="float32", device=device())
    reach = SearchReach(p, Q_MAX)
    cell_radius = reach.cell_radius()
    assert cell_radius == Q_MAX * float(np.float32(0.07))
    grid = NeighbourGrid(p.position, 3, Q_MAX * float(np.float32(0.07)), count=p.gas_count)
    grid.build(grid.radius, cell_radius)
    from warpsph.kernels import kernel_spec
    spec = kernel_spec("gaussian", 3)
    compute_density(p, grid, spec, float(np.float32(0.07)))
    without = p.density.numpy().copy()
    compute_density(p, grid, spec, float(np.float32(0.07)), reach.compute(grid))
    assert np.array_equal(p.density.numpy(), without)


def evrard_step(n: int):
    """An Evrard sphere's Step three steps into its collapse (adaptive h: h spans 5x; the gas moving)."""
    sim = Simulation(scene("evrard_collapse", **{"initial.n_particles": n, "smoothing_length.eta": 0.8005,
                                                 "run.cpu_threads": 1}), device=device())
    sim.step.evaluate_forces()
    for _ in range(3):
        sim.step.take(3.0)
    return sim.step


def test_hydro_with_the_reach_is_the_h_max_query():
    """Evrard sphere, N = 2000 (float64): the force, du/dt, div v and curl v from the queries of
    q_max H_i (div v: q_max h_i) on the median-h grid equal those of q_max h_max on the h_max grid
    to rounding (measured, of the largest |value|: force 3.9e-16, du/dt 5.5e-16, div v 3.2e-16,
    curl v 1.2e-16; bound 1e-13, a few hundred roundings of sums of ~60 terms), the signal speed (a
    maximum over the same pairs) exactly; and the signal speed is that of a brute-force search over
    the pairs within q_max max(h_i, h_j) (measured 2.2e-16 relative, bound 1e-12)."""
    step = evrard_step(2000)
    p, k = step.particles, step.kernel
    h_max = step.smoothing.h_max
    arrays = ("acceleration", "du_dt", "signal_speed", "div_v", "curl_v")
    step.hydro.velocity_gradient(step.grid, k, h_max, None, step.reach.reach)
    step.hydro.forces(step.grid, k, h_max, None, step.reach.reach)
    with_reach = {name: getattr(p, name).numpy().copy() for name in arrays}
    assert step.grid.cell_radius < 0.8 * step.grid.radius  # the median's cells, not h_max's
    step.grid.build(k.q_max * h_max)
    step.hydro.velocity_gradient(step.grid, k, h_max)
    step.hydro.forces(step.grid, k, h_max)
    for name in arrays:
        old = getattr(p, name).numpy()
        worst = np.max(np.abs(with_reach[name] - old)) / np.max(np.abs(old))
        assert worst <= 1e-13, (name, worst)
    assert np.array_equal(with_reach["signal_speed"], p.signal_speed.numpy())

    x, v, h, cs = (a.numpy()[: p.gas_count] for a in (p.position, p.velocity_predicted, p.smoothing_length,
                                                      p.sound_speed))
    rij = x[:, None, :] - x[None, :, :]
    r = np.sqrt(np.einsum("ijk,ijk->ij", rij, rij))
    w = np.einsum("ijk,ijk->ij", v[:, None, :] - v[None, :, :], rij) / np.where(r > 0.0, r, 1.0)
    pairs = r < k.q_max * np.maximum(h[:, None], h[None, :])
    signal = np.max(np.where(pairs, cs[:, None] + cs[None, :] - 2.0 * np.minimum(w, 0.0), 0.0), axis=1)
    assert np.max(np.abs(signal - with_reach["signal_speed"]) / signal) <= 1e-12


def test_fewer_candidates_with_the_reach():
    """The point of it (Evrard, N = 2000): the pair sums' queries of q_max H_i on the median-h grid
    visit fewer candidates than those of q_max h_max on the h_max grid (measured 405 against 477 a
    particle; 437 against 621 at N = 10 659, tools/BENCH_NOTES.md), finding the same pairs."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
    from bench_scene import mean_neighbours

    step = evrard_step(2000)
    _neighbours, _gather, pairs = mean_neighbours(step)
    step.grid.build(step.kernel.q_max * step.smoothing.h_max)
    reach, step.reach = step.reach, None
    _neighbours, _gather, pairs_h_max = mean_neighbours(step)
    step.reach = reach
    assert pairs < 0.9 * pairs_h_max, (pairs, pairs_h_max)
