"""Kernel launches that resolve a generic kernel's overload once, not on every call.

Most warpsph kernels take `Any`-typed arrays, so one kernel serves float32 and float64. Warp works
out the matching overload from the arguments at each `wp.launch`, which costs about 0.1 ms of
Python per launch, most of a small run's step (an 80-particle star: ~20 launches a step). Here the
overload is looked up by a cheap key (each argument's type, and an array's dtype and ndim), found
by Warp once per key, and launched directly. Everything else is `wp.launch`'s.
"""

import warp as wp

_OVERLOADS = {}


def _argument_key(value):
    return type(value), getattr(value, "dtype", None), getattr(value, "ndim", None)


def launch(kernel, dim, inputs, device, **options) -> None:
    """wp.launch(kernel, dim=dim, inputs=inputs, device=device, **options), overloads cached."""
    if kernel.is_generic:
        key = (kernel, tuple(_argument_key(value) for value in inputs))
        overload = _OVERLOADS.get(key)
        if overload is None:
            overload = _OVERLOADS[key] = kernel.add_overload(kernel.infer_argument_types(inputs))
        kernel = overload
    wp.launch(kernel, dim=dim, inputs=inputs, device=device, **options)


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
