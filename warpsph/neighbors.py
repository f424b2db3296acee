"""Cell-list neighbour search: particles sorted by hashed cell, queried row by row.

Space is cut into cubic cells of width w = (cell radius) / `cells_per_radius`, the cell radius being
the search radius of the build (the largest query's, q_max h_max) or a smaller length the grid is
given; cell (cx, cy, cz) goes to bucket ((cz mod nz) ny + (cy mod ny)) nx + (cx mod nx) of a table
of shape (nx, ny, nz), fixed when the grid is made from the particles' extent (one bucket on the
unused axes of 1D and 2D data, so that occupied cells do not collide). On a periodic axis of the
domain (warpsph.domain) the cells tile the box instead: n of width size/n, counted from its lower
corner, so that the table's wrap-around along that axis is the box's, and `separation` takes the
minimum image. A build sorts the particles by bucket (a stable radix sort: the order, hence every
sum, depends only on the positions) and counts them per bucket; an exclusive prefix sum of the
counts gives `start[b]`, the first sorted slot of bucket b, for every bucket, empty or not, with
start[nx ny nz] = count.

Where h varies, the grid is one of h levels (NeighbourGrid's docstring): the points grouped by h in
powers of two, each level a table of its own (its buckets follow the previous level's in `start`,
and its points the previous level's in the sorted order), with cells for its own h; a query walks
each level in turn, as below, with that level's radius (level_radius).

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

    for level in range(cells.levels):
        r = level_radius(cells, level, radius, floor)
        query = cell_query(cells, level, xi, r)
        for span in range(query.spans):
            slots = query_span(cells, query, span)
            for k in range(slots[0], slots[1]):
                j = cells.order[k]   # then test |separation(cells, xi, x[j])| < r

A build also records each level's occupied cells, the lowest and highest (unwrapped) cell of its
points along each axis, and a query walks only the rows along y and z whose buckets can hold them
(occupied_rows): the rows it leaves out are empty for that level, so it reads the same slots in
the same order, every sum to the bit, without walking them. Where h spans decades (a collapse's
core and halo), a halo point's query of the core's fine level would otherwise walk its whole
sphere's rows of the core's small cells, up to the table's, to find the core's few.
Candidates from colliding cells (far cells sharing a bucket) are rejected by that distance test.
The grid covers the first `count` points of its position array (the gas: point masses are last).
Where the particles themselves are kept in bucket order (warpsph.ordering), order[k] is nearly k
and each span reads contiguous memory. A build also lists the points brick by brick (cells.work:
bricks of 8 x 4 x 4 buckets, level by level); the density and force passes take their points in
that order, so that the threads of a GPU block query overlapping spans.
"""

import math
from typing import Any

import numpy as np
import warp as wp

from .domain import OPEN
from .launch import launch

_MAX_CELLS = {1: 1 << 20, 2: 2048, 3: 256}
MAX_LEVELS = 8  # h levels of a grid of unequal h: h_min to 2^8 h_min, the last taking all above
FULL_LEVELS = 3  # the levels whose tables have the whole shape (level_shapes)


