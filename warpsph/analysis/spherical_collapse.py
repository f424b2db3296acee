"""Spherical collapses (Sec. 5b, Fig. 5; Sec. 5c, Fig. 6) against references warpsph computes.

pressureless (Sec. 5b): the exact free fall of shells (reference/free_fall.py). Each particle is
followed from its initial radius r0: its radius against the exact r(r0, t), its radial velocity
against v(r0, t), its SPH density against the exact density at its radius and against the exact
density smoothed with the Gaussian of its own h (the fair comparison near the centre, where the
exact profile varies on scales below h), by quarter of the mass and in radial bins across
0.11-0.87 of the profile's scale radius (5e13-4e14 m for the paper's cloud). Errors are medians over the particles of each quarter of
the mass (by initial radius): the outer quarter, where the spacing exceeds a global h and each
particle's own kernel sets a density floor m W(0), is the paper's "outermost layers".

isothermal (Sec. 5c): the 1D Lagrangian finite-difference code (reference/lagrangian_collapse.py)
from the same initial profile, with 50 and 300 shells as in Fig. 6; the SPH density is compared
with the 300-shell profile at the particles' radii, outside one smoothing length of the centre.
"""

from pathlib import Path

import numpy as np

from ..config import ConfigError
from ..io import load_snapshot
from ..reference.shells import smoothed_shell_density
from ..run_folder import RunFolder, read_log, save_figure
from ..scenes.spherical_cloud import cloud
from ..units import G_SI, Units

MASS_QUARTERS = ((0.0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 1.0))


def _gravitational_constant(config: dict) -> float:
    return G_SI if config["units"]["system"] == "si" else 1.0


def reference_cloud(config: dict):
    """The initial cloud (FreeFallCloud) in the scene's units."""
    return cloud(config["initial"], _gravitational_constant(config))


def gas_order(snap):
    """The rows of the gas (no point masses: the sinks, warpsph/sinks.py), in id order."""
    p = snap.particles
    order = np.argsort(p["id"])
    return order[p["point_mass"][order] == 0]


def sink_mass(snap) -> float:
    """The mass the point masses (the sinks) hold."""
    p = snap.particles
    return float(p["mass"][p["point_mass"] == 1].sum())


def particle_radii(snap):
    """Radius, radial velocity, density and h of every gas particle, ordered by id."""
    p = snap.particles
    order = gas_order(snap)
    x, v = p["position"][order], p["velocity"][order]
    r = np.linalg.norm(x, axis=1)
    v_r = np.einsum("ij,ij->i", x, v) / np.maximum(r, 1e-300)
    return r, v_r, p["density"][order], p["smoothing_length"][order]


def exact_free_fall(config: dict, t: float, h: float, n_shells: int = 4000):
    """Exact (r, rho, v, rho smoothed with h, shell masses) on shells of equal initial thickness at time t."""
    ref = reference_cloud(config)
    r0 = (np.arange(n_shells) + 0.5) / n_shells * ref.R
    r, rho, v = ref.profiles(t, r0)
    edges = np.linspace(0.0, ref.R, n_shells + 1)
    shell_mass = np.diff(ref.enclosed_mass(edges))
    return r, rho, v, smoothed_shell_density(r, r, shell_mass, h), shell_mass


def smoothed_at(r, h, shell_radius, shell_mass):
    """Thin shells smoothed with the Gaussian of each point's own h, at the points' radii."""
    return np.concatenate([smoothed_shell_density(r[k:k + 256], shell_radius, shell_mass, h[k:k + 256, None])
                           for k in range(0, len(r), 256)])


BAND = (0.11, 0.87)  # radii compared bin by bin, in units of the profile's scale radius a
BAND_BINS = 6


