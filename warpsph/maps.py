"""Kernel interpolation of particle data onto pixels: slices, column projections and volumes.

A field A carried by the particles is estimated anywhere by the paper's kernel estimate
(Sec. 2, (2.12) and (2.18)), with the run's own kernel W and each particle's smoothing length:

    A(r) = sum_j m_j A_j / rho_j W(|r - r_j|, h_j)                  (A = rho: the density (2.5)).

A slice evaluates it at the pixels of a plane, a volume at the voxels of a box. A projection
integrates it along the line of sight, which integrates each particle's kernel along that line:

    int A dz = sum_j m_j A_j / rho_j norm h_j^-2 F(R_j / h_j),    F(s) = int w(sqrt(s^2 + t^2)) dt,

R_j the particle's distance from the pixel in the map plane, w the 3D kernel's shape and norm its
normalisation (kernels.py). For the Gaussian cut at q_c, F(s) = sqrt(pi) e^(-s^2) erf(sqrt(q_c^2 -
s^2)): without the cut the column is the 2D Gaussian (1/(h sqrt(pi)))^2 exp(-R^2/h^2). F is in
closed form for both Gaussians (erf to within float32's rounding); for the compact kernels it is
integrated numerically once, into a table.

Each map is a gather, deterministic: one thread per pixel sums over the particles that a cell-list
query finds. Slices and volumes query a grid over the positions in map coordinates, projections a
grid over the positions projected onto the map plane (z = 0), a two-dimensional query. The Warp
kernel runs in float32 on positions scaled by the view's size and weights m A / rho scaled by
their largest value, so that SI data (masses ~1e30 kg, densities ~1e-15 kg/m^3) stay in range.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import warp as wp

from .gather import fill, neighbour_sum, precision_struct
from .kernels import BIAS_REDUCING_GAUSSIAN, GAUSSIAN, KernelSpec, kernel_shape, kernel_spec, kernel_taper, kernel_w
from .launch import launch
from .neighbors import CellGrid, NeighbourGrid, grid_shape
from .runtime import default_device, init_warp
from .units import dimensions

QUANTITIES = ("density", "pressure", "speed", "smoothing_length")
_DIMENSION_OF = {"density": "density", "pressure": "pressure", "speed": "velocity", "smoothing_length": "length"}
_AXES = {"x": (1, 2, 0), "y": (0, 2, 1), "z": (0, 1, 2)}  # map axes (u, v, normal) looking along each axis
_TABLE_SIZE = 4097  # nodes of F in s^2 on [0, q_max^2] for compact kernels: interpolation errs < 1e-6
_SIMPSON_STEPS = 256  # intervals of the line-of-sight integral per node
_CELLS_PER_RADIUS = 2  # cells of half the query radius: 2.5^2 r^2 of candidates, not 3^2 r^2
BINS = wp.constant(1024)  # sort bins per axis of a view: particles of one bin lie together in memory
CULLED = wp.constant(1 << 20)  # the sort key of particles a view does not see, above every bin

SQRT_PI = wp.constant(math.sqrt(math.pi))


@wp.func
def gaussian_column(s2: float, q_max: float, edge: float):
    """exp(-s^2) erf(sqrt(q_max^2 - s^2)), edge = exp(-q_max^2). With erf(T) = 1 - P(t) exp(-T^2),
    t = 1/(1 + p T) (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7, float32's rounding), and
    exp(-s^2) exp(-T^2) = edge, it costs one exponential."""
    t = 1.0 / (1.0 + 0.3275911 * wp.sqrt(q_max * q_max - s2))
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))))
    return wp.exp(-s2) - poly * edge


@wp.func
def column_shape(kind: int, s2: float, q_max: float, edge: float, table: wp.array(dtype=float)):
    """F(s) = integral over t of the 3D kernel shape w(sqrt(s^2 + t^2)), within the support q_max:
    for the two Gaussians their raw shape's column in closed form less their taper's (kernels.py)
    from the table, for the compact kernels the table of F, both tables against s^2."""
    if s2 >= q_max * q_max:
        return 0.0
    x = s2 / (q_max * q_max) * float(table.shape[0] - 1)
    k = wp.min(int(x), table.shape[0] - 2)
    f = x - float(k)
    tabulated = (1.0 - f) * table[k] + f * table[k + 1]
    if kind == GAUSSIAN:
        return SQRT_PI * gaussian_column(s2, q_max, edge) - tabulated
    if kind == BIAS_REDUCING_GAUSSIAN:  # w = (5/2 - q^2) exp(-q^2) in 3D
        return (2.0 - s2) * SQRT_PI * gaussian_column(s2, q_max, edge) + wp.sqrt(q_max * q_max - s2) * edge \
            - tabulated
    return tabulated


@wp.kernel
def _tabulate_column(kind: int, q_max: wp.float64, steps: int, table: wp.array(dtype=float)):
    """table[k] = F(s_k), s_k^2 = q_max^2 k / (size - 1): Simpson's rule over 0 <= t <= sqrt(q_max^2 - s_k^2)
    of the compact kernels' shape, or of the Gaussians' taper alone."""
    edge = wp.exp(-q_max * q_max)
    k = wp.tid()
    s2 = q_max * q_max * wp.float64(k) / wp.float64(table.shape[0] - 1)
    dt = wp.sqrt(q_max * q_max - s2) / wp.float64(steps)
    total = wp.float64(0.0)
    for i in range(steps + 1):
        t = dt * wp.float64(i)
        weight = wp.float64(2.0 + 2.0 * float(i % 2))
        if i == 0 or i == steps:
            weight = wp.float64(1.0)
        q = wp.min(wp.sqrt(s2 + t * t), q_max)
        taper, _slope = kernel_taper(kind, 3, q_max, edge, q)
        if kind != GAUSSIAN and kind != BIAS_REDUCING_GAUSSIAN:
            taper = kernel_shape(kind, 3, q_max, edge, q)
        total += weight * taper
    table[k] = float(wp.float64(2.0) * total * dt / wp.float64(3.0))


@wp.func
def _frame(x: wp.vec3d, centre: wp.vec3d, axes: wp.mat33d, column: int):
    """A position in the view's frame (u, v, w from its centre); w = 0 for a projection."""
    c = axes * (x - centre)
    if column == 1:
        return wp.vec3d(c[0], c[1], wp.float64(0.0))
    return c


@wp.kernel
def _sort_keys(x: wp.array(dtype=wp.vec3d), h: wp.array(dtype=wp.float64), weight: wp.array(dtype=wp.float64),
               centre: wp.vec3d, axes: wp.mat33d, half: wp.vec3d, box: wp.vec3d, q_max: wp.float64, column: int,
               keys: wp.array(dtype=int), index: wp.array(dtype=int), h_max: wp.array(dtype=wp.float64),
               count: wp.array(dtype=int)):
    """Sort key of particle i: its bin (u, v), row by row, of the view's half-widths grown by the
    largest kernel reach (`box`), or CULLED where its own kernel misses the view (at any depth for a
    projection) or it weighs nothing."""
    i = wp.tid()
    c = _frame(x[i], centre, axes, column)
    reach = q_max * h[i]
    seen = wp.abs(c[0]) <= half[0] + reach and wp.abs(c[1]) <= half[1] + reach
    if column == 0:
        seen = seen and wp.abs(c[2]) <= half[2] + reach
    index[i] = i
    keys[i] = CULLED
    if seen and weight[i] != wp.float64(0.0):
        bu = wp.clamp(int((c[0] / box[0] + wp.float64(1.0)) * wp.float64(0.5 * float(BINS))), 0, BINS - 1)
        bv = wp.clamp(int((c[1] / box[1] + wp.float64(1.0)) * wp.float64(0.5 * float(BINS))), 0, BINS - 1)
        keys[i] = bv * BINS + bu
        wp.atomic_max(h_max, 0, h[i])
        wp.atomic_add(count, 0, 1)


@wp.kernel
def _gather(x: wp.array(dtype=wp.vec3d), h: wp.array(dtype=wp.float64), weight: wp.array(dtype=wp.float64),
            index: wp.array(dtype=int), centre: wp.vec3d, axes: wp.mat33d, column: int, length: wp.float64,
            scale: wp.float64, x_out: wp.array(dtype=wp.vec3), h_out: wp.array(dtype=float),
            weight_out: wp.array(dtype=float)):
    """The k-th particle in key order, in the view's frame, scaled by length (and its weight by
    scale) into float32."""
    k = wp.tid()
    j = index[k]
    x_out[k] = wp.vec3(_frame(x[j], centre, axes, column) / length)
    h_out[k] = float(h[j] / length)
    weight_out[k] = float(weight[j] / scale)


MapPairs = precision_struct("MapPairs", lambda s: {
    "h": wp.array(dtype=s),
    "weight": wp.array(dtype=s),
    "kind": int,
    "dim": int,
    "q_max": s,
    "norm": s,
    "column": int,  # 1: line-of-sight integrals (projections), 0: values (slices, volumes)
    "table": wp.array(dtype=s),  # the column table of column_shape
})


@wp.func
def map_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Particle j's weight times its kernel (or its kernel's column) at the pixel; own = exp(-q_max^2)."""
    hn = data.h[j]
    if data.column == 1:
        return acc + data.weight[j] * data.norm * column_shape(data.kind, r2 / (hn * hn), data.q_max, own,
                                                               data.table) / (hn * hn)
    return acc + data.weight[j] * kernel_w(data.kind, data.dim, data.q_max, data.norm, own, wp.sqrt(r2), hn)


map_sum = neighbour_sum(map_pair)


@wp.kernel
def _map_kernel(cells: CellGrid, x: wp.array(dtype=wp.vec3), data: Any, radius: float, first: wp.vec3,
                step: wp.vec3, image: wp.array3d(dtype=float)):
    """image[k, j, i] = sum_n weight_n W(pixel - x_n, h_n), or its line-of-sight integral (column = 1)."""
    k, j, i = wp.tid()
    p = first + wp.cw_mul(wp.vec3(float(i), float(j), float(k)), step)
    edge = wp.exp(-data.q_max * data.q_max)
    image[k, j, i] = map_sum(cells, x, p, radius, radius, data, edge, 0, float(0.0))


@dataclass(frozen=True)
class View:
    """A box of pixels: its centre, orthonormal axes (rows u, v and the normal w), its widths and
    pixel counts along them. A map (slice or projection) is one layer of width 0 through the
    centre, perpendicular to w; a volume has several layers. `names` label the axes."""

    centre: np.ndarray
    axes: np.ndarray
    width: np.ndarray
    pixels: tuple
    names: tuple

    @classmethod
    def along(cls, axis, centre, width, pixels) -> "View":
        """Looking along `axis` ('x', 'y', 'z' or a vector): 'z' maps (x, y), 'y' (x, z), 'x' (y, z).
        `width` and `pixels` have 2 values (u, v) for a map, 3 for a volume."""
        if isinstance(axis, str):
            if axis not in _AXES:
                raise ValueError(f"axis '{axis}' is unknown; allowed: x, y, z or a vector")
            axes, names = np.eye(3)[list(_AXES[axis])], tuple("xyz"[a] for a in _AXES[axis])
        else:
            normal = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
            up = np.array([0.0, 1.0, 0.0]) if abs(normal[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
            u = np.cross(up, normal) / np.linalg.norm(np.cross(up, normal))
            axes, names = np.array([u, np.cross(normal, u), normal]), ("u", "v", "w")
        width = np.array([*map(float, width), 0.0][:3])
        pixels = tuple(int(n) for n in [*pixels, 1][:3])
        return cls(np.asarray(centre, dtype=float), axes, width, pixels, names)

    @classmethod
    def framing(cls, position, axis="z", pixels: int = 512, volume: bool = False, pad: float = 0.04) -> "View":
        """The view along `axis` that frames the points `position` (N, 3), with square pixels,
        `pixels` of them along its longer side; a volume frames the points along the normal too.
        An axis along which the points do not spread (the unused ones of 1D and 2D data) gets
        one pixel of width 0."""
        axes = cls.along(axis, np.zeros(3), (0.0, 0.0), (1, 1)).axes
        coords = np.asarray(position, dtype=float) @ axes.T
        low, high = coords.min(axis=0), coords.max(axis=0)
        extent = (1.0 + 2.0 * pad) * (high - low)[: 3 if volume else 2]
        size = max(extent.max(), np.finfo(float).tiny) / pixels
        counts = [max(1, math.ceil(e / size - 1e-6)) if e > 0 else 1 for e in extent]
        width = [n * size if e > 0 else 0.0 for n, e in zip(counts, extent)]
        return cls.along(axis, axes.T @ (0.5 * (low + high)), width, counts)

    def centres(self) -> np.ndarray:
        """Pixel centres in space, shaped (layers, rows along v, columns along u, 3)."""
        steps = [self.width[a] * ((np.arange(self.pixels[a]) + 0.5) / self.pixels[a] - 0.5) for a in range(3)]
        w, v, u = np.meshgrid(steps[2], steps[1], steps[0], indexing="ij")
        return self.centre + u[..., None] * self.axes[0] + v[..., None] * self.axes[1] + w[..., None] * self.axes[2]

    def extent(self) -> tuple:
        """(u_min, u_max, v_min, v_max) along the view's axes, for matplotlib's imshow."""
        cu, cv = self.axes[:2] @ self.centre
        hu, hv = 0.5 * self.width[:2]
        return cu - hu, cu + hu, cv - hv, cv + hv


_TABLES = {}  # (kind, q_max, device) -> table of F


def _column_table(spec: KernelSpec, device) -> wp.array:
    """The table of F for a compact kernel, or of the taper's column for a Gaussian."""
    key = (spec.kind, spec.q_max, str(device))
    if key not in _TABLES:
        table = wp.zeros(_TABLE_SIZE, dtype=float, device=device)
        launch(_tabulate_column, dim=_TABLE_SIZE, device=device,
               inputs=[spec.kind, wp.float64(spec.q_max), _SIMPSON_STEPS, table])
        _TABLES[key] = table
    return _TABLES[key]


