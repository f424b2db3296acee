"""The domain of a run: open (the default) or periodic on any subset of the axes of a box.

An open axis is unbounded: the neighbour grid hashes its cells into a table (warpsph.neighbors)
and walls, where a scene wants them, are fixed particles (the builders' `fixed_per_side`). A
periodic axis has a box, lower corner `lower` and size L: the grid's buckets along it are the box's
cells themselves, n = floor(L cells_per_radius / cell radius) of them (at least 1) of width L/n
(the cell radius: the search radius, or where h varies the one the grid's table was sized for), so a
query that runs off one face continues at the other; the separation r_ij of every pair pass is
the minimum image (neighbors.separation); and the step wraps positions back into the box after each
drift. The minimum image is the only image only while the search radius is at most L/2, which
`check_radius` enforces.

The domain belongs to the neighbour grid and the step (the Simulation passes it to both); no pass
reads it. It is also the seam for a domain split across devices: the halo of ghost particles a
device would copy from its neighbours is a property of the same box.
"""

import math
from typing import Any

import warp as wp

from .launch import launch
from .registry import AXES


@wp.kernel
def wrap_kernel(x: wp.array(dtype=Any), lower: wp.vec3d, size: wp.vec3d):
    """x moved into [lower, lower + size) on the axes of size > 0 (a point inside is untouched)."""
    i = wp.tid()
    p = x[i]
    for axis in range(3):
        if size[axis] > wp.float64(0.0):
            u = wp.float64(p[axis]) - lower[axis]
            if u < wp.float64(0.0) or u >= size[axis]:
                p[axis] = type(p[axis])(u - size[axis] * wp.floor(u / size[axis]) + lower[axis])
    x[i] = p


class Domain:
    """Which axes are periodic, and the box (lower corner and size, per axis) on those axes."""

    def __init__(self, periodic=(False, False, False), lower=(0.0, 0.0, 0.0), size=(0.0, 0.0, 0.0)):
        self.periodic = tuple(bool(p) for p in periodic) + (False,) * (3 - len(periodic))
        lower = tuple(float(v) for v in lower) + (0.0,) * (3 - len(lower))
        size = tuple(float(v) for v in size) + (0.0,) * (3 - len(size))
        self.lower = tuple(lower[a] if self.periodic[a] else 0.0 for a in range(3))
        self.size = tuple(size[a] if self.periodic[a] else 0.0 for a in range(3))
        for a in range(3):
            if self.periodic[a] and not self.size[a] > 0.0:
                raise ValueError(f"periodic axis {AXES[a]} needs a box size > 0, not {self.size[a]!r}")

    @classmethod
    def from_config(cls, section: dict) -> "Domain":
        """The domain of a resolved (code-unit) [domain] section."""
        axes = section["periodic"]
        return cls([name in axes for name in AXES], section["lower"], section["size"])

    @property
    def is_periodic(self) -> bool:
        return any(self.periodic)

    def grid_shape(self, shape, radius: float, cells_per_radius: int) -> tuple[int, int, int]:
        """`shape` (an open grid's buckets per axis) with each periodic axis's count replaced by its
        cells across the box: n = floor(L cells_per_radius / radius), at least 1 (`radius`: the
        cell radius the grid is sized for)."""
        return tuple(max(1, int(math.floor(self.size[a] * cells_per_radius / radius))) if self.periodic[a]
                     else int(shape[a]) for a in range(3))

    def inverse_widths(self, shape, radius: float, cells_per_radius: int) -> wp.vec3d:
        """1/w per axis for a grid of `shape` built with cells for `radius` (the cell radius): n/L on
        periodic axes (the cells tile the box), (cells per radius)/radius elsewhere."""
        open_width = cells_per_radius / radius
        return wp.vec3d(*[shape[a] / self.size[a] if self.periodic[a] else open_width for a in range(3)])

    def check_radius(self, radius: float) -> None:
        """A search radius beyond half the box would need more than the minimum image."""
        for a in range(3):
            if self.periodic[a] and radius > 0.5 * self.size[a]:
                raise ValueError(f"search radius {radius:.6g} exceeds half the periodic box along {AXES[a]} "
                                 f"({0.5 * self.size[a]:.6g}); allowed: a box at least 2 search radii wide "
                                 f"(fewer particles per h or a larger box)")

    def wrap(self, positions: wp.array) -> None:
        """Move every point into the box along the periodic axes (nothing on an open domain)."""
        if self.is_periodic and len(positions):
            launch(wrap_kernel, dim=len(positions), device=positions.device,
                   inputs=[positions, wp.vec3d(*self.lower), wp.vec3d(*self.size)])


OPEN = Domain()
