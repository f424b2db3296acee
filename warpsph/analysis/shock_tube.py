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
kernels and eta). A bias there is the star state itself set wrong (docs/physics.md, "Stretched
lattices").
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


def star_bias(snap) -> dict | None:
    """The star state's bias left of the contact (module docstring): {"rho", "p", "count"}, or
    None where no particle lies in the middle half of that region (t = 0)."""
    if snap.time <= 0:
        return None
    solution = exact_solution(snap.config)
    tail, contact = solution.left_wave.tail_speed * snap.time, solution.u_star * snap.time
    quarter = 0.25 * (contact - tail)
    x = snap.particles["position"][:, 0]
    inside = (x > tail + quarter) & (x < contact - quarter)
    if not inside.any():
        return None
    return {"rho": float(np.mean(snap.particles["density"][inside]) / solution.rho_star_left - 1.0),
            "p": float(np.mean(snap.particles["pressure"][inside]) / solution.p_star - 1.0),
            "count": int(inside.sum())}


def measure(run_dir) -> dict:
    """Errors and the star state's bias at the last snapshot; conservation over the run."""
    folder = RunFolder(run_dir)
    last = load_snapshot(folder.snapshot_paths()[-1])
    log = read_log(run_dir)
    return {"time": last.time, "n_particles": len(last.particles["mass"]), "errors": errors(last),
            "star_bias": star_bias(last), "energy_drift": energy_drift(log),
            "momentum": momentum_drift(log, last.particles)}


def report(run_dir, config: dict) -> str:
    m = measure(run_dir)
    e = m["errors"]
    return "\n".join([
        f"shock tube, {m['n_particles']} particles, t = {m['time']:.4g} (exact: ideal-gas Riemann solution, "
        f"gamma = {config['eos']['gamma']:.4g})",
        f"  L1 over |x| < {REGION}: density {e['rho']:.3e}, velocity {e['u']:.3e}, pressure {e['p']:.3e}, "
        f"u {e['e']:.3e}",
        star_line(m["star_bias"]),
        f"  energy: largest relative change {m['energy_drift']:.2e}; momentum: |sum m v|/sum m |v| <= "
        f"{m['momentum']:.2e}"])


def star_line(bias: dict | None) -> str:
    if bias is None:
        return "  star state left of the contact: no particle in the middle half of its region"
    return (f"  star state left of the contact (middle half, {bias['count']} particles): mean density "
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
