"""Benchmark of a whole scene's step, pass by pass: particle-steps/s and where each step's time goes.

    python tools/bench_scene.py --device cpu --scene scenes/evrard_collapse.toml --sizes 10659,39293 \
        --set smoothing_length.eta=0.8005 --gravity tree,direct --steps 3
    python tools/bench_scene.py --device cuda:0 --sizes 10659 --gravity tree --over-run 250

The scene file is resolved as `warpsph run` resolves it, with `--sizes` as its [initial] n_particles,
`--gravity` as its [gravity] method (tree: Barnes-Hut at the scene's opening_angle, or
`--set gravity.opening_angle=...`) and each `--set section.key=value` (a TOML value) on top. The
run starts as `Simulation.run` starts it (the builder's particles, the first forces), takes `--warmup`
steps untimed (they compile the kernels), then `--steps` steps timed, each `Step.take` (leapfrog,
re-sort where due, h solve, grid, density, EOS, forces, gravity; no diagnostics, no output).

Each pass is timed where the step calls it, between two device synchronisations (Warp's CPU
launches are synchronous anyway), exclusive of the passes it calls itself (the h solve builds a
grid: that time counts as 'grid build'):

    leapfrog    dt (A12), kick, drift, clock read back        h solve     the h rule (under
    re-sort     the gas into grid order (sort_interval)                   'adaptive' the density too)
    grid build  the neighbour grid(s), the median h            density     the density pass
    reach       the search reach (warpsph/reach.py)
    EOS         pressure and sound speed                       div/curl v  the viscosity switch's pass
    force       pressure force (or the adiabatic gas's force, du/dt, viscosity, conductivity)
    tree build  Morton sort, radix tree, moments, groups       tree walk   interaction lists and sums
    direct sum  the tiled O(N^2) gravity                       other       the rest of Step.take

neighbours: the mean number of others within q_max h_i of each particle i (its own h) after the
timed steps; candidates: the mean points a particle's query visits per sum (neighbors.query_candidates,
each a distance test), in the gather sums (radius q_max h_i: the h solve, div/curl v) and in the
sums over pairs (radius q_max H_i, the search reach of warpsph/reach.py, or q_max h_max for the
rules of one h: the force); h iterations: the mean Newton iterations a particle took in the timed steps' h solves
(rule 'adaptive'); tree interactions: the nodes and particles a particle's tree walk met in the last step
(GravityTree.interactions_per_particle: its group's list on a GPU). particle-steps/s = N x steps / (their time). `--over-run EVERY` times a whole run instead: from
the start (one step untimed) to the scene's end time, or `--limit-s` seconds of stepping (the
`--out` file written again after every block), a row per
block of EVERY steps with the time it ended at, for a cost that changes as the run goes on (the
pair sums' candidates, tools/BENCH_NOTES.md). `--restart SNAPSHOT` starts
from a run's snapshot (its state and configuration, nothing written) instead of the scene's
builder: a late state's step timed without running up to it. `--clock process` times by this
process's CPU seconds instead of the wall clock (Warp's CPU launches run on the calling thread):
steadier where other programs share the cores.
"""

import argparse
import math
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's warpsph, installed or not
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench.py's report helpers

import warp as wp  # noqa: E402
from bench import chosen_device, markdown_table, parse_counts, print_report  # noqa: E402

import warpsph.step as step_module  # noqa: E402
from warpsph import runtime  # noqa: E402
from warpsph.config import ConfigError, load_scene, parse_toml, resolve  # noqa: E402
from warpsph.config import parse_setting as config_setting  # noqa: E402
from warpsph.gather import neighbour_sum  # noqa: E402
from warpsph.io import load_snapshot  # noqa: E402
from warpsph.neighbors import query_candidates  # noqa: E402
from warpsph.reach import no_reach, own_radius, query_radius, search_radius  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402

CLOCKS = {"wall": time.perf_counter, "process": time.process_time}
PASSES = ["leapfrog", "re-sort", "h solve", "grid build", "reach", "density", "EOS", "div/curl v", "force",
          "tree build", "tree walk", "direct sum", "other"]


class PassClock:
    """Exclusive time per pass name: a wrapped call's time less that of the wrapped calls inside it,
    by `now` (wall or process CPU seconds)."""

    def __init__(self, device: str, now):
        self.device = device
        self.now = now
        self.seconds = defaultdict(float)
        self._inner = []  # per open call: time spent in wrapped calls inside it

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            wp.synchronize_device(self.device)
            start = self.now()
            self._inner.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                wp.synchronize_device(self.device)
                elapsed = self.now() - start
                self.seconds[name] += elapsed - self._inner.pop()
                if self._inner:
                    self._inner[-1] += elapsed

        return timed