@wp.struct
class CellGrid:
    """What a neighbour loop reads: bucket starts, the sorted order, the levels' tables and widths."""

    start: wp.array(dtype=wp.int32)
    order: wp.array(dtype=wp.int32)
    work: wp.array(dtype=wp.int32)  # thread -> point of the density and force passes, brick by brick
    shape: wp.vec3i  # level 0's buckets per axis
    inv_width: wp.vec3d  # 1/w per axis of a grid of one level: (cells per radius)/radius, or n/size on a periodic axis
    lower: wp.vec3d  # the box's lower corner on periodic axes (cells count from it), 0 elsewhere
    period: wp.vec3d  # the box's size on periodic axes, 0 on open ones
    periodic: int  # 1 where any axis is periodic: the minimum image is taken in `separation`
    levels: int  # 1, or MAX_LEVELS for a grid of h levels
    level_shape: wp.array(dtype=wp.vec3i)  # buckets per axis of each level
    level_offset: wp.array(dtype=wp.int32)  # each level's first bucket; [levels]: the buckets in all
    level_h: wp.array(dtype=wp.float64)  # h levels: [0] the smallest h, [1 + g] level g's largest (0: empty)
    cells_per_radius: wp.float64  # h levels: open axes' 1/w = cells_per_radius / (q_max h_max(g))
    q_max: wp.float64  # h levels: the kernel's cut, for each level's radius q_max h_max(g)
    occupied: wp.array(dtype=wp.int32)  # level g's points' cells (unwrapped): [6g + a] lowest, [6g + 3 + a] highest on axis a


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
def cell_index(cells: CellGrid, inv_width: wp.vec3d, coordinate: Any, axis: int):
    """The (unwrapped) cell of one coordinate along `axis`, for cells of 1/w = inv_width."""
    c = wp.floor((wp.float64(coordinate) - cells.lower[axis]) * inv_width[axis])
    return int(wp.clamp(c, wp.float64(-1.0e9), wp.float64(1.0e9)))


@wp.func
def side_cells(inv_width: wp.vec3d, n: int, radius: Any, axis: int):
    """Cells on each side of a point's own cell along `axis` that a query of `radius` must visit: at
    most the axis's n buckets, which a query then covers whole (so that no radius, however large or
    not finite, overflows the integer)."""
    cells_out = wp.ceil(wp.float64(radius) * inv_width[axis])
    if not (cells_out < wp.float64(n)):  # NaN too
        return n
    return int(cells_out)


@wp.func
def level_inv_width(cells: CellGrid, level: int):
    """1/w per axis of level `level`'s cells: the grid's own for a grid of one level; for h levels,
    cells for the level's largest h, q_max h_max(g), on open axes (a query of the level's h then
    walks 3 to 5 rows a side: fewer rows than cells for its smallest h and more candidates,
    measured the faster; formed as the host forms a one-level grid's, so that with every h equal
    the cells are its cells to the bit), the level's n_g cells across the box on periodic ones."""
    if cells.level_h.shape[0] == 0:
        return cells.inv_width
    open_axis = cells.cells_per_radius / (cells.q_max * cells.level_h[1 + level])
    shape = cells.level_shape[level]
    inv = wp.vec3d(open_axis, open_axis, open_axis)
    for axis in range(3):
        if cells.period[axis] > wp.float64(0.0):
            inv[axis] = wp.float64(shape[axis]) / cells.period[axis]
    return inv


@wp.func
def h_level(cells: CellGrid, h: wp.float64):
    """The level of a point of smoothing length h: g with h_min 2^g <= h < h_min 2^(g+1), the last
    level for all above it (doublings, exact in floating point: the same level on every device)."""
    g = int(0)
    bound = cells.level_h[0] * wp.float64(2.0)
    while g < cells.levels - 1 and h >= bound:
        bound = bound * wp.float64(2.0)
        g += 1
    return g


@wp.func
def level_radius(cells: CellGrid, level: int, radius: Any, floor: Any):
    """The radius a pair pass (floor = q_max h_i < radius = q_max H_i, the reach's) queries level
    `level` with: `radius` cut to max(floor, q_max h_max(level)), beyond both of which neither
    kernel reaches; 0 (skip it) for a level whose every h lies beyond the reach H_i, none of whose
    spheres therefore holds i (so that none of its points within q_max h_i can be, each having
    h_j > h_i). A gather (floor = radius), a grid of one level: `radius`; an empty level: 0."""
    if cells.level_h.shape[0] == 0:
        return radius
    top = cells.level_h[1 + level]
    if top <= wp.float64(0.0):
        return radius - radius
    if floor < radius:
        low = cells.level_h[0]
        for _g in range(level):
            low = low * wp.float64(2.0)
        if type(radius)(cells.q_max * low) > radius:
            return radius - radius
    return wp.min(radius, wp.max(floor, type(radius)(cells.q_max * top)))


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
    """One point's query of one level, worked out once: the level's table, its first bucket along
    each axis and the rows to walk."""

    base: int
    shape: wp.vec3i
    x_first: int
    x_last: int
    y_first: int
    z_first: int
    y_rows: wp.vec3i  # occupied_rows along y: (lead, resume, rows)
    z_rows: wp.vec3i
    spans: int


