"""A rotating cloud's collapse (beyond the paper): where its angular momentum goes, and how well it is kept.

A spherical cloud in solid-body rotation (warpsph/scenes/spherical_cloud.py, `angular_velocity`)
has no exact or reference solution here: the comparison is with the conservation laws, through
the sinks' joins (warpsph/sinks.py). From the log (every step): the total angular momentum L (the
rows' sum m x x v plus the sinks' spins), its largest change over |L(0)|; the total energy (the
accreted part included) over the largest |W|; the momentum over sum m |v| at the start. From each
snapshot: L_z of the gas, of the sinks' orbits (sum m x x v of the point masses) and of their
spins (/integrator sink_spin), in units of L_z(0), and the sinks' mass: the budget the figure
draws.
"""

from pathlib import Path

import numpy as np

from ..config import ConfigError
from ..io import load_snapshot
from ..run_folder import RunFolder, read_log, save_figure
from ..units import Units

DENSEST = 0.1  # the map frames this fraction of the gas, the densest, and the sinks ...
FRAME = 1.5  # ... with this margin
PIXELS = 256


def budget(snap, config: dict) -> dict:
    """L_z of the gas, of the sinks' orbits and of their spins, and the sinks' mass, in the scene's units."""
    p = snap.particles
    lz = p["mass"] * (p["position"][:, 0] * p["velocity"][:, 1] - p["position"][:, 1] * p["velocity"][:, 0])
    point = p["point_mass"] == 1
    spins = np.reshape(snap.integrator.get("sink_spin") or [], (-1, 3))
    return {"time": snap.time, "gas": float(lz[~point].sum()), "orbits": float(lz[point].sum()),
            "spins": float(spins[:, 2].sum()) * Units.from_config(config).factor("angular_momentum"),
            "sinks": int(point.sum()), "sink_mass": float(p["mass"][point].sum()), "mass": float(p["mass"].sum())}


def measure(run_dir, config: dict) -> dict:
    log = read_log(run_dir)
    angular = np.stack([log[f"angular_{a}"] for a in "xyz"], axis=1)
    momentum = np.stack([log[f"momentum_{a}"] for a in "xyz"], axis=1)
    start = np.linalg.norm(angular[0])
    if start == 0.0:
        raise ConfigError(f"{run_dir}: the run's angular momentum is 0 at the start; the rotating collapse's "
                          f"comparison needs a cloud that turns ([initial] angular_velocity != 0)")
    paths = RunFolder(run_dir).snapshot_paths()
    start_snap = load_snapshot(paths[0])
    budgets = [budget(start_snap, config)] + [budget(load_snapshot(path), config) for path in paths[1:]]
    first = start_snap.particles
    mass_speed = np.sum(first["mass"] * np.linalg.norm(first["velocity"], axis=1))
    energy = log["energy"]
    return {"n_particles": len(first["mass"]), "steps": int(log["step"][-1]), "end_time": float(log["time"][-1]),
            "l_start": float(angular[0, 2]), "budgets": budgets,
            "angular_drift": float(np.max(np.linalg.norm(angular - angular[0], axis=1)) / start),
            "energy_drift": float(np.max(np.abs(energy - energy[0])) / np.max(np.abs(log["gravitational"]))),
            "momentum_drift": float(np.max(np.linalg.norm(momentum - momentum[0], axis=1)) / mass_speed),
            "rotation": float(log["kinetic"][0] / abs(log["gravitational"][0]))}


def report(run_dir, config: dict) -> str:
    m = measure(run_dir, config)
    last = m["budgets"][-1]
    lz = m["l_start"]
    return "\n".join([
        f"Rotating collapse, {m['n_particles']} particles, Omega = {config['initial']['angular_velocity']:.4g} "
        f"(E_rot/|W| = {m['rotation']:.3f} at the start), to t = {m['end_time']:.4g} in {m['steps']} steps",
        f"  at the end: {last['sinks']} sinks holding {last['sink_mass'] / last['mass']:.2%} of the mass; L_z in "
        f"units of L_z(0): gas {last['gas'] / lz:.4f}, sinks' orbits {last['orbits'] / lz:.3e}, "
        f"their spins {last['spins'] / lz:.3e}",
        f"  conserved: angular momentum (spins included) to {m['angular_drift']:.1e} of |L(0)|, energy (accreted "
        f"included) to {m['energy_drift']:.1e} of max |W|, momentum to {m['momentum_drift']:.1e} of sum m |v|"])


def figure(run_dir, config: dict, path) -> Path:
    """The column density of the last snapshot seen along the rotation axis, and the L_z budget
    (gas, sinks' orbits and spins, their sum against the log's total) at the snapshots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..maps import View, map_label, snapshot_map

    m = measure(run_dir, config)
    last = load_snapshot(RunFolder(run_dir).snapshot_paths()[-1])
    p = last.particles
    point = p["point_mass"] == 1
    densest = p["density"] >= np.quantile(p["density"][~point], 1.0 - DENSEST)
    width = 2.0 * FRAME * np.max(np.linalg.norm(p["position"][densest | point, :2], axis=1))
    view = View.along("z", (0.0, 0.0, 0.0), (width, width), (PIXELS, PIXELS))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.6))
    image = snapshot_map(last, "density", column=True, view=view)
    positive = image[image > 0]
    shown = np.log10(np.where(image > 0, image, positive.min() if positive.size else 1.0))
    im = left.imshow(shown, origin="lower", cmap="magma", extent=view.extent())
    left.plot(p["position"][point, 0], p["position"][point, 1], "c+", ms=7, label=f"{point.sum()} sinks")
    fig.colorbar(im, ax=left, label="log10 " + map_label(last, "density", column=True))
    left.set_title(f"along z, t = {last.time:.3g}", fontsize=9)
    left.set_xlabel("x")
    left.set_ylabel("y")
    if point.any():
        left.legend(fontsize=8, loc="upper right")
    t = np.array([b["time"] for b in m["budgets"]])
    lz = m["l_start"]
    for key, label in (("gas", "gas"), ("orbits", "sinks' orbits"), ("spins", "sinks' spins")):
        right.plot(t, [b[key] / lz for b in m["budgets"]], "o-", ms=3, label=label)
    right.plot(t, [(b["gas"] + b["orbits"] + b["spins"]) / lz for b in m["budgets"]], "k--", lw=1,
               label=f"sum (log's total kept to {m['angular_drift']:.0e})")
    right.set_yscale("symlog", linthresh=1e-4)
    right.set_xlabel("t")
    right.set_ylabel("L_z / L_z(0)")
    right.legend(fontsize=8)
    fig.suptitle(f"Rotating collapse, N = {m['n_particles']}, E_rot/|W| = {m['rotation']:.3f}", fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(path))
    plt.close(fig)
    return Path(path)
