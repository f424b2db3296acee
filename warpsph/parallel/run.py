"""The run driver of the domain split, and its command.

    mpiexec -n 3 python -m warpsph.parallel.run SCENE --out RUN [--balance time|count] [--buffers host|device]
                                                [--snapshot-files one|ranks]
    mpiexec -n 2 python -m warpsph.parallel.run --restart RUN/snapshots/snap_00004.h5
    mpiexec -n 3 warpsph run SCENE --out RUN     (the same: `warpsph run` under an MPI launcher)

`RankSimulation` is a Simulation whose step is a RankStep (rank_step.py). Every rank builds (or
reads) the initial particles, takes a slice of them and the first re-share balances them; rank 0
alone holds the run folder and writes the log. A snapshot is by default gathered to rank 0 at its
output time and written in the format of one-rank runs (one file per output time, rows in id
order), rank 0 then holding the whole set; with `--snapshot-files ranks` each rank writes its own
particles into a file of its own and rank 0 a small index over them (warpsph.snapshot_index),
which reads as the snapshot. Either kind restarts on any number of ranks, or on one. Every rank
still builds (or reads) the whole initial set.

Errors: bad input (the scene, the folder, a setting the split does not support) is found on every
rank alike and is one line from rank 0, exit status 2, as `warpsph run`; a failed run (non-finite
values) likewise, status 3, the snapshots so far kept; a snapshot's file that cannot be written
(on any rank) likewise, status 4. An error on one rank alone (any other
exception) prints one line naming the rank and ends every rank at once (MPI Abort, the launcher's
own message suppressed), the snapshots written so far kept.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp
from mpi4py import MPI

from .. import runtime
from ..cli import EXIT_BAD_INPUT, EXIT_MAX_STEPS, EXIT_OUTPUT, EXIT_RUN_FAILED, add_run_arguments, particle_count, say
from ..config import ConfigError, load_scene
from ..kernels import kernel_spec
from ..neighbors import NeighbourGrid
from ..files import OutputError, write_atomic
from ..io import index_image, load_snapshot, rank_file_image
from ..simulation import Simulation, SimulationError, snapshot_folder
from ..sinks import may_join
from ..snapshot_index import rank_file_name
from .halo import BUFFERS
from .rank_step import BALANCES, RankStep

SNAPSHOT_FILES = ("one", "ranks")  # a snapshot gathered into one file, or a file a rank and an index
ABORT_PAUSE = 1.0  # s between a failing rank's line and the Abort: without it a loaded machine lost the line


def split_blocker(config: dict) -> str | None:
    """Why the split cannot run this configuration (None if it can)."""
    if config["smoothing_length"]["grad_h_terms"]:
        return "[smoothing_length] grad_h_terms are not split; allowed: false"
    if config["run"]["time_steps"] == "individual":
        return "[run] time_steps 'individual' is not split; allowed: 'global'"
    if config["sinks"]["accretion_radius"] > 0.0 and config["gravity"]["method"] == "tree":
        return "[sinks] are split with gravity by the direct sum only; allowed: [gravity] method = 'direct'"
    return None


class RankFolder:
    """Rank 0's run folder as the other ranks see it: they write nothing."""

    claimed = True

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


