"""An adiabatic shock tube (Sod 1978) in a box periodic along x, in 1D or 3D.

The box spans -1 <= x < 1: the left state (rho_left, p_left) fills x < 0, the right state x > 0,
both at rest, gamma from [eos]. The wrap at x = +-1 is a second interface, the mirror image of the
first: its waves run into x < -1/2 and x > 1/2 and meet the first interface's only after t ~ 0.5
for Sod's states (fastest wave 1.75), so |x| < 1/2 is the tube of one interface up to then.

Particles of equal mass sit on lattices of spacing dx = 1/n_left on the left and dx
(rho_left/rho_right)^(1/d) on the right; in 3D the box is `cross_section` right-hand rows of the
lattice wide along y and z (periodic), which must hold a whole number of left-hand rows too: the
density ratio must be k^3 for an integer k (Sod's 8 = 2^3). `lattice = "cubic"` puts one particle
at each cell's centre; `lattice = "close_packed"` (3D) four, on the face-centred cubic sites
(cell offsets (1/4, 1/4, 1/4) + (0, 0, 0), (1/2, 1/2, 0), (1/2, 0, 1/2), (0, 1/2, 1/2)), each
particle with twelve nearest neighbours at dx/sqrt(2) in place of the cubic lattice's six at dx;
`lattice = "hexagonal"` (3D) the hexagonal close-packed lattice with its rows along x (Phantom's
start): rows of spacing dx along x, rows dx sqrt(3)/2 apart along y (every other row shifted by
dx/2), layers dx sqrt(2/3) apart along z (every other layer shifted by (dx/2, dx sqrt(3)/6)), twelve
nearest neighbours at dx, dx^3/sqrt(2) a particle; the box then is cross_section rows wide along y
and cross_section layers along z (cross_section even, as the rows and layers alternate). Stretched
along x, as the rarefaction stretches it, this lattice keeps its sums best (tests/test_shock_tube.py).
h starts at eta (m/rho)^(1/d) and u = p/((gamma - 1) rho). [domain] must be periodic on every axis
with lower = (-1, 0, 0) and size (2, width_y, width_z): the builder says which numbers when they
differ.
"""

import numpy as np

from ..config import choice, integer, positive

KEYS = [
    integer("n_left", 8, 64, doc="lattice cells per unit length along x in the left state", high=100_000),
    integer("cross_section", 4, 8, doc="3D: right-hand lattice cells across y and z", high=1_000),
    choice("lattice", ("cubic", "close_packed", "hexagonal"), "cubic",
           doc="one particle a cell (cubic), four on the face-centred sites (close_packed, 3D) or the "
               "hexagonal close-packed lattice with rows along x (hexagonal, 3D)"),
    positive("rho_left", 1.0, doc="density left of x = 0", unit="density"),
    positive("p_left", 1.0, doc="pressure left of x = 0", unit="pressure"),
    positive("rho_right", 0.125, doc="density right of x = 0", unit="density"),
    positive("p_right", 0.1, doc="pressure right of x = 0", unit="pressure"),
]


SITES = {"cubic": np.array([[0.5, 0.5, 0.5]]),
         "close_packed": 0.25 + np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])}


def lattice(lower: np.ndarray, counts: list, spacing: float, sites: np.ndarray) -> np.ndarray:
    """The points at `sites` (offsets in units of a cell) of each of `counts` cubic cells of side
    `spacing` from `lower` (3 axes), site by site; a coordinate is lower + (k + offset) spacing."""
    points = []
    for site in sites:
        axes = [lower[a] + (np.arange(counts[a]) + site[a]) * spacing for a in range(3)]
        points.append(np.stack([c.ravel() for c in np.meshgrid(*axes, indexing="ij")], axis=1))
    return np.concatenate(points)


ROW_PITCH = np.array([1.0, np.sqrt(3.0) / 2.0, np.sqrt(2.0 / 3.0)])  # hexagonal: along x, y, z, in spacings


def hexagonal(lower: np.ndarray, counts: list, spacing: float) -> np.ndarray:
    """The hexagonal close-packed lattice of nearest-neighbour distance `spacing` from `lower`:
    counts[0] sites along each row (x), counts[1] rows (y), counts[2] layers (z), both even so
    that the box of counts x ROW_PITCH x spacing tiles periodically (module docstring)."""
    i, j, k = (a.ravel() for a in np.meshgrid(*(np.arange(c) for c in counts), indexing="ij"))
    odd_row, odd_layer = j % 2, k % 2
    along = np.mod(i + 0.25 + 0.5 * odd_row + 0.5 * odd_layer, counts[0])
    across = j + 0.25 + odd_layer / 3.0
    return lower + np.stack([along, across, k + 0.25], axis=1) * ROW_PITCH * spacing


