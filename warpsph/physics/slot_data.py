"""The gas's pair data copied into the neighbour grid's slot order, for the density and force passes.

A neighbour loop visits slot k of the grid's sorted order for each candidate and, for the ones
within range, reads the neighbour's mass, h and pressure term. From the particle arrays that is
order[k], then three position loads, then one load per quantity. Here the density and force
passes first copy, in slot order,

    position_h[k] = (x_j, y_j, z_j, h_j)       one 16- or 32-byte load per candidate
    mass_term[k]  = (m_j, T_j)                  one load per neighbour

with j = order[k] and T_j the pressure term of the force's form (physics/force_forms.py; zero for
the density pass). They cost 24 bytes a particle in float32 (48 in float64) and a launch a pass.
"""

from typing import Any
from weakref import WeakKeyDictionary

import warp as wp

from ..launch import launch
from .force_forms import pressure_term

# As in the force pass (CUDA float32 only), so that a particle's T here is the T it uses itself.
wp.set_module_options({"fast_math": True})


@wp.kernel
def _pack_kernel(order: wp.array(dtype=wp.int32), x: wp.array(dtype=Any), h: wp.array(dtype=Any),
                 m: wp.array(dtype=Any), p: wp.array(dtype=Any), rho: wp.array(dtype=Any),
                 omega: wp.array(dtype=Any), zeta: wp.array(dtype=Any), form: int,
                 position_h: wp.array(dtype=Any), mass_term: wp.array(dtype=Any)):
    k = wp.tid()
    j = order[k]
    xj = x[j]
    position_h[k] = wp.vector(xj[0], xj[1], xj[2], h[j])
    t = m.dtype(0.0)
    if form >= 0:
        t = pressure_term(form, p[j], rho[j], omega, zeta, j)
    mass_term[k] = wp.vector(m[j], t)


class SlotData:
    """position_h and mass_term (above) of one grid's slots, in the particles' precision."""

    def __init__(self, particles, grid):
        s, n = particles.scalar, max(grid.count, 1)
        self.particles, self.grid = particles, grid
        self.position_h = wp.zeros(n, dtype=wp.types.vector(4, s), device=particles.device)
        self.mass_term = wp.zeros(n, dtype=wp.types.vector(2, s), device=particles.device)

    def pack(self, form: int = -1) -> None:
        """Copy x, h, m (and T of force form id `form`, from pressure and density; none if -1) of
        the grid's points into slot order; after the grid's last build and the last change to
        those arrays."""
        p, g = self.particles, self.grid
        if g.count:
            launch(_pack_kernel, dim=g.count, device=p.device,
                   inputs=[g.order, p.position, p.smoothing_length, p.mass, p.pressure, p.density, p.omega,
                           p.zeta, int(form),
                           self.position_h, self.mass_term])


_SLOT_DATA = WeakKeyDictionary()


def slot_data(particles, grid) -> SlotData:
    """The SlotData of this grid and particles (made on first use, kept as long as the grid)."""
    held = _SLOT_DATA.get(grid)
    if held is None or held.particles is not particles:
        held = _SLOT_DATA[grid] = SlotData(particles, grid)
    return held
