"""The isothermal shock of Sec. 5a (Fig. 4): a plateau of raised density between two low regions.

Particles of equal mass are placed regularly on x_min < x < x_max, the k-th where the cumulative
mass of the step profile reaches (k + 1/2) m: the spacing is m/low_density in the low regions and
1/density_ratio of that on the plateau. `fixed_per_side` fixed particles continue the
low-density lattice beyond each end; they hold the gas in and never move.

With the paper's numbers (94 particles on -48 < x < 171, 0.33 particles per unit length in the low
region, a plateau of twice that density) the count fixes the plateau's length: 219/3 + L/3 = 94
gives L = 63. The paper does not say where the plateau lies; placed at the middle, 30 < x < 93,
both shocks (speed ~1.19) and both rarefactions stay inside 0 < x < 128 (the region the paper
says the shock affects) until t = 20, and the edges stay 54 units from the plateau.
"""

import numpy as np

from ..config import integer, number, positive

KEYS = [
    integer("n_particles", 4, 94, doc="moving particles"),
    number("x_min", -48.0),
    number("x_max", 171.0),
    number("plateau_min", 30.0),
    number("plateau_max", 93.0),
    positive("low_density", 1.0, doc="density outside the plateau"),
    positive("density_ratio", 2.0, doc="plateau density / low density"),
    integer("fixed_per_side", 0, 10, doc="fixed particles beyond each end"),
]


def build(initial: dict, config: dict) -> dict:
    from ..config import ConfigError

    x0, x1 = initial["x_min"], initial["x_max"]
    lo, hi = initial["plateau_min"], initial["plateau_max"]
    if not x0 < lo < hi < x1:
        raise ConfigError("[initial] needs x_min < plateau_min < plateau_max < x_max")
    if config["sph"]["dimension"] != 1:
        raise ConfigError("[sph] dimension must be 1 for the isothermal_shock builder")
    rho_low, ratio, n = initial["low_density"], initial["density_ratio"], initial["n_particles"]
    # Cumulative mass of the step profile at its breakpoints; invert it piecewise-linearly.
    edges = np.array([x0, lo, hi, x1])
    mass_edges = np.concatenate([[0.0], np.cumsum(np.diff(edges) * rho_low * np.array([1.0, ratio, 1.0]))])
    m = mass_edges[-1] / n
    x = np.interp((np.arange(n) + 0.5) * m, mass_edges, edges)
    spacing = m / rho_low
    k = np.arange(1, initial["fixed_per_side"] + 1)
    x_fixed = np.concatenate([x[0] - spacing * k[::-1], x[-1] + spacing * k])
    all_x = np.concatenate([x_fixed[: len(k)], x, x_fixed[len(k):]])
    fixed = np.concatenate([np.ones(len(k)), np.zeros(n), np.ones(len(k))]).astype(np.int32)
    position = np.zeros((len(all_x), 3))
    position[:, 0] = all_x
    return {"position": position, "velocity": np.zeros_like(position), "mass": np.full(len(all_x), m),
            "fixed": fixed}
