"""Evrard's collapse at two resolutions: the energies against time at N and at 8 N, side by side.

    python tools/evrard_resolution.py --device cuda:0 --sizes 10659,85272 --out DIR
    python tools/evrard_resolution.py --figure --out DIR     # only the table and figure, from DIR/resolution.json

Each N runs scenes/evrard_collapse.toml (adiabatic gas, adaptive h with its grad-h and zeta terms,
the switch and conductivity, global steps) with n_particles = N and gravity by the Barnes-Hut tree
at theta 0.5 (`--gravity direct`: the direct sum), to t = 3 (or `--end-time`), into DIR/n<N>. From each run's log
(diagnostics.csv, every step) it keeps the kinetic, thermal, gravitational and total energies at
301 times evenly spaced from 0 to the end (linear between steps) in DIR/resolution.json, and prints, for each
N, the steps, the wall time, max |E - E0| / |E0| and the kinetic peak and gravitational minimum
(warpsph/analysis/evrard_collapse.py), and for each pair of neighbouring sizes the largest
difference of K, U and W over the run in units of |W(0)| of the larger, and their difference at the
end: how far the curves at N are from those at the next N. DIR/resolution.png draws both sets of curves. The JSON and the table
(DIR/resolution.md) are written again as each N ends, so a run cut off keeps the sizes it finished,
and `--resume` runs only the sizes DIR/resolution.json lacks: a row is kept where it was made by
the same code (a hash of warpsph's sources and the scene file), device, gravity and end time, and
a size whose run was cut off goes on from the last of its CHECKPOINTS snapshots (DIR/n<N>, made
with the same), so that a size longer than one sitting is run over several. `--resume-across
code,device` lets such a size go on under other code or on another card too (where you judge the
change not to alter the run: a card's rounding, a speed-up that keeps every sum); its row then
keeps each sitting's code and card (`sitting_keys`), and the table names the cards.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's warpsph, installed or not

from warpsph.analysis.evrard_collapse import measure  # noqa: E402
from warpsph.config import ConfigError, load_scene  # noqa: E402
from warpsph.run_folder import read_log  # noqa: E402
from warpsph.sittings import code_version, key_matches, run_in_sittings, sitting_keys  # noqa: E402

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "evrard_collapse.toml"
CHECKPOINTS = 30  # snapshots over a run: where a run cut off goes on from (--resume)
CURVES = {"kinetic": "kinetic", "internal": "thermal", "gravitational": "gravitational", "energy": "total"}


def kept_rows(out: Path, sizes: list[int], key: dict, across: tuple = ()) -> dict[int, dict]:
    """The rows of out/resolution.json for these sizes made with `key` (code, device, gravity, end;
    the fields in `across` may differ)."""
    path = out / "resolution.json"
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
        rows = {r["N"]: r for r in data["rows"] if key_matches(r, key, across)}
    except (ValueError, KeyError, TypeError):
        raise ValueError(f"{path} is not a resolution.json this tool wrote; move it or leave out --resume") from None
    return {n: rows[n] for n in sizes if n in rows}


def run_one(n: int, device: str, gravity: str, end_time: float, out: Path, key: dict, resume: bool,
            across: tuple = ()) -> dict:
    """One run of the scene at N = n to `end_time`: its measures and its energies at 301 times from
    0 to the end. With `resume`, a run of the same `key` in out/n<N> cut off before its end goes on
    from its last snapshot (of CHECKPOINTS) instead of starting again; wall_s is then None (the
    time of the sitting cut off is not known) and `sittings` counts the sittings; `across`: the key
    fields in which a run cut off may differ and still go on (sittings.run_in_sittings)."""
    config = load_scene(SCENE)
    config["initial"]["n_particles"] = n
    config["gravity"]["method"] = gravity
    config["run"]["end_time"] = end_time
    config["run"]["output_interval"] = end_time / CHECKPOINTS
    folder = out / f"n{n}"
    start = time.perf_counter()
    sittings = run_in_sittings(config, folder, device, key, resume, across)
    wall = time.perf_counter() - start if sittings == 1 else None
    log = read_log(folder)
    times = np.linspace(0.0, end_time, 301)
    curves = {name: np.interp(times, log["time"], log[name]).tolist() for name in CURVES}
    return {"N": n, "gravity": gravity, "wall_s": wall, "sittings": sittings, "sitting_keys": sitting_keys(folder),
            **measure(folder),
            "times": times.tolist(), "curves": curves}


def differences(rows: list[dict]) -> list[dict]:
    """For each pair of neighbouring sizes: max over t of |X_N(t) - X_next(t)| / |W_next(0)|, X = K, U, W,
    and under "end" the same at the run's end, X_N(end) - X_next(end) (signed)."""
    pairs = []
    names = ("kinetic", "internal", "gravitational")
    for low, high in zip(rows, rows[1:]):
        scale = abs(high["curves"]["gravitational"][0])
        gaps = {name: np.subtract(low["curves"][name], high["curves"][name]) / scale for name in names}
        pairs.append({"N": [low["N"], high["N"]], **{name: float(np.max(np.abs(gaps[name]))) for name in names},
                      "end": {name: float(gaps[name][-1]) for name in names}})
    return pairs


