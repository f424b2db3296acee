"""The isothermal collapse's measure (warpsph/analysis/isothermal_collapse.py): the region that the
reference's central sink stands for, carried to the SPH gas by mass coordinate; the errors by radius;
the mass profile's radii; the run's estimator on the reference's mass profile."""

import numpy as np

from warpsph.analysis.isothermal_collapse import (Reference, binned_medians, estimate_on_reference,
                                                   reference_radius, sink_region_radius)


def uniform_sphere(radius: float, mass: float, shells: int = 50, sink: float = 0.0) -> Reference:
    """A reference of uniform density: shells of equal mass, `sink` of it at the centre."""
    boundary_mass = sink + (mass - sink) * np.arange(shells + 1) / shells
    boundary_r = radius * ((boundary_mass - sink) / (mass - sink)) ** (1 / 3)
    rho = np.full(shells, (mass - sink) / (4 / 3 * np.pi * radius ** 3))
    r = 0.5 * (boundary_r[1:] + boundary_r[:-1])
    return Reference(r, rho, np.zeros(shells), np.diff(boundary_mass), boundary_r, boundary_mass, sink, 0.0)


def test_sink_region_is_the_innermost_gas_holding_the_sink_mass():
    rng = np.random.default_rng(3)
    r = rng.permutation(np.linspace(1.0, 100.0, 100))  # radii 1, 2, ..., 100 in no order
    mass = np.full(100, 0.01)
    assert sink_region_radius(r, mass, 0.0) == 0.0  # no sink yet: the measure is r > 2h as before
    assert sink_region_radius(r, mass, 0.005) == 0.0  # less than one particle's mass
    assert sink_region_radius(r, mass, 0.14) == 14.0  # the 14 innermost particles hold it
    assert sink_region_radius(r, mass, 0.1449) == 14.0  # at most the sink's mass, never more
    assert sink_region_radius(r, mass, 1.0) == 100.0


def test_binned_medians_bin_the_signed_errors():
    """Five particles in r/R bins [0, 0.04), [0.04, 0.08), [0.08, 0.14), [0.14, inf): the empty
    bin is left out, each other bin holds its count and its signed medians, by hand."""
    r = np.array([0.01, 0.05, 0.06, 0.5, 2.0])
    error = np.array([0.1, -0.2, 0.4, 0.05, 1.0])
    rows = binned_medians(r, (0.04, 0.08, 0.14), median=error, median_smoothed=-error)
    assert [(b["lo"], b["hi"], b["n"]) for b in rows] == [(0.0, 0.04, 1), (0.04, 0.08, 2), (0.14, np.inf, 2)]
    assert np.allclose([b["median"] for b in rows], [0.1, 0.1, 0.525], rtol=0, atol=1e-15)
    assert np.allclose([b["median_smoothed"] for b in rows], [-0.1, -0.1, -0.525], rtol=0, atol=1e-15)


def test_reference_radius_is_where_the_reference_holds_the_same_mass():
    """Particles at the radii where a uniform sphere holds their mass coordinates (the sink's, the
    gas inside and half their own) have r_ref = r; stretched by 5%, the error is +5%; a particle
    whose mass coordinate lies inside the reference's sink has none."""
    rng = np.random.default_rng(7)
    n = 400
    mass = np.full(n, 0.9 / n)  # the gas; the run's sinks hold 0.1, as the reference's
    coordinate = 0.1 + 0.9 * (np.arange(n) + 0.5) / n
    order = rng.permutation(n)
    r = (2.0 * ((coordinate - 0.1) / 0.9) ** (1 / 3))[order]
    reference = uniform_sphere(2.0, 1.0, sink=0.1)
    radius, m = reference_radius(r, mass, 0.1, reference)
    assert np.allclose(m, coordinate[order], rtol=0, atol=1e-12)
    assert np.allclose(radius, r, rtol=1e-12, atol=0)
    radius, _ = reference_radius(1.05 * r, mass, 0.1, reference)
    assert np.allclose(1.05 * r / radius - 1, 0.05, rtol=0, atol=1e-12)
    radius, m = reference_radius(r, mass, 0.05, reference)  # the run's sink lighter: gas inside 0.1
    assert np.all(np.isnan(radius[m < 0.1])) and np.all(np.isfinite(radius[m >= 0.1])) and np.any(m < 0.1)


def test_estimate_on_reference_gives_the_reference_density():
    """A cubic lattice of unit spacing inside a sphere, against the uniform sphere of the same mass
    and half the radius (density 8): each particle moves radially to half its radius, within a third
    of a spacing (measured 0.24, at the centre, where the lattice's mass coordinate is coarsest), and
    the mean estimate well inside the surface (r < R/2 - 4 h) is 8 to 0.5% (measured +0.17%: the
    move stretches the lattice unevenly; unmoved, it would be 1)."""
    g = np.arange(-9, 10, dtype=float)
    points = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) + 0.01
    points = points[np.linalg.norm(points, axis=1) < 9.0]
    n = len(points)
    radius = (3 * n / (4 * np.pi)) ** (1 / 3)  # the sphere of the lattice's own density, 1
    reference = uniform_sphere(0.5 * radius, float(n), shells=200)
    target, _ = reference_radius(np.linalg.norm(points, axis=1), np.ones(n), 0.0, reference)
    config = {"smoothing_length": {"eta": 1.0}, "sph": {"gaussian_cutoff": 3.0}}
    r, rho, h = estimate_on_reference(points, np.ones(n), np.ones(n), target, config)
    assert np.allclose(r, target, rtol=1e-12, atol=0)
    assert np.max(np.abs(r - 0.5 * np.linalg.norm(points, axis=1))) < 0.3
    inner = r < 0.5 * radius - 4 * np.median(h)
    assert inner.sum() > 200
    assert abs(np.mean(rho[inner]) / 8 - 1) < 0.005
