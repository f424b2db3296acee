"""What a snapshot must hold to be read back, checked as strictly as a scene file.

The file's layout: every object reached by a hard link (no soft or external links), every dataset
stored inside the file (no external storage, no virtual datasets). Its configuration: valid as a
scene file (config.from_toml), with the file's dimension, precision and unit system. Its arrays:
the names of a snapshot, one particle count N (1 ... config.MAX_PARTICLES) throughout, the shape
(N, 3) or (N,), the dtype of the run (float64 for the SI arrays of /particles, int32 for the flags
and ids), finite, masses and smoothing lengths > 0, unused dimensions zero, flags 0 or 1, point
masses last, ids distinct and increasing (0 ... N-1 unless sinks took gas in), run_order a
permutation of 0 ... N-1. Its integrator state: the step, time, dt and output
index of a run of its configuration, a neighbour grid of at least one bucket an axis, and the h
rule's constants finite (and those the rule needs present). Any failure is a ConfigError saying
what is wrong and what is allowed.
"""

import math

import h5py
import numpy as np

from .config import MAX_CONFIG_CHARS, MAX_PARTICLES, ConfigError, from_toml, output_count, section_keys
from .memory import available_host_memory
from .registry import AXES, H_RULES
from .units import Units, config_to_code

FORMAT = "warpsph-snapshot"
FORMAT_VERSION = 2  # 2: rows in id order with run_order, units as unyt strings with cgs factors
VECTORS = ("position", "velocity_half_step", "acceleration", "velocity", "velocity_predicted")
FLAGS = ("id", "fixed", "point_mass", "run_order")
PARTICLE_ARRAYS = ("position", "velocity_half_step", "acceleration", "mass", "smoothing_length", "density",
                   "pressure", "sound_speed", "velocity", *FLAGS)
RESTART_ARRAYS = ("position", "velocity_half_step", "smoothing_length", "mass")
# The adiabatic gas's arrays beyond these (warpsph.state.ENERGY_ARRAYS and its u^n), and those of
# them a restart of an SI scene reads in code units.
ENERGY_ARRAYS = ("internal_energy", "internal_energy_half_step", "internal_energy_predicted", "velocity_predicted",
                 "alpha")
ENERGY_RESTART_ARRAYS = ("internal_energy_half_step", "internal_energy_predicted", "velocity_predicted", "alpha")


def evolves_energy(config: dict) -> bool:
    return config["eos"]["type"] == "adiabatic"


def particle_arrays(config: dict) -> tuple:
    """The /particles arrays of a snapshot of this configuration."""
    return (*PARTICLE_ARRAYS, *(ENERGY_ARRAYS if evolves_energy(config) else ()))


def restart_arrays(config: dict) -> tuple:
    """The arrays a restart reads (from /restart in SI scenes)."""
    return (*RESTART_ARRAYS, *(ENERGY_RESTART_ARRAYS if evolves_energy(config) else ()))
POSITIVE = ("mass", "smoothing_length")
NON_NEGATIVE = ("density", "pressure", "sound_speed", "alpha")
INTEGRATOR_KEYS = ("time_code", "dt_previous", "next_output_index", "grid_shape", "grid_radius", "grid_cell_radius",
                   "gamma", "sigma", "h_start", "w_initial", "w_last", "h_initial", "shortest_step", "accreted",
                   "sink_spin")
_FLOATS = {"float64": np.dtype(np.float64), "float32": np.dtype(np.float32)}


def check_layout(group, where: str = "", virtual: tuple = ("/particles", "/restart")) -> None:
    """Refuse soft and external links, external storage and virtual datasets anywhere under `group`,
    but for virtual datasets directly in the groups `virtual` (an index snapshot's, which
    warpsph.snapshot_index checks)."""
    for name in group:
        link = group.get(name, getlink=True)
        path = f"{where}/{name}"
        if not isinstance(link, h5py.HardLink):
            raise ConfigError(f"{path} is a {type(link).__name__}; allowed: objects stored in the file itself")
        item = group[name]
        if isinstance(item, h5py.Group):
            check_layout(item, path, virtual)
        elif isinstance(item, h5py.Dataset):
            if item.external or (item.is_virtual and where not in virtual):
                raise ConfigError(f"{path} is stored outside the file; allowed: data stored in the file itself")


