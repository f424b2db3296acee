"""Whether a run's particles fit in memory, estimated before anything is allocated.

Per particle the device holds 18 scalars of the run's precision (position, half-step velocity,
acceleration and smoothed velocity as vec3, mass, h, density, pressure, sound speed, potential)
and 63 bytes of flags, ids, neighbour-grid keys, orders and scratch (135 bytes in all in float32,
as measured at millions of particles: README), and with the tree 390 bytes more (README). The host holds about twice that at the peaks (the builder's float64
arrays; a snapshot's numpy copies and its file image), and on the CPU device both share one
memory. A run estimated to need more than is available is refused with a ConfigError; an estimate
cannot be exact, so this catches the N that cannot fit, not the one that only just does.
"""

import os

from .config import ConfigError

TREE_BYTES = 390
OTHER_BYTES = 63
HOST_FACTOR = 2


def particle_count(code: dict) -> int:
    """The particles a scene's builder makes, where its keys say (0 where they do not)."""
    initial = code["initial"]
    return int(initial.get("n_particles", 0)) + 2 * int(initial.get("fixed_per_side", 0))


def bytes_per_particle(code: dict) -> int:
    """The device's bytes a particle (module docstring)."""
    scalar = 8 if code["run"]["precision"] == "float64" else 4
    gravity = code["gravity"]
    tree = TREE_BYTES if gravity["enabled"] and gravity["method"] == "tree" else 0
    return 18 * scalar + OTHER_BYTES + tree


def available_host_memory() -> int | None:
    """Bytes of host memory available now (MemAvailable on Linux), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(code: dict, device: str) -> None:
    """Refuse (ConfigError) a configuration whose particles cannot fit on `device` and the host."""
    import warp as wp

    n = particle_count(code)
    if n == 0:
        return
    per = bytes_per_particle(code)
    needs = {"host": n * per * HOST_FACTOR}
    d = wp.get_device(device)
    if d.is_cuda:
        needs[device] = n * per
    else:
        needs["host"] += n * per
    have = {"host": available_host_memory()}
    if d.is_cuda:
        have[device] = d.free_memory
    for where, need in needs.items():
        if have[where] is not None and need > have[where]:
            raise ConfigError(f"[initial] n_particles = {code['initial']['n_particles']}: needs about "
                              f"{need / 2**30:.3g} GiB on {where}, where {have[where] / 2**30:.3g} GiB are free; "
                              f"allowed: fewer particles")
