"""Fig. 7 of Gingold & Monaghan (1982): tidal capture of an n = 1.5 polytrope, SPH against normal modes.

    python tools/tidal_sweep.py --n 80 --device cpu --out runs/tidal_sweep             # ~1 minute
    python tools/tidal_sweep.py --n 80,2000 --device cpu --out runs/tidal_sweep        # N = 2000: ~40 min on 2 cores
    python tools/tidal_sweep.py --n 20000 --device cuda:0 --out runs/tidal_sweep --jobs 7  # the GPU:
        # one at a time ~20 min on an H100 (relaxation 130 s, encounters 134-161 s each); on an H200
        # the relaxation took 94 s and five encounters at once 400 s; split it with --periastra
    python tools/tidal_sweep.py --n 20000 --device cuda:0 --devices cuda:0,cuda:1 --jobs 8  # 4 a card
    python tools/tidal_sweep.py --n 2000 --scheduler tcp://host:8786 --out /shared/tidal  # a Dask cluster
    python tools/tidal_sweep.py --n 80,2000,20000 --out runs/tidal_sweep --report-only # table + figure from results

For each N: the star of scenes/polytrope_relax.toml with N particles and h = h_scene (80/N)^(1/3)
(the paper's h ~ R/4 at N = 80, the same number of particles per smoothing volume at any N) is
relaxed once (RUN/N<N>/relax), then sent past the point mass of scenes/tidal_capture.toml for each
periastron delta0 (RUN/N<N>/delta<delta0>), from a separation of 40 to twice the time to
periastron on the parabola (Barker's equation), with --snapshots snapshots per encounter. The
encounters take the relaxation's [sph], [smoothing_length], [gravity] and [eos] sections, so the
force law is the one the star was relaxed with. Each encounter is measured by
warpsph.analysis.tidal_capture.measure_encounter (the orbit of the star's bound core after
periastron) against reference.tidal_capture.capture_orbit.

Writes RUN/N<N>/results.json (per N), RUN/tidal_capture.md (the table, SPH a, e, 1/a against
theory, with run times) and RUN/tidal_capture.png (Fig. 7: e and 1/a against delta0, SPH crosses
on the normal-mode curves) from every RUN/N*/results.json present, so runs on different machines
combine. A finished run folder with the same configuration is reused, and an unfinished one is
continued from its last snapshot (bit for bit), so an interrupted sweep picks up where it stopped.
After the relaxation (on --device), --jobs J runs up to J encounters at once, on a Dask
LocalCluster of J worker processes of one thread (Warp's CPU device runs a launch on one thread, so
J free cores run J encounters side by side), --scheduler ADDRESS on the workers of a running Dask
cluster (a shared file system: they write RUN), encounter k on device k mod the --devices list
(warpsph/sweeps.py). There an encounter's output goes to RUN/N<N>/delta<delta0>.log and its row
also to RUN/N<N>/delta<delta0>.row.json; the rows are those of the same encounters run one after
another, wall times aside. A failed encounter is one line; the others' rows are kept (exit status
1). A run stopped on a worker keeps its snapshots but not the seconds of that session.
Rows of RUN/N<N>/results.json for periastra not asked for are kept when their configuration is
this sweep's, so a sweep can be split over calls or machines (`--periastra 6,7,8`, then
`--periastra 10,12`); docs/tidal/N<N>_results.json hold the rows so far: copy one to
RUN/N<N>/results.json to go on from it on a fresh machine.

--set SECTION.KEY=VALUE changes both scenes (e.g. --set smoothing_length.grad_h_terms=true,
--set run.precision=float32); --relax-time overrides the relaxation's end time.
"""

import argparse
import hashlib
import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from warpsph import sweeps  # noqa: E402
from warpsph.config import ConfigError, load_scene, resolve  # noqa: E402

