"""The isothermal collapse's measure (warpsph/analysis/isothermal_collapse.py): the region that the
reference's central sink stands for, carried to the SPH gas by mass coordinate; the errors by radius."""

import numpy as np

from warpsph.analysis.isothermal_collapse import radial_profile, sink_region_radius


def test_sink_region_is_the_innermost_gas_holding_the_sink_mass():
    rng = np.random.default_rng(3)
    r = rng.permutation(np.linspace(1.0, 100.0, 100))  # radii 1, 2, ..., 100 in no order
    mass = np.full(100, 0.01)
    assert sink_region_radius(r, mass, 0.0) == 0.0  # no sink yet: the measure is r > 2h as before
    assert sink_region_radius(r, mass, 0.005) == 0.0  # less than one particle's mass
    assert sink_region_radius(r, mass, 0.14) == 14.0  # the 14 innermost particles hold it
    assert sink_region_radius(r, mass, 0.1449) == 14.0  # at most the sink's mass, never more
    assert sink_region_radius(r, mass, 1.0) == 100.0


def test_radial_profile_bins_the_signed_errors():
    """Five particles in r/R bins [0, 0.04), [0.04, 0.08), [0.08, 0.14), [0.14, inf): the empty
    bin is left out, each other bin holds its count and its signed medians, by hand."""
    r = np.array([0.01, 0.05, 0.06, 0.5, 2.0])
    error = np.array([0.1, -0.2, 0.4, 0.05, 1.0])
    rows = radial_profile(r, error, -error, edges=(0.04, 0.08, 0.14))
    assert [(b["lo"], b["hi"], b["n"]) for b in rows] == [(0.0, 0.04, 1), (0.04, 0.08, 2), (0.14, np.inf, 2)]
    assert np.allclose([b["median"] for b in rows], [0.1, 0.1, 0.525], rtol=0, atol=1e-15)
    assert np.allclose([b["median_smoothed"] for b in rows], [-0.1, -0.1, -0.525], rtol=0, atol=1e-15)
