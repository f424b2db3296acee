"""The adiabatic shock tube (Sod 1978) against the exact Riemann solution of an ideal gas.

The tube of warpsph/scenes/shock_tube.py has its interface at x = 0 and a mirror interface at the
periodic wrap x = +-1; in |x| < 1/2 the flow is the one interface's exact solution
(reference/ideal_riemann.py) until the two interfaces' waves meet. Measured at each snapshot, over
the particles with |x| < 1/2:

    L1(q) = (1/N) sum_i |q_i - q_exact(x_i)|      q = density, v_x, pressure, u

(the mean over particles, as Phantom's and PySPH's Sod tests take it), and from the log the total
energy's largest relative change and the momentum's largest |sum m v| over sum m |v|. Beside the
L1 norms, which add up a smeared wave and a wrong state alike, the star state's bias: the mean
rho/rho*_L - 1 and P/P* - 1 over the particles in the middle half of the star region left of the
contact (between the left wave's tail and the contact), where the exact solution is flat and
the waves' smoothing does not reach wherever the kernel's radius is below a quarter of the
region's width (0.05 at t = 0.2 for Sod's states: n_left above ~100, 1D or 3D, with the scenes'
kernels and eta); and the same right of the contact (contact to shock, against rho*_R). A bias
there is the star state itself set wrong (docs/physics.md, "Stretched lattices"); the two sides'
pressures should be one, P*. L1(rho) is also split by region (l1_by_region), to say where it is lost.
"""

from pathlib import Path

import numpy as np

from ..io import load_snapshot
from ..reference.ideal_riemann import l1_error, solve_ideal_riemann
from ..run_folder import RunFolder, read_log, save_figure
from .drifts import energy_drift, momentum_drift

REGION = 0.5  # |x| < REGION is one interface's tube


def exact_solution(config: dict):
    ini = config["initial"]
    return solve_ideal_riemann(ini["rho_left"], 0.0, ini["p_left"], ini["rho_right"], 0.0, ini["p_right"],
                               gamma=config["eos"]["gamma"])


def profile(snap, x) -> dict:
    """The exact {density, speed, pressure} at positions x at the snapshot's time ({} at t = 0)."""
    if snap.time <= 0:
        return {}
    exact = exact_solution(snap.config).profile(np.asarray(x, dtype=float), snap.time)
    return {"density": exact.rho, "speed": np.abs(exact.u), "pressure": exact.p}


def errors(snap) -> dict:
    """L1 of density, velocity, pressure and u over |x| < 1/2 (module docstring)."""
    p = snap.particles
    x = p["position"][:, 0]
    inside = np.abs(x) < REGION
    solution = exact_solution(snap.config)
    values = {"rho": p["density"], "u": p["velocity"][:, 0], "p": p["pressure"], "e": p["internal_energy"]}
    return {name: l1_error(solution, x[inside], v[inside], snap.time, name) for name, v in values.items()}


SHOCK_BAND = 0.03  # half-width of the "around the shock" region of l1_by_region


def star_states(x, rho, p, t: float, solution) -> dict:
    """The star state's bias either side of the contact (module docstring): {"left", "right"}, each
    {"rho", "p", "count"} (the mean density over rho*_L or rho*_R and the mean pressure over P*, less
    one, over the middle half of the flat region: fan's tail to contact, contact to shock), or None
    where no particle lies there (t = 0). For any particle data (Phantom's too: tools/phantom_sod.sh)."""
    x, rho, p = (np.asarray(a, dtype=float) for a in (x, rho, p))
    tail, contact = solution.left_wave.tail_speed * t, solution.u_star * t
    shock = solution.right_wave.head_speed * t
    out = {}
    for side, (a, b), rho_star in (("left", (tail, contact), solution.rho_star_left),
                                   ("right", (contact, shock), solution.rho_star_right)):
        quarter = 0.25 * (b - a)
        inside = (x > a + quarter) & (x < b - quarter)
        out[side] = None if t <= 0 or not inside.any() else {
            "rho": float(np.mean(rho[inside]) / rho_star - 1.0), "p": float(np.mean(p[inside]) / solution.p_star - 1.0),
            "count": int(inside.sum())}
    return out


def l1_by_region(x, rho, t: float, solution) -> list[tuple[str, float, float, int]]:
    """L1(rho) over |x| < 1/2 split by region of the exact solution (undisturbed left, fan, fan's
    tail to contact, contact to the shock's band, the band of +-SHOCK_BAND round the shock,
    undisturbed right): (name, share of the whole L1, the region's own mean, particles); the
    shares add up to L1(rho)."""
    x, rho = np.asarray(x, dtype=float), np.asarray(rho, dtype=float)
    inside = np.abs(x) < REGION
    n = max(int(inside.sum()), 1)
    deviation = np.abs(rho - solution.profile(x, t).rho)
    head, tail = solution.left_wave.head_speed * t, solution.left_wave.tail_speed * t
    contact, shock = solution.u_star * t, solution.right_wave.head_speed * t
    regions = (("undisturbed left", x < head), ("rarefaction fan", (x >= head) & (x < tail)),
               ("fan tail to contact", (x >= tail) & (x < contact)),
               ("contact to shock band", (x >= contact) & (x < shock - SHOCK_BAND)),
               ("around the shock", np.abs(x - shock) <= SHOCK_BAND), ("undisturbed right", x > shock + SHOCK_BAND))
    rows = []
    for name, region in regions:
        region = region & inside
        count = int(region.sum())
        rows.append((name, float(deviation[region].sum() / n), float(deviation[region].mean()) if count else 0.0, count))
    return rows