# A particle's volume in spacing^3: a cell over its sites; the hexagonal lattice's 1/sqrt(2).
VOLUME = {**{kind: 1.0 / len(sites) for kind, sites in SITES.items()}, "hexagonal": 1.0 / np.sqrt(2.0)}


def points(kind: str, lower: np.ndarray, counts: list, spacing: float) -> np.ndarray:
    """The lattice `kind` (cubic, close_packed or hexagonal) of `counts` cells or sites from `lower`."""
    if kind == "hexagonal":
        return hexagonal(lower, counts, spacing)
    return lattice(lower, counts, spacing, SITES[kind])


def box_size(initial: dict) -> list[float]:
    """The 3D box's widths across y and z: `cross_section` right-hand cells (or hexagonal rows and
    layers), the right-hand spacing being (rho_left/rho_right)^(1/3) / n_left."""
    spacing = (initial["rho_left"] / initial["rho_right"]) ** (1.0 / 3.0) / initial["n_left"]
    pitch = ROW_PITCH[1:] if initial["lattice"] == "hexagonal" else np.ones(2)
    return [float(initial["cross_section"] * spacing * p) for p in pitch]


def build(initial: dict, config: dict) -> dict:
    from ..config import ConfigError
    from ..registry import AXES

    dim, domain, eos = config["sph"]["dimension"], config["domain"], config["eos"]
    if dim == 2:
        raise ConfigError("[initial] builder 'shock_tube' builds 1D and 3D tubes; allowed: [sph] dimension = 1 or 3")
    if eos["type"] != "adiabatic":
        raise ConfigError("[initial] builder 'shock_tube' is a tube of adiabatic gas; allowed: [eos] type = 'adiabatic'")
    kind = initial["lattice"]
    if dim == 1 and kind != "cubic":
        raise ConfigError(f"[initial] lattice = {kind!r} is a 3D lattice; allowed in 1D: 'cubic'")
    if kind == "hexagonal" and initial["cross_section"] % 2:
        raise ConfigError(f"[initial] cross_section = {initial['cross_section']}: the hexagonal lattice's rows and "
                          f"layers alternate; allowed: an even number")
    ratio = (initial["rho_left"] / initial["rho_right"]) ** (1.0 / dim)
    dx_left = 1.0 / initial["n_left"]
    dx_right = dx_left * ratio
    n_right = int(round(1.0 / dx_right))
    widths, across_left, across_right = [], 1, 1
    if dim == 3:
        across_right = initial["cross_section"]
        across_left = int(round(across_right * ratio))
        if abs(across_left - across_right * ratio) > 1e-9 * across_left:
            raise ConfigError(f"[initial] rho_left/rho_right = {ratio ** 3:.6g}: the lattices of the two states "
                              f"tile one cross-section only for a ratio k^3, k an integer; allowed: 8, 27, ...")
        widths = box_size(initial)
    if abs(n_right * dx_right - 1.0) > 1e-9:
        raise ConfigError(f"[initial] n_left = {initial['n_left']}: the right state's spacing {dx_right:.6g} must "
                          f"divide the unit length; allowed: n_left a multiple of (rho_left/rho_right)^(1/d)")
    size = [2.0, *widths][:dim]
    lower = [-1.0, 0.0, 0.0][:dim]
    if sorted(domain["periodic"]) != list(AXES[:dim]) or not np.allclose(domain["size"], size, rtol=1e-12) \
            or not np.allclose(domain["lower"] or [0.0] * dim, lower, rtol=0, atol=1e-12):
        raise ConfigError(f"[initial] builder 'shock_tube' fills the periodic box of lower = {lower}, size = "
                          f"{[float(f'{v:.15g}') for v in size]}; allowed: [domain] periodic = {list(AXES[:dim])} "
                          f"with that lower and size")
    left = points(kind, np.array([-1.0, 0.0, 0.0]), [initial["n_left"], across_left, across_left], dx_left)
    right = points(kind, np.zeros(3), [n_right, across_right, across_right], dx_right)
    if dim == 1:
        left[:, 1:], right[:, 1:] = 0.0, 0.0
    position = np.concatenate([left, right])
    mass = initial["rho_left"] * dx_left ** dim * (VOLUME[kind] if dim == 3 else 1.0)
    rho = np.concatenate([np.full(len(left), initial["rho_left"]), np.full(len(right), initial["rho_right"])])
    p = np.concatenate([np.full(len(left), initial["p_left"]), np.full(len(right), initial["p_right"])])
    eta = config["smoothing_length"]["eta"]
    return {"position": position, "velocity": np.zeros_like(position), "mass": np.full(len(position), mass),
            "smoothing_length": eta * (mass / rho) ** (1.0 / dim),
            "internal_energy": p / ((eos["gamma"] - 1.0) * rho)}