@wp.func
def axis_first(c: int, n: int, s: int):
    """The first bucket visited along an axis of n buckets around cell c for s cells each side."""
    if 2 * s + 1 >= n:
        return 0
    return wrap(c - s, n)


@wp.func
def occupied_rows(first: int, visited: int, lowest: int, highest: int, n: int):
    """Which of the `visited` buckets first, first + 1, ... (mod n) along an axis of n buckets can
    hold points of a level whose points lie in cells lowest ... highest (unwrapped): those whose
    residues are theirs. As (lead, resume, rows): the first `lead` of them, then from the
    `resume`-th on, `rows` in all, in the order they are visited (every one where the level's
    cells cover the axis). The buckets left out are empty for that level, so a query reads the
    same slots in the same order without them: only fewer empty rows."""
    length = highest - lowest + 1
    if length >= n:
        return wp.vec3i(visited, 0, visited)
    if length <= 0:
        return wp.vec3i(0, 0, 0)
    resume = wrap(lowest - first, n)
    lead = wp.clamp(resume + length - n, 0, visited)
    rest = int(0)
    if resume < visited:
        rest = wp.min(resume + length, visited) - resume
    return wp.vec3i(lead, resume, lead + rest)


@wp.func
def visited_row(rows: wp.vec3i, row: int):
    """The offset from the first bucket of the `row`-th row kept by occupied_rows."""
    if row < rows[0]:
        return row
    return rows[1] + row - rows[0]


@wp.func
def cell_query(cells: CellGrid, level: int, xi: Any, radius: Any):
    """The query of level `level`'s points within `radius` of xi: (2s + 1)^2 rows (fewer where an
    axis is covered), two spans per row (the second empty unless the row wraps round the table);
    of them only the rows along y and z whose buckets can hold the level's points (occupied_rows:
    a halo point's query of a dense core's fine level walks the core's rows, not its own sphere's)."""
    inv = level_inv_width(cells, level)
    shape = cells.level_shape[level]
    sx = side_cells(inv, shape[0], radius, 0)
    sy = side_cells(inv, shape[1], radius, 1)
    sz = side_cells(inv, shape[2], radius, 2)
    nx = shape[0]
    q = CellQuery()
    q.base = cells.level_offset[level]
    q.shape = shape
    q.x_first = axis_first(cell_index(cells, inv, xi[0], 0), nx, sx)
    q.x_last = q.x_first + 2 * sx
    if 2 * sx + 1 >= nx:
        q.x_last = nx - 1
    q.y_first = axis_first(cell_index(cells, inv, xi[1], 1), shape[1], sy)
    q.z_first = axis_first(cell_index(cells, inv, xi[2], 2), shape[2], sz)
    o = 6 * level
    q.y_rows = occupied_rows(q.y_first, axis_cells(shape[1], sy), cells.occupied[o + 1], cells.occupied[o + 4], shape[1])
    q.z_rows = occupied_rows(q.z_first, axis_cells(shape[2], sz), cells.occupied[o + 2], cells.occupied[o + 5], shape[2])
    q.spans = 2 * q.y_rows[2] * q.z_rows[2]
    return q


@wp.func
def same_query(cells: CellGrid, radius: Any, other: Any):
    """Whether queries of these two radii visit the same cells (in the same order) on every level."""
    different = int(0)
    for level in range(cells.levels):
        inv = level_inv_width(cells, level)
        shape = cells.level_shape[level]
        for axis in range(3):
            if side_cells(inv, shape[axis], radius, axis) != side_cells(inv, shape[axis], other, axis):
                different = 1
    return different == 0


