"""The cell list finds every pair within the radius exactly once, as a brute-force search does."""

from typing import Any

import numpy as np
import pytest
import warp as wp

from warpsph.gather import neighbour_sum
from warpsph.neighbors import NeighbourGrid, cell_query, occupied_rows, query_candidates, visited_row

from conftest import device


@wp.func
def stats_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: wp.vec2l):
    """One more neighbour, and j^2 + 1 toward a sum that names which ones."""
    return acc + wp.vec2l(wp.int64(1), wp.int64(j) * wp.int64(j) + wp.int64(1))


stats_sum = neighbour_sum(stats_pair)


@wp.kernel
def neighbour_stats_kernel(cells: Any, x: wp.array(dtype=wp.vec3d), radius: wp.float64,
                           count: wp.array(dtype=wp.int32), index_sum: wp.array(dtype=wp.int64),
                           visits: wp.array(dtype=wp.int32)):
    """The SPH passes' loop (warpsph.gather) counting the neighbours it sums over."""
    i = wp.tid()
    sums = stats_sum(cells, x, x[i], radius, radius, 0, 0, i, wp.vec2l(wp.int64(0), wp.int64(0)))
    count[i] = int(sums[0])
    index_sum[i] = sums[1]
    visits[i] = query_candidates(cells, x[i], radius, radius)


def stats(grid, x, radius):
    n = len(x)
    out = [wp.zeros(n, dtype=t, device=device()) for t in (wp.int32, wp.int64, wp.int32)]
    wp.launch(neighbour_stats_kernel, dim=n, device=device(), inputs=[grid.cells, x, wp.float64(radius), *out])
    return [a.numpy() for a in out]


def brute(points, radius):
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    inside = d2 < radius * radius
    j = np.arange(len(points), dtype=np.int64)
    return inside.sum(1), (inside * (j * j + 1)[None, :]).sum(1)


def expected_visits(points, grid, radius):
    """Candidates a query of `radius` must visit: the points whose bucket, along every axis, is one
    of the min(2s + 1, n) buckets round the query's own (wrapped on a table of n), s = ceil(radius/w)."""
    inv_width = grid.cells_per_radius / grid.radius
    cells = np.floor(points * inv_width).astype(np.int64)
    s = int(np.ceil(radius * inv_width))
    visited = np.ones((len(points), len(points)), bool)
    for axis, n in enumerate(grid.shape):
        if 2 * s + 1 < n:
            visited &= np.mod(cells[None, :, axis] - cells[:, None, axis] + s, n) <= 2 * s
    return visited.sum(axis=1)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("cells_per_radius", [1, 2, 3])
@pytest.mark.parametrize("shape", [None, "small"])
def test_cell_list_finds_each_neighbour_once(dim, cells_per_radius, shape):
    """Random points, some far outside the first cells (negative coordinates, rows that wrap round
    a small table); a query radius below the build's too."""
    rng = np.random.default_rng(10 * dim + cells_per_radius)
    n = 300
    points = np.zeros((n, 3))
    points[:, :dim] = rng.uniform(-3.0, 5.0, (n, dim))
    points[:20, :dim] += 40.0  # a far clump: colliding buckets in a small table
    x = wp.array(points, dtype=wp.vec3d, device=device())
    table = None if shape is None else tuple([4, 5, 6][a] if a < dim else 1 for a in range(3))
    grid = NeighbourGrid(x, dim, 1.0, shape=table, cells_per_radius=cells_per_radius)
    grid.build(1.0)
    for radius in (1.0, 0.6):
        count, index_sum, visits = stats(grid, x, radius)
        expected_count, expected_sum = brute(points, radius)
        np.testing.assert_array_equal(count, expected_count)
        np.testing.assert_array_equal(index_sum, expected_sum)
        np.testing.assert_array_equal(visits, expected_visits(points, grid, radius))  # each candidate once


def test_grid_covers_only_its_first_points():
    """count = 200 of 210: the last ten (point masses) are never candidates."""
    rng = np.random.default_rng(3)
    points = rng.uniform(0.0, 2.0, (210, 3))
    x = wp.array(points, dtype=wp.vec3d, device=device())
    grid = NeighbourGrid(x, 3, 0.5, count=200)
    grid.build(0.5)
    count, _, _ = stats(grid, x, 0.5)
    np.testing.assert_array_equal(count[:200], brute(points[:200], 0.5)[0])
    assert sorted(grid.order.numpy()) == list(range(200))


def test_smaller_cells_visit_fewer_candidates():
    """Cells of r/2 visit a (5/2)^3 r^3 box on average, not 3^3 r^3: fewer candidates."""
    rng = np.random.default_rng(5)
    points = rng.uniform(0.0, 12.0, (4000, 3))
    x = wp.array(points, dtype=wp.vec3d, device=device())
    visited = []
    for cells_per_radius in (1, 2):
        grid = NeighbourGrid(x, 3, 1.0, cells_per_radius=cells_per_radius)
        grid.build(1.0)
        visited.append(stats(grid, x, 1.0)[2].mean())
    assert visited[1] < 0.7 * visited[0]


def test_bad_cells_per_radius_is_refused():
    x = wp.zeros(4, dtype=wp.vec3d, device=device())
    with pytest.raises(ValueError, match="cells_per_radius 0"):
        NeighbourGrid(x, 3, 1.0, cells_per_radius=0)


