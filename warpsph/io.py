"""HDF5 snapshots: self-describing, written atomically, read without running any code.

Layout of one snapshot file (every dataset carries `description`, `units` (a string unyt and
astropy parse: "kg*m**-3", "m/s", "code_length", "dimensionless") and `cgs_factor` attributes;
docs/snapshot_format.md lists them all, written by warpsph.format_doc):

    /                 attrs: format, format_version, code, code_version, time, step, dimension,
                             precision, units ("si" or "code"), unit_system ("SI" or "code (G = 1)"),
                             scene, config_toml (the resolved configuration)
    /particles/       rows in id order: position (N,3), velocity (N,3) at `time`, velocity_half_step
                      (N,3) the leapfrog's v^(n-1/2), acceleration (N,3), mass, smoothing_length,
                      density, pressure, sound_speed (N,), id (N,) int32 (0 ... N-1, or with gaps
                      where sinks took gas in), fixed (N,) int32 (1 = never moves), point_mass (N,)
                      int32 (1 = a point mass: gravity only, listed last), run_order (N,) int32
                      (each row's place in the run's memory)
    /config/<section> attrs: the resolved configuration, one attribute per key
    /integrator       attrs, in code units: time_code, dt_previous, next_output_index, grid_shape,
                      grid_radius and grid_cell_radius (the radius the neighbour grid was last built
                      with and the one its cells were sized for, which a re-sort at the restart step
                      uses), and the h rule's constants (NaN if unused)
    /restart/         (SI scenes only) position, velocity_half_step, smoothing_length, mass in
                      code units, exactly as the run held them

A split run on more than one rank writes each snapshot as an index over one file per rank
(warpsph.snapshot_index): the same attributes, /config and /integrator, every /particles and
/restart array a virtual dataset over the ranks' files, the rows in rank order. load_snapshot
reads either kind alike, the rows in id order.

A snapshot read back is checked as a scene file is (warpsph.snapshot_checks): its layout (hard
links and contiguous or chunked storage inside the file only, or an index's virtual datasets over
its rank files), every array's shape, dtype and range, and the integrator state against its
configuration.

/particles is in the scene's units (`units` attributes say which). In a code-unit scene it keeps
the run's precision and is itself the restart state; in an SI scene it is float64 SI and
/restart keeps the code-unit arrays, so a restart continues bit for bit either way. A file is
built in memory and written to a temporary name, then renamed into place (warpsph.files): a crash
or a full disk never leaves half a snapshot.
"""

import io
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .config import ConfigError, to_toml
from .snapshot_checks import (ENERGY_ARRAYS, FORMAT, FORMAT_VERSION, check_layout, check_snapshot, particle_arrays,
                              read_arrays, restart_arrays, snapshot_config)
from .snapshot_index import RANK_FILE_FORMAT, check_index, index_fill, rank_file_name
from .state import CARRIED_ARRAYS

# name: (description, quantity of units.dimensions)
DESCRIPTIONS = {
    "position": ("particle positions (unused dimensions are zero)", "length"),
    "velocity": ("velocities at the snapshot time, v^n = v^(n-1/2) + dt^n/2 a^n", "velocity"),
    "velocity_half_step": ("leapfrog half-step velocities v^(n-1/2), for restarts", "velocity"),
    "acceleration": ("accelerations a^n at the snapshot time", "acceleration"),
    "mass": ("particle masses", "mass"),
    "smoothing_length": ("smoothing lengths h", "length"),
    "density": ("SPH density (2.5)/(4.5)", "density"),
    "pressure": ("pressure from the equation of state", "pressure"),
    "sound_speed": ("sound speed", "velocity"),
    "id": ("particle identifiers, fixed for a run; the rows are in id order", ""),
    "fixed": ("1 for fixed (boundary) particles, 0 for moving ones", ""),
    "point_mass": ("1 for point masses (gravity only; density and pressure 0), 0 for gas", ""),
    "run_order": ("where each row stood in the run's memory (neighbour-grid order), which a restart restores", ""),
    "internal_energy": ("adiabatic gas: specific internal energy u^n at the snapshot time", "specific_energy"),
    "internal_energy_half_step": ("adiabatic gas: u^(n-1/2), for restarts", "specific_energy"),
    "internal_energy_predicted": ("adiabatic gas: u predicted for these positions (the EOS's), for restarts",
                                  "specific_energy"),
    "velocity_predicted": ("adiabatic gas: v predicted for these positions (the viscosity's), for restarts",
                           "velocity"),
    "alpha": ("adiabatic gas: the artificial viscosity's alpha", ""),
}
# An index snapshot's (warpsph.snapshot_index) rows are in rank order.
INDEX_DESCRIPTIONS = {**DESCRIPTIONS, "id": ("particle identifiers, fixed for a run; the rows are in rank order "
                                             "(each rank's in its memory order): sort by id for id order", "")}