@wp.func
def query_span(cells: CellGrid, q: CellQuery, span: int):
    """Sorted slots [begin, end) of span `span` (0 ... q.spans - 1) of query q."""
    nx = q.shape[0]
    ny = q.shape[1]
    nz = q.shape[2]
    row = span / 2
    dz = row / q.y_rows[2]
    y = q.y_first + visited_row(q.y_rows, row - dz * q.y_rows[2])
    if y >= ny:
        y -= ny
    z = q.z_first + visited_row(q.z_rows, dz)
    if z >= nz:
        z -= nz
    base = q.base + (z * ny + y) * nx
    first = q.x_first
    last = wp.min(q.x_last, nx - 1)
    if span - 2 * row == 1:
        first = 0
        last = q.x_last - nx
    if last < first:
        return wp.vec2i(0, 0)
    return wp.vec2i(cells.start[base + first], cells.start[base + last + 1])


@wp.func
def query_candidates(cells: CellGrid, xi: Any, radius: Any, floor: Any):
    """How many points the query of `radius` around xi visits (a pair pass's: `floor` = q_max h_i;
    a gather's: floor = radius): the candidates of its distance test, over every level."""
    visited = int(0)
    for level in range(cells.levels):
        r = level_radius(cells, level, radius, floor)
        if r > radius - radius:
            query = cell_query(cells, level, xi, r)
            for span in range(query.spans):
                slots = query_span(cells, query, span)
                visited += slots[1] - slots[0]
    return visited


@wp.kernel
def _level_init_kernel(level_h: wp.array(dtype=wp.float64)):
    g = wp.tid()
    if g == 0:
        level_h[g] = wp.float64(1.0e300)
    else:
        level_h[g] = wp.float64(0.0)


@wp.kernel
def _smallest_h_kernel(h: wp.array(dtype=Any), level_h: wp.array(dtype=wp.float64)):
    wp.atomic_min(level_h, 0, wp.float64(h[wp.tid()]))


@wp.kernel
def _largest_h_kernel(h: wp.array(dtype=Any), cells: CellGrid):
    """The largest h of point i's level raised to h_i (a maximum: the same whatever the order)."""
    hi = wp.float64(h[wp.tid()])
    wp.atomic_max(cells.level_h, 1 + h_level(cells, hi), hi)


@wp.kernel
def _occupied_init_kernel(occupied: wp.array(dtype=wp.int32)):
    """Every level empty: lowest cells above highest."""
    k = wp.tid()
    if k % 6 < 3:
        occupied[k] = 1 << 30
    else:
        occupied[k] = -(1 << 30)


@wp.kernel
def _bucket_kernel(x: wp.array(dtype=Any), h: wp.array(dtype=Any), cells: CellGrid, keys: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32)):
    """Point i's key: its level's first bucket plus its bucket there; its cell widens its level's
    occupied cells (cells.occupied: extremes, the same whatever the order; a read that is stale
    is never below the minimum nor above the maximum, so no widening is missed)."""
    i = wp.tid()
    level = int(0)
    if cells.level_h.shape[0] > 0:
        level = h_level(cells, wp.float64(h[i]))
    inv = level_inv_width(cells, level)
    shape = cells.level_shape[level]
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    xi = x[i]
    c = wp.vec3i(cell_index(cells, inv, xi[0], 0), cell_index(cells, inv, xi[1], 1), cell_index(cells, inv, xi[2], 2))
    for axis in range(3):  # an atomic only where a read says it may widen: few, not one a point on six addresses
        if c[axis] < cells.occupied[6 * level + axis]:
            wp.atomic_min(cells.occupied, 6 * level + axis, c[axis])
        if c[axis] > cells.occupied[6 * level + 3 + axis]:
            wp.atomic_max(cells.occupied, 6 * level + 3 + axis, c[axis])
    b = (wrap(c[2], nz) * ny + wrap(c[1], ny)) * nx + wrap(c[0], nx)
    keys[i] = cells.level_offset[level] + b
    cells.order[i] = i
    wp.atomic_add(counts, cells.level_offset[level] + b, 1)


BRICK = wp.constant(wp.vec3i(8, 4, 4))


