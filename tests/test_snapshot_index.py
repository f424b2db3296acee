"""Index snapshots (warpsph/snapshot_index.py): a split run's snapshot as one file per rank and an
index of HDF5 virtual datasets over them, written here in one process from a run's state cut into
rank blocks (the split's own writing is tested under mpiexec in test_parallel.py)."""

from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import SCENES
from warpsph.config import ConfigError
from warpsph.io import index_image, load_snapshot, rank_file_image, snapshot_image
from warpsph.simulation import Simulation
from warpsph.snapshot_index import rank_file_name, rank_folder_name



def write_index(folder: Path, sim: Simulation, name: str = "snap_00000.h5") -> Path:
    """The state of `sim` written as an index snapshot `name` over three rank files (the memory
    order cut into consecutive blocks, the middle rank's empty); the index's path."""
    state = sim.state()
    counts = (len(state["id"]) // 3, 0, len(state["id"]) - len(state["id"]) // 3)
    ranks = folder / rank_folder_name(name)
    ranks.mkdir(parents=True)
    first = 0
    for rank, count in enumerate(counts):
        rows = {k: v[first:first + count] for k, v in state.items()}
        image = rank_file_image(rows, first, rank, len(counts), name, sim.time, sim.step_count, sim.config, sim.units)
        (ranks / rank_file_name(rank)).write_bytes(image)
        first += count
    template = {k: v[:0] for k, v in state.items()}
    index = folder / name
    index.write_bytes(index_image(template, list(counts), sim.time, sim.step_count, sim.config,
                                  sim.snapshot_integrator(), sim.units, ranks.name))
    return index


@pytest.fixture(scope="module", params=["isothermal_shock", "isothermal_collapse_400"])
def written(request, tmp_path_factory) -> tuple[Path, Path]:
    """A scene's initial state as an ordinary snapshot and as an index over three rank files
    (the shock in code units; the collapse in SI, with its /restart arrays in code units)."""
    sim = Simulation.from_scene(SCENES / f"{request.param}.toml", device="cpu")
    folder = tmp_path_factory.mktemp(request.param)
    one = folder / "one.h5"
    one.write_bytes(snapshot_image(sim.state(), sim.time, sim.step_count, sim.config, sim.snapshot_integrator(),
                                   sim.units))
    return one, write_index(folder / "split", sim)


def test_an_index_reads_back_as_the_ordinary_snapshot(written):
    """load_snapshot gives the index's rows sorted by id: every /particles and /restart array, the
    integrator state, the time and the configuration equal the one-file snapshot's bit for bit."""
    one, index = written
    a, b = load_snapshot(index), load_snapshot(one)
    assert (a.time, a.step, a.config) == (b.time, b.step, b.config)
    assert a.integrator == b.integrator
    assert a.particles.keys() == b.particles.keys() and a.restart.keys() == b.restart.keys()
    for arrays, reference in ((a.particles, b.particles), (a.restart, b.restart)):
        for name in reference:
            assert np.array_equal(arrays[name], reference[name]), name


def test_a_plain_hdf5_reader_sees_the_rows_from_any_directory(written, tmp_path, monkeypatch):
    """h5py alone (as yt, swiftsimio or ParaView read it), from another working directory: the
    index's datasets hold every row of the rank files (none of the fill values), in rank order."""
    one, index = written
    monkeypatch.chdir(tmp_path)
    with h5py.File(index, "r") as f, h5py.File(one, "r") as g:
        order = np.argsort(f["particles/id"][...], kind="stable")
        for name in ("position", "density", "mass", "id"):
            assert np.array_equal(f["particles"][name][...][order], g["particles"][name][...]), name
        assert f["particles/position"].attrs["units"] == g["particles/position"].attrs["units"]


def test_a_missing_rank_file_is_one_line_naming_it(written, tmp_path):
    """Deleting a rank file: load_snapshot refuses the index (HDF5 itself would fill the rows with
    NaN and -1 silently), naming the file and its rows."""
    _, index = written
    copy = tmp_path / "copy"
    copy.mkdir()
    folder = index.parent / rank_folder_name(index.name)
    (copy / folder.name).mkdir()
    for path in folder.iterdir():
        if path.name != rank_file_name(2):
            (copy / folder.name / path.name).write_bytes(path.read_bytes())
    (copy / index.name).write_bytes(index.read_bytes())
    with pytest.raises(ConfigError, match=r"rank file snap_00000.ranks/rank_0002.h5 is missing \(rows \d+ \.\.\. "
                                          r"\d+\)"):
        load_snapshot(copy / index.name)


def test_a_rank_file_from_another_step_is_refused(tmp_path):
    """A rank file left by another output time, and a rank file given as the snapshot."""
    sim = Simulation.from_scene(SCENES / "isothermal_shock.toml", device="cpu")
    index = write_index(tmp_path, sim)
    stale = tmp_path / rank_folder_name(index.name) / rank_file_name(0)
    with h5py.File(stale, "r+") as f:
        f.attrs["step"] = 7
    with pytest.raises(ConfigError, match="rank_0000.h5: attribute step = 7 where the index reads 0"):
        load_snapshot(index)
    with pytest.raises(ConfigError, match="a rank file of a split run's snapshot; allowed: the snapshot"):
        load_snapshot(stale)
