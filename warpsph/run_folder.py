"""A run folder: the resolved configuration, the per-step log, snapshots and figures.

    RUN/config.toml          the resolved configuration (a scene file that reproduces the run)
    RUN/origin.toml          (a run restarted into a new folder) the snapshot it continued and the
                             initial snapshot of the run it came from, for `warpsph compare`
    RUN/diagnostics.csv      one row per step: step, time, dt, h_max and the sums of diagnostics.py
    RUN/snapshots/snap_KKKKK.h5   snapshot K, at time min(K * output_interval, end_time)
    RUN/snapshots/snap_KKKKK.ranks/rank_RRRR.h5   (a split run on more than one rank) rank R's
                             particles of snapshot K, whose file is then their index
                             (warpsph.snapshot_index)
    RUN/<figure>.png         the experiment's figure, where it has one
    RUN/.lock                held (fcntl lock) by the run writing the folder

A run claims its folder before any work: it takes the lock (a second run or restart into the
folder is refused at once), then accepts the folder only if it is new or empty, holds a run that
`overwrite` replaces (its snapshots, log, origin and figure are removed first, nothing else), or
is the folder of the snapshot it continues. The log is written row by row and flushed, and synced
to disk with each snapshot, so a crash keeps every row up to the last snapshot.
"""

import csv
import fcntl
import os
from pathlib import Path

from .config import ConfigError, to_toml
from .experiments import figure_files
from .files import OutputError, fsync_directory, read_bounded, temporary_name, write_atomic
from .snapshot_index import rank_folder_name

LOG_NAME = "diagnostics.csv"
ORIGIN_NAME = "origin.toml"
LOCK_NAME = ".lock"
ORIGIN_LIMIT = 64 * 1024  # bytes of origin.toml read


