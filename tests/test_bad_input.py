"""Bad scene files: one line naming the key and what is allowed, exit status 2, nothing written.
A run that goes non-finite stops naming the step and keeps its earlier snapshots."""

import numpy as np
import pytest

from warpsph.cli import main
from warpsph.simulation import Simulation, SimulationError

from conftest import SCENES, scene

BASE = (SCENES / "isothermal_shock.toml").read_text()


def edited(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new)


CASES = {
    "unknown key": (edited("lax_alpha = 0.95", "lax_alpha = 0.95\nlax_beta = 1.0"), "unknown key 'lax_beta'"),
    "unknown section": (BASE + "\n[viscosity]\nalpha = 1.0\n", "unknown section [viscosity]"),
    "wrong type": (edited("h = 3.0", 'h = "three"'), "[smoothing_length] h"),
    "negative h": (edited("h = 3.0", "h = -3.0"), "[smoothing_length] h = -3.0 is out of range"),
    "zero h": (edited("h = 3.0", "h = 0.0"), "[smoothing_length] h = 0.0"),
    "zero mass": (edited("low_density = 1.0", "low_density = 0.0"), "[initial] low_density"),
    "negative time": (edited("end_time = 20.0", "end_time = -1.0"), "[run] end_time"),
    "unknown kernel": (edited('kernel = "gaussian"', 'kernel = "tophat"'), "allowed: one of gaussian, polynomial"),
    "unknown device": (edited('precision = "float64"', 'precision = "float64"\ndevice = "tpu"'), "[run] device"),
    "unknown builder": (edited('builder = "isothermal_shock"', 'builder = "sedov"'), "builder = 'sedov'"),
    "not toml": ("[run\nend_time = 1", "not valid TOML"),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_scene_is_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    text, expected = CASES[case]
    path = tmp_path / "scene.toml"
    path.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--device", "cpu"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not out.exists()


def test_unavailable_device_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(out), "--device", "cuda:7"]) == 2
    assert "cuda:7" in capsys.readouterr().err
    assert not out.exists()


def test_existing_run_is_not_overwritten(tmp_path, capsys):
    (tmp_path / "config.toml").write_text("keep me")
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(tmp_path), "--device", "cpu"]) == 2
    assert (tmp_path / "config.toml").read_text() == "keep me"


class BlowsUpAtStep(Simulation):
    """A run whose positions turn to NaN after step 5, as an unstable run's would."""

    def advance(self, t_target):
        super().advance(t_target)
        if self.step_count == 5:
            x = self.particles.position.numpy()
            x[30, 0] = np.nan
            self.particles.position.assign(x)


def test_non_finite_run_stops_and_keeps_snapshots(tmp_path):
    config = scene("isothermal_shock", **{"run.output_interval": 0.5})
    sim = BlowsUpAtStep(config, device="cpu", out=tmp_path)
    with pytest.raises(SimulationError, match="step 5"):
        sim.run(figure=False)
    kept = sorted(p.name for p in (tmp_path / "snapshots").iterdir())
    assert kept == [f"snap_{k:05d}.h5" for k in range(len(kept))] and len(kept) >= 3


class BlowsUpInABlock(Simulation):
    """A captured run whose velocities turn to NaN after its first block of replays."""

    def run_block(self):
        diag = super().run_block()
        if self.graph.graph is not None and not hasattr(self, "poisoned_after"):
            self.poisoned_after = self.step_count
            v = self.particles.velocity_half_step.numpy()
            v[30, 0] = np.nan
            self.particles.velocity_half_step.assign(v)
        return diag


def test_non_finite_replayed_step_names_its_step(tmp_path):
    config = scene("isothermal_shock", **{"run.output_interval": 4.0, "run.graph": "on"})
    sim = BlowsUpInABlock(config, device="cpu", out=tmp_path)
    with pytest.raises(SimulationError, match="step ([0-9]+)") as error:
        sim.run(figure=False)
    assert f"step {sim.poisoned_after + 1} " in str(error.value)
    assert (tmp_path / "snapshots" / "snap_00000.h5").exists()
