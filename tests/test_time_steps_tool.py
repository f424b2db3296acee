"""tools/time_steps.py: one scene run with global and with individual time steps, side by side."""

import sys
from pathlib import Path

import numpy as np

from warpsph.io import load_snapshot
from warpsph.run_folder import RunFolder

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import time_steps  # noqa: E402

from conftest import SCENES, device  # noqa: E402

TINY = ["initial.n_left=40", "run.end_time=0.01", "run.output_interval=0.005", "run.block_step=0.0025"]


def test_both_modes_reach_the_same_output_times(tmp_path, capsys):
    """Both runs end at the scene's end with snapshots at the same times, the same particles (ids),
    positions close (the same flow, stepped differently: within 1e-4 of the tube's length, measured
    1.6e-6 with 45 particles in 4 blocks), and the table names both modes with the global step's
    particle steps = N x its steps."""
    args = [str(SCENES / "shock_tube_1d.toml"), "--device", device(), "--out", str(tmp_path)]
    assert time_steps.main(args + [f"--set={s}" for s in TINY]) == 0
    report = capsys.readouterr().out
    runs = {mode: RunFolder(tmp_path / mode).snapshot_paths() for mode in time_steps.MODES}
    assert [p.name for p in runs["global"]] == [p.name for p in runs["individual"]] and len(runs["global"]) == 3
    last = {mode: load_snapshot(paths[-1]) for mode, paths in runs.items()}
    assert last["global"].time == last["individual"].time == 0.01
    order = {mode: np.argsort(s.particles["id"]) for mode, s in last.items()}
    x = {mode: s.particles["position"][order[mode], 0] for mode, s in last.items()}
    assert np.max(np.abs(x["global"] - x["individual"])) < 1e-4
    rows = [line for line in report.splitlines() if line.startswith(("| global", "| individual"))]
    assert len(rows) == 2
    steps, particle_steps = (float(v) for v in rows[0].split("|")[3:5])
    assert particle_steps == steps * len(order["global"])


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    scene = str(SCENES / "shock_tube_1d.toml")
    assert time_steps.main([scene, "--out", str(tmp_path), "--modes", "global,fast"]) == 2
    assert time_steps.main([scene, "--out", str(tmp_path), "--set", "run.courant"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and "allowed: a comma-separated list of global, individual" in errors[0]
    assert "give section.key=value" in errors[1]