def snapshot_config(attrs: dict) -> dict:
    """The snapshot's resolved configuration, checked against the file's own attributes."""
    text = attrs.get("config_toml")
    if not isinstance(text, str) or len(text) > MAX_CONFIG_CHARS:
        raise ConfigError(f"config_toml is missing or longer than {MAX_CONFIG_CHARS} characters")
    try:
        config = from_toml(text)
    except ConfigError as e:
        raise ConfigError(f"its configuration: {e}") from None
    expected = {"dimension": config["sph"]["dimension"], "precision": config["run"]["precision"],
                "units": config["units"]["system"]}
    for key, value in expected.items():
        if attrs.get(key) != value:
            raise ConfigError(f"attribute {key} = {attrs.get(key)!r} does not match its configuration's {value!r}")
    if attrs.get("format_version") != FORMAT_VERSION:
        raise ConfigError(f"attribute format_version = {attrs.get('format_version')!r}; allowed: {FORMAT_VERSION}")
    for key, kinds in (("time", (int, float)), ("step", (int,))):
        if not isinstance(attrs.get(key), kinds) or isinstance(attrs.get(key), bool):
            allowed = "an integer" if key == "step" else "a number"
            raise ConfigError(f"attribute {key} = {attrs.get(key)!r}; allowed: {allowed}")
    return config


def read_arrays(group, names, config: dict, restart: bool) -> dict:
    """The arrays `names` of `group`, their dtypes and shapes checked before they are read, and
    their size against the free memory (a small file can declare huge arrays of fill values)."""
    present = set(group)
    if present != set(names):
        missing, extra = sorted(set(names) - present), sorted(present - set(names))
        raise ConfigError(f"{group.name} has {'no ' + missing[0] if missing else 'an unknown array ' + extra[0]}; "
                          f"allowed: {', '.join(names)}")
    floats = _FLOATS[config["run"]["precision"]]
    if not restart and config["units"]["system"] != "code":
        floats = _FLOATS["float64"]
    count = None
    for name in names:
        data = group[name]
        dtype = np.dtype(np.int32) if name in FLAGS else floats
        shape_text = "(N, 3)" if name in VECTORS else "(N,)"
        if data.dtype != dtype:
            raise ConfigError(f"{data.name} has dtype {data.dtype}; allowed: {dtype}")
        n = data.shape[0] if data.ndim >= 1 else None
        if n is None or data.shape != ((n, 3) if name in VECTORS else (n,)):
            raise ConfigError(f"{data.name} has shape {data.shape}; allowed: {shape_text}")
        if count is None:
            count = n
            if not 1 <= n <= MAX_PARTICLES:
                raise ConfigError(f"{data.name} holds {n} particles; allowed: 1 ... {MAX_PARTICLES}")
        elif n != count:
            raise ConfigError(f"{data.name} holds {n} particles where {group.name}/{names[0]} holds {count}")
    size = sum(group[name].nbytes for name in names)
    free = available_host_memory()
    if free is not None and size > free // 2:
        raise ConfigError(f"{group.name} holds {count} particles, {size / 2**30:.3g} GiB, more than half the "
                          f"{free / 2**30:.3g} GiB free; allowed: a snapshot that fits in memory")
    return {name: group[name][()] for name in names}


def _check_particles(arrays: dict, dim: int, where: str) -> None:
    for name, values in arrays.items():
        if name in FLAGS:
            continue
        if not np.all(np.isfinite(values)):
            raise ConfigError(f"{where}/{name} has non-finite values; allowed: finite numbers")
        if name in POSITIVE and not np.all(values > 0):
            raise ConfigError(f"{where}/{name} has values <= 0; allowed: numbers > 0")
        if name in NON_NEGATIVE and not np.all(values >= 0):
            raise ConfigError(f"{where}/{name} has values < 0; allowed: numbers >= 0")
        if name in VECTORS and np.any(values[:, dim:] != 0):
            raise ConfigError(f"{where}/{name} has non-zero components beyond dimension {dim}; allowed: zeros")


def _check_flags(particles: dict) -> None:
    n = len(particles["id"])
    for name in ("fixed", "point_mass"):
        if not np.all((particles[name] == 0) | (particles[name] == 1)):
            raise ConfigError(f"/particles/{name} has values other than 0 and 1")
    points = particles["point_mass"]
    if np.any(np.diff(points) < 0) or points[0] == 1:
        raise ConfigError("/particles/point_mass: point masses must come last, after at least one gas particle")
    if not np.array_equal(np.sort(particles["run_order"]), np.arange(n, dtype=np.int32)):
        raise ConfigError(f"/particles/run_order is not a permutation of 0 ... {n - 1}")
    if np.any(np.diff(particles["id"]) <= 0) or particles["id"][0] < 0:
        raise ConfigError("/particles/id is not in increasing order from 0 or more; allowed: distinct ids >= 0, "
                          "rows in id order")


def _integer(state: dict, key: str, low: int, high: int) -> int:
    value = state.get(key)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise ConfigError(f"/integrator {key} = {value!r}; allowed: an integer in {low} ... {high}")
    return value


