"""Shared test helpers, and the one device every test runs on.

`python -m pytest` runs the suite on the CPU (as CI does); `python -m pytest --device cuda:0` runs
the same tests on that GPU (tools/gpu_suite.sh). Tests take the device from `device()`, never
from a name of their own, and `scene()` puts it into the scene's [run] device; `tolerance()`
widens, on CUDA only, the few checks whose last digits CUDA's arithmetic changes.
"""

from pathlib import Path

import pytest
import warp as wp

from warpsph.config import load_scene
from warpsph.runtime import check_device, init_warp

SCENES = Path(__file__).resolve().parent.parent / "scenes"

init_warp()

# The device of this test session (set from --device in pytest_configure). A process that pytest
# did not start (a test's subprocess that imports this file) runs on the CPU unless told otherwise.
_device = "cpu"


def pytest_addoption(parser):
    parser.addoption("--device", default="cpu", metavar="NAME",
                     help="Warp device that every test runs on: cpu (default), cuda, cuda:N or auto")


def pytest_configure(config):
    global _device
    try:
        _device = check_device(config.getoption("--device"))
    except ValueError as error:  # a wrong name: one line, pytest's usage error (exit status 4)
        raise pytest.UsageError(f"--device: {error}") from None


def pytest_report_header(config):
    return f"warpsph test device: {_device} ({wp.get_device(_device).name})"


def device() -> str:
    """The Warp device name of this session ('cpu' or 'cuda:N'), from --device."""
    return _device


def on_cuda() -> bool:
    return wp.get_device(_device).is_cuda


# How much wider a tolerance measured on the CPU is on CUDA. Not yet measured on a GPU (the first
# run of tools/gpu_suite.sh does; then state the measured ratios here): these follow from where
# CUDA's arithmetic departs from the CPU's.
# - Any precision: nvcc contracts a*b + c into one fused multiply-add (Warp's fuse_fp, on by
#   default), which Warp's CPU build (generic x86-64, no FMA) never does, and CUDA's erf (and its
#   float32 exp) are within 2 ulp where the CPU's libm is within 1: a result moves by an ulp or
#   two, so 2x.
# - float32 kernels of a module that sets fast_math (the density and force passes,
#   warpsph/physics/density.py, and the gravity tree; CUDA float32 only): division and square
#   root within 2 ulp instead of IEEE's 0.5, exp within 2 + 1.16|x| ulp (12 at the Gaussian's
#   cut, q^2 = 9) instead of 1: 4x for the arithmetic, 2x more for its errors feeding the h
#   solves and sums, so 8x.
CUDA_FACTOR = 2.0
FAST_MATH_FACTOR = 8.0


def tolerance(precision: str, cpu: float, fast_math: bool = False) -> float:
    """The relative tolerance on this session's device of a check whose tolerance on the CPU is
    `cpu` (measured there): `cpu` itself on the CPU; on CUDA, CUDA_FACTOR times it, or
    FAST_MATH_FACTOR times it for float32 results of the fast_math passes (`fast_math`). A check of
    bits (a restart's, a replay's) takes no tolerance: it holds on every device as it stands."""
    if not on_cuda():
        return cpu
    return cpu * (FAST_MATH_FACTOR if fast_math and precision == "float32" else CUDA_FACTOR)


def scene(name: str, **changes) -> dict:
    """A resolved scene from scenes/ on this session's device, with {'section.key': value}
    changes applied (a change of 'run.device' wins)."""
    config = load_scene(SCENES / f"{name}.toml")
    config["run"]["device"] = _device
    for dotted, value in changes.items():
        section, key = dotted.split(".")
        config[section][key] = value
    return config


@pytest.fixture
def shock_config():
    return scene("isothermal_shock")
