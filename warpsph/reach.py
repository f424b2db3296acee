"""Each particle's search reach, for the pair passes of particles of unequal h.

A pair pass whose pair needs both smoothing lengths (the force of the adiabatic gas, (2.19)-(2.23)
of the pressure force, the density (4.5) and smoothed velocity (A11) that spread j's mass with h_j,
the block steps' limiter) sums over the j with |r_ij| < q_max max(h_i, h_j). A query of radius
q_max h_max finds them all, but visits every candidate of the largest sphere for every particle.
The reach

    H_i = max{h_j : |r_ij| < q_max h_j}         (i lies in j's sphere; H_i >= h_i, j = i included)

is enough: either h_j <= h_i <= H_i, or i lies in j's sphere and h_j <= H_i, so every such j lies
within q_max H_i of i. `SearchReach.compute` finds H_i with one gather pass: thread j loops over
the i within its own q_max h_j and raises reach[i] to h_j by wp.atomic_max. A maximum does not
depend on the order of the updates, so the result is the same on every device and every run. The
pass runs over every gas particle with the h it has (individual time steps: the inactive ones'
too; the domain split: the owned particles and their ghosts, whose spheres reach the owned ones),
as one launch; on the CPU's threads (Warp's CPU atomics are plain read-modify-writes, not atomic
between launches from two threads) each thread's part raises an array of its own, and the arrays
are then combined by their maximum (raised_in_parts). Where the rule 'adaptive' solves every gas
particle on one rank, its h solve raises the reach itself, at each particle's solved h over the
same sphere, in place of this pass (physics/adaptive_h.py; the result is the pass's exactly). The test "i lies in j's sphere" is the neighbour loop's own,
|r_ij|^2 < (q_max h_j)^2.

A pass queries particle i with `query_radius`: q_max H_i, formed in float64 and rounded once to
the particles' precision, as the host forms q_max h_max, and with `own_radius`, q_max h_i, as the
floor of each level's radius on the grid of h levels (neighbors.level_radius: level g is queried
within max(q_max h_i, q_max h_max(g)), at most q_max H_i, and not at all where every h of it lies
beyond H_i). The pairs it finds are those of the q_max h_max query; the order in which it visits
them, level by level and within a level in the order of slots, differs from that query's, so the
sums differ from its sums by rounding (measured 5e-16 of the largest force on the Evrard sphere,
tests/test_reach.py). Where every h is equal, the grid has one level, H_i = h, and the radius is
the h_max query's bit for bit; the rules with one h for all (global, gravitational) skip the pass,
build a grid of one level and query with q_max h as before. A pair of two spheres just touching at
rounding level (|r_ij| within an ulp of q_max h_j) may fall on either side of the loop's test and
the kernel's q < q_max alike; the kernels vanish there.

The cells: the grid of h levels sizes each level's cells for its own h on the device at each build
(warpsph/neighbors.py); its table's shape is set once, when the Step is made, for cells of
`cell_radius`, q_max times the median h of the gas. The re-sort and the h solve build the same grid
as one level of cells of the median h of the last build (NeighbourGrid.build's by_h): an order that
depends on the positions alone, and an h solve whose sums depend on the state alone, so that a
restart, which has the snapshot's median, repeats them bit for bit. The median is an element of h
(a sort of h on the device, one value read back), so with every h equal it is that h, and the
cells are the h_max grid's exactly.
"""

from typing import Any

import warp as wp

from .gather import neighbour_sum
from .launch import cpu_parts, every, launch, loaded, run_parts
from .neighbors import CellGrid


@wp.func
def search_radius(q_max: wp.float64, h: Any):
    """q_max h in float64, rounded once to h's precision (the host's s(q_max h) bit for bit)."""
    return type(h)(q_max * wp.float64(h))


@wp.func
def query_radius(reach: wp.array(dtype=Any), i: int, q_max: wp.float64, radius: Any):
    """The radius to query particle i with: q_max H_i where the reach is given (a non-empty
    array), else `radius` (q_max h_max)."""
    if reach.shape[0] > 0:
        return type(radius)(search_radius(q_max, reach[i]))
    return radius


@wp.func
def own_radius(reach: wp.array(dtype=Any), i: int, q_max: wp.float64, h: Any, radius: Any):
    """The radius of a pass that needs h_i alone (a gather: div v and curl v): q_max h_i where the
    reach is given (h varies), else `radius` (q_max h, every h equal)."""
    if reach.shape[0] > 0:
        return type(radius)(search_radius(q_max, h))
    return radius


@wp.func
def reach_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Candidate j lies in the sphere of the thread's particle i (own = h_i): reach[j] raised to h_i."""
    wp.atomic_max(data, j, own)
    return acc


reach_sum = neighbour_sum(reach_pair)


