"""The isothermal collapse (Sec. 5c, Fig. 6) against warpsph's 1D Lagrangian code.

The reference is reference/lagrangian_collapse.py run from the run's own initial profile, mass
and sound speed, with 50 and 300 shells as in Fig. 6, to the run's last snapshot time, with its
default central sink (the isothermal core of the default cloud goes singular at 1.41 t_ff; the
sink at 1e-3 R, far inside h, keeps the flow outside it unchanged). SPH densities are compared
with the 300-shell profile, interpolated in log rho against log r, at each particle's radius,
outside one smoothing length of the centre (where the paper says the two must differ) and where
the reference holds at least one particle mass per kernel volume, m/rho_ref < (sqrt(pi) h)^3
(beyond, "in the very low density region SPH is not very accurate because there are very few
particles there": a particle's own kernel then sets its density).
"""

from functools import lru_cache
from pathlib import Path

import numpy as np

from ..io import load_snapshot
from ..reference.lagrangian_collapse import run_collapse
from ..run_folder import RunFolder, read_log, save_figure
from ..units import Units
from .spherical_collapse import _gravitational_constant, particle_radii, reference_cloud

SHELLS = (50, 300)


@lru_cache(maxsize=8)
def _reference(initial_items: tuple, system: str, sound_speed: float, n_shells: int, t_end: float):
    config = {"initial": dict(initial_items), "units": {"system": system}}
    ref = reference_cloud(config)
    run = run_collapse(ref.rho0, ref.R, ref.mass, sound_speed, n_shells, t_end, _gravitational_constant(config),
                       sink_radius="default")
    r, rho, v = run.shell_profile(len(run.t) - 1)
    return r, rho, v, float(run.sink_mass[-1]), float(run.relative_energy_error)


def reference_profiles(config: dict, t_end: float, n_shells: int):
    """(r, rho, v, sink mass, energy error) of the Lagrangian reference at t_end, scene units
    (cached: the figure and the report ask for the same runs)."""
    return _reference(tuple(sorted(config["initial"].items())), config["units"]["system"],
                      config["eos"]["sound_speed"], n_shells, t_end)


def measure(run_dir, config: dict) -> dict:
    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    ref = reference_cloud(config)
    r, _, rho, h = particle_radii(last)
    r_ref, rho_ref, _, sink, _ = reference_profiles(config, last.time, SHELLS[-1])
    h_med = float(np.median(h))
    rho_ref_at = np.exp(np.interp(np.log(r), np.log(r_ref), np.log(rho_ref)))
    particle_mass = ref.mass / len(r)
    compared = (r > h_med) & (particle_mass / rho_ref_at < (np.sqrt(np.pi) * h_med) ** 3)
    rho_at = rho_ref_at[compared]
    log = read_log(run_dir)
    return {
        "time": last.time, "t_over_tff": last.time / ref.t_ff, "n_particles": len(r), "h": h_med,
        "density_error_median": float(np.median(np.abs(rho[compared] / rho_at - 1))),
        "density_error_p90": float(np.quantile(np.abs(rho[compared] / rho_at - 1), 0.9)),
        "compared": int(compared.sum()), "r_outer": float(r[compared].max()),
        "sink_mass_fraction": sink / ref.mass,
        "energy_drift": float(np.max(np.abs(log["energy"] - log["energy"][0])) / np.max(np.abs(log["gravitational"]))),
    }


def report(run_dir, config: dict) -> str:
    m = measure(run_dir, config)
    return "\n".join([
        f"isothermal collapse, {m['n_particles']} particles, t = {m['time']:.4g} ({m['t_over_tff']:.3f} t_ff);"
        f" reference: 1D Lagrangian code, {SHELLS[-1]} shells",
        f"  density vs reference for the {m['compared']} particles with h < r < {m['r_outer']:.3g}"
        f" (h = {m['h']:.3g}): median |error| {100 * m['density_error_median']:.1f}%,"
        f" 90th percentile {100 * m['density_error_p90']:.1f}%",
        f"  reference: {100 * m['sink_mass_fraction']:.1f}% of the mass in its central sink (inside 1e-3 R)",
        f"  energy drift: {100 * m['energy_drift']:.3f}% of |gravitational energy|",
    ])


def figure(run_dir, config: dict) -> Path:
    """Fig. 6: density against radius, SPH particles over the 50- and 300-shell references."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    r, _, rho, h = particle_radii(last)
    units = Units.from_config(config)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    r_300, rho_300, *_ = reference_profiles(config, last.time, 300)
    r_50, rho_50, *_ = reference_profiles(config, last.time, 50)
    ax.loglog(r_300, rho_300, "k-", lw=1, label="finite difference, 300 shells")
    ax.loglog(r_50, rho_50, "s", mfc="none", color="k", ms=5, label="finite difference, 50 shells")
    ax.loglog(r, rho, "x", ms=3, color="C0", label=f"SPH, N = {len(r)}")
    ax.axvline(np.median(h), color="C3", lw=0.8, ls=":", label="h")
    ax.set_xlabel(f"r [{units.name('length')}]")
    ax.set_ylabel(f"density [{units.name('density').replace('^d', '^3')}]")
    ax.set_title(f"Isothermal collapse (Gingold & Monaghan 1982, Fig. 6), t = {last.time:.4g} {units.name('time')}",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(run_dir) / "isothermal_collapse.png"
    save_figure(fig, path)
    plt.close(fig)
    return path
