"""Hostile snapshots are refused on load (restart, render, compare) with one line naming what is
wrong, as a bad scene file is; nothing in them is followed outside the file."""

import shutil

import h5py
import numpy as np
import pytest

from warpsph.cli import main
from warpsph.config import ConfigError
from warpsph.io import load_snapshot
from warpsph.run_folder import RunFolder
from warpsph.simulation import Simulation

from conftest import device, scene


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A short code-unit run (the shock) and a short SI run (the dust collapse)."""
    base = tmp_path_factory.mktemp("runs")
    shock = scene("isothermal_shock", **{"run.end_time": 3.0})
    Simulation(shock, device=device(), out=base / "shock").run(figure=False)
    cloud = {"initial.n_particles": 60, "run.end_time": 2e11, "run.output_interval": 1e11}
    Simulation(scene("pressureless_collapse_paper", **cloud), device=device(), out=base / "cloud").run(figure=False)
    tube = {"initial.n_left": 16, "initial.cross_section": 5, "initial.lattice": "close_packed",
            "domain.size": [2.0, 0.625, 0.625], "run.end_time": 0.002, "run.output_interval": 0.001}
    Simulation(scene("shock_tube", **tube), device=device(), out=base / "tube").run(figure=False)
    return base


def attr(group, key, value):
    def edit(f, tmp):
        f[group].attrs[key] = value
    return edit


def array(name, change):
    def edit(f, tmp):
        values = change(f[name][()])
        del f[name]
        f.create_dataset(name, data=values)
    return edit


def external_storage(f, tmp):
    n = len(f["particles/fixed"])
    del f["particles/fixed"]
    np.zeros(n, np.int32).tofile(tmp / "raw.bin")
    f.create_dataset("particles/fixed", shape=(n,), dtype=np.int32, external=[(str(tmp / "raw.bin"), 0, 4 * n)])


def external_link(f, tmp):
    with h5py.File(tmp / "other.h5", "w") as other:
        other.create_dataset("x", data=np.zeros(len(f["particles/fixed"]), np.int32))
    del f["particles/fixed"]
    f["particles/fixed"] = h5py.ExternalLink(str(tmp / "other.h5"), "x")


def soft_link(f, tmp):
    del f["particles/fixed"]
    f["particles/fixed"] = h5py.SoftLink("/particles/id")


def virtual_dataset(names=("particles/fixed",)):
    """Datasets `names` (every /particles dataset where None) replaced by virtual datasets (int32,
    N rows) over another file."""
    def edit(f, tmp):
        n = len(f["particles/fixed"])
        with h5py.File(tmp / "other.h5", "w") as other:
            other.create_dataset("x", data=np.zeros(n, np.int32))
        for name in names or [f"particles/{k}" for k in f["particles"]]:
            if name in f:
                del f[name]
            layout = h5py.VirtualLayout(shape=(n,), dtype=np.int32)
            layout[:] = h5py.VirtualSource(str(tmp / "other.h5"), "x", shape=(n,))
            f.create_virtual_dataset(name, layout)
    return edit


def declared_huge(f, tmp):
    """Every array declared for 5e8 particles, none written: HDF5 fills them on reading."""
    for name in list(f["particles"]):
        shape, dtype = f["particles"][name].shape, f["particles"][name].dtype
        del f["particles"][name]
        f["particles"].create_dataset(name, shape=(500_000_000, *shape[1:]), dtype=dtype, chunks=True)


def edited_config(old, new):
    def edit(f, tmp):
        assert old in f.attrs["config_toml"]
        f.attrs["config_toml"] = f.attrs["config_toml"].replace(old, new)
    return edit


SHOCK = {  # edit -> what the one-line error says
    "empty grid": (attr("integrator", "grid_shape", [0, 0, 0]), "grid_shape = [0, 0, 0]; allowed: 1 integers"),
    "grid beyond its cap": (attr("integrator", "grid_shape", [10**9, 1, 1]), "in 1 ... 1048576"),
    "negative output index": (attr("integrator", "next_output_index", -5), "next_output_index = -5"),
    "output index not its time": (attr("integrator", "next_output_index", 3), "not the time of output 2"),
    "negative time": (attr("integrator", "time_code", -1e6), "time_code = -1000000.0"),
    "time past the end": (attr("integrator", "time_code", 1e300), "time_code = 1e+300"),
    "time attribute apart": (attr("/", "time", -1e6), "does not match the integrator's time"),
    "negative step": (attr("/", "step", -1), "step = -1"),
    "fractional step": (attr("/", "step", 2.5), "step = 2.5; allowed: an integer"),
    "negative dt": (attr("integrator", "dt_previous", -1.0), "dt_previous = -1.0"),
    "NaN dt": (attr("integrator", "dt_previous", np.nan), "dt_previous = None"),
    "zero grid radius": (attr("integrator", "grid_radius", 0.0), "grid_radius = 0.0"),
    "unknown integrator key": (attr("integrator", "bogus", 1.0), "unknown attribute 'bogus'"),
    "spin of no point mass": (attr("integrator", "sink_spin", [1.0, 2.0, 3.0]),
                              "sink_spin holds 3 values; allowed: 3 finite numbers for each of the 0 point masses"),
    "spin not numbers": (attr("integrator", "sink_spin", "spin"), "sink_spin holds 'spin'; allowed"),
    "dimension apart": (attr("/", "dimension", 3), "dimension = 3 does not match"),
    "future format": (attr("/", "format_version", 99), "format_version = 99"),
    "configuration not TOML": (attr("/", "config_toml", "[run\n"), "its configuration: not valid TOML"),
    "configuration of 3D": (edited_config("dimension = 1", "dimension = 3"), "dimension = 1 does not match"),
    "1D data given depth": (array("particles/position", lambda x: x + 1.0), "beyond dimension 1"),
    "NaN position": (array("particles/position", lambda x: x * np.nan), "non-finite values"),
    "zero mass": (array("particles/mass", lambda m: 0 * m), "/particles/mass has values <= 0"),
    "wrong dtype": (array("particles/position", lambda x: x.astype(np.float32)), "dtype float32; allowed: float64"),
    "wrong shape": (array("particles/position", lambda x: x[:, :2]), "shape (114, 2); allowed: (N, 3)"),
    "count apart": (array("particles/mass", lambda m: m[:-1]), "holds 113 particles"),
    "repeated ids": (array("particles/id", lambda i: 0 * i), "/particles/id is not in increasing order"),
    "flag of 2": (array("particles/fixed", lambda k: k + 2), "values other than 0 and 1"),
    "external storage": (external_storage, "/particles/fixed is stored outside the file"),
    "external link": (external_link, "/particles/fixed is a ExternalLink"),
    "soft link": (soft_link, "/particles/fixed is a SoftLink"),
    "virtual dataset": (virtual_dataset(), "/particles/acceleration is stored in the file where /particles/fixed is "
                                           "virtual"),
    "virtual over a foreign file": (virtual_dataset(None), "/particles/acceleration maps "),
    "virtual beside the particles": (virtual_dataset(["extra"]), "/extra is stored outside the file"),
    "arrays of fill values": (declared_huge, "GiB free; allowed: a snapshot that fits in memory"),
}
CLOUD = {
    "SI without code arrays": (lambda f, tmp: f.__delitem__("restart"), "/restart must be there"),
    "no initial W": (attr("integrator", "w_initial", np.nan), "w_initial is missing"),
    "zero W": (attr("integrator", "w_last", 0.0), "w_last = 0.0"),
}


def hostile(runs, tmp_path, run, edit):
    path = tmp_path / "hostile.h5"
    shutil.copy(RunFolder(runs / run).snapshot_path(1), path)
    with h5py.File(path, "a") as f:
        edit(f, tmp_path)
    return path


@pytest.mark.parametrize("run,case", [("shock", c) for c in SHOCK] + [("cloud", c) for c in CLOUD])
def test_hostile_snapshot_is_refused(runs, tmp_path, monkeypatch, run, case):
    monkeypatch.setattr("warpsph.snapshot_checks.available_host_memory", lambda: 8 << 30)  # on any host
    edit, expected = {**SHOCK, **CLOUD}[case]
    path = hostile(runs, tmp_path, run, edit)
    with pytest.raises(ConfigError) as error:
        load_snapshot(path)
    assert expected in str(error.value) and "\n" not in str(error.value)


def test_hostile_restart_is_one_line_exit_2_nothing_written(runs, tmp_path, capsys):
    path = hostile(runs, tmp_path, "shock", SHOCK["external link"][0])
    assert main(["run", "--restart", str(path), "--out", str(tmp_path / "new"), "--device", device()]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "new").exists()


def test_a_periodic_axis_may_hold_more_buckets_than_an_open_one(runs, tmp_path):
    """A periodic axis's buckets are the box's cells, not capped as an open axis's are (a 3D tube
    of 73 728 particles at 256 cells a unit length wrote [284, 8, 8] and could not read it back):
    such a count passes where the buckets in all stay within the open grid's most; past that,
    and on an open axis, it is refused."""
    periodic = hostile(runs, tmp_path, "tube", attr("integrator", "grid_shape", [300, 8, 8]))
    assert load_snapshot(periodic).integrator["grid_shape"] == [300, 8, 8]
    with pytest.raises(ConfigError, match=r"grid_shape = \[300, 300, 300\]; allowed: 3 integers in 1 \.\.\. 256 "
                                          r"\(on a periodic axis more, 16777216 buckets in all\)"):
        load_snapshot(hostile(runs, tmp_path, "tube", attr("integrator", "grid_shape", [300, 300, 300])))


def test_snapshots_of_every_shipped_kind_pass(runs):
    for run in ("shock", "cloud", "tube"):
        for path in RunFolder(runs / run).snapshot_paths():
            load_snapshot(path)


def test_restart_in_a_new_folder_is_compared_with_the_original_initial_state(runs, tmp_path, capsys):
    """The dust collapse restarted from its snapshot 1 into a new folder: origin.toml names both
    snapshots, and compare measures against snapshot 0 of the original run (the same report as
    the original folder's), not the new folder's first snapshot; with the original gone, it
    refuses in one line."""
    source = RunFolder(runs / "cloud").snapshot_path(1)
    new = tmp_path / "new"
    Simulation.from_snapshot(source, device=device(), out=new).run(figure=False)
    origin = RunFolder(new).origin()
    assert origin == {"restart_of": str(source.resolve()),
                      "initial_snapshot": str(RunFolder(runs / "cloud").snapshot_path(0).resolve())}
    assert main(["compare", str(runs / "cloud")]) == 0
    original = capsys.readouterr().out
    assert main(["compare", str(new)]) == 0
    assert capsys.readouterr().out.splitlines()[:-1] == original.splitlines()[:-1]  # the log's line differs
    copy = tmp_path / "copy"
    shutil.copytree(runs / "cloud", copy)
    again = tmp_path / "again"
    Simulation.from_snapshot(RunFolder(copy).snapshot_path(1), device=device(), out=again).run(figure=False)
    shutil.rmtree(copy)
    assert main(["compare", str(again)]) == 2
    assert "whose initial snapshot" in capsys.readouterr().err
