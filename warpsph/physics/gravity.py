"""Gaussian-softened self-gravity by a direct, tiled O(N^2) sum  (A7), (A8), (A13)-(A15).

Each pair (k, j), u = |r_k - r_j|, interacts through the energy and force

    E_kj = -G m_k m_j erf(g u) / u                                         (A7), (A13)
    a_k  = -G m_j (r_k - r_j) / u^3 [erf(g u) - (2/sqrt(pi)) g u exp(-g^2 u^2)]   (A8), (A15)

and a_k = -(1/m_k) grad_k E_kj: d/du [erf(gu)/u] = (2g/sqrt(pi)) exp(-g^2 u^2)/u - erf(gu)/u^2.
erf(g u)/u is the potential at distance u from a Gaussian cloud of unit mass and width 1/g, so far
off (g u >> 1) the pair is Newton's, and as u -> 0 the energy tends to -G m_k m_j (2/sqrt(pi)) g
while the force vanishes (a pair at u = 0 exerts none). The printed (A8) and (A15) lack the factor
g/u on their exponential term (and (A15) prints exp(-g u^2)); the form above is the gradient.

The width 1/g, chosen by `softening`:

    "single"        g = sqrt(f) = 1/h, f = 1/h^2, one h for all particles.  (A7) integrates the
                    kernel of particle a against the point potential 1/|r' - r_j| ("one Monte Carlo
                    integration followed by an exact integration using a kernel estimate"): one
                    cloud of width h meets a point, hence erf(u sqrt f) (docs/physics.md).
    "per_particle"  g = sqrt(f_k f_j / (f_k + f_j)) = 1/sqrt(h_k^2 + h_j^2)  (A14): both clouds are
                    smoothed, each with its own h, so the widths add in quadrature.

    "kernel"        the potential of the SPH kernel itself, the Gaussian continuous at its cut q_c
                    (kernels.py), each particle's own h, the pair's two halves averaged
                    (Price & Monaghan 2007; docs/physics.md, "Softened gravity from the kernel"):

        E_kj = -G m_k m_j [psi(u, h_k) + psi(u, h_j)]/2,   psi(u, h) = P(u/h)/h,
        a_k  = -G m_j [g(u, h_k) + g(u, h_j)]/2 (r_k - r_j),   g(u, h) = M(u/h)/u^3,

                    with M(q) the kernel's mass within q (1 beyond q_c, where both are Newton's
                    exactly) and P = M(q)/q + 4 pi norm B(q), B(q) = int_q^q_c w_c(s) s ds, both
                    in closed form (erf, exp and the taper's polynomials).
                    dpsi/dh = -(4 pi norm/h^2) B(u/h) vanishes beyond q_c h: the h-derivative
                    that the variable-h rule 'adaptive' needs (its zeta terms) is a neighbour sum.

The first two readings differ by design: with every h_j = h the per-particle rule gives g = 1/(sqrt(2) h),
softer than the single-h rule's 1/h, because (A13) smooths both densities of (A6) and (A7) one.
Both energies are symmetric in k and j, so the pair forces are equal and opposite and central:
momentum and angular momentum are kept to rounding. A point mass is a particle with its mass and
its own softening h (h > 0 for every particle); nothing else is special about it.

Series. F(x) = [erf(x) - (2/sqrt(pi)) x exp(-x^2)] / x^3 and erf(x)/x are summed from their Taylor
series for x^2 < 1/4 (13 terms: truncation below 1e-16), which removes the 0/0 at u = 0 and the
cancellation of the two terms of F near it (the direct form loses about 1.5/x^2 ulps, at most 6
at the switch). erf is Warp's builtin `wp.erf` (libm / CUDA erf, a few ulps in float32 and float64).

The sum. Each thread owns one receiver k (gather: no atomics, deterministic); blocks of TILE
source particles (position, mass, h) are loaded once per block into shared memory with
`wp.tile_load` and every thread of the block sums over them. The same kernel runs on the CPU,
where a block is one thread. Any N works: the last tile reads zeros past the end, which are skipped.
On a GPU a small N gives too few threads to fill the card (N = 20 000: 20 000 threads for some
2.7e5 resident), so the sources are cut into `slices` contiguous ranges, one grid of receivers
each, whose partial sums a second pass adds in slice order (deterministic still); the CPU takes
one slice.
"""