class RunFolder:
    def __init__(self, path):
        self.path = Path(path)
        self.snapshots = self.path / "snapshots"
        self._lock = None
        self._created = False
        self._log = None

    @property
    def claimed(self) -> bool:
        """Whether this object holds the folder's lock."""
        return self._lock is not None

    def holds_run(self) -> bool:
        return (self.path / "config.toml").exists()

    # ---- claiming --------------------------------------------------------------------------
    def claim(self, overwrite: bool = False, continuing: bool = False) -> None:
        """Take the folder for one run (see the module's docstring); `continuing`: a restart into
        the folder of its own snapshot. Anything else is a ConfigError, with nothing written (a
        folder that cannot be one is refused before its lock is taken, unless a lock file is
        there, as while a run writes its first files; and always again once the lock is held)."""
        if not (self.path / LOCK_NAME).exists():
            self._refuse_foreign(continuing)
        self._created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._take_lock()
        except OSError as e:
            self.release(discard=True)
            raise ConfigError(f"{self.path}: cannot use as a run folder ({e.strerror or e})") from None
        try:
            self._refuse_foreign(continuing)
        except ConfigError:
            self.release(discard=True)
            raise
        if continuing:
            return
        if self.holds_run():
            if not overwrite:
                self.release()
                raise ConfigError(f"{self.path} already holds a run; choose another --out or pass --overwrite")
            try:
                self.clear()
            except ConfigError:
                self.release()
                raise

    def _refuse_foreign(self, continuing: bool) -> None:
        """ConfigError for an existing folder that holds no run where one is needed (a restart in
        place) or that holds other things (anything but the lock and an empty snapshots/)."""
        if not self.path.is_dir() or self.holds_run():
            return
        if continuing:
            raise ConfigError(f"{self.path}: holds no run (no config.toml) to continue; allowed: a snapshot in "
                              f"RUN/snapshots/ of a run folder, or --out NEW")
        others = [p.name for p in self.path.iterdir() if p.name != LOCK_NAME and not
                  (p == self.snapshots and p.is_dir() and not any(p.iterdir()))]
        if others:
            raise ConfigError(f"{self.path}: not empty and holds no run (no config.toml; it has {others[0]!r}); "
                              f"allowed: a new or empty folder, or a run folder")

    def _take_lock(self) -> None:
        """Hold an exclusive lock on RUN/.lock, or raise ConfigError if another run holds it."""
        lock = self.path / LOCK_NAME
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip()
                os.close(fd)
                pid = f" (pid {holder})" if holder.isdigit() else ""
                raise ConfigError(f"{self.path}: in use by another warpsph run{pid}; wait for it or choose "
                                  f"another --out") from None
            try:  # the file may have been removed by its last holder between open and lock: retry
                if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        self._lock = fd
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())

    def release(self, discard: bool = False) -> None:
        """Give the folder up; `discard`: also remove the folder if this claim created it and it
        holds nothing but the lock (a run that failed before any work)."""
        self.close_log()
        if self._lock is not None:
            try:
                (self.path / LOCK_NAME).unlink()
            except OSError:
                pass
            os.close(self._lock)
            self._lock = None
        if discard and self._created:
            for folder in (self.snapshots, self.path):
                try:
                    folder.rmdir()
                except OSError:
                    pass

    def clear(self) -> None:
        """Remove the run's own files: snapshots (with their rank files), log, origin,
        configuration and figure (any experiment's, warpsph/experiments.py)."""
        names = [self.path / n for n in ("config.toml", LOG_NAME, ORIGIN_NAME, *figure_files())]
        names += self.snapshot_paths()
        if self.snapshots.is_dir():
            names += [p for p in self.snapshots.iterdir() if p.name.endswith(".partial")]
        try:
            for path in names:
                path.unlink(missing_ok=True)
            for folder in self.snapshots.glob("snap_*.ranks"):
                _remove_rank_folder(folder)
        except OSError as e:
            raise ConfigError(f"{e.filename}: cannot remove the old run's file ({e.strerror or e})") from None

    # ---- writing ---------------------------------------------------------------------------
    def kept(self) -> str:
        """What a failed write leaves: the snapshots in the folder."""
        try:
            paths = self.snapshot_paths()
        except OSError:
            paths = []
        if not paths:
            return "no snapshots are kept"
        if len(paths) == 1:
            return f"{paths[0].name} is kept"
        return f"snapshots {paths[0].name} ... {paths[-1].name} are kept"

    def create(self, config: dict, origin: dict | None = None) -> None:
        """Write the configuration (and where a restarted run came from) into the claimed folder."""
        try:
            self.snapshots.mkdir(exist_ok=True)
        except OSError as e:
            raise OutputError(f"{self.snapshots}: cannot create ({e.strerror or e})") from None
        if origin is not None:
            write_atomic(self.path / ORIGIN_NAME, to_toml({"origin": origin}).encode(), self.kept)
        write_atomic(self.path / "config.toml", to_toml(config).encode(), self.kept)

    def snapshot_path(self, index: int) -> Path:
        return self.snapshots / f"snap_{index:05d}.h5"

    def snapshot_paths(self) -> list[Path]:
        return sorted(self.snapshots.glob("snap_*.h5"))

    def written_snapshots(self) -> list[Path]:
        """The snapshots of this run folder, in order; a ConfigError if it holds none."""
        paths = self.snapshot_paths()
        if not paths:
            raise ConfigError(f"{self.path}: no snapshots (neither a snapshot nor a run folder)")
        return paths

    def rank_folder(self, index: int) -> Path:
        """The folder of snapshot `index`'s rank files (warpsph.snapshot_index)."""
        return self.snapshots / rank_folder_name(self.snapshot_path(index).name)

    def write_snapshot(self, index: int, image: bytes) -> None:
        """Write snapshot `index` (the bytes of its HDF5 file) and sync the log with it; rank files
        an earlier run left under its name (a restart in place) are removed after it."""
        self.write_snapshot_file(index, image)
        folder = self.rank_folder(index)
        if folder.is_dir():
            self._guard(f"snapshots/{folder.name}", lambda: _remove_rank_folder(folder))

    def start_rank_files(self, index: int) -> Path:
        """Make way for snapshot `index` as rank files and an index: what an earlier run left under
        its name removed, the index first (a crash then leaves no snapshot `index`, never an index
        over other rows), and its rank folder made empty; the folder."""
        folder = self.rank_folder(index)

        def clean():
            self.snapshot_path(index).unlink(missing_ok=True)
            if folder.is_dir():
                _remove_rank_folder(folder)
            folder.mkdir()
            fsync_directory(self.snapshots)
        self._guard(f"snapshots/{folder.name}", clean)
        return folder

    def write_snapshot_file(self, index: int, image: bytes) -> None:
        """Write snapshot `index`'s file (an ordinary snapshot's, or an index's over rank files
        already written) and sync the log with it."""
        write_atomic(self.snapshot_path(index), image, self.kept)
        self._guard(LOG_NAME, lambda: (self._log.flush(), os.fsync(self._log.fileno())) if self._log else None)

    def _guard(self, name: str, action):
        """Run `action`; an OSError becomes an OutputError naming RUN/name and what is kept."""
        try:
            return action()
        except OSError as e:
            raise OutputError(f"{self.path / name}: cannot write ({e.strerror or e}); {self.kept()}") from None

    def start_log(self, columns: list[str], keep_before_step: int | None = None) -> None:
        """Open the log; on a restart keep the rows of steps before `keep_before_step` (in order,
        complete rows only: a row cut short by a crash ends what is kept) and drop the rest. A log
        that lacks any of the rows up to that step is left as it is and the restart refused
        (ConfigError): continuing it would leave a gap."""
        log = self.path / LOG_NAME
        tmp = temporary_name(log)

        def rewrite():
            last = None
            with open(tmp, "w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(columns)
                if keep_before_step is not None and log.exists():
                    for row in _rows_before(log, len(columns), keep_before_step):
                        writer.writerow(row)
                        last = int(row[0])
            if keep_before_step and last != keep_before_step - 1:
                raise ConfigError(f"{log}: holds the steps before {keep_before_step} only up to "
                                  f"{'none' if last is None else last}; continuing it would leave a gap: "
                                  f"allowed: a restart into a new folder (--out)")
            os.replace(tmp, log)
            fsync_directory(self.path)
            return open(log, "a", newline="")

        try:
            self._log = self._guard(LOG_NAME, rewrite)
        finally:
            if tmp.exists():
                tmp.unlink()
        self._writer = csv.writer(self._log)

    def log(self, values: list) -> None:
        """Append one row and flush it."""
        self._guard(LOG_NAME, lambda: (self._writer.writerow([repr(v) for v in values]), self._log.flush()))

    def close_log(self) -> None:
        if self._log is not None:
            log, self._log = self._log, None
            try:
                log.close()
            except OSError:
                pass

    # ---- reading ---------------------------------------------------------------------------
    def origin(self) -> dict | None:
        """origin.toml's table (restart_of, initial_snapshot, step), or None for a run begun here."""
        from .config import tomllib

        path = self.path / ORIGIN_NAME
        if not path.exists():
            return None
        try:
            return tomllib.loads(read_bounded(path, ORIGIN_LIMIT, "origin file").decode())["origin"]
        except (UnicodeDecodeError, tomllib.TOMLDecodeError, KeyError, TypeError):
            raise ConfigError(f"{path}: not a warpsph origin file") from None

    def initial_snapshot(self) -> Path:
        """The snapshot of the run's initial state: this folder's first, or, for a run restarted
        into this folder, the one of the run it came from; a ConfigError says why there is none."""
        origin = self.origin()
        if origin is None:
            first = self.snapshot_path(0)
            if not first.exists():
                raise ConfigError(f"{self.path}: no initial snapshot ({first.name}); allowed: a run folder "
                                  f"whose run wrote its snapshots")
            return first
        initial = origin.get("initial_snapshot", "")
        if not initial or not Path(initial).is_file():
            raise ConfigError(f"{self.path}: a restart of {origin.get('restart_of', '?')}, whose initial snapshot "
                              f"{initial or '(unknown)'} is gone; comparing needs the initial state")
        return Path(initial)

    def origin_of_restart(self, snapshot_path) -> dict:
        """The origin table of a run restarted from `snapshot_path` (of this folder's run) into
        another folder: that snapshot and this run's initial snapshot ('' where there is none)."""
        try:
            initial = str(self.initial_snapshot().resolve())
        except ConfigError:
            initial = ""
        return {"restart_of": str(Path(snapshot_path).resolve()), "initial_snapshot": initial}


def _remove_rank_folder(folder: Path) -> None:
    """Remove a snapshot's rank folder: its files (rank files and half-written ones), then itself."""
    for path in folder.iterdir():
        path.unlink()
    folder.rmdir()


def save_figure(fig, path) -> None:
    """Write a matplotlib figure as a PNG into its run folder, atomically (warpsph.files)."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    write_atomic(path, buffer.getvalue(), RunFolder(Path(path).parent).kept)


def _rows_before(log: Path, width: int, step: int):
    """The complete rows of `log` of steps before `step`, while the steps increase one by one."""
    with open(log, newline="") as f:
        reader = csv.reader(f)
        next(reader, None)
        expected = None
        for row in reader:
            try:
                k = int(row[0]) if len(row) == width else None
            except ValueError:
                k = None
            if k is None or k >= step or (expected is not None and k != expected):
                return
            expected = k + 1
            yield row


def read_log(path) -> dict:
    """The diagnostics log of a run folder as columns of floats."""
    import numpy as np

    log = Path(path) / LOG_NAME
    try:
        with open(log, newline="") as f:
            rows = list(csv.reader(f))
        data = np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    except (OSError, ValueError, IndexError) as e:
        raise ConfigError(f"{log}: cannot read the run's log ({e})") from None
    return {name: data[:, k] for k, name in enumerate(rows[0])}
