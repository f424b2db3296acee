"""The collapses of Sec. 5b and 5c at growing N: SPH against the exact free fall or the 1D code.

    python tools/collapse_convergence.py --device cuda:0 --sizes 2000,20000,200000,2000000 --out DIR
    python tools/collapse_convergence.py --device cpu --sizes 2000,20000 --out DIR
    python tools/collapse_convergence.py --scene isothermal_collapse --device cuda:0 --sizes 400,2000,20000 --out DIR
    python tools/collapse_convergence.py --device cpu --sizes 500,2000,8000 --jobs 2 --out DIR  # side by side

Each N runs the scene (default scenes/pressureless_collapse_paper.toml, the paper's single h) with
n_particles = N and, for the paper's h rules, the initial h scaled as N^(-1/3) from the paper's
7e13 m at N = 2000 (the 'adaptive' rule follows N by itself); gravity by the direct sum up to --direct-limit
particles, by the Barnes-Hut tree (theta = 0.5) beyond; the gas re-sorted into neighbour-grid order
every 10 steps. It writes DIR/convergence.md (the table: median errors of radius, radial velocity
and density against the exact solution smoothed with the run's h, by quarter of the mass; energy
drift; wall time per unit of simulated time) and DIR/convergence.json for the figure, which
`--figure DIR` draws (matplotlib) from the JSON, on any machine. For the isothermal collapse the
table gives the median density errors of warpsph/analysis/isothermal_collapse.py at 1 and 1.5 t_ff.

The particle numbers run one after another here, or with --jobs J up to J at once on a Dask
LocalCluster of J worker processes, or with --scheduler ADDRESS on a running Dask cluster, N number
k on device k mod the --devices list (warpsph/sweeps.py); a run on a worker writes its output to
DIR/n<N>.log. The rows are those of the runs one after another, wall times aside (a row run beside
others says how many: `at_once`, and the table's wall column). A failed run is one line; the
others' rows are kept (exit status 1).
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from warpsph import sweeps  # noqa: E402
from warpsph.analysis import isothermal_collapse  # noqa: E402
from warpsph.analysis.spherical_collapse import MASS_QUARTERS, measure_pressureless  # noqa: E402
from warpsph.config import load_scene  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def run_one(scene: str, n: int, device: str, out: Path, direct_limit: int) -> dict:
    config = load_scene(SCENES / f"{scene}.toml")
    config["initial"]["n_particles"] = n
    if config["smoothing_length"]["rule"] != "adaptive":
        config["smoothing_length"]["h"] = 7.0e13 * (2000.0 / n) ** (1.0 / 3.0)
    config["gravity"]["method"] = "direct" if n <= direct_limit else "tree"
    config["run"]["sort_interval"] = 10
    pressureless = config["eos"]["type"] == "pressureless"
    if pressureless:  # the isothermal comparison reads the snapshot nearest 1 t_ff too
        config["run"]["output_interval"] = config["run"]["end_time"]
    folder = out / f"n{n}"
    sim = Simulation(config, device=device, out=folder, overwrite=True)  # a re-measurement replaces its run
    start = time.perf_counter()
    sim.run(figure=False)
    wall = time.perf_counter() - start
    row = {"N": n, "gravity": config["gravity"]["method"], "steps": sim.step_count, "wall_s": wall}
    if not pressureless:
        m = isothermal_collapse.measure(folder, config)
        return {**row, "wall_per_tff": wall / m["last"]["t_over_tff"], "at_tff": m["at_tff"], "last": m["last"],
                "energy_drift": m["energy_drift"]}
    m = measure_pressureless(folder, config)
    return {**row, "wall_per_tff": wall / m["t_over_tff"], "errors": m["errors"], "energy_drift": m["energy_drift"],
            "central_density_ratio": m["central_density_ratio"], "h": m["h"], "band_worst": m["band_worst"]}


def wall_cell(row: dict) -> str:
    """Wall seconds per free-fall time, and how many runs shared the machine where more than one."""
    at_once = row.get("at_once", 1)
    return f"{row['wall_per_tff']:.3g}" + (f" (up to {at_once} at once)" if at_once > 1 else "")


def isothermal_table(rows: list[dict], device: str) -> str:
    pct = lambda v: "-" if v is None else f"{100 * v:.1f}%"
    header = ["N", "gravity", "steps", "r > 2h, 1 t_ff", "r > 2h, 1.5 t_ff", "resolved, 1 t_ff", "resolved, 1.5 t_ff",
              "energy drift", "wall s / t_ff"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for r in rows:
        cells = [f"{r['N']:,}", r["gravity"], str(r["steps"]), pct(r["at_tff"]["median_all"]),
                 pct(r["last"]["median_all"]), pct(r["at_tff"]["median"]), pct(r["last"]["median"]),
                 f"{100 * r['energy_drift']:.3f}%", wall_cell(r)]
        lines.append("| " + " | ".join(cells) + " |")
    return (f"Isothermal collapse (Sec. 5c) on {device}: median |rho/rho_ref - 1| against the 300-shell 1D code, "
            "for the particles at r > 2 h and for those where the reference holds a particle mass per kernel "
            "volume of the median h ('resolved').\n\n" + "\n".join(lines) + "\n")


def table(rows: list[dict], device: str) -> str:
    quarters = [f"{a:.0%}-{b:.0%}" for a, b in MASS_QUARTERS]
    header = ["N", "gravity", "steps", *[f"radius {q}" for q in quarters[:3]],
              *[f"velocity {q}" for q in quarters[1:3]], *[f"density {q}" for q in quarters[:2]],
              "worst bin 0.11-0.87 a", "central rho/rho0", "energy drift", "wall s / t_ff"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for r in rows:
        e = r["errors"]
        cells = [f"{r['N']:,}", r["gravity"], str(r["steps"]), *[f"{100 * v:.2f}%" for v in e["radius"][:3]],
                 *[f"{100 * v:.2f}%" for v in e["velocity"][1:3]],
                 *[f"{100 * v:.2f}%" for v in e["smoothed_density"][:2]], f"{100 * r['band_worst']:.2f}%",
                 f"{r['central_density_ratio']:.3g}", f"{100 * r['energy_drift']:.3f}%", wall_cell(r)]
        lines.append("| " + " | ".join(cells) + " |")
    return (f"Pressureless collapse (Sec. 5b) to 0.936 t_ff on {device}: median |error| against the exact free "
            "fall (density: against the exact profile smoothed with each particle's h), by quarter of the mass, and the "
            "worst radial bin's median density error across 0.11-0.87 of the scale radius a.\n\n"
            + "\n".join(lines) + "\n")


def figure(folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = json.loads((folder / "convergence.json").read_text())
    rows = data["rows"]
    n = [r["N"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key, label, quarter in (("radius", "radius, 25-50% of mass", 1), ("velocity", "velocity, 25-50%", 1),
                                ("smoothed_density", "density (vs smoothed exact), 0-25%", 0),
                                ("smoothed_density", "density (vs smoothed exact), 25-50%", 1)):
        ax.loglog(n, [r["errors"][key][quarter] for r in rows], "o-", label=label)
    ax.set_xlabel("N")
    ax.set_ylabel("median |relative error|")
    ax.set_title(f"Pressureless collapse vs exact free fall, {data['device']}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = folder / "convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--scene", default="pressureless_collapse_paper",
                    choices=("pressureless_collapse_paper", "pressureless_collapse", "isothermal_collapse",
                             "isothermal_collapse_paper"))
    ap.add_argument("--sizes", default="2000,20000")
    ap.add_argument("--direct-limit", type=int, default=20000)
    ap.add_argument("--out", default="runs/collapse_convergence")
    ap.add_argument("--figure", action="store_true", help="only draw the figure from OUT/convergence.json")
    sweeps.add_options(ap, "particle numbers")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.figure:
        print(figure(out))
        return 0
    from warpsph import runtime

    try:
        engine = sweeps.from_options(args, runtime.check_device(args.device))
    except (ValueError, sweeps.SweepError) as error:
        print(f"collapse_convergence: error: {error}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    import warp as wp

    name = ", ".join(dict.fromkeys(wp.get_device(d).name if d != "cpu" else "CPU" for d in engine.devices))
    sizes = [int(s) for s in args.sizes.split(",")]
    on_workers = not engine.in_process(len(sizes))
    tasks = [sweeps.Task(f"the run of N = {n:,}", run_one, (args.scene, n),
                         {"out": out, "direct_limit": args.direct_limit}, log=out / f"n{n}.log" if on_workers else None)
             for n in sizes]
    rows, failures = [], []
    try:
        with engine.run(tasks) as finished:
            for outcome in sweeps.succeeded(finished, "collapse_convergence", failures):
                row = outcome.value
                if outcome.at_once > 1:  # up to this many shared the machine: their wall times are loose
                    row["at_once"] = outcome.at_once
                rows = sorted([*rows, row], key=lambda r: sizes.index(r["N"]))
                print(f"N = {row['N']:,}: {row['steps']} steps, {row['wall_s']:.1f} s", flush=True)
                (out / "convergence.json").write_text(json.dumps({"device": name, "rows": rows}, indent=1))
    except sweeps.SweepError as error:
        print(f"collapse_convergence: error: {error}", file=sys.stderr)
        return 2
    text = (table if "pressureless" in args.scene else isothermal_table)(rows, name)
    (out / "convergence.md").write_text(text)
    print(text)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
