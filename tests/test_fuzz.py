"""Fuzzed scene values and snapshot attributes (hypothesis): every input is either refused with a
one-line ConfigError or runs; none raises anything else. Bounded: 200 examples each (about 5 s), and
a scene that resolves is run (two steps) only where it has at most 2000 particles, so that the
file stays well under a minute on one CPU thread."""

import math
import shutil

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from warpsph.config import ConfigError, load_scene, tomllib
from warpsph.io import load_snapshot
from warpsph.memory import particle_count
from warpsph.simulation import Simulation, SimulationError

import tomli_w

from conftest import SCENES, device, scene

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, 5e-324, 1.7e308, 1e30, 1e-30, 1e31]),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([0, 1, 2, -1, 2**31, 2**63, 10**9]),
    st.text(max_size=30),
    st.sampled_from(["", "\x1b[2J", "../x", "/etc", ".x", "a\nb", "cpu", "cuda:0", "gaussian", "si"]),
    st.booleans(),
    st.lists(st.integers(), max_size=3),
)
SHIPPED = ["isothermal_shock", "pressureless_collapse", "polytrope_relax", "isothermal_collapse_per_particle_h"]


def keys_of(name):
    data = tomllib.loads((SCENES / f"{name}.toml").read_text())
    return [(section, key) for section, table in data.items() for key in table]


@FUZZ
@given(name=st.sampled_from(SHIPPED), data=st.data(), value=VALUES)
def test_fuzzed_scene_value_is_refused_or_runs(tmp_path, name, data, value):
    text = tomllib.loads((SCENES / f"{name}.toml").read_text())
    section, key = data.draw(st.sampled_from(keys_of(name)))
    text[section][key] = value
    if name != "isothermal_shock":  # keep the 3D scenes small when the fuzzed key is not their size
        text["initial"].setdefault("n_particles", 40)
        if key != "n_particles":
            text["initial"]["n_particles"] = 40
    path = tmp_path / "fuzz.toml"
    path.write_text(tomli_w.dumps(text))
    try:
        config = load_scene(path)
    except ConfigError as e:
        assert "\n" not in str(e)
        return
    config["run"]["max_steps"] = 2
    if particle_count(config) > 2000:
        return
    try:
        Simulation(config, device=device(), out=tmp_path / "run", overwrite=True).run(figure=False)
    except (ConfigError, SimulationError) as e:
        assert "\n" not in str(e)


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz_run")
    Simulation(scene("isothermal_shock", **{"run.end_time": 3.0}), device=device(), out=out).run(figure=False)
    return out / "snapshots" / "snap_00001.h5"


ATTRIBUTES = [("integrator", k) for k in ("time_code", "dt_previous", "next_output_index", "grid_shape",
                                          "grid_radius", "h_start", "h_initial")] + \
             [("/", k) for k in ("time", "step", "dimension", "precision", "units", "format_version")]
ATTRIBUTE_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-(2**62), max_value=2**62),
    st.sampled_from([0, 1, 2, 3, -1, 1.0, 2.0, 0.5]),
    st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=10),  # HDF5
    # strings are UTF-8 without NUL
    st.lists(st.integers(min_value=-(2**40), max_value=2**40), min_size=0, max_size=4))


@FUZZ
@given(where=st.sampled_from(ATTRIBUTES), value=ATTRIBUTE_VALUES)
def test_fuzzed_snapshot_attribute_is_refused_or_restarts(snapshot, tmp_path, where, value):
    path = tmp_path / "fuzz.h5"
    shutil.copy(snapshot, path)
    group, key = where
    with h5py.File(path, "a") as f:
        f[group].attrs[key] = np.array(value) if isinstance(value, list) else value
    try:
        snap = load_snapshot(path)
    except ConfigError as e:
        assert "\n" not in str(e)
        return
    assert math.isfinite(snap.time) and snap.step >= 0
    out = tmp_path / "restart"
    if out.exists():
        shutil.rmtree(out)
    try:
        Simulation.from_snapshot(path, device=device(), out=out).run(figure=False)
    except (ConfigError, SimulationError) as e:
        assert "\n" not in str(e)


@FUZZ
@given(description=st.text(st.characters(blacklist_characters="\x00"), max_size=200))
def test_any_description_round_trips_through_the_written_configuration(description):
    """tomli-w writes every string back as it was (the hand-written quoting it replaced did not:
    a newline made config.toml invalid); a NUL is refused (test below)."""
    from warpsph.config import from_toml, to_toml

    config = scene("isothermal_shock", **{"scene.description": description})
    assert from_toml(to_toml(config)) == config


def test_a_nul_in_a_string_is_one_line(tmp_path):
    """A NUL character in any string value is refused with one line: HDF5's text attributes, where
    the configuration is copied in every snapshot, cannot hold one (h5py raised ValueError)."""
    text = tomllib.loads((SCENES / "isothermal_shock.toml").read_text())
    text["scene"]["description"] = "a\x00b"
    path = tmp_path / "nul.toml"
    path.write_text(tomli_w.dumps(text))
    with pytest.raises(ConfigError, match=r"\[scene\] description holds a NUL character; allowed") as error:
        load_scene(path)
    assert "\n" not in str(error.value)