def instrument(step, clock: PassClock) -> None:
    """Put the clock round every pass of `step` (module docstring's list)."""
    for name, owner, attribute in [("h solve", step.smoothing, "solve"), ("grid build", step.grid, "build"),
                                   ("leapfrog", step, "leapfrog"), ("re-sort", step.ordering, "apply"),
                                   ("reach", step.reach, "compute"),
                                   ("div/curl v", step.hydro, "velocity_gradient"), ("force", step.hydro, "forces"),
                                   ("tree build", step.tree, "build"), ("tree walk", step.tree, "walk")]:
        if owner is not None:
            setattr(owner, attribute, clock.wrap(name, getattr(owner, attribute)))
    for name, function in [("density", "compute_density"), ("EOS", "compute_pressure"),
                           ("force", "compute_pressure_force"), ("direct sum", "compute_gravity")]:
        setattr(step_module, function, clock.wrap(name, getattr(step_module, function)))


@wp.func
def own_h_count_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: int):
    """1 for every other particle within own = q_max h_i."""
    if j != i and r2 < own * own:
        return acc + 1
    return acc


own_h_count_sum = neighbour_sum(own_h_count_pair)


@wp.kernel
def candidates_kernel(cells: Any, x: wp.array(dtype=Any), h: wp.array(dtype=Any), reach: wp.array(dtype=Any),
                      q_max: wp.float64, radius: Any, count: wp.array2d(dtype=wp.int32)):
    """Candidates of particle i's query of radius q_max h_i (column 0) and of its pair sums (column 1)."""
    i = wp.tid()
    own = search_radius(q_max, h[i])
    count[i, 0] = query_candidates(cells, x[i], own, own)
    count[i, 1] = query_candidates(cells, x[i], query_radius(reach, i, q_max, radius), own_radius(reach, i, q_max, h[i], radius))


@wp.kernel
def own_h_count_kernel(cells: Any, x: wp.array(dtype=Any), h: wp.array(dtype=Any), q_max: Any, radius: Any,
                       count: wp.array(dtype=wp.int32)):
    i = wp.tid()
    count[i] = own_h_count_sum(cells, x, x[i], radius, radius, 0, q_max * h[i], i, int(0))


def mean_neighbours(step) -> tuple[float, float, float]:
    """Mean others within q_max h_i of each gas particle, and the mean candidates of its gather and
    pair sums (module docstring), over the step's grid and reach as its last forces left them."""
    p, q_max = step.particles, step.kernel.q_max
    radius = q_max * step.smoothing.h_max
    count = wp.zeros(p.gas_count, dtype=wp.int32, device=p.device)
    wp.launch(own_h_count_kernel, dim=p.gas_count, device=p.device,
              inputs=[step.grid.cells, p.position, p.smoothing_length, p.scalar(q_max), p.scalar(radius), count])
    candidates = wp.zeros((p.gas_count, 2), dtype=wp.int32, device=p.device)
    reach = step.reach.reach if step.reach is not None else no_reach(p)
    wp.launch(candidates_kernel, dim=p.gas_count, device=p.device,
              inputs=[step.grid.cells, p.position, p.smoothing_length, reach, wp.float64(q_max), p.scalar(radius),
                      candidates])
    gather, pairs = candidates.numpy().mean(axis=0)
    return float(count.numpy().mean()), float(gather), float(pairs)


def scene_config(scene: dict, n: int, gravity: str, settings: list[tuple[str, str, Any]]) -> dict:
    """The scene's raw tables with N (None: the scene's own count), the gravity method and the --set
    values, resolved again."""
    data = {section: dict(table) for section, table in scene.items()}
    if n is not None:
        data["initial"]["n_particles"] = n
    if gravity != "scene":
        data["gravity"]["method"] = gravity
    for section, key, value in settings:
        data.setdefault(section, {})[key] = value
    return resolve(data)


def started(config: dict, device: str, warmup: int, snapshot=None):
    """A Simulation of `config` (or of a run's `snapshot`, its state and configuration; no run
    folder written) started as Simulation.run starts it, `warmup` steps taken: (its step, the end
    time)."""
    sim = Simulation(config if snapshot is None else snapshot.config, device=device, snapshot=snapshot)
    step = sim.step
    end = sim.code["run"]["end_time"]
    step.evaluate_forces()  # as Simulation.run starts
    for _ in range(warmup):
        step.take(end)
    return step, end


