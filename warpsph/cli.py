"""The `warpsph` command: run | compare | render | export | info.

Exit status (README, "The command"): 0 success; 1 an internal error (a bug: a traceback);
2 bad input: a scene, snapshot, argument or run folder that cannot be used (one line on stderr,
nothing written); 3 a run that failed (non-finite values; snapshots already written are kept);
4 output that cannot be written (full disk, read-only; one line naming the file and what is
kept); 5 a run that stopped at run.max_steps before its end time; 130 interrupted; 141 the
reader of the output went away (`warpsph compare RUN | head`), quietly.
"""

import argparse
import os
import re
import sys
from pathlib import Path

from .config import ConfigError
from .files import OutputError

EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_OUTPUT, EXIT_MAX_STEPS, EXIT_INTERRUPTED, EXIT_PIPE = 2, 3, 4, 5, 130, 141
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """`text` with control characters (ESC sequences, carriage returns, ...) shown as escapes, not
    sent to the terminal; newlines and tabs are kept."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(text))


def say(text: str, stream=None) -> None:
    print(printable(text), file=stream or sys.stdout)


def particle_count(kinds: dict) -> str:
    """The particles by kind: '94 gas + 20 fixed particles', '2000 gas particles + 2 point masses'."""
    text = f"{kinds['gas']} gas" + (f" + {kinds['fixed']} fixed" if kinds["fixed"] else "") + " particles"
    points = kinds["point masses"]
    return text + (f" + {points} point mass{'es' if points > 1 else ''}" if points else "")


def launched_ranks() -> int:
    """The ranks of the MPI launch this process belongs to (MPICH's or Open MPI's mpiexec), 1 if none."""
    for name in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE"):
        if os.environ.get(name, "").isdigit():
            return int(os.environ[name])
    return 1


def _run(args) -> int:
    from .config import load_scene
    from .simulation import Simulation

    if launched_ranks() > 1:  # `mpiexec -n R warpsph run ...`: the domain split (warpsph/parallel)
        from .parallel.run import run_or_abort

        return run_or_abort(args)
    if args.restart:
        if args.scene:
            raise ConfigError("give either a scene file or --restart SNAPSHOT, not both")
        sim = Simulation.from_snapshot(args.restart, device=args.device, out=args.out, overwrite=args.overwrite)
    else:
        if not args.scene:
            raise ConfigError("a scene file is required (or --restart SNAPSHOT)")
        config = load_scene(args.scene)
        out = Path(args.out) if args.out is not None else Path("runs") / config["scene"]["name"]
        sim = Simulation(config, device=args.device, out=out, overwrite=args.overwrite)
    say(f"warpsph: {sim.config['scene']['name']}: {particle_count(sim.particle_kinds())} on {sim.device}, "
        f"{sim.config['run']['precision']}, to t = {sim.config['run']['end_time']:g} -> {sim.out.path}")
    sim.run(progress=not args.quiet)
    if not sim.finished:
        t, unit = sim.time, sim.units.factor("time")
        say(f"warpsph: stopped at run.max_steps = {sim.step_count} steps, at t = {t * unit:.6g} before the end time "
            f"{sim.config['run']['end_time']:g}; what was written is in {sim.out.path}", sys.stderr)
        return EXIT_MAX_STEPS
    blocks = sim.step.blocks
    steps = f"{sim.step_count} steps" if blocks is None else (
        f"{sim.step_count} blocks of individual time steps ({blocks.particle_steps} particle steps)")
    from .analysis import compare, has_comparison, has_figure

    written = "snapshots, diagnostics.csv and the figure are" if has_figure(sim.config) else \
        "snapshots and diagnostics.csv are"
    say(f"warpsph: done in {steps}; {written} in {sim.out.path}")

    if has_comparison(sim.config):
        try:
            say(compare(sim.out.path))
        except ConfigError as e:  # the run is done; only its comparison cannot be made
            say(f"warpsph: no comparison: {e}", sys.stderr)
    return 0


def _compare(args) -> int:
    from .analysis import compare

    say(compare(args.run))
    return 0


def _render(args) -> int:
    from . import runtime
    from .render import render

    if not Path(args.source).exists():
        raise ConfigError(f"{args.source}: no such snapshot or run folder")
    try:
        device = runtime.check_device(args.device)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    say(render(args.source, args.output, args.kind, args.quantity, args.axis, args.scale, args.pixels, args.fps,
               device))
    return 0


def _export(args) -> int:
    from .export import export

    if not Path(args.source).exists():
        raise ConfigError(f"{args.source}: no such snapshot or run folder")
    say(export(args.source, args.format, args.output))
    return 0


def _info(args) -> int:
    import warp as wp

    from . import __version__, runtime

    runtime.init_warp()
    say(f"warpsph {__version__}, warp {wp.config.version}")
    for device in wp.get_devices():
        say(f"  {device.alias}: {device.name}")
    say(f"default device: {runtime.default_device()}")
    return 0


def add_run_arguments(run: argparse.ArgumentParser) -> None:
    """The arguments of `warpsph run` (also those of the domain split's own entry, warpsph/parallel/run.py)."""
    run.add_argument("scene", nargs="?", help="scene file (TOML)")
    run.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's, else CUDA where present)")
    run.add_argument("--out", help="run folder (default runs/<scene name>)")
    run.add_argument("--restart", metavar="SNAPSHOT", help="continue the run that wrote SNAPSHOT")
    run.add_argument("--overwrite", action="store_true", help="replace a run already in the run folder")
    run.add_argument("--quiet", action="store_true", help="no progress bar")


def parser() -> argparse.ArgumentParser:
    from . import __version__

    top = argparse.ArgumentParser(prog="warpsph", description="SPH on NVIDIA Warp (Gingold & Monaghan 1982)")
    top.add_argument("--version", action="version", version=f"warpsph {__version__}")
    sub = top.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene file to its end time")
    add_run_arguments(run)
    run.set_defaults(func=_run)
    compare = sub.add_parser("compare", help="compare a run with its exact or reference solution")
    compare.add_argument("run", help="run folder")
    compare.set_defaults(func=_compare)
    render = sub.add_parser("render", help="pictures of a snapshot, or of a run: a PNG per snapshot or a movie")
    render.add_argument("source", help="a snapshot (.h5) or a run folder")
    render.add_argument("-o", "--output", help="PNG for a snapshot (default: beside it); for a run folder a folder "
                        "for one PNG per snapshot (default RUN/pictures) or a movie, .gif or .mp4")
    render.add_argument("--kind", default="auto", help="projection, slice, volume (3D), profile (1D, 2D), points, "
                        "spheres; auto (default): profile in 1D, slice in 2D, projection in 3D")
    render.add_argument("--quantity", default="density", help="density, pressure, speed or smoothing_length")
    render.add_argument("--axis", default="z", help="line of sight or slice normal: x, y or z (default z)")
    render.add_argument("--scale", default="auto", help="colour scale: log, linear or auto (default: log for "
                        "density and pressure where the particles' values span a factor 10)")
    render.add_argument("--pixels", type=int, default=512, help="map pixels along the longer side (default 512)")
    render.add_argument("--fps", type=float, default=4.0, help="movie frames per second (default 4)")
    render.add_argument("--device", default="auto", help="where maps are computed: cpu, cuda or cuda:N "
                        "(default: CUDA where present)")
    render.set_defaults(func=_render)
    export = sub.add_parser("export", help="a snapshot or a run in the layout of SWIFT, Gadget, VTK or XDMF (ParaView)")
    export.add_argument("source", help="a snapshot (.h5) or a run folder")
    export.add_argument("--format", required=True, help="swift (swiftsimio and yt), gadget (Gadget-2 HDF5, yt), vtk "
                        "(.vtp per snapshot; a .pvd series for a run) or xdmf (.xmf over the snapshot's own "
                        "arrays; a series.xmf for a run)")
    export.add_argument("-o", "--output", help="the file for a snapshot (default: beside it), the folder for a "
                        "run (default RUN/export_FORMAT)")
    export.set_defaults(func=_export)
    info = sub.add_parser("info", help="versions and devices")
    info.set_defaults(func=_info)
    return top


def _error(text: str, status: int) -> int:
    say(f"warpsph: error: {' '.join(str(text).split())}", sys.stderr)
    return status


def main(argv=None) -> int:
    """Run one command; every error a user can cause is one line on stderr and an exit status
    (the module's docstring), never a traceback."""
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as e:
        return _error(e, EXIT_BAD_INPUT)
    except OutputError as e:
        return _error(e, EXIT_OUTPUT)
    except KeyboardInterrupt:
        say("warpsph: interrupted; snapshots written so far are kept", sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing more to flush at exit
        return EXIT_PIPE
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        return _error(f"{where}{e.strerror or e}", EXIT_BAD_INPUT)
    except MemoryError:
        return _error("out of memory; allowed: a smaller run", EXIT_BAD_INPUT)
    except Exception as e:
        from .simulation import SimulationError

        if isinstance(e, SimulationError):
            return _error(e, EXIT_RUN_FAILED)
        raise


if __name__ == "__main__":
    sys.exit(main())
