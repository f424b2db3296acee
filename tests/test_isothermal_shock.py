"""The isothermal shock of Sec. 5a against the exact Riemann solution."""

import pytest

from warpsph.analysis.isothermal_shock import measure
from warpsph.simulation import Simulation

from conftest import device, scene


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for name in ("isothermal_shock", "isothermal_shock_140"):
        folder = tmp_path_factory.mktemp(name)
        config = scene(name)
        Simulation(config, device=device(), out=folder).run(figure=False)
        out[name] = measure(folder, config)
    return out


def relative_error(m, key):
    return abs(m[key] - m[key + "_exact"]) / m[key + "_exact"]


# Tolerances: the measured error (CPU, float64) and a margin of about 0.7 percentage points above
# it, so that a change of the kernel of order 1e-3 of its peak (it moves these measures in their
# third or fourth digit, ~0.1-0.3%) passes and a regression of the scheme by a percent fails. The
# paper's claim for its 94 particles is 5%.
MEASURED = {  # name: {quantity: (measured relative error, allowed)}
    "isothermal_shock": {"shock_speed": (0.0029, 0.01), "rho_star": (0.0021, 0.01), "v_star": (0.0032, 0.01)},
    "isothermal_shock_140": {"shock_speed": (0.0054, 0.012), "rho_star": (0.0003, 0.01), "v_star": (0.0078, 0.015)},
}


@pytest.mark.parametrize("name,quantity", [(n, q) for n, table in MEASURED.items() for q in table])
def test_shock_speed_and_intermediate_state_against_the_exact_solution(runs, name, quantity):
    """Shock speed (fitted over the second half of the run) and the intermediate density and
    velocity between the shocks, against the exact isothermal Riemann solution at t = 20."""
    measured, allowed = MEASURED[name][quantity]
    assert relative_error(runs[name], quantity) < allowed, (relative_error(runs[name], quantity), measured)


def test_float32_agrees_with_float64(tmp_path):
    config = scene("isothermal_shock", **{"run.precision": "float32", "run.end_time": 5.0})
    sim32 = Simulation(config, device=device())
    sim32.run(figure=False)
    sim64 = Simulation(scene("isothermal_shock", **{"run.end_time": 5.0}), device=device())
    sim64.run(figure=False)
    import numpy as np

    # The runs take slightly different steps ((A12) evaluated in each precision) and float32
    # positions near x ~ 100 carry ~1e-5 absolute rounding: densities agree to 1.0e-4 (measured),
    # not 1e-7; allowed 3e-4, a margin of 3 for rounding that the kernel's form can move.
    np.testing.assert_allclose(sim32.particles.density.numpy(), sim64.particles.density.numpy(), rtol=3e-4)