@wp.kernel
def _brick_kernel(cells: CellGrid, keys: wp.array(dtype=wp.int32), work: wp.array(dtype=wp.int32), bricks: int):
    """Sorted slot k's bucket key replaced by its brick key: per level, bricks of 8 x 4 x 4 buckets
    in row order, the buckets row by row within one (`bricks`: level 0's count, the most of any
    level); the density and force passes take their particles in that order (cells.work), so that
    the threads of a block share a compact neighbourhood."""
    k = wp.tid()
    key = keys[k]
    level = int(0)
    while level < cells.levels - 1 and key >= cells.level_offset[level + 1]:
        level += 1
    shape = cells.level_shape[level]
    nx = shape[0]
    ny = shape[1]
    b = key - cells.level_offset[level]
    x = b % nx
    y = (b / nx) % ny
    z = b / (nx * ny)
    nbx = (nx + BRICK[0] - 1) / BRICK[0]
    nby = (ny + BRICK[1] - 1) / BRICK[1]
    brick = ((z / BRICK[2]) * nby + y / BRICK[1]) * nbx + x / BRICK[0]
    inner = ((z % BRICK[2]) * BRICK[1] + y % BRICK[1]) * BRICK[0] + x % BRICK[0]
    keys[k] = ((level * bricks + brick) * (BRICK[0] * BRICK[1] * BRICK[2])) + inner
    work[k] = cells.order[k]


def level_shapes(shape, levels: int) -> list[tuple[int, int, int]]:
    """Buckets per axis of each level: `shape` (sized for the median h's cells) for the first
    FULL_LEVELS levels, whose cells, for the smallest h, are finer than those; above them each level
    halves the one below on every used axis (its cells twice as wide), at least 1."""
    return [tuple(max(1, n >> max(0, g - FULL_LEVELS + 1)) if n > 1 else 1 for n in shape) for g in range(levels)]


