"""Benchmark of the warpsph step: density + pressure force + integration in 3D, and gravity.

    python tools/bench.py --device cuda:0 --sizes 1048576,8388608 --order random,cell --cells-per-radius 1,2
    python tools/bench.py --device cuda:0 --sizes 131072,1048576,8388608 --precision float32,float64 \
        --float64-sizes 131072,1048576 --breakdown --out bench.md
    python tools/bench.py --device cpu --sizes 4096            # the CPU works too, at small sizes

The scene is built through the public API: `warpsph.config.resolve` with builder "random_blob",
shape "box", N particles uniform at random in a box of unit number density (side N^(1/3)), a fixed
h chosen so that a sphere of radius 3h (the Gaussian's cut-off) holds `--neighbours` particles on
average (58 by default), the symmetric pressure force (2.23) and an isothermal gas (c = 1, at rest).
Each case puts the particles in one order once, before any step, and never re-sorts them:
    random   the builder's order
    morton   sorted along a Morton curve (the tree's sort, warpsph.physics.tree_gravity.morton_sort)
    cell     the engine's own order, the neighbour grid's buckets (warpsph.ordering.CellOrder,
             `[run] sort_interval`)
and with each `--cells-per-radius` (`[run] cells_per_radius`: the grid's cell is 3h / that).

Two things are timed, each as the median of `--repeats` calls after `--warmup` calls, with the
device synchronised before and after each call (host wall clock, so launch costs count):
    density+force   the bare density (2.5) and pressure-force passes over a built grid
    full step       one step as `Simulation` runs it: h rule, grid build, density, EOS, force,
                    time-step reduction (A12), kick, drift (no diagnostics, no output)
    graph step      the same step captured once and replayed (warpsph.step_graph, `[run] graph`),
                    with the diagnostics' sums it adds; GRAPH_STEPS replays a call, one read back
                    (time per step; without the re-sort of every sort_interval-th full step)
`--breakdown` adds a second table with each part of the full step timed alone. On a CUDA device,
bytes/particle is what Warp's memory pool holds for the Simulation after one step, over N.

The floor: the device's copy bandwidth and FP32 FMA rate are measured first (two Warp kernels);
the least time a step can take is the larger of (bytes it must move)/(bandwidth) and (flops the
physics needs per neighbour pair x pairs)/(FMA rate), with the bytes and flops of FLOOR below
(each array read or written once; see tools/BENCH_NOTES.md). "of floor" = that least time /
the measured time.

`--accuracy-size N` adds the tree's force error against the direct sum (median, 99th percentile,
largest) for theta = 0.3, 0.5, 0.7 on a Gaussian cloud of N particles. `--gravity-sizes` adds
self-gravity, one evaluation of accelerations and potentials on N particles of a Gaussian cloud
(physics/gravity.py, the tiled direct sum: N interactions a particle; physics/tree_gravity.py,
Barnes-Hut, theta = 0.5, build + walk: the mean length of the particles' interaction lists),
beside each other, with particles/s, interactions/s = N x (interactions a particle) / time and
the memory the tree's arrays hold, over N.
The mean neighbour number (others within 3h) and the mean number of candidates the grid query
visits per particle are counted over all particles by a Warp kernel. particles/s = N / time;
pairs/s = N * (mean neighbours) / time, one pair visit per particle and neighbour per step.
"""

import argparse
import gc
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's warpsph, installed or not

import warp as wp  # noqa: E402

from warpsph import runtime  # noqa: E402
from warpsph.config import resolve  # noqa: E402
from warpsph.eos import compute_pressure  # noqa: E402
from warpsph.physics.density import compute_density  # noqa: E402
from warpsph.gather import neighbour_sum  # noqa: E402
from warpsph.neighbors import query_candidates  # noqa: E402
from warpsph.ordering import CellOrder  # noqa: E402
from warpsph.physics.gravity import compute_gravity  # noqa: E402
from warpsph.physics.pressure import compute_pressure_force  # noqa: E402
from warpsph.physics.tree_gravity import GravityTree, morton_sort  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402
from warpsph.state import Particles, reorder  # noqa: E402
from warpsph.step_graph import StepGraph  # noqa: E402

Q_MAX = 3.0  # the Gaussian's cut-off in units of h
REFERENCE = ("reference: H200, warp 1.19, float32, cell-sorted, 58 neighbours: density+force passes "
             "at 4.4e8 particles/s for 8.4 M particles (about 19 ms)")


