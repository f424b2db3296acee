"""Variable h the modern way: h_i = eta (m_i/rho_i)^(1/d) solved with rho_i, per particle.

The density gathers with each particle's own h,

    rho_i = sum_j m_j W(r_ij, h_i)                     (2.5) with h = h_i, self term included,

and h_i is tied to it by h_i = eta (m_i/rho_i)^(1/d) (Springel & Hernquist 2002; Price &
Monaghan 2007). Each particle solves f(h) = rho(h) - m_i (eta/h)^d = 0 from its last h, to
|f| <= TOLERANCE m_i (eta/h)^d, by Newton-Raphson in logarithms: on g(ln h) = ln(rho h^d/(m_i
eta^d)), whose slope dg/d ln h = d + (h/rho) drho/dh is d Omega (below), the step is

    h_new = h exp(-ln(rho/(m_i (eta/h)^d)) / (d + (h/rho) drho/dh)),

exact in one step wherever rho is locally a power of h (as Newton on f itself is not, f being
steep, ~h^-d, below the root and flat above it), and held within a factor 2 of h (a nearly lone
particle, its density mostly its own kernel's, has Omega near 0 and would be sent far off). Measured on the CPU: 2.0 Newton steps a particle a
step in place of 2.8 on the Evrard sphere, 15-30% fewer over the first steps of the other adaptive
scenes, the roots the same to the tolerance. Each step stays inside a bracket that every
evaluation narrows; one that would leave it bisects it instead (doubling or halving h while one
side is still open), so the solve cannot diverge. At the root it keeps

    Omega_i = 1 + (h_i/(d rho_i)) sum_j m_j dW(r_ij, h_i)/dh       the grad-h factor, and
    zeta_i  = (4 pi norm/(3 rho_i h_i)) sum_(j != i) m_j B(r_ij/h_i)  with kernel-softened gravity,

zeta_i = (dh_i/drho_i) sum_(j != i) m_j dpsi(r_ij, h_i)/dh_i, psi and B of physics/gravity.py, the
sum over the point masses too (a point mass's pair with i is softened with h_i as well: without
its term the gas near a sink lost 6% of |W| in the isothermal collapse's last 0.08 t_ff).
With them the symmetric force (physics/force_forms.py, 'gather') is the exact gradient of the
energy sum m (v^2/2 + U(rho)) + W, so momentum and that energy are conserved by construction
(docs/physics.md, "Variable h"). The Newton sums run over q < q_max of each particle's own h,
whatever radius the grid was built for (a query of a larger radius visits more rows).

The cost of an iteration: one sum of rho and drho/dh over the neighbours, as a density pass. On
the CPU the first sum also lists the grid's candidates within LIST_REACH of its radius (up to
LIST_CAPACITY, gather.listing_sum), and the Newton steps sum over that list, not over the grid's
cells (some 6 times as many candidates), wherever it holds every pair of the step's radius in the
grid's order, so that the sums are those of the grid to the last bit (else the step sums over the
grid): on the Evrard sphere at N = 10 659, 54 neighbours, the solve 163 -> 130 ms, at 113
neighbours 302 -> 260 ms (tools/BENCH_NOTES.md). A GPU's solve sums each step over the grid. b,
whose pair term is dearer than the density's, is needed at the root alone: a sum adds it only
where the previous residual was within NEAR_ROOT (Newton's next step then all but surely lands
on the root), and a solve that ends at a sum without it takes one more sum for it. Either way b
is summed at the final h in the same order, so the results do not depend on where it was taken.
Where the adiabatic gas's switch or limiter reads div v and |curl v| (physics/hydro.py), the
sums that take b take their pair terms too, from the predicted velocities, in place of a pass of
their own over the grid (Step sets `gradient`): on the Evrard sphere at N = 10 659 that pass cost
38 ms a step on one CPU thread, the solve 11 ms more with them (tools/BENCH_NOTES.md). Given the
search reach (warpsph/reach.py), a solve of every particle raises it too, once at the root, over
the list (or the grid) of the same sphere: the reach pass's 27 ms there, the solve's ~3.
"""

from typing import Any

import warp as wp

from ..gather import fill, listing_sum, neighbour_sum, precision_struct
from ..kernels import KernelConstants, inv_h_power, kernel_constants, kernel_grad_factor, kernel_w_dh
from ..launch import launch, launch_receivers
from ..neighbors import CellGrid, same_query
from ..reach import no_reach, reach_pair, reach_sum, search_radius
from .gravity import FOUR_PI, kernel_potential_b

