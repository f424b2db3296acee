"""Kernel estimation by settled particles (Sec. 3-4, Figs. 1-3, Table I): warpsph.settle and
warpsph.reference.densities against the paper's numbers and against exact limits."""

import math

import numpy as np
import pytest

from warpsph.kernels import evaluate, kernel_spec
from warpsph.reference import densities as R
from warpsph.settle import clusters, kernel_estimate, settle

from conftest import device

GUMBEL_SPAN = (-5.0, 15.0)
XI = R.error_points()[:, None]
PAPER_TABLE_I = {4: (0.13, 2.3), 6: (0.19, 1.3), 8: (0.26, 2.2), 10: (0.33, 1.1), 15: (0.51, 1.1), 20: (0.67, 3.2)}


def gumbel_settle(count, h, kernel="gaussian", form="direct", target=None, h_rule=None, steps=20000, jitter=0.0):
    start = R.quantiles(R.gumbel, count, *GUMBEL_SPAN)[:, None] + jitter
    target = R.smoothed(R.gumbel, kernel, h) if target is None else target
    s = settle(start, 1.0 / count, h, target, form=form, kernel=kernel, h_rule=h_rule, steps=steps, device=device())
    return s, kernel_estimate(XI, s.positions, 1.0 / count, s.smoothing_length, kernel)


def gumbel_error(count, h, **kw):
    return R.errors(gumbel_settle(count, h, **kw)[1], R.gumbel(XI)[0])[0]


def pressure_like_term(x, h, n, form):
    """settle with no steps and a flat target (D_s = 1, grad D_s = 0, so rho_ref = 1): its force
    is the pressure-like term -[grad rho/rho^n]_i alone."""
    flat = lambda p: (np.ones(len(p)), np.zeros_like(p))  # noqa: E731
    return settle(x, 1.0 / len(x), h, flat, n=n, form=form, steps=0, device=device())