class NeighbourGrid:
    """The cell list of the first `count` points of one position array, rebuilt each step.

    With `smoothing_length` (the points' h, which varies) the grid is one of h levels: the points
    are grouped by h in powers of two above the smallest, h_min 2^g <= h < h_min 2^(g+1) (the last
    of MAX_LEVELS levels taking all above), each level a table of its own with cells for its own h
    (open axes: q_max h_max(g) / cells_per_radius wide, h_max(g) the level's largest h, which a
    build records first; periodic ones: level 0's cells doubled g times). A gather of radius q_max h_i visits every
    level's cells within it: the small-h points' few candidates near them in their own fine cells,
    the large-h points' few in their own coarse ones. A pair pass (pairs within q_max max(h_i, h_j))
    queries level g with q_max max(h_i, h_max(g)) (neighbors.level_radius): the wide spheres of a
    few large-h points no longer make every point near them query their whole radius through the
    dense small-h points (Phantom's tree does the same with each node's h_max). Within one level a
    query visits its cells as a grid of one level does; the levels are visited in order, so the
    sums' order, and with it every sum, depends on the positions and h alone."""

    def __init__(self, positions: wp.array, dim: int, search_radius: float, shape=None, count=None,
                 cells_per_radius: int = 2, domain=OPEN, cell_radius=None, smoothing_length=None, q_max=None):
        """`shape` restores a grid's shape (restarts); by default it follows the points' extent, and
        on the periodic axes of `domain` (warpsph.domain) it is the box's cells. `count` defaults to
        every point; `cells_per_radius` (1 or more; scenes allow 1-4) sets the cell width, that
        many cells across `cell_radius` (default: the search radius). `smoothing_length` and
        `q_max` (the kernel's cut) make a grid of h levels (class docstring), whose level 0 has
        `shape`: sized for `cell_radius` from the extent."""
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
        levels = MAX_LEVELS if smoothing_length is not None else 1
        shapes = level_shapes(self.shape, levels)
        offsets = np.concatenate([[0], np.cumsum([a * b * c for a, b, c in shapes])]).astype(np.int32)
        buckets = int(offsets[-1])
        self._keys = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        self._counts = wp.zeros(buckets + 1, dtype=wp.int32, device=device)
        self._key_bits = max(1, int(buckets).bit_length())
        self.cells = CellGrid()
        self.cells.start = wp.zeros(buckets + 1, dtype=wp.int32, device=device)
        self.cells.order = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        self.cells.work = wp.zeros(2 * max(self.count, 1), dtype=wp.int32, device=device)
        self._bricks = ((self.shape[0] + 7) // 8) * ((self.shape[1] + 3) // 4) * ((self.shape[2] + 3) // 4)
        self._brick_bits = max(1, int(levels * self._bricks * 128).bit_length())
        self.cells.shape = wp.vec3i(*self.shape)
        self.cells.lower = wp.vec3d(*domain.lower)
        self.cells.period = wp.vec3d(*domain.size)
        self.cells.periodic = int(domain.is_periodic)
        self.cells.levels = levels
        self.cells.level_shape = wp.array(np.array(shapes, dtype=np.int32), dtype=wp.vec3i, device=device)
        self.cells.level_offset = wp.array(offsets, dtype=wp.int32, device=device)
        self._level_h = wp.zeros(levels + 1 if levels > 1 else 0, dtype=wp.float64, device=device)  # empty: one level
        self._one_level = wp.zeros(0, dtype=wp.float64, device=device)
        self.cells.level_h = self._level_h
        self.cells.cells_per_radius = wp.float64(self.cells_per_radius)
        self.cells.q_max = wp.float64(q_max or 0.0)
        self.cells.occupied = wp.zeros(6 * levels, dtype=wp.int32, device=device)
        scalar = wp.float32 if positions.dtype == wp.vec3f else wp.float64
        self._h = smoothing_length if smoothing_length is not None else wp.empty(0, dtype=scalar, device=device)
        self.radius = search_radius
        self.cell_radius = cell_radius

    @property
    def order(self) -> wp.array:
        """Sorted slot -> point index, for the first `count` slots."""
        return self.cells.order[: self.count]

    def build(self, search_radius: float, cell_radius=None, by_h: bool = True) -> None:
        """Sort the points by bucket for queries of radius up to `search_radius`, the cells sized for
        `cell_radius` (default: the search radius; on periodic axes the shape's cells of the box;
        a grid of h levels sizes each level's cells for its h, on the device). `by_h` False: a grid
        of h levels built as one level of those cells, its order a function of the positions alone
        (the re-sort's, warpsph.ordering)."""
        self.domain.check_radius(search_radius)
        self.radius = search_radius
        self.cell_radius = cell_radius or search_radius
        self.cells.inv_width = self.domain.inverse_widths(self.shape, self.cell_radius, self.cells_per_radius)
        self._counts.zero_()
        device = self.positions.device
        levels = by_h and len(self._level_h) > 0
        self.cells.level_h = self._level_h if levels else self._one_level
        self.cells.levels = MAX_LEVELS if levels else 1
        if levels:
            launch(_level_init_kernel, dim=self.cells.levels + 1, device=device, inputs=[self.cells.level_h])
            if self.count:
                launch(_smallest_h_kernel, dim=self.count, device=device, inputs=[self._h, self.cells.level_h])
                launch(_largest_h_kernel, dim=self.count, device=device, inputs=[self._h, self.cells])
        launch(_occupied_init_kernel, dim=len(self.cells.occupied), device=device, inputs=[self.cells.occupied])
        if self.count:
            launch(_bucket_kernel, dim=self.count, device=device,
                   inputs=[self.positions, self._h, self.cells, self._keys, self._counts])
            wp.utils.radix_sort_pairs(self._keys, self.cells.order, self.count, end_bit=self._key_bits)
            launch(_brick_kernel, dim=self.count, device=device,
                   inputs=[self.cells, self._keys, self.cells.work, self._bricks])
            wp.utils.radix_sort_pairs(self._keys, self.cells.work, self.count, end_bit=self._brick_bits)
        wp.utils.array_scan(self._counts, self.cells.start, inclusive=False)
