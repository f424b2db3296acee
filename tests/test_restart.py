"""A restart from a snapshot repeats the uninterrupted run bit for bit (same device)."""

import numpy as np
import pytest

from warpsph.io import load_snapshot
from warpsph.run_folder import RunFolder, read_log
from warpsph.simulation import Simulation

from conftest import scene


@pytest.mark.parametrize("name,changes", [
    ("isothermal_shock", {}),
    ("isothermal_shock", {"run.sort_interval": 3}),
    ("isothermal_shock", {"run.sort_interval": 3, "run.graph": "on"}),
    ("isothermal_shock", {"smoothing_length.rule": "global", "smoothing_length.method": "update"}),
    ("isothermal_shock", {"smoothing_length.rule": "per_particle", "run.precision": "float32"}),
    ("pressureless_collapse_paper", {"initial.n_particles": 200, "smoothing_length.h": 1.5e14,
                                     "run.end_time": 4e11, "run.output_interval": 1e11}),
    ("isothermal_collapse_paper", {"initial.n_particles": 200, "smoothing_length.h": 1.5e14,
                                   "smoothing_length.grad_h_terms": True, "sph.pressure_force": "symmetric",
                                   "run.end_time": 4e11, "run.output_interval": 1e11}),
    ("isothermal_collapse", {"initial.n_particles": 200, "smoothing_length.h": 1.5e14,
                             "run.end_time": 4e11, "run.output_interval": 1e11}),
], ids=["fixed-h", "cell-sorted", "cell-sorted-graph", "global-h-A5", "per-particle-h-float32", "gravity-SI-gravitational-h",
        "gravity-grad-h", "gravity-adaptive-h"])
def test_restart_is_bit_for_bit(tmp_path, name, changes):
    if name == "isothermal_shock":
        changes = {"run.end_time": 8.0, "run.output_interval": 2.0, **changes}
    config = scene(name, **changes)
    Simulation(config, device="cpu", out=tmp_path / "whole").run(figure=False)
    whole = RunFolder(tmp_path / "whole")
    Simulation.from_snapshot(whole.snapshot_path(2), device="cpu", out=tmp_path / "resumed").run(figure=False)
    resumed = RunFolder(tmp_path / "resumed")
    a, b = load_snapshot(whole.snapshot_path(4)), load_snapshot(resumed.snapshot_path(4))
    assert a.step == b.step and a.time == b.time
    for name, values in a.particles.items():
        assert np.array_equal(values, b.particles[name]), name


def test_restart_in_place_keeps_the_log_whole(tmp_path):
    config = scene("isothermal_shock", **{"run.end_time": 4.0, "run.output_interval": 1.0})
    Simulation(config, device="cpu", out=tmp_path).run(figure=False)
    before = read_log(tmp_path)
    Simulation.from_snapshot(RunFolder(tmp_path).snapshot_path(2), device="cpu").run(figure=False)
    after = read_log(tmp_path)
    assert np.array_equal(before["step"], after["step"])
    assert np.array_equal(before["energy"], after["energy"])
