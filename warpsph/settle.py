"""Settling particles onto a density: the relaxation (3.6) of Sec. 3, on Warp, in d = 1, 2, 3.

    r_i'' = -[grad rho / rho^n]_i + grad D_s / D_s^n - gamma r_i'          (3.6)

with the external term's sign corrected (docs/physics.md): at rest [grad rho/rho^n]_i = grad D_s/D_s^n,
so rho_sN follows D_s, the target density D smoothed with the kernel (2.1). n = 1 suits
Gaussian-like densities, n = 2 densities like 1/(r^2 + a^2) (the paper's choice, for stability).

The pressure-like term is -(1/rho) grad P for the pseudo-pressure P with P' = rho^(1-n):

    n = 1:  P = rho            n = 2:  P = ln rho

estimated by the pressure passes of `physics/pressure.py`, in the two forms the paper compares:
form "direct" is (2.19), the force from the estimate (2.18) of P (with P = rho it is exactly
-(grad rho_sN)_i/rho_i); form "symmetric" is (2.23). Densities are (2.5), or (4.5) with an h per
particle from (4.4) when `h_rule` is a number sigma (Gaussian kernel only), solved at every step
by the per-particle rule of `physics/smoothing_length.py`.

Which form places particles on D: "direct" settles to rho_sN = D_s, so rho_sN - D is the kernel's
bias. "symmetric" adds sum_j m_j grad W_ij / rho_j = grad(W * (n/rho_s)), n the particles' own
density, which is not zero at O(h^2): it settles to rho_s = D_s (1 + (h^2/4) lap D/D), twice the
bias (the Gumbel density at h = 0.45 in 1D: 1.8x; a 3D Gaussian cloud with h = a/2: 24% low at
the centre). Hence the default "direct". Either way a finite N pulls a sparse tail in (an edge
particle cannot feel the full log-slope of D_s), and the rest of the particles gain its mass: the
paper's "for x > 2.5 the estimated density falls below the true density" (Fig. 1).

Units-free convention. (3.6) is a fictitious dynamics; `settle` solves it with lengths in units
of l, the rms distance of the start positions from their centre of mass, and densities in units
of rho_ref, the smallest target density at the start positions. The pseudo sound speed
c = sqrt(P') is then 1 for n = 1 and (rho/rho_ref)^(-1/2) <= 1 for n = 2, time is in units of
l/c(rho_ref) and `gamma` in units of c(rho_ref)/l; for n = 2, P = ln(rho/rho_ref) >= 0 at the
start (a constant in P changes the discrete forces, and negative pressures clump particles).
Positions, h, densities and forces go in and come out in the caller's units; the masses should
add up to the integral of D. gamma = 2 is about critical damping of the slowest mode (wavelength
~8 l, omega ~ pi/4); with gamma = 1 the non-conservative form (2.19) can keep a self-excited
oscillation (1D Gumbel, N = 200), which gamma >= 2 removes.

Integrator: the engine's leapfrog (A9) with the step (A12), lambda = `courant`, and its damping
-gamma v taken implicitly over each kick tau, v <- (v + tau F)/(1 + gamma tau): stable for any
gamma. Converged when the mass-weighted rms of |v_i|/c_i + |F_i| h_i/c_i^2 is below
`tolerance` (F the net force without damping): both the motion and the mismatch of ln rho_sN and
ln D_s over one h are small. The rms, not the max: where h spans several particle spacings the
arrangement within h hardly changes rho_sN, and particles drift there (pairing up) at a residual
~1e-4 long after rho_sN has settled; 1e-3 fixes the errors (3.7) to about three digits.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
import warp as wp

from .integrate import Leapfrog
from .kernels import evaluate, kernel_spec
from .launch import launch
from .neighbors import NeighbourGrid
from .physics.adaptive_h import AdaptiveH
from .physics.density import compute_density
from .physics.pressure import compute_pressure_force
from .physics.smoothing_length import SmoothingLength
from .runtime import default_device, init_warp
from .state import Particles

FORMS = ("direct", "symmetric")  # (2.19) based on (2.18), and (2.23)
_CHECK_EVERY = 10  # steps between convergence checks


@dataclass
class Settled:
    """The state `settle` ends in, in the caller's units."""

    positions: np.ndarray         # (N, d)
    density: np.ndarray           # rho_sN at the particles, (2.5) or (4.5)
    target: np.ndarray            # D_s at the particles
    force: np.ndarray             # (N, d): the right side of (3.6) without damping
    smoothing_length: np.ndarray  # (N,)
    steps: int
    converged: bool
    residual: float               # the convergence measure at the end


