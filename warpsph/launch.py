"""Kernel launches that resolve a generic kernel's overload once, not on every call.

Most warpsph kernels take `Any`-typed arrays, so one kernel serves float32 and float64. Warp works
out the matching overload from the arguments at each `wp.launch`, which costs about 0.1 ms of
Python per launch, most of a small run's step (an 80-particle star: ~20 launches a step). Here the
overload is looked up by a cheap key (each argument's type, and an array's dtype and ndim), found
by Warp once per key, and launched directly. Everything else is `wp.launch`'s.
"""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

_OVERLOADS = {}


def _argument_key(value):
    return type(value), getattr(value, "dtype", None), getattr(value, "ndim", None)


def _key(kernel, inputs):
    return (kernel, tuple(_argument_key(value) for value in inputs)) if kernel.is_generic else kernel


def launch(kernel, dim, inputs, device, **options) -> None:
    """wp.launch(kernel, dim=dim, inputs=inputs, device=device, **options), overloads cached (every
    kernel launched so far has its entry, so that launch_receivers knows which are loaded)."""
    key = _key(kernel, inputs)
    overload = _OVERLOADS.get(key)
    if overload is None:
        overload = _OVERLOADS[key] = (kernel.add_overload(kernel.infer_argument_types(inputs))
                                      if kernel.is_generic else kernel)
    wp.launch(overload, dim=dim, inputs=inputs, device=device, **options)


_EVERY = {}


def every(receivers, device):
    """A pass kernel's `receivers` argument: the int32 list of the particles it is for (the active
    ones of individual time steps), or, for None, an empty array, which the kernels read as every
    particle."""
    if receivers is not None:
        return receivers
    key = str(device)
    if key not in _EVERY:
        _EVERY[key] = wp.empty(0, dtype=wp.int32, device=device)
    return _EVERY[key]


# ---- both cores: a pass over its receivers, in parts, from worker threads ----------------------------
#
# Warp's CPU backend runs a launch on one thread and releases Python's GIL while it runs. The pair
# passes that take a list of receivers (each particle's sums its own: the adaptive h solve, the
# adiabatic gas's velocity gradient and force, the tree's particle walk) are launched over
# contiguous parts of it from CPU_THREADS threads at once, the result the one launch's bit for bit
# (tools/two_cores.py measured 1.4-1.95x on two cores at N = 2000-39 293). Not for tile kernels:
# Warp's CPU tiles share one arena between launches (the direct gravity sum stays one launch).

SPLIT_SMALLEST = 1024  # fewer receivers than this: one launch (measured no faster below ~500)
_SPLIT = {"threads": 1, "pool": None}


def set_cpu_threads(threads: int) -> None:
    """The threads the CPU passes are split over (1: one launch each); 0: every core."""
    threads = (os.cpu_count() or 1) if threads == 0 else threads
    if threads != _SPLIT["threads"]:
        if _SPLIT["pool"] is not None:
            _SPLIT["pool"].shutdown()
        _SPLIT["threads"] = threads
        _SPLIT["pool"] = ThreadPoolExecutor(threads - 1) if threads > 1 else None


def every_index(count: int, device) -> wp.array:
    """0, 1, ..., count - 1 as an int32 array on `device` (made once; not to be written)."""
    key = ("index", str(device), count)
    if key not in _EVERY:
        _EVERY[key] = wp.array(np.arange(count, dtype=np.int32), device=device)
    return _EVERY[key]


def loaded(kernel, inputs) -> bool:
    """Whether `kernel` was launched with arguments of these types before (its module is loaded, so
    that launches from several threads at once load nothing)."""
    return _key(kernel, inputs) in _OVERLOADS


def cpu_parts(count: int, receivers, device, smallest: int = SPLIT_SMALLEST):
    """The list of receivers (every one of `count` particles for None) in CPU_THREADS contiguous
    parts, where a CPU pass is split: more than one thread, `smallest` receivers or more, not a GPU, and no
    capture under way (a captured step, step_graph.py, records the launches of this thread alone:
    measured, a launch from a worker thread runs at once and is missing from the replays); else None."""
    threads = _SPLIT["threads"]
    n = count if receivers is None else len(receivers)
    target = wp.get_device(device)
    if threads < 2 or n < smallest or target.is_cuda or target.is_capturing:
        return None
    listed = every_index(count, device) if receivers is None else receivers
    bounds = [n * t // threads for t in range(threads + 1)]
    return [listed[bounds[t]:bounds[t + 1]] for t in range(threads)]


def run_parts(calls) -> None:
    """Call each of `calls` (one per part), the first on this thread, the others on the pool's at once."""
    others = [_SPLIT["pool"].submit(call) for call in calls[1:]]
    calls[0]()
    for future in others:
        future.result()


def launch_receivers(kernel, count: int, receivers, inputs, device, smallest: int = SPLIT_SMALLEST) -> None:
    """launch(kernel) of a pass whose last input is its list of receivers: over `receivers`, or over
    every one of `count` particles for None; on the CPU split into parts launched at once from
    worker threads where there are CPU_THREADS > 1 and `smallest` receivers or more (every
    particle's result the same, whatever the parts; a receiver may be a group of particles)."""
    parts = cpu_parts(count, receivers, device, smallest)
    if parts is None:
        n = count if receivers is None else len(receivers)
        launch(kernel, dim=n, inputs=[*inputs, every(receivers, device)], device=device)
        return
    listed = every_index(count, device) if receivers is None else receivers
    if not loaded(kernel, [*inputs, listed]):  # the first launch alone: it loads the module
        launch(kernel, dim=len(listed), inputs=[*inputs, listed], device=device)
        return
    run_parts([lambda part=part: launch(kernel, len(part), [*inputs, part], device) for part in parts])
