"""The names of warpsph's choices, each in one table: kernels, equations of state, pressure-force
forms, smoothing-length rules, gravity's softenings and the artificial viscosity with its switch.

Each table maps the name a scene file gives (`[sph] kernel = "cubic_spline"`) to an Entry: the
integer id the Warp passes branch on and a one-line description. This module is plain Python and
imports no Warp, so that warpsph.config checks a scene file's names without starting Warp; the
Warp modules take their ids from here,

    CUBIC_SPLINE = wp.constant(KERNELS["cubic_spline"].id)        (kernels.py)

and every error lists the allowed names from here (`names(KERNELS)`). A new kernel is one entry
in KERNELS and its shape and slope in kernels.py (kernel_shape, kernel_slope, _COMPACT_NORMS);
a new equation of state, force form or softening likewise one entry here and its branch in the
pass that evaluates it. The experiments (builder, reference, comparison, figure) have their own
table, warpsph/experiments.py.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    """One named choice: the id its Warp code branches on and what it is."""

    id: int
    description: str
    in_scene: bool = True  # False: chosen by the code, never named in a scene file


@dataclass(frozen=True)
class Kernel(Entry):
    """A smoothing kernel W(r, h) = norm_d h^-d w(r/h) (kernels.py). `support`: q_max, where w ends,
    in units of h; None for the Gaussians, which have none and are cut at `[sph] gaussian_cutoff`
    and tapered there."""

    support: float | None = None
    dimensions: tuple = (1, 2, 3)

    @property
    def gaussian(self) -> bool:
        """Whether this is one of the Gaussians (cut at [sph] gaussian_cutoff, tapered)."""
        return self.support is None


KERNELS = {
    "gaussian": Kernel(0, "the Gaussian exp(-q^2) (3.8), cut at gaussian_cutoff h and tapered over its last h/2"),
    "polynomial": Kernel(1, "the polynomial (1 - q^2)^2 (3.9), support h", support=1.0),
    "bias_reducing_gaussian": Kernel(2, "the bias-reducing Gaussian (1 + d/2 - q^2) exp(-q^2) (3.5), cut and "
                                        "tapered as the Gaussian"),
    "cubic_spline": Kernel(3, "the M4 cubic B-spline (Monaghan & Lattanzio 1985), support 2h", support=2.0),
    "wendland_c2": Kernel(4, "Wendland's C2 function (1 - q/2)^4 (1 + 2q), in 1D (1 - q/2)^3 (1 + 3q/2), support 2h",
                          support=2.0),
    "quintic_spline": Kernel(5, "the M6 quintic B-spline (Schoenberg 1946; Price 2012, J. Comput. Phys. 231, "
                                "(8)-(9)), support 3h", support=3.0),
}

EOS = {
    "isothermal": Entry(0, "P = c^2 rho, U = c^2 ln rho (Sec. 5a, 5c)"),
    "polytropic": Entry(1, "P = K rho^gamma, U = K rho^(gamma-1)/(gamma-1) (Sec. 5d)"),
    "pressureless": Entry(2, "P = 0 (Sec. 5b)"),
    "adiabatic": Entry(3, "P = (gamma - 1) rho u, u per particle from the energy equation (physics/hydro.py)"),
}

VISCOSITIES = {
    "none": Entry(0, "no artificial viscosity"),
    "signal_velocity": Entry(1, "Monaghan (1997): q = -rho alpha (c - 2 w) w/2 for approaching pairs, "
                                "w = v_ij . r_ij/|r_ij|, beta = 2 alpha"),
}

VISCOSITY_SWITCHES = {
    "constant": Entry(0, "alpha fixed at [viscosity] alpha"),
    "morris_monaghan": Entry(1, "Morris & Monaghan (1997): d alpha/dt = -(alpha - alpha_min)/tau "
                                "+ max(-div v, 0) (alpha_max - alpha), tau = h/(decay c)"),
}

FORCE_FORMS = {
    "direct": Entry(0, "(2.19), T = P/rho"),
    "sqrt": Entry(1, "(2.21), T = sqrt(P)/rho"),
    "symmetric": Entry(2, "(2.23), T = P/rho^2; with h per particle the Lagrangian force"),
    "gather": Entry(3, "'symmetric' under the h rule 'adaptive': T = (P/rho^2 - G zeta/2)/Omega with h_i",
                    in_scene=False),
}


@dataclass(frozen=True)
class HRule(Entry):
    """A smoothing-length rule (physics/smoothing_length.py). `restart`: the constants of the rule
    that a snapshot must hold for a restart to continue it; `one_h`: every gas particle has the same
    h (no search reach, warpsph/reach.py)."""

    restart: tuple = ()
    one_h: bool = False


H_RULES = {
    "fixed": HRule(0, "h never changes"),
    "global": HRule(1, "one h for all from (4.1)/(A4), by Newton-Raphson or the (A5) update", restart=("gamma",),
                     one_h=True),
    "per_particle": HRule(2, "each particle's h from (4.4), by Newton-Raphson", restart=("sigma",)),
    "gravitational": HRule(3, "one h for all, h = h0 W0/W from the gravitational energy W", restart=("w_initial",),
                            one_h=True),
    "adaptive": HRule(4, "h = eta (m/rho)^(1/d) solved with rho per particle, its grad-h terms in the force"),
}

SOFTENINGS = {
    "single": Entry(0, "one h for all pairs (A7)-(A8)"),
    "per_particle": Entry(1, "each particle's own h, g = 1/sqrt(h_k^2 + h_j^2) (A13)-(A15)"),
    "kernel": Entry(2, "the potential of the 3D Gaussian kernel itself, each particle's h"),
}

AXES = ("x", "y", "z")  # the axes a [domain] makes periodic, in order


def names(table: dict) -> tuple:
    """The names of a table that a scene file may give, in the table's order."""
    return tuple(name for name, entry in table.items() if entry.in_scene)


def described(table: dict) -> str:
    """'name: description; ...' of a table's scene names (the configuration's documentation)."""
    return "; ".join(f"{name}: {table[name].description}" for name in names(table))

