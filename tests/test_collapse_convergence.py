"""tools/collapse_convergence.py: its particle numbers run one after another or side by side on a
Dask LocalCluster (--jobs 2) give the same rows; bad options are one line. The default dust
collapse at N = 100 and 200 (8 and 11 steps, ~0.5 s each on the CPU)."""

import json
import sys
from pathlib import Path

import dask
from conftest import device

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

import collapse_convergence  # noqa: E402

WALL = ("wall_s", "wall_per_tff", "at_once")


def rows(out: Path) -> list[dict]:
    return json.loads((out / "convergence.json").read_text())["rows"]


def test_sizes_run_side_by_side_give_the_rows_of_a_sequential_run(tmp_path):
    """Every figure of each row (wall times and the count that shared the machine aside) is the
    one the same N gives run here; the rows keep the order of --sizes; the table says they shared."""
    common = ["--scene", "pressureless_collapse", "--sizes", "200,100", "--device", device()]
    assert collapse_convergence.main([*common, "--out", str(tmp_path / "one")]) == 0
    assert collapse_convergence.main([*common, "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    one, two = rows(tmp_path / "one"), rows(tmp_path / "two")
    assert [r["N"] for r in two] == [200, 100]
    assert [r.get("at_once") for r in one] == [None, None] and [r["at_once"] for r in two] == [2, 2]
    strip = lambda r: {k: v for k, v in r.items() if k not in WALL}  # noqa: E731
    assert [strip(r) for r in two] == [strip(r) for r in one]
    assert (tmp_path / "two" / "convergence.md").read_text().count("(up to 2 at once)") == 2
    assert "at once" not in (tmp_path / "one" / "convergence.md").read_text()
    assert (tmp_path / "two" / "n100.log").exists() and not (tmp_path / "one" / "n100.log").exists()


def test_bad_options_are_one_line(tmp_path, capsys):
    common = ["--sizes", "100", "--out", str(tmp_path), "--device", device()]
    assert collapse_convergence.main([*common, "--jobs", "0"]) == 2
    assert capsys.readouterr().err == "collapse_convergence: error: --jobs 0: allowed: 1 or more\n"
    assert collapse_convergence.main([*common, "--devices", "cpu,gpu"]) == 2
    assert capsys.readouterr().err == ("collapse_convergence: error: --devices cpu,gpu: device 'gpu' is unknown; "
                                       "allowed: auto, cpu, cuda, cuda:N\n")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert collapse_convergence.main([*common, "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert capsys.readouterr().err == (
        "collapse_convergence: error: --scheduler tcp://127.0.0.1:1: Timed out trying to connect to "
        "tcp://127.0.0.1:1 after 1 s; allowed: the address of a running Dask scheduler (tcp://host:8786)\n")
