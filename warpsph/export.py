"""`warpsph export`: snapshots in the layouts other tools read.

    swift   SWIFT's HDF5 snapshot layout (yt.load and swiftsimio.load open it): PartType0 (gas) and
            PartType1 (point masses) with Coordinates, Velocities, Masses, SmoothingLengths,
            Densities, Pressures, ParticleIDs, InternalEnergies, each with SWIFT's unit attributes;
            Header, Units (cgs factors), Code, Policy, Parameters, HydroScheme.
    gadget  Gadget-2's HDF5 layout: the same data under Gadget's names (Density, SmoothingLength,
            InternalEnergy), six particle types in the Header, and the same Units group.
    vtk     one VTK PolyData file (.vtp, ParaView) per snapshot, every particle field a point array;
            for a run a .pvd series beside them, each file at its time.
    xdmf    an XDMF (.xmf) description of the snapshot's own HDF5 arrays, copying nothing: a
            Polyvertex grid of the particles with /particles/position as its geometry and every
            other per-particle array as an attribute (ParaView, VisIt); for a run a series.xmf,
            a temporal collection of the snapshots at their times. The paths to the snapshots are
            relative, so keep the .xmf files where they can reach them.

Both HDF5 layouts put the box at the origin, as these codes do: Coordinates = position + Shift,
with Header/Shift the offset and BoxSize the gas's extent plus its kernel support on each side.
SmoothingLengths is h, the kernel's support is HydroScheme/"Kernel support radius / h" times it.
Code-unit scenes have no physical scale: their Units are 1 and Header/UnitSystem says so.
InternalEnergies is the equation of state's U(rho) in the file's units (isothermal c^2 ln rho,
defined up to a constant; polytropic P/((gamma - 1) rho); pressureless 0).
"""

import io
import os
import tempfile
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import h5py
import numpy as np

from . import __version__
from .config import ConfigError
from .files import write_atomic
from .io import DESCRIPTIONS, load_snapshot
from .maps import gas, snapshot_kernel
from .run_folder import RunFolder
from .units import Units, dimensions

FORMATS = ("swift", "gadget", "vtk", "xdmf")
SUFFIX = {"swift": ".swift.hdf5", "gadget": ".gadget.hdf5", "vtk": ".vtp", "xdmf": ".xmf"}
# field: (SWIFT name, Gadget name, snapshot array, quantity of units.dimensions)
FIELDS = {
    "Coordinates": ("Coordinates", "position", "length"),
    "Velocities": ("Velocities", "velocity", "velocity"),
    "Masses": ("Masses", "mass", "mass"),
    "SmoothingLengths": ("SmoothingLength", "smoothing_length", "length"),
    "Densities": ("Density", "density", "density"),
    "Pressures": ("Pressure", "pressure", "pressure"),
    "InternalEnergies": ("InternalEnergy", None, "specific_energy"),
    "ParticleIDs": ("ParticleIDs", "id", ""),
}
GAS_ONLY = ("SmoothingLengths", "Densities", "Pressures", "InternalEnergies")


def internal_energy(snap) -> np.ndarray:
    """U(rho) of the snapshot's equation of state per particle, in the file's units."""
    p, eos = snap.particles, snap.config["eos"]
    rho = np.where(p["density"] > 0, p["density"], 1.0)
    if eos["type"] == "isothermal":
        return np.where(p["density"] > 0, p["sound_speed"] ** 2 * np.log(rho), 0.0)
    if eos["type"] == "polytropic":
        return p["pressure"] / ((eos["gamma"] - 1.0) * rho)
    return np.zeros_like(p["density"])


def _unit_attrs(units: Units, quantity: str, description: str) -> dict:
    """SWIFT's per-dataset unit attributes for `quantity` in the file's units."""
    m, l, t = dimensions(units.dim, units.gamma)[quantity]
    factor = 1.0 if units.system == "code" else units.cgs_factor(quantity)
    expression = " ".join(f"{name}^{e:g}" for name, e in zip(("g", "cm", "s"), (m, l, t)) if e) or "-"
    numbers = {"U_M exponent": m, "U_L exponent": l, "U_t exponent": t, "U_I exponent": 0.0, "U_T exponent": 0.0,
               "a-scale exponent": 0.0, "h-scale exponent": 0.0,
               "Conversion factor to CGS (not including cosmological corrections)": factor,
               "Conversion factor to physical CGS (including cosmological corrections)": factor}
    return {**{name: np.array([value]) for name, value in numbers.items()}, "Description": description,
            "Expression for physical CGS units": f"[ {expression} ]", "Lossy compression filter": "None",
            "units": units.unit_string(quantity)}


