"""The adiabatic gas: force, energy equation, artificial viscosity and conductivity in one pair sum.

Beyond the paper: its successor (Monaghan & Gingold 1983) added artificial viscosity so that SPH
follows shocks in a gas whose specific internal energy u changes; this is the form modern codes
use (Price 2012, J. Comput. Phys. 231, 759, Sec. 3-4; Price et al. 2018, Phantom, eqs. 34-44).
With each particle's h_a and Omega_a (physics/adaptive_h.py; Omega = 1 for a fixed h), for each
pair a, b at r_ab = x_a - x_b, v_ab = v_a - v_b, w = v_ab . r_ab/|r_ab|:

    a_a     = -sum_b m_b [X_a grad_a W(r_ab, h_a) + X_b grad_a W(r_ab, h_b)]
    du_a/dt =  sum_b m_b X_a v_ab . grad_a W(r_ab, h_a)                              (energy)
              + sum_b m_b alpha_u v_u (u_a - u_b)/rho_ab F_ab                          (conductivity)
    X_a     = (P_a + q_a)/(Omega_a rho_a^2)   (less G zeta_a/(2 Omega_a) in the force, with self-gravity)
    q_a     = -(1/2) rho_a alpha_a (c_a - 2 w) w    where w < 0 (approaching), else 0   (viscosity)

The viscosity is Monaghan (1997)'s signal-velocity form, v_sig = alpha (c + beta |w|) with
beta = 2 alpha, entered per side as Phantom does; alpha_a is the particle's own (constant, or
Morris & Monaghan 1997's switch, integrate.py), times the Balsara (1995) factor
f = |div v|/(|div v| + |curl v| + 1e-4 c/h) where asked. The conductivity is Price (2008)'s:
v_u = sqrt(|P_a - P_b|/rho_ab), rho_ab = (rho_a + rho_b)/2, F_ab = (F(h_a) + F(h_b))/2 with
grad W = F r_ab/|r_ab|. Every term is antisymmetric in the pair or heats exactly what it slows,
so momentum and E = sum m (v^2/2 + u) (+ W) are conserved by the sums (to the step's order in
time). The velocities and u are those predicted for the present positions (integrate.py).

The same pass keeps each particle's largest pair signal speed c_a + c_b - 2 min(w, 0) over its
pairs, |r_ab| < q_max max(h_a, h_b), for the time step, and the velocity-gradient pass gives div v
and |curl v| (for the switch and the limiter), over each particle's own sphere q_max h_a (for the
h rule 'adaptive' the h solve sums them at its root instead, physics/adaptive_h.py):

    div v_a = -(1/rho_a) sum_b m_b v_ab . grad_a W(r_ab, h_a),   curl v_a = -(1/rho_a) sum_b m_b v_ab x grad_a W.

Where h varies the force pass queries each particle within q_max times its search reach
(warpsph/reach.py), which holds every such pair; with one h for all, within q_max h.
"""

from typing import Any

import warp as wp

from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import KernelConstants, kernel_constants, kernel_grad_factor
from ..launch import every, launch, launch_receivers
from ..neighbors import CellGrid
from ..reach import no_reach, own_radius, query_radius, search_radius

wp.set_module_options({"fast_math": True})  # CUDA float32 only, as in physics/density.py


def _hydro_fields(s):
    return {"m": wp.array(dtype=s), "h": wp.array(dtype=s), "rho": wp.array(dtype=s), "p": wp.array(dtype=s),
            "cs": wp.array(dtype=s), "omega": wp.array(dtype=s), "zeta": wp.array(dtype=s),
            "u": wp.array(dtype=s), "v": wp.array(dtype=wp.types.vector(3, s)), "alpha": wp.array(dtype=s),
            "div_v": wp.array(dtype=s), "curl_v": wp.array(dtype=s), "kernel": KernelConstants(s),
            "viscosity": int, "balsara": int, "conductivity": s, "gravity": int, "q_max": wp.float64}


HydroPairs = precision_struct("HydroPairs", _hydro_fields)


@wp.func
def viscosity_alpha(data: Any, i: int):
    """alpha_i, times the Balsara factor where asked."""
    a = data.alpha[i]
    if data.balsara != 0:
        div = wp.abs(data.div_v[i])
        a = a * div / (div + data.curl_v[i] + type(a)(1.0e-4) * data.cs[i] / data.h[i])
    return a