def interpolate(view: View, position, h, weight, kernel: KernelSpec, column: bool = False,
                device=None) -> np.ndarray:
    """sum_j weight_j W(|r - r_j|, h_j) at the view's pixel centres r, or with `column` its
    integral along the view's normal (3D data, a one-layer view). With weight_j = m_j A_j / rho_j
    this is the kernel estimate of A (2.12)/(2.18). 1D and 2D data are mapped in their own plane
    (axis 'z'). Returns float64 values shaped (layers, rows along v, columns along u).

    On the device: the particles whose kernels reach the view are sorted by their bin of it (a
    radix sort, which also drops the rest), brought into the view's frame in float32, and a hash
    grid over them (the map plane's for a projection) feeds the per-pixel gather."""
    init_warp()
    device = device or default_device()
    if column and (kernel.dim != 3 or view.pixels[2] != 1):
        raise ValueError("a projection needs 3D data and a view of one layer")
    if kernel.dim < 3 and not np.allclose(view.axes, np.eye(3)):
        raise ValueError(f"{kernel.dim}D data are mapped in their own plane: axis 'z'")
    n = len(h)
    x64 = wp.array(np.asarray(position, dtype=np.float64), dtype=wp.vec3d, device=device)
    h64 = wp.array(np.asarray(h, dtype=np.float64), dtype=wp.float64, device=device)
    w64 = wp.array(np.asarray(weight, dtype=np.float64), dtype=wp.float64, device=device)
    frame = [wp.vec3d(*view.centre), wp.mat33d(*view.axes.ravel())]
    half = 0.5 * view.width
    box = half + kernel.q_max * float(np.max(h, initial=0.0))
    keys, index = wp.empty(2 * n, dtype=int, device=device), wp.empty(2 * n, dtype=int, device=device)
    h_max, count = wp.zeros(1, dtype=wp.float64, device=device), wp.zeros(1, dtype=int, device=device)
    launch(_sort_keys, dim=n, device=device,
           inputs=[x64, h64, w64, *frame, wp.vec3d(*half), wp.vec3d(*box), wp.float64(kernel.q_max), int(column),
                   keys, index, h_max, count])
    seen, h_max = int(count.numpy()[0]), float(h_max.numpy()[0])
    if seen == 0:
        return np.zeros(view.pixels[::-1])
    wp.utils.radix_sort_pairs(keys, index, n, end_bit=21)
    length, scale = max(view.width.max(), h_max), float(np.abs(weight).max())
    x, hs, ws = (wp.empty(seen, dtype=t, device=device) for t in (wp.vec3, float, float))
    launch(_gather, dim=seen, device=device,
           inputs=[x64, h64, w64, index, *frame, int(column), wp.float64(length), wp.float64(scale), x, hs, ws])
    radius = kernel.q_max * h_max / length
    grid_dim = 2 if column else kernel.dim
    grid = NeighbourGrid(x, grid_dim, radius, grid_shape(grid_dim, view.width / length + 2 * radius,
                                                         radius / _CELLS_PER_RADIUS),
                         cells_per_radius=_CELLS_PER_RADIUS)
    grid.build(radius)
    out = wp.zeros(view.pixels[::-1], dtype=float, device=device)
    step = view.width / np.array(view.pixels) / length
    data = fill(MapPairs(wp.float32), h=hs, weight=ws, kind=kernel.kind, dim=kernel.dim, q_max=float(kernel.q_max),
                norm=float(kernel.norm), column=int(column), table=_column_table(kernel, device))
    launch(_map_kernel, dim=out.shape, device=device,
           inputs=[grid.cells, x, data, float(radius), wp.vec3(*(0.5 * step - 0.5 * view.width / length)),
                   wp.vec3(*step), out])
    return out.numpy().astype(np.float64) * (scale / length ** (2 if column else kernel.dim))