def hdf5_image(snap, layout: str) -> bytes:
    """The bytes of one SWIFT- or Gadget-layout file of snapshot `snap`."""
    p = snap.particles
    units = Units(snap.attrs["units"], dim=int(snap.attrs["dimension"]), gamma=snap.config["eos"]["gamma"])
    support = snapshot_kernel(snap).q_max
    gas_rows, point_rows = gas(snap), p["point_mass"] == 1
    reach = support * float(np.max(p["smoothing_length"]))
    low, high = p["position"].min(axis=0) - reach, p["position"].max(axis=0) + reach
    shift, box = -low, high - low
    arrays = {"position": p["position"] + shift, "velocity": p["velocity"], "mass": p["mass"],
              "smoothing_length": p["smoothing_length"], "density": p["density"], "pressure": p["pressure"],
              "id": p["id"].astype(np.int64), None: internal_energy(snap)}
    types = 7 if layout == "swift" else 6
    counts = np.zeros(types, np.int64)
    counts[0], counts[1] = int(gas_rows.sum()), int(point_rows.sum())
    factors = [1.0, 1.0, 1.0] if units.system == "code" else [units.cgs_factor(q) for q in ("length", "mass", "time")]
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        header = f.create_group("Header")
        header.attrs.update({
            **{name: np.array([value]) for name, value in {  # 1-element arrays, as SWIFT writes them
                "Time": snap.time, "Redshift": 0.0, "Scale-factor": 1.0, "Dimension": int(snap.attrs["dimension"]),
                "NumFilesPerSnapshot": 1, "Flag_Entropy_ICs": 0, "Omega0": 0.0, "OmegaLambda": 0.0,
                "HubbleParam": 1.0}.items()},
            "BoxSize": box if layout == "swift" else float(box.max()),  # Gadget's box is a cube
            "Shift": shift, "NumPart_ThisFile": counts, "NumPart_Total": counts,
            "NumPart_Total_HighWord": np.zeros(types, np.int64), "MassTable": np.zeros(types),
            "Code": np.bytes_("SWIFT" if layout == "swift" else "warpsph"),  # fixed-length, as readers expect
            "Generator": f"warpsph {__version__} (warpsph export --format {layout})",
            "UnitSystem": units.system_name + ("" if units.system != "code" else ": no physical scale; Units are 1"),
        })
        f.create_group("Units").attrs.update({name: np.array([value]) for name, value in {  # 1-element, as SWIFT's
            "Unit length in cgs (U_L)": factors[0], "Unit mass in cgs (U_M)": factors[1],
            "Unit time in cgs (U_t)": factors[2], "Unit current in cgs (U_I)": 1.0,
            "Unit temperature in cgs (U_T)": 1.0}.items()})
        if layout == "gadget":  # Gadget's own names, which yt takes as unit_base
            f["Units"].attrs.update({"UnitLength_in_cm": factors[0], "UnitMass_in_g": factors[1],
                                     "UnitVelocity_in_cm_per_s": factors[0] / factors[2], "UnitTime_in_s": factors[2]})
        if layout == "swift":
            f.create_group("InternalCodeUnits").attrs.update(dict(f["Units"].attrs))
            f.create_group("Code").attrs.update({"Code": np.bytes_("SWIFT"), "Generator": header.attrs["Generator"]})
            f.create_group("Policy").attrs.update({"cosmological integration": 0, "self gravity": 0})
            f.create_group("Parameters").attrs.update({"InitialConditions:periodic": 0})
            f.create_group("Cosmology").attrs.update({"Cosmological run": 0})
            f.create_group("SubgridScheme")
            f.create_group("GravityScheme")
        f.create_group("HydroScheme").attrs.update({
            "Scheme": "warpsph SPH (Gingold & Monaghan 1982)", "Kernel function": snap.config["sph"]["kernel"],
            "Kernel support radius / h": support, "Dimension": int(snap.attrs["dimension"])})
        for part, rows in ((0, gas_rows), (1, point_rows)):
            if not rows.any():
                continue
            group = f.create_group(f"PartType{part}")
            for swift_name, (gadget_name, source, quantity) in FIELDS.items():
                if part == 1 and swift_name in GAS_ONLY:
                    continue
                data = group.create_dataset(swift_name if layout == "swift" else gadget_name,
                                            data=arrays[source][rows])
                description = DESCRIPTIONS[source][0] if source else "U(rho) of the equation of state"
                data.attrs.update(_unit_attrs(units, quantity, description))
    return buffer.getvalue()


def vtk_points(snap):
    """The snapshot's particles as a pyvista PolyData, every field a point array."""
    import pyvista as pv

    cloud = pv.PolyData(np.ascontiguousarray(snap.particles["position"], dtype=np.float64))
    for name, values in snap.particles.items():
        if name != "position":
            cloud.point_data[name] = values
    return cloud


