"""Density by kernel estimation: rho_i = sum_j m_j W(r_i - r_j, h_j)  (2.5), (4.5).

With one h for all particles this is (2.5); with h_j per particle it is (4.5), each particle's
mass spread with its own h, so that mass is conserved.
"""

from typing import Any

import warp as wp

from ..kernels import kernel_w
from ..launch import launch
from ..neighbors import CellGrid, cell_query, query_span, separation
from .slot_data import slot_data

# CUDA only: float32 division, square root and exp by the fast hardware approximations (a few ulp;
# float64 and the CPU are untouched). On an H100 at 8.4 M particles (float32) the full step went
# from 28.4 to 22.3 ms with this set for the density and force passes (tools/BENCH_NOTES.md).
wp.set_module_options({"fast_math": True})


@wp.kernel
def density_kernel(cells: CellGrid, x: wp.array(dtype=Any), position_h: wp.array(dtype=Any),
                   mass_term: wp.array(dtype=Any), radius: Any, kind: int, dim: int, q_max: Any, norm: Any,
                   edge: Any, rho: wp.array(dtype=Any)):
    i = cells.work[wp.tid()]
    xi = x[i]
    total = rho.dtype(0.0)
    query = cell_query(cells, xi, radius)
    for span in range(query.spans):
        slots = query_span(cells, query, span)
        for k in range(slots[0], slots[1]):
            xh = position_h[k]
            d = separation(cells, xi, wp.vector(xh[0], xh[1], xh[2]))
            r2 = wp.dot(d, d)
            # The spans hold every particle of the nearby cells: test the distance before loading more.
            if r2 < radius * radius:
                total += mass_term[k][0] * kernel_w(kind, dim, q_max, norm, edge, wp.sqrt(r2), xh[3])
    rho[i] = total


def compute_density(particles, grid, kernel, h_max: float) -> None:
    """Fill particles.density of the gas; `grid` is built over the gas's positions, h_max the largest h."""
    s = particles.scalar
    slots = slot_data(particles, grid)
    slots.pack()
    launch(density_kernel, dim=particles.gas_count, device=particles.device,
           inputs=[grid.cells, particles.position, slots.position_h, slots.mass_term,
                   s(kernel.q_max * h_max), kernel.kind, kernel.dim, s(kernel.q_max), s(kernel.norm),
                   s(kernel.edge), particles.density])
