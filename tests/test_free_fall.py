"""Tests of the exact pressureless collapse, the reference for the Sec. 5b test (Fig. 5)."""

import math

import numpy as np
import pytest

from warpsph.reference.free_fall import (
    FreeFallCloud,
    enclosed_mass,
    free_fall_time,
    gaussian_enclosed_mass,
    solve_cycloid_phase,
)
from warpsph.reference.shells import smoothed_shell_density

G_SI = 6.674e-11
PAPER_RHO_C, PAPER_A, PAPER_M, PAPER_T = 4.39e-15, 4.6e14, 1.989e30, 9.38e11  # Sec. 5b, SI


def _gaussian_cloud():
    return FreeFallCloud.truncated_gaussian(rho_c=2.0, a=1.0, M=3.0, G=1.0)


def _paper_cloud():
    return FreeFallCloud.truncated_gaussian(PAPER_RHO_C, PAPER_A, PAPER_M, G=G_SI)


def test_cycloid_phase_inverts_the_cycloid():
    eta = np.linspace(0.0, 0.5 * np.pi, 2001)
    phase = eta + np.sin(eta) * np.cos(eta)
    solved = solve_cycloid_phase(phase)
    assert np.max(np.abs(solved + np.sin(solved) * np.cos(solved) - phase)) < 1e-15
    # the inverse amplifies rounding by 1/f' = 1/(2 cos^2): eta is fixed only to ~eps^(1/3) at pi/2
    assert np.max(np.abs(solved - eta)[eta < 1.2]) < 1e-14
    assert np.max(np.abs(solved - eta)) < 1e-5


def test_enclosed_mass_matches_the_exact_gaussian_mass():
    r = np.linspace(0.2, 3.0, 50)  # below, the erf formula itself loses digits to cancellation
    quadrature = enclosed_mass(lambda x: 2.0 * np.exp(-(x**2)), r)
    exact = np.array([gaussian_enclosed_mass(2.0, 1.0, x) for x in r])
    assert np.max(np.abs(quadrature / exact - 1.0)) < 1e-12


def test_truncated_gaussian_radius_encloses_the_mass_and_rejects_too_much():
    cloud = _gaussian_cloud()
    assert abs(cloud.mass / 3.0 - 1.0) < 1e-12
    with pytest.raises(ValueError):
        FreeFallCloud.truncated_gaussian(rho_c=2.0, a=1.0, M=2.0 * math.pi**1.5 * 1.0001)