@pytest.mark.parametrize("n", [1, 2])
def test_direct_form_is_the_gradient_of_the_estimate_of_P(n):
    """(2.19) with P = rho (n = 1) is exactly -(grad rho_sN)_i/rho_i; with P = ln rho (n = 2) it is
    -(1/rho_i) sum_j m_j (ln rho_j/rho_j) grad W_ij."""
    x = np.sort(np.random.default_rng(3).normal(size=(40, 1)), axis=0)
    s = pressure_like_term(x, 0.3, n, "direct")
    u = x - x.T  # u[i, j] = x_i - x_j
    grad = evaluate(kernel_spec("gaussian", 1), np.abs(u).ravel(), 0.3, device=device())[1].reshape(u.shape) * u
    pj = np.log(s.density) if n == 2 else s.density
    expected = -(grad @ (pj / s.density / len(x))) / s.density
    np.testing.assert_allclose(s.force[:, 0], expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("form", ["direct", "symmetric"])
@pytest.mark.parametrize("n", [1, 2])
def test_both_forms_reach_grad_rho_over_rho_to_the_n(n, form):
    """The limit cases: through P' = rho^(1-n), -(1/rho) grad P is -grad rho/rho (P = rho) and
    -grad rho/rho^2 (P = ln rho). For ordered particles of a Gaussian the term tends to
    -grad D_s/D_s^n of the smoothing (3.1) like h^2 ("the correct limit as h -> 0 and N -> oo"),
    down to a floor set by the particle spacing."""
    density = R.gaussian_mixture([1.0 / math.sqrt(math.pi)], [1.0])
    x = R.quantiles(density, 1000, -6.0, 6.0)[:, None]
    inner = np.abs(x[:, 0]) < 1.5
    error = {}
    for h in (0.1, 0.05):
        d_s, grad = R.gaussian_mixture([1.0 / math.sqrt(math.pi)], [1.0], h)(x)
        exact = -grad[inner, 0] / d_s[inner] ** n
        term = pressure_like_term(x, h, n, form).force[inner, 0]
        error[h] = np.max(np.abs(term - exact)) / np.max(np.abs(exact))
    assert error[0.05] < 0.03
    assert error[0.05] < max(error[0.1] / 2.5, 2e-3)


def test_gaussian_smoothing_of_the_two_scale_density_is_3_1():
    """D_s of (4.6) by (3.1), the untruncated Gaussian, equals the quadrature of warpsph's Gaussian,
    cut at 3h and tapered to be continuous there, and the derivative too: the cut and the taper
    move D_s by 4.8e-5 of its peak (its slope by 1.1e-4, at most 5.7e-4 of D_s) here."""
    x = np.linspace(-3, 3, 61)[:, None]
    exact, exact_grad = R.two_scale(0.2)(x)
    quad, quad_grad = R.smoothed(R.two_scale(), "gaussian", 0.2)(x)
    assert np.max(np.abs(quad - exact)) < 7e-5 * exact.max()
    assert np.max(np.abs(quad_grad - exact_grad)) < 1.6e-4 * np.abs(exact_grad).max()
    assert np.max(np.abs(quad / exact - 1.0)) < 8e-4
    assert R.gumbel(np.array([[0.0]]))[0][0] == pytest.approx(math.exp(-1.0))


@pytest.mark.parametrize("h", [0.2, 0.3, 0.45])
def test_settled_gaussian_estimate_of_the_gumbel_density_within_one_percent(h):
    """Fig. 1 / Sec. 3: N = 50, the mean error (3.7) of the Gaussian estimate is below 0.01 (1% of
    D's unit mass per unit length; D peaks at 1/e)."""
    assert gumbel_error(50, h) < 0.01


def test_large_h_error_follows_the_kernel_bias():
    """Fig. 2: for h above the optimum the error is the bias |D_s - D| (form (2.19)); form (2.23)
    settles to rho_s = D_s + (D_s - D) to leading order in h^2, twice the bias. Measured: 0.977 of
    the bias (h = 0.8), 0.918 of twice it (h = 0.45: the next order in h^2 takes 8%); allowed
    0.05 and 0.12 from 1, margins of ~0.03 and ~0.04 for a change of the kernel of 1e-3 of its
    peak, where a window of 0.2 let an error 20% off the bias pass."""
    bias = R.kernel_bias(R.gumbel, "gaussian", 0.8)[0]
    assert gumbel_error(50, 0.8) / bias == pytest.approx(1.0, abs=0.05)
    bias = R.kernel_bias(R.gumbel, "gaussian", 0.45)[0]
    assert gumbel_error(50, 0.45, form="symmetric") / (2 * bias) == pytest.approx(1.0, abs=0.12)


def test_polynomial_kernel_clusters_at_intervals_of_h_and_the_gaussian_does_not():
    """Sec. 3: with (3.9), h = 1, the particles gather in clusters about h apart: measured 6.25
    particles a cluster, 0.889 h apart; allowed >= 3 and 0.89 h +- 0.06 (a margin for a kernel
    change of 1e-3 of its peak; 1.0 +- 0.2 let a spacing 20% off pass). The Gaussian's clusters
    (measured size 1.0, no clustering) stay below 1.2."""
    poly, _ = gumbel_settle(50, 1.0, kernel="polynomial", steps=3000)
    size, interval = clusters(poly.positions, 1.0)
    assert size >= 3.0 and interval == pytest.approx(0.89, abs=0.06)
    for h in (0.2, 0.45):
        gauss, _ = gumbel_settle(50, h)
        assert clusters(gauss.positions, h)[0] < 1.2


def test_table_I_h_per_particle():
    """Table I: h from (4.4), N = 50, settled on the expectation of (4.5) (adaptive D_s). The
    smallest h, at the peak, is the paper's to 10%, and every mean error is below 1e-2. One
    settled run is one draw: the sparse tails settle into one of several states, and runs from
    starts moved by 1e-3 differ by up to 30x (docs/density/table.md). So the paper's mean errors
    are compared through the median of five starts per sigma (the quantiles, and four jittered):
    their average over sigma is 1.60 times the paper's average (measured); allowed 1.1 ... 2.1,
    a margin of 30% because each settled state is one draw of a chaotic settling (a factor-two
    window, 0.5 ... 2, let an estimate four times worse than another pass)."""
    rng = np.random.default_rng(0)
    medians, everything = [], []
    for sigma, (h_min, _) in PAPER_TABLE_I.items():
        target = R.adaptive_smoothed(R.gumbel, sigma, 50, *GUMBEL_SPAN, cells=500)[0]
        runs = []
        for k in range(5):
            jitter = 0.0 if k == 0 else rng.normal(scale=1e-3, size=(50, 1))
            s, est = gumbel_settle(50, 0.3, target=target, h_rule=sigma, jitter=jitter)
            assert s.converged
            if k == 0:
                assert s.smoothing_length.min() == pytest.approx(h_min, rel=0.1)
            runs.append(R.errors(est, target(XI)[0])[0])
        medians.append(np.median(runs))
        everything += runs
    assert max(everything) < 1e-2
    paper = np.mean([m for _, m in PAPER_TABLE_I.values()]) * 1e-3
    assert 1.1 < np.mean(medians) / paper < 2.1, (np.array(medians) * 1e3, paper * 1e3)


def test_settle_with_n_2_on_a_heavy_tailed_density():
    """n = 2 for densities like 1/(x^2 + a^2): D = (2/pi)/(1 + x^2)^2 settles onto its D_s in the
    core. (For n = 2 the mass a pulled-in tail gives back shifts 1/rho_sN by a constant, not
    rho_sN by a factor, so the core takes more of it than with n = 1.)"""

    def density(x):
        s = x[..., 0]
        d = 2.0 / math.pi / (1.0 + s * s) ** 2
        return d, (-4.0 * s / (1.0 + s * s) * d)[..., None]

    count, h = 100, 0.2
    start = R.quantiles(density, count, -60.0, 60.0)[:, None]
    s = settle(start, 1.0 / count, h, R.smoothed(density, "gaussian", h), n=2, device=device())
    assert s.converged
    core = np.abs(s.positions[:, 0]) < 1.0
    assert np.max(np.abs(s.density[core] / s.target[core] - 1.0)) < 0.15


def test_settle_in_3d_onto_a_gaussian_cloud():
    """d = 3, as for a collapsing cloud: a lattice of the 1D quantiles of exp(-x^2) on each axis
    settles onto D = exp(-r^2)/pi^(3/2) smoothed exactly by (3.1) in 3D."""
    q = R.quantiles(R.gaussian_mixture([1.0 / math.sqrt(math.pi)], [1.0]), 7, -6.0, 6.0)
    start = np.stack(np.meshgrid(q, q, q), axis=-1).reshape(-1, 3)
    h = 0.5
    s = settle(start, 1.0 / len(start), h, R.gaussian_mixture([math.pi ** -1.5], [1.0], h), device=device())
    assert s.converged and s.positions.shape == (343, 3)
    core = np.linalg.norm(s.positions, axis=1) < 1.0
    assert np.max(np.abs(s.density[core] / s.target[core] - 1.0)) < 0.07
