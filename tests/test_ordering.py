"""Re-ordering by neighbour-grid bucket changes where particles sit in memory, not the physics."""

import numpy as np

from warpsph.config import resolve
from warpsph.simulation import Simulation

from conftest import device


def test_sorted_run_matches_unsorted_run_by_id():
    results = []
    for interval in (0, 4):
        sim = Simulation(resolve({
            "run": {"end_time": 0.5, "device": device(), "sort_interval": interval},
            "sph": {"dimension": 3},
            "smoothing_length": {"rule": "fixed", "h": 0.3},
            "gravity": {"enabled": True},
            "eos": {"type": "isothermal", "sound_speed": 0.5},
            "initial": {"builder": "random_blob", "n_particles": 300, "seed": 8, "velocity_dispersion": 0.2},
        }))
        sim.run(figure=False)
        state = sim.state()
        order = np.argsort(state["id"])
        results.append({k: state[k][order] for k in ("position", "density", "velocity")})
    ids = sim.particles.id.numpy()
    assert not np.array_equal(ids, np.arange(len(ids)))  # it did re-order
    for key in results[0]:
        # Only the order of each neighbour sum differs: rounding, ~1e-15 relative per pass.
        np.testing.assert_allclose(results[1][key], results[0][key], rtol=1e-10, atol=1e-12)
