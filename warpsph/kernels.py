"""Smoothing kernels W(r, h) and their gradients for d = 1, 2, 3 (paper Sec. 3).

Every kernel is written as W(r, h) = norm_d h^-d w(q), q = r/h, zero for q >= q_max, with

    grad_i W(r_ij, h) = norm_d h^-(d+2) f(q) r_ij,   f(q) = (1/q) dw/dq,

so that the gradient is exact and free of the 0/0 at r = 0. The normalisation norm_d makes each
kernel integrate to one over its support (2.2), the truncated Gaussians included.

Kernels (names as in the scene file):
    gaussian                 (3.8)  w = exp(-q^2), cut at q_max (default 3)
    polynomial               (3.9)  w = (1 - q^2)^2 on q < 1
    bias_reducing_gaussian   (3.5)  w = (1 + d/2 - q^2) exp(-q^2): the bias is O(h^4)
    cubic_spline             M4 B-spline, support 2h (beyond the paper)
    wendland_c2              Wendland C2, support 2h (beyond the paper)
"""

import math
from dataclasses import dataclass
from typing import Any

import warp as wp

from .launch import launch

GAUSSIAN = wp.constant(0)
POLYNOMIAL = wp.constant(1)
BIAS_REDUCING_GAUSSIAN = wp.constant(2)
CUBIC_SPLINE = wp.constant(3)
WENDLAND_C2 = wp.constant(4)

KERNEL_IDS = {
    "gaussian": 0,
    "polynomial": 1,
    "bias_reducing_gaussian": 2,
    "cubic_spline": 3,
    "wendland_c2": 4,
}
GAUSSIAN_FAMILY = ("gaussian", "bias_reducing_gaussian")


@dataclass(frozen=True)
class KernelSpec:
    """What a pass needs to evaluate one kernel: id, dimension, support q_max and norm_d."""

    name: str
    kind: int
    dim: int
    q_max: float
    norm: float


def _gauss_moment(k: int, qc: float) -> float:
    """I_k = integral_0^qc q^k exp(-q^2) dq, by the recursion I_k = (k-1)/2 I_(k-2) - qc^(k-1) e^(-qc^2)/2."""
    if k == 0:
        return 0.5 * math.sqrt(math.pi) * math.erf(qc)
    if k == 1:
        return 0.5 * (1.0 - math.exp(-qc * qc))
    return 0.5 * (k - 1) * _gauss_moment(k - 2, qc) - 0.5 * qc ** (k - 1) * math.exp(-qc * qc)


_SPHERE_SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
_COMPACT_NORMS = {
    "polynomial": {1: 15.0 / 16.0, 2: 3.0 / math.pi, 3: 105.0 / (32.0 * math.pi)},
    "cubic_spline": {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi},
    "wendland_c2": {1: 5.0 / 8.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)},
}
_COMPACT_SUPPORT = {"polynomial": 1.0, "cubic_spline": 2.0, "wendland_c2": 2.0}


def kernel_spec(name: str, dim: int, gaussian_cutoff: float = 3.0) -> KernelSpec:
    """Build the KernelSpec of kernel `name` in `dim` dimensions (cut-off in units of h for Gaussians)."""
    if name not in KERNEL_IDS:
        raise ValueError(f"kernel '{name}' is unknown; allowed: {', '.join(KERNEL_IDS)}")
    if dim not in (1, 2, 3):
        raise ValueError(f"dimension {dim} is not allowed; allowed: 1, 2, 3")
    if name in GAUSSIAN_FAMILY:
        qc = float(gaussian_cutoff)
        surface = _SPHERE_SURFACE[dim]
        mass = surface * _gauss_moment(dim - 1, qc)
        if name == "bias_reducing_gaussian":
            mass = surface * ((1.0 + 0.5 * dim) * _gauss_moment(dim - 1, qc) - _gauss_moment(dim + 1, qc))
        return KernelSpec(name, KERNEL_IDS[name], dim, qc, 1.0 / mass)
    return KernelSpec(name, KERNEL_IDS[name], dim, _COMPACT_SUPPORT[name], _COMPACT_NORMS[name][dim])


