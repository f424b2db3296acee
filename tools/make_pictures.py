"""The README's pictures from real warpsph runs, and the speed of a map.

    python tools/make_pictures.py --out docs/pictures            # runs two scenes on the CPU (~20 s)
    python tools/make_pictures.py --bench --device cuda:0 --n 2000000
    python tools/make_pictures.py --bench --device cpu --n 100000 --repeats 1
    python tools/make_pictures.py --figure runs/sedov_blast_2d       # docs/sedov_blast_2d.png from a run

Pictures: the pressureless collapse (scenes/pressureless_collapse.toml, 2000 particles, SI units)
and the isothermal shock (scenes/isothermal_shock.toml, 94 particles) run to their end times
through the public API (`Simulation.from_scene`), then `warpsph.render.render` draws the last
snapshots: the collapse's column density (projection), a slice of its speed, its particles as
spheres and a volume render of its density; the shock's density profile against the exact
solution. Each PNG is reduced to 256 colours, dithered, so that it stays small (under ~150 kB).

Figure: the experiment's figure of a finished run (RUN/<experiment>.png, drawn again from its
snapshots) reduced like the pictures and written to docs/SCENE.png, SCENE the run's [scene] name
(`--out` names another folder than docs): docs/sedov_blast_2d.png from `warpsph run
scenes/sedov_blast_2d.toml --out runs/sedov_blast_2d` (a minute on the CPU), docs/sedov_blast.png
from the 3D scene's run on a GPU (scenes/sedov_blast.toml says how), docs/isothermal_collapse.png
from `warpsph run scenes/isothermal_collapse.toml --out runs/isothermal_collapse` (a minute).

Benchmark (numpy and Warp only): N particles uniform at random in the unit cube, equal masses,
total mass 1, a fixed h such that a sphere of radius 3h (the Gaussian's cut-off) holds 58 particles
on average; a PIXELS^2 column-density projection along z over the whole cube, and a slice
through its middle, with the Gaussian kernel. Each is timed as the median of `--repeats` calls
after one warm-up call (compilation), host wall clock with the device synchronised: the whole
`maps.interpolate` call, from numpy arrays in host memory to the image in host memory, beside the
process's CPU time (on a busy machine the CPU device's honest figure: Warp's CPU backend runs a
launch on one thread). On CUDA the map kernel alone is timed too, by Warp's CUDA activity timing.
"""

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's warpsph, installed or not

NEIGHBOURS = 58  # mean particles within 3h, as in tools/bench.py