ITERATIONS = 60
# |rho - m (eta/h)^d| <= tolerance m (eta/h)^d at the root, reachable in each precision.
TOLERANCE = {"float64": 1e-12, "float32": 2e-6}
# Newton's error squares each step: from |f| <= 100 sqrt(tolerance) m (eta/h)^d the next h is all
# but surely the root, so its sum takes b too (the gravity term, which only the root needs).
NEAR_ROOT = {name: 100.0 * tol ** 0.5 for name, tol in TOLERANCE.items()}
# The CPU's solve lists, in its first sum, the particles within LIST_REACH q_max of its first h
# (up to LIST_CAPACITY), and sums its Newton steps over that list while q_max h stays inside it.
LIST_CAPACITY = 192
LIST_REACH = 1.05

OwnHPairs = precision_struct("OwnHPairs", lambda s: {
    "m": wp.array(dtype=s),
    "v": wp.array(dtype=wp.types.vector(3, s)),
    "kernel": KernelConstants(s),
    "gravity": int,
    "gradient": int,
})


@wp.func
def own_h_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Neighbour j's terms of (rho_i(h), drho_i/dh, sum_(j != i) m_j B(r_ij/h), m_j v_ij . grad W,
    m_j v_ij x grad W) at h = own[0]: the root's terms, B (the Gaussian's, 0 beyond its cut; with
    gravity) and the velocity gradient's (physics/hydro.py; with `gradient`), only where own[1] != 0."""
    c = data.kernel
    h = own[0]
    zero = h - h
    r = wp.sqrt(r2)
    w, dw_dh = kernel_w_dh(c.kind, c.dim, c.q_max, c.norm, c.edge, r, h)
    out = acc
    out[0] = acc[0] + data.m[j] * w
    out[1] = acc[1] + data.m[j] * dw_dh
    if own[1] != zero and j != i:
        if data.gravity != 0:
            out[2] = acc[2] + data.m[j] * kernel_potential_b(r / h, c.q_max, c.edge)
        if data.gradient != 0:
            grad = kernel_grad_factor(c.kind, c.dim, c.q_max, c.norm, c.edge, r, h) * rij
            vij = data.v[i] - data.v[j]
            cross = wp.cross(vij, grad)
            out[3] = acc[3] + data.m[j] * wp.dot(vij, grad)
            out[4] = acc[4] + data.m[j] * cross[0]
            out[5] = acc[5] + data.m[j] * cross[1]
            out[6] = acc[6] + data.m[j] * cross[2]
    return out


own_h_neighbour_sum = neighbour_sum(own_h_pair)
own_h_listing_sum, own_h_listed_sum = listing_sum(own_h_pair, LIST_CAPACITY)
_, reach_listed_sum = listing_sum(reach_pair, LIST_CAPACITY)


@wp.func
def no_sums(h: Any):
    """The sums' start: zero in each of own_h_pair's seven."""
    zero = h - h
    return wp.vector(zero, zero, zero, zero, zero, zero, zero)


@wp.func
def own_h_sums(cells: CellGrid, x: wp.array(dtype=Any), data: Any, i: int, h: Any, at_root: int):
    """own_h_pair's sums over the neighbours within q_max h of particle i, the root's terms with
    `at_root` (else 0)."""
    radius = data.kernel.q_max * h
    return own_h_neighbour_sum(cells, x, x[i], radius, radius, data, wp.vector(h, type(h)(at_root)), i, no_sums(h))


@wp.func
def list_holds(cells: CellGrid, count: int, radius: Any, reach: Any, r: Any):
    """Whether the list of a first sum at `radius` of the candidates within `reach` (gather.listing_sum)
    holds every pair within r in the grid's order."""
    return count <= LIST_CAPACITY and r <= reach and same_query(cells, radius, r)


@wp.func
def own_h_again(cells: CellGrid, x: wp.array(dtype=Any), data: Any, i: int, h: Any, at_root: int, found: Any,
                count: int, radius: Any, reach: Any):
    """own_h_sums at h after a first sum at `radius` that listed its candidates within `reach`
    (gather.listing_sum): over that list where it holds every pair in the grid's order (the same
    sums, bit for bit), else over the grid."""
    r = data.kernel.q_max * h
    if list_holds(cells, count, radius, reach, r):
        return own_h_listed_sum(cells, x, x[i], r, found, count, data, wp.vector(h, type(h)(at_root)), i, no_sums(h))
    return own_h_sums(cells, x, data, i, h, at_root)


