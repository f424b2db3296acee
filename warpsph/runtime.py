"""Warp start-up and device choice: one quiet place to initialise Warp."""

import os
import platform
import sys
from pathlib import Path

import warp as wp

_READY = False


def init_warp() -> None:
    """Initialise Warp once, without its banner on stdout or its native "CUDA driver not found"
    line on stderr (a CPU-only machine is an expected place to run; `warpsph info` lists devices)."""
    global _READY
    if not _READY:
        wp.config.log_level = 40  # errors only; keeps the CLI's output clean
        wp.config.enable_backward = False  # no adjoints: warpsph differentiates nothing, and compiles faster
        sys.stderr.flush()
        saved = os.dup(2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(devnull)
        _READY = True


def default_device() -> str:
    """CUDA where present, else the CPU."""
    init_warp()
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


def check_device(name: str) -> str:
    """Return a Warp device name for `name` ('auto', 'cpu', 'cuda', 'cuda:N') or raise ValueError."""
    init_warp()
    if name == "auto":
        return default_device()
    if name == "cpu":
        return "cpu"
    if name == "cuda" or name.startswith("cuda:"):
        count = wp.get_cuda_device_count()
        index = 0 if name == "cuda" else name[5:]
        if not str(index).isdigit():
            raise ValueError(f"device '{name}' is not a device name; allowed: auto, cpu, cuda, cuda:N")
        if int(index) >= count:
            raise ValueError(f"device '{name}' is not available here ({count} CUDA devices); allowed: auto, cpu"
                             + (", " + ", ".join(f"cuda:{i}" for i in range(count)) if count else ""))
        return f"cuda:{index}"
    raise ValueError(f"device '{name}' is unknown; allowed: auto, cpu, cuda, cuda:N")


def device_of_rank(name: str, local_rank: int, cards: int) -> str:
    """The device of the process `local_rank` of its node in a launch of several (the MPI split):
    'cuda' and 'auto' (where the node has cards) become cuda:(local_rank mod cards), one card a rank
    round the node's cards; any other name ('cpu', 'cuda:N', 'auto' without cards) is kept."""
    if cards > 0 and name in ("cuda", "auto"):
        return f"cuda:{local_rank % cards}"
    return name


def scalar_type(precision: str):
    """Warp scalar and vector types for a precision name."""
    return (wp.float64, wp.vec3d) if precision == "float64" else (wp.float32, wp.vec3f)


def device_name(device: str) -> str:
    """The card's name for a CUDA device ("NVIDIA H100 80GB HBM3"), the processor's for the CPU."""
    init_warp()
    d = wp.get_device(device)
    if d.is_cuda:
        return d.name
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return "CPU: " + line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "CPU: " + (platform.processor() or platform.machine())