def bench(device: str, n: int, pixels: int, repeats: int) -> None:
    import warp as wp

    from warpsph.kernels import kernel_spec
    from warpsph.maps import View, interpolate
    from warpsph.runtime import check_device

    device = check_device(device)
    rng = np.random.default_rng(7)
    position = rng.uniform(0.0, 1.0, (n, 3))
    h = np.full(n, (NEIGHBOURS / (4.0 / 3.0 * math.pi * n)) ** (1.0 / 3.0) / 3.0)
    mass = np.full(n, 1.0 / n)
    kernel = kernel_spec("gaussian", 3, 3.0)
    print(f"{n} particles, h = {h[0]:.4g} ({NEIGHBOURS} within 3h), {pixels}^2 pixels, "
          f"{n * math.pi * (3 * h[0]) ** 2:.0f} particles cover a pixel on average; device {device}"
          f" ({wp.get_device(device).name}), warp {wp.config.version}")
    for column in (True, False):
        view = View.along("z", (0.5, 0.5, 0.5), (1.0, 1.0), (pixels, pixels))
        interpolate(view, position, h, mass, kernel, column, device)  # warm-up: compiles
        times, cpu_times, kernel_ms = [], [], []
        for _ in range(repeats):
            if device.startswith("cuda"):
                wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
            wp.synchronize_device(device)
            start, cpu_start = time.perf_counter(), time.process_time()
            image = interpolate(view, position, h, mass, kernel, column, device)[0]
            wp.synchronize_device(device)
            times.append(time.perf_counter() - start)
            cpu_times.append(time.process_time() - cpu_start)
            if device.startswith("cuda"):
                kernel_ms.append(sum(r.elapsed for r in wp.timing_end() if "_map_kernel" in r.name))
        middle = image[pixels // 4: 3 * pixels // 4, pixels // 4: 3 * pixels // 4]
        expected = "column density" if column else "density"
        what = "projection" if column else "slice     "
        wall = statistics.median(times)
        line = f"  {what}: {wall:8.3f} s per map ({pixels * pixels / wall:.3g} pixels/s; " \
               f"process CPU time {statistics.median(cpu_times):.3f} s)"
        if kernel_ms:
            line += f", map kernel {statistics.median(kernel_ms):.1f} ms"
        print(f"{line}; {expected} over the middle {middle.mean():.4g} (unit mass in the unit cube: 1)")


PICTURES = [  # (file, run, kind, quantity, scale)
    ("collapse_projection.png", "collapse", "projection", "density", "log"),
    ("collapse_slice_speed.png", "collapse", "slice", "speed", "linear"),
    ("collapse_spheres.png", "collapse", "spheres", "density", "log"),
    ("collapse_volume.png", "collapse", "volume", "density", "log"),
    ("shock_profile.png", "shock", "profile", "density", "linear"),
]
SCENES = {"collapse": "scenes/pressureless_collapse.toml", "shock": "scenes/isothermal_shock.toml"}


def pictures(out: Path, device: str) -> None:
    from warpsph import Simulation
    from warpsph.render import render
    from warpsph.run_folder import RunFolder

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        last = {}
        for name, scene in SCENES.items():
            start = time.perf_counter()
            sim = Simulation.from_scene(ROOT / scene, device=device, out=Path(tmp) / name)
            sim.run(figure=False)
            last[name] = RunFolder(sim.out.path).snapshot_paths()[-1]
            print(f"{scene}: {sim.particles.count} particles, {sim.step_count} steps in "
                  f"{time.perf_counter() - start:.1f} s")
        for file, run, kind, quantity, scale in PICTURES:
            path = render(last[run], out / file, kind=kind, quantity=quantity, scale=scale, device=device)
            quantized(path)
            print(f"{path}: {path.stat().st_size / 1024:.0f} kB")


def quantized(path: Path) -> None:
    """The PNG reduced to 256 colours, dithered: smooth colour bars, small files."""
    from PIL import Image

    image = Image.open(path).convert("RGB")
    image.quantize(palette=image.quantize(256), dither=Image.Dither.FLOYDSTEINBERG).save(path, optimize=True)


def run_figure(run: Path, out: Path) -> None:
    import shutil

    from warpsph.analysis import make_figure
    from warpsph.run_folder import RunFolder

    source = make_figure(run) if RunFolder(run).snapshot_paths() else None
    if source is None or not source.is_file():
        raise ValueError(f"{run}: no run of an experiment with a figure, with its snapshots")
    from warpsph.config import load_scene

    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{load_scene(run / 'config.toml')['scene']['name']}.png"
    shutil.copyfile(source, target)
    quantized(target)
    print(f"{target}: {target.stat().st_size / 1024:.0f} kB, from {run}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="folder of the pictures (default docs/pictures)")
    ap.add_argument("--bench", action="store_true", help="time maps of random particles instead")
    ap.add_argument("--figure", type=Path, metavar="RUN", help="copy a run's experiment figure to OUT instead "
                                                                "(OUT: docs by default)")
    ap.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    ap.add_argument("--n", type=int, default=100_000, help="benchmark particles (default 100000)")
    ap.add_argument("--pixels", type=int, default=1024, help="benchmark map side in pixels (default 1024)")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls per map (default 3)")
    args = ap.parse_args()
    try:
        if args.bench:
            bench(args.device, args.n, args.pixels, args.repeats)
        elif args.figure is not None:
            run_figure(args.figure, args.out or ROOT / "docs")
        else:
            pictures(args.out or ROOT / "docs" / "pictures", args.device)
    except ValueError as e:  # a device that is not there
        print(f"make_pictures: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