def solve_kernel(listed: bool):
    """The solve's kernel: its Newton steps summed over the first sum's list (`listed`, the CPU's:
    a thread keeps LIST_CAPACITY indices) or each over the grid (a GPU's)."""

    @wp.kernel
    def adaptive_h_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, eta_d: Any, iterations: int,
                          tolerance: Any, near_root: Any, h: wp.array(dtype=Any), rho: wp.array(dtype=Any),
                          omega: wp.array(dtype=Any), zeta: wp.array(dtype=Any), div_v: wp.array(dtype=Any),
                          curl_v: wp.array(dtype=Any), failed: wp.array(dtype=wp.int32),
                          newton_steps: wp.array(dtype=wp.int32), q_max: wp.float64, points_start: int, points_end: int,
                          search_reach: wp.array(dtype=Any), receivers: wp.array(dtype=wp.int32)):
        """Solve particle i's h and density together (module docstring); eta_d = eta^d. A particle
        whose solve does not converge in `iterations` has failed[i] = 1 (else 0), and the Newton (or
        bisection) steps it took are added to newton_steps[i] (each particle's own entries: no
        update shared between the CPU's threads). With data.gradient, div v and |curl v|
        at the root too; with a non-empty `search_reach`, its part of the search reach
        (warpsph/reach.py): search_reach[j] raised to h_i for each j in i's sphere. Thread t solves
        particle receivers[t] where that list is given (individual time steps), else particle t.
        zeta's sum takes the point masses too (rows points_start ... points_end - 1):
        their pairs with i are softened with h_i as well."""
        i = wp.tid()
        if receivers.shape[0] > 0:
            i = receivers[i]
        m = data.m
        dim = data.kernel.dim
        hi = h[i]
        zero = hi - hi
        low = zero
        high = zero  # 0: no upper bracket yet
        d = type(hi)(dim)
        at_root = int(0)  # whether the sums hold the root's terms: only near the root (module docstring)
        root_terms = int(data.gravity != 0 or data.gradient != 0)
        if wp.static(listed):
            radius = data.kernel.q_max * hi
            reach = radius * type(hi)(LIST_REACH)
            sums, found, count = own_h_listing_sum(cells, x, x[i], radius, reach, data,
                                                   wp.vector(hi, type(hi)(at_root)), i, no_sums(hi))
        else:
            sums = own_h_sums(cells, x, data, i, hi, at_root)
        converged = int(0)
        taken = int(0)
        for _it in range(iterations):
            density = sums[0]
            target = m[i] * eta_d * inv_h_power(hi, dim)
            f = density - target
            if wp.abs(f) <= tolerance * target:
                converged = 1
                break
            at_root = root_terms * int(wp.abs(f) <= near_root * target)
            if f > zero:  # more mass than eta asks for: h is too large
                high = hi
            else:
                low = hi
            slope = d + hi * sums[1] / density  # d ln f_rho/d ln h, f_rho = rho h^d/(m eta^d): d Omega
            ln_2 = type(hi)(0.6931471805599453)
            h_new = hi * wp.exp(wp.clamp(-wp.log(density / target) / slope, -ln_2, ln_2))
            inside = slope > zero and h_new > low and (high == zero or h_new < high)
            if not inside:
                if high == zero:
                    h_new = type(hi)(2.0) * hi
                elif low == zero:
                    h_new = type(hi)(0.5) * hi
                else:
                    h_new = type(hi)(0.5) * (low + high)
            hi = h_new
            if wp.static(listed):
                sums = own_h_again(cells, x, data, i, hi, at_root, found, count, radius, reach)
            else:
                sums = own_h_sums(cells, x, data, i, hi, at_root)
            taken += 1
        density = sums[0]
        root = sums
        if root_terms != 0 and at_root == 0:
            if wp.static(listed):
                root = own_h_again(cells, x, data, i, hi, 1, found, count, radius, reach)
            else:
                root = own_h_sums(cells, x, data, i, hi, 1)
        failed[i] = 1 - converged
        newton_steps[i] = newton_steps[i] + taken
        h[i] = hi
        rho[i] = density
        omega[i] = type(hi)(1.0) + hi / (d * density) * sums[1]
        z = zero
        if data.gravity != 0:
            b = root[2]
            for k in range(points_start, points_end):
                b += m[k] * kernel_potential_b(wp.length(x[k] - x[i]) / hi, data.kernel.q_max, data.kernel.edge)
            z = type(hi)(FOUR_PI) * data.kernel.norm * b / (type(hi)(3.0) * density * hi)
        zeta[i] = z
        if data.gradient != 0:  # physics/hydro.py's div v and |curl v|, from the same pairs
            div_v[i] = -root[3] / density
            curl_v[i] = wp.length(wp.vector(root[4], root[5], root[6])) / density
        if search_reach.shape[0] > 0:  # reach.py's reach_kernel for particle i, over the same candidates
            sphere = search_radius(q_max, hi)
            if wp.static(listed):
                if list_holds(cells, count, radius, reach, sphere):
                    reach_listed_sum(cells, x, x[i], sphere, found, count, search_reach, hi, i, int(0))
                else:
                    reach_sum(cells, x, x[i], sphere, sphere, search_reach, hi, i, int(0))
            else:
                reach_sum(cells, x, x[i], sphere, sphere, search_reach, hi, i, int(0))

    return adaptive_h_kernel


