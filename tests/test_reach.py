"""The search reach (warpsph/reach.py): H_i = max{h_j : |r_ij| < q_max h_j} as a brute-force search
finds it, and the passes that query q_max H_i on the grid of h levels (warpsph/neighbors.py) give the
sums of the q_max h_max query on a grid of one level."""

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


def level_grid(p, domain=None) -> NeighbourGrid:
    """The grid of h levels a Step of unequal h builds (warpsph/neighbors.py), built."""
    h = p.smoothing_length.numpy()[: p.gas_count]
    grid = NeighbourGrid(p.position, 3, Q_MAX * h.max(), count=p.gas_count, domain=domain or Domain(),
                         cell_radius=SearchReach(p, Q_MAX).cell_radius(), smoothing_length=p.smoothing_length, q_max=Q_MAX)
    grid.build(Q_MAX * h.max())
    return grid


@pytest.mark.parametrize("periodic", [False, True])
def test_reach_is_the_brute_force_reach(periodic):
    """1500 points (above launch.SPLIT_SMALLEST, so two threads split the pass) with h from 0.02 to
    0.1 on a grid of h levels: H_i equals numpy's maximum exactly (a maximum of h values, no
    rounding), open and periodic, one thread and two alike; every H_i >= h_i and some far above it
    (measured: up to 4.97 h_i)."""
    x, h = random_particles(1500, seed=3)
    domain = Domain((True, True, True), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) if periodic else Domain()
    p = Particles(x, None, np.ones(len(x)), h, precision="float64", device=device())
    grid = level_grid(p, domain)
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


def test_levels_keep_equal_h_bit_for_bit():
    """Every h equal: the grid of h levels has one level, whose cells are the one-level grid's, and
    the reach's radius q_max H_i = q_max h, so the density (4.5) is that grid's bit for bit."""
    x, _ = random_particles(400, seed=5)
    h = np.full(len(x), 0.07)
    p = Particles(x, None, np.ones(len(x)), h, precision="float32", device=device())
    from warpsph.kernels import kernel_spec
    spec = kernel_spec("gaussian", 3)
    one_level = NeighbourGrid(p.position, 3, Q_MAX * float(np.float32(0.07)), count=p.gas_count)
    one_level.build(one_level.radius)
    compute_density(p, one_level, spec, float(np.float32(0.07)))
    without = p.density.numpy().copy()
    grid = level_grid(p)
    assert np.count_nonzero(grid.cells.level_h.numpy()[1:]) == 1
    assert grid.shape == one_level.shape
    compute_density(p, grid, spec, float(np.float32(0.07)), SearchReach(p, Q_MAX).compute(grid))
    assert np.array_equal(p.density.numpy(), without)


def core_and_halo():
    """1800 points of h = 0.01 in a dense core (r < 0.1) and 200 in a halo (0.5 < r < 1, h 0.3-0.5)
    whose spheres of 3h hold the whole core: the case in which every core point's reach is a halo h."""
    rng = np.random.default_rng(11)

    def shell(n, r0, r1):
        u = rng.normal(size=(n, 3))
        return u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(r0, r1, n)[:, None]

    x = np.concatenate([shell(1800, 0.0, 0.1), shell(200, 0.5, 1.0)])
    h = np.concatenate([np.full(1800, 0.01), rng.uniform(0.3, 0.5, 200)])
    return x, h


def test_levels_find_the_pairs_in_few_candidates():
    """Core and halo: the density (4.5) on the grid of h levels with each level's radius equals the
    brute-force sum over every pair (measured 3e-15 relative; bound 1e-13); a core point's pair
    query visits no more than its own gather's candidates and the 200 halo points (its own level's
    radius is q_max h_i, the halo's levels hold 200 points: measured 626 a point on average, its
    gather 599), where on a grid of one level it visits all 2000: the O(N^2) of a
    collapse's wide outer spheres gone."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
    from bench_scene import candidates_kernel
    from test_density import brute_force_density
    from warpsph.kernels import kernel_spec

    x, h = core_and_halo()
    m = np.full(len(x), 1.0 / len(x))
    spec = kernel_spec("gaussian", 3)
    p = Particles(x, None, m, h, precision="float64", device=device())
    grid = level_grid(p)
    reach = SearchReach(p, Q_MAX).compute(grid)
    compute_density(p, grid, spec, h.max(), reach)
    exact = brute_force_density(x, m, h, spec)
    worst = np.max(np.abs(p.density.numpy() - exact) / exact)
    assert worst <= 1e-13, worst

    median = SearchReach(p, Q_MAX).cell_radius()
    one_level = NeighbourGrid(p.position, 3, Q_MAX * h.max(), count=p.gas_count, cell_radius=median)
    one_level.build(Q_MAX * h.max(), median)
    core = {}
    for name, g in (("levels", grid), ("one level", one_level)):
        count = wp.zeros((len(x), 2), dtype=wp.int32, device=device())
        wp.launch(candidates_kernel, dim=len(x), device=device(),
                  inputs=[g.cells, p.position, p.smoothing_length, reach, wp.float64(Q_MAX),
                          wp.float64(Q_MAX * h.max()), count])
        core[name] = count.numpy()[:1800]  # (gather, pairs) of each core point
    assert np.all(core["levels"][:, 1] <= core["levels"][:, 0] + 200)
    assert np.all(core["one level"][:, 1] == len(x))


def evrard_step(n: int, threads: int = 1):
    """An Evrard sphere's Step three steps into its collapse (adaptive h: h spans 5x; the gas moving)."""
    sim = Simulation(scene("evrard_collapse", **{"initial.n_particles": n, "smoothing_length.eta": 0.8005,
                                                 "run.cpu_threads": threads}), device=device())
    sim.step.evaluate_forces()
    for _ in range(3):
        sim.step.take(3.0)
    return sim.step