def _real(state: dict, key: str, low: float, high: float, optional: bool = False, positive: bool = False):
    value = state.get(key)
    if value is None and optional:
        return None
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) \
        and low <= value <= high and (value > 0 or not positive)
    if not ok:
        allowed = "a finite number" + (" > 0" if positive else f" >= {low:g}" if low > -math.inf else "") + \
            (f" and <= {high:g}" if high < math.inf else "")
        raise ConfigError(f"/integrator {key} = {value!r}; allowed: {allowed}{' or NaN (unused)' if optional else ''}")
    return float(value)


def _spins(state: dict, points: int) -> None:
    """The sinks' spins: 3 finite numbers for each point mass (none in a snapshot written before them)."""
    spin = state.get("sink_spin")
    if spin is None:
        return
    if not (isinstance(spin, list) and len(spin) == 3 * points
            and all(isinstance(s, float) and math.isfinite(s) for s in spin)):
        held = f"{len(spin)} values" if isinstance(spin, list) else repr(spin)
        raise ConfigError(f"/integrator sink_spin holds {held}; allowed: 3 finite numbers for each of the "
                          f"{points} point masses")


def check_snapshot(snap, has_restart: bool) -> None:
    """Check a snapshot's arrays and integrator state against its configuration (module docstring);
    `has_restart`: whether the file has a /restart group (SI scenes must, code-unit ones must not)."""
    from .neighbors import axis_cap  # (imports Warp: not needed to read a snapshot's arrays)

    config, state = snap.config, snap.integrator
    dim = config["sph"]["dimension"]
    _check_particles(snap.particles, dim, "/particles")
    if has_restart == (config["units"]["system"] == "code"):
        raise ConfigError("/restart must be there exactly when the scene is not in code units; it is "
                          + ("there in a code-unit scene" if has_restart else "missing"))
    if has_restart:
        if len(snap.restart["mass"]) != len(snap.particles["mass"]):
            raise ConfigError("/restart and /particles hold different numbers of particles")
        _check_particles(snap.restart, dim, "/restart")
    _check_flags(snap.particles)
    unknown = sorted(set(state) - set(INTEGRATOR_KEYS))
    if unknown:
        raise ConfigError(f"/integrator has an unknown attribute {unknown[0]!r}; allowed: {', '.join(INTEGRATOR_KEYS)}")
    code = config_to_code(config, section_keys(config))
    run = code["run"]
    time_code = _real(state, "time_code", 0.0, run["end_time"])
    if not 0 <= snap.step <= run["max_steps"]:
        raise ConfigError(f"attribute step = {snap.step}; allowed: an integer in 0 ... {run['max_steps']}")
    index = _integer(state, "next_output_index", 1, output_count(code))
    expected = min((index - 1) * run["output_interval"], run["end_time"])
    if time_code != expected:
        raise ConfigError(f"/integrator time_code = {time_code!r} is not the time of output {index - 1} "
                          f"({expected!r}); allowed: a snapshot's own time")
    time_si = time_code * Units.from_config(config).factor("time")
    if not math.isclose(snap.time, time_si, rel_tol=1e-12, abs_tol=0.0):
        raise ConfigError(f"attribute time = {snap.time!r} does not match the integrator's time {time_si!r}")
    _real(state, "dt_previous", 0.0, run["end_time"])
    shape = state.get("grid_shape")
    cap = axis_cap(dim, len(snap.particles["mass"]))
    # an open axis's count is capped (neighbors.grid_shape); a periodic one's is the box's cells
    # (domain.grid_shape), uncapped: the buckets in all are held to the open grid's most
    periodic = [AXES.index(a) for a in config.get("domain", {}).get("periodic", [])]
    if not (isinstance(shape, list) and len(shape) == 3 and all(isinstance(n, int) for n in shape)
            and all(1 <= n and (a in periodic or n <= cap) for a, n in enumerate(shape[:dim]))
            and math.prod(shape[:dim]) <= cap ** dim and all(n == 1 for n in shape[dim:])):
        raise ConfigError(f"/integrator grid_shape = {shape!r}; allowed: {dim} integers in 1 ... {cap} (on a "
                          f"periodic axis more, {cap ** dim} buckets in all), then {3 - dim} ones")
    for key in ("grid_radius", "grid_cell_radius", "gamma", "sigma", "h_start", "h_initial"):
        _real(state, key, 0.0, math.inf, optional=True, positive=True)
    _real(state, "shortest_step", 0.0, run["end_time"], optional=True)
    _real(state, "accreted", -math.inf, math.inf, optional=True)
    _spins(state, int(np.sum(snap.particles["point_mass"])))
    for key in ("w_initial", "w_last"):
        if _real(state, key, -math.inf, math.inf, optional=True) == 0.0:
            raise ConfigError(f"/integrator {key} = 0.0; allowed: a non-zero gravitational energy")
    rule = code["smoothing_length"]["rule"]
    for key in H_RULES[rule].restart:
        if state.get(key) is None:
            raise ConfigError(f"/integrator {key} is missing; the {rule} h rule needs it")
