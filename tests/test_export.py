"""`warpsph export`: SWIFT and Gadget HDF5 that swiftsimio and yt open, VTK files and a .pvd
series that pyvista reads back; every field as in the snapshot."""

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
import pyvista as pv
import swiftsimio
import yt

from conftest import device, scene
from warpsph.cli import main
from warpsph.io import load_snapshot
from warpsph.simulation import Simulation

CLOUD = {"initial.n_particles": 100, "smoothing_length.h": 1.8e14, "run.end_time": 2e11, "run.output_interval": 1e11}
SWIFT_FIELDS = {"Coordinates", "Velocities", "Masses", "SmoothingLengths", "Densities", "Pressures", "ParticleIDs",
                "InternalEnergies"}
GADGET_FIELDS = {"Coordinates", "Velocities", "Masses", "SmoothingLength", "Density", "Pressure", "ParticleIDs",
                 "InternalEnergy"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "run"
    Simulation(scene("pressureless_collapse", **CLOUD), device=device(), out=out).run(figure=False)
    return out


def export(source, layout, out):
    assert main(["export", str(source), "--format", layout, "-o", str(out)]) == 0
    return out


@pytest.mark.parametrize("layout, fields", [("swift", SWIFT_FIELDS), ("gadget", GADGET_FIELDS)])
def test_hdf5_layouts_hold_the_published_names(run, tmp_path, layout, fields):
    path = run / "snapshots" / "snap_00002.h5"
    snap = load_snapshot(path)
    with h5py.File(export(path, layout, tmp_path / "out.hdf5")) as f:
        assert set(f["PartType0"]) == fields
        header = f["Header"].attrs
        n = len(snap.particles["id"])
        assert header["NumPart_ThisFile"][0] == header["NumPart_Total"][0] == n
        assert len(header["NumPart_Total"]) == len(header["MassTable"]) == (7 if layout == "swift" else 6)
        assert float(np.ravel(header["Time"])[0]) == snap.time and int(np.ravel(header["Dimension"])[0]) == 3
        coordinates = f["PartType0/Coordinates"][()]
        assert np.allclose(coordinates - header["Shift"], snap.particles["position"], rtol=1e-14, atol=0)
        assert coordinates.min() > 0 and np.all(coordinates < header["BoxSize"])
        units = f["Units"].attrs
        assert float(units["Unit length in cgs (U_L)"][0]) == 100.0 and float(units["Unit mass in cgs (U_M)"][0]) == 1e3
        assert f["HydroScheme"].attrs["Kernel function"] == "gaussian"
        assert f["HydroScheme"].attrs["Kernel support radius / h"] == 3.0
        masses = f["PartType0/Masses"]
        assert masses.attrs["Conversion factor to CGS (not including cosmological corrections)"][0] == 1e3


def test_swiftsimio_reads_coordinates_and_masses_with_units(run, tmp_path):
    path = run / "snapshots" / "snap_00002.h5"
    snap = load_snapshot(path)
    data = swiftsimio.load(str(export(path, "swift", tmp_path / "out.hdf5")))
    shift = data.metadata.header["Shift"]
    assert np.allclose(data.gas.coordinates.to("m").value - shift, snap.particles["position"], rtol=1e-12, atol=0)
    assert np.allclose(data.gas.masses.to("kg").value, snap.particles["mass"], rtol=1e-12)
    assert np.allclose(data.gas.densities.to("g/cm**3").value, 1e-3 * snap.particles["density"], rtol=1e-12)
    assert np.array_equal(data.gas.particle_ids.value, snap.particles["id"])


def test_yt_opens_the_gadget_layout_and_projects_the_mass(run, tmp_path):
    """yt reads Gadget's units from unit_base: they are the file's Units group. yt's projected
    kernel is tabulated, so the projection's mass is the total to about 1e-5."""
    path = run / "snapshots" / "snap_00002.h5"
    snap = load_snapshot(path)
    out = export(path, "gadget", tmp_path / "out.hdf5")
    with h5py.File(out) as f:
        unit_base = {k: float(v) for k, v in f["Units"].attrs.items() if k.startswith("Unit") and "_in_" in k}
    ds = yt.load(str(out), unit_base=unit_base)
    total = snap.particles["mass"].sum()
    assert float(ds.all_data()["gas", "mass"].sum().to("kg")) == pytest.approx(total, rel=1e-12)
    pixels = 256
    width = ds.domain_width
    column = ds.proj(("gas", "density"), "z").to_frb(width[0], pixels, height=width[1], center=ds.domain_center)
    projected = float((column["gas", "density"] * width[0] * width[1] / pixels**2).sum().to("kg"))
    assert projected == pytest.approx(total, rel=3e-5)


def test_vtk_series_round_trips_positions_and_density(run, tmp_path):
    folder = export(run, "vtk", tmp_path / "vtk")
    snapshots = sorted((run / "snapshots").glob("snap_*.h5"))
    entries = ET.parse(folder / "series.pvd").getroot().find("Collection").findall("DataSet")
    assert [e.get("file") for e in entries] == [p.name.replace(".h5", ".vtp") for p in snapshots]
    for entry, path in zip(entries, snapshots):
        snap = load_snapshot(path)
        assert float(entry.get("timestep")) == snap.time
        cloud = pv.read(folder / entry.get("file"))
        assert np.array_equal(cloud.points, snap.particles["position"])
        assert np.array_equal(cloud.point_data["density"], snap.particles["density"])


def test_an_unknown_format_is_one_line(run, capsys):
    assert main(["export", str(run), "--format", "xdmf2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'xdmf2'; allowed: swift, gadget, vtk, xdmf" in err


def test_xdmf_points_at_the_snapshots_own_arrays(run, tmp_path):
    """Each DataItem of series.xmf names a dataset of a snapshot file (relative to the .xmf) with
    the shape, number type and precision the file holds; one Polyvertex grid per snapshot, at its
    time, each as many points as particles; every per-particle array but the position an attribute."""
    folder = export(run, "xdmf", tmp_path / "xdmf")
    root = ET.parse(folder / "series.xmf").getroot()
    grids = root.findall("./Domain/Grid/Grid")
    snapshots = sorted((run / "snapshots").glob("snap_*.h5"))
    assert [g.get("Name") for g in grids] == [p.stem for p in snapshots]
    checked = 0
    for grid, path in zip(grids, snapshots):
        snap = load_snapshot(path)
        assert float(grid.find("Time").get("Value")) == snap.time
        count = len(snap.particles["mass"])
        assert grid.find("Topology").get("NumberOfElements") == str(count)
        names = {a.get("Name") for a in grid.findall("Attribute")}
        assert {"density", "velocity", "mass", "smoothing_length", "id"} <= names and "position" not in names
        for item in grid.iter("DataItem"):
            file, dataset = item.text.split(":")
            with h5py.File(folder / file, "r") as f:
                data = f[dataset]
                assert item.get("Dimensions") == " ".join(str(n) for n in data.shape)
                assert int(item.get("Precision")) == data.dtype.itemsize
                assert item.get("NumberType") == ("Int" if data.dtype.kind in "iu" else "Float")
                assert data.shape[0] == count
            checked += 1
    assert checked > 8 * len(snapshots)
    single = export(snapshots[-1], "xdmf", tmp_path / "one.xmf")
    assert len(ET.parse(single).getroot().findall("./Domain/Grid")) == 1
