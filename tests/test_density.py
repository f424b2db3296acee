"""Cell-list density (2.5)/(4.5) equals a brute-force sum over all pairs."""

import numpy as np
import pytest

from warpsph.kernels import evaluate, kernel_spec
from warpsph.neighbors import NeighbourGrid
from warpsph.physics.density import compute_density
from warpsph.state import Particles

from conftest import device


def brute_force_density(x, m, h, spec):
    """rho_i = sum_j m_j W(|x_i - x_j|, h_j), every pair, kernel values from kernels.evaluate."""
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    w = np.stack([evaluate(spec, r[:, j], h[j], device=device())[0] for j in range(len(m))], axis=1)
    return (w * m[None, :]).sum(axis=1)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["gaussian", "cubic_spline"])
@pytest.mark.parametrize("variable_h", [False, True])
def test_grid_density_equals_brute_force(dim, kernel, variable_h):
    rng = np.random.default_rng(dim)
    n = 150
    x = np.zeros((n, 3))
    x[:, :dim] = rng.uniform(-2.0, 2.0, (n, dim))
    m = rng.uniform(0.5, 1.5, n)
    h = rng.uniform(0.3, 0.7, n) if variable_h else np.full(n, 0.5)
    spec = kernel_spec(kernel, dim)
    p = Particles(x, None, m, h, device=device())
    grid = NeighbourGrid(p.position, dim, spec.q_max * h.max())
    grid.build(spec.q_max * h.max())
    compute_density(p, grid, spec, h.max())
    np.testing.assert_allclose(p.density.numpy(), brute_force_density(x, m, h, spec), rtol=1e-12)


def test_grid_shape_follows_dimension():
    """1D data gets an (nx, 1, 1) grid, 2D an (nx, ny, 1) grid."""
    x = np.zeros((10, 3))
    x[:, 0] = np.linspace(0, 100, 10)
    p = Particles(x, None, np.ones(10), np.ones(10), device=device())
    assert NeighbourGrid(p.position, 1, 3.0).shape[1:] == (1, 1)
    assert NeighbourGrid(p.position, 2, 3.0).shape[2] == 1


def test_grid_table_grows_with_the_number_of_points():
    """256 buckets an axis in 3D, or more where 2 N^(1/3) asks for more: a box of 645^3 points
    (2.7e8) with cells of 1.2 occupies 538 cells an axis, which must not share buckets."""
    from warpsph.neighbors import grid_shape

    extent = np.full(3, 645.0)
    assert grid_shape(3, extent, 1.2) == (256, 256, 256)
    shape = grid_shape(3, extent, 1.2, count=645 ** 3)
    assert min(shape) >= 538 and shape[0] * shape[1] * shape[2] <= 2.1 * 645 ** 3


def test_point_masses_take_no_part_in_the_sph_sums():
    """Point masses (listed last) add nothing to the gas density and feel no pressure (Sec. 5d)."""
    from warpsph.eos import EosSpec, compute_pressure
    from warpsph.physics.pressure import compute_pressure_force

    rng = np.random.default_rng(4)
    n, dim = 120, 3
    x = rng.uniform(-1.0, 1.0, (n, 3))
    x[-1] = x[0] + 0.05  # a point mass right beside a gas particle
    m = np.full(n, 1.0 / n)
    m[-1] = 1.0
    h = np.full(n, 0.4)
    spec = kernel_spec("gaussian", dim)
    p = Particles(x, None, m, h, device=device(), point_masses=1)
    grid = NeighbourGrid(p.position, dim, spec.q_max * 0.4, count=p.gas_count)
    grid.build(spec.q_max * 0.4)
    compute_density(p, grid, spec, 0.4)
    gas = slice(0, n - 1)
    expected = brute_force_density(x[gas], m[gas], h[gas], spec)
    np.testing.assert_allclose(p.density.numpy()[gas], expected, rtol=1e-12)
    compute_pressure(EosSpec.isothermal(1.0), p)
    compute_pressure_force(p, grid, spec, "symmetric", 0.4)
    assert np.all(p.acceleration.numpy()[-1] == 0.0)


def brute_force_pressure_acceleration(x, m, h, rho, pres, form, norm, q_max):
    """The three forms of physics/pressure.py summed over every pair in numpy, with the 3D
    Gaussian's gradient written out: grad_i W(r_ij, h) = norm h^-5 [-2 exp(-q^2) - (1/q) dC/dq] r_ij
    for q = r/h < q_max, C = c2 t^2 + c3 t^3 the taper on q > q_max - 1/2, t = 2 (q - q_max + 1/2)."""
    rij = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(rij, axis=-1)

    def grad(hh):  # F[i, j] with h = hh[i, j]
        q = r / hh
        e_c = np.exp(-q_max * q_max)
        c2, c3 = (3.0 + q_max) * e_c, -(2.0 + q_max) * e_c
        t = np.clip(2.0 * (q - q_max + 0.5), 0.0, None)
        taper_slope = 2.0 * t * (2.0 * c2 + 3.0 * c3 * t) / np.maximum(q, 1e-300)
        return np.where(q < q_max, norm * hh ** -5 * (-2.0 * np.exp(-q * q) - taper_slope), 0.0)

    f_hj, f_hi = grad(np.broadcast_to(h[None, :], r.shape)), grad(np.broadcast_to(h[:, None], r.shape))
    if form == "symmetric":
        t = pres / rho**2
        pair = m[None, :] * (t[:, None] * f_hj + t[None, :] * f_hi)
        scale = np.ones_like(rho)
    elif form == "sqrt":
        pair = m[None, :] * (np.sqrt(pres) / rho)[None, :] * f_hj
        scale = 2.0 * np.sqrt(pres) / rho
    else:
        pair = m[None, :] * (pres / rho)[None, :] * f_hj
        scale = 1.0 / rho
    return -scale[:, None] * (pair[:, :, None] * rij).sum(axis=1)


@pytest.mark.parametrize("form", ["direct", "sqrt", "symmetric"])
def test_pressure_forms_equal_brute_force(form):
    """Each force form with h per particle and a polytropic pressure, against the numpy sum."""
    from warpsph.eos import EosSpec, compute_pressure
    from warpsph.physics.pressure import compute_pressure_force

    rng = np.random.default_rng(11)
    n = 160
    x = rng.normal(0.0, 0.8, (n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.35, 0.6, n)
    spec = kernel_spec("gaussian", 3)
    p = Particles(x, None, m, h, device=device())
    grid = NeighbourGrid(p.position, 3, spec.q_max * h.max())
    grid.build(spec.q_max * h.max())
    compute_density(p, grid, spec, h.max())
    compute_pressure(EosSpec.polytropic(0.7, 5.0 / 3.0), p)
    compute_pressure_force(p, grid, spec, form, h.max())
    expected = brute_force_pressure_acceleration(x, m, h, p.density.numpy(), p.pressure.numpy(), form,
                                                 spec.norm, spec.q_max)
    np.testing.assert_allclose(p.acceleration.numpy(), expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
