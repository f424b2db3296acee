"""A static spherical cloud of given mass and density profile (Sec. 5b and 5c).

profile = "gaussian": rho = central_density exp(-(r/scale_radius)^2), "not extending to infinity"
(Sec. 5b): cut at the radius R where the enclosed mass reaches `mass` (an error if the untruncated
profile holds less). profile = "uniform": rho = central_density out to R = (3 mass/(4 pi rho))^(1/3).

placement = "lattice" (the default, a quiet start): a cubic lattice, the N points nearest the
centre, stretched radially so that the k-th point in radius encloses mass fraction (k + 1/2)/N of
the profile, i.e. r_k = M^-1((k + 1/2) mass / N). The angular structure of the lattice stays;
the radial mass distribution is the profile's to 1/N.
placement = "matched": that lattice stretched to a profile corrected so that the run's own first
density estimate is the profile's: the kernel estimate (4.5) with h = eta (m/rho)^(1/3) smooths
the profile's curvature (an O(h^2/a^2) deficit), so on the plain stretched lattice the cloud's
inner gas starts thin and its collapse lags. Each of `match_passes` passes estimates the density
on the lattice as a run's first step does (warpsph.settle.adaptive_density), takes the median of
rho/profile in radial bins of about N/40 particles, and divides the stretch's profile by it inside
MATCHED_RADIUS R; the outer fifth keeps its weights, since there the free surface's missing
neighbours thin the estimate whatever the placement, and matching them would pile particles at
the edge. The interior so gains only the mass the edge gives up, and each pass closes part of the
gap (tests/test_collapse.py: N = 500, the interior's median -4.7% on the lattice, -1.9% after five
passes; docs/physics.md, Sec. 5c).
placement = "relaxed": that lattice, then settled by the relaxation (3.6) of Sec. 3 (warpsph.settle,
n = 1, the (2.19) form, at most `relax_steps` steps) onto the profile smoothed with the run's
initial h, D_s (Appendix b: "the initial positions ... fixed by using equations analogous to
(3.7)"). It removes the lattice's anisotropy; settling pulls sparse outer layers in a little.

angular_velocity = Omega (default 0, beyond the paper): the cloud starts in solid-body rotation
about the z axis, v = Omega (-y, x, 0). The paper's references (the exact free fall, the 1D
Lagrangian code) are of a cloud at rest; a rotating cloud is the experiment rotating_collapse
(warpsph/experiments.py), compared with the conservation laws, the angular momentum among them
(with sinks, their spins: warpsph/sinks.py; warpsph/analysis/rotating_collapse.py).
"""

import numpy as np

from ..config import ConfigError, choice, integer, number, positive
from ..reference.free_fall import FreeFallCloud, enclosed_mass

KEYS = [
    positive("mass", doc="total mass", unit="mass"),
    choice("profile", ("gaussian", "uniform"), "gaussian"),
    positive("central_density", unit="density"),
    positive("scale_radius", 1.0, doc="the Gaussian's radius a", unit="length"),
    integer("n_particles", 1, 2000),
    choice("placement", ("lattice", "matched", "relaxed"), "lattice"),
    integer("relax_steps", 1, 2000, doc="relaxed placement: the most steps of (3.6)"),
    integer("match_passes", 1, 5, doc="matched placement: the passes of the density's correction", high=20),
    number("angular_velocity", 0.0, doc="solid-body rotation about z, v = Omega (-y, x, 0)", unit="rate"),
]
MATCHED_RADIUS = 0.8  # the matched placement corrects the profile inside this fraction of R


def cloud(initial: dict, G: float = 1.0) -> FreeFallCloud:
    """The cloud's profile as a FreeFallCloud (exact free fall; its rho0 and R) in the given units."""
    rho_c, mass = initial["central_density"], initial["mass"]
    if initial["profile"] == "uniform":
        radius = (3.0 * mass / (4.0 * np.pi * rho_c)) ** (1.0 / 3.0)
        return FreeFallCloud(lambda r: np.full(np.shape(r), rho_c), radius, G)
    try:
        return FreeFallCloud.truncated_gaussian(rho_c, initial["scale_radius"], mass, G)
    except ValueError:
        limit = np.pi ** 1.5 * rho_c * initial["scale_radius"] ** 3
        raise ConfigError(f"[initial] mass is more than the whole Gaussian profile holds ({limit:.6g} in "
                          f"these units); allowed: less, or a larger central_density or scale_radius") from None


