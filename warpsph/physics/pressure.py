"""Pressure force per unit mass, in the three forms of Sec. 2 (chosen by name in the scene file).

    direct     (2.19)  a_i = -(1/rho_i) sum_j m_j (P_j/rho_j) grad_i W(r_ij, h_j)
    sqrt       (2.21)  a_i = -2 (sqrt(P_i)/rho_i) sum_j m_j (sqrt(P_j)/rho_j) grad_i W(r_ij, h_j)
    symmetric  (2.23)  a_i = -sum_j m_j [P_i/rho_i^2 grad_i W(r_ij, h_j) + P_j/rho_j^2 grad_i W(r_ij, h_i)]

With one h the symmetric form is (2.23) = the first sum of (2.26); with h per particle it is the
force from the Lagrangian (2.25) with density (4.5) (the paper's garbled (A16), see DESIGN.md),
grad-h terms omitted as in (A3). `sqrt` and `symmetric` conserve momentum exactly; `symmetric`
with constant h and P = P(rho) also conserves E = sum m (v^2/2 + U(rho)).
"""

from typing import Any

import warp as wp

from ..kernels import kernel_grad_factor
from ..launch import launch
from ..neighbors import CellGrid, cell_query, query_span

wp.set_module_options({"fast_math": True})  # CUDA float32 only, as in physics/density.py

DIRECT = wp.constant(0)
SQRT = wp.constant(1)
SYMMETRIC = wp.constant(2)
FORM_IDS = {"direct": 0, "sqrt": 1, "symmetric": 2}


@wp.func
def pair_pressure_acceleration(form: int, kind: int, dim: int, q_max: Any, norm: Any, rij: Any, r: Any,
                               mj: Any, hi: Any, hj: Any, rhoi: Any, rhoj: Any, pi: Any, pj: Any):
    """The contribution of neighbour j to the pressure acceleration of particle i."""
    grad_hj = kernel_grad_factor(kind, dim, q_max, norm, r, hj)
    if form == SYMMETRIC:
        grad_hi = grad_hj
        if hi != hj:
            grad_hi = kernel_grad_factor(kind, dim, q_max, norm, r, hi)
        return -mj * (pi / (rhoi * rhoi) * grad_hj + pj / (rhoj * rhoj) * grad_hi) * rij
    if form == SQRT:
        return -type(r)(2.0) * wp.sqrt(pi) / rhoi * mj * wp.sqrt(pj) / rhoj * grad_hj * rij
    return -mj * pj / (rhoj * rhoi) * grad_hj * rij


@wp.kernel
def pressure_force_kernel(cells: CellGrid, x: wp.array(dtype=Any), m: wp.array(dtype=Any),
                          h: wp.array(dtype=Any), rho: wp.array(dtype=Any), p: wp.array(dtype=Any),
                          fixed: wp.array(dtype=wp.int32), radius: Any, form: int, kind: int, dim: int,
                          q_max: Any, norm: Any, n_gas: int, acc: wp.array(dtype=Any)):
    i = wp.tid()
    if i < n_gas:
        i = cells.work[i]
    xi = x[i]
    total = xi - xi
    if fixed[i] == 0 and i < n_gas:
        hi = h[i]
        rhoi = rho[i]
        pi = p[i]
        query = cell_query(cells, xi, radius)
        for span in range(query.spans):
            slots = query_span(cells, query, span)
            for k in range(slots[0], slots[1]):
                j = cells.order[k]
                rij = xi - x[j]
                r2 = wp.dot(rij, rij)
                if r2 < radius * radius and j != i:
                    total += pair_pressure_acceleration(form, kind, dim, q_max, norm, rij, wp.sqrt(r2), m[j],
                                                        hi, h[j], rhoi, rho[j], pi, p[j])
    acc[i] = total


def compute_pressure_force(particles, grid, kernel, form: str, h_max: float) -> None:
    """Fill particles.acceleration with the pressure acceleration (zero on fixed particles and
    point masses)."""
    s = particles.scalar
    launch(pressure_force_kernel, dim=particles.count, device=particles.device,
           inputs=[grid.cells, particles.position, particles.mass, particles.smoothing_length,
                   particles.density, particles.pressure, particles.fixed, s(kernel.q_max * h_max),
                   FORM_IDS[form], kernel.kind, kernel.dim, s(kernel.q_max), s(kernel.norm),
                   particles.gas_count, particles.acceleration])