class RankSimulation(Simulation):
    """A Simulation over the ranks of `comm` (default: every rank of the launch)."""

    def __init__(self, config: dict, device=None, out=None, snapshot=None, overwrite: bool = False, comm=None,
                 balance: str = "time", buffers: str = "host", snapshot_files: str = "one"):
        self.comm = MPI.COMM_WORLD if comm is None else comm
        self.balance, self.buffers, self.snapshot_files = balance, buffers, snapshot_files
        error = None
        try:
            blocker = split_blocker(config)
            if blocker is not None:
                raise ConfigError(f"{blocker}, or this scene on one rank")
            if balance not in BALANCES:
                raise ConfigError(f"balance {balance!r} is not allowed; allowed: {', '.join(BALANCES)}")
            if buffers not in BUFFERS:
                raise ConfigError(f"buffers {buffers!r} is not allowed; allowed: {', '.join(BUFFERS)}")
            if snapshot_files not in SNAPSHOT_FILES:
                raise ConfigError(f"snapshot files {snapshot_files!r} are not allowed; allowed: "
                                  f"{', '.join(SNAPSHOT_FILES)}")
            local_rank = self.comm.Split_type(MPI.COMM_TYPE_SHARED).rank
            runtime.init_warp()
            device = runtime.device_of_rank(device if device is not None else config["run"]["device"], local_rank,
                                            wp.get_cuda_device_count())
            super().__init__(config, device, out, snapshot, overwrite)
        except ConfigError as e:
            error = str(e)
        errors = [e for e in self.comm.allgather(error) if e]
        if errors:
            if error is None and getattr(self, "out", None) is not None:
                self.out.release(discard=True)
            raise ConfigError(errors[0])
        self.particles = None  # every rank's own share is self.step.particles

    def claim(self, out, snapshot, overwrite: bool) -> None:
        """Rank 0 takes the run folder; the others agree on its outcome and write nothing."""
        error = None
        if self.comm.rank == 0:
            try:
                super().claim(out, snapshot, overwrite)
            except ConfigError as e:
                error = str(e)
        error = self.comm.bcast(error)
        if error is not None:
            raise ConfigError(error)
        if self.comm.rank != 0:
            self.out, self.continuing = (None if out is None else RankFolder()), False

    def make_step(self, code, particles, domain, integ, time, steps, grid_shape, grid_radius):
        """A RankStep over this rank's slice of the whole set, with the whole set's grid shape (a
        new run's viscosity alpha set as a one-rank Step sets it)."""
        points = particles.count - particles.gas_count
        if points and code["gravity"]["method"] == "tree":
            raise ConfigError("point masses are split with gravity by the direct sum only; allowed: [gravity] "
                              "method = 'direct', or this scene on one rank")
        if points and self.snapshot_files == "ranks":
            raise ConfigError("point masses are written in one snapshot file only; allowed: snapshot files "
                              "'one', or this scene on one rank")
        fresh = grid_shape is None
        if grid_shape is None:
            sph, run = code["sph"], code["run"]
            domain.wrap(particles.position)
            radius = kernel_spec(sph["kernel"], sph["dimension"], sph["gaussian_cutoff"]).q_max * float(
                np.max(particles.smoothing_length.numpy()))
            grid_shape = NeighbourGrid(particles.position, sph["dimension"], radius, None, particles.gas_count,
                                       run["cells_per_radius"], domain).shape
        n, ranks, rank = particles.gas_count, self.comm.size, self.comm.rank
        first, last = rank * n // ranks, (rank + 1) * n // ranks
        arrays = particles.numpy()
        owned = {name: values[first:last] for name, values in arrays.items()}
        kept = {name: values[n:] for name, values in arrays.items()}  # every rank holds the point masses
        if fresh and particles.evolves_energy:
            owned["alpha"][:] = code["viscosity"]["alpha"]
        return RankStep(self.comm, code, domain, owned, integ, time, steps, grid_shape, grid_radius, self.balance,
                        self.buffers, kept)

    def _step_graph(self, setting: str):
        if setting == "on":
            raise ConfigError("[run] graph = 'on' cannot be used by a split run; allowed: 'auto' or 'off'")
        return None

    def particle_kinds(self) -> dict:
        p, owned = self.step.particles, self.step.owned
        fixed = self.comm.allreduce(int(np.count_nonzero(p.fixed.numpy()[:owned])))
        return {"gas": self.comm.allreduce(owned) - fixed, "fixed": fixed,
                "point masses": p.count - p.gas_count}  # every rank's: the same

    def state(self, potential: bool = False) -> dict | None:
        """Every rank's owned particles gathered on rank 0 (rank order, then each rank's order), the
        point masses (rank 0's) last, with v^n (and with `potential` each row's potential); None on
        the other ranks. Collective."""
        (owned, points), (owned_rates, point_rates) = self.step.rows(potential), self.step.rates()
        parts = self.comm.gather((owned, owned_rates), root=0)
        if parts is None:
            return None
        parts.append((points, point_rates))
        arrays = {name: np.concatenate([part[name] for part, _rates in parts]) for name in parts[0][0]}
        points = len(parts[-1][0]["id"])
        arrays["point_mass"] = (np.arange(len(arrays["id"])) >= len(arrays["id"]) - points).astype(np.int32)
        rates = None if parts[0][1] is None else np.concatenate([r for _part, r in parts])
        self.step.synchronise(arrays, rates)
        return arrays

    def accrete(self, diag: dict) -> dict:
        """The sinks' joins (Simulation.accrete) over the whole set: where a join may come (each
        rank's owned gas asked, sinks.may_join), rank 0 gathers every rank's rows and plans the
        joins; where there are any, every rank makes the run afresh from the joined rows it sends,
        and takes its share of them. Collective."""
        if not self.comm.allreduce(may_join(self.step.particles, self.step.owned, self.sinks), op=MPI.LOR):
            return diag
        state = self.state(potential=True)
        joined = self.comm.bcast(self.joins(state) if state is not None else None)
        if joined is None:
            return diag
        diag = self.rebuilt(joined, diag)
        self.particles = None  # every rank's own share is self.step.particles
        return diag

    def snapshot_image(self) -> bytes:
        """The snapshot's bytes on rank 0 (b"" elsewhere). Collective."""
        if self.comm.rank == 0:
            return super().snapshot_image()
        self.state()
        return b""

    def write_snapshot(self, index: int) -> None:
        """Snapshot `index`: gathered into one file by rank 0 (`snapshot_files` "one"), or each
        rank's owned particles into a file of its own, then rank 0's index over them ("ranks";
        warpsph.snapshot_index). Collective: a write that fails on any rank raises its OutputError
        on every rank, the snapshots before kept."""
        if self.snapshot_files == "one":
            return super().write_snapshot(index)
        comm = self.comm
        folder, name = self._together(lambda: (self.out.start_rank_files(index), self.out.snapshot_path(index).name),
                                      root_only=True)
        arrays, rates = self.step.rows()[0], self.step.rates()[0]
        arrays["point_mass"] = np.zeros(len(arrays["id"]), np.int32)
        self.step.synchronise(arrays, rates)
        counts = comm.allgather(len(arrays["id"]))
        image = rank_file_image(arrays, sum(counts[:comm.rank]), comm.rank, comm.size, name, self.time,
                                self.step_count, self.config, self.units)
        self._together(lambda: write_atomic(folder / rank_file_name(comm.rank), image))
        template = {k: v[:0] for k, v in arrays.items()}
        self._together(lambda: self.out.write_snapshot_file(index, index_image(
            template, counts, self.time, self.step_count, self.config, self.snapshot_integrator(), self.units,
            folder.name)), root_only=True)

    def _together(self, action, root_only: bool = False):
        """`action()` on every rank, or on rank 0 alone (`root_only`: what it returns then sent to
        every rank); an OutputError on any rank raised on every rank (the lowest failing rank's)."""
        error = value = None
        if not root_only or self.comm.rank == 0:
            try:
                value = action()
            except OutputError as e:
                error = str(e)
        errors = [e for e in self.comm.allgather(error) if e]
        if errors:
            raise OutputError(errors[0])
        return self.comm.bcast(value) if root_only else value

    def run(self, progress: bool = False, figure: bool = True) -> dict:
        first = self.comm.rank == 0
        return super().run(progress and first, figure and first)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="python -m warpsph.parallel.run",
                                  description="a scene run split over the ranks of an MPI launch (any number of "
                                              "ranks may continue a snapshot)")
    add_run_arguments(top)
    top.add_argument("--balance", default="time", help="cost of a particle in the balance: time (measured, the "
                     "default) or count")
    top.add_argument("--buffers", default="host", help="what the ghost exchange hands to MPI: host (host memory; "
                     "pinned buffers on a GPU; the default) or device (the GPU's arrays, for a CUDA-aware MPI)")
    top.add_argument("--snapshot-files", default="one", help="one (each snapshot gathered on rank 0 into one file, "
                     "the default) or ranks (each rank writes its particles into a file of its own, rank 0 an index "
                     "file over them that reads as the snapshot)")
    return top