def wall_text(row: dict) -> str:
    """A row's wall time, or its sittings where a run went on from a snapshot."""
    if row["wall_s"] is None:
        keys = row.get("sitting_keys") or []
        cards = [k["device"] for k in keys]
        mixed = len(set(cards)) > 1 or len({k["code"] for k in keys}) > 1
        where = f", {', '.join(f'{cards.count(c)} on {c}' for c in dict.fromkeys(cards))}" if mixed else ""
        return f"{row['sittings']} sittings{where} (wall time not known)"
    return f"{row['wall_s']:.1f} s"


def table(data: dict) -> str:
    lines = [f"Evrard collapse to t = {data['rows'][0]['end_time']:.3g} on {data['device']}, gravity {data['rows'][0]['gravity']}", "",
             "| N | steps | wall | max dE/E | K peak (t) | W min (t) |", "|---:|---:|---:|---:|---:|---:|"]
    for r in data["rows"]:
        lines.append(f"| {r['N']:,} | {r['steps']} | {wall_text(r)} | {r['energy_error_max']:.2e} | "
                     f"{r['kinetic_peak']:.4f} ({r['t_kinetic_peak']:.2f}) | "
                     f"{r['gravitational_min']:.4f} ({r['t_bounce']:.2f}) |")
    lines += ["", "difference of the smaller N from the larger, in units of |W(0)| of the larger N: the largest over "
              "the run, and at the end", "",
              "| N against | kinetic | thermal | gravitational | at the end: kinetic | thermal | gravitational |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for p in differences(data["rows"]):
        lines.append(f"| {p['N'][0]:,} vs {p['N'][1]:,} | {p['kinetic']:.2e} | {p['internal']:.2e} | "
                     f"{p['gravitational']:.2e} | {p['end']['kinetic']:+.2e} | {p['end']['internal']:+.2e} | "
                     f"{p['end']['gravitational']:+.2e} |")
    return "\n".join(lines) + "\n"


def written_table(out: Path) -> str:
    """The table of out/resolution.json, as the run printed it."""
    path = out / "resolution.json"
    try:
        return table(json.loads(path.read_text()))
    except (ValueError, KeyError, TypeError, IndexError):
        raise ValueError(f"{path} is not a resolution.json this tool wrote") from None


def figure(folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = json.loads((folder / "resolution.json").read_text())
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    styles = [":", "--", "-"][-len(data["rows"]):]
    for row, style in zip(data["rows"], styles):
        for (name, label), colour in zip(CURVES.items(), ("C0", "C1", "C2", "C3")):
            ax.plot(row["times"], row["curves"][name], style, color=colour, label=f"{label}, N = {row['N']:,}")
    ax.set_xlabel("t [sqrt(R^3/(G M))]")
    ax.set_ylabel("energy [G M^2/R]")
    ax.set_title(f"Evrard collapse at two resolutions, {data['device']}", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = folder / "resolution.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--sizes", default="10659,85272", help="particle numbers, comma separated (default 10659,85272)")
    ap.add_argument("--gravity", default="tree", choices=("tree", "direct"))
    ap.add_argument("--end-time", type=float, default=None, help="end of the runs (default the scene's, t = 3)")
    ap.add_argument("--out", default="runs/evrard_resolution")
    ap.add_argument("--figure", action="store_true", help="only print the table and draw the figure from OUT/resolution.json")
    ap.add_argument("--resume", action="store_true",
                    help="keep OUT/resolution.json's rows of the same code, device, gravity and end time; run the rest")
    ap.add_argument("--resume-across", default="", metavar="FIELDS",
                    help="with --resume: a size cut off goes on though these differ (code, device, or code,device)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    try:
        if args.figure:
            print(written_table(out))
            print(figure(out))
            return 0
        try:
            sizes = sorted(int(s) for s in args.sizes.split(","))
        except ValueError:
            raise ValueError(f"--sizes {args.sizes}: allowed: particle numbers, comma separated "
                             f"(e.g. 10659,85272)") from None
        if len(sizes) < 2 or sizes[0] < 2:
            raise ValueError(f"--sizes {args.sizes}: allowed: two or more particle numbers, each 2 or more")
        if args.end_time is not None and not args.end_time > 0:
            raise ValueError(f"--end-time must be positive, got {args.end_time}")
        across = tuple(f for f in args.resume_across.split(",") if f)
        if any(f not in ("code", "device") for f in across) or (across and not args.resume):
            raise ValueError(f"--resume-across {args.resume_across}: allowed: code, device or code,device, "
                             f"with --resume")
        from warpsph import runtime

        device = runtime.check_device(args.device)
        end_time = args.end_time if args.end_time is not None else load_scene(SCENE)["run"]["end_time"]
        key = {"code": code_version(SCENE), "device": runtime.device_name(device), "gravity": args.gravity,
               "end_time": end_time}
        kept = kept_rows(out, sizes, key, across) if args.resume else {}
    except (ValueError, OSError, ConfigError) as error:
        print(f"evrard_resolution: error: {error}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in sizes:  # the files are written again after each N: a run cut off keeps the sizes it finished
        rows.append(kept[n] if n in kept else {**run_one(n, device, args.gravity, end_time, out, key, args.resume, across),
                                               **key})
        print(f"N = {n:,}: {rows[-1]['steps']} steps, {wall_text(rows[-1])}"
              + (f" (kept from {out / 'resolution.json'})" if n in kept else ""), flush=True)
        data = {"device": key["device"], "rows": rows, "differences": differences(rows)}
        (out / "resolution.json").write_text(json.dumps(data, indent=1))
        text = table(data)
        (out / "resolution.md").write_text(text)
    print(text)
    print(figure(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