import math
from typing import Any

import warp as wp

from ..kernels import GAUSSIAN, taper_terms
from ..launch import every, launch
from ..registry import SOFTENINGS, names

TILE = wp.constant(64)
# The softenings' ids, named in warpsph/registry.py ('single' is what is neither).
PER_PARTICLE = wp.constant(SOFTENINGS["per_particle"].id)
KERNEL = wp.constant(SOFTENINGS["kernel"].id)

TWO_OVER_SQRT_PI = wp.constant(wp.float64(2.0 / math.sqrt(math.pi)))  # float64: a Python float would be float32
FOUR_PI = wp.constant(wp.float64(4.0 * math.pi))
SQRT_PI_OVER_4 = wp.constant(wp.float64(0.25 * math.sqrt(math.pi)))
SERIES_X2 = wp.constant(0.25)  # use the Taylor series where (g u)^2 < 1/4
SERIES_TERMS = wp.constant(13)


@wp.func
def enclosed_mass_fraction(x: Any):
    """F(x) = [erf(x) - (2/sqrt(pi)) x exp(-x^2)] / x^3, finite (4/(3 sqrt(pi))) at x = 0.

    x^3 F(x) is the fraction of a Gaussian cloud of width 1 within radius x.
    Series: (2/sqrt(pi)) sum_{n>=1} (-1)^(n+1) 2n / (n! (2n+1)) x^(2n-2).
    """
    y = x * x
    if y < type(x)(SERIES_X2):
        term = type(x)(2.0) / type(x)(3.0)
        total = term
        for n in range(1, SERIES_TERMS):
            term = -term * y * type(x)(2 * n + 1) / type(x)(n * (2 * n + 3))
            total += term
        return type(x)(TWO_OVER_SQRT_PI) * total
    return (wp.erf(x) - type(x)(TWO_OVER_SQRT_PI) * x * wp.exp(-y)) / (y * x)


@wp.func
def erf_over_x(x: Any):
    """erf(x)/x, finite (2/sqrt(pi)) at x = 0.  Series: (2/sqrt(pi)) sum_n (-1)^n x^(2n) / (n! (2n+1))."""
    y = x * x
    if y < type(x)(SERIES_X2):
        term = type(x)(1.0)
        total = term
        for n in range(0, SERIES_TERMS - 1):
            term = -term * y * type(x)(2 * n + 1) / type(x)((n + 1) * (2 * n + 3))
            total += term
        return type(x)(TWO_OVER_SQRT_PI) * total
    if y > type(x)(36.0):
        return type(x)(1.0) / x  # erf(x) is 1 in either precision beyond x = 6 (erfc(6) ~ 2e-17)
    return wp.erf(x) / x


@wp.func
def taper_integrals(q: Any, q_max: Any, edge: Any):
    """integral of C(s) s^2 and of C(s) s over q_a < s < min(q, q_max), C the 3D Gaussian's taper
    (kernels.py: C = c2 t^2 + c3 t^3, t = (s - q_a)/L), as polynomials in t."""
    c2, c3, width = taper_terms(GAUSSIAN, 3, q_max, edge)
    qa = q_max - width
    t = wp.clamp((q - qa) / width, type(q)(0.0), type(q)(1.0))
    t3 = t * t * t
    second = width * t3 * (c2 * qa * qa / type(q)(3.0) + (type(q)(2.0) * c2 * qa * width + c3 * qa * qa) * t / type(q)(4.0)
                           + (c2 * width * width + type(q)(2.0) * c3 * qa * width) * t * t / type(q)(5.0)
                           + c3 * width * width * t3 / type(q)(6.0))
    first = width * t3 * (c2 * qa / type(q)(3.0) + (c2 * width + c3 * qa) * t / type(q)(4.0)
                          + c3 * width * t * t / type(q)(5.0))
    return second, first


