"""Cell-list neighbour search: particles sorted by hashed cell, queried row by row.

Space is cut into cubic cells of width w = (cell radius) / `cells_per_radius`, the cell radius being
the search radius of the build (the largest query's, q_max h_max) or a smaller length the build is
given (the grid of unequal h: q_max times the median h, warpsph.reach); cell (cx, cy, cz)
goes to bucket ((cz mod nz) ny + (cy mod ny)) nx + (cx mod nx) of a table of shape (nx, ny, nz),
fixed when the grid is made from the particles' extent (one bucket on the unused axes of 1D and
2D data, so that occupied cells do not collide). On a periodic axis of the domain (warpsph.domain)
the cells tile the box instead: n of width size/n, counted from its lower corner, so that the
table's wrap-around along that axis is the box's, and `separation` takes the minimum image. A build sorts the particles by bucket (a stable
radix sort: the order, hence every sum, depends only on the positions) and counts them per bucket;
an exclusive prefix sum of the counts gives `start[b]`, the first sorted slot of bucket b, for
every bucket, empty or not, with start[nx ny nz] = count.

Because x is the fastest-varying axis of the bucket index, the cells cx - s ... cx + s of one row
(s = ceil(radius / w)) are consecutive buckets, and their particles one contiguous run of slots
start[first] ... start[last + 1]: a query walks (2s + 1)^(d-1) rows, each one or (where the row
wraps round the table) two contiguous spans, not (2s + 1)^d separate cells. Smaller cells
(cells_per_radius 2: candidates within a (5/2)^3 r^3 box instead of 3^3 r^3) cost only more rows.
A query's radius need not be the cells': a point of small h queries few cells, one of large h
walks more rows of them (each query passes its own radius, up to the build's search radius, which
on a periodic axis is at most half the box).

The loop over the neighbours of a point xi within `radius` (no more than the build's) is
warpsph.gather.neighbour_sum, written once over these functions:

    query = cell_query(cells, xi, radius)
    for span in range(query.spans):
        slots = query_span(cells, query, span)
        for k in range(slots[0], slots[1]):
            j = cells.order[k]   # then test |separation(cells, xi, x[j])| < radius

Candidates from colliding cells (far cells sharing a bucket) are rejected by that distance test.
The grid covers the first `count` points of its position array (the gas: point masses are last).
Where the particles themselves are kept in bucket order (warpsph.ordering), order[k] is nearly k
and each span reads contiguous memory. A build also lists the points brick by brick (cells.work:
bricks of 8 x 4 x 4 buckets); the density and force passes take their points in that order, so
that the threads of a GPU block query overlapping spans.
"""

import math
from typing import Any

import numpy as np
import warp as wp

from .domain import OPEN
from .launch import launch

_MAX_CELLS = {1: 1 << 20, 2: 2048, 3: 256}


@wp.struct
class CellGrid:
    """What a neighbour loop reads: bucket starts, the sorted order, the table's shape and 1/w."""

    start: wp.array(dtype=wp.int32)
    order: wp.array(dtype=wp.int32)
    work: wp.array(dtype=wp.int32)  # thread -> point of the density and force passes, brick by brick
    shape: wp.vec3i
    inv_width: wp.vec3d  # 1/w per axis: (cells per radius)/radius, or n/size on a periodic axis
    lower: wp.vec3d  # the box's lower corner on periodic axes (cells count from it), 0 elsewhere
    period: wp.vec3d  # the box's size on periodic axes, 0 on open ones
    periodic: int  # 1 where any axis is periodic: the minimum image is taken in `separation`


def axis_cap(dim: int, count: int) -> int:
    """The most buckets along a used axis: the larger of a fixed size (256 an axis in 3D) and
    (2 count)^(1/dim), so that a large set of `count` points still finds a bucket for each occupied
    cell rather than sharing buckets among far cells."""
    return max(_MAX_CELLS[dim], int(math.ceil((2.0 * count) ** (1.0 / dim))))


def grid_shape(dim: int, extent: np.ndarray, cell_width: float, count: int = 0) -> tuple[int, int, int]:
    """Buckets per axis: enough to cover twice the extent, one on unused axes, at most axis_cap."""
    cap = axis_cap(dim, count)
    shape = [1, 1, 1]
    for axis in range(dim):
        cells = int(math.ceil(2.0 * extent[axis] / cell_width)) + 1
        shape[axis] = max(1, min(cells, cap))
    return tuple(shape)


@wp.func
def wrap(c: int, n: int):
    """c mod n in 0 ... n-1, for negative c too."""
    r = c % n
    if r < 0:
        r += n
    return r


@wp.func
def cell_index(cells: CellGrid, coordinate: Any, axis: int):
    """The (unwrapped) cell of one coordinate along `axis`."""
    c = wp.floor((wp.float64(coordinate) - cells.lower[axis]) * cells.inv_width[axis])
    return int(wp.clamp(c, wp.float64(-1.0e9), wp.float64(1.0e9)))


