"""Both cores of a CPU for one pass: the pass launched over two halves of the particles from two threads.

    python tools/two_cores.py --scene scenes/evrard_collapse.toml --n 10659 --repeats 5

Warp's CPU backend runs a launch on one thread, and releases Python's GIL while it runs. The
passes that take a list of receivers (the adaptive h solve, the adiabatic gas's velocity gradient
and force, the direct gravity sum and the tree's particle walk, not its cell walk: the lists of individual time
steps, warpsph/block_steps.py) can therefore be launched over the two halves of the gas at once
from two Python threads (what `[run] cpu_threads` does in a run: warpsph/launch.py's
launch_receivers). Each particle's sums are its own, so the result is the one-launch
result bit for bit (checked here). The scene is set up once (forces at t = 0), then each pass is
timed (wall clock, median of --repeats) as one launch over every particle and as two threads of
half the particles each. Timings are only worth reading on an otherwise idle machine.

Not the direct gravity sum: it is a tile kernel, and Warp's CPU backend gives every launch's tiles
one shared arena, so two launches at once corrupt each other's sums (measured at N = 1000) or
abort the process ("tile shared-memory allocation exceeds the 256 KiB arena", N = 2000).
"""

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import warp as wp  # noqa: E402

from warpsph.config import ConfigError, load_scene  # noqa: E402
from warpsph.launch import set_cpu_threads  # noqa: E402
from warpsph.physics.tree_gravity import GravityTree  # noqa: E402
from warpsph.simulation import Simulation  # noqa: E402


def passes(step) -> dict:
    """name -> (run(receivers), the arrays it writes) of the passes that take a list of receivers."""
    p, k, grid, h_max = step.particles, step.kernel, step.grid, step.smoothing.h_max
    solved = (p.smoothing_length, p.density, p.omega, p.zeta)
    if step.smoothing.adaptive.gradient:
        solved += (p.div_v, p.curl_v)
    out = {"h solve": (lambda r: step.smoothing.adaptive.solve(r), solved)}
    if step.hydro is not None:
        reach = step.reach.reach if step.reach is not None else None  # the search reach of the last forces
        out["div/curl v"] = (lambda r: step.hydro.velocity_gradient(grid, k, h_max, r, reach), (p.div_v, p.curl_v))
        out["force"] = (lambda r: step.hydro.forces(grid, k, h_max, r, reach),
                        (p.acceleration, p.du_dt, p.signal_speed))
    gravity = step.code["gravity"]
    if gravity["enabled"]:
        softening = gravity["softening"]
        if step.tree is not None:  # (the direct sum is a tile kernel: not launched from two threads, above)
            # the particle walk, the one that takes a list (a run's cell walk splits its groups itself)
            tree = GravityTree(p, gravity["opening_angle"], "particle")
            tree.build()
            out["tree walk"] = (lambda r: tree.walk(p.acceleration, 1.0, softening, h_max, potential=step.potential,
                                                    kernel=k, receivers=r), (p.acceleration, step.potential))
    return out


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def in_two_threads(run, halves) -> None:
    threads = [threading.Thread(target=run, args=(half,)) for half in halves]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=Path("scenes/evrard_collapse.toml"))
    parser.add_argument("--n", type=int, default=None, help="[initial] n_particles (default: the scene's)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--gravity", choices=("scene", "direct", "tree"), default="scene",
                        help="[gravity] method (the tree's walk is timed; the direct sum is not)")
    args = parser.parse_args(argv)
    try:
        config = load_scene(args.scene)
    except ConfigError as e:
        print(f"two_cores: {e}", file=sys.stderr)
        return 2
    if args.n is not None:
        config["initial"]["n_particles"] = args.n
    if args.gravity != "scene":
        config["gravity"]["method"] = args.gravity
    sim = Simulation(config, device="cpu")
    set_cpu_threads(1)  # one launch a pass, whatever [run] cpu_threads: the two halves are this tool's own
    step = sim.step
    step.evaluate_forces()
    p = step.particles
    everyone = wp.array(np.arange(p.gas_count, dtype=np.int32), dtype=wp.int32, device="cpu")
    half = p.gas_count // 2
    halves = [everyone[:half], everyone[half:]]
    rows = []
    for name, (run, written) in passes(step).items():
        start = [a.numpy().copy() for a in written]
        def restore():
            for a, values in zip(written, start):
                a.assign(values)
        run(None)  # compiled, and the one-launch result
        one = [a.numpy().copy() for a in written]
        restore()
        in_two_threads(run, halves)
        same = all(np.array_equal(a.numpy(), b) for a, b in zip(written, one))
        t_one, t_two = [], []
        for _ in range(args.repeats):
            restore()
            t_one.append(timed(lambda: run(None)))
            restore()
            t_two.append(timed(lambda: in_two_threads(run, halves)))
        rows.append((name, statistics.median(t_one), statistics.median(t_two), same))
    print(f"{args.scene.name}, N = {p.gas_count}, {p.precision}, CPU device, median of {args.repeats}")
    print("| pass | one launch (ms) | two threads (ms) | speed-up | same result bit for bit |")
    print("|---|---:|---:|---:|---|")
    for name, one, two, same in rows:
        print(f"| {name} | {1e3 * one:.1f} | {1e3 * two:.1f} | {one / two:.2f} | {'yes' if same else 'NO'} |")
    return 0 if all(r[3] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
