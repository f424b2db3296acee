"""The independent runs of a parameter sweep, one after another here or side by side on Dask.

tools/tidal_sweep.py (a task per encounter) and tools/collapse_convergence.py (a task per particle
number) hand their runs to `Sweep.run`, which yields each task's `Outcome` as it finishes:

- `--jobs 1` without `--scheduler`: the tasks run one after another in this process (Dask is not
  imported), their output on the terminal.
- `--jobs J`: on a dask.distributed LocalCluster of min(J, tasks) worker processes of one thread
  each (Warp's CPU device runs a launch on one thread, so J free cores run J tasks side by side;
  a process each, so that the tasks share no Warp state), started for the sweep and closed when it
  ends, fails or is stopped (Ctrl-C, or SIGTERM, which is turned into SystemExit while the sweep
  runs), leaving no worker process; no memory limit on the workers, as in a plain process.
- `--scheduler ADDRESS`: on the Dask cluster of the scheduler at ADDRESS (`tcp://host:8786`, from
  `PYTHONPATH=CHECKOUT dask scheduler`, then `PYTHONPATH=CHECKOUT dask worker ADDRESS --nthreads 1`
  on each machine: the scheduler and the workers import this package, the tasks read the scenes
  and write their run folders at the same paths as here, a shared file system). Dask's workers run
  numpy's BLAS on one thread unless OPENBLAS_NUM_THREADS is set where `dask worker` starts, which
  changes the spherical clouds' runs in the last bits (BLAS_THREADS below): set it to the number
  of cores for the bits of a run here. The wait for the scheduler is Dask's
  `distributed.comm.timeouts.connect` (30 s; DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s). A
  stopped sweep cancels the tasks not yet started; a running task runs to its end on its worker
  (Dask cannot stop it).

On a worker a task's output (Python's stdout and stderr) goes to its log file where it has one,
with the traceback if it fails.

Each task is pinned to one device: task k runs on devices[k mod len(devices)], which it takes as
its `device` argument. The device goes with the task rather than as Dask worker resources because
every worker of one host sees every card: the task names its own, and --jobs stays the number of
tasks at once whatever the number of cards (seven encounters on one GPU, or four on each of two).
On a cluster whose workers each see one card (CUDA_VISIBLE_DEVICES), --devices cuda:0.

A task that fails gives one line naming the task, its device and the error (`Outcome.error`);
the other tasks go on, and their results are kept.
"""

import signal
import sys
import threading
import traceback
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator


# Dask caps these at one thread in its worker processes; the local workers keep this process's
# values instead, as a process of their own would, because a run's results depend on them in the
# last bits: numpy's matrix products (the quadrature of reference/free_fall.py's mean_density, which
# places the spherical clouds' particles) sum in another order on another number of OpenBLAS threads.
BLAS_THREADS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class SweepError(ValueError):
    """Options that cannot give a sweep (one line: what is wrong and what is allowed)."""


@dataclass(frozen=True)
class Task:
    """One independent run: `function(*args, device=DEVICE, **kwargs)`, called `name` in messages."""

    name: str
    function: Callable
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)
    log: Path | None = None  # where its output goes on a Dask worker (here: the terminal)


@dataclass(frozen=True)
class Outcome:
    """A finished task: its value, or `error`, one line; `at_once`, how many tasks could run at once."""

    task: Task
    device: str
    at_once: int
    value: Any = None
    error: str | None = None


def succeeded(outcomes: Iterator[Outcome], program: str, failures: list) -> Iterator[Outcome]:
    """The outcomes whose tasks succeeded, as they come; each failed one's error printed as one line
    (`program: error: ...`, standard error) and added to `failures`."""
    for outcome in outcomes:
        if outcome.error is None:
            yield outcome
            continue
        print(f"{program}: error: {outcome.error}", file=sys.stderr, flush=True)
        failures.append(outcome)