def lattice_ball(n: int) -> np.ndarray:
    """The n points of a unit-spaced cubic lattice nearest the origin, in order of radius."""
    side = int(np.ceil((3.0 * n / (4.0 * np.pi)) ** (1.0 / 3.0))) + 2
    axis = np.arange(-side, side + 1, dtype=float) + 0.5  # offset: no point sits at the centre
    points = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    radius = np.linalg.norm(points, axis=1)
    order = np.lexsort((points[:, 2], points[:, 1], points[:, 0], radius))[:n]
    return points[order]


def stretched_lattice(n: int, enclosed_mass, radius: float) -> np.ndarray:
    """n positions of a cubic lattice stretched radially so that the k-th in radius encloses the
    fraction (k + 1/2)/n of the mass: r_k = M^-1((k + 1/2) M(R)/n), for a vectorised M(r)."""
    points = lattice_ball(n)
    r_grid = np.linspace(0.0, radius, 4001)
    m_grid = enclosed_mass(r_grid)
    r = np.interp((np.arange(n) + 0.5) / n * m_grid[-1], m_grid, r_grid)
    return points / np.linalg.norm(points, axis=1, keepdims=True) * r[:, None]


def matched_lattice(n: int, profile: FreeFallCloud, passes: int, smoothing: dict, sph: dict, device: str) -> np.ndarray:
    """The stretched lattice of `profile` whose adaptive-h density matches it inside
    MATCHED_RADIUS R (module docstring: placement "matched")."""
    from ..settle import adaptive_density

    r_grid = np.linspace(0.0, profile.R, 401)
    weight = np.ones_like(r_grid)  # the stretch's profile over the target's, on r_grid
    inside = r_grid <= MATCHED_RADIUS * profile.R
    h = smoothing["h"]
    for _ in range(passes):
        position = weighted_lattice(n, profile, r_grid, weight)
        rho, h = adaptive_density(position, profile.mass / n, h, smoothing["eta"], sph["gaussian_cutoff"], device)
        r = np.linalg.norm(position, axis=1)
        bins = np.array_split(np.argsort(r), max(n // 40, 4))
        r_bin = np.array([r[b].mean() for b in bins])
        ratio = np.array([np.median(rho[b] / profile.rho0(r[b])) for b in bins])
        weight = np.where(inside, weight / np.interp(r_grid, r_bin, ratio), weight)
    return weighted_lattice(n, profile, r_grid, weight)


def weighted_lattice(n: int, profile: FreeFallCloud, r_grid: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """The lattice stretched to profile.rho0 times `weight` (on r_grid, linear between), within R."""
    def rho(r):
        return profile.rho0(r) * np.interp(r, r_grid, weight)
    return stretched_lattice(n, lambda r: enclosed_mass(rho, r), profile.R)


def build(initial: dict, config: dict) -> dict:
    if config["sph"]["dimension"] != 3:
        raise ConfigError("[sph] dimension must be 3 for the spherical_cloud builder")
    n = initial["n_particles"]
    profile = cloud(initial)
    if initial["placement"] != "matched":
        position = stretched_lattice(n, profile.enclosed_mass, profile.R)
    elif config["smoothing_length"]["rule"] != "adaptive" or config["sph"]["kernel"] != "gaussian":
        raise ConfigError("[initial] placement = 'matched' estimates the density as the rule 'adaptive' does; "
                          "allowed: [smoothing_length] rule = 'adaptive' with [sph] kernel = 'gaussian', "
                          "or placement 'lattice' or 'relaxed'")
    else:
        position = matched_lattice(n, profile, initial["match_passes"], config["smoothing_length"], config["sph"],
                                   config["run"]["device"])
    mass = np.full(n, profile.mass / n)
    if initial["placement"] == "relaxed":
        from ..reference.shells import smoothed_profile
        from ..settle import settle

        h = config["smoothing_length"]["h"]
        target = smoothed_profile(profile.enclosed_mass, profile.R, h)
        position = settle(position, mass, h, target, steps=initial["relax_steps"],
                          device=config["run"]["device"]).positions
    velocity = initial["angular_velocity"] * np.stack([-position[:, 1], position[:, 0], np.zeros(n)], axis=1)
    return {"position": position, "velocity": velocity, "mass": mass}
