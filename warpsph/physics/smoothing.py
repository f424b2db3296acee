"""Smoothed velocity for generalised Lax damping (A11): v_s,i = sum_j m_j (v_j/rho_j) W(r_ij, h_j).

(The print shows v_j/2; the kernel estimate of v, like (2.12), has v_j/rho_j: see docs/physics.md.)
"""

from typing import Any

import warp as wp

from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import KernelConstants, kernel_constants, kernel_w
from ..launch import launch
from ..neighbors import CellGrid
from ..reach import no_reach, own_radius, query_radius

SmoothingPairs = precision_struct("SmoothingPairs", lambda s: {
    "v": wp.array(dtype=wp.types.vector(3, s)),
    "m": wp.array(dtype=s),
    "h": wp.array(dtype=s),
    "rho": wp.array(dtype=s),
    "kernel": KernelConstants(s),
})


@wp.func
def smoothed_velocity_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """m_j (v_j/rho_j) W(r_ij, h_j)."""
    c = data.kernel
    return acc + data.m[j] / data.rho[j] * kernel_w(c.kind, c.dim, c.q_max, c.norm, c.edge, wp.sqrt(r2),
                                                    data.h[j]) * data.v[j]


smoothed_velocity_sum = neighbour_sum(smoothed_velocity_pair)


@wp.kernel
def smoothed_velocity_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, radius: Any,
                             reach: wp.array(dtype=Any), q_max: wp.float64, vs: wp.array(dtype=Any)):
    """v_s,i over the j within q_max H_i (warpsph/reach.py), or `radius` for an empty `reach`."""
    i = wp.tid()
    vi = data.v[i]
    vs[i] = smoothed_velocity_sum(cells, x, x[i], query_radius(reach, i, q_max, radius),
                                  own_radius(reach, i, q_max, data.h[i], radius), data, 0, i, vi - vi)


def compute_smoothed_velocity(particles, grid, kernel, h_max: float, reach=None) -> None:
    """Fill particles.smoothed_velocity (made on first use) from the half-step velocities and
    current densities; `reach` as compute_density's."""
    s = particles.scalar
    if particles.smoothed_velocity is None:
        particles.smoothed_velocity = wp.zeros_like(particles.velocity_half_step)
    data = fill(SmoothingPairs(s), v=particles.velocity_half_step, m=particles.mass, h=particles.smoothing_length,
                rho=particles.density, kernel=kernel_constants(kernel, s))
    launch(smoothed_velocity_kernel, dim=particles.gas_count, device=particles.device,
           inputs=[grid.cells, particles.position, data, s(kernel.q_max * h_max),
                   no_reach(particles) if reach is None else reach, wp.float64(kernel.q_max),
                   particles.smoothed_velocity])