def measure_pressureless(run_dir, config: dict) -> dict:
    folder = RunFolder(run_dir)
    first, last = load_snapshot(folder.initial_snapshot()), load_snapshot(folder.snapshot_paths()[-1])
    ref = reference_cloud(config)
    r0, _, _, _ = particle_radii(first)
    r0 = r0[np.isin(first.particles["id"][gas_order(first)], last.particles["id"])]  # the gas no sink took in
    r, v_r, rho, h = particle_radii(last)
    t = last.time
    crossing = ref.first_crossing_time()
    if t > crossing:
        raise ConfigError(f"the exact free fall, the reference, holds until its shells cross at t = {crossing:.6g}, "
                          f"before this run's last snapshot (t = {t:.6g}); allowed: [run] end_time up to {crossing:.6g}")
    mass_fraction = ref.enclosed_mass(r0) / ref.mass
    grid_r, grid_rho, _, grid_rho_s, shell_mass = exact_free_fall(config, t, float(np.median(h)))
    smoothed = smoothed_at(r, h, grid_r, shell_mass)
    ratios = {"radius": r / ref.radius(r0, t), "velocity": v_r / ref.velocity(r0, t),
              "density": rho / np.interp(r, grid_r, grid_rho), "smoothed_density": rho / smoothed}
    errors = {name: [float(np.median(np.abs(q[(mass_fraction >= a) & (mass_fraction < b)] - 1)))
                     for a, b in MASS_QUARTERS] for name, q in ratios.items()}
    a = config["initial"]["scale_radius"]
    edges = np.geomspace(BAND[0] * a, BAND[1] * a, BAND_BINS + 1)
    band = [float(abs(np.median(ratios["smoothed_density"][(r >= lo) & (r < hi)]) - 1))
            for lo, hi in zip(edges, edges[1:]) if np.any((r >= lo) & (r < hi))]
    log = read_log(run_dir)
    energy = log["energy"]
    return {
        "time": t, "t_over_tff": t / ref.t_ff, "n_particles": len(r), "errors": errors,
        "central_density_ratio": float(np.max(rho) / ref.rho_c),
        "central_density_ratio_exact": float(grid_rho[0] / ref.rho_c),
        "central_density_ratio_smoothed": float(smoothed[np.argmax(rho)] / ref.rho_c),  # at that particle, its h
        "energy_drift": float(np.max(np.abs(energy - energy[0])) / np.max(np.abs(log["gravitational"]))),
        "h": float(np.median(h)), "band": (BAND[0] * a, BAND[1] * a), "band_worst": max(band) if band else float("nan"),
    }


def report(run_dir, config: dict) -> str:
    """The pressureless collapse's comparison (the isothermal one's is isothermal_collapse.report)."""
    m = measure_pressureless(run_dir, config)
    lines = [
        f"pressureless collapse, {m['n_particles']} particles, t = {m['time']:.4g} ({m['t_over_tff']:.3f} t_ff);"
        f" reference: exact free fall of shells",
        f"  median |error| by quarter of the mass (inner to outer); h = {m['h']:.3g}",
        f"    {'':<26}" + "".join(f"{f'{lo:.0%}-{hi:.0%}':>10}" for lo, hi in MASS_QUARTERS),
        *[f"    {label:<26}" + "".join(f"{100 * e:>9.2f}%" for e in m["errors"][key])
          for key, label in (("radius", "radius"), ("velocity", "radial velocity"),
                             ("density", "density vs exact"), ("smoothed_density", "density vs exact smoothed, own h"))],
        f"  density vs exact smoothed with each particle's h, across {m['band'][0]:.3g}-{m['band'][1]:.3g} in"
        f" {BAND_BINS} radial bins: worst bin's median |error| {100 * m['band_worst']:.1f}%",
        f"  central density / initial: SPH's densest particle {m['central_density_ratio']:.3g}, exact centre "
        f"{m['central_density_ratio_exact']:.3g}, exact smoothed with that particle's h there "
        f"{m['central_density_ratio_smoothed']:.3g}",
        f"  energy drift: {100 * m['energy_drift']:.3f}% of |gravitational energy|",
    ]
    return "\n".join(lines)


def figure(run_dir, config: dict, path: Path) -> None:
    """Fig. 5 into `path`: density and radial velocity against radius, the exact free fall and it
    smoothed with the particles' median h (the isothermal collapse's is isothermal_collapse.figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    r, v_r, rho, h = particle_radii(last)
    units = Units.from_config(config)
    grid_r, grid_rho, grid_v, grid_rho_s, _ = exact_free_fall(config, last.time, float(np.median(h)))
    lu, du, vu = units.name("length"), units.name("density").replace("^d", "^3"), units.name("velocity")
    fig, (ax_rho, ax_v) = plt.subplots(1, 2, figsize=(11, 4.5))
    ax_rho.semilogy(r, rho, "x", ms=3, color="C0", label=f"SPH, N = {len(r)}")
    ax_rho.semilogy(grid_r, grid_rho, "k-", lw=1, label="exact")
    ax_rho.semilogy(grid_r, grid_rho_s, "k--", lw=1, label=f"exact smoothed, h = {np.median(h):.3g}")
    ax_rho.set_xlabel(f"r [{lu}]")
    ax_rho.set_ylabel(f"density [{du}]")
    ax_rho.legend(fontsize=8)
    ax_v.plot(r, v_r, "x", ms=3, color="C0", label="SPH")
    ax_v.plot(grid_r, grid_v, "k-", lw=1, label="exact")
    ax_v.set_xlabel(f"r [{lu}]")
    ax_v.set_ylabel(f"radial velocity [{vu}]")
    ax_v.legend(fontsize=8)
    fig.suptitle(f"Pressureless collapse (Gingold & Monaghan 1982, Fig. 5), t = {last.time:.4g} "
                 f"{units.name('time')}")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