@wp.kernel
def pseudo_pressure_kernel(n: int, rho: wp.array(dtype=Any), pressure: wp.array(dtype=Any),
                           sound_speed: wp.array(dtype=Any)):
    """P with P' = rho^(1-n) (n = 1: P = rho; n = 2: P = ln rho) and c = sqrt(P')."""
    i = wp.tid()
    r = rho[i]
    if n == 1:
        pressure[i] = r
        sound_speed[i] = type(r)(1.0)
    else:
        pressure[i] = wp.log(r)
        sound_speed[i] = type(r)(1.0) / wp.sqrt(r)


@wp.kernel
def add_kernel(force: wp.array(dtype=Any), external: wp.array(dtype=Any)):
    i = wp.tid()
    force[i] = force[i] + external[i]


def _padded(points: np.ndarray) -> np.ndarray:
    out = np.zeros((len(points), 3))
    out[:, : points.shape[1]] = points
    return out


def settle(positions, masses, h, target, n: int = 1, form: str = "direct", gamma: float = 2.0,
           steps: int = 20000, tolerance: float = 1e-3, kernel: str = "gaussian", h_rule=None,
           courant: float = 0.3, device: str = "cpu", precision: str = "float64") -> Settled:
    """Settle particles by (3.6) until converged, or for `steps` steps (steps = 0: no motion, the
    forces of the start).

    positions (N, d), d = 1, 2, 3; masses (N,) or one number; h one number or (N,): the smoothing
    length, or where the per-particle solve starts when h_rule = sigma (4.4); target(x) ->
    (D_s, grad D_s), x of shape (N, d), D_s (N,), grad D_s (N, d), host numpy, evaluated at every
    step; n = 1 or 2; form "direct" (2.19) or "symmetric" (2.23); gamma in the units-free
    convention of the module docstring. With an h per particle the sparse edges may keep creeping
    above `tolerance` (see `Settled.converged`): bound the cost with `steps`.
    """
    init_warp()
    if n not in (1, 2):
        raise ValueError(f"n = {n} is not allowed; allowed: 1, 2")
    if form not in FORMS:
        raise ValueError(f"form '{form}' is unknown; allowed: {', '.join(FORMS)}")
    if h_rule is not None and kernel != "gaussian":
        raise ValueError("an h per particle from (4.4) needs the Gaussian kernel")
    x0 = np.asarray(positions, dtype=np.float64)
    count, dim = x0.shape
    spec = kernel_spec(kernel, dim)
    mass = np.broadcast_to(np.asarray(masses, dtype=np.float64), (count,))
    centre = mass @ x0 / mass.sum()
    length = float(np.sqrt(mass @ np.sum((x0 - centre) ** 2, axis=1) / mass.sum()))
    rho_ref = float(np.min(target(x0)[0]))
    force_unit = rho_ref ** (1 - n) / length  # of [grad rho / rho^n]

    def external(x):
        """D_s/rho_ref and the term grad D_s/D_s^n in scaled units, at scaled positions x."""
        d_s, grad = target(x * length)
        d_s = np.reshape(d_s, count) / rho_ref
        if np.any(d_s <= 0.0):
            raise ValueError("the target density D_s is not positive at every particle")
        return d_s, np.reshape(grad, (count, dim)) * (length / rho_ref) / d_s[:, None] ** n

    p = Particles(_padded(x0 / length), None, mass / (rho_ref * length ** dim),
                  np.asarray(h, dtype=np.float64) / length, precision=precision, device=device)
    h_max = float(np.max(p.smoothing_length.numpy()))
    grid = NeighbourGrid(p.position, dim, spec.q_max * h_max)
    rule = None if h_rule is None else SmoothingLength("per_particle", "newton", spec.q_max, p, grid,
                                                       {"sigma": float(h_rule)})
    leapfrog = Leapfrog(p, courant, damping=gamma)
    ext = wp.zeros(count, dtype=p.vector, device=device)

    step, residual = 0, np.inf
    while True:
        if rule is not None:
            h_max = rule.solve()
        grid.build(spec.q_max * h_max)
        compute_density(p, grid, spec, h_max)
        launch(pseudo_pressure_kernel, dim=count, device=device, inputs=[n, p.density, p.pressure, p.sound_speed])
        compute_pressure_force(p, grid, spec, form, h_max)
        d_s, term = external(p.position.numpy()[:, :dim])
        ext.assign(_padded(term))
        launch(add_kernel, dim=count, device=device, inputs=[p.acceleration, ext])
        if step % _CHECK_EVERY == 0 or step == steps:
            c = p.sound_speed.numpy()
            v = np.linalg.norm(p.velocity_half_step.numpy(), axis=1)
            f = np.linalg.norm(p.acceleration.numpy(), axis=1)
            r = v / c + f * p.smoothing_length.numpy() / c ** 2
            residual = float(np.sqrt(mass @ r ** 2 / mass.sum()))
            if (residual < tolerance and step > 0) or step == steps:
                break
        leapfrog.step(1.0)
        step += 1
    return Settled(positions=p.position.numpy()[:, :dim] * length, density=p.density.numpy() * rho_ref,
                   target=d_s * rho_ref, force=p.acceleration.numpy()[:, :dim] * force_unit,
                   smoothing_length=p.smoothing_length.numpy() * length, steps=step,
                   converged=residual < tolerance, residual=residual)


