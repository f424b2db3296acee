"""Density by kernel estimation: rho_i = sum_j m_j W(r_i - r_j, h_j)  (2.5), (4.5).

With one h for all particles this is (2.5); with h_j per particle it is (4.5), each particle's
mass spread with its own h, so that mass is conserved.
"""

from typing import Any

import warp as wp

from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import KernelConstants, kernel_constants, kernel_w
from ..launch import launch
from ..neighbors import CellGrid
from ..reach import no_reach, own_radius, query_radius
from .slot_data import slot_data

# CUDA only: float32 division, square root and exp by the fast hardware approximations (a few ulp;
# float64 and the CPU are untouched). On an H100 at 8.4 M particles (float32) the full step went
# from 28.4 to 22.3 ms with this set for the density and force passes (tools/BENCH_NOTES.md).
wp.set_module_options({"fast_math": True})

DensityPairs = precision_struct("DensityPairs", lambda s: {
    "mass_term": wp.array(dtype=wp.types.vector(2, s)),  # (m_j, T_j) in slot order (physics/slot_data.py)
    "kernel": KernelConstants(s),
})


@wp.func
def density_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """m_j W(r_ij, h_j), record = (x_j, h_j) of slot k."""
    c = data.kernel
    return acc + data.mass_term[k][0] * kernel_w(c.kind, c.dim, c.q_max, c.norm, c.edge, wp.sqrt(r2), record[3])


density_sum = neighbour_sum(density_pair, by_slot=True)


@wp.kernel
def density_kernel(cells: CellGrid, x: wp.array(dtype=Any), position_h: wp.array(dtype=Any), data: Any, radius: Any,
                   reach: wp.array(dtype=Any), q_max: wp.float64, h: wp.array(dtype=Any), rho: wp.array(dtype=Any)):
    """rho_i over the j within q_max H_i (the j whose sphere holds i), or within `radius` for an
    empty `reach`."""
    i = cells.work[wp.tid()]
    rho[i] = density_sum(cells, position_h, x[i], query_radius(reach, i, q_max, radius),
                         own_radius(reach, i, q_max, h[i], radius), data, 0, i, rho.dtype(0.0))


def compute_density(particles, grid, kernel, h_max: float, reach=None) -> None:
    """Fill particles.density of the gas; `grid` is built over the gas's positions, h_max the largest
    h, `reach` the search reach (warpsph/reach.py; None: every query of radius q_max h_max)."""
    s = particles.scalar
    slots = slot_data(particles, grid)
    slots.pack()
    data = fill(DensityPairs(s), mass_term=slots.mass_term, kernel=kernel_constants(kernel, s))
    launch(density_kernel, dim=particles.gas_count, device=particles.device,
           inputs=[grid.cells, particles.position, slots.position_h, data, s(kernel.q_max * h_max),
                   no_reach(particles) if reach is None else reach, wp.float64(kernel.q_max), particles.smoothing_length,
                           particles.density])
