"""tools/tidal_sweep.py splits over calls: earlier rows are kept only where their configuration is
the sweep's (N = 80 on the CPU: a relaxation of ~2 s and encounters of ~1 s)."""

import json
import sys
from pathlib import Path

import dask
from conftest import device

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

import tidal_sweep  # noqa: E402


def rows(out: Path) -> dict:
    return {r["delta0"]: r for r in json.loads((out / "N80" / "results.json").read_text())["encounters"]}


def test_a_split_sweep_keeps_matching_rows_and_drops_others(tmp_path):
    common = ["--n", "80", "--out", str(tmp_path), "--relax-time", "20", "--device", device()]
    assert tidal_sweep.main([*common, "--periastra", "12"]) == 0
    first = rows(tmp_path)[12]
    assert tidal_sweep.main([*common, "--periastra", "10"]) == 0
    kept = rows(tmp_path)
    assert sorted(kept) == [10, 12]
    assert kept[12] == first  # carried over, not recomputed
    # Another encounter configuration (fewer snapshots): the row of delta0 = 12 no longer matches.
    assert tidal_sweep.main([*common, "--periastra", "10", "--snapshots", "20"]) == 0
    assert sorted(rows(tmp_path)) == [10]
    # Another relaxation: nothing earlier is kept.
    assert tidal_sweep.main(["--n", "80", "--out", str(tmp_path), "--relax-time", "30", "--periastra", "12",
                             "--device", device()]) == 0
    assert sorted(rows(tmp_path)) == [12]


def test_encounters_run_side_by_side_give_the_rows_of_a_sequential_sweep(tmp_path):
    """--jobs 2: the encounters in two worker processes of a Dask LocalCluster; each row (wall time
    and the count that shared the machine aside) is the one the same encounter gives when the sweep
    runs them one after another, and is also written beside its run folder with what was done.
    The table says that they shared it."""
    common = ["--n", "80", "--relax-time", "20", "--periastra", "10,12", "--device", device()]
    assert tidal_sweep.main([*common, "--out", str(tmp_path / "one")]) == 0
    assert tidal_sweep.main([*common, "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    one, two = rows(tmp_path / "one"), rows(tmp_path / "two")
    assert sorted(two) == [10, 12]
    for delta0 in (10, 12):
        assert (one[delta0]["at_once"], two[delta0]["at_once"]) == (1, 2)
        assert {**two[delta0], "wall_s": 0, "at_once": 0} == {**one[delta0], "wall_s": 0, "at_once": 0}
        handed = json.loads((tmp_path / "two" / "N80" / f"delta{delta0}.row.json").read_text())
        assert handed == [{k: v for k, v in two[delta0].items() if k != "at_once"}, "ran"]
        assert not (tmp_path / "one" / "N80" / f"delta{delta0}.row.json").exists()
    assert "(up to 2 at once)" in (tmp_path / "two" / "tidal_capture.md").read_text()
    assert "at once" not in (tmp_path / "one" / "tidal_capture.md").read_text()


def test_bad_jobs_count_is_one_line(tmp_path, capsys):
    assert tidal_sweep.main(["--n", "80", "--out", str(tmp_path), "--jobs", "0", "--device", device()]) == 2
    assert capsys.readouterr().err.strip() == "tidal_sweep: error: --jobs 0: allowed: 1 or more"


def test_a_scheduler_that_does_not_answer_is_one_line(tmp_path, capsys):
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert tidal_sweep.main(["--n", "80", "--out", str(tmp_path), "--relax-time", "20", "--periastra", "10,12",
                                 "--device", device(), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert capsys.readouterr().err == (
        "tidal_sweep: error: --scheduler tcp://127.0.0.1:1: Timed out trying to connect to tcp://127.0.0.1:1 "
        "after 1 s; allowed: the address of a running Dask scheduler (tcp://host:8786)\n")
