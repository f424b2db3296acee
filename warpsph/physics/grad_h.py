"""The grad-h terms of the equations of motion for one h set by (4.1)/(A4).

When h follows the particles through sum_j sum_k exp(-r_jk^2/h^2) = gamma, the Lagrangian
(2.25)/(A1) depends on the positions through h as well, and (2.26)/(A3) carry the term

    m_k a_k += (dL/dh) dh/dr_k,    dL/dh = -sum_j m_j (P_j/rho_j^2) d rho_j/dh - dW/dh,
    dh/dr_k = -(dg/dr_k)/(dg/dh) = (4/h^2) sum_i r_ki e_ki / sum_j sum_i (2 r_ji^2/h^3) e_ji,

with e the slope parts -(1/2)(1/q) dw/dq of the rule's continuous Gaussian (smoothing_length.py), d rho_j/dh = sum_i m_i dW/dh, and
W the gravitational energy of the single-h softening (A7)-(A8), whose pair energy
-G m_k m_j erf(u/h)/u gives dW/dh = (1/2) sum_(k != j) G m_k m_j (2/sqrt(pi)) exp(-u^2/h^2)/h^2,
short-ranged, so it is summed over the same neighbours (cut at the rule's 3h). Point masses
(Sec. 5d) are softened by the same h, so their pairs with the gas and with each other enter
dW/dh too; they take no part in the rule, so they carry no grad-h force themselves.
The paper leaves these terms out ((A3) "for N sufficiently large"), and so does warpsph unless
`[smoothing_length] grad_h_terms = true`. With them the energy sum m (v^2/2 + U) + W is
conserved as h shrinks in a collapse, to the time step's order (isothermal collapse, N = 400:
0.02% of |W| to 1.5 t_ff, against 11% without). The pair parts r_ki e_ki are antisymmetric, so
momentum stays exact. But at the paper's N they are not small: one h for all makes the sparse
outer particles' densities mostly their own kernel's m W(0) ~ h^-3, whose internal energy
resists the shrinking of h, and the terms slow the collapse markedly (N = 2000: the central
density at 1.5 t_ff is 1e-14 instead of 3e-13 kg/m^3, the reference's being higher still).
"""

import math

from typing import Any

import warp as wp

from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import KernelConstants, kernel_constants, kernel_dh
from ..launch import launch
from ..neighbors import CellGrid
from ..reduction import ColumnSums
from .smoothing_length import rule_gaussian


GradHPairs = precision_struct("GradHPairs", lambda s: {
    "m": wp.array(dtype=s),
    "kernel": KernelConstants(s),
    "q_rule": s,  # the rule's cut (4.1)
})


@wp.func
def grad_h_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Pair ij's terms of (sum_i r_ki e_ki, d rho_k/dh, sum_(j != k) m_j exp(-q^2)) at h = own,
    packed (x, y, z, d rho/dh, near)."""
    c = data.kernel
    h = own
    r = wp.sqrt(r2)
    q2 = r * r / (h * h)
    zero = h - h
    slope_r = rij - rij
    near = zero
    if q2 < data.q_rule * data.q_rule:
        _w, slope = rule_gaussian(q2, data.q_rule)
        slope_r = slope * rij
        if j != i:
            near = data.m[j] * wp.exp(-q2)
    drho = data.m[j] * kernel_dh(c.kind, c.dim, c.q_max, c.norm, c.edge, r, h)
    return acc + wp.vector(slope_r[0], slope_r[1], slope_r[2], drho, near)


grad_h_neighbour_sum = neighbour_sum(grad_h_pair)


@wp.kernel
def grad_h_parts_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, rho: wp.array(dtype=Any),
                        p: wp.array(dtype=Any), h: Any, radius: Any, gravity_factor: Any, n: int, count: int,
                        rule_gradient: wp.array(dtype=Any), parts: wp.array2d(dtype=wp.float64)):
    """Per gas particle (the first n of count): sum_i r_ki e_ki (of dg/dr_k); and dL/dh summed by
    thread t over particles t, t + T, ... (warpsph.reduction), thread 0 adding the pairs of point
    masses. gravity_factor is G (2/sqrt(pi))/(2 h^2) with single-h gravity, else 0: dW/dh is
    gravity_factor times the sum over ordered pairs of m_k m_j e_kj."""
    t = wp.tid()
    m = data.m
    q_rule = data.q_rule
    lagrangian_dh = wp.float64(0.0)
    if t == 0:
        for a in range(n, count):
            for b in range(a + 1, count):
                d = x[a] - x[b]
                q2 = wp.dot(d, d) / (h * h)
                if q2 < q_rule * q_rule:
                    lagrangian_dh -= wp.float64(m.dtype(2.0) * gravity_factor * m[a] * m[b] * wp.exp(-q2))
    for i in range(t, n, parts.shape[1]):
        xi = x[i]
        zero = m.dtype(0.0)
        sums = grad_h_neighbour_sum(cells, x, xi, radius, radius, data, h, i, wp.vector(zero, zero, zero, zero, zero))
        s = type(xi)(sums[0], sums[1], sums[2])
        drho = sums[3]
        near = sums[4]
        for j in range(n, count):  # point masses: each pair (i, j) once here, twice among ordered pairs
            d = xi - x[j]
            q2 = wp.dot(d, d) / (h * h)
            if q2 < q_rule * q_rule:
                near += m.dtype(2.0) * m[j] * wp.exp(-q2)
        rule_gradient[i] = s
        lagrangian_dh -= wp.float64(m[i] * p[i] / (rho[i] * rho[i]) * drho + gravity_factor * m[i] * near)
    parts[0, t] = lagrangian_dh


@wp.kernel
def add_grad_h_kernel(acc: wp.array(dtype=Any), m: wp.array(dtype=Any), rule_gradient: wp.array(dtype=Any),
                      fixed: wp.array(dtype=wp.int32), coefficient: Any):
    i = wp.tid()
    if fixed[i] == 0:
        acc[i] = acc[i] + coefficient / m[i] * rule_gradient[i]


class GradH:
    """Adds the grad-h acceleration of a global h (rule 'global') to particles.acceleration."""

    def __init__(self, particles):
        self.particles = particles
        self._gradient = wp.zeros_like(particles.acceleration)
        self._lagrangian = ColumnSums(1, particles.gas_count, particles.device)

    def add(self, grid, kernel, smoothing, gravity_single: bool) -> None:
        """gravity_single: single-h self-gravity is on (G = 1), so its dW/dh enters dL/dh."""
        p = self.particles
        h = smoothing.h_max
        s = p.scalar
        gravity_factor = 1.0 / (math.sqrt(math.pi) * h * h) if gravity_single else 0.0
        data = fill(GradHPairs(s), m=p.mass, kernel=kernel_constants(kernel, s), q_rule=s(smoothing.q_max))
        launch(grad_h_parts_kernel, dim=self._lagrangian.threads, device=p.device,
               inputs=[grid.cells, p.position, data, p.density, p.pressure, s(h),
                       s(max(kernel.q_max, smoothing.q_max) * h), s(gravity_factor), p.gas_count, p.count,
                       self._gradient, self._lagrangian.parts])
        dl_dh = float(self._lagrangian.totals()[0])
        dg_dh = smoothing.rule_h_derivative()
        launch(add_grad_h_kernel, dim=p.count, device=p.device,
               inputs=[p.acceleration, p.mass, self._gradient, p.fixed, s(dl_dh * 4.0 / (h * h * dg_dh))])
