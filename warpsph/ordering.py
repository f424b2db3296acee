"""Spatial ordering of particles: the gas sorted into the neighbour grid's bucket order every few steps.

After a sort, the particles of one row of cells sit side by side in memory, so each span of a
neighbour query (warpsph.neighbors) reads one contiguous block of every array: the cell-ordered,
struct-of-arrays layout (tools/BENCH_NOTES.md). Between sorts the particles drift a little and the grid's order
stays close to the identity. Point masses stay last. The order depends only on the positions (a
stable sort), so runs and restarts stay deterministic; ids travel with the particles.
"""

import numpy as np
import warp as wp

from .state import reorder


class CellOrder:
    """Re-orders one Particles set by the bucket order of `grid` (built over its gas)."""

    def __init__(self, particles, grid):
        self.particles = particles
        self.grid = grid
        self.order = wp.array(np.arange(particles.count, dtype=np.int32), device=particles.device)

    def apply(self) -> None:
        """Sort the gas particles by the bucket of their present position (grid at its last radius and
        cells; a grid of h levels as one level of them, so that the order depends on the positions
        alone, and a restart's re-sort of a sorted state leaves it as it is)."""
        self.grid.build(self.grid.radius, self.grid.cell_radius, by_h=False)
        wp.copy(self.order, self.grid.order, count=self.particles.gas_count)
        reorder(self.particles, self.order)