# /integrator attribute: what it holds (in code units; NaN where the run's rules do not use it)
INTEGRATOR_DESCRIPTIONS = {
    "time_code": "the snapshot's time", "dt_previous": "the last step's length, dt^n",
    "next_output_index": "the index of the next output time",
    "grid_shape": "buckets of the neighbour grid along each axis",
    "grid_radius": "the radius the neighbour grid was last built with (a restart at a re-sort step re-sorts with it)",
    "grid_cell_radius": "the radius its cells were sized for (q_max times the median h where h varies; the re-sort's too)",
    "gamma": "the global h rule's constant of (A4)", "sigma": "the per-particle h rule's constant of (4.4)",
    "h_start": "the largest h, where the next h solve starts", "w_initial": "the gravitational h rule's initial W",
    "w_last": "the gravitational h rule's W that set the present h", "h_initial": "the gravitational h rule's h0",
    "shortest_step": "individual time steps: the last block's shortest step (the log's dt)",
    "accreted": "the energy the sinks have taken in (the log's `accreted`, part of its energy)",
    "sink_spin": "each point mass's spin, the angular momentum its joins took in (x, y, z for each in row order; "
                 "part of the log's angular momentum)",
}


@dataclass
class Snapshot:
    """One snapshot read back: particle arrays (numpy), time, step, configuration, integrator state."""

    path: str
    time: float
    step: int
    config: dict
    particles: dict
    integrator: dict
    attrs: dict
    restart: dict  # code-unit arrays of RESTART_ARRAYS

    def in_run_order(self, arrays: dict) -> dict:
        """`arrays` (rows in id order, as read) back in the run's memory order, as a restart needs them."""
        out = {}
        for name, values in arrays.items():
            out[name] = np.empty_like(values)
            out[name][self.particles["run_order"]] = values
        return out


def _scene_arrays(state: dict, config: dict, units) -> tuple[dict, dict | None]:
    """The /particles and /restart arrays of `state` (code units, rows in any order): /particles in
    the scene's units, /restart (SI scenes only, else None) those a restart reads in code units."""
    restart = None
    if units.system != "code":
        restart = {k: state[k] for k in restart_arrays(config)}
        state = {k: (v * units.factor(DESCRIPTIONS[k][1]) if DESCRIPTIONS[k][1] else v) for k, v in state.items()}
    particles = {k: state[k] for k in (*CARRIED_ARRAYS, "velocity", "id", "fixed", "point_mass",
                                       *(ENERGY_ARRAYS if "internal_energy" in state else ()))}
    return particles, restart


def _header(time_code: float, step: int, config: dict, units) -> dict:
    """The root attributes of a snapshot (docs/snapshot_format.md)."""
    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "code": "warpsph", "code_version": __version__,
        "time": float(time_code * units.factor("time")), "step": int(step),
        "dimension": int(config["sph"]["dimension"]), "precision": config["run"]["precision"],
        "units": units.system, "unit_system": units.system_name, "length_unit_m": units.length,
        "mass_unit_kg": units.mass, "time_unit_s": units.time, "scene": config["scene"]["name"],
        "config_toml": to_toml(config),
    }


def _image(attrs: dict, particles: dict, restart: dict | None, units, config: dict | None = None,
           integrator: dict | None = None, descriptions: dict = DESCRIPTIONS) -> bytes:
    """An HDF5 file in memory: root `attrs`, /particles (each dataset with its description, units
    and cgs factor), /restart, and (with `config`) /config and /integrator. A value that is an
    h5py.VirtualLayout becomes a virtual dataset (an index snapshot), any other an array stored
    in the file."""
    def dataset(group, name, values):
        if isinstance(values, h5py.VirtualLayout):
            return group.create_virtual_dataset(name, values, fillvalue=index_fill(values.dtype))
        return group.create_dataset(name, data=values)

    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        f.attrs.update(attrs)
        group = f.create_group("particles")
        for name, values in particles.items():
            description, quantity = descriptions[name]
            dataset(group, name, values).attrs.update({"description": description,
                                                       "units": units.unit_string(quantity or ""),
                                                       "cgs_factor": units.cgs_factor(quantity or "")})
        if restart is not None:
            group = f.create_group("restart")
            for name, values in restart.items():
                dataset(group, name, values).attrs["description"] = f"{name} in code units"
        if config is not None:
            conf = f.create_group("config")
            for section, table in config.items():
                conf.create_group(section).attrs.update(table)
            state = f.create_group("integrator")
            state.attrs.update({k: (np.nan if v is None else v) for k, v in integrator.items()})
    return buffer.getvalue()


