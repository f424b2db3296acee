"""The isothermal collapse (Sec. 5c, Fig. 6) against warpsph's 1D Lagrangian code.

The reference is reference/lagrangian_collapse.py run from the run's own initial profile, mass
and sound speed, with 50 and 300 shells as in Fig. 6, to the run's last snapshot time, with its
default central sink (the isothermal core of the default cloud goes singular at 1.41 t_ff; the
sink at 1e-3 R, far inside h, keeps the flow outside it unchanged). SPH densities are compared
with the 300-shell profile, interpolated in log rho against log r, at each particle's radius,
outside two of its smoothing lengths from the centre (the paper: the two must differ within ~h)
and where the reference holds at least one particle mass per kernel volume, m/rho_ref < (sqrt(pi) h)^3
(beyond, "in the very low density region SPH is not very accurate because there are very few
particles there": a particle's own kernel then sets its density).

After the reference's core goes singular (1.41 t_ff) its innermost shells are a point mass at the
centre, and it has no density for the gas they were. An SPH run without sinks keeps that gas as
particles, the innermost by radius, in a clump far denser than any shell left on the grid (whose
innermost density the interpolation above then repeats inwards); one with sinks (warpsph/sinks.py)
holds part of it in its point masses, which are not compared (their mass is reported beside the
reference's). So the same figures are also given "beyond the sink" (the `*_beyond_sink` keys): for
the particles outside two of their own smoothing lengths of the SPH gas that holds the rest of the
sink's mass by mass coordinate, r > r_s + 2 h_i, r_s the radius of the outermost of the innermost
gas particles whose masses add up to at most the reference's sink mass less the run's sinks'.
That is the exclusion r > 2 h_i about the centre carried over to the region that the
reference has replaced by a point: inside r_s there is no reference profile to compare with, and
a particle within 2 h_i of that gas takes its density partly from it, through its kernel, as one
within 2 h_i of the centre does from an unresolved core. Before the sink forms r_s = 0 and the
two sets of figures are the same; the r > 2 h_i figures are kept beside them, not replaced.

A density error mixes two things: where the mass is (the dynamics) and how the kernel estimates
it (the smoothing of a curved profile over h, the particles' arrangement). Two more figures part
them. The mass profile: each gas particle's mass coordinate M (the run's sinks, the gas inside it
and half its own) against the radius holding M in the reference, |r/r_ref(M) - 1|: no kernel
enters it. The estimator's own error: the run's particles moved radially onto the reference's
mass profile, each keeping its direction, their densities solved again by the run's h rule, and
compared with the reference as the run is: the score of a run whose mass lay exactly where the
reference's does, at this N. Where it exceeds the run's own error, the run's smoothing error and
its mass profile's error partly cancel.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..io import load_snapshot
from ..reference.lagrangian_collapse import run_collapse
from ..reference.shells import smoothed_shell_density
from ..run_folder import RunFolder, read_log, save_figure
from ..units import Units
from .spherical_collapse import _gravitational_constant, gas_order, particle_radii, reference_cloud, sink_mass

SHELLS = (50, 300)


@dataclass(frozen=True)
class Reference:
    """The 300- (or 50-) shell reference at one time, scene units: shell radii (each halving its
    shell's volume), densities and velocities, the shells' masses, the boundaries' radii and the
    mass inside each (the innermost boundary is the centre, holding the sink's mass), the sink's
    mass and the reference run's relative energy error."""

    r: np.ndarray
    rho: np.ndarray
    v: np.ndarray
    shell_mass: np.ndarray
    boundary_r: np.ndarray
    boundary_mass: np.ndarray
    sink: float
    energy_error: float


@lru_cache(maxsize=8)
def _reference(initial_items: tuple, system: str, sound_speed: float, n_shells: int, t_end: float) -> Reference:
    config = {"initial": dict(initial_items), "units": {"system": system}}
    ref = reference_cloud(config)
    run = run_collapse(ref.rho0, ref.R, ref.mass, sound_speed, n_shells, t_end, _gravitational_constant(config),
                       sink_radius="default")
    last = len(run.t) - 1
    r, rho, v = run.shell_profile(last)
    gone = int(run.n_accreted[last])
    return Reference(r, rho, v, np.diff(run.m)[gone:], run.r[last, gone:], run.m[gone:], float(run.sink_mass[-1]),
                     float(run.relative_energy_error))


def reference_profiles(config: dict, t_end: float, n_shells: int) -> Reference:
    """The Lagrangian reference at t_end (cached: the figure and the report ask for the same runs)."""
    return _reference(tuple(sorted(config["initial"].items())), config["units"]["system"],
                      config["eos"]["sound_speed"], n_shells, t_end)


def smoothed_reference(r, h, r_ref, shell_mass, point_mass):
    """The reference's shells and `point_mass` at the centre smoothed with the Gaussian of each
    particle's own h, at the particles' radii: what the kernel estimate of the exact profile would
    give there, apart from the estimator's sampling. The point is the part of the reference's sink
    that the run holds as gas (its sink mass less the run's sinks'): a run's point masses are not
    in its density sums, the gas particles are."""
    point = point_mass * np.exp(-(r / h) ** 2) / (np.pi ** 1.5 * h ** 3)
    shells = [smoothed_shell_density(r[k:k + 256], r_ref, shell_mass, h[k:k + 256, None])
              for k in range(0, len(r), 256)]  # blocks of particles against every shell
    return point + np.concatenate(shells)


def sink_region_radius(r, mass, sink: float) -> float:
    """r_s: the radius of the outermost of the innermost particles (by radius) whose masses add up
    to at most `sink`, the reference's sink mass; 0 where none does (before the sink forms)."""
    order = np.argsort(r, kind="stable")
    inside = np.cumsum(mass[order]) <= sink * (1.0 + 1e-12)
    return float(r[order][inside].max()) if inside.any() else 0.0


RADIAL_EDGES = (0.04, 0.08, 0.14, 0.27, 0.41, 0.61, 0.82)  # the radial bins' edges, in units of the cloud's R
MASS_EDGES = (0.2, 0.4, 0.6, 0.8, 0.9)  # the mass-coordinate bins' edges, in units of the cloud's mass


def binned_medians(coordinate, edges, **series) -> list[dict]:
    """For each bin [0, e_0), [e_0, e_1), ..., [e_last, inf) of `coordinate` that holds particles:
    its edges ("lo", "hi"), how many ("n") and the median of each named series there."""
    bounds = (0.0, *edges, np.inf)
    rows = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        inside = (coordinate >= lo) & (coordinate < hi)
        if inside.any():
            rows.append({"lo": lo, "hi": hi, "n": int(inside.sum()),
                         **{name: float(np.median(values[inside])) for name, values in series.items()}})
    return rows


def reference_radius(r, mass, held: float, reference: Reference):
    """(r_ref, M): M_i, the mass the run holds inside particle i (its sinks', the gas at smaller
    radii and half the particle's own), and r_ref, the radius inside which the reference holds
    M_i (its density is uniform within a shell: r^3 linear in M there). r/r_ref - 1 is the error of
    the mass profile, the dynamics' alone: no kernel estimate enters it. r_ref is nan where M_i
    lies inside the reference's sink (gas the run holds that the reference has accreted)."""
    order = np.argsort(r, kind="stable")
    sorted_mass = mass[order]
    coordinate = np.empty(len(r))
    coordinate[order] = held + np.cumsum(sorted_mass) - 0.5 * sorted_mass
    radius = np.full(len(r), np.nan)
    known = coordinate >= reference.boundary_mass[0]
    radius[known] = np.interp(coordinate[known], reference.boundary_mass, reference.boundary_r ** 3) ** (1.0 / 3.0)
    return radius, coordinate


def estimate_on_reference(position, mass, h, radius, config: dict):
    """(r, rho, h) the run's own estimator gives on the reference's mass profile: each gas
    particle moved along its own direction to `radius` (reference_radius; one without a reference
    radius stays), rho and h solved again by the run's rule, h = eta (m/rho)^(1/3)
    (warpsph.settle.adaptive_density). Its errors against the reference are the kernel's and the
    particles' arrangement's alone, at this N: what a run with an exact mass profile would score."""
    from ..settle import adaptive_density

    r = np.linalg.norm(position, axis=1)
    target = np.where(np.isfinite(radius), radius, r)
    moved = position * (target / np.maximum(r, 1e-300))[:, None]
    rho, solved = adaptive_density(moved, mass, h, config["smoothing_length"]["eta"],
                                   config["sph"]["gaussian_cutoff"])
    return target, rho, solved


def _against_reference(r, rho, h, mass, reference: Reference):
    """rho/rho_ref - 1 at the particles' radii (rho_ref interpolated in log rho against log r), and
    the masks r > 2 h_i ("outside") and m/rho_ref < (sqrt(pi) h_med)^3 ("resolved")."""
    rho_ref_at = np.exp(np.interp(np.log(r), np.log(reference.r), np.log(reference.rho)))
    resolved = np.median(mass) / rho_ref_at < (np.sqrt(np.pi) * float(np.median(h))) ** 3
    return rho / rho_ref_at - 1, r > 2.0 * h, resolved


def _median(values, mask):
    return float(np.median(values[mask])) if mask.any() else None


def density_errors(snapshot, config: dict) -> dict:
    """|rho/rho_ref - 1| at one snapshot for the particles outside two of their own smoothing
    lengths from the centre (r > 2 h_i): over all of them ("all"), and over those where the
    reference holds at least one particle mass per kernel volume of the median h,
    m/rho_ref < (sqrt(pi) h_med)^3 ("resolved": median, 90th percentile, how many, and the median
    against the reference smoothed with each particle's h). The same two medians beyond the
    reference's sink (module notes), r > r_s + 2 h_i: "median_all_beyond_sink" and
    "median_beyond_sink", with r_s ("r_sink") and how many ("beyond_sink", "compared_beyond_sink");
    "by_radius", the signed errors of the particles at r > 2 h_i by radius (binned_medians). The
    mass profile's error, |r/r_ref(M) - 1| (reference_radius) over the resolved particles at
    r > 2 h_i ("radius_error"), and its signed medians by M/M0 over all the gas that has an r_ref
    ("by_mass"); with the 'adaptive' h rule, the run's estimator on the reference's mass profile
    (estimate_on_reference), its median errors over all ("floor_all") and the resolved ("floor").
    None where no particle qualifies."""
    ref = reference_cloud(config)
    r, _, rho, h = particle_radii(snapshot)
    order = gas_order(snapshot)
    mass = snapshot.particles["mass"][order]
    reference = reference_profiles(config, snapshot.time, SHELLS[-1])
    held = sink_mass(snapshot)  # by the run's own sinks
    signed, outside, resolved = _against_reference(r, rho, h, mass, reference)
    error = np.abs(signed)
    compared = outside & resolved
    r_sink = sink_region_radius(r, mass, max(reference.sink - held, 0.0))
    beyond = r > r_sink + 2.0 * h
    radius, coordinate = reference_radius(r, mass, held, reference)
    radius_error = r / radius - 1
    known = np.isfinite(radius)
    out = {"time": snapshot.time, "t_over_tff": snapshot.time / ref.t_ff, "compared": int(compared.sum()),
           "h_median": float(np.median(h)), "sink_mass_fraction": reference.sink / ref.mass,
           "run_sink_mass_fraction": held / ref.mass, "median": None, "median_smoothed": None,
           "median_all": _median(error, outside), "outside": int(outside.sum()),
           "r_sink": r_sink, "beyond_sink": int(beyond.sum()), "compared_beyond_sink": int((beyond & resolved).sum()),
           "median_all_beyond_sink": _median(error, beyond), "median_beyond_sink": _median(error, beyond & resolved),
           "radius_error": _median(np.abs(radius_error), compared & known),
           "by_mass": binned_medians(coordinate[known] / ref.mass, MASS_EDGES, median=radius_error[known]),
           "floor": None, "floor_all": None}
    smoothed = smoothed_reference(r[outside], h[outside], reference.r, reference.shell_mass,
                                  max(reference.sink - held, 0.0))  # the particles at r > 2h
    out["by_radius"] = binned_medians(r[outside] / ref.R, RADIAL_EDGES, median=signed[outside],
                                      median_smoothed=rho[outside] / smoothed - 1)
    if compared.any():
        smoothed_compared = smoothed[compared[outside]]
        out.update(median=float(np.median(error[compared])), p90=float(np.quantile(error[compared], 0.9)),
                   median_smoothed=float(np.median(np.abs(rho[compared] / smoothed_compared - 1))),
                   r_outer=float(r[compared].max()))
    if config["smoothing_length"]["rule"] == "adaptive" and config["sph"]["kernel"] == "gaussian":
        position = snapshot.particles["position"][order]
        r_floor, rho_floor, h_floor = estimate_on_reference(position, mass, h, radius, config)
        floor, floor_outside, floor_resolved = _against_reference(r_floor, rho_floor, h_floor, mass, reference)
        out.update(floor_all=_median(np.abs(floor), floor_outside),
                   floor=_median(np.abs(floor), floor_outside & floor_resolved))
    return out


def measure(run_dir, config: dict) -> dict:
    """Density errors at the snapshot nearest 1 t_ff and at the last, and the energy drift."""
    paths = RunFolder(run_dir).snapshot_paths()
    ref = reference_cloud(config)
    snapshots = [load_snapshot(path) for path in paths]
    nearest = min(snapshots[1:] or snapshots, key=lambda snap: abs(snap.time / ref.t_ff - 1.0))
    log = read_log(run_dir)
    return {
        "n_particles": len(snapshots[0].particles["mass"]),
        "at_tff": density_errors(nearest, config), "last": density_errors(snapshots[-1], config),
        "energy_drift": float(np.max(np.abs(log["energy"] - log["energy"][0])) / np.max(np.abs(log["gravitational"]))),
    }


def _percent(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def _bin(lo: float, hi: float) -> str:
    """A bin of binned_medians as the report names it: "0.04-0.08", or "0.82+" for the last."""
    return f"{lo:.2f}+" if np.isinf(hi) else f"{lo:.2f}-{hi:.2f}"


def report(run_dir, config: dict) -> str:
    m = measure(run_dir, config)
    lines = [f"isothermal collapse, {m['n_particles']} particles; reference: 1D Lagrangian code, {SHELLS[-1]} shells"]
    for at in (m["at_tff"], m["last"]):
        lines.append(f"  t = {at['time']:.4g} ({at['t_over_tff']:.3f} t_ff), median h {at['h_median']:.3g}: density"
                     f" vs reference, median |error| of the {at['outside']} particles at r > 2 h: "
                     + ("-" if at["median_all"] is None else f"{100 * at['median_all']:.1f}%"))
        if at["median"] is None:
            lines.append("    none where the reference holds a particle mass per kernel volume of the median h")
        else:
            lines.append(f"    of the {at['compared']} where the reference holds a particle mass per kernel volume of the"
                         f" median h (r < {at['r_outer']:.3g}): {100 * at['median']:.1f}% (90th percentile"
                         f" {100 * at['p90']:.1f}%), against it smoothed with each h: {100 * at['median_smoothed']:.1f}%")
        if at["by_radius"]:
            lines.append("    by radius, r/R: signed median of rho/rho_ref - 1 (against it smoothed), of the particles at"
                         " r > 2 h: " + "; ".join(
                             f"{_bin(b['lo'], b['hi'])} {100 * b['median']:+.1f}% ({100 * b['median_smoothed']:+.1f}%)"
                             for b in at["by_radius"]))
        if at["radius_error"] is not None:
            lines.append(f"    mass profile (no kernel estimate): median |r/r_ref(M) - 1| of those resolved, r_ref(M) the"
                         f" radius holding the same mass in the reference: {_percent(at['radius_error'])}; signed by"
                         f" M/M0: " + "; ".join(f"{_bin(b['lo'], b['hi'])} {100 * b['median']:+.1f}%"
                                               for b in at["by_mass"]))
        if at["floor"] is not None:
            lines.append(f"    the run's estimator on the reference's mass profile (the particles moved radially onto it,"
                         f" rho and h solved again): {_percent(at['floor_all'])} at r > 2 h,"
                         f" {_percent(at['floor'])} resolved: the kernel's own error at this N")
        if at["r_sink"] > 0:
            lines.append(f"    beyond the reference's sink, r > r_s + 2 h (r_s = {at['r_sink']:.3g}, the SPH gas holding"
                         f" its mass): {_percent(at['median_all_beyond_sink'])} of {at['beyond_sink']};"
                         f" {_percent(at['median_beyond_sink'])} of the {at['compared_beyond_sink']} resolved")
    lines += [f"  reference: {100 * m['last']['sink_mass_fraction']:.1f}% of the mass in its central sink"
              f" (inside 1e-3 R) at the end"
              + (f"; the run's sinks: {100 * m['last']['run_sink_mass_fraction']:.1f}%"
                 if m["last"]["run_sink_mass_fraction"] > 0 else ""),
              f"  energy drift: {100 * m['energy_drift']:.3f}% of |gravitational energy|"]
    return "\n".join(lines)


def figure(run_dir, config: dict, path: Path) -> None:
    """Fig. 6 into `path`: density against radius, SPH particles over the 50- and 300-shell references."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    r, _, rho, h = particle_radii(last)
    units = Units.from_config(config)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    fine, coarse = reference_profiles(config, last.time, 300), reference_profiles(config, last.time, 50)
    ax.loglog(fine.r, fine.rho, "k-", lw=1, label="finite difference, 300 shells")
    ax.loglog(coarse.r, coarse.rho, "s", mfc="none", color="k", ms=5, label="finite difference, 50 shells")
    held = sink_mass(last) / reference_cloud(config).mass
    ax.loglog(r, rho, "x", ms=3, color="C0", label=f"SPH, N = {len(r)}"
              + (f" gas particles and a sink of {100 * held:.1f}% of the mass" if held > 0 else ""))
    ax.axvline(np.median(h), color="C3", lw=0.8, ls=":", label="h")
    ax.set_xlabel(f"r [{units.name('length')}]")
    ax.set_ylabel(f"density [{units.name('density').replace('^d', '^3')}]")
    ax.set_title(f"Isothermal collapse (Gingold & Monaghan 1982, Fig. 6), t = {last.time:.4g} {units.name('time')}",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