def timed_block(step, clock: "PassClock", steps: int, end: float) -> dict:
    """Up to `steps` steps of the instrumented `step` toward `end`, timed: their row (N, steps,
    seconds, t at the end, ms per pass, h iterations, neighbours and candidates after them)."""
    before = dict(clock.seconds)
    adaptive = step.smoothing.adaptive
    iterations_before = adaptive.iterations() if adaptive is not None else None
    wp.synchronize_device(clock.device)
    start = clock.now()
    taken = 0
    while taken < steps and step.integrator.time < end:
        step.take(end)
        taken += 1
    wp.synchronize_device(clock.device)
    seconds = clock.now() - start
    config = step.code
    row = {"N": step.particles.count, "steps": taken, "seconds": seconds, "t": step.integrator.time,
           "gravity": config["gravity"]["method"] if config["gravity"]["enabled"] else "none",
           "passes": {name: (clock.seconds.get(name, 0.0) - before.get(name, 0.0)) / taken for name in PASSES[:-1]}}
    row["passes"]["other"] = seconds / taken - sum(row["passes"].values())
    row["h iterations"] = None
    if adaptive is not None:
        row["h iterations"] = (adaptive.iterations() - iterations_before) / (taken * step.particles.gas_count)
    row["neighbours"], row["candidates (h_i)"], row["candidates (pairs)"] = mean_neighbours(step)
    tree = getattr(step, "tree", None)
    row["tree interactions"] = tree.interactions_per_particle() if tree is not None else None
    return row


def bench_case(config: dict, device: str, warmup: int, steps: int, now, snapshot=None) -> dict:
    step, end = started(config, device, warmup, snapshot)
    clock = PassClock(device, now)
    instrument(step, clock)
    return timed_block(step, clock, steps, end)


def bench_over_run(config: dict, device: str, every: int, now, limit_s: float, after_block=None,
                   snapshot=None) -> list[dict]:
    """The run from its start (or `snapshot`) to its end time (or `limit_s` seconds of stepping)
    in blocks of `every` steps, each block timed: a row per block, each handed to
    `after_block(rows)` as it ends (so that a run cut off keeps its table)."""
    step, end = started(config, device, 1, snapshot)
    clock = PassClock(device, now)
    instrument(step, clock)
    rows, start = [], time.perf_counter()
    while step.integrator.time < end and time.perf_counter() - start < limit_s:
        rows.append(timed_block(step, clock, every, end))
        r = rows[-1]
        print(f"  t = {r['t']:.4g}: {1e3 * r['seconds'] / r['steps']:.1f} ms/step, candidates (pairs) "
              f"{r['candidates (pairs)']:.0f}", flush=True)
        if after_block is not None:
            after_block(rows)
    return rows


def report_table(rows: list[dict], times: bool = False) -> str:
    """The rows as a markdown table (with the time each block ended at, `times`)."""
    shown = [name for name in PASSES if any(r["passes"][name] > 0.0 for r in rows) or name == "other"]
    header = ["t"] * times + ["N", "gravity", "neighbours", "candidates (h_i)", "candidates (pairs)", "h iterations",
                              "tree interactions", "particle-steps/s", "ms/step", *shown]
    lines = [[f"{r['t']:.4g}"] * times + [f"{r['N']:,}", r["gravity"], f"{r['neighbours']:.1f}", f"{r['candidates (h_i)']:.0f}",
              f"{r['candidates (pairs)']:.0f}",
              "-" if r["h iterations"] is None else f"{r['h iterations']:.2f}",
              "-" if r["tree interactions"] is None else f"{r['tree interactions']:.0f}",
              f"{r['N'] * r['steps'] / r['seconds']:.3g}", f"{1e3 * r['seconds'] / r['steps']:.1f}",
              *(f"{1e3 * r['passes'][name]:.1f}" for name in shown)] for r in rows]
    return markdown_table(header, lines)


def setup_line(c: dict, args) -> str:
    """Precision, kernel, h rule, opening angle and the --set values of a report."""
    return (f"{c['run']['precision']}, kernel {c['sph']['kernel']}, h rule {c['smoothing_length']['rule']}"
            + (f", opening angle {c['gravity']['opening_angle']}" if c["gravity"]["enabled"] else "")
            + (f"; set: {', '.join(args.set)}" if args.set else "") + ".")