def adaptive_density(positions, masses, h, eta: float, cutoff: float = 3.0, device: str | None = None,
                     precision: str = "float64") -> tuple[np.ndarray, np.ndarray]:
    """(rho, h) of 3D points by the 'adaptive' rule, h = eta (m/rho)^(1/3) solved with the density
    (4.5) of the Gaussian kernel cut at `cutoff` h (physics/adaptive_h.py), as a run's first step
    finds them; `h` is where the solve starts (one number or (N,)). The grid is rebuilt for the
    solved h until its largest h stops growing. `device` None: CUDA where present, else the CPU
    (runtime.default_device), as the maps' interpolation chooses."""
    init_warp()
    device = device or default_device()
    x = np.asarray(positions, dtype=np.float64)
    spec = kernel_spec("gaussian", 3, cutoff)
    p = Particles(x, None, np.broadcast_to(np.asarray(masses, dtype=np.float64), (len(x),)),
                  np.broadcast_to(np.asarray(h, dtype=np.float64), (len(x),)), precision=precision, device=device)
    grid = NeighbourGrid(p.position, 3, spec.q_max * float(np.max(h)))
    solver = AdaptiveH(p, grid, spec, eta, gravity=False)
    h_max = float(np.max(h))
    for _ in range(8):
        grid.build(spec.q_max * h_max)
        solver.solve()
        solved = float(np.max(p.smoothing_length.numpy()))
        if solved <= h_max:
            break
        h_max = solved
    return p.density.numpy(), p.smoothing_length.numpy()


def kernel_estimate(points, positions, masses, h, kernel: str = "gaussian") -> np.ndarray:
    """rho_sN(r) = sum_j m_j W(r - r_j, h_j), (2.5)/(4.5), at any points (P, d): all pairs, with W
    from warpsph.kernels (W(r, h) = h^-d W(r/h, 1))."""
    points = np.asarray(points, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    count, dim = positions.shape
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (count,))
    mass = np.broadcast_to(np.asarray(masses, dtype=np.float64), (count,))
    q = np.linalg.norm(points[:, None, :] - positions[None, :, :], axis=-1) / h
    w = evaluate(kernel_spec(kernel, dim), q.ravel(), 1.0)[0].reshape(q.shape)
    return w @ (mass / h ** dim)


def clusters(positions, h: float, gap: float = 0.2) -> tuple[float, float]:
    """Clustering of 1D particles (Sec. 3, kernel (3.9)): neighbours closer than `gap` times the
    mean spacing belong to one cluster. Returns the mean number of particles per cluster and the
    median distance between neighbouring clusters' centres in units of h."""
    x = np.sort(np.asarray(positions, dtype=np.float64).ravel())
    gaps = np.diff(x)
    starts = np.concatenate([[0], np.nonzero(gaps >= gap * gaps.mean())[0] + 1])
    centres = np.add.reduceat(x, starts) / np.diff(np.append(starts, len(x)))
    interval = float(np.median(np.diff(centres))) / h if len(centres) > 1 else float("nan")
    return len(x) / len(centres), interval