PERIASTRA = (4, 5, 6, 7, 8, 10, 12)
SHARED_SECTIONS = ("units", "sph", "smoothing_length", "gravity", "eos")
SPEED_ONLY = ("device", "cells_per_radius", "sort_interval")


def parse_value(text: str, old):
    if isinstance(old, bool):
        if text not in ("true", "false"):
            raise ConfigError(f"--set: {text!r} is not true or false")
        return text == "true"
    return type(old)(text)


def apply_sets(config: dict, sets: list[str]) -> dict:
    for item in sets:
        key, _, value = item.partition("=")
        section, _, name = key.partition(".")
        if section not in config or name not in config[section]:
            raise ConfigError(f"--set {item}: no key {key}")
        config[section][name] = parse_value(value, config[section][name])
    return resolve(config)


def same_run(folder: Path, config: dict) -> bool:
    """Does the folder hold a run of this configuration (device aside)?"""
    if not (folder / "config.toml").exists():
        return False
    held = load_scene(folder / "config.toml")
    strip = lambda c: {**c, "run": {k: v for k, v in c["run"].items() if k != "device"}}  # noqa: E731
    return strip(held) == strip(config)


def fingerprint(config: dict) -> str:
    """A digest of a configuration, so that results from other machines can be matched: the
    device, the speed-only settings (they change sums only in their order) and the star snapshot's
    path (the relaxation's own digest stands for the star) aside."""
    run = {k: v for k, v in config["run"].items() if k not in SPEED_ONLY}
    initial = {k: v for k, v in config["initial"].items() if k != "star_snapshot"}
    text = json.dumps({**config, "run": run, "initial": initial}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_or_reuse(config: dict, folder: Path, device: str, figures: bool) -> tuple[float, str]:
    """Run a configuration into folder, reusing or continuing a run already there.

    Returns (wall seconds spent on the run, all sessions together; what was done). The seconds
    are kept in folder/wall_seconds, so a reused or continued run reports its whole cost."""
    from warpsph.io import load_snapshot
    from warpsph.run_folder import RunFolder
    from warpsph.simulation import Simulation

    clock = folder / "wall_seconds"
    start = time.time()
    if same_run(folder, config):
        spent = float(clock.read_text()) if clock.exists() else 0.0
        snaps = RunFolder(folder).snapshot_paths()
        if snaps and math.isclose(load_snapshot(snaps[-1]).time, config["run"]["end_time"], rel_tol=1e-12):
            return spent, "reused"
        if snaps:
            sim = Simulation.from_snapshot(snaps[-1], device=device, out=folder)
            try:
                sim.run(figure=figures)
            finally:
                clock.write_text(repr(spent + time.time() - start))
            return spent + time.time() - start, f"continued from {snaps[-1].name}"
    if folder.exists():
        import shutil

        shutil.rmtree(folder)
    sim = Simulation(config, device=device, out=folder)
    try:
        sim.run(figure=figures)
    finally:
        clock.write_text(repr(time.time() - start))
    return time.time() - start, "ran"


def relax_config(n: int, args) -> dict:
    config = load_scene(ROOT / "scenes" / "polytrope_relax.toml")
    n_scene, h_scene = config["initial"]["n_particles"], config["smoothing_length"]["h"]
    config["initial"]["n_particles"] = n
    config["smoothing_length"]["h"] = h_scene * (n_scene / n) ** (1.0 / 3.0)
    if args.relax_time:
        config["run"]["end_time"] = args.relax_time
        config["run"]["output_interval"] = args.relax_time / 10
    config["scene"]["name"] = f"polytrope_relax_N{n}"
    return apply_sets(config, args.set)


def encounter_config(relax: dict, star: Path, delta0: float, args) -> dict:
    from warpsph.scenes.tidal_encounter import time_to_periastron

    config = load_scene(ROOT / "scenes" / "tidal_capture.toml")
    for section in SHARED_SECTIONS:
        config[section] = dict(relax[section])
    initial = config["initial"]
    initial.update(star_snapshot=str(star), periastron=float(delta0), initial_separation=args.initial_separation)
    total = relax["initial"]["mass"] + initial["point_mass"]
    end = 2.0 * time_to_periastron(delta0, args.initial_separation, total)
    config["run"].update(end_time=end, output_interval=end / args.snapshots)
    config["scene"]["name"] = f"tidal_capture_N{relax['initial']['n_particles']}_d{delta0:g}"
    config = apply_sets(config, [s for s in args.set if not s.startswith("run.damping")])
    config["run"]["damping"] = 0.0
    return config


def kept_encounters(path: Path, relax: dict, star: Path, args) -> list[dict]:
    """Rows of an earlier results.json (this machine's or another's) for periastra not asked for
    now, where the relaxation and the encounter's configuration are the ones this sweep would use."""
    if not path.exists():
        return []
    earlier = json.loads(path.read_text())
    if earlier.get("relax_config") != fingerprint(relax):
        return []
    return [r for r in earlier["encounters"] if r["delta0"] not in args.periastra
            and r.get("config") == fingerprint(encounter_config(relax, star, r["delta0"], args))]


def encounter_row(base: Path, relax: dict, star: Path, delta0: float, args, device: str) -> tuple[dict, str]:
    """Run (or reuse, or continue) the encounter of periastron delta0 into base/delta<delta0> on
    device and measure it: (the results.json row, what was done)."""
    from warpsph.analysis.tidal_capture import measure_encounter
    from warpsph.runtime import device_name

    config = encounter_config(relax, star, delta0, args)
    folder = base / f"delta{delta0:g}"
    wall, what = run_or_reuse(config, folder, device, args.figures)
    m = measure_encounter(folder, config)
    row = {"delta0": delta0, "device": device, "card": device_name(device),
           "config": fingerprint(config), "wall_s": wall,
           **{f"sph_{k}": v for k, v in m["mean"].items()},
           **{f"spread_{k}": v for k, v in m["spread"].items()},
           **{f"theory_{k}": v for k, v in m["theory"].items()},
           "energy_drift": m["energy_drift"], "binding": m["binding"], "angular_drift": m["angular_drift"],
           "closest": m["closest"]}
    return row, what


def sweep(n: int, args, engine) -> int:
    """Relax the star of N = n, then run its encounters on the engine (a warpsph.sweeps.Sweep):
    RUN/N<N>/results.json rewritten as each finishes; on a Dask worker an encounter's output goes
    to RUN/N<N>/delta<delta0>.log and its row is also written to RUN/N<N>/delta<delta0>.row.json.
    A failed encounter is one line on stderr and no row. Returns the number that failed."""
    from warpsph.analysis.tidal_capture import measure_relaxed
    from warpsph.run_folder import RunFolder

    base = Path(args.out) / f"N{n}"
    relax = relax_config(n, args)
    wall, what = run_or_reuse(relax, base / "relax", args.device, args.figures)
    star = RunFolder(base / "relax").snapshot_paths()[-1].resolve()
    relaxed = measure_relaxed(base / "relax", relax)
    print(f"N = {n}: relaxation {what} in {wall:.1f} s; kinetic energy left "
          f"{relaxed['kinetic'] / relaxed['binding']:.2e} of the binding energy", flush=True)
    results = {"n": n, "device": args.device, "relax_wall_s": wall, "relax_config": fingerprint(relax),
               "relaxed": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in relaxed.items()},
               "h": relax["smoothing_length"]["h"], "rule": relax["smoothing_length"]["rule"],
               "grad_h_terms": relax["smoothing_length"]["grad_h_terms"],
               "encounters": kept_encounters(base / "results.json", relax, star, args)}
    on_workers, failures = not engine.in_process(len(args.periastra)), []
    tasks = [sweeps.Task(f"the encounter delta0 = {delta0:g} of N = {n}", encounter_row,
                         (base, relax, star, delta0, args), log=base / f"delta{delta0:g}.log" if on_workers else None)
             for delta0 in args.periastra]
    for delta0 in args.periastra if on_workers else ():
        (base / f"delta{delta0:g}.row.json").unlink(missing_ok=True)
    with engine.run(tasks) as finished:
        for outcome in sweeps.succeeded(finished, "tidal_sweep", failures):
            row, what = outcome.value
            delta0 = row["delta0"]
            if on_workers:
                (base / f"delta{delta0:g}.row.json").write_text(json.dumps([row, what]))
            row["at_once"] = outcome.at_once  # up to this many shared the machine
            results["encounters"] = sorted([r for r in results["encounters"] if r["delta0"] != delta0] + [row],
                                           key=lambda r: r["delta0"])
            print(f"  delta0 = {delta0:g}: {what} in {row['wall_s']:.1f} s; 1/a = {row['sph_inverse_a']:.4g} "
                  f"(theory {row['theory_inverse_a']:.4g}), e = {row['sph_e']:.4f} (theory {row['theory_e']:.4f})",
                  flush=True)
            (base / "results.json").write_text(json.dumps(results, indent=1))
    (base / "results.json").write_text(json.dumps(results, indent=1))
    return len(failures)


