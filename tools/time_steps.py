"""A scene run with global and with individual time steps, side by side: wall time, force work, energy.

    python tools/time_steps.py scenes/evrard_collapse.toml --device cpu --out /tmp/ts
    python tools/time_steps.py scenes/evrard_collapse.toml --set initial.n_particles=10000 --device cuda:0 --out DIR

Each mode runs the scene to its end (`[run] time_steps` = 'global', then 'individual'; --set
changes any key of the scene first, as `section.key=value` with a TOML value) into DIR/<mode>, and
the table gives its wall time (after an untimed two-step run that compiles the kernels), the steps
(blocks for individual steps), the particle steps (force
evaluations of a gas particle: N a step for global steps) and the largest |E - E0|/|E0| at the
output times (where both modes are synchronised; the log's own rows differ in number). Timings
taken on a shared machine are loose: run both modes in one sitting (tools/BENCH_NOTES.md).
"""

import argparse
import csv
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from warpsph.config import ConfigError, parse_setting, parse_toml, resolve  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402

MODES = ("global", "individual")


def scene_data(path: Path, changes: list[str]) -> dict:
    """The scene file's TOML with each `section.key=value` change applied (value parsed as TOML)."""
    data = parse_toml(path.read_text())
    for section, key, value in map(parse_setting, changes):
        data.setdefault(section, {})[key] = value
    return data


def energy_error_at_outputs(folder: Path, times: list[float]) -> float:
    """The largest |E - E0|/|E0| of the log's rows at the given times."""
    rows = list(csv.DictReader(open(folder / "diagnostics.csv")))
    e0 = float(rows[0]["energy"])
    wanted = set(times)
    return max(abs(float(r["energy"]) - e0) / abs(e0) for r in rows if float(r["time"]) in wanted)


def run_mode(data: dict, mode: str, device: str, out: Path) -> dict:
    """The scene run with `mode`'s time steps into out/<mode>, timed after an untimed two-step run
    (into out/warmup) has compiled its kernels."""
    run = {**data.get("run", {}), "time_steps": mode}
    Simulation(resolve({**data, "run": {**run, "max_steps": 2}}), device=device, out=out / "warmup",
               overwrite=True).run(figure=False)
    config = resolve({**data, "run": run})
    sim = Simulation(config, device=device, out=out / mode, overwrite=True)
    start = time.perf_counter()
    sim.run(figure=False)
    wall = time.perf_counter() - start
    blocks = sim.step.blocks
    particle_steps = blocks.particle_steps if blocks is not None else sim.step_count * sim.particles.gas_count
    outputs = [sim.output_time(k) * sim.units.factor("time") for k in range(sim.next_output)]
    return {"mode": mode, "N": sim.particles.gas_count, "wall_s": wall, "steps": sim.step_count,
            "particle_steps": particle_steps, "energy": energy_error_at_outputs(out / mode, outputs)}


def table(rows: list[dict], device: str) -> str:
    base = rows[0]
    lines = [f"device {device}; N = {base['N']}", "",
             "| time steps | wall (s) | steps | particle steps | of global's | particle steps/s | max dE/E at outputs |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['wall_s']:.1f} | {r['steps']} | {r['particle_steps']:.4g} | "
                     f"{r['particle_steps'] / base['particle_steps']:.3f} | {r['particle_steps'] / r['wall_s']:.3g} | "
                     f"{r['energy']:.2e} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", type=Path)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", type=Path, required=True, help="run folders go to OUT/global and OUT/individual")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--modes", default=",".join(MODES), help="which of global,individual to run, in order")
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    if not modes or any(m not in MODES for m in modes):
        print(f"time_steps: --modes {args.modes!r}: allowed: a comma-separated list of {', '.join(MODES)}",
              file=sys.stderr)
        return 2
    try:
        data = scene_data(args.scene, args.set)
        rows = [run_mode(data, mode, args.device, args.out) for mode in modes]
    except (ConfigError, OSError) as e:
        print(f"time_steps: {e}", file=sys.stderr)
        return 2
    report = table(rows, args.device)
    (args.out / "time_steps.md").write_text(report + "\n")
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