# Least bytes per particle (float32; float64 moves twice the scalars) and flops per neighbour pair.
FLOOR = {
    # density: x, m, h read, rho written; force: x, m, h, rho, p, fixed read, a written;
    # EOS: rho read, p written; time step: a, c, h read; kick + drift: v, x read and written, a read;
    # grid build: x read, a bucket key written, a radix sort of (key, index) pairs over three
    # 8-bit digits (read and write 8 bytes each pass), the counts and the order's scan.
    "bytes": {"float32": (24 + 44 + 8 + 20 + 60 + 16 + 48 + 12),
              "float64": (44 + 80 + 16 + 40 + 120 + 28 + 48 + 12)},
    # density: difference, r^2, exponent, m W (~10); force (2.23): grad W r_ij, two P/rho^2 terms (~25).
    "flops_per_pair": 35,
}


@wp.func
def count_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: int):
    """1 for every neighbour other than i itself."""
    if j != i:
        return acc + 1
    return acc


neighbour_count_sum = neighbour_sum(count_pair)


@wp.kernel
def neighbour_count_kernel(cells: Any, x: wp.array(dtype=Any), radius: Any,
                           neighbours: wp.array(dtype=wp.int32), candidates: wp.array(dtype=wp.int32)):
    """Per particle: other particles within `radius`, and all points the grid query visits."""
    i = wp.tid()
    neighbours[i] = neighbour_count_sum(cells, x, x[i], radius, radius, 0, 0, i, int(0))
    candidates[i] = query_candidates(cells, x[i], radius, radius)


