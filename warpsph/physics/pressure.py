"""Pressure force per unit mass, in the three forms of Sec. 2 (chosen by name in the scene file).

    direct     (2.19)  a_i = -(1/rho_i) sum_j m_j (P_j/rho_j) grad_i W(r_ij, h_j)
    sqrt       (2.21)  a_i = -2 (sqrt(P_i)/rho_i) sum_j m_j (sqrt(P_j)/rho_j) grad_i W(r_ij, h_j)
    symmetric  (2.23)  a_i = -sum_j m_j [P_i/rho_i^2 grad_i W(r_ij, h_j) + P_j/rho_j^2 grad_i W(r_ij, h_i)]

With one h the symmetric form is (2.23) = the first sum of (2.26); with h per particle it is the
force from the Lagrangian (2.25) with density (4.5) (the paper's garbled (A16), see docs/physics.md),
grad-h terms omitted as in (A3). `sqrt` and `symmetric` conserve momentum exactly; `symmetric`
with constant h and P = P(rho) also conserves E = sum m (v^2/2 + U(rho)).
"""

from typing import Any

import warp as wp

from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import KernelConstants, kernel_constants, kernel_grad_factor
from ..launch import launch
from ..neighbors import CellGrid
from ..reach import no_reach, own_radius, query_radius
from ..registry import FORCE_FORMS
from .force_forms import GATHER, SQRT, SYMMETRIC, pressure_term
from .slot_data import slot_data

wp.set_module_options({"fast_math": True})  # CUDA float32 only, as in physics/density.py

ForcePairs = precision_struct("ForcePairs", lambda s: {
    "mass_term": wp.array(dtype=wp.types.vector(2, s)),  # (m_j, T_j) in slot order (physics/slot_data.py)
    "kernel": KernelConstants(s),
    "form": int,
})


@wp.func
def pair_pressure_sum(form: int, kind: int, dim: int, q_max: Any, norm: Any, edge: Any, r: Any, mj: Any, hi: Any,
                      hj: Any, ti: Any, tj: Any):
    """Neighbour j's term F of the sum a_i = -c_i sum_j F r_ij, with the pressure terms T of
    physics/force_forms.py:
    (2.19), (2.21): F = m_j T_j grad W(h_j) (c_i = 1/rho_i, 2 sqrt(P_i)/rho_i);
    (2.23): F = m_j (T_i grad W(h_j) + T_j grad W(h_i)) (c_i = 1)."""
    grad_hj = kernel_grad_factor(kind, dim, q_max, norm, edge, r, hj)
    if form == GATHER:
        grad_hi = grad_hj
        if hi != hj:
            grad_hi = kernel_grad_factor(kind, dim, q_max, norm, edge, r, hi)
        return mj * (ti * grad_hi + tj * grad_hj)
    if form == SYMMETRIC:
        grad_hi = grad_hj
        if hi != hj:
            grad_hi = kernel_grad_factor(kind, dim, q_max, norm, edge, r, hi)
        return mj * (ti * grad_hj + tj * grad_hi)
    return mj * tj * grad_hj


@wp.func
def pressure_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """F r_ij (pair_pressure_sum) of slot k, record = (x_j, h_j); own = (h_i, T_i). No test for
    j = i: its r_ij = 0 adds an exact zero."""
    c = data.kernel
    mt = data.mass_term[k]
    return acc + pair_pressure_sum(data.form, c.kind, c.dim, c.q_max, c.norm, c.edge, wp.sqrt(r2), mt[0], own[0],
                                   record[3], own[1], mt[1]) * rij


pressure_sum = neighbour_sum(pressure_pair, by_slot=True)


@wp.kernel
def pressure_force_kernel(cells: CellGrid, x: wp.array(dtype=Any), h: wp.array(dtype=Any),
                          rho: wp.array(dtype=Any), p: wp.array(dtype=Any), omega: wp.array(dtype=Any),
                          zeta: wp.array(dtype=Any), position_h: wp.array(dtype=Any), data: Any,
                          fixed: wp.array(dtype=wp.int32), radius: Any, reach: wp.array(dtype=Any), q_max: wp.float64,
                          n_gas: int, acc: wp.array(dtype=Any)):
    """Particle i's force over the j within q_max H_i (warpsph/reach.py), or `radius` for an empty `reach`."""
    i = wp.tid()
    if i < n_gas:
        i = cells.work[i]
    xi = x[i]
    total = xi - xi
    form = data.form
    if fixed[i] == 0 and i < n_gas:
        hi = h[i]
        ti = pressure_term(form, p[i], rho[i], omega, zeta, i)
        total = pressure_sum(cells, position_h, xi, query_radius(reach, i, q_max, radius),
                             own_radius(reach, i, q_max, hi, radius), data, wp.vector(hi, ti), i, total)
        if form == SYMMETRIC or form == GATHER:
            total = -total
        elif form == SQRT:
            total = -(type(hi)(2.0) * wp.sqrt(p[i]) / rho[i]) * total
        else:
            total = -total / rho[i]
    acc[i] = total


def compute_pressure_force(particles, grid, kernel, form: str, h_max: float, gather: bool = False,
                           reach=None) -> None:
    """Fill particles.acceleration with the pressure acceleration (zero on fixed particles and
    point masses); `gather`: the density was gathered with each particle's own h (h rule
    'adaptive', form 'symmetric' only), so the force is the gather form with Omega and zeta;
    `reach`: the search reach (warpsph/reach.py; None: every query of radius q_max h_max)."""
    s = particles.scalar
    form_id = FORCE_FORMS["gather" if gather else form].id
    slots = slot_data(particles, grid)
    slots.pack(form_id)
    data = fill(ForcePairs(s), mass_term=slots.mass_term, kernel=kernel_constants(kernel, s), form=form_id)
    launch(pressure_force_kernel, dim=particles.count, device=particles.device,
           inputs=[grid.cells, particles.position, particles.smoothing_length, particles.density,
                   particles.pressure, particles.omega, particles.zeta, slots.position_h, data, particles.fixed,
                   s(kernel.q_max * h_max), no_reach(particles) if reach is None else reach, wp.float64(kernel.q_max),
                   particles.gas_count, particles.acceleration])