@wp.func
def kernel_mass_over_q3(q: Any, q_max: Any, norm: Any, edge: Any):
    """M(q)/q^3, M the mass fraction of the continuous 3D Gaussian (kernels.py) within q < q_max:
    M(q) = 4 pi norm [(sqrt(pi)/4) q^3 F(q) - int_0^q C(s) s^2 ds], F of enclosed_mass_fraction
    (its series near 0), C the taper; 1/q^3 beyond q_max."""
    if q >= q_max:
        return type(q)(1.0) / (q * q * q)
    inside = type(q)(SQRT_PI_OVER_4) * enclosed_mass_fraction(q)
    if q > type(q)(0.5) * q_max:  # the taper lies beyond q_max - L >= q_max/2: no 0/0 at q = 0
        taper, _first = taper_integrals(q, q_max, edge)
        inside -= taper / (q * q * q)
    return type(q)(FOUR_PI) * norm * inside


@wp.func
def kernel_potential_b(q: Any, q_max: Any, edge: Any):
    """B(q) = int_q^q_max w_c(s) s ds = (e^(-q^2) - e_c)/2 - int_q^q_max C(s) s ds for q < q_max,
    else 0: the part of the kernel's potential beyond M(q)/q, and -(h^2/(4 pi norm)) dpsi/dh."""
    if q >= q_max:
        return type(q)(0.0)
    _second, first = taper_integrals(q, q_max, edge)
    _second_all, first_all = taper_integrals(q_max, q_max, edge)
    return type(q)(0.5) * (wp.exp(-q * q) - edge) - (first_all - first)


@wp.func
def kernel_shape(q: Any, q_max: Any, norm: Any, edge: Any):
    """M(q)/q^3 and the potential's shape h psi = q^2 M(q)/q^3 + 4 pi norm B(q) (1/q beyond q_max)."""
    m_q3 = kernel_mass_over_q3(q, q_max, norm, edge)
    return m_q3, q * q * m_q3 + type(q)(FOUR_PI) * norm * kernel_potential_b(q, q_max, edge)


@wp.func
def half_pair(rkj: Any, m_q3: Any, shape: Any, mj: Any, h: Any, G: Any):
    """Half the kernel-softened pair at k due to j for one h, from M(q)/q^3 and the shape at q = u/h:
    acceleration -G m_j g(u, h) (r_k - r_j)/2 and potential -G m_j psi(u, h)/2."""
    ih = type(h)(1.0) / h
    half = type(h)(0.5) * G * mj
    return -half * m_q3 * ih * ih * ih * rkj, -half * shape * ih


@wp.func
def kernel_pair(rkj: Any, u: Any, mj: Any, h: Any, q_max: Any, norm: Any, edge: Any, G: Any):
    """Half the kernel-softened pair at k due to j for one of the two h's: acceleration
    -G m_j g(u, h) (r_k - r_j)/2 and potential -G m_j psi(u, h)/2 (module docstring)."""
    m_q3, shape = kernel_shape(u / h, q_max, norm, edge)
    return half_pair(rkj, m_q3, shape, mj, h, G)


@wp.func
def pair_softening(hk: Any, hj: Any):
    """g of (A14): sqrt(f_k f_j / (f_k + f_j)) with f = 1/h^2, i.e. 1/sqrt(h_k^2 + h_j^2)."""
    return type(hk)(1.0) / wp.sqrt(hk * hk + hj * hj)


@wp.func
def pair_gravity_acceleration(rkj: Any, u: Any, mj: Any, g: Any, G: Any):
    """Acceleration of k due to j, (A8)/(A15) corrected: -G m_j g^3 F(g u) (r_k - r_j); zero at u = 0.
    Beyond g u = 6 the cloud is a point to double precision (erfc(6) ~ 2e-17): Newton's 1/u^2."""
    x = g * u
    if x > type(x)(6.0):
        return -G * mj / (u * u * u) * rkj
    return -G * mj * g * g * g * enclosed_mass_fraction(x) * rkj


@wp.func
def pair_gravity_potential(u: Any, mj: Any, g: Any, G: Any):
    """Potential at k due to j, E_kj / m_k = -G m_j erf(g u)/u  (A7)/(A13); -G m_j (2/sqrt(pi)) g at u = 0."""
    return -G * mj * g * erf_over_x(g * u)