@wp.kernel
def reach_kernel(cells: CellGrid, x: wp.array(dtype=Any), h: wp.array(dtype=Any), q_max: wp.float64,
                 reach: wp.array(dtype=Any), sources: wp.array(dtype=wp.int32)):
    """Thread t, particle j = sources[t] (t for an empty list): reach[i] = max(reach[i], h_j) for
    every i within q_max h_j of j."""
    j = wp.tid()
    if sources.shape[0] > 0:
        j = sources[j]
    hj = h[j]
    radius = search_radius(q_max, hj)
    reach_sum(cells, x, x[j], radius, radius, reach, hj, j, int(0))


@wp.kernel
def _raise_kernel(reach: wp.array(dtype=Any), part: wp.array(dtype=Any)):
    i = wp.tid()
    reach[i] = wp.max(reach[i], part[i])


@wp.kernel
def _copy_kernel(h: wp.array(dtype=Any), keys: wp.array(dtype=Any), values: wp.array(dtype=wp.int32)):
    i = wp.tid()
    keys[i] = h[i]
    values[i] = i


_EMPTY = {}


def no_reach(particles) -> wp.array:
    """The empty array a pass reads as 'no reach: query with q_max h_max'."""
    key = (str(particles.device), particles.scalar)
    if key not in _EMPTY:
        _EMPTY[key] = wp.empty(0, dtype=particles.scalar, device=particles.device)
    return _EMPTY[key]


class SearchReach:
    """The reach H_i of the gas of one Particles set (module docstring) and the median-h cell size;
    `h_fixed`: h never changes (rule 'fixed'), so the median is taken once, and a captured step
    (step_graph.py) reads nothing back."""

    def __init__(self, particles, q_max: float, h_fixed: bool = False):
        self.particles, self.q_max = particles, float(q_max)
        self._fixed_radius = None
        n = max(particles.gas_count, 1)
        self.reach = wp.zeros(n, dtype=particles.scalar, device=particles.device)
        self._keys = wp.zeros(2 * n, dtype=particles.scalar, device=particles.device)
        self._values = wp.zeros(2 * n, dtype=wp.int32, device=particles.device)
        self._parts = []  # a reach array per further CPU thread
        if h_fixed:
            self._fixed_radius = self.cell_radius()

    def cell_radius(self) -> float:
        """q_max times the median h of the gas (the upper median for an even count): the radius the
        grid's cells are sized for."""
        if self._fixed_radius is not None:
            return self._fixed_radius
        p = self.particles
        n = p.gas_count
        if n == 0:
            return 0.0
        launch(_copy_kernel, dim=n, device=p.device, inputs=[p.smoothing_length, self._keys, self._values])
        wp.utils.radix_sort_pairs(self._keys, self._values, n)
        return self.q_max * float(self._keys[n // 2: n // 2 + 1].numpy()[0])

    def compute(self, grid) -> wp.array:
        """H_i of every gas particle at the present positions and h (`grid` built over them, for
        queries up to q_max h_max); returns the reach array.

        One launch over every particle j; on a CPU with [run] cpu_threads > 1 the j are split in
        parts launched at once from threads (raised_in_parts)."""
        p = self.particles
        inputs = [grid.cells, p.position, p.smoothing_length, wp.float64(self.q_max)]
        return self.raised_in_parts(reach_kernel, lambda target, sources: [*inputs, target, sources])

    def raised_in_parts(self, kernel, inputs) -> wp.array:
        """The reach raised, from zero, by a launch of `kernel` with inputs(target, sources) over
        every gas particle j (sources: int32 indices of them; the empty list: all), which raises
        target[i] to h_j for each i in j's sphere. On a CPU with [run] cpu_threads > 1 the sources
        are split in parts launched at once from threads, each part raising its own array (no
        update shared between threads: Warp's CPU atomics are not atomic between launches), and
        the arrays are then combined by their maximum, the one launch's result bit for bit."""
        p, n = self.particles, self.particles.gas_count
        self.reach.zero_()
        parts = cpu_parts(n, None, p.device)
        if parts is None or not loaded(kernel, inputs(self.reach, parts[0])):  # the first launch alone: it loads the module
            if n:
                launch(kernel, dim=n, device=p.device, inputs=inputs(self.reach, every(None, p.device)))
            return self.reach
        while len(self._parts) < len(parts) - 1:
            self._parts.append(wp.zeros_like(self.reach))
        targets = [self.reach, *self._parts[: len(parts) - 1]]
        for target in targets[1:]:
            target.zero_()
        run_parts([lambda part=part, target=target: launch(kernel, len(part), inputs(target, part), p.device)
                   for part, target in zip(parts, targets)])
        for target in targets[1:]:
            launch(_raise_kernel, dim=n, device=p.device, inputs=[self.reach, target])
        return self.reach