@wp.func
def kernel_shape(kind: int, dim: int, q: Any):
    """w(q): the kernel's shape without its normalisation (q = r/h, inside the support)."""
    one = type(q)(1.0)
    if kind == GAUSSIAN:
        return wp.exp(-q * q)
    if kind == BIAS_REDUCING_GAUSSIAN:
        return (one + type(q)(0.5) * type(q)(dim) - q * q) * wp.exp(-q * q)
    if kind == POLYNOMIAL:
        a = one - q * q
        return a * a
    if kind == CUBIC_SPLINE:
        if q < one:
            return one - type(q)(1.5) * q * q + type(q)(0.75) * q * q * q
        b = type(q)(2.0) - q
        return type(q)(0.25) * b * b * b
    # WENDLAND_C2, s = q/2
    s = type(q)(0.5) * q
    c = one - s
    if dim == 1:
        return c * c * c * (one + type(q)(3.0) * s)
    return c * c * c * c * (one + type(q)(4.0) * s)


@wp.func
def kernel_slope(kind: int, dim: int, q: Any):
    """f(q) = (1/q) dw/dq, finite at q = 0 for every kernel."""
    one = type(q)(1.0)
    if kind == GAUSSIAN:
        return type(q)(-2.0) * wp.exp(-q * q)
    if kind == BIAS_REDUCING_GAUSSIAN:
        return type(q)(-2.0) * (type(q)(2.0) + type(q)(0.5) * type(q)(dim) - q * q) * wp.exp(-q * q)
    if kind == POLYNOMIAL:
        return type(q)(-4.0) * (one - q * q)
    if kind == CUBIC_SPLINE:
        if q < one:
            return type(q)(-3.0) + type(q)(2.25) * q
        b = type(q)(2.0) - q
        return type(q)(-0.75) * b * b / q
    s = type(q)(0.5) * q
    c = one - s
    if dim == 1:
        return type(q)(-3.0) * c * c
    return type(q)(-5.0) * c * c * c


@wp.func
def inv_h_power(h: Any, dim: int):
    """h^-d."""
    ih = type(h)(1.0) / h
    if dim == 1:
        return ih
    if dim == 2:
        return ih * ih
    return ih * ih * ih


@wp.func
def kernel_w(kind: int, dim: int, q_max: Any, norm: Any, r: Any, h: Any):
    """W(r, h) for separation r >= 0."""
    q = r / h
    if q >= q_max:
        return type(r)(0.0)
    return norm * inv_h_power(h, dim) * kernel_shape(kind, dim, q)


@wp.func
def kernel_grad_factor(kind: int, dim: int, q_max: Any, norm: Any, r: Any, h: Any):
    """F with grad_i W(r_ij, h) = F r_ij: F = norm h^-(d+2) f(r/h)."""
    q = r / h
    if q >= q_max:
        return type(r)(0.0)
    return norm * inv_h_power(h, dim) * kernel_slope(kind, dim, q) / (h * h)


@wp.func
def kernel_dh(kind: int, dim: int, q_max: Any, norm: Any, r: Any, h: Any):
    """dW/dh at fixed r: -norm h^-(d+1) (d w(q) + q^2 f(q)), since W = norm h^-d w(r/h)."""
    q = r / h
    if q >= q_max:
        return type(r)(0.0)
    return -norm * inv_h_power(h, dim) / h * (type(r)(dim) * kernel_shape(kind, dim, q)
                                              + q * q * kernel_slope(kind, dim, q))


@wp.kernel
def _evaluate_kernel(kind: int, dim: int, q_max: Any, norm: Any, h: Any,
                     r: wp.array(dtype=Any), w: wp.array(dtype=Any), grad_factor: wp.array(dtype=Any)):
    i = wp.tid()
    w[i] = kernel_w(kind, dim, q_max, norm, r[i], h)
    grad_factor[i] = kernel_grad_factor(kind, dim, q_max, norm, r[i], h)


def evaluate(spec: KernelSpec, r, h: float, device: str = "cpu"):
    """W(r, h) and the gradient factor F (grad W = F r_vec) at radii r (numpy, float64), through Warp."""
    import numpy as np

    r = np.ascontiguousarray(r, dtype=np.float64)
    r_wp = wp.array(r, dtype=wp.float64, device=device)
    w = wp.zeros_like(r_wp)
    g = wp.zeros_like(r_wp)
    launch(_evaluate_kernel, dim=len(r), device=device,
           inputs=[spec.kind, spec.dim, wp.float64(spec.q_max), wp.float64(spec.norm), wp.float64(h), r_wp, w, g])
    return w.numpy(), g.numpy()
