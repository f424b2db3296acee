"""Tests of the 1D Lagrangian collapse code, the reference for the Sec. 5c test (Fig. 6)."""

import math

import numpy as np
import pytest

from warpsph.reference.free_fall import FreeFallCloud, free_fall_time, solve_cycloid_phase
from warpsph.reference.lagrangian_collapse import run_collapse


def _uniform(r):
    return np.ones_like(r)


def _bonnor_ebert(xi_max, n=3000):
    """(xi, rho / rho_c) of the isothermal sphere: psi'' + 2 psi' / xi = exp(-psi), rho = exp(-psi).

    RK4 from the series psi = xi^2/6 - xi^4/120 at xi = 1e-3; r = xi c / sqrt(4 pi G rho_c).
    """
    def slope(x, y):
        return np.array([y[1], np.exp(-y[0]) - 2.0 * y[1] / x])

    xi = np.linspace(1e-3, xi_max, n)
    y = np.array([xi[0] ** 2 / 6 - xi[0] ** 4 / 120, xi[0] / 3 - xi[0] ** 3 / 30])
    psi = [y[0]]
    for a, b in zip(xi[:-1], xi[1:]):
        h = b - a
        k1 = slope(a, y)
        k2 = slope(a + h / 2, y + h / 2 * k1)
        k3 = slope(a + h / 2, y + h / 2 * k2)
        k4 = slope(b, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        psi.append(y[0])
    return np.concatenate(([0.0], xi)), np.exp(-np.concatenate(([0.0], psi)))


@pytest.mark.parametrize("spacing", ["mass", "radius"])
def test_pressureless_uniform_sphere_follows_the_cycloid(spacing):
    t_end = 0.9 * free_fall_time(1.0)
    run = run_collapse(_uniform, 1.0, None, 0.0, 200, t_end, spacing=spacing)
    cos2 = math.cos(solve_cycloid_phase(0.5 * math.pi * 0.9)) ** 2  # r / r0 of every shell
    r0, r = run.r[0], run.r[-1]
    inner = (r0 > 0.0) & (r0 <= 0.5)
    # measured 6.4e-5 (the time step's error; the 1D code has no SPH kernel); allowed 2e-4, a
    # margin of 3 for rounding across platforms, far below a first-order slip of the shells
    assert np.max(np.abs(r[inner] / (r0[inner] * cos2) - 1.0)) < 2e-4
    assert np.max(run.viscous_heat) < 1e-12 * abs(run.gravitational[0])  # not a shock: no heat


def test_pressureless_gaussian_cloud_matches_the_exact_collapse():
    cloud = FreeFallCloud.truncated_gaussian(rho_c=1.0, a=1.0, M=0.8 * math.pi**1.5)
    t = 0.9 * cloud.t_ff
    run = run_collapse(cloud.rho0, cloud.R, None, 0.0, 100, t)
    exact_r = cloud.radius(run.r[0], t)
    # Without pressure each boundary obeys its shell's exact equation of motion, so only the time
    # step separates them (measured 6e-5), and each shell's density equals the exact mean density
    # between its exact boundaries, the outer layers included (measured 1.7e-4).
    assert np.max(np.abs(run.r[-1][1:] / exact_r[1:] - 1.0)) < 1e-3
    exact_mean = np.diff(run.m) / (4.0 / 3.0 * np.pi * np.diff(exact_r**3))
    assert np.max(np.abs(run.rho[-1] / exact_mean - 1.0)) < 1e-3
    # Against the exact point density at the shell's mid-volume radius, the difference is the
    # shell average of a curved profile: largest for the central shell, a sphere over which the
    # density peaks (measured 1.1% for 100 shells, 1.5% for 50), below 0.16% elsewhere. Hence 2%
    # on the inner 90% of the mass; the outer 10% agrees as well, since nothing there is special.
    point = cloud.density(run.r_shell[0], t)
    inner = np.cumsum(np.diff(run.m)) <= 0.9 * run.m[-1]
    assert np.max(np.abs(run.rho[-1][inner] / point[inner] - 1.0)) < 0.02
    assert np.max(np.abs(run.rho[-1][1:] / point[1:] - 1.0)) < 0.005


def _energy_errors(factors, **kwargs):
    errors = []
    for f in factors:
        run = run_collapse(n_shells=40, cfl=0.25 * f, free_fall_factor=0.02 * f, **kwargs)
        errors.append(run.relative_energy_error)
    return np.array(errors), run


def test_energy_is_conserved_in_an_isothermal_collapse_with_gravity():
    # unit mass and radius, 2 K_thermal / |W| = 5 c^2 = 0.5: collapses, central density up ~23
    t_end = 0.9 * free_fall_time(3.0 / (4.0 * np.pi))
    errors, run = _energy_errors(
        (1.0, 0.5), rho0=_uniform, R=1.0, M=1.0, sound_speed=math.sqrt(0.1), t_end=t_end, G=1.0
    )
    assert run.rho[-1][0] > 10.0 * run.rho[0][0]
    assert errors[0] < 1e-4  # measured 5.6e-5 (40 shells), relative to max |W|
    assert errors[1] < 0.35 * errors[0]  # second order: measured ratio 0.26


def test_energy_is_conserved_through_a_shock_without_gravity():
    # a sphere thrown at the centre at Mach 2: a reflected shock, where the viscosity turns
    # kinetic energy into heat (7% of the initial kinetic energy by t = 0.8)
    errors, run = _energy_errors(
        (1.0, 0.5), rho0=_uniform, R=1.0, M=1.0, sound_speed=0.5, t_end=0.8, G=0.0,
        velocity0=lambda r: -np.ones_like(r),
    )
    assert run.viscous_heat[-1] > 0.05 * run.kinetic[0]
    assert errors[0] < 1e-4  # measured 3.8e-5, relative to max internal energy
    assert errors[1] < 0.35 * errors[0]  # second order: measured ratio 0.18


def test_bonnor_ebert_sphere_stays_static():
    xi, rho = _bonnor_ebert(3.0)  # stable: below the critical xi = 6.45
    r = xi / math.sqrt(4.0 * math.pi)  # G = c = rho_c = 1
    R = r[-1]
    times = np.linspace(0.1, 5.0 * R, 50)  # five sound-crossing times
    run = run_collapse(
        lambda x: np.interp(x, r, rho), R, None, 1.0, 30, times[-1],
        external_pressure=rho[-1], output_times=times,
    )
    v_max = np.max(np.abs(run.v), axis=1)
    # the discrete equilibrium differs from the continuous one at first order in the shell
    # size, so the sphere rings at a small amplitude (measured 3.2e-3 c with 30 shells, 1.9e-3
    # with 60) that the linear viscosity slowly damps
    assert np.max(v_max) < 0.01
    assert np.max(v_max[25:]) <= np.max(v_max[:25])
    assert np.max(np.abs(run.rho[-1] / run.rho[0] - 1.0)) < 0.02
    assert run.relative_energy_error < 1e-8


# Sec. 5c, Fig. 6: 1 M_sun, T = 5 K, mu = 1 (c = 203.9 m/s), from the Sec. 5b cloud at rest
G_SI, M_SUN, C_5K = 6.674e-11, 1.989e30, 203.9


def _fig6_cloud():
    return FreeFallCloud.truncated_gaussian(4.39e-15, 4.6e14, M_SUN, G_SI)


def _fig6_run(n_shells, **kwargs):
    cloud = _fig6_cloud()
    t_end = 1.5 * cloud.t_ff
    return run_collapse(cloud.rho0, cloud.R, M_SUN, C_5K, n_shells, t_end, G_SI, **kwargs)


def test_a_sink_that_is_never_reached_changes_nothing():
    t_end = 0.9 * free_fall_time(3.0 / (4.0 * np.pi))
    kwargs = dict(rho0=_uniform, R=1.0, M=1.0, sound_speed=math.sqrt(0.1), n_shells=40, t_end=t_end)
    plain, with_sink = run_collapse(**kwargs), run_collapse(**kwargs, sink_radius=1e-6)
    assert np.array_equal(plain.r, with_sink.r) and np.array_equal(plain.total, with_sink.total)
    assert with_sink.n_accreted[-1] == 0 and with_sink.sink_mass[-1] == 0.0
    assert np.all(plain.sink_gravitational == 0.0) and np.all(plain.accreted == 0.0)


def test_without_a_sink_the_fig6_core_goes_singular_before_1p5_free_fall_times():
    with pytest.raises(RuntimeError, match="singular core"):
        _fig6_run(50)  # at t = 1.4247 t_ff (1.4097 with 300 shells)


def test_with_a_sink_the_fig6_collapse_conserves_mass_and_energy():
    cloud = _fig6_cloud()
    runs = [_fig6_run(50, sink_radius="default", cfl=0.25 * f, free_fall_factor=0.02 * f)
            for f in (1.0, 0.5)]
    run = runs[0]
    assert run.t[-1] == 1.5 * cloud.t_ff and run.sink_radius == 1e-3 * cloud.R
    # accretion starts just before the core would have gone singular (1.4208 t_ff) and takes 7
    # of the 50 shells, 0.14 M (0.143 M with 300 shells)
    assert 1.40 < np.nanmin(run.accretion_time) / cloud.t_ff < 1.4247
    assert run.n_accreted[-1] == 7 and np.isclose(run.sink_mass[-1], 0.14 * M_SUN)
    # mass: the gas left on the grid plus the sink
    k = run.n_accreted[-1]
    gas = np.sum(run.rho[-1, k:] * 4.0 / 3.0 * np.pi * np.diff(run.r[-1, k:] ** 3))
    assert abs(gas + run.sink_mass[-1] - M_SUN) < 1e-12 * M_SUN
    assert np.all(np.isnan(run.rho[-1, :k])) and run.r[-1, k] == 0.0
    r_shell, rho, v = run.shell_profile(-1)
    assert len(r_shell) == 50 - k and np.all(np.diff(r_shell) > 0.0) and v[0] < -4.0 * C_5K
    # energy, with the booked sink terms: the gravitational energy booked at the sink is about
    # 16 times the initial |W| (the scale here); the error arises as the innermost boundaries
    # plunge towards the sink and is second order (measured 5.0e-4, 0.87% of the initial |W|,
    # and a ratio 0.24 for half the steps)
    errors = [r.relative_energy_error for r in runs]
    assert np.max(np.abs(run.sink_gravitational)) > 10.0 * abs(run.gravitational[0])
    assert errors[0] < 1e-3
    assert errors[1] < 0.3 * errors[0]


def test_the_fig6_profile_outside_the_sink_does_not_depend_on_the_sink_radius():
    cloud = _fig6_cloud()
    runs = [_fig6_run(50, sink_radius=f * cloud.R) for f in (1e-3, 4e-3)]
    k = max(r.n_accreted[-1] for r in runs)  # the same here: 7
    outside = runs[0].m[k:-1] >= 0.1 * M_SUN  # shells on both grids, outside 10% of the mass
    rho_a, rho_b = (r.rho[-1, k:][outside] for r in runs)
    # measured 8.2e-6 for the innermost shell on the grid, below 1e-7 for the others; with 300
    # shells 1.7% for the innermost one (its inner face moved to the centre in one run only),
    # below 1e-6 for the others
    assert np.max(np.abs(rho_b / rho_a - 1.0)) < 1e-4
    assert runs[0].sink_mass[-1] == runs[1].sink_mass[-1]