def xdmf_grid(path: Path, folder: Path, time: float) -> str:
    """The XDMF <Grid> of one snapshot file: its particles as a Polyvertex topology, the position
    as geometry, each other per-particle array of /particles as a scalar or vector attribute,
    every DataItem a reference into the file at `path` relative to `folder`."""
    file = Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
    with h5py.File(path, "r") as f:
        group = f["particles"]
        count = group["position"].shape[0]
        items = []
        for name, data in group.items():
            if not isinstance(data, h5py.Dataset) or data.shape[:1] != (count,) or name == "position":
                continue
            kind = "Int" if data.dtype.kind in "iu" else "Float"
            centre = "Vector" if data.ndim == 2 else "Scalar"
            items.append(f'      <Attribute Name={quoteattr(name)} AttributeType="{centre}" Center="Node">\n'
                         + _data_item(file, f"/particles/{name}", data.shape, kind, data.dtype.itemsize)
                         + "      </Attribute>\n")
        geometry = _data_item(file, "/particles/position", group["position"].shape, "Float",
                              group["position"].dtype.itemsize)
    return (f'    <Grid Name={quoteattr(Path(path).stem)} GridType="Uniform">\n      <Time Value="{time!r}"/>\n'
            f'      <Topology TopologyType="Polyvertex" NumberOfElements="{count}"/>\n'
            f'      <Geometry GeometryType="XYZ">\n{geometry}      </Geometry>\n' + "".join(items) + "    </Grid>\n")


def _data_item(file: str, dataset: str, shape: tuple, kind: str, precision: int) -> str:
    dims = " ".join(str(n) for n in shape)
    return (f'        <DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{precision}" Format="HDF">'
            f"{escape(file)}:{dataset}</DataItem>\n")


def xdmf_text(grids: list[str], temporal: bool) -> str:
    """An XDMF 3 document of the grids (a temporal collection when `temporal`)."""
    body = "".join(grids)
    if temporal:
        body = '    <Grid Name="series" GridType="Collection" CollectionType="Temporal">\n' + body + "    </Grid>\n"
    return ('<?xml version="1.0"?>\n<Xdmf xmlns:xi="http://www.w3.org/2001/XInclude" Version="3.0">\n  <Domain>\n'
            + body + "  </Domain>\n</Xdmf>\n")


def export_snapshot(snap, layout: str, target: Path, path: Path | None = None) -> Path:
    """Write `snap` (read from `path`) in `layout` to `target` (atomically)."""
    if layout == "xdmf":
        write_atomic(target, xdmf_text([xdmf_grid(path, Path(target).parent, snap.time)], False).encode())
    elif layout == "vtk":
        with tempfile.TemporaryDirectory() as scratch:
            temporary = Path(scratch) / "points.vtp"
            vtk_points(snap).save(str(temporary))
            write_atomic(target, temporary.read_bytes())
    else:
        write_atomic(target, hdf5_image(snap, layout))
    return target


def pvd_text(entries) -> str:
    """A ParaView .pvd collection of (time, file name) pairs."""
    rows = "".join(f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(name)}/>\n' for t, name in entries)
    return ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n")


def export(source, layout: str, out=None) -> str:
    """Export a snapshot, or every snapshot of a run folder, in `layout`; a line saying what was written."""
    if layout not in FORMATS:
        raise ConfigError(f"--format {layout!r}; allowed: {', '.join(FORMATS)}")
    source = Path(source)
    if source.is_dir():
        paths = RunFolder(source).written_snapshots()
        folder = Path(out) if out is not None else source / f"export_{layout}"
        folder.mkdir(parents=True, exist_ok=True)
        entries = []
        for path in paths:
            snap = load_snapshot(path)
            name = path.name.removesuffix(".h5") + SUFFIX[layout]
            export_snapshot(snap, layout, folder / name, path)
            entries.append((snap.time, name, path))
        if layout == "vtk":
            write_atomic(folder / "series.pvd", pvd_text([(t, name) for t, name, _ in entries]).encode())
        if layout == "xdmf":
            grids = [xdmf_grid(path, folder, t) for t, _, path in entries]
            write_atomic(folder / "series.xmf", xdmf_text(grids, True).encode())
        series = {"vtk": " (series.pvd for ParaView)", "xdmf": " (series.xmf for ParaView, VisIt)"}
        return f"warpsph: {len(paths)} snapshots written as {layout} into {folder}" + series.get(layout, "")
    snap = load_snapshot(source)
    target = Path(out) if out is not None else source.with_name(source.name.removesuffix(".h5") + SUFFIX[layout])
    return f"warpsph: {export_snapshot(snap, layout, target, source)}"