def parse_setting(text: str) -> tuple[str, str, Any]:
    """config.parse_setting, or a one-line exit."""
    try:
        return config_setting(text)
    except ConfigError as e:
        raise SystemExit(f"bench_scene.py: {e}") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="scenes/evrard_collapse.toml", help="the scene file (TOML)")
    ap.add_argument("--device", default="cpu", help="cpu, cuda, cuda:N or auto")
    ap.add_argument("--sizes", default="", help="[initial] n_particles, comma-separated (default: the scene's)")
    ap.add_argument("--gravity", default="scene", help="[gravity] method: scene, tree, direct (comma-separated)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a configuration value on top of the scene's (repeatable)")
    ap.add_argument("--steps", type=int, default=3, help="timed steps per case")
    ap.add_argument("--warmup", type=int, default=1, help="untimed steps first (compile the kernels)")
    ap.add_argument("--clock", default="wall", choices=CLOCKS,
                    help="wall seconds, or this process's CPU seconds (steadier on a shared machine)")
    ap.add_argument("--over-run", type=int, default=0, metavar="EVERY",
                    help="time the whole run instead, from its start to its end time, a row per EVERY steps")
    ap.add_argument("--limit-s", type=float, default=math.inf,
                    help="with --over-run: stop each case after this many seconds of stepping")
    ap.add_argument("--out", default=None, help="also write the report (markdown) to this file")
    ap.add_argument("--restart", default=None, metavar="SNAPSHOT",
                    help="start from a run's snapshot (its state and configuration) instead of the scene")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.warmup < 0 or args.over_run < 0 or not args.limit_s > 0:
        raise SystemExit("bench_scene.py: --steps must be >= 1, --warmup >= 0, --over-run >= 0 and --limit-s > 0")
    methods = [s.strip() for s in args.gravity.split(",") if s.strip()]
    if not methods or any(m not in ("scene", "tree", "direct") for m in methods):
        raise SystemExit(f"bench_scene.py: --gravity {args.gravity!r}: allowed: scene, tree, direct")
    sizes = parse_counts(args.sizes, "--sizes", 1, "bench_scene.py") if args.sizes.strip() else []
    settings = [parse_setting(s) for s in args.set]
    snapshot = None
    if args.restart is not None:
        if sizes or args.set or methods != ["scene"]:
            raise SystemExit("bench_scene.py: --restart runs the snapshot's own configuration; allowed with it: "
                             "no --sizes, --set or --gravity")
        try:
            snapshot = load_snapshot(args.restart)
        except (OSError, KeyError, ValueError) as e:
            raise SystemExit(f"bench_scene.py: --restart {args.restart}: {e}") from None
    try:
        if snapshot is not None:
            configs = [snapshot.config]
        else:
            load_scene(args.scene)  # every problem of the file itself as one line
            scene = parse_toml(Path(args.scene).read_text())
            configs = [scene_config(scene, n, method, settings)
                       for n in sizes or [scene["initial"].get("n_particles")] for method in methods]
    except ConfigError as e:
        raise SystemExit(f"bench_scene.py: {e}") from None
    device = chosen_device(args.device, "bench_scene.py")
    name = runtime.device_name(device)
    import warpsph

    source = args.restart or args.scene  # what the report is of
    print(f"# {source} on {name} ({device}), warp {wp.config.version}, warpsph from "
          f"{Path(warpsph.__file__).parent}", flush=True)
    if args.over_run:
        start_time = 0.0 if snapshot is None else snapshot.time
        text = [f"# {source}: {name} ({device}), warp {wp.config.version}", "", setup_line(configs[0], args),
                f"The run from t = {start_time:.4g} (after one step) in blocks of {args.over_run} steps, {args.clock} "
                "clock; ms per step, each pass exclusive of those it calls; neighbours and candidates after each block."]
        def write_so_far(rows: list[dict]) -> None:  # the --out file after every block
            if args.out:
                Path(args.out).write_text("\n".join(text + ["", report_table(rows, times=True)]) + "\n")

        for config in configs:
            text += ["", report_table(bench_over_run(config, device, args.over_run, CLOCKS[args.clock], args.limit_s,
                                                     write_so_far, snapshot), times=True)]
        print_report(text, args.out)
        return 0
    rows = []
    for config in configs:
        start = time.perf_counter()
        rows.append(bench_case(config, device, args.warmup, args.steps, CLOCKS[args.clock], snapshot))
        r = rows[-1]
        print(f"  N = {r['N']:,}, gravity {r['gravity']}: {1e3 * r['seconds'] / r['steps']:.1f} ms/step "
              f"({time.perf_counter() - start:.1f} s with set-up)", flush=True)
    text = [f"# {source}: {name} ({device}), warp {wp.config.version}", "",
            setup_line(configs[0], args) + f" {args.steps} steps timed after {args.warmup}, {args.clock} clock; "
            "ms per step, each pass exclusive of those it calls.",
            "", report_table(rows)]
    print_report(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