def test_hydro_with_the_reach_is_the_h_max_query():
    """Evrard sphere, N = 2000 (float64): the force, du/dt, div v and curl v from the queries of
    q_max H_i (div v: q_max h_i) on the grid of h levels equal those of q_max h_max on a grid of one
    level to rounding (measured, of the largest |value|: force 5.2e-16, du/dt 5.5e-16, div v 4.8e-16,
    curl v 3.3e-16; bound 1e-13, a few hundred roundings of sums of ~60 terms), the signal speed (a
    maximum over the same pairs) exactly; and the signal speed is that of a brute-force search over
    the pairs within q_max max(h_i, h_j) (measured 2.2e-16 relative, bound 1e-12)."""
    step = evrard_step(2000)
    p, k = step.particles, step.kernel
    h_max = step.smoothing.h_max
    arrays = ("acceleration", "du_dt", "signal_speed", "div_v", "curl_v")
    step.hydro.velocity_gradient(step.grid, k, h_max, None, step.reach.reach)
    step.hydro.forces(step.grid, k, h_max, None, step.reach.reach)
    with_reach = {name: getattr(p, name).numpy().copy() for name in arrays}
    assert np.count_nonzero(step.grid.cells.level_h.numpy()[1:]) >= 2  # h spans more than one level
    one_level = NeighbourGrid(p.position, 3, k.q_max * h_max, count=p.gas_count)
    one_level.build(k.q_max * h_max)
    step.hydro.velocity_gradient(one_level, k, h_max)
    step.hydro.forces(one_level, k, h_max)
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


def test_the_solve_gives_the_velocity_gradient_passes_div_and_curl():
    """Evrard sphere, N = 2000, three steps in (the gas falling in): the div v and |curl v| the h
    solve sums at its root (rule 'adaptive', the switch on) equal those of the velocity-gradient
    pass over the rebuilt grid to rounding (measured: equal bit for bit, the solve's list holding
    the pairs in the rebuilt grid's order here; bound 1e-13 of the largest |value| as above, for
    grids whose orders differ); and the values are not trivially zero (largest |div v| 0.70)."""
    step = evrard_step(2000)
    p, k = step.particles, step.kernel
    assert step.smoothing.adaptive.gradient
    solved = {name: getattr(p, name).numpy().copy() for name in ("div_v", "curl_v")}
    step.hydro.velocity_gradient(step.grid, k, step.smoothing.h_max, None, step.reach.reach)
    for name, value in solved.items():
        passed = getattr(p, name).numpy()
        assert np.max(np.abs(passed)) > 0.1 and np.count_nonzero(passed) == p.gas_count
        worst = np.max(np.abs(value - passed)) / np.max(np.abs(passed))
        assert worst <= 1e-13, (name, worst)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_solve_gives_the_reach_passs_reach(threads):
    """Evrard sphere, N = 2000, three steps in: the search reach the h solve raises over each
    particle's sphere at its solved h (its list, or the grid) is the reach pass's over the rebuilt
    grid of h levels exactly (a maximum of the same h over the same pairs), on one thread and on
    two (each part raising its own array), and not trivial: H_i > h_i for 1975 of the 2000
    particles, up to 1.9 h_i (asked: more than 100)."""
    step = evrard_step(2000, threads)
    p = step.particles
    solved = step.reach.reach.numpy().copy()
    passed = step.reach.compute(step.grid).numpy()
    h = p.smoothing_length.numpy()[: p.gas_count]
    assert np.array_equal(solved, passed)
    assert np.all(passed >= h) and np.count_nonzero(passed > h) > 100


def test_levels_cost_little_where_h_varies_smoothly():
    """Evrard, N = 2000, near its start (h smooth, 4x from centre to edge; no wide outer spheres
    yet): the pair sums' queries on the grid of h levels visit no more than 1.3x the candidates of
    the one-level grid of median-h cells (measured 448 against 405; the h_max grid's: 477), where
    the levels' coarse cells cost a few more candidates and fewer rows; a table too small for a
    level's cells (a level's table halved once too often, as first written) gave 563."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
    from bench_scene import mean_neighbours

    step = evrard_step(2000)
    _neighbours, _gather, pairs = mean_neighbours(step)
    p = step.particles
    median = step.reach.cell_radius()
    step.grid = NeighbourGrid(p.position, 3, step.kernel.q_max * step.smoothing.h_max, count=p.gas_count,
                              cell_radius=median)
    step.grid.build(step.grid.radius, median)
    _neighbours, _gather, pairs_median = mean_neighbours(step)
    assert pairs < 1.3 * pairs_median, (pairs, pairs_median)
