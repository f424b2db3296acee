"""The pressureless collapse of Sec. 5b at growing N: SPH against the exact free fall (issue 6).

    python tools/collapse_convergence.py --device cuda:0 --sizes 2000,20000,200000,2000000 --out DIR
    python tools/collapse_convergence.py --device cpu --sizes 2000,20000 --out DIR

Each N runs scenes/pressureless_collapse.toml with n_particles = N and the initial h scaled as
N^(-1/3) from the paper's 7e13 m at N = 2000; gravity by the direct sum up to --direct-limit
particles, by the Barnes-Hut tree (theta = 0.5) beyond; the gas re-sorted into neighbour-grid order
every 10 steps. It writes DIR/convergence.md (the table: median errors of radius, radial velocity
and density against the exact solution smoothed with the run's h, by quarter of the mass; energy
drift; wall time per unit of simulated time) and DIR/convergence.json for the figure, which
`--figure DIR` draws (matplotlib) from the JSON, on any machine.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from warpsph.analysis.spherical_collapse import MASS_QUARTERS, measure_pressureless  # noqa: E402
from warpsph.config import load_scene  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "pressureless_collapse.toml"


def run_one(n: int, device: str, out: Path, direct_limit: int) -> dict:
    config = load_scene(SCENE)
    config["initial"]["n_particles"] = n
    config["smoothing_length"]["h"] = 7.0e13 * (2000.0 / n) ** (1.0 / 3.0)
    config["gravity"]["method"] = "direct" if n <= direct_limit else "tree"
    config["run"]["sort_interval"] = 10
    config["run"]["output_interval"] = config["run"]["end_time"]
    folder = out / f"n{n}"
    sim = Simulation(config, device=device, out=folder, overwrite=True)  # a re-measurement replaces its run
    start = time.perf_counter()
    sim.run(figure=False)
    wall = time.perf_counter() - start
    m = measure_pressureless(folder, config)
    return {"N": n, "gravity": config["gravity"]["method"], "steps": sim.step_count, "wall_s": wall,
            "wall_per_tff": wall / m["t_over_tff"], "errors": m["errors"], "energy_drift": m["energy_drift"],
            "central_density_ratio": m["central_density_ratio"], "h": m["h"]}


def table(rows: list[dict], device: str) -> str:
    quarters = [f"{a:.0%}-{b:.0%}" for a, b in MASS_QUARTERS]
    header = ["N", "gravity", "steps", *[f"radius {q}" for q in quarters[:3]],
              *[f"velocity {q}" for q in quarters[1:3]], *[f"density {q}" for q in quarters[:2]],
              "central rho/rho0", "energy drift", "wall s / t_ff"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for r in rows:
        e = r["errors"]
        cells = [f"{r['N']:,}", r["gravity"], str(r["steps"]), *[f"{100 * v:.2f}%" for v in e["radius"][:3]],
                 *[f"{100 * v:.2f}%" for v in e["velocity"][1:3]],
                 *[f"{100 * v:.2f}%" for v in e["smoothed_density"][:2]],
                 f"{r['central_density_ratio']:.3g}", f"{100 * r['energy_drift']:.3f}%", f"{r['wall_per_tff']:.3g}"]
        lines.append("| " + " | ".join(cells) + " |")
    return (f"Pressureless collapse (Sec. 5b) to 0.936 t_ff on {device}: median |error| against the exact free "
            "fall (density: against the exact profile smoothed with the run's h), by quarter of the mass.\n\n"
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
    ap.add_argument("--sizes", default="2000,20000")
    ap.add_argument("--direct-limit", type=int, default=20000)
    ap.add_argument("--out", default="runs/collapse_convergence")
    ap.add_argument("--figure", action="store_true", help="only draw the figure from OUT/convergence.json")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.figure:
        print(figure(out))
        return 0
    out.mkdir(parents=True, exist_ok=True)
    from warpsph import runtime

    device = runtime.check_device(args.device)
    import warp as wp

    name = wp.get_device(device).name if device != "cpu" else "CPU"
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        rows.append(run_one(n, device, out, args.direct_limit))
        print(f"N = {n:,}: {rows[-1]['steps']} steps, {rows[-1]['wall_s']:.1f} s", flush=True)
        (out / "convergence.json").write_text(json.dumps({"device": name, "rows": rows}, indent=1))
    text = table(rows, name)
    (out / "convergence.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
