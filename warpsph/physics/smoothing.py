"""Smoothed velocity for generalised Lax damping (A11): v_s,i = sum_j m_j (v_j/rho_j) W(r_ij, h_j).

(The print shows v_j/2; the kernel estimate of v, like (2.12), has v_j/rho_j: see docs/physics.md.)
"""

from typing import Any

import warp as wp

from ..kernels import kernel_w
from ..launch import launch
from ..neighbors import CellGrid, cell_query, query_span, separation


@wp.kernel
def smoothed_velocity_kernel(cells: CellGrid, x: wp.array(dtype=Any), v: wp.array(dtype=Any),
                             m: wp.array(dtype=Any), h: wp.array(dtype=Any), rho: wp.array(dtype=Any),
                             radius: Any, kind: int, dim: int, q_max: Any, norm: Any, edge: Any, vs: wp.array(dtype=Any)):
    i = wp.tid()
    xi = x[i]
    total = v[i] - v[i]
    query = cell_query(cells, xi, radius)
    for span in range(query.spans):
        slots = query_span(cells, query, span)
        for k in range(slots[0], slots[1]):
            j = cells.order[k]
            d = separation(cells, xi, x[j])
            r2 = wp.dot(d, d)
            # As in the density pass: the distance first, the neighbour's data only within the radius.
            if r2 < radius * radius:
                total += m[j] / rho[j] * kernel_w(kind, dim, q_max, norm, edge, wp.sqrt(r2), h[j]) * v[j]
    vs[i] = total


def compute_smoothed_velocity(particles, grid, kernel, h_max: float) -> None:
    """Fill particles.smoothed_velocity (made on first use) from the half-step velocities and
    current densities."""
    s = particles.scalar
    if particles.smoothed_velocity is None:
        particles.smoothed_velocity = wp.zeros_like(particles.velocity_half_step)
    launch(smoothed_velocity_kernel, dim=particles.gas_count, device=particles.device,
           inputs=[grid.cells, particles.position, particles.velocity_half_step, particles.mass,
                   particles.smoothing_length, particles.density, s(kernel.q_max * h_max), kernel.kind,
                   kernel.dim, s(kernel.q_max), s(kernel.norm), s(kernel.edge), particles.smoothed_velocity])
