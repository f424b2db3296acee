"""Variable h the modern way: h_i = eta (m_i/rho_i)^(1/d) solved with rho_i, per particle.

The density gathers with each particle's own h,

    rho_i = sum_j m_j W(r_ij, h_i)                     (2.5) with h = h_i, self term included,

and h_i is tied to it by h_i = eta (m_i/rho_i)^(1/d) (Springel & Hernquist 2002; Price &
Monaghan 2007). Each particle solves f(h) = rho(h) - m_i (eta/h)^d = 0 by Newton-Raphson from its
last h, f'(h) = drho/dh + d m_i eta^d / h^(d+1), inside a bracket that every evaluation narrows;
a step that would leave the bracket bisects it instead (doubling or halving h while one side is
still open), so the solve cannot diverge. At the root it keeps

    Omega_i = 1 + (h_i/(d rho_i)) sum_j m_j dW(r_ij, h_i)/dh       the grad-h factor, and
    zeta_i  = (4 pi norm/(3 rho_i h_i)) sum_(j != i) m_j B(r_ij/h_i)  with kernel-softened gravity,

zeta_i = (dh_i/drho_i) sum_(j != i) m_j dpsi(r_ij, h_i)/dh_i, psi and B of physics/gravity.py.
With them the symmetric force (physics/force_forms.py, 'gather') is the exact gradient of the
energy sum m (v^2/2 + U(rho)) + W, so momentum and that energy are conserved by construction
(docs/physics.md, "Variable h"). The Newton sums run over q < q_max of each particle's own h,
whatever radius the grid was built for (a query of a larger radius visits more rows).
"""

from typing import Any

import warp as wp

from ..kernels import inv_h_power, kernel_w_dh
from ..launch import launch
from ..neighbors import CellGrid, cell_query, query_span, separation
from .gravity import FOUR_PI, kernel_potential_b

ITERATIONS = 60
# |rho - m (eta/h)^d| <= tolerance m (eta/h)^d at the root, reachable in each precision.
TOLERANCE = {"float64": 1e-12, "float32": 2e-6}


@wp.func
def own_h_sums(cells: CellGrid, x: wp.array(dtype=Any), m: wp.array(dtype=Any), i: int, h: Any, kind: int,
               dim: int, q_max: Any, norm: Any, edge: Any, gravity: int):
    """rho_i(h), drho_i/dh and, with gravity, sum_(j != i) m_j B(r_ij/h) (the Gaussian's; B is 0
    beyond its cut; 0 without gravity), over the neighbours within q_max h of particle i."""
    xi = x[i]
    rho = h - h
    drho = h - h
    b = h - h
    radius = q_max * h
    query = cell_query(cells, xi, radius)
    for span in range(query.spans):
        slots = query_span(cells, query, span)
        for k in range(slots[0], slots[1]):
            j = cells.order[k]
            d = separation(cells, xi, x[j])
            r2 = wp.dot(d, d)
            if r2 < radius * radius:
                r = wp.sqrt(r2)
                w, dw_dh = kernel_w_dh(kind, dim, q_max, norm, edge, r, h)
                rho += m[j] * w
                drho += m[j] * dw_dh
                if gravity != 0 and j != i:
                    b += m[j] * kernel_potential_b(r / h, q_max, edge)
    return rho, drho, b


@wp.kernel
def adaptive_h_kernel(cells: CellGrid, x: wp.array(dtype=Any), m: wp.array(dtype=Any), eta_d: Any, kind: int,
                      dim: int, q_max: Any, norm: Any, edge: Any, gravity: int, iterations: int, tolerance: Any,
                      h: wp.array(dtype=Any), rho: wp.array(dtype=Any), omega: wp.array(dtype=Any),
                      zeta: wp.array(dtype=Any), failed: wp.array(dtype=wp.int32)):
    """Solve particle i's h and density together (module docstring); eta_d = eta^d. A particle
    whose solve does not converge in `iterations` is counted in failed[0]."""
    i = wp.tid()
    hi = h[i]
    zero = hi - hi
    low = zero
    high = zero  # 0: no upper bracket yet
    d = type(hi)(dim)
    density, drho, b = own_h_sums(cells, x, m, i, hi, kind, dim, q_max, norm, edge, gravity)
    converged = int(0)
    for _it in range(iterations):
        target = m[i] * eta_d * inv_h_power(hi, dim)
        f = density - target
        if wp.abs(f) <= tolerance * target:
            converged = 1
            break
        if f > zero:  # more mass than eta asks for: h is too large
            high = hi
        else:
            low = hi
        slope = drho + d * target / hi
        h_new = hi - f / slope
        inside = slope > zero and h_new > low and (high == zero or h_new < high)
        if not inside:
            if high == zero:
                h_new = type(hi)(2.0) * hi
            elif low == zero:
                h_new = type(hi)(0.5) * hi
            else:
                h_new = type(hi)(0.5) * (low + high)
        hi = h_new
        density, drho, b = own_h_sums(cells, x, m, i, hi, kind, dim, q_max, norm, edge, gravity)
    if converged == 0:
        wp.atomic_add(failed, 0, 1)
    h[i] = hi
    rho[i] = density
    omega[i] = type(hi)(1.0) + hi / (d * density) * drho
    z = zero
    if gravity != 0:
        z = type(hi)(FOUR_PI) * norm * b / (type(hi)(3.0) * density * hi)
    zeta[i] = z


class AdaptiveH:
    """The 'adaptive' h rule for one Particles set: solve() sets h, rho, Omega and zeta of the gas."""

    def __init__(self, particles, grid, kernel, eta: float, gravity: bool):
        if gravity and (kernel.name != "gaussian" or kernel.dim != 3):
            raise ValueError("the h rule 'adaptive' with gravity needs the 3D 'gaussian' kernel")
        self.particles, self.grid, self.kernel = particles, grid, kernel
        self.eta_d = float(eta) ** kernel.dim
        self.gravity = gravity
        n = particles.count
        particles.omega = wp.ones(n, dtype=particles.scalar, device=particles.device)
        particles.zeta = wp.zeros(n, dtype=particles.scalar, device=particles.device)
        self._failed = wp.zeros(1, dtype=wp.int32, device=particles.device)

    def solve(self) -> None:
        """h, density, Omega and zeta of every gas particle at the present positions (the grid built
        over them); a particle whose solve does not converge is counted (failures())."""
        p, k = self.particles, self.kernel
        s = p.scalar
        self._failed.zero_()
        launch(adaptive_h_kernel, dim=p.gas_count, device=p.device,
               inputs=[self.grid.cells, p.position, p.mass, s(self.eta_d), k.kind, k.dim, s(k.q_max), s(k.norm),
                       s(k.edge), int(self.gravity), ITERATIONS, s(TOLERANCE[p.precision]), p.smoothing_length,
                       p.density, p.omega, p.zeta, self._failed])

    def failures(self) -> int:
        """Particles whose last solve did not converge (one read back)."""
        return int(self._failed.numpy()[0])