def snapshot_image(state: dict, time_code: float, step: int, config: dict, integrator: dict, units) -> bytes:
    """The bytes of one snapshot file of a run's present state: `state` holds its numpy arrays
    (Simulation.state()) in code units and the run's memory order, `integrator` what a restart
    needs beyond them (Step.restart_state() and the next output index). The arrays are written in
    the scene's units (and, for SI scenes, those a restart reads also in code units, /restart);
    the rows in id order, with run_order beside them. Built in memory, so that writing it to disk
    (warpsph.files.write_atomic) fails, if it fails, with an OSError that names the file and
    leaves nothing half written."""
    particles, restart = _scene_arrays(state, config, units)
    order = np.argsort(particles["id"], kind="stable")
    particles = {**{k: v[order] for k, v in particles.items()}, "run_order": order.astype(np.int32)}
    restart = None if restart is None else {k: v[order] for k, v in restart.items()}
    return _image(_header(time_code, step, config, units), particles, restart, units, config, integrator)


def rank_file_image(state: dict, first_row: int, rank: int, ranks: int, snapshot_name: str, time_code: float,
                    step: int, config: dict, units) -> bytes:
    """The bytes of one rank's file of an index snapshot (warpsph.snapshot_index): `state` holds
    the rank's owned particles (code units, its memory order), rows `first_row` ... of the index,
    written as a snapshot writes them but in the rank's own order, run_order their rows of the
    index (the run's memory order, rank by rank)."""
    particles, restart = _scene_arrays(state, config, units)
    count = len(particles["id"])
    particles["run_order"] = np.arange(first_row, first_row + count, dtype=np.int32)
    attrs = {"format": RANK_FILE_FORMAT, "format_version": FORMAT_VERSION, "snapshot": snapshot_name,
             "time": float(time_code * units.factor("time")), "step": int(step), "rank": rank, "ranks": ranks,
             "first_row": first_row, "rows": count}
    return _image(attrs, particles, restart, units)


def index_image(template: dict, counts: list, time_code: float, step: int, config: dict, integrator: dict,
                units, folder_name: str) -> bytes:
    """The bytes of an index snapshot over the rank files in `folder_name` (beside it): the root
    attributes, /config and /integrator of a snapshot, every /particles and /restart dataset
    virtual, the rows of rank 0's file, then rank 1's, ... (`counts` rows each). `template`:
    any rank's owned particles (code units; zero rows will do), for the arrays' names and types."""
    particles, restart = _scene_arrays(template, config, units)
    particles["run_order"] = np.zeros(0, np.int32)
    total = sum(counts)

    def layout(group: str, name: str, values: np.ndarray) -> h5py.VirtualLayout:
        tail = values.shape[1:]
        joined = h5py.VirtualLayout(shape=(total, *tail), dtype=values.dtype)
        first = 0
        for rank, count in enumerate(counts):
            joined[first:first + count] = h5py.VirtualSource(f"{folder_name}/{rank_file_name(rank)}",
                                                             f"/{group}/{name}", shape=(count, *tail))
            first += count
        return joined

    particles = {k: layout("particles", k, v) for k, v in particles.items()}
    restart = None if restart is None else {k: layout("restart", k, v) for k, v in restart.items()}
    return _image(_header(time_code, step, config, units), particles, restart, units, config, integrator,
                  INDEX_DESCRIPTIONS)


def _value(v):
    """An HDF5 attribute as a plain Python value (lists for arrays, None for NaN)."""
    v = v.tolist() if isinstance(v, np.ndarray) else (v.item() if hasattr(v, "item") else v)
    return None if isinstance(v, float) and np.isnan(v) else v


def load_snapshot(path) -> Snapshot:
    """Read and check a snapshot (warpsph.snapshot_checks); a file that is not a valid one is a
    ConfigError naming it and what is wrong."""
    if not Path(path).is_file():
        raise ConfigError(f"{path}: no such snapshot file" if not Path(path).exists() else
                          f"{path}: not a regular file; a snapshot is an HDF5 file")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ConfigError("a rank file of a split run's snapshot; allowed: the snapshot (its index) "
                                  f"{f.attrs.get('snapshot')!r} beside this folder" if
                                  f.attrs.get("format") == RANK_FILE_FORMAT else "not a warpsph snapshot")
            check_layout(f)
            attrs = {k: _value(v) for k, v in f.attrs.items()}
            config = snapshot_config(attrs)
            index = check_index(f, Path(path).parent)
            particles = read_arrays(f["particles"], particle_arrays(config), config, restart=False)
            has_restart = "restart" in f
            restart = particles if not has_restart else read_arrays(f["restart"], restart_arrays(config), config,
                                                                      restart=True)
            integrator = {k: _value(v) for k, v in f["integrator"].attrs.items()}
        if index:  # rows in rank order: sorted by id, as an ordinary snapshot's
            order = np.argsort(particles["id"], kind="stable")
            particles, restart = ({k: v[order] for k, v in arrays.items()} for arrays in (particles, restart))
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    except (OSError, KeyError, ValueError, TypeError, RuntimeError, AttributeError) as e:
        raise ConfigError(f"{path}: cannot read snapshot ({type(e).__name__}: {e})") from None
    snap = Snapshot(str(path), float(attrs["time"]), int(attrs["step"]), config, particles, integrator, attrs,
                    {name: restart[name] for name in restart_arrays(config)})
    try:
        check_snapshot(snap, has_restart)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    return snap
