"""Every shipped scene (scenes/*.toml, read from the folder), a few steps, on the CPU and on CUDA:

- float64: the same state to rounding on both devices;
- float32: the same state within a stated tolerance (CUDA's fast math in the density and force
  passes, warpsph/physics/density.py, on top of float32's rounding);
- a restart from every snapshot repeats the run bit for bit, on each device;
- on CUDA, the captured step (`run.graph = "on"`, a CUDA graph) repeats the launched one bit for bit.

Each state is compared field by field, particles matched by id, as max |a - b| over the field's
largest |a| (the CPU's); the measured values go into the junit XML (record_property, "rel_<field>")
that tools/gpu_suite.sh writes. Not yet measured on a GPU: the tolerances below are the bounds
argued beside them, to be replaced by the measured values with their margin after the first run.

The CUDA side runs on --device where that is a CUDA device, else on cuda:0. Skipped, every test,
where Warp sees no CUDA device (the CPU has nothing to agree with)."""

import functools

import numpy as np
import pytest
import warp as wp

from warpsph.simulation import Simulation
from warpsph.step_graph import graph_blocker

from conftest import SCENES, device, on_cuda, scene
from test_restart import STAR, assert_restarts_repeat
from test_step_graph import assert_same_run

pytestmark = pytest.mark.skipif(wp.get_cuda_device_count() == 0,
                                reason="needs a CUDA device (Warp sees none here): the CPU has nothing to agree with")

NAMES = sorted(path.stem for path in SCENES.glob("*.toml"))
STEPS = 5        # steps of each short run: enough for the forces to move every field, few enough to stay at rounding
LARGE_N = 400    # scenes of more particles run with this many (h scaled to keep the neighbour count)
FIELDS = ("position", "velocity_half_step", "acceleration", "density", "pressure", "smoothing_length")

# float64, relative to each field's largest value. Positions: 1e-12, rounding (1.1e-16 a step of
# the drift, FMA on CUDA only: conftest.CUDA_FACTOR) amplified by the forces' cancellations over a
# few steps stays far below it. The other fields: 1e-9, since the h solves stop at a relative
# residual of 1e-10 ((4.1)/(4.4), physics/smoothing_length.py): a rounding difference can make one
# device's solve stop an iteration before the other's, moving h, and density and forces with it, by
# up to that; 10x margin.
FLOAT64 = {"position": 1e-12, "other": 1e-9}
# float32: positions 1e-5, ~100x the float32 rounding of a coordinate (6e-8) that a different
# velocity can move it by in each of the few steps. The other fields: 1e-3, the float32 h solves'
# 1e-5 stop ((4.1)/(4.4)) and fast math's ~1e-6 a pair term, amplified by the pair sums'
# cancellations (sum |term| / |net force| up to ~1e2 at the shock front and the cloud's edge).
FLOAT32 = {"position": 1e-5, "other": 1e-3}


def cuda_device() -> str:
    return device() if on_cuda() else "cuda:0"


@pytest.fixture(scope="module")
def star(tmp_path_factory):
    """The relaxed star that tidal_capture starts from: a short relaxation on the CPU."""
    folder = tmp_path_factory.mktemp("star")
    Simulation(scene("polytrope_relax", **STAR), device="cpu", out=folder).run(figure=False)
    return folder


def short(name: str, star, **changes) -> dict:
    """Scene `name` at most LARGE_N particles (h scaled as N^(-1/d)), with `changes`; a lattice
    scene (particles along an axis: `n`, or `n_x` for the shear layers) at LARGE_N^(1/d) along it
    (20 in 2D; 10 in 3D, the fewest the blast's deposit allows)."""
    config = scene(name)
    small = {}
    dim = config["sph"]["dimension"]
    n = config["initial"].get("n_particles", 0)
    if n > LARGE_N:
        h = config["smoothing_length"]["h"] * (n / LARGE_N) ** (1 / dim)
        small = {"initial.n_particles": LARGE_N, "smoothing_length.h": h}
    side = max(10, int(LARGE_N ** (1 / dim)))
    for key in ("n", "n_x"):
        along = config["initial"].get(key, 0)
        if along > side:
            h = config["smoothing_length"]["h"] * along / side
            small = {f"initial.{key}": side, "smoothing_length.h": h}
    if "star_snapshot" in config["initial"]:
        small["initial.star_snapshot"] = str(star)
    return scene(name, **small, **changes)


@functools.cache
def span(name: str, star) -> float:
    """The time that STEPS steps of the short scene reach on the CPU (float64): the restart and
    graph runs end there, with snapshots at each quarter of it (five snapshots, a few steps)."""
    sim = Simulation(short(name, star, **{"run.max_steps": STEPS}), device="cpu")
    sim.run(figure=False)
    return sim.time


def differences(cpu: Simulation, gpu: Simulation) -> dict:
    """max |a - b| / max |a| of each field, particles matched by id."""
    a, b = cpu.state(), gpu.state()
    ia, ib = np.argsort(a["id"]), np.argsort(b["id"])
    assert np.array_equal(a["id"][ia], b["id"][ib])
    out = {}
    for field in FIELDS:
        x, y = a[field][ia].astype(np.float64), b[field][ib].astype(np.float64)
        scale = np.abs(x).max()
        out[field] = float(np.abs(x - y).max() / scale) if scale > 0 else float(np.abs(y).max())
    return out


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("name", NAMES)
def test_cpu_and_cuda_agree(name, precision, star, record_property):
    """STEPS steps of the short scene on each device (CUDA with its default graph setting)."""
    config = short(name, star, **{"run.max_steps": STEPS, "run.precision": precision})
    runs = [Simulation(config, device=d) for d in ("cpu", cuda_device())]
    for sim in runs:
        sim.run(figure=False)
    cpu, gpu = runs
    assert cpu.step_count == gpu.step_count == STEPS
    allowed = FLOAT64 if precision == "float64" else FLOAT32
    assert gpu.time == pytest.approx(cpu.time, rel=allowed["position"])
    found = differences(cpu, gpu)
    for field, value in found.items():
        record_property(f"rel_{field}", value)
    too_far = {f: v for f, v in found.items() if v > allowed["position" if f == "position" else "other"]}
    assert not too_far, (too_far, found)


@pytest.mark.parametrize("on", ["cpu", "cuda"])
@pytest.mark.parametrize("name", NAMES)
def test_restart_is_bit_for_bit_on_each_device(name, on, star, tmp_path):
    target = "cpu" if on == "cpu" else cuda_device()
    end = span(name, star)
    config = short(name, star, **{"run.end_time": end, "run.output_interval": end / 4})
    Simulation(config, device=target, out=tmp_path / "whole").run(figure=False)
    assert_restarts_repeat(tmp_path / "whole", tmp_path, target)


@pytest.mark.parametrize("name", NAMES)
def test_captured_graph_repeats_launched_steps_on_cuda(name, star, tmp_path):
    end = span(name, star)
    config = short(name, star, **{"run.end_time": end, "run.output_interval": end / 4})
    blocker = graph_blocker(config)
    if blocker is not None:
        pytest.skip(f"{name} cannot be captured: {blocker}")
    sims = {}
    for graph in ("off", "on"):
        changed = {**config, "run": {**config["run"], "graph": graph}}
        sims[graph] = Simulation(changed, device=cuda_device(), out=tmp_path / graph)
        sims[graph].run(figure=False)
    assert sims["on"].graph.graph is not None and sims["off"].graph is None  # captured and replayed
    assert sims["on"].step_count == sims["off"].step_count
    assert_same_run(tmp_path / "off", tmp_path / "on", sims["off"].step_count)