@wp.kernel
def copy_kernel(source: wp.array(dtype=wp.vec4), target: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    target[i] = source[i]


@wp.kernel
def fma_kernel(seed: float, iterations: int, out: wp.array(dtype=float)):
    """Eight independent FMA chains per thread (16 flops per iteration)."""
    i = wp.tid()
    a0 = seed + float(i) * 1.0e-9
    a1 = a0 + 0.1
    a2 = a0 + 0.2
    a3 = a0 + 0.3
    a4 = a0 + 0.4
    a5 = a0 + 0.5
    a6 = a0 + 0.6
    a7 = a0 + 0.7
    for _ in range(iterations):
        a0 = a0 * 0.999999 + 1.0e-7
        a1 = a1 * 0.999999 + 1.0e-7
        a2 = a2 * 0.999999 + 1.0e-7
        a3 = a3 * 0.999999 + 1.0e-7
        a4 = a4 * 0.999999 + 1.0e-7
        a5 = a5 * 0.999999 + 1.0e-7
        a6 = a6 * 0.999999 + 1.0e-7
        a7 = a7 * 0.999999 + 1.0e-7
    out[i] = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7


def device_rates(device: str, args) -> dict:
    """Measured copy bandwidth (bytes/s: read + write) and FP32 FMA rate (flops/s) of the device."""
    cuda = wp.get_device(device).is_cuda
    n = (1 << 26) if cuda else (1 << 20)  # 1 GiB (16 MiB) per buffer
    source = wp.zeros(n, dtype=wp.vec4, device=device)
    target = wp.zeros_like(source)
    copy = median_time(lambda: wp.launch(copy_kernel, dim=n, device=device, inputs=[source, target]),
                       device, args.repeats, 1)
    threads, iterations = ((1 << 22) if cuda else (1 << 12)), 1024
    out = wp.zeros(threads, dtype=float, device=device)
    fma = median_time(lambda: wp.launch(fma_kernel, dim=threads, device=device, inputs=[1.0, iterations, out]),
                      device, args.repeats, 1)
    return {"bandwidth": 2 * 16 * n / copy, "flops": 16.0 * threads * iterations / fma}


GRAPH_STEPS = 9  # replays a timed call: the steps between two re-sorts (sort_interval 10)


def floor_seconds(n: int, precision: str, neighbours: float, measured: str, rates: dict) -> float:
    """The least time of one measured case: bytes over bandwidth or flops over rate, the larger."""
    bytes_per = FLOOR["bytes"][precision]
    if measured == "density+force":
        bytes_per = {"float32": 24 + 44, "float64": 44 + 80}[precision]
    return max(n * bytes_per / rates["bandwidth"], n * neighbours * FLOOR["flops_per_pair"] / rates["flops"])


# ---- set-up ----------------------------------------------------------------------------------
def bench_config(n: int, precision: str, neighbours: float, seed: int) -> dict:
    """A uniform random box of unit number density with ~`neighbours` others within 3h."""
    side = n ** (1.0 / 3.0)
    radius = (3.0 * neighbours / (4.0 * math.pi)) ** (1.0 / 3.0)  # (4/3) pi r^3 * 1 = neighbours
    return resolve({
        "scene": {"name": "bench", "description": "uniform random box for tools/bench.py"},
        "run": {"end_time": 1.0e30, "precision": precision},
        "sph": {"dimension": 3, "kernel": "gaussian", "gaussian_cutoff": Q_MAX, "pressure_force": "symmetric"},
        "smoothing_length": {"rule": "fixed", "h": radius / Q_MAX},
        "eos": {"type": "isothermal", "sound_speed": 1.0},
        "initial": {"builder": "random_blob", "shape": "box", "n_particles": n, "radius": 0.5 * side,
                    "seed": seed, "velocity_dispersion": 0.0},
    })


def make_simulation(n: int, precision: str, order: str, cells_per_radius: int, device: str,
                    neighbours: float, seed: int):
    """The Simulation of one case, its particles put in `order` once before any step."""
    config = bench_config(n, precision, neighbours, seed)
    config["run"]["cells_per_radius"] = cells_per_radius
    sim = Simulation(config, device=device)
    p = sim.particles
    if order == "cell":
        CellOrder(p, sim.step.grid).apply()
    elif order == "morton":
        keys = wp.zeros(2 * p.count, dtype=wp.uint64, device=p.device)
        index = wp.zeros(2 * p.count, dtype=wp.int32, device=p.device)
        morton_sort(p.position, p.count, keys, index)
        reorder(p, index[: p.count])
    return sim


def count_neighbours(sim) -> tuple[float, float]:
    """(mean others within 3h, mean candidates visited) over all particles."""
    p = sim.particles
    radius = sim.step.kernel.q_max * sim.step.smoothing.h_max
    sim.step.grid.build(radius)
    inside = wp.zeros(p.count, dtype=wp.int32, device=p.device)
    visited = wp.zeros(p.count, dtype=wp.int32, device=p.device)
    wp.launch(neighbour_count_kernel, dim=p.count, device=p.device,
              inputs=[sim.step.grid.cells, p.position, p.scalar(radius), inside, visited])
    return float(inside.numpy().astype(np.int64).mean()), float(visited.numpy().astype(np.int64).mean())


# ---- timing ----------------------------------------------------------------------------------
def median_time(fn, device: str, repeats: int, warmup: int) -> float:
    """Median seconds of fn(), each call between two device synchronisations."""
    for _ in range(warmup):
        fn()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def pool_bytes(device: str) -> int | None:
    """Bytes Warp's CUDA memory pool holds now (None on the CPU)."""
    return wp.get_mempool_used_mem_current(device) if wp.get_device(device).is_cuda else None


def bench_case(n, precision, order, cells_per_radius, device, args, rates) -> tuple[list[dict], dict | None]:
    gc.collect()
    held_before = pool_bytes(device)
    sim = make_simulation(n, precision, order, cells_per_radius, device, args.neighbours, args.seed)
    p, k, grid = sim.particles, sim.step.kernel, sim.step.grid
    form = sim.config["sph"]["pressure_force"]
    sim.step.evaluate_forces()  # compiles the passes and fills density, pressure and acceleration
    sim.step.advance(math.inf)
    wp.synchronize_device(device)
    # Everything the Simulation holds after a step (particles, grid, diagnostics' scratch), per particle.
    per_particle = None if held_before is None else (pool_bytes(device) - held_before) / n
    mean_nb, mean_cand = count_neighbours(sim)
    h_max = sim.step.smoothing.h_max

    def passes():
        compute_density(p, grid, k, h_max)
        compute_pressure_force(p, grid, k, form, h_max)

    def full_step():
        sim.step.evaluate_forces()
        sim.step.advance(math.inf)  # never lands on an output time: a plain step of dt from (A12)

    graph = StepGraph(sim.step, GRAPH_STEPS)  # the target stays at infinity (advance above)

    base = {"N": n, "precision": precision, "order": order, "cells": cells_per_radius,
            "neighbours": mean_nb, "candidates": mean_cand, "bytes": per_particle}
    rows = [{**base, "measured": "density+force", "seconds": median_time(passes, device, args.repeats, args.warmup)},
            {**base, "measured": "full step", "seconds": median_time(full_step, device, args.repeats, args.warmup)},
            {**base, "measured": "graph step", "seconds": median_time(lambda: graph.replay(GRAPH_STEPS), device,
                                                                      args.repeats, args.warmup) / GRAPH_STEPS}]
    for row in rows:
        row["floor"] = floor_seconds(n, precision, mean_nb, row["measured"], rates)

    parts = None
    if args.breakdown:  # each part of the full step alone (positions move a little between parts)
        eos = sim.step.eos
        radius = k.q_max * h_max
        components = [
            ("h rule", sim.step.smoothing.solve),
            ("grid build", lambda: grid.build(radius)),
            ("density", lambda: compute_density(p, grid, k, h_max)),
            ("EOS", lambda: compute_pressure(eos, p)),
            ("force", lambda: compute_pressure_force(p, grid, k, form, h_max)),
            ("time step", sim.step.integrator.choose_step),
            ("kick", lambda: sim.step.integrator.kick(1.0)),
            ("drift", sim.step.integrator.drift),
        ]
        parts = {**base, **{name: median_time(fn, device, args.repeats, args.warmup) for name, fn in components}}
        parts["full step"] = rows[1]["seconds"]
    return rows, parts


# ---- report ----------------------------------------------------------------------------------
def markdown_table(header: list[str], lines: list[list[str]]) -> str:
    widths = [max(len(h), *(len(line[c]) for line in lines)) for c, h in enumerate(header)]
    fmt = lambda cells: "| " + " | ".join(s.rjust(w) for s, w in zip(cells, widths)) + " |"  # noqa: E731
    return "\n".join([fmt(header), "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|",
                      *(fmt(line) for line in lines)])


def main_table(rows: list[dict], device: str) -> str:
    header = ["device", "N", "precision", "order", "cells/radius", "neighbours", "candidates", "measured",
              "ms/step", "particles/s", "pairs/s", "floor ms", "of floor", "bytes/particle"]
    lines = [[device, f"{r['N']:,}", r["precision"], r["order"], str(r["cells"]), f"{r['neighbours']:.1f}",
              f"{r['candidates']:.0f}", r["measured"], f"{1e3 * r['seconds']:.3f}",
              f"{r['N'] / r['seconds']:.3g}", f"{r['N'] * r['neighbours'] / r['seconds']:.3g}",
              f"{1e3 * r['floor']:.3f}", f"{r['floor'] / r['seconds']:.3f}",
              "-" if r["bytes"] is None else f"{r['bytes']:.0f}"] for r in rows]
    return markdown_table(header, lines)


def breakdown_table(parts: list[dict]) -> str:
    names = ["h rule", "grid build", "density", "EOS", "force", "time step", "kick", "drift"]
    header = ["N", "precision", "order", "cells/radius", *names, "sum", "full step"]
    lines = [[f"{q['N']:,}", q["precision"], q["order"], str(q["cells"]), *(f"{1e3 * q[m]:.3f}" for m in names),
              f"{1e3 * sum(q[m] for m in names):.3f}", f"{1e3 * q['full step']:.3f}"] for q in parts]
    return markdown_table(header, lines)


def gravity_rows(n: int, precision: str, device: str, args) -> list[dict]:
    """One gravity evaluation on a Gaussian cloud of n particles: direct sum and tree."""
    rng = np.random.default_rng(args.seed)
    x = rng.normal(size=(n, 3))
    h = 0.5 * n ** (-1.0 / 3.0)
    p = Particles(x, None, np.full(n, 1.0 / n), np.full(n, h), precision=precision, device=device)
    acc, phi = wp.zeros_like(p.acceleration), wp.zeros_like(p.mass)

    def direct():
        compute_gravity(p, acc, 1.0, "single", h=h, accumulate=False, potential=phi, include_self=False)

    repeats = max(1, min(args.repeats, 3))
    out = []
    if n <= args.direct_limit:
        out.append({"N": n, "precision": precision, "method": "direct (tiled)",
                    "seconds": median_time(direct, device, repeats, 1), "interactions": float(n)})
    tree = GravityTree(p, 0.5)

    def barnes_hut():
        tree.build()
        tree.walk(acc, 1.0, "single", h, accumulate=False, potential=phi)

    out.append({"N": n, "precision": precision, "method": "tree, theta = 0.5",
                "seconds": median_time(barnes_hut, device, repeats, 1), "interactions": tree.interactions_per_particle(),
                "bytes": tree.bytes() / n})
    return out


def accuracy_rows(n: int, device: str, args) -> list[dict]:
    """Relative force error of the tree against the direct sum, theta = 0.3, 0.5, 0.7, float64."""
    rng = np.random.default_rng(args.seed)
    h = 0.5 * n ** (-1.0 / 3.0)
    p = Particles(rng.normal(size=(n, 3)), None, np.full(n, 1.0 / n), np.full(n, h), precision="float64",
                  device=device)
    reference = wp.zeros_like(p.acceleration)
    compute_gravity(p, reference, 1.0, "single", h=h, accumulate=False, include_self=False)
    a_ref = reference.numpy()
    out = []
    for theta in (0.3, 0.5, 0.7):
        acc = wp.zeros_like(p.acceleration)
        tree = GravityTree(p, theta)
        tree.build()
        tree.walk(acc, 1.0, "single", h, accumulate=False)
        err = np.linalg.norm(acc.numpy() - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
        out.append({"N": n, "theta": theta, "median": float(np.median(err)),
                    "p99": float(np.percentile(err, 99)), "max": float(err.max())})
    return out


def accuracy_table(rows: list[dict]) -> str:
    header = ["N", "theta", "median |da|/|a|", "99th percentile", "largest"]
    lines = [[f"{r['N']:,}", f"{r['theta']:g}", f"{r['median']:.2e}", f"{r['p99']:.2e}",
              f"{r['max']:.2e}"] for r in rows]
    return markdown_table(header, lines)


def gravity_table(rows: list[dict], device: str) -> str:
    header = ["device", "N", "precision", "method", "ms", "particles/s", "interactions a particle", "interactions/s",
              "tree bytes/particle"]
    lines = [[device, f"{r['N']:,}", r["precision"], r["method"], f"{1e3 * r['seconds']:.3f}",
              f"{r['N'] / r['seconds']:.3g}", f"{r['interactions']:.0f}",
              f"{r['N'] * r['interactions'] / r['seconds']:.3g}", f"{r['bytes']:.0f}" if "bytes" in r else ""]
             for r in rows]
    return markdown_table(header, lines)


def parse_counts(text: str, option: str, low: int, program: str = "bench.py") -> list[int]:
    """Integers >= low separated by commas, or a one-line exit naming the program and the option."""
    try:
        values = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise SystemExit(f"{program}: {option} {text!r}: give integers separated by commas") from None
    if not values or min(values) < low:
        raise SystemExit(f"{program}: {option} {text!r}: give integers >= {low}")
    return values


def chosen_device(text: str, program: str = "bench.py") -> str:
    """Warp started and the device named by `text` (cpu, cuda, cuda:N, auto), or a one-line exit."""
    runtime.init_warp()
    try:
        return runtime.check_device(text)
    except ValueError as e:
        raise SystemExit(f"{program}: {e}") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto", help="cpu, cuda, cuda:N or auto (default)")
    ap.add_argument("--sizes", default="131072,1048576,8388608", help="particle counts, comma-separated")
    ap.add_argument("--precision", default="float32", help="float32, float64 or both, comma-separated")
    ap.add_argument("--float64-sizes", default=None, help="sizes for float64 (default: --sizes)")
    ap.add_argument("--order", default="random,cell", help="random, morton, cell: comma-separated")
    ap.add_argument("--cells-per-radius", default="2", help="grid cells per search radius, comma-separated")
    ap.add_argument("--repeats", type=int, default=10, help="timed calls per measurement (median)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed calls before them")
    ap.add_argument("--neighbours", type=float, default=58.0, help="target mean neighbours within 3h")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--breakdown", action="store_true", help="also time each part of the full step")
    ap.add_argument("--out", default=None, help="also write the report (markdown) to this file")
    ap.add_argument("--gravity-sizes", default="", help="particle counts for the gravity table (none: skip)")
    ap.add_argument("--direct-limit", type=int, default=1 << 21, help="largest N for the direct gravity sum")
    ap.add_argument("--accuracy-size", type=int, default=0, help="N of the tree-accuracy table (0: skip)")
    ap.add_argument("--skip-hydro", action="store_true", help="only the gravity table")
    args = ap.parse_args(argv)

    precisions = [s.strip() for s in args.precision.split(",") if s.strip()]
    orders = [s.strip() for s in args.order.split(",") if s.strip()]
    if not precisions or any(s not in ("float32", "float64") for s in precisions):
        raise SystemExit(f"bench.py: --precision {args.precision!r}: allowed: float32, float64")
    if not orders or any(s not in ("random", "morton", "cell") for s in orders):
        raise SystemExit(f"bench.py: --order {args.order!r}: allowed: random, morton, cell")
    cell_counts = parse_counts(args.cells_per_radius, "--cells-per-radius", 1)
    if max(cell_counts) > 4:
        raise SystemExit(f"bench.py: --cells-per-radius {args.cells_per_radius!r}: allowed: 1, 2, 3, 4")
    if args.repeats < 1 or args.warmup < 0:
        raise SystemExit("bench.py: --repeats must be >= 1 and --warmup >= 0")
    sizes = {"float32": parse_counts(args.sizes, "--sizes", 2),
             "float64": parse_counts(args.float64_sizes or args.sizes, "--float64-sizes", 2)}
    device = chosen_device(args.device)
    name = runtime.device_name(device)
    print(f"# warpsph benchmark on {name} ({device}), warp {wp.config.version}"
          + ("; Warp's CPU backend runs each launch on one thread" if device == "cpu" else ""), flush=True)

    rates = device_rates(device, args)
    print(f"  measured: copy {rates['bandwidth'] / 1e9:.0f} GB/s, FP32 FMA {rates['flops'] / 1e12:.2f} TFLOP/s",
          flush=True)
    rows, parts = [], []
    for precision in precisions if not args.skip_hydro else []:
        for n in sizes[precision]:
            for order in orders:
                for cells in cell_counts:
                    start = time.perf_counter()
                    case_rows, case_parts = bench_case(n, precision, order, cells, device, args, rates)
                    rows += case_rows
                    if case_parts:
                        parts.append(case_parts)
                    print(f"  N = {n:,} {precision} {order} cells/radius {cells}: "
                          + ", ".join(f"{r['measured']} {1e3 * r['seconds']:.3f} ms" for r in case_rows)
                          + f" ({time.perf_counter() - start:.1f} s with set-up)", flush=True)

    grav = []
    for n in (parse_counts(args.gravity_sizes, "--gravity-sizes", 2) if args.gravity_sizes else []):
        start = time.perf_counter()
        grav += gravity_rows(n, precisions[0], device, args)
        print(f"  gravity N = {n:,}: " + ", ".join(f"{r['method']} {1e3 * r['seconds']:.3f} ms" for r in grav[-2:])
              + f" ({time.perf_counter() - start:.1f} s)", flush=True)

    accuracy = accuracy_rows(args.accuracy_size, device, args) if args.accuracy_size >= 2 else []

    hydro = [main_table(rows, name), "", REFERENCE] if rows else []
    held = [r["bytes"] for r in rows if r["bytes"] is not None and r["N"] == max(q["N"] for q in rows)]
    if held:
        total = wp.get_device(device).total_memory
        hydro += ["", f"bytes/particle: Warp's memory pool after set-up and one step, over N (the largest N's "
                      f"{max(held):.0f} B); this card's {total / 2**30:.0f} GiB would hold about "
                      f"{0.95 * total / max(held):.2e} particles by that count."]
    text = [f"# warpsph benchmark: {name}", "",
            f"warp {wp.config.version}, device {device}; 3D uniform random box of unit number density, "
            f"Gaussian kernel cut at {Q_MAX:g}h, fixed h for {args.neighbours:g} neighbours within {Q_MAX:g}h, "
            "symmetric pressure force (2.23), isothermal EOS. Median of "
            f"{args.repeats} device-synchronised calls after {args.warmup} warm-up calls. "
            "neighbours: mean others within 3h; candidates: mean points the grid query visits; "
            "pairs/s = N x neighbours / time. Floor: the larger of bytes moved / measured copy bandwidth "
            f"({rates['bandwidth'] / 1e9:.0f} GB/s) and physics flops / measured FP32 FMA rate "
            f"({rates['flops'] / 1e12:.2f} TFLOP/s); 'of floor' = floor / measured.", "",
            *hydro]
    if parts:
        text += ["", "Parts of the full step, each timed alone (ms):", "", breakdown_table(parts)]
    if grav:
        text += ["", "Self-gravity, one evaluation (Gaussian cloud, single softening h = 0.5 N^-1/3):", "",
                 gravity_table(grav, name)]
    if accuracy:
        text += ["", "Tree force error against the direct sum (Gaussian cloud as above, float64, every particle):",
                 "", accuracy_table(accuracy)]
    print_report(text, args.out)
    return 0


def print_report(lines: list[str], out: str | None) -> None:
    """A report's lines printed after a blank line, and written to `out` where given."""
    report = "\n".join(lines) + "\n"
    print()
    print(report, end="")
    if out:
        Path(out).write_text(report)


if __name__ == "__main__":
    sys.exit(main())