@wp.func
def pressure_side(data: Any, i: int, w: Any):
    """X_i = (P_i + q_i)/(Omega_i rho_i^2) of one side of a pair approaching at w (< 0) or not."""
    rho = data.rho[i]
    x = data.p[i] / (data.omega[i] * rho * rho)
    if data.viscosity != 0 and w < type(w)(0.0):
        x = x - type(w)(0.5) * viscosity_alpha(data, i) * (data.cs[i] - type(w)(2.0) * w) * w / (data.omega[i] * rho)
    return x


@wp.func
def hydro_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Pair ij's (force (x, y, z), du_i/dt, signal speed) of the module docstring; acc[4] keeps the largest
    signal speed. Only the pairs with r < q_max max(h_i, h_j) (the others add nothing to the sums,
    and are no pair for the signal speed)."""
    support = search_radius(data.q_max, wp.max(data.h[i], data.h[j]))
    if r2 >= support * support:
        return acc
    c = data.kernel
    r = wp.sqrt(r2)
    zero = r - r
    g_i = kernel_grad_factor(c.kind, c.dim, c.q_max, c.norm, c.edge, r, data.h[i])
    g_j = kernel_grad_factor(c.kind, c.dim, c.q_max, c.norm, c.edge, r, data.h[j])
    vr = wp.dot(data.v[i] - data.v[j], rij)
    w = zero
    if r > zero:
        w = vr / r
    x_i = pressure_side(data, i, w)
    x_j = pressure_side(data, j, w)
    f_i = x_i
    f_j = x_j
    if data.gravity != 0:
        f_i = f_i - type(r)(0.5) * data.zeta[i] / data.omega[i]
        f_j = f_j - type(r)(0.5) * data.zeta[j] / data.omega[j]
    m = data.m[j]
    force = -m * (f_i * g_i + f_j * g_j) * rij
    du = m * x_i * g_i * vr
    if data.conductivity > zero:
        rho_ij = type(r)(0.5) * (data.rho[i] + data.rho[j])
        v_u = wp.sqrt(wp.abs(data.p[i] - data.p[j]) / rho_ij)
        du += m * data.conductivity * v_u * (data.u[i] - data.u[j]) * type(r)(0.5) * (g_i + g_j) * r / rho_ij
    out = acc + wp.vector(force[0], force[1], force[2], du, zero)
    out[4] = wp.max(acc[4], data.cs[i] + data.cs[j] - type(r)(2.0) * wp.min(w, zero))
    return out


hydro_sum = neighbour_sum(hydro_pair)


@wp.kernel
def hydro_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, fixed: wp.array(dtype=wp.int32),
                 radius: Any, reach: wp.array(dtype=Any), n_gas: int, acc: wp.array(dtype=Any),
                 du_dt: wp.array(dtype=Any), signal_speed: wp.array(dtype=Any), receivers: wp.array(dtype=wp.int32)):
    """Thread t: gas particle receivers[t] where that list is given (individual time steps), else
    the grid's t-th gas particle, point masses (zero force) past the gas; each queried within q_max
    times its reach (warpsph/reach.py), or `radius` for an empty `reach`."""
    i = wp.tid()
    if receivers.shape[0] > 0:
        i = receivers[i]
    elif i < n_gas:
        i = cells.work[i]
    xi = x[i]
    force = xi - xi
    if i < n_gas:
        zero = data.h[i] - data.h[i]
        sums = hydro_sum(cells, x, xi, query_radius(reach, i, data.q_max, radius),
                         own_radius(reach, i, data.q_max, data.h[i], radius), data, 0, i,
                         wp.vector(zero, zero, zero, zero, zero))
        signal_speed[i] = sums[4]
        du_dt[i] = zero
        if fixed[i] == 0:
            force = type(xi)(sums[0], sums[1], sums[2])
            du_dt[i] = sums[3]
    acc[i] = force


def _gradient_fields(s):
    return {"m": wp.array(dtype=s), "h": wp.array(dtype=s), "v": wp.array(dtype=wp.types.vector(3, s)),
            "kernel": KernelConstants(s), "q_max": wp.float64}


GradientPairs = precision_struct("GradientPairs", _gradient_fields)


@wp.func
def gradient_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Pair ij's m_j v_ij . grad W(h_i) and m_j v_ij x grad W(h_i), packed (dot, cross x, y, z)."""
    c = data.kernel
    grad = kernel_grad_factor(c.kind, c.dim, c.q_max, c.norm, c.edge, wp.sqrt(r2), data.h[i]) * rij
    vij = data.v[i] - data.v[j]
    cross = wp.cross(vij, grad)
    return acc + data.m[j] * wp.vector(wp.dot(vij, grad), cross[0], cross[1], cross[2])


gradient_sum = neighbour_sum(gradient_pair)