def split_options(args) -> dict:
    """The split's own options of `args` (their defaults where `warpsph run` gave the arguments)."""
    return {"balance": getattr(args, "balance", "time"), "buffers": getattr(args, "buffers", "host"),
            "snapshot_files": getattr(args, "snapshot_files", "one")}


def run_split(args) -> int:
    """`warpsph run` over the ranks (the arguments of `parser`); the exit status."""
    comm = MPI.COMM_WORLD
    first = comm.rank == 0
    try:
        if args.restart:
            if args.scene:
                raise ConfigError("give either a scene file or --restart SNAPSHOT, not both")
            snap = load_snapshot(args.restart)
            out = snapshot_folder(args.restart) if args.out is None else args.out
            sim = RankSimulation(snap.config, args.device, out, snap, args.overwrite,
                                 **split_options(args))
        else:
            if not args.scene:
                raise ConfigError("a scene file is required (or --restart SNAPSHOT)")
            config = load_scene(args.scene)
            out = Path(args.out) if args.out is not None else Path("runs") / config["scene"]["name"]
            sim = RankSimulation(config, device=args.device, out=out, overwrite=args.overwrite,
                                 **split_options(args))
    except ConfigError as e:
        if first:
            say(f"warpsph: error: {' '.join(str(e).split())}", sys.stderr)
        return EXIT_BAD_INPUT
    kinds = sim.particle_kinds()
    devices = ", ".join(dict.fromkeys(comm.allgather(sim.device)))  # each rank's card where there are several
    if first:
        say(f"warpsph: {sim.config['scene']['name']}: {particle_count(kinds)} on {comm.size} ranks ({devices}), "
            f"{sim.config['run']['precision']}, to t = {sim.config['run']['end_time']:g} -> {sim.out.path}")
    try:
        sim.run(progress=not args.quiet)
    except SimulationError as e:  # found from the global sums: every rank raises it alike
        if first:
            say(f"warpsph: error: {' '.join(str(e).split())}", sys.stderr)
        return EXIT_RUN_FAILED
    except OutputError as e:  # a snapshot's files that could not be written: raised on every rank alike
        if first:
            say(f"warpsph: error: {' '.join(str(e).split())}", sys.stderr)
        return EXIT_OUTPUT
    if not sim.finished:
        if first:
            say(f"warpsph: stopped at run.max_steps = {sim.step_count} steps; what was written is in {sim.out.path}",
                sys.stderr)
        return EXIT_MAX_STEPS
    if first:
        say(f"warpsph: done in {sim.step_count} steps on {comm.size} ranks; snapshots and diagnostics.csv are in "
            f"{sim.out.path}")
    return 0


def abort(error: BaseException) -> None:
    """One line naming this rank and the error, then every rank ended (MPI Abort)."""
    comm = MPI.COMM_WORLD
    say(f"warpsph: error on rank {comm.rank} of {comm.size}: {type(error).__name__}: "
        f"{' '.join(str(error).split())}; the run is ended, snapshots written so far are kept", sys.stderr)
    sys.stderr.flush()
    time.sleep(ABORT_PAUSE)  # the launcher forwards the line before it ends the ranks
    os.dup2(os.open(os.devnull, os.O_WRONLY), 2)  # the MPI library's own abort message
    comm.Abort(1)


def run_or_abort(args) -> int:
    """run_split, any error of one rank ending every rank (abort)."""
    try:
        return run_split(args)
    except Exception as e:  # noqa: BLE001 (any error of one rank ends them all)
        abort(e)
        return 1


def main(argv=None) -> int:
    return run_or_abort(parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