def test_uniform_sphere_collapses_homologously_on_the_cycloid():
    rho_0, R = 3.0, 2.0
    cloud = FreeFallCloud(lambda r: np.full_like(r, rho_0), R)
    tau = math.sqrt(3.0 / (8.0 * math.pi * rho_0))
    assert cloud.t_ff == pytest.approx(0.5 * math.pi * tau, rel=1e-14)
    r0 = np.linspace(0.0, R, 101)
    for eta in (0.2, 0.7, 1.2, 1.5):
        t = tau * (eta + math.sin(eta) * math.cos(eta))
        r, rho, v = cloud.profiles(t, r0)
        np.testing.assert_allclose(r, r0 * math.cos(eta) ** 2, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(rho[1:], rho_0 * (r0[1:] / r[1:]) ** 3, rtol=1e-11)
        np.testing.assert_allclose(rho, rho_0 / math.cos(eta) ** 6, rtol=1e-11)
        m = cloud.enclosed_mass(r0[1:])
        energy_form = -np.sqrt(2.0 * m * (1.0 / r[1:] - 1.0 / r0[1:]))
        np.testing.assert_allclose(v[1:], energy_form, rtol=1e-9)


def test_mass_is_conserved_on_the_evolved_profile():
    cloud = _gaussian_cloud()
    for fraction in (0.3, 0.7, 0.95):
        r, rho, _ = cloud.profiles(fraction * cloud.t_ff, np.linspace(0.0, cloud.R, 20001))
        mass = np.trapezoid(4.0 * np.pi * r**2 * rho, r)  # trapezoid in r, not in r0
        assert abs(mass / cloud.mass - 1.0) < 1e-6


def test_analytic_stretch_matches_finite_differences():
    cloud = _gaussian_cloud()
    r0 = np.linspace(0.05, cloud.R - 0.05, 40)
    d = 1e-5
    for fraction in (0.2, 0.6, 0.9):
        t = fraction * cloud.t_ff
        numerical = (cloud.radius(r0 + d, t) - cloud.radius(r0 - d, t)) / (2.0 * d)
        np.testing.assert_allclose(cloud.dr_dr0(r0, t), numerical, rtol=1e-8)


def test_velocity_matches_time_derivative_of_radius():
    cloud = _gaussian_cloud()
    r0 = np.linspace(0.0, cloud.R, 40)
    dt = 1e-6 * cloud.t_ff
    for fraction in (0.1, 0.5, 0.9):
        t = fraction * cloud.t_ff
        numerical = (cloud.radius(r0, t + dt) - cloud.radius(r0, t - dt)) / (2.0 * dt)
        np.testing.assert_allclose(cloud.velocity(r0, t), numerical, rtol=1e-7, atol=1e-12)


def test_first_crossing_is_the_central_collapse_for_a_centrally_condensed_cloud():
    cloud = _gaussian_cloud()
    assert cloud.first_crossing_time() == pytest.approx(cloud.t_ff, rel=1e-12)
    assert np.all(cloud.collapse_time(np.linspace(1e-3, cloud.R, 50)) > cloud.t_ff)
    with pytest.raises(ValueError):
        cloud.profiles(1.0001 * cloud.t_ff)


def test_first_crossing_when_density_rises_outward():
    cloud = FreeFallCloud(lambda r: 1.0 + r**2, 1.0)  # outer shells are denser than the mean inside
    t_cross = cloud.first_crossing_time()
    assert t_cross < np.min(cloud.collapse_time(np.linspace(0.0, 1.0, 201)))
    r0 = np.linspace(0.0, 1.0, 2001)
    assert np.all(cloud.dr_dr0(r0, 0.999 * t_cross) > 0.0)
    assert np.any(cloud.dr_dr0(r0, 1.001 * t_cross) <= 0.0)


def test_paper_cloud_sec_5b():
    cloud = _paper_cloud()
    # R: the cut radius that holds 1.989e30 kg of the Gaussian (84% of its untruncated mass)
    assert cloud.R == pytest.approx(7.351e14, rel=1e-3)
    assert cloud.t_ff == pytest.approx(free_fall_time(PAPER_RHO_C, G_SI), rel=1e-14)
    assert cloud.t_ff == pytest.approx(1.0026e12, rel=1e-4)
    assert PAPER_T / cloud.t_ff == pytest.approx(0.93555, rel=1e-4)  # the paper: 0.93
    r, rho, _ = cloud.profiles(PAPER_T, np.linspace(0.0, cloud.R, 4001))
    central_ratio = rho[0] / PAPER_RHO_C
    # The exact central density rises by 1/cos^6(eta) = 51.9, not the paper's "~20": with
    # t/t_ff = 0.9356 the centre has shrunk to cos^2(eta) = 0.268 of its initial radius. The exact
    # centre rises by 20 at 0.892 t_ff (8.94e11 s), and the exact profile smoothed by the paper's
    # Gaussian kernel at that time (h = 4.8e13 m, Fig. 5a) has a central density up by 18.6:
    # the paper's "~20" reads as the resolved (SPH or plotted) centre, not the exact one.
    eta = solve_cycloid_phase(0.5 * math.pi * PAPER_T / cloud.t_ff)
    assert central_ratio == pytest.approx(math.cos(eta) ** -6, rel=1e-10)
    assert 50.0 < central_ratio < 54.0
    # The exact profile at PAPER_T smoothed by the code's shell smoothing (warpsph.reference.shells,
    # what `compare` sets beside the SPH centre): 18.602 on 4000 shells, where the direct
    # quadrature of exp(-r^2/h^2) over the moved shells gives 18.602 too (3e-7 apart); allowed
    # 1e-3, the shells' discretisation being the only error.
    h = 4.8e13
    edges = np.linspace(0.0, cloud.R, 4001)
    moved, _, _ = cloud.profiles(PAPER_T, 0.5 * (edges[1:] + edges[:-1]))
    centre = smoothed_shell_density(np.array([0.0]), moved, np.diff(cloud.enclosed_mass(edges)), h)[0]
    assert centre / PAPER_RHO_C == pytest.approx(18.602, rel=1e-3)
