"""tools/bench_scene.py --over-run: a whole run timed in blocks, each row's steps those the run took
(checked against a plain run of the same scene), its times rising to the end time. Evrard's sphere
at N = 100 to t = 0.5, direct gravity (well under a second of stepping on the CPU)."""

import sys
from pathlib import Path

import pytest
from conftest import device

from warpsph.config import load_scene
from warpsph.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import bench_scene  # noqa: E402


def test_over_run_rows_cover_the_run_to_its_end(tmp_path):
    config = load_scene(ROOT / "scenes" / "evrard_collapse.toml")
    config["initial"]["n_particles"] = 100
    config["gravity"]["method"] = "direct"
    config["run"]["end_time"] = config["run"]["output_interval"] = 0.5  # no landing on output times between
    seen = []  # the rows handed on after each block (--out written so far)
    rows = bench_scene.bench_over_run(config, device(), 5, bench_scene.CLOCKS["wall"], float("inf"),
                                      lambda so_far: seen.append(list(so_far)))
    assert seen == [rows[:k] for k in range(1, len(rows) + 1)]
    plain = Simulation(config, device=device())
    plain.run(progress=False, figure=False)
    assert sum(r["steps"] for r in rows) + 1 == plain.step_count  # the one untimed first step
    assert [r["steps"] for r in rows[:-1]] == [5] * (len(rows) - 1) and 1 <= rows[-1]["steps"] <= 5
    assert all(a["t"] < b["t"] for a, b in zip(rows, rows[1:])) and rows[-1]["t"] == 0.5
    assert all(r["candidates (pairs)"] >= r["neighbours"] for r in rows)


@pytest.mark.parametrize("options", [["--over-run", "-1"], ["--limit-s", "0"]])
def test_bad_over_run_options_are_one_line(options):
    with pytest.raises(SystemExit) as stop:
        bench_scene.main(["--device", device(), *options])
    assert str(stop.value) == ("bench_scene.py: --steps must be >= 1, --warmup >= 0, --over-run >= 0 and "
                               "--limit-s > 0")


def test_over_run_from_a_snapshot_takes_the_rest_of_the_run(tmp_path):
    """--restart: the blocks start from a snapshot's state and take the steps the run took after
    it (the one untimed first step included), to the same end time; nothing is written."""
    from warpsph.io import load_snapshot
    from warpsph.run_folder import RunFolder

    config = load_scene(ROOT / "scenes" / "evrard_collapse.toml")
    config["initial"]["n_particles"] = 100
    config["gravity"]["method"] = "direct"
    config["run"]["end_time"], config["run"]["output_interval"] = 0.5, 0.25
    plain = Simulation(config, device=device(), out=tmp_path / "run")
    plain.run(progress=False, figure=False)
    paths = RunFolder(tmp_path / "run").snapshot_paths()
    snap = load_snapshot(paths[1])  # t = 0.25
    written = sorted(p.name for p in (tmp_path / "run").rglob("*"))
    rows = bench_scene.bench_over_run(None, device(), 5, bench_scene.CLOCKS["wall"], float("inf"), snapshot=snap)
    assert sum(r["steps"] for r in rows) + 1 == plain.step_count - snap.step
    assert rows[-1]["t"] == 0.5 and rows[0]["t"] > snap.time
    assert sorted(p.name for p in (tmp_path / "run").rglob("*")) == written


def test_restart_refuses_the_scene_options():
    with pytest.raises(SystemExit) as stop:
        bench_scene.main(["--device", device(), "--restart", "missing.h5", "--sizes", "10"])
    assert "allowed with it: no --sizes, --set or --gravity" in str(stop.value)