@wp.func
def softened_pair(rkj: Any, mj: Any, hk: Any, hj: Any, softening: int, g_single: Any, G: Any,
                  cut: wp.vec3d):
    """Acceleration of k due to j and the potential at k, with the softening rule's g, or with
    the kernel's own potential (softening 'kernel': cut = (q_max, norm, edge) of the Gaussian)."""
    u = wp.length(rkj)
    if softening == KERNEL:
        q_max = type(hk)(cut[0])
        norm = type(hk)(cut[1])
        edge = type(hk)(cut[2])
        a_k, phi_k = kernel_pair(rkj, u, mj, hk, q_max, norm, edge, G)
        a_j, phi_j = kernel_pair(rkj, u, mj, hj, q_max, norm, edge, G)
        return a_k + a_j, phi_k + phi_j
    g = g_single
    if softening == PER_PARTICLE:
        g = pair_softening(hk, hj)
    return pair_gravity_acceleration(rkj, u, mj, g, G), pair_gravity_potential(u, mj, g, G)


@wp.kernel
def gravity_direct_kernel(x: wp.array(dtype=Any), m: wp.array(dtype=Any), h: wp.array(dtype=Any), n: int,
                          xr: wp.array(dtype=Any), hr: wp.array(dtype=Any), G: Any, softening: int, g_single: Any,
                          cut: wp.vec3d, accumulate: int, include_self: int,
                          write_potential: int, width: int, chunk: int, slices: int,
                          acc: wp.array(dtype=Any), phi: wp.array(dtype=Any),
                          part_acc: wp.array2d(dtype=Any), part_phi: wp.array2d(dtype=Any),
                          receivers: wp.array(dtype=wp.int32), n_receivers: int):
    """Receiver i (particle receivers[i] where that list is given, else particle i, at xr and hr)
    summed over the sources (x, m, h; n of them) of its slice."""
    t = wp.tid()
    piece = t / width  # this thread's slice of the sources: [piece chunk, (piece + 1) chunk)
    i = t - piece * width
    k = wp.min(i, n_receivers - 1)  # threads past the end (last block) work on a copy of the last receiver,
    if receivers.shape[0] > 0:      # write nothing
        k = receivers[k]
    first = piece * chunk
    end = wp.min(n, first + chunk)
    xk = xr[k]
    hk = hr[k]
    total = xk - xk
    potential = G - G
    for start in range(first, end, TILE):
        xs = wp.tile_load(x, shape=TILE, offset=start, storage="shared")
        ms = wp.tile_load(m, shape=TILE, offset=start, storage="shared")
        hs = wp.tile_load(h, shape=TILE, offset=start, storage="shared")
        for s in range(TILE):
            j = start + s
            if j < end:
                a, phi_kj = softened_pair(xk - xs[s], ms[s], hk, hs[s], softening, g_single, G, cut)
                total += a
                if j != k or include_self != 0:
                    potential += phi_kj
    if i < n_receivers:
        if slices > 1:
            part_acc[piece, i] = total
            part_phi[piece, i] = potential
        else:
            write_gravity(k, total, potential, accumulate, write_potential, acc, phi)


@wp.func
def write_gravity(i: int, total: Any, potential: Any, accumulate: int, write_potential: int,
                  acc: wp.array(dtype=Any), phi: wp.array(dtype=Any)):
    """Add (or write) receiver i's acceleration; write its potential if asked."""
    if accumulate != 0:
        acc[i] = acc[i] + total
    else:
        acc[i] = total
    if write_potential != 0:
        phi[i] = potential


@wp.kernel
def sum_slices_kernel(part_acc: wp.array2d(dtype=Any), part_phi: wp.array2d(dtype=Any), slices: int,
                      accumulate: int, write_potential: int, acc: wp.array(dtype=Any), phi: wp.array(dtype=Any),
                      receivers: wp.array(dtype=wp.int32)):
    i = wp.tid()
    total = part_acc[0, i]
    potential = part_phi[0, i]
    for piece in range(1, slices):
        total += part_acc[piece, i]
        potential += part_phi[piece, i]
    k = i
    if receivers.shape[0] > 0:
        k = receivers[i]
    write_gravity(k, total, potential, accumulate, write_potential, acc, phi)


THREADS_TO_FILL_A_GPU = 1 << 18