def test_work_order_takes_each_point_once_brick_by_brick():
    """cells.work lists every point of the grid once, its 8 x 4 x 4-bucket bricks in row order
    (the bucket of each point worked out here in numpy from the grid's shape and cell width)."""
    rng = np.random.default_rng(8)
    points = rng.uniform(-1.0, 9.0, (3000, 3))
    x = wp.array(points, dtype=wp.vec3d, device=device())
    grid = NeighbourGrid(x, 3, 1.0, count=2990)
    grid.build(1.0)
    work = grid.cells.work.numpy()[:2990]
    assert sorted(work) == list(range(2990))
    nx, ny, nz = grid.shape
    c = np.floor(points[work] * (grid.cells_per_radius / 1.0)).astype(int) % np.array([nx, ny, nz])
    nbx, nby = -(-nx // 8), -(-ny // 4)
    brick = ((c[:, 2] // 4) * nby + c[:, 1] // 4) * nbx + c[:, 0] // 8
    inner = ((c[:, 2] % 4) * 4 + c[:, 1] % 4) * 8 + c[:, 0] % 8
    assert np.all(np.diff(brick * 128 + inner) >= 0)
    assert len(np.unique(brick)) > 4


@wp.kernel
def occupied_rows_kernel(cases: wp.array(dtype=wp.int32, ndim=2), rows: wp.array(dtype=wp.int32, ndim=2)):
    """Case c = (first, visited, lowest, highest, n): the offsets occupied_rows keeps, in order (-1 after)."""
    c = wp.tid()
    kept = occupied_rows(cases[c, 0], cases[c, 1], cases[c, 2], cases[c, 3], cases[c, 4])
    for r in range(rows.shape[1]):
        rows[c, r] = -1
        if r < kept[2]:
            rows[c, r] = visited_row(kept, r)


def test_a_query_keeps_the_rows_its_level_can_fill_in_their_order():
    """occupied_rows against an enumeration: of the visited offsets t = 0 ... visited - 1 (bucket
    (first + t) mod n), those whose bucket is the residue of one of the level's cells lowest ...
    highest, in increasing t; on tables of 1 to 12 buckets, visits of 1 to n, the level's cells
    anywhere (negative too), wider than the table or none (highest < lowest)."""
    rng = np.random.default_rng(4)
    cases = []
    for _ in range(3000):
        n = int(rng.integers(1, 13))
        lowest = int(rng.integers(-30, 30))
        cases.append((int(rng.integers(0, n)), int(rng.integers(1, n + 1)), lowest, lowest + int(rng.integers(-2, 16)), n))
    cases = np.array(cases, dtype=np.int32)
    rows = wp.zeros((len(cases), 12), dtype=wp.int32, device=device())
    wp.launch(occupied_rows_kernel, dim=len(cases), device=device(),
              inputs=[wp.array(cases, dtype=wp.int32, device=device()), rows])
    for (first, visited, lowest, highest, n), got in zip(cases, rows.numpy()):
        residues = {c % n for c in range(lowest, highest + 1)}
        expected = [t for t in range(visited) if (first + t) % n in residues]
        assert list(got[got >= 0]) == expected, (first, visited, lowest, highest, n)


@wp.kernel
def level_spans_kernel(cells: Any, x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64), level: int,
                       spans: wp.array(dtype=wp.int32)):
    i = wp.tid()
    spans[i] = cell_query(cells, level, x[i], radius[i]).spans


def test_a_halo_point_walks_only_the_core_rows_of_the_core_level():
    """Core and halo (1800 points of h = 0.01 within r < 0.1, 200 of h 0.3-0.5 out to r = 1) on a
    grid of h levels: a halo point's gather of radius 3 h_i reaches 60-100 of the core level's
    cells (w = 0.015) each side, 121-201 rows a side, but walks only the rows along y and z that
    hold the core level's cells, at most 2 k^2 spans for a core k cells across (k = 14, measured
    392 at most, against 2 x 121^2 = 29 282 for the nearest halo point's whole sphere), and finds
    every neighbour a brute-force search does."""
    from test_reach import core_and_halo

    x, h = core_and_halo()
    positions = wp.array(x, dtype=wp.vec3d, device=device())
    h_array = wp.array(h, dtype=wp.float64, device=device())
    grid = NeighbourGrid(positions, 3, 3.0 * h.max(), cell_radius=3.0 * 0.01, smoothing_length=h_array, q_max=3.0)
    grid.build(3.0 * h.max())
    occupied = grid.cells.occupied.numpy()
    width = (occupied[3:6] - occupied[0:3]).max() + 1  # the core level's cells a side
    spans = wp.zeros(len(x), dtype=wp.int32, device=device())
    wp.launch(level_spans_kernel, dim=len(x), device=device(),
              inputs=[grid.cells, positions, wp.array(3.0 * h, dtype=wp.float64, device=device()), 0, spans])
    halo = spans.numpy()[1800:]
    assert halo.max() <= 2 * width * width < 0.02 * 2 * 121 ** 2, (halo.max(), width)
    count = wp.zeros(len(x), dtype=wp.int32, device=device())
    sums = wp.zeros(len(x), dtype=wp.int64, device=device())
    visits = wp.zeros(len(x), dtype=wp.int32, device=device())
    for radius in (3.0 * 0.01, 0.5):
        wp.launch(neighbour_stats_kernel, dim=len(x), device=device(),
                  inputs=[grid.cells, positions, wp.float64(radius), count, sums, visits])
        expected_count, expected_sum = brute(x, radius)
        np.testing.assert_array_equal(count.numpy(), expected_count)
        np.testing.assert_array_equal(sums.numpy(), expected_sum)