@wp.kernel
def velocity_gradient_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, rho: wp.array(dtype=Any),
                             radius: Any, reach: wp.array(dtype=Any), div_v: wp.array(dtype=Any),
                             curl_v: wp.array(dtype=Any), receivers: wp.array(dtype=wp.int32)):
    """Particle i's sums over q_max h_i (its own sphere: the pair needs h_i alone) where h varies (a
    non-empty `reach`), else over `radius`."""
    i = wp.tid()
    if receivers.shape[0] > 0:
        i = receivers[i]
    zero = rho[i] - rho[i]
    own = own_radius(reach, i, data.q_max, data.h[i], radius)
    sums = gradient_sum(cells, x, x[i], own, own, data, 0, i, wp.vector(zero, zero, zero, zero))
    div_v[i] = -sums[0] / rho[i]
    curl_v[i] = wp.length(type(x[i])(sums[1], sums[2], sums[3])) / rho[i]


class Hydro:
    """The adiabatic gas's passes for one Particles set, from the [viscosity] section (code units)."""

    def __init__(self, particles, viscosity: dict, gravity: bool, fresh: bool, gradient: bool = False):
        """`fresh`: a new run, whose alpha starts at [viscosity] alpha (a restart keeps its own);
        `gradient`: div v and curl v wanted whatever the viscosity (individual time steps carry
        rho and h with div v)."""
        self.particles = particles
        self.viscosity = viscosity["type"] != "none"
        self.switch = viscosity["switch"] != "constant"
        self.balsara = bool(viscosity["balsara"])
        self.conductivity = float(viscosity["conductivity"])
        self.gravity = gravity
        self.gradient = gradient
        if fresh:
            particles.alpha.fill_(particles.scalar(viscosity["alpha"]))
        if particles.omega.shape[0] == 0:  # a fixed h: Omega = 1
            particles.omega = wp.ones(particles.count, dtype=particles.scalar, device=particles.device)
        if particles.zeta.shape[0] == 0:
            particles.zeta = wp.zeros(particles.count, dtype=particles.scalar, device=particles.device)

    @property
    def needs_gradient(self) -> bool:
        """Whether the switch, the limiter or individual time steps read div v and curl v."""
        return self.gradient or (self.viscosity and (self.switch or self.balsara))

    def velocity_gradient(self, grid, kernel, h_max: float, receivers=None, reach=None) -> None:
        """div v and |curl v| of the gas (or of the particles `receivers` lists) at the present
        positions, from the predicted velocities; with a `reach` (h varies, warpsph/reach.py) each
        particle queries its own sphere, else q_max h_max."""
        p = self.particles
        s = p.scalar
        data = fill(GradientPairs(s), m=p.mass, h=p.smoothing_length, v=p.velocity_predicted,
                    kernel=kernel_constants(kernel, s), q_max=wp.float64(kernel.q_max))
        launch_receivers(velocity_gradient_kernel, p.gas_count, receivers, device=p.device,
                         inputs=[grid.cells, p.position, data, p.density, s(kernel.q_max * h_max),
                                 no_reach(p) if reach is None else reach, p.div_v, p.curl_v])

    def forces(self, grid, kernel, h_max: float, receivers=None, reach=None) -> None:
        """particles.acceleration, du_dt and signal_speed (zero force on fixed particles and point
        masses) of every particle, or of the gas particles `receivers` lists; each particle queried
        within q_max times its `reach` (warpsph/reach.py), or q_max h_max without one."""
        p = self.particles
        s = p.scalar
        data = fill(HydroPairs(s), m=p.mass, h=p.smoothing_length, rho=p.density, p=p.pressure, cs=p.sound_speed,
                    omega=p.omega, zeta=p.zeta, u=p.internal_energy_predicted, v=p.velocity_predicted,
                    alpha=p.alpha, div_v=p.div_v, curl_v=p.curl_v, kernel=kernel_constants(kernel, s),
                    viscosity=int(self.viscosity), balsara=int(self.balsara), conductivity=s(self.conductivity),
                    gravity=int(self.gravity), q_max=wp.float64(kernel.q_max))
        inputs = [grid.cells, p.position, data, p.fixed, s(kernel.q_max * h_max), no_reach(p) if reach is None else reach,
                  p.gas_count, p.acceleration, p.du_dt, p.signal_speed]
        if receivers is None and p.gas_count < p.count:  # the point masses' zero force too: one launch
            launch(hydro_kernel, dim=p.count, device=p.device, inputs=[*inputs, every(None, p.device)])
        else:
            launch_receivers(hydro_kernel, p.gas_count, receivers, inputs, p.device)
