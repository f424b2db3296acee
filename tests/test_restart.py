"""A restart from any snapshot repeats the uninterrupted run bit for bit (same device): every later
snapshot (particles, code-unit restart arrays, integrator state) and every later row of the log,
for every h rule and each shipped scene kind, re-sort steps included (sort_interval 1 re-sorts on
every step, so every restart lands on one)."""

import numpy as np
import pytest

from warpsph.cli import main
from warpsph.io import load_snapshot
from warpsph.run_folder import LOG_NAME, RunFolder, read_log
from warpsph.simulation import Simulation

from conftest import device, scene

SHOCK = {"run.end_time": 5.0, "run.output_interval": 1.0}
CLOUD = {"initial.n_particles": 100, "smoothing_length.h": 1.8e14, "run.end_time": 4e11,
         "run.output_interval": 1e11}
STAR = {"initial.n_particles": 30, "smoothing_length.h": 1.2, "run.end_time": 6.0, "run.output_interval": 1.5}

CASES = {
    "shock-fixed-h": ("isothermal_shock", SHOCK),
    "shock-fixed-h-sorted": ("isothermal_shock", {**SHOCK, "run.sort_interval": 1}),
    "shock-fixed-h-graph": ("isothermal_shock", {**SHOCK, "run.sort_interval": 3, "run.graph": "on"}),
    "shock-global-h-A5": ("isothermal_shock", {**SHOCK, "run.sort_interval": 1, "smoothing_length.rule": "global",
                                               "smoothing_length.method": "update"}),
    "shock-per-particle-h-float32": ("isothermal_shock", {**SHOCK, "run.sort_interval": 1, "run.precision": "float32",
                                                          "smoothing_length.rule": "per_particle"}),
    "pressureless-gravitational-h-SI": ("pressureless_collapse_paper", {**CLOUD, "run.sort_interval": 1}),
    "pressureless-adaptive-h": ("pressureless_collapse", {**CLOUD, "run.sort_interval": 1}),
    # a sink from step 1 taking in gas (and its spin) in 11 more joins over 24 steps and 7 snapshots
    "pressureless-rotating-sink": ("pressureless_collapse", {
        **CLOUD, "run.end_time": 9e11, "run.output_interval": 1.5e11, "initial.angular_velocity": 4.3e-13,
        "sinks.accretion_radius": 8e13, "sinks.density_threshold": 4e-15}),
    "pressureless-sinks": ("pressureless_collapse", {**CLOUD, "run.sort_interval": 3, "run.end_time": 1.3e12,
                                                     "run.output_interval": 2.6e11, "sinks.accretion_radius": 6e13,
                                                     "sinks.density_threshold": 8.8e-14}),
    "isothermal-collapse-global-h-grad-h": ("isothermal_collapse_paper", {**CLOUD, "run.sort_interval": 1,
                                                                          "smoothing_length.grad_h_terms": True,
                                                                          "sph.pressure_force": "symmetric"}),
    "isothermal-collapse-adaptive-h": ("isothermal_collapse", {**CLOUD, "run.sort_interval": 1}),
    "isothermal-collapse-per-particle-h": ("isothermal_collapse_per_particle_h", {**CLOUD, "run.sort_interval": 1}),
    "polytrope-global-h-damped": ("polytrope_relax", {**STAR, "run.sort_interval": 1}),
    "shock-tube-adiabatic-switch-sorted": ("shock_tube_1d", {
        "initial.n_left": 80, "run.end_time": 0.04, "run.output_interval": 0.01, "run.sort_interval": 3,
        "viscosity.switch": "morris_monaghan", "viscosity.balsara": True}),
    "shock-tube-individual-steps-sorted": ("shock_tube_1d", {
        "initial.n_left": 80, "run.end_time": 0.04, "run.output_interval": 0.01, "run.sort_interval": 2,
        "run.time_steps": "individual", "run.block_step": 0.0025}),
    "sound-wave-periodic-graph": ("sound_wave", {"run.end_time": 0.2, "run.output_interval": 0.05,
                                                 "run.sort_interval": 3, "run.graph": "on"}),
}


def assert_same_snapshot(a, b):
    assert (a.step, a.time) == (b.step, b.time)
    assert a.integrator == b.integrator
    for group in ("particles", "restart"):
        for name, values in getattr(a, group).items():
            assert np.array_equal(values, getattr(b, group)[name]), (group, name)


def assert_restarts_repeat(whole_dir, tmp_path, on=None):
    """Restart from every snapshot but the last into a new folder, on device `on` (default: the
    session's); compare what follows."""
    whole = RunFolder(whole_dir)
    paths = whole.snapshot_paths()
    assert len(paths) >= 4
    log = read_log(whole_dir)
    for k, path in enumerate(paths[:-1]):
        resumed = tmp_path / f"from_{k}"
        Simulation.from_snapshot(path, device=on or device(), out=resumed).run(figure=False)
        later = [p.name for p in paths[k + 1:]]
        assert [p.name for p in RunFolder(resumed).snapshot_paths()] == later
        for name in later:
            assert_same_snapshot(load_snapshot(whole.snapshots / name), load_snapshot(resumed / "snapshots" / name))
        resumed_log = read_log(resumed)
        start = load_snapshot(path).step
        assert resumed_log["step"][0] == start
        for column, values in resumed_log.items():
            assert np.array_equal(values, log[column][start:]), (k, column)


@pytest.mark.parametrize("case", CASES)
def test_restart_from_every_snapshot_is_bit_for_bit(tmp_path, case):
    name, changes = CASES[case]
    Simulation(scene(name, **changes), device=device(), out=tmp_path / "whole").run(figure=False)
    assert_restarts_repeat(tmp_path / "whole", tmp_path)


def test_tidal_encounter_restart_is_bit_for_bit(tmp_path, capsys):
    """The encounter restarts bit for bit from every snapshot; its comparison, which follows the
    orbit through every snapshot from t = 0, is refused in a restarted folder, in one line saying why."""
    Simulation(scene("polytrope_relax", **STAR), device=device(), out=tmp_path / "star").run(figure=False)
    config = scene("tidal_capture", **{"initial.star_snapshot": str(tmp_path / "star"), "run.end_time": 4.0,
                                       "run.output_interval": 1.0, "run.sort_interval": 1})
    Simulation(config, device=device(), out=tmp_path / "whole").run(figure=False)
    assert_restarts_repeat(tmp_path / "whole", tmp_path)
    assert main(["compare", str(tmp_path / "from_1")]) == 2
    assert "the tidal_encounter comparison measures the whole run" in capsys.readouterr().err


def test_restart_in_place_keeps_the_log_whole(tmp_path):
    config = scene("isothermal_shock", **{"run.end_time": 4.0, "run.output_interval": 1.0})
    Simulation(config, device=device(), out=tmp_path).run(figure=False)
    before = (tmp_path / LOG_NAME).read_bytes()
    Simulation.from_snapshot(RunFolder(tmp_path).snapshot_path(2), device=device()).run(figure=False)
    assert (tmp_path / LOG_NAME).read_bytes() == before