@wp.func
def side_cells(cells: CellGrid, radius: Any, axis: int):
    """Cells on each side of a point's own cell along `axis` that a query of `radius` must visit: at
    most the axis's buckets, which a query then covers whole (so that no radius, however large or
    not finite, overflows the integer)."""
    cells_out = wp.ceil(wp.float64(radius) * cells.inv_width[axis])
    n = cells.shape[axis]
    if not (cells_out < wp.float64(n)):  # NaN too
        return n
    return int(cells_out)


@wp.func
def nearest_image(d: Any, period: wp.float64):
    """One component of a separation moved to its nearest periodic image (period 0: an open axis)."""
    if period > wp.float64(0.0):
        length = type(d)(period)
        if d > type(d)(0.5) * length:
            return d - length
        if d < type(d)(-0.5) * length:
            return d + length
    return d


@wp.func
def separation(cells: CellGrid, xi: Any, xj: Any):
    """r_ij = x_i - x_j, on periodic axes its minimum image (|component| <= size/2; both points
    inside the box, as the drift keeps them). Every SPH pair pass takes r_ij from here."""
    d = xi - xj
    if cells.periodic != 0:
        d = type(d)(nearest_image(d[0], cells.period[0]), nearest_image(d[1], cells.period[1]),
                    nearest_image(d[2], cells.period[2]))
    return d


@wp.func
def axis_cells(n: int, s: int):
    """Distinct buckets visited along an axis of n buckets for s cells each side."""
    return wp.min(2 * s + 1, n)


@wp.struct
class CellQuery:
    """One point's query, worked out once: its first bucket along each axis and the rows to walk."""

    x_first: int
    x_last: int
    y_first: int
    z_first: int
    rows_y: int
    spans: int


@wp.func
def axis_first(c: int, n: int, s: int):
    """The first bucket visited along an axis of n buckets around cell c for s cells each side."""
    if 2 * s + 1 >= n:
        return 0
    return wrap(c - s, n)


@wp.func
def cell_query(cells: CellGrid, xi: Any, radius: Any):
    """The query of the points within `radius` of xi: (2s + 1)^2 rows (fewer where an axis is covered),
    two spans per row (the second empty unless the row wraps round the table)."""
    sx = side_cells(cells, radius, 0)
    sy = side_cells(cells, radius, 1)
    sz = side_cells(cells, radius, 2)
    nx = cells.shape[0]
    q = CellQuery()
    q.x_first = axis_first(cell_index(cells, xi[0], 0), nx, sx)
    q.x_last = q.x_first + 2 * sx
    if 2 * sx + 1 >= nx:
        q.x_last = nx - 1
    q.y_first = axis_first(cell_index(cells, xi[1], 1), cells.shape[1], sy)
    q.z_first = axis_first(cell_index(cells, xi[2], 2), cells.shape[2], sz)
    q.rows_y = axis_cells(cells.shape[1], sy)
    q.spans = 2 * q.rows_y * axis_cells(cells.shape[2], sz)
    return q


@wp.func
def same_query(cells: CellGrid, radius: Any, other: Any):
    """Whether queries of these two radii visit the same cells (in the same order)."""
    return (side_cells(cells, radius, 0) == side_cells(cells, other, 0)
            and side_cells(cells, radius, 1) == side_cells(cells, other, 1)
            and side_cells(cells, radius, 2) == side_cells(cells, other, 2))


@wp.func
def query_span(cells: CellGrid, q: CellQuery, span: int):
    """Sorted slots [begin, end) of span `span` (0 ... q.spans - 1) of query q."""
    nx = cells.shape[0]
    ny = cells.shape[1]
    nz = cells.shape[2]
    row = span / 2
    dz = row / q.rows_y
    y = q.y_first + row - dz * q.rows_y
    if y >= ny:
        y -= ny
    z = q.z_first + dz
    if z >= nz:
        z -= nz
    base = (z * ny + y) * nx
    first = q.x_first
    last = wp.min(q.x_last, nx - 1)
    if span - 2 * row == 1:
        first = 0
        last = q.x_last - nx
    if last < first:
        return wp.vec2i(0, 0)
    return wp.vec2i(cells.start[base + first], cells.start[base + last + 1])


@wp.func
def query_candidates(cells: CellGrid, xi: Any, radius: Any):
    """How many points the query of `radius` around xi visits: the candidates of its distance test."""
    query = cell_query(cells, xi, radius)
    visited = int(0)
    for span in range(query.spans):
        slots = query_span(cells, query, span)
        visited += slots[1] - slots[0]
    return visited


@wp.kernel
def _bucket_kernel(x: wp.array(dtype=Any), cells: CellGrid, keys: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32)):
    i = wp.tid()
    nx = cells.shape[0]
    ny = cells.shape[1]
    nz = cells.shape[2]
    xi = x[i]
    b = (wrap(cell_index(cells, xi[2], 2), nz) * ny + wrap(cell_index(cells, xi[1], 1), ny)) * nx \
        + wrap(cell_index(cells, xi[0], 0), nx)
    keys[i] = b
    cells.order[i] = i
    wp.atomic_add(counts, b, 1)