SOLVE_KERNELS = {True: solve_kernel(True), False: solve_kernel(False)}


@wp.kernel
def count_sum_kernel(counts: wp.array(dtype=wp.int32), total: wp.array(dtype=wp.int64)):
    """total[0] += counts[i] (one launch: on the CPU one thread)."""
    wp.atomic_add(total, 0, wp.int64(counts[wp.tid()]))


class AdaptiveH:
    """The 'adaptive' h rule for one Particles set: solve() sets h, rho, Omega and zeta of the gas."""

    def __init__(self, particles, grid, kernel, eta: float, gravity: bool, gradient: bool = False):
        """`gradient`: each solve also gives div v and |curl v| from the predicted velocities
        (physics/hydro.py's velocity gradient, summed at the root in place of its own pass)."""
        if gravity and (kernel.name != "gaussian" or kernel.dim != 3):
            raise ValueError("the h rule 'adaptive' with gravity needs the 3D 'gaussian' kernel")
        self.particles, self.grid, self.kernel = particles, grid, kernel
        self.eta_d = float(eta) ** kernel.dim
        self.gravity = gravity
        self.gradient = gradient
        n = particles.count
        if particles.omega.shape[0] != n:  # (the adiabatic gas's Hydro, made first, may have made them)
            particles.omega = wp.ones(n, dtype=particles.scalar, device=particles.device)
        if particles.zeta.shape[0] != n:
            particles.zeta = wp.zeros(n, dtype=particles.scalar, device=particles.device)
        self._failed = wp.zeros(n, dtype=wp.int32, device=particles.device)  # of the last solve
        self._newton_steps = wp.zeros(n, dtype=wp.int32, device=particles.device)  # of all its solves
        self._total = wp.zeros(1, dtype=wp.int64, device=particles.device)

    def solve(self, receivers=None, reach=None) -> None:
        """h, density, Omega and zeta of every gas particle at the present positions (the grid built
        over them), or of the particles `receivers` lists (int32 indices) only; a particle whose
        solve does not converge is counted (failures()). With a SearchReach `reach` (every gas
        particle solved), its reach at the solved h too, in place of its own pass."""
        p, k = self.particles, self.kernel
        s = p.scalar
        data = fill(OwnHPairs(s), m=p.mass, v=p.velocity_predicted, kernel=kernel_constants(k, s),
                    gravity=int(self.gravity), gradient=int(self.gradient))
        kernel = SOLVE_KERNELS[not wp.get_device(p.device).is_cuda]
        self._failed.zero_()
        inputs = [self.grid.cells, p.position, data, s(self.eta_d), ITERATIONS, s(TOLERANCE[p.precision]),
                  s(NEAR_ROOT[p.precision]), p.smoothing_length, p.density, p.omega, p.zeta, p.div_v, p.curl_v,
                  self._failed, self._newton_steps, wp.float64(k.q_max), p.gas_count, p.count]
        if reach is not None:
            if receivers is not None:
                raise ValueError("the search reach needs every gas particle solved")
            reach.raised_in_parts(kernel, lambda target, sources: [*inputs, target, sources])
            return
        launch_receivers(kernel, p.gas_count, receivers, device=p.device, inputs=[*inputs, no_reach(p)])

    def iterations(self) -> int:
        """The Newton steps all particles have taken in all solves so far, each one more sum
        over the neighbours than the first (one read back)."""
        return self._sum(self._newton_steps)

    def failures(self) -> int:
        """Particles whose solve did not converge in the last solve (one read back)."""
        return self._sum(self._failed)

    def _sum(self, counts) -> int:
        """The sum of a per-particle count over the gas: one launch, one number read back."""
        self._total.zero_()
        launch(count_sum_kernel, dim=self.particles.gas_count, device=self.particles.device,
               inputs=[counts, self._total])
        return int(self._total.numpy()[0])