def compute_gravity(particles, acceleration, G: float, softening: str = "per_particle", h: float | None = None,
                    accumulate: bool = True, potential=None, include_self: bool = True,
                    slices: int | None = None, kernel=None, receivers=None, sources=None) -> None:
    """Self-gravity of all particles on all particles by the direct sum (the reference for any N).

    acceleration: vec3 array (N) of the particles' precision; gravity is added to it when
        `accumulate` (the default: call after the pressure pass, which overwrites), else written.
    softening: "single" (g = 1/h, `h` required: (A7)/(A8)), "per_particle" (g of (A14) from
        particles.smoothing_length: (A13)-(A15)) or "kernel" (the potential of `kernel`, a 3D
        Gaussian KernelSpec, with each particle's h).
    potential: optional scalar array (N), filled with phi_k = sum_j E_kj / m_k, the sum over every
        j, the self term j = k (-G m_k (2/sqrt(pi)) g_kk, constant while h_k is) included when
        `include_self`, as in the double sums of (A7) and (A13). See `gravitational_energy`.
    No particle is skipped as a receiver (fixed ones get gravity too); the force is 3D Newtonian.
    slices: source ranges summed apart and then added (default: one on the CPU, enough on a GPU
        for about 2^18 threads); any number gives the same sums up to their order.
    receivers: the int32 indices of the particles whose gravity is summed (the active particles of
        individual time steps; the others' entries are left as they are), or None for every one.
    sources: the particles whose gravity is summed (position, mass, smoothing_length, count), where
        they are not `particles` themselves (the domain split's blocks of other ranks'
        particles, warpsph/parallel/ring.py); the self term is then source j = receiver k.
    """
    if softening not in SOFTENINGS:
        raise ValueError(f"softening '{softening}' is unknown; allowed: {', '.join(names(SOFTENINGS))}")
    if softening == "single" and (h is None or not h > 0.0):
        raise ValueError("softening 'single' needs the smoothing length h > 0")
    cut = kernel_cut(softening, kernel)
    sources = particles if sources is None else sources
    n = sources.count
    if n == 0 or particles.count == 0:
        return
    s = particles.scalar
    phi = potential if potential is not None else wp.empty(0, dtype=s, device=particles.device)
    n_receivers = particles.count if receivers is None else len(receivers)
    width = TILE * -(-n_receivers // TILE)
    blocks = -(-n // TILE)
    if slices is None:  # from the sources alone, so a receiver's sum is the same in any list of receivers
        slices = 1 if not wp.get_device(particles.device).is_cuda else THREADS_TO_FILL_A_GPU // (blocks * TILE)
    chunk = TILE * -(-blocks // max(1, min(slices, blocks)))  # whole tiles per slice
    slices = -(-n // chunk)
    parts = (slices, n_receivers) if slices > 1 else (0, 0)
    part_acc = wp.empty(parts, dtype=acceleration.dtype, device=particles.device)
    part_phi = wp.empty(parts, dtype=s, device=particles.device)
    flags = [int(accumulate), int(include_self), int(potential is not None)]
    launch(gravity_direct_kernel, dim=slices * width, block_dim=TILE, device=particles.device,
           inputs=[sources.position, sources.mass, sources.smoothing_length, n, particles.position,
                   particles.smoothing_length, s(G),
                   SOFTENINGS[softening].id, s(1.0 / h if softening == "single" else 0.0), cut, *flags,
                   width, chunk, slices, acceleration, phi, part_acc, part_phi, every(receivers, particles.device),
                   n_receivers])
    if slices > 1:
        launch(sum_slices_kernel, dim=n_receivers, device=particles.device,
               inputs=[part_acc, part_phi, slices, flags[0], flags[2], acceleration, phi,
                       every(receivers, particles.device)])


def kernel_cut(softening: str, kernel) -> wp.vec3d:
    """(q_max, norm, edge) of the kernel softening's Gaussian; zeros for the other softenings."""
    if softening != "kernel":
        return wp.vec3d(0.0, 0.0, 0.0)
    if kernel is None or kernel.name != "gaussian" or kernel.dim != 3:
        raise ValueError("softening 'kernel' needs the 3D 'gaussian' kernel")
    return wp.vec3d(kernel.q_max, kernel.norm, kernel.edge)


def gravitational_energy(particles, potential) -> float:
    """E = 1/2 sum_k m_k phi_k, the double sum (A7)/(A13), from `potential` filled by compute_gravity.

    Synchronises (returns a Python float): for diagnostics, not for the step loop.
    """
    return 0.5 * float(wp.utils.array_inner(particles.mass, potential))