def star_bias(snap) -> dict | None:
    """The star state's bias left of the contact (star_states' "left") of a snapshot."""
    solution = exact_solution(snap.config)
    particles = snap.particles
    return star_states(particles["position"][:, 0], particles["density"], particles["pressure"], snap.time,
                       solution)["left"]


def star_history(folder: RunFolder) -> list[dict]:
    """The star state either side of the contact (star_states) at each snapshot after t = 0:
    [{"time", "left", "right"}]. A tube on lattices has no length but the spacing, so a run at
    spacing dx at time t is the run at 2 dx at 2 t (docs/physics.md, "Stretched lattices"): the
    history of one resolution is the other's at half (or twice) the time."""
    rows = []
    for path in folder.snapshot_paths():
        snap = load_snapshot(path)
        if snap.time > 0:
            p = snap.particles
            states = star_states(p["position"][:, 0], p["density"], p["pressure"], snap.time,
                                 exact_solution(snap.config))
            rows.append({"time": snap.time, **states})
    return rows


def measure(run_dir) -> dict:
    """Errors, L1(rho) by region and the star states either side of the contact at the last
    snapshot; conservation over the run."""
    folder = RunFolder(run_dir)
    last = load_snapshot(folder.snapshot_paths()[-1])
    log = read_log(run_dir)
    particles, solution = last.particles, exact_solution(last.config)
    x = particles["position"][:, 0]
    states = star_states(x, particles["density"], particles["pressure"], last.time, solution)
    return {"time": last.time, "n_particles": len(last.particles["mass"]), "errors": errors(last),
            "star_bias": states["left"], "star_right": states["right"],
            "regions": l1_by_region(x, particles["density"], last.time, solution) if last.time > 0 else [],
            "history": star_history(folder),
            "energy_drift": energy_drift(log), "momentum": momentum_drift(log, last.particles)}


def report(run_dir, config: dict) -> str:
    m = measure(run_dir)
    e = m["errors"]
    return "\n".join([
        f"shock tube, {m['n_particles']} particles, t = {m['time']:.4g} (exact: ideal-gas Riemann solution, "
        f"gamma = {config['eos']['gamma']:.4g})",
        f"  L1 over |x| < {REGION}: density {e['rho']:.3e}, velocity {e['u']:.3e}, pressure {e['p']:.3e}, "
        f"u {e['e']:.3e}",
        *region_lines(m["regions"]),
        star_line(m["star_bias"]), star_line(m["star_right"], "right"),
        *history_lines(m["history"]),
        f"  energy: largest relative change {m['energy_drift']:.2e}; momentum: |sum m v|/sum m |v| <= "
        f"{m['momentum']:.2e}"])


def region_lines(rows) -> list[str]:
    """l1_by_region's rows as the report's lines (none at t = 0)."""
    if not rows:
        return []
    return ["  L1(rho) by region: share of the whole [the region's own mean] particles",
            *(f"    {name:22s} {share:.2e} [{mean:.2e}] {count}" for name, share, mean, count in rows)]


def star_pressures(rows: list[dict]) -> list[list[float]]:
    """star_history's rows where both sides have particles, as [time, left, right] star pressure
    biases."""
    return [[r["time"], r["left"]["p"], r["right"]["p"]] for r in rows if r["left"] is not None and r["right"] is not None]


def star_pressure_text(rows: list[list[float]]) -> str:
    """star_pressures' rows as text: 't = 0.05 -0.95% / -0.41%; ...'."""
    return "; ".join(f"t = {t:.4g} {left:+.2%} / {right:+.2%}" for t, left, right in rows)


def history_lines(rows: list[dict]) -> list[str]:
    """star_history's rows where both sides have particles: the pressure either side by time."""
    shown = star_pressures(rows)
    if not shown:
        return []
    return ["  star pressure left / right of the contact, of P*, by snapshot: " + star_pressure_text(shown)]


def star_line(bias: dict | None, side: str = "left") -> str:
    if bias is None:
        return f"  star state {side} of the contact: no particle in the middle half of its region"
    return (f"  star state {side} of the contact (middle half, {bias['count']} particles): mean density "
            f"{bias['rho']:+.2%}, pressure {bias['p']:+.2%} of the exact")


def figure(run_dir, config: dict, path) -> Path:
    """Density, velocity, pressure and u against x at the last snapshot, over the exact solution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    p = last.particles
    x = p["position"][:, 0]
    grid = np.linspace(-1.0, 1.0, 2001)
    exact = exact_solution(config).profile(grid, last.time) if last.time > 0 else None
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    panels = (("density", p["density"], "rho"), ("velocity", p["velocity"][:, 0], "u"),
              ("pressure", p["pressure"], "p"), ("specific internal energy", p["internal_energy"], "e"))
    for ax, (label, values, field) in zip(axes.ravel(), panels):
        ax.plot(x, values, ".", ms=2, color="C0", label=f"SPH, N = {len(x)}")
        if exact is not None:
            ax.plot(grid, getattr(exact, field), "k-", lw=1, label="exact")
        ax.set_ylabel(label)
        ax.set_xlim(-REGION, REGION)
    for ax in axes[1]:
        ax.set_xlabel("x")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Sod shock tube, t = {last.time:.3g}", fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(path))
    plt.close(fig)
    return Path(path)