def wall_cell(row: dict) -> str:
    """An encounter's wall time, and how many encounters shared the machine where more than one."""
    at_once = row.get("at_once", 1)
    return f"{row['wall_s']:.0f}" + (f" (up to {at_once} at once)" if at_once > 1 else "")


def table(results: list[dict]) -> str:
    lines = ["# Tidal capture of an n = 1.5 polytrope by an equal point mass (Gingold & Monaghan 1982, Fig. 7)", "",
             "Units G = M_star = M_point = 1, R = 3.7. Theory: normal modes l = 2, 3 (f + 6 p modes, "
             "Press & Teukolsky 1977), warpsph.reference.tidal_capture. SPH: orbit of the star's bound core about "
             "the point mass after periastron (warpsph.analysis.tidal_capture). Energy drift: largest change of "
             "the total energy over the run, over the star's binding energy.", ""]
    for res in results:
        rel = res["relaxed"]
        devices = ", ".join(sorted({r.get("card", r.get("device", res["device"])) for r in res["encounters"]}
                                   or {res["device"]}))
        lines += [f"## N = {res['n']} ({devices}; h = {res['h']:.4g}, rule {res['rule']}, grad-h terms "
                  f"{'on' if res['grad_h_terms'] else 'off'}; relaxation {res['relax_wall_s']:.0f} s)", "",
                  "Relaxed star: mass radii 10/50/90% = "
                  + "/".join(f"{x:.2f}" for x in rel["mass_radii"]) + " (Lane-Emden "
                  + "/".join(f"{x:.2f}" for x in rel["mass_radii_le"]) + f"), central density "
                  f"{rel['central_density']:.4g} (Lane-Emden {rel['central_density_le']:.4g}, smoothed with h "
                  f"{rel['central_density_le_smoothed']:.4g}), W = {rel['W']:.4f} ({rel['W_le']:.4f}), "
                  f"kinetic energy left {rel['kinetic'] / rel['binding']:.1e} of the binding energy.", "",
                  "| delta0 | 1/a SPH | 1/a theory | SPH/theory | a SPH | a theory | e SPH | e theory | stripped | "
                  "energy drift | wall s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in res["encounters"]:
            lines.append(f"| {r['delta0']:g} | {r['sph_inverse_a']:.4g} | {r['theory_inverse_a']:.4g} | "
                         f"{r['sph_inverse_a'] / r['theory_inverse_a']:.2f} | "
                         f"{r['sph_a']:.4g} | {r['theory_a']:.4g} | {r['sph_e']:.4f} | {r['theory_e']:.4f} | "
                         f"{100 * r['sph_stripped']:.0f}% | {r['energy_drift'] / r['binding']:.1e} | "
                         f"{wall_cell(r)} |")
        missing = [d for d in PERIASTRA if d not in {r["delta0"] for r in res["encounters"]}]
        if missing:
            lines += ["", "Not run at this N: delta0 = " + ", ".join(f"{d:g}" for d in missing) + "."]
        lines.append("")
    return "\n".join(lines)


def figure(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpsph.reference.tidal_capture import capture_table

    delta = np.linspace(4.0, 12.0, 81)
    th = capture_table(delta)
    fig, (ax, bx, cx) = plt.subplots(3, 1, figsize=(5.5, 9.5), sharex=True,
                                     gridspec_kw={"height_ratios": [1, 1, 0.8]})
    for axis, key in ((ax, "e"), (bx, "inverse_a"), (cx, "inverse_a")):
        axis.plot(delta, th[key], "k-", lw=1, label="normal modes")
    markers = ["x", "+", "1", "^", "s"]
    for k, res in enumerate(results):
        d = [r["delta0"] for r in res["encounters"]]
        style = dict(ls="none", marker=markers[k % len(markers)], ms=8, color=f"C{k}", label=f"SPH, N = {res['n']}")
        ax.plot(d, [r["sph_e"] for r in res["encounters"]], **style)
        for axis in (bx, cx):
            axis.plot(d, [r["sph_inverse_a"] for r in res["encounters"]], **style)
    ax.set_ylabel("e")
    bx.set_ylabel("1/a")
    cx.set_ylabel("1/a (log scale)")
    cx.set_yscale("log")
    cx.set_xlabel("periastron separation delta0 (R = 3.7)")
    ax.legend(fontsize=8)
    ax.set_title("Tidal capture (Gingold & Monaghan 1982, Fig. 7)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", default="80", help="particle numbers, comma separated (default 80)")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    parser.add_argument("--out", default="runs/tidal_sweep", help="folder for the runs, table and figure")
    parser.add_argument("--periastra", default=",".join(map(str, PERIASTRA)), help="delta0 values")
    parser.add_argument("--initial-separation", type=float, default=40.0)
    parser.add_argument("--snapshots", type=int, default=40, help="snapshots per encounter")
    parser.add_argument("--relax-time", type=float, default=0.0, help="relaxation end time (default: the scene's)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--figures", action="store_true", help="draw each run's own figure too")
    parser.add_argument("--report-only", action="store_true", help="only collect RUN/N*/results.json")
    sweeps.add_options(parser, "encounters")
    args = parser.parse_args(argv)
    args.periastra = [float(x) if "." in x else int(x) for x in args.periastra.split(",")]
    try:
        engine = sweeps.from_options(args, args.device)
    except sweeps.SweepError as e:
        print(f"tidal_sweep: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # `timeout` stops the sweep with SIGTERM: exit through the finally clauses, so that a run in
    # this process keeps its time and a local Dask cluster is closed; the next sweep continues
    # each run from its last snapshot.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    failed = 0
    try:
        if not args.report_only:
            from warpsph.runtime import init_warp

            init_warp()
            failed = sum(sweep(int(x), args, engine) for x in args.n.split(","))
    except (ConfigError, sweeps.SweepError) as e:
        print(f"tidal_sweep: error: {e}", file=sys.stderr)
        return 2
    results = [json.loads(p.read_text()) for p in sorted(out.glob("N*/results.json"),
                                                          key=lambda p: int(p.parent.name[1:]))]
    (out / "tidal_capture.md").write_text(table(results))
    try:
        figure(results, out / "tidal_capture.png")
        print(f"tidal_sweep: {out / 'tidal_capture.md'} and {out / 'tidal_capture.png'}")
    except ImportError as e:  # a GPU machine without matplotlib: draw later with --report-only
        print(f"tidal_sweep: {out / 'tidal_capture.md'}; no figure ({e}): run --report-only where matplotlib is")
    print(table(results))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
