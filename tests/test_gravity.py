"""Gaussian-softened self-gravity (A7)/(A8), (A13)-(A15): pair functions, the tiled direct sum, fields."""

import math
from typing import Any

import numpy as np
import pytest
import warp as wp

from warpsph.physics.gravity import (TILE, compute_gravity, enclosed_mass_fraction, erf_over_x,
                                     gravitational_energy)
from warpsph.state import Particles

from conftest import device, tolerance

TWO_OVER_SQRT_PI = 2.0 / math.sqrt(math.pi)


@wp.kernel
def _special_functions(x: wp.array(dtype=Any), erf: wp.array(dtype=Any), frac: wp.array(dtype=Any),
                       eox: wp.array(dtype=Any)):
    i = wp.tid()
    erf[i] = wp.erf(x[i])
    frac[i] = enclosed_mass_fraction(x[i])
    eox[i] = erf_over_x(x[i])


def special_functions(x, dtype):
    xs = wp.array(np.asarray(x), dtype=dtype, device=device())
    out = [wp.zeros_like(xs) for _ in range(3)]
    wp.launch(_special_functions, dim=len(xs), inputs=[xs, *out], device=device())
    return [a.numpy().astype(np.float64) for a in out]


def run_gravity(x, m, h, softening="per_particle", h_single=None, precision="float64", G=1.0, include_self=True):
    """Accelerations, potentials and energy from compute_gravity on the CPU."""
    p = Particles(x, None, m, h, precision=precision, device=device())
    acc = wp.zeros(p.count, dtype=p.vector, device=device())
    phi = wp.zeros(p.count, dtype=p.scalar, device=device())
    compute_gravity(p, acc, G, softening, h_single, accumulate=False, potential=phi, include_self=include_self)
    return acc.numpy().astype(np.float64), phi.numpy().astype(np.float64), gravitational_energy(p, phi)


def pair_g(h, softening, h_single):
    """g per pair: 1/h (single, (A7)) or 1/sqrt(h_k^2 + h_j^2) (A14)."""
    if softening == "single":
        return np.full((len(h), len(h)), 1.0 / h_single)
    return 1.0 / np.sqrt(h[:, None] ** 2 + h[None, :] ** 2)


def numpy_gravity(x, m, h, softening="per_particle", h_single=None, G=1.0, include_self=True):
    """The plain O(N^2) sum, math.erf, pair by pair; the pair j = k exerts no force."""
    n = len(m)
    d = x[:, None, :] - x[None, :, :]
    u = np.linalg.norm(d, axis=-1)
    g = pair_g(h, softening, h_single)
    gu = g * u
    erf = np.frompyfunc(math.erf, 1, 1)(gu).astype(np.float64)
    off = ~np.eye(n, dtype=bool)
    frac = np.zeros((n, n))
    frac[off] = (erf[off] - TWO_OVER_SQRT_PI * gu[off] * np.exp(-gu[off] ** 2)) / gu[off] ** 3
    acc = -G * np.einsum("kj,kjc->kc", m[None, :] * g ** 3 * frac, d)
    pot = np.where(off, erf / np.where(off, u, 1.0), TWO_OVER_SQRT_PI * g)
    if not include_self:
        pot[~off] = 0.0
    phi = -G * (pot * m[None, :]).sum(axis=1)
    return acc, phi, 0.5 * (m * phi).sum()