BRICK = wp.constant(wp.vec3i(8, 4, 4))


@wp.kernel
def _brick_kernel(cells: CellGrid, keys: wp.array(dtype=wp.int32), work: wp.array(dtype=wp.int32)):
    """Sorted slot k's bucket key replaced by its brick key: bricks of 8 x 4 x 4 buckets in row
    order, the buckets row by row within one; the density and force passes take their particles in
    that order (cells.work), so that the threads of a block share a compact neighbourhood."""
    k = wp.tid()
    nx = cells.shape[0]
    ny = cells.shape[1]
    nz = cells.shape[2]
    b = keys[k]
    x = b % nx
    y = (b / nx) % ny
    z = b / (nx * ny)
    nbx = (nx + BRICK[0] - 1) / BRICK[0]
    nby = (ny + BRICK[1] - 1) / BRICK[1]
    brick = ((z / BRICK[2]) * nby + y / BRICK[1]) * nbx + x / BRICK[0]
    inner = ((z % BRICK[2]) * BRICK[1] + y % BRICK[1]) * BRICK[0] + x % BRICK[0]
    keys[k] = brick * (BRICK[0] * BRICK[1] * BRICK[2]) + inner
    work[k] = cells.order[k]


class NeighbourGrid:
    """The cell list of the first `count` points of one position array, rebuilt each step."""

    def __init__(self, positions: wp.array, dim: int, search_radius: float, shape=None, count=None,
                 cells_per_radius: int = 2, domain=OPEN, cell_radius=None):
        """`shape` restores a grid's shape (restarts); by default it follows the points' extent, and
        on the periodic axes of `domain` (warpsph.domain) it is the box's cells. `count` defaults to
        every point; `cells_per_radius` (1 or more; scenes allow 1-4) sets the cell width, that
        many cells across `cell_radius` (default: the search radius)."""
        if cells_per_radius < 1:
            raise ValueError(f"cells_per_radius {cells_per_radius} is not allowed; allowed: 1, 2, 3, ...")
        self.positions = positions
        self.count = len(positions) if count is None else int(count)
        self.cells_per_radius = int(cells_per_radius)
        cell_radius = cell_radius or search_radius
        if shape is None:
            points = positions.numpy()[: self.count]
            extent = points.max(axis=0) - points.min(axis=0) if self.count else np.zeros(3)
            shape = domain.grid_shape(grid_shape(dim, extent, cell_radius / self.cells_per_radius, self.count),
                                      cell_radius, self.cells_per_radius)
        self.domain = domain
        self.shape = tuple(int(n) for n in shape)
        device = positions.device
        buckets = self.shape[0] * self.shape[1] * self.shape[2]
        self._keys = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        self._counts = wp.zeros(buckets + 1, dtype=wp.int32, device=device)
        self._key_bits = max(1, int(buckets).bit_length())
        self.cells = CellGrid()
        self.cells.start = wp.zeros(buckets + 1, dtype=wp.int32, device=device)
        self.cells.order = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        self.cells.work = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        nb = [(self.shape[0] + 7) // 8, (self.shape[1] + 3) // 4, (self.shape[2] + 3) // 4]
        self._brick_bits = max(1, int(nb[0] * nb[1] * nb[2] * 128).bit_length())
        self.cells.shape = wp.vec3i(*self.shape)
        self.cells.lower = wp.vec3d(*domain.lower)
        self.cells.period = wp.vec3d(*domain.size)
        self.cells.periodic = int(domain.is_periodic)
        self.radius = search_radius
        self.cell_radius = cell_radius

    @property
    def order(self) -> wp.array:
        """Sorted slot -> point index, for the first `count` slots."""
        return self.cells.order[: self.count]

    def build(self, search_radius: float, cell_radius=None) -> None:
        """Sort the points by bucket for queries of radius up to `search_radius`, the cells sized for
        `cell_radius` (default: the search radius; on periodic axes the shape's cells of the box)."""
        self.domain.check_radius(search_radius)
        self.radius = search_radius
        self.cell_radius = cell_radius or search_radius
        self.cells.inv_width = self.domain.inverse_widths(self.shape, self.cell_radius, self.cells_per_radius)
        self._counts.zero_()
        if self.count:
            launch(_bucket_kernel, dim=self.count, device=self.positions.device,
                   inputs=[self.positions, self.cells, self._keys, self._counts])
            wp.utils.radix_sort_pairs(self._keys, self.cells.order, self.count, end_bit=self._key_bits)
            launch(_brick_kernel, dim=self.count, device=self.positions.device,
                   inputs=[self.cells, self._keys, self.cells.work])
            wp.utils.radix_sort_pairs(self._keys, self.cells.work, self.count, end_bit=self._brick_bits)
        wp.utils.array_scan(self._counts, self.cells.start, inclusive=False)
