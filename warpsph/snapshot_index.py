"""An index snapshot: a split run's snapshot written as one file per rank and a small index.

    snapshots/snap_00008.h5               the index: a snapshot's attributes, /config and
                                          /integrator, every /particles and /restart array an
                                          HDF5 virtual dataset over the rank files
    snapshots/snap_00008.ranks/rank_0000.h5   rank 0's owned particles (its rows of every array),
    snapshots/snap_00008.ranks/rank_0001.h5   rank 1's, ...

The virtual datasets name their rank files relative to the index, so the run folder can be moved;
HDF5 itself joins the rows (rank 0's, then rank 1's, ...), so any reader of HDF5 (h5py, yt,
swiftsimio, ParaView) reads the index as the snapshot it stands for. The rows are in rank order,
each rank's in its own memory order: run_order is 0 ... N-1, and `id` says which particle a row
is (warpsph.io.load_snapshot sorts the rows by id).

HDF5 fills the rows of a missing rank file with the fill value, without an error: a reader that
does not check sees NaN (floats) and -1 (ids and flags) there. `check_index` checks what a
warpsph reader needs before anything is read: every virtual dataset maps whole rank files of one
folder beside the index, NAME.ranks/rank_KKKK.h5 (K = 0, 1, ...), onto consecutive rows; each of
those files is there, a rank file with nothing outside itself, with the rows, dtype and attributes
the index expects. Anything else is a ConfigError saying what is wrong.
"""

import re
from pathlib import Path

import h5py
import numpy as np

from .config import ConfigError

RANK_FILE_FORMAT = "warpsph-rank-file"
_FOLDER = re.compile(r"[^/\\%]+\.ranks")  # no HDF5 printf pattern (%b)
INDEX_GROUPS = ("particles", "restart")


def rank_folder_name(snapshot_name: str) -> str:
    """The folder of the rank files of snapshot `snapshot_name` (snap_00008.h5 -> snap_00008.ranks)."""
    return f"{snapshot_name.removesuffix('.h5')}.ranks"


def rank_file_name(rank: int) -> str:
    return f"rank_{rank:04d}.h5"


def index_fill(dtype) -> float | int:
    """What a reader that does not check sees in the rows of a missing rank file."""
    return np.nan if np.dtype(dtype).kind == "f" else -1


def _plain(value):
    """An HDF5 attribute as a plain Python value, for a message."""
    return value.item() if hasattr(value, "item") else value


def _rows(mapping, data) -> tuple[int, int]:
    """The rows [first, end) of `data` that one virtual mapping fills; a ConfigError unless it
    fills whole rows, a contiguous block of them."""
    space = mapping.vspace
    width = int(np.prod(data.shape[1:], dtype=np.int64))
    if space.get_select_type() == h5py.h5s.SEL_NONE:
        return -1, -1  # a rank that held no particle (placed by the caller)
    low, high = space.get_select_bounds()
    first, end = low[0], high[0] + 1
    whole = all(lo == 0 and hi == n - 1 for lo, hi, n in zip(low[1:], high[1:], data.shape[1:]))
    if not whole or space.get_select_npoints() != (end - first) * width:
        raise ConfigError(f"{data.name} maps {mapping.file_name} onto part of its rows; allowed: whole rows, one "
                          f"block a rank file")
    return first, end


def _layout(data) -> list[tuple[str, int, int]]:
    """The (rank file, first row, end row) of virtual dataset `data`, checked (module docstring)."""
    layout, end = [], 0
    for rank, mapping in enumerate(data.virtual_sources()):
        folder, _, name = mapping.file_name.partition("/")
        if not _FOLDER.fullmatch(folder) or name != rank_file_name(rank) or mapping.dset_name != data.name:
            raise ConfigError(f"{data.name} maps {mapping.file_name}:{mapping.dset_name}; allowed: "
                              f"NAME.ranks/{rank_file_name(rank)}:{data.name} (the rank files beside the index)")
        first, stop = _rows(mapping, data)
        if first == -1:
            first = stop = end
        if first != end:
            raise ConfigError(f"{data.name} maps {mapping.file_name} onto rows {first} ... where rank {rank}'s "
                              f"rows start at {end}; allowed: the ranks' rows one after another")
        layout.append((mapping.file_name, first, stop))
        end = stop
    if end != data.shape[0] or len({name.partition("/")[0] for name, _, _ in layout}) != 1:
        raise ConfigError(f"{data.name}: its rank files fill {end} of its {data.shape[0]} rows; allowed: every row "
                          f"from the rank files of one folder")
    return layout


def _check_rank_file(path: Path, shown: str, rows: tuple[int, int], datasets: list, attrs: dict) -> None:
    """One rank file against what the index expects of it; `shown`: its name as the index gives it."""
    from .snapshot_checks import check_layout

    first, end = rows
    if not path.is_file():
        raise ConfigError(f"its rank file {shown} is missing (rows {first} ... {end - 1}); allowed: the index with "
                          f"the folder of every rank's file beside it")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != RANK_FILE_FORMAT:
                raise ConfigError("not a warpsph rank file")
            check_layout(f, virtual=())
            expected = {"first_row": first, "rows": end - first, "time": attrs.get("time"), "step": attrs.get("step")}
            for key, value in expected.items():
                found = f.attrs.get(key)
                if found != value:
                    raise ConfigError(f"attribute {key} = {_plain(found)!r} where the index reads {_plain(value)!r}")
            for data in datasets:
                source = f.get(data.name)
                shape = (end - first, *data.shape[1:])
                if not isinstance(source, h5py.Dataset) or source.shape != shape or source.dtype != data.dtype:
                    found = ("nothing" if source is None else
                             f"{getattr(source, 'shape', '?')} {getattr(source, 'dtype', '')}")
                    raise ConfigError(f"{data.name} holds {found}; the index reads {shape} {data.dtype}")
    except ConfigError as e:
        raise ConfigError(f"its rank file {shown}: {e}") from None
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as e:
        raise ConfigError(f"its rank file {shown}: cannot read ({type(e).__name__}: {e})") from None


def check_index(f: h5py.File, folder: Path) -> bool:
    """Whether snapshot `f` (a file in `folder`) is an index; if it is, its virtual datasets and
    rank files checked (module docstring)."""
    datasets = [f[group][name] for group in INDEX_GROUPS if isinstance(f.get(group), h5py.Group)
                for name in f[group] if isinstance(f[group][name], h5py.Dataset)]
    virtual = [data for data in datasets if data.is_virtual]
    if not virtual:
        return False
    if len(virtual) != len(datasets):
        stored = next(data for data in datasets if not data.is_virtual)
        raise ConfigError(f"{stored.name} is stored in the file where {virtual[0].name} is virtual; allowed: every "
                          f"array in the file, or every array over the rank files (an index)")
    layout = _layout(virtual[0])
    for data in virtual[1:]:
        if _layout(data) != layout:
            raise ConfigError(f"{data.name} maps other rows or rank files than {virtual[0].name}; allowed: one layout")
    attrs = {"time": f.attrs.get("time"), "step": f.attrs.get("step")}
    for name, first, end in layout:
        _check_rank_file(folder / name, name, (first, end), virtual, attrs)
    return True