def gas(snap) -> np.ndarray:
    """Mask of the SPH particles of a snapshot: point masses (gravity only) have no density."""
    p = snap.particles
    keep = p["density"] > 0
    return keep & (p["point_mass"] == 0) if "point_mass" in p else keep


def quantity_values(snap, quantity: str) -> np.ndarray:
    """Per-particle values of `quantity` (one of QUANTITIES; speed = |velocity|)."""
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity '{quantity}' is unknown; allowed: {', '.join(QUANTITIES)}")
    p = snap.particles
    return np.linalg.norm(p["velocity"], axis=1) if quantity == "speed" else np.asarray(p[quantity], dtype=float)


def snapshot_kernel(snap) -> KernelSpec:
    """The kernel the snapshot's run used."""
    sph = snap.config["sph"]
    return kernel_spec(sph["kernel"], sph["dimension"], sph["gaussian_cutoff"])


def snapshot_map(snap, quantity: str = "density", column: bool = False, view: View | None = None,
                 device=None) -> np.ndarray:
    """The kernel estimate of `quantity` over `view` (default: a 512-pixel slice framing the gas
    along z), or a projection, in the snapshot's units: rows along v, columns along u, and layers
    first for a volume. The projection of the density is its column integral; that of any other
    quantity A is density-weighted, as yt and splash project, int rho A dz / int rho dz =
    sum m_j A_j F_j / sum m_j F_j (F_j the particle's projected kernel), and 0 where no gas is."""
    p, keep = snap.particles, gas(snap)
    position, h, mass = p["position"][keep], p["smoothing_length"][keep], p["mass"][keep]
    view = view or View.framing(position)
    kernel, values = snapshot_kernel(snap), quantity_values(snap, quantity)[keep]
    if column and quantity != "density":
        weighted = interpolate(view, position, h, mass * values, kernel, True, device)
        column_mass = interpolate(view, position, h, mass, kernel, True, device)
        image = np.divide(weighted, column_mass, out=np.zeros_like(weighted), where=column_mass > 0)
    else:
        image = interpolate(view, position, h, mass * values / p["density"][keep], kernel, column, device)
    return image[0] if view.pixels[2] == 1 else image


def units_label(snap, dimension: str, extra_length: int = 0) -> str:
    """Units of a `dimension` of units.dimensions (times a length `extra_length` times) in the
    snapshot's unit system, e.g. 'kg m^-2' for a column density; 'code units'."""
    if snap.attrs["units"] != "si":
        return "code units"
    mass, length, time = dimensions(int(snap.attrs["dimension"]))[dimension]
    exponents = (mass, length + extra_length, time)
    parts = [name + ("" if e == 1 else f"^{e:g}") for name, e in zip(("kg", "m", "s"), exponents) if e != 0]
    return " ".join(parts) or "1"


def map_label(snap, quantity: str, column: bool = False) -> str:
    """Colour-bar label of a map: what it shows and its units."""
    name = quantity.replace("_", " ")
    if column and quantity == "density":
        return f"column density [{units_label(snap, 'density', 1)}]"
    if column:
        name = f"{name}, density-weighted along the line of sight"
    return f"{name} [{units_label(snap, _DIMENSION_OF[quantity])}]"
