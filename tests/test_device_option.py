"""The suite's --device option (tests/conftest.py): a wrong name is pytest's usage error, and the
scenes that tests build run on the session's device, not on the scene's "auto" (CUDA where present)."""

import subprocess
import sys
from pathlib import Path

import pytest

from warpsph.runtime import check_device
from warpsph.simulation import Simulation

from conftest import device, scene


def test_a_wrong_device_name_is_a_usage_error():
    result = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "--collect-only", "-q",
                             "--device", "tpu", __file__], capture_output=True, text=True, timeout=120,
                            cwd=Path(__file__).resolve().parent.parent)
    assert result.returncode == pytest.ExitCode.USAGE_ERROR, result.stdout + result.stderr
    assert "--device: device 'tpu' is unknown; allowed: auto, cpu, cuda, cuda:N" in result.stderr


def test_scenes_run_on_the_session_device(request):
    assert device() == check_device(request.config.getoption("--device"))
    sim = Simulation(scene("isothermal_shock"))  # no device argument: the scene's [run] device decides
    assert sim.device == sim.particles.device == device()


def test_each_rank_of_a_launch_takes_its_own_card():
    """The MPI split's device per rank (runtime.device_of_rank): 'cuda' and 'auto' go round the
    node's cards by the rank's place on its node; 'cpu', a named card, or 'auto' without cards stay."""
    from warpsph.runtime import device_of_rank

    assert [device_of_rank("cuda", r, 4) for r in range(6)] == ["cuda:0", "cuda:1", "cuda:2", "cuda:3",
                                                                 "cuda:0", "cuda:1"]
    assert device_of_rank("auto", 3, 2) == "cuda:1"
    assert device_of_rank("auto", 3, 0) == "auto"
    assert device_of_rank("cpu", 1, 8) == "cpu"
    assert device_of_rank("cuda:2", 0, 8) == "cuda:2"