def add_options(parser, runs: str) -> None:
    """--jobs, --scheduler and --devices on a tool's parser; `runs` names its tasks ("encounters")."""
    parser.add_argument("--jobs", type=int, default=1,
                        help=f"{runs} run at once on a local Dask cluster, a worker process each (default 1: "
                             "one after another in this process; with --scheduler, the cluster's workers decide)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"send the {runs} to the Dask cluster of this scheduler (tcp://host:8786) instead")
    parser.add_argument("--devices", metavar="LIST",
                        help=f"Warp devices the {runs} take in turn, comma separated (cpu; cuda:0,cuda:1; "
                             "default: --device)")


def from_options(args, default_device: str) -> "Sweep":
    """The Sweep of a tool's parsed --jobs, --scheduler and --devices (or SweepError)."""
    from .runtime import check_device

    if args.jobs < 1:
        raise SweepError(f"--jobs {args.jobs}: allowed: 1 or more")
    if args.devices is None:
        return Sweep(args.jobs, args.scheduler, (default_device,))
    try:
        devices = tuple(check_device(name) for name in args.devices.split(","))
    except ValueError as error:
        raise SweepError(f"--devices {args.devices}: {error}") from None
    return Sweep(args.jobs, args.scheduler, devices)


@dataclass(frozen=True)
class Sweep:
    """How a sweep runs: `jobs` at once on a LocalCluster, or on the cluster of `scheduler`; the
    devices its tasks take in turn."""

    jobs: int = 1
    scheduler: str | None = None
    devices: tuple = ("cpu",)

    def in_process(self, count: int) -> bool:
        """Do `count` tasks run here, one after another (no Dask)?"""
        return self.scheduler is None and min(self.jobs, count) == 1

    @contextmanager
    def run(self, tasks: list[Task]) -> Iterator[Iterator[Outcome]]:
        """`with sweep.run(tasks) as outcomes:` each task's Outcome as it finishes, task k run on
        devices[k mod len(devices)]; a local cluster is closed when the `with` block is left,
        however it is left. Raises SweepError where no cluster can be had."""
        pinned = [(task, self.devices[k % len(self.devices)]) for k, task in enumerate(tasks)]
        if self.in_process(len(tasks)):
            yield _here(pinned)
            return
        with _term_as_exit(), self._client(len(pinned)) as client:
            yield _gathered(client, pinned)

    @contextmanager
    def _client(self, count: int):
        """A Dask client: of a LocalCluster of min(jobs, count) processes, or of the scheduler."""
        import logging

        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise SweepError(f"{'--scheduler' if self.scheduler else f'--jobs {self.jobs}'}: needs dask.distributed "
                             "(pip install distributed, or the package's [sweeps] extra)") from None
        if self.scheduler is not None:
            try:
                client = Client(self.scheduler, set_as_default=False)
            except (OSError, ValueError, TypeError) as error:
                raise SweepError(f"--scheduler {self.scheduler}: {first_line(error) or type(error).__name__}; allowed: "
                                 "the address of a running Dask scheduler (tcp://host:8786)") from None
            with client:
                yield client
            return
        try:
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{name}": None for name in BLAS_THREADS}):
                cluster = LocalCluster(n_workers=min(self.jobs, count), threads_per_worker=1, processes=True,
                                       memory_limit=0, dashboard_address=":0", silence_logs=logging.CRITICAL)
        except RuntimeError as error:
            raise SweepError(f"--jobs {self.jobs}: the local Dask cluster did not start ({error})") from None
        with cluster, Client(cluster, set_as_default=False) as client:
            yield client


def _here(pinned) -> Iterator[Outcome]:
    for task, device in pinned:
        try:
            value = task.function(*task.args, device=device, **task.kwargs)
        except Exception as error:
            yield Outcome(task, device, 1, error=failure(task, device, error))
        else:
            yield Outcome(task, device, 1, value=value)


def _gathered(client, pinned) -> Iterator[Outcome]:
    """Submit the tasks to the client's cluster; yield their Outcomes as they finish."""
    from distributed import as_completed

    at_once = min(len(pinned), sum(client.nthreads().values()) or 1)
    futures = {client.submit(in_worker, task.function, task.args, task.kwargs, device, task.log, pure=False):
               (task, device) for task, device in pinned}
    for future in as_completed(futures, loop=client.loop):
        task, device = futures[future]
        if future.status == "finished":
            yield Outcome(task, device, at_once, value=future.result())
        else:  # "error"; or "cancelled" or "lost", where the cluster dropped it
            error = future.exception() if future.status == "error" else RuntimeError(f"Dask: the task {future.status}")
            yield Outcome(task, device, at_once, error=failure(task, device, error))
        future.release()


def in_worker(function, args, kwargs, device, log):
    """A task on a Dask worker: its Python output into `log` (where given), with the traceback of a
    failure. The worker runs one task at a time (one thread), so the redirection is the task's own."""
    if log is None:
        return function(*args, device=device, **kwargs)
    with open(log, "w") as stream, redirect_stdout(stream), redirect_stderr(stream):
        try:
            return function(*args, device=device, **kwargs)
        except BaseException:
            traceback.print_exc()
            raise


def first_line(error: BaseException) -> str:
    """The first line of an error's message ("" where it has none)."""
    text = str(error).strip()
    return text.splitlines()[0] if text else ""


def failure(task: Task, device: str, error: BaseException) -> str:
    """The one line of a failed task: its name, device and error (and its log on a worker)."""
    message = ": ".join(filter(None, (type(error).__name__, first_line(error))))
    where = f" (its output: {task.log})" if task.log is not None else ""
    return f"{task.name} failed on {device}: {message}{where}"


@contextmanager
def _term_as_exit():
    """SIGTERM raises SystemExit(143) in the main thread while a cluster is up, so that the
    `finally` that closes it runs (the default action would end the process at once)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(143)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
