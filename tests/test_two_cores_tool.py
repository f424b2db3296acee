"""tools/two_cores.py: the passes that take a list of receivers, launched over two halves of the
gas from two threads at once, give the one-launch result bit for bit (each particle's sums are its
own; the neighbour-loop kernels share nothing between launches)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import two_cores  # noqa: E402

from conftest import SCENES, device  # noqa: E402


@pytest.mark.skipif(device() != "cpu", reason="two threads of the CPU device's launches")
def test_two_threads_give_the_one_launch_result(capsys):
    assert two_cores.main(["--scene", str(SCENES / "evrard_collapse.toml"), "--n", "400", "--repeats", "1",
                           "--gravity", "tree"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and "pass" not in line]
    assert [r.split("|")[1].strip() for r in rows] == ["h solve", "div/curl v", "force", "tree walk"]
    assert all(r.rstrip(" |").endswith("yes") for r in rows)