def random_cloud(n, seed=1):
    """Gas particles with various m and h, plus one heavy point mass with a small softening."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    m = rng.uniform(0.5, 1.5, n)
    h = rng.uniform(0.2, 0.5, n)
    x[0], m[0], h[0] = (2.5, 0.0, 0.0), 20.0, 0.05  # the point mass
    return x, m, h


# --- erf and the series ------------------------------------------------------------------------

def test_erf_matches_math_erf():
    """wp.erf (libm on the CPU) against math.erf: to an ulp in float64, to ~2 ulps in float32
    (CUDA's erf: within 2 ulp, conftest.tolerance)."""
    x = np.concatenate([np.linspace(-6.0, 6.0, 1200), np.geomspace(1e-12, 1.0, 50)])
    ref = np.array([math.erf(v) for v in x])
    assert np.max(np.abs(special_functions(x, wp.float64)[0] - ref) / np.abs(ref)) < tolerance("float64", 2.3e-16)
    x32 = x.astype(np.float32).astype(np.float64)
    ref32 = np.array([math.erf(v) for v in x32])
    assert np.max(np.abs(special_functions(x32, wp.float32)[0] - ref32) / np.abs(ref32)) < tolerance("float32", 2.4e-7)


def test_series_and_direct_forms_against_mpmath():
    """F(x) = [erf x - (2/sqrt pi) x e^-x^2]/x^3 and erf(x)/x, across the series switch at x = 1/2."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 40
    x = np.concatenate([[0.0, 1e-9, 1e-4, 0.01, 0.1, 0.3, 0.4999999, 0.5, 0.5000001], np.linspace(0.55, 8.0, 40)])
    frac_ref, eox_ref = [], []
    for v in x:
        if v == 0.0:
            frac_ref.append(4.0 / (3.0 * math.sqrt(math.pi)))
            eox_ref.append(TWO_OVER_SQRT_PI)
            continue
        xm = mpmath.mpf(v)
        frac_ref.append(float((mpmath.erf(xm) - 2 / mpmath.sqrt(mpmath.pi) * xm * mpmath.exp(-xm * xm)) / xm**3))
        eox_ref.append(float(mpmath.erf(xm) / xm))
    _, frac, eox = special_functions(x, wp.float64)
    np.testing.assert_allclose(frac, frac_ref, rtol=tolerance("float64", 2e-15))
    np.testing.assert_allclose(eox, eox_ref, rtol=tolerance("float64", 2e-15))
    _, frac32, eox32 = special_functions(x, wp.float32)
    np.testing.assert_allclose(frac32, frac_ref, rtol=tolerance("float32", 2e-6))
    np.testing.assert_allclose(eox32, eox_ref, rtol=tolerance("float32", 1e-6))


def test_coincident_pair_exerts_no_force_and_has_the_limit_energy():
    """At u = 0: no force, potential -G m_j (2/sqrt(pi)) g."""
    x = np.zeros((2, 3))
    acc, phi, _ = run_gravity(x, np.array([1.0, 3.0]), np.array([0.3, 0.4]), G=2.0)
    assert np.all(acc == 0.0)
    g = 1.0 / math.hypot(0.3, 0.4)
    # each particle: its own cloud (g_kk) plus the other one (g_kj)
    g_self = 1.0 / (math.sqrt(2.0) * np.array([0.3, 0.4]))
    expected = -2.0 * TWO_OVER_SQRT_PI * (np.array([1.0, 3.0]) * g_self + np.array([3.0, 1.0]) * g)
    np.testing.assert_allclose(phi, expected, rtol=tolerance("float64", 1e-15))


# --- the tiled sum -----------------------------------------------------------------------------

@pytest.mark.parametrize("softening", ["single", "per_particle"])
def test_tiled_sum_equals_numpy_sum(softening):
    n = 2 * int(TILE) + 23  # not a multiple of the tile
    x, m, h = random_cloud(n)
    acc, phi, energy = run_gravity(x, m, h, softening, 0.3, G=1.7)
    acc_ref, phi_ref, energy_ref = numpy_gravity(x, m, h, softening, 0.3, G=1.7)
    np.testing.assert_allclose(acc, acc_ref, rtol=1e-12, atol=1e-12 * np.abs(acc_ref).max())
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-12)
    assert energy == pytest.approx(energy_ref, rel=1e-12)
    _, phi_no_self, _ = run_gravity(x, m, h, softening, 0.3, G=1.7, include_self=False)
    np.testing.assert_allclose(phi_no_self, numpy_gravity(x, m, h, softening, 0.3, G=1.7, include_self=False)[1],
                               rtol=1e-12)


def test_accumulate_adds_to_the_given_array():
    x, m, h = random_cloud(70)
    p = Particles(x, None, m, h, device=device())
    base = np.arange(210.0).reshape(70, 3)
    acc = wp.array(base, dtype=p.vector, device=device())
    compute_gravity(p, acc, 1.0)  # accumulate=True is the default
    np.testing.assert_allclose(acc.numpy() - base, numpy_gravity(x, m, h)[0], rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("slices", [2, 5, 1000])
def test_sources_cut_into_slices_give_the_numpy_sums(slices):
    """The GPU's sliced sum (forced here on the CPU): partial sums over contiguous source ranges,
    added in slice order, both written and accumulated (1000 slices: capped at one tile each)."""
    n = 5 * int(TILE) + 11
    x, m, h = random_cloud(n)
    p = Particles(x, None, m, h, device=device())
    acc_ref, phi_ref, _ = numpy_gravity(x, m, h, "per_particle", 0.3, G=1.0)
    acc, phi = wp.zeros_like(p.acceleration), wp.zeros_like(p.mass)
    compute_gravity(p, acc, 1.0, "per_particle", accumulate=False, potential=phi, slices=slices)
    np.testing.assert_allclose(acc.numpy(), acc_ref, rtol=1e-12, atol=1e-12 * np.abs(acc_ref).max())
    np.testing.assert_allclose(phi.numpy(), phi_ref, rtol=1e-12)
    compute_gravity(p, acc, 1.0, "per_particle", slices=slices)
    np.testing.assert_allclose(acc.numpy(), 2 * acc_ref, rtol=1e-12, atol=1e-12 * np.abs(acc_ref).max())


@pytest.mark.parametrize("softening", ["single", "per_particle"])
def test_float32_matches_float64(softening):
    x, m, h = random_cloud(150)
    a64, phi64, _ = run_gravity(x, m, h, softening, 0.3)
    a32, phi32, _ = run_gravity(x, m, h, softening, 0.3, precision="float32")
    assert np.abs(a32 - a64).max() < 1e-5 * np.abs(a64).max()
    assert np.abs(phi32 - phi64).max() < 1e-5 * np.abs(phi64).max()


@pytest.mark.parametrize("softening", ["single", "per_particle"])
def test_momentum_and_angular_momentum_conserved_to_rounding(softening):
    x, m, h = random_cloud(150)
    acc, _, _ = run_gravity(x, m, h, softening, 0.3)
    force = m[:, None] * acc
    scale = np.abs(force).sum()
    assert np.abs(force.sum(axis=0)).max() < 1e-14 * scale
    torque = np.cross(x, force)
    assert np.abs(torque.sum(axis=0)).max() < 1e-14 * np.abs(torque).sum()


@pytest.mark.parametrize("softening", ["single", "per_particle"])
def test_force_is_minus_energy_gradient(softening):
    """m_k a_k = -dE/dr_k by central differences, with a neighbour close enough for the series (g u < 1/2)."""
    x, m, h = random_cloud(40, seed=3)
    k = 5
    x[6] = x[k] + np.array([0.02, -0.03, 0.01])
    acc, _, _ = run_gravity(x, m, h, softening, 0.3)
    step = 1e-5
    grad = np.zeros(3)
    for axis in range(3):
        energies = []
        for sign in (1.0, -1.0):
            xs = x.copy()
            xs[k, axis] += sign * step
            energies.append(run_gravity(xs, m, h, softening, 0.3)[2])
        grad[axis] = (energies[0] - energies[1]) / (2.0 * step)
    np.testing.assert_allclose(-grad / m[k], acc[k], rtol=2e-7)  # ~(step/0.04)^2 + eps E/step


# --- fields against Newton's theorem -----------------------------------------------------------

def cubic_lattice(spacing, radius):
    """Points of a cubic lattice (one point at the origin) within `radius`."""
    n = int(radius / spacing) + 1
    axis = spacing * np.arange(-n, n + 1)
    pts = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    return pts[np.linalg.norm(pts, axis=1) < radius]


def smoothed_gaussian_field(r_vec, mass, width, G=1.0):
    """Field and potential of a Gaussian cloud rho ~ exp(-r^2/width^2): Newton's theorem with
    M(<r) = M [erf(r/w) - (2/sqrt pi)(r/w) exp(-r^2/w^2)], and phi = -G M erf(r/w)/r (at r = 0:
    no field, phi = -G M (2/sqrt pi)/w)."""
    r = np.linalg.norm(r_vec, axis=1)
    q = np.maximum(r, 1e-300) / width
    erf = np.array([math.erf(v) for v in q])
    m_inside = mass * (erf - TWO_OVER_SQRT_PI * q * np.exp(-q * q))
    field = np.where(r[:, None] > 0, -G * m_inside[:, None] * r_vec / np.maximum(r, 1e-100)[:, None] ** 3, 0.0)
    potential = np.where(r > 0, -G * mass * erf / np.maximum(r, 1e-300), -G * mass * TWO_OVER_SQRT_PI / width)
    return field, potential


@pytest.mark.parametrize("softening,h", [("single", 0.5), ("per_particle", 0.4)])
def test_gaussian_cloud_field(softening, h):
    """A Gaussian cloud of width a = 1 on a lattice of spacing d = 0.4 (out to 4.4 a, masses rho d^3).

    Smoothing a Gaussian by a Gaussian gives a Gaussian, so the exact field everywhere is Newton's
    theorem for a cloud of width s: s^2 = a^2 + h^2 for one smoothed cloud against points (A7),
    s^2 = a^2 + 2 h^2 for two smoothed clouds (A13). A lattice has no shot noise (random sampling
    would leave ~1/sqrt(N) ~ 1.4%); what it leaves is aliasing, exp(-(pi/d)^2 w^2 a^2/(a^2 + w^2))
    for softening width w (h or sqrt(2) h): 4e-6 and 3e-7 here, and the energy's Monte Carlo
    self terms are absent by the same token. Tolerances: a few times that, relative to the peak.
    """
    a, d = 1.0, 0.4
    x = cubic_lattice(d, 4.4 * a)
    m = (d**3 / (math.pi ** 1.5 * a**3)) * np.exp(-np.sum(x * x, axis=1) / a**2)
    mass = m.sum()
    acc, phi, energy = run_gravity(x, m, np.full(len(m), h), softening, h)
    w2 = h * h if softening == "single" else 2.0 * h * h
    field, potential = smoothed_gaussian_field(x, mass, math.sqrt(a * a + w2))
    tol = 3e-5 if softening == "single" else 3e-6
    assert np.abs(acc - field).max() < tol * np.abs(field).max()
    assert np.abs(phi - potential).max() < tol * np.abs(potential).max()
    # E = -(G/2) M^2 (2/sqrt(pi)) / sqrt(2 a^2 + w^2): the cloud against its smoothed self
    assert energy == pytest.approx(-0.5 * mass**2 * TWO_OVER_SQRT_PI / math.sqrt(2 * a * a + w2), rel=tol)


@pytest.mark.parametrize("softening", ["single", "per_particle"])
def test_uniform_sphere_field(softening):
    """A uniform sphere, R = 1, on a cubic lattice of spacing d = R/10 (4139 particles), h = 0.1,
    probed by massless particles, more than 4 softening widths w (h or sqrt(2) h) from the surface,
    where the Gaussian tail carries < 1e-7 of the mass. Newton's theorem: G rho (4 pi/3) r inside
    (rho = m/d^3), G M/r^2 outside. A lattice has no shot noise (random sampling: ~1/sqrt(N) =
    1.5%). What it leaves is the stepped surface: it keeps cubic symmetry, so its field has no
    l = 1, 2, 3 multipoles, and its l = 4 part, from a surface layer of mass fraction ~3 d/R, falls
    as (R/r)^4 outside and rises as (r/R)^2 inside, relative to the field. Measured: 0.27 (d/R)
    (R/r)^4 and 0.14 (d/R)(r/R)^2; the test asks for (d/R)(R/r)^4 and (d/R)(r/R)^2.
    """
    R, d, h = 1.0, 0.1, 0.1
    lattice = cubic_lattice(d, R)
    rng = np.random.default_rng(7)
    directions = rng.normal(size=(60, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    radii = np.concatenate([rng.uniform(0.1 * R, 0.43 * R, 30), rng.uniform(1.6 * R, 3.0 * R, 30)])
    probes = directions * radii[:, None]
    x = np.concatenate([lattice, probes])
    m = np.concatenate([np.ones(len(lattice)), np.zeros(len(probes))])
    acc, _, _ = run_gravity(x, m, np.full(len(m), h), softening, h)
    probe_acc = acc[len(lattice):]
    inside = radii < R
    expected = np.where(inside[:, None], -(4.0 * math.pi / 3.0) * (1.0 / d**3) * probes,
                        -m.sum() * probes / radii[:, None] ** 3)
    error = np.linalg.norm(probe_acc - expected, axis=1) / np.linalg.norm(expected, axis=1)
    bound = np.where(inside, (d / R) * (radii / R) ** 2, (d / R) * (R / radii) ** 4)
    assert np.all(error < bound), (error / bound).max()
