"""[run] cpu_threads: the CPU device's pair passes split over threads (warpsph/launch.py,
launch_receivers) give the one-thread run bit for bit: each particle's sums are its own, and so
are the h solve's counts."""

import numpy as np
import pytest

from warpsph.simulation import Simulation

from conftest import device, scene

CASES = {
    # 1500 particles (above launch.SPLIT_SMALLEST): the adaptive h solve, div/curl v, force, tree walk
    "evrard-tree": ("evrard_collapse", {"initial.n_particles": 1500, "gravity.method": "tree", "run.max_steps": 4}),
    # individual time steps: the active lists split too
    "sod-individual": ("shock_tube_1d", {"initial.n_left": 1280, "run.end_time": 0.004, "run.output_interval": 0.004,
                                         "run.time_steps": "individual", "run.block_step": 0.001}),
}


@pytest.mark.skipif(device() != "cpu", reason="threads of the CPU device's launches")
@pytest.mark.parametrize("case", CASES)
def test_two_threads_repeat_one_bit_for_bit(case):
    name, changes = CASES[case]
    states, newton_steps = [], []
    for threads in (1, 2):
        sim = Simulation(scene(name, **changes, **{"run.cpu_threads": threads}), device=device())
        sim.run(figure=False)
        states.append(sim.state())
        newton_steps.append(sim.step.smoothing.adaptive.iterations())
    one, two = states
    assert sim.step_count > 1
    for key in one:
        assert np.array_equal(one[key], two[key]), key
    # the h solve's count of its Newton steps too (each particle's own: none lost between threads)
    assert newton_steps[0] == newton_steps[1] > 0


@pytest.mark.skipif(device() != "cpu", reason="threads of the CPU device's launches")
def test_captured_step_is_not_split():
    """A captured step (run.graph = 'on', replayed on the CPU) records the launches of the calling
    thread alone, so no pass is split while it is captured: the replayed run of 1100 particles (the
    reach pass and density of the fixed rule above launch.SPLIT_SMALLEST) is the eager two-thread
    run bit for bit (measured: with the split inside the capture the replayed run went non-finite at
    step 5)."""
    changes = {"initial.n_particles": 1100, "run.max_steps": 6, "run.cpu_threads": 2}
    states = []
    for graph in ("off", "on"):
        sim = Simulation(scene("random_blob_cloud", **changes, **{"run.graph": graph}), device=device())
        sim.run(figure=False)
        states.append(sim.state())
    assert sim.graph is not None and sim.step_count == 6
    for key in states[0]:
        assert np.array_equal(states[0][key], states[1][key]), key
