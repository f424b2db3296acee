"""Bad scene files: one line naming the key and what is allowed, exit status 2, nothing written.
A run that goes non-finite stops naming the step and keeps its earlier snapshots."""

import numpy as np
import pytest
import warp as wp

from warpsph.cli import main
from warpsph.simulation import Simulation, SimulationError

from conftest import SCENES, device, scene

BASE = (SCENES / "isothermal_shock.toml").read_text()


def edited(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new)


CASES = {
    "unknown key": (edited("lax_alpha = 0.95", "lax_alpha = 0.95\nlax_beta = 1.0"), "unknown key 'lax_beta'"),
    "unknown section": (BASE + "\n[radiation]\nalpha = 1.0\n", "unknown section [radiation]"),
    "wrong type": (edited("h = 3.0", 'h = "three"'), "[smoothing_length] h"),
    "negative h": (edited("h = 3.0", "h = -3.0"), "[smoothing_length] h = -3.0 is out of range"),
    "zero h": (edited("h = 3.0", "h = 0.0"), "[smoothing_length] h = 0.0"),
    "zero mass": (edited("low_density = 1.0", "low_density = 0.0"), "[initial] low_density"),
    "negative time": (edited("end_time = 20.0", "end_time = -1.0"), "[run] end_time"),
    "unknown kernel": (edited('kernel = "gaussian"', 'kernel = "tophat"'), "allowed: one of gaussian, polynomial"),
    "unknown device": (edited('precision = "float64"', 'precision = "float64"\ndevice = "tpu"'), "[run] device"),
    "unknown builder": (edited('builder = "isothermal_shock"', 'builder = "sedov"'), "builder = 'sedov'"),
    "not toml": ("[run\nend_time = 1", "not valid TOML"),
    "name a path": (edited('name = "isothermal_shock"', 'name = "../x"'), "[scene] name = '../x'"),
    "name absolute": (edited('name = "isothermal_shock"', 'name = "/tmp/x"'), "[scene] name = '/tmp/x'"),
    "name hidden": (edited('name = "isothermal_shock"', 'name = ".x"'), "not starting with '.'"),
    "long description": (edited('description = "', 'description = "' + "x" * 10_001), "at most 10000"),
    "nested too deeply": (BASE + "\n[x]\na = " + "[" * 3002 + "]" * 3002 + "\n", "nested too deeply"),
    "n beyond the cap": (edited("n_particles = 94", "n_particles = 100000000000000000000000000"),
                         "an integer in 4 ... 1000000000"),
    "n that cannot fit": (edited("n_particles = 94", "n_particles = 900000000"), "GiB on host"),
    "huge length": (edited("x_max = 171.0", "x_max = 1e308"), "in code units"),
    "tiny h": (edited("h = 3.0", "h = 1e-300"), "in code units"),
    "infinite value": (edited("x_max = 171.0", "x_max = inf"), "is not finite"),
    "too many outputs": (edited("output_interval = 1.0", "output_interval = 1e-300"), "at most 100000"),
    "SI unit too small": (edited("[run]", '[units]\nsystem = "si"\nlength = 1e-300\n\n[run]'), "[units] length"),
    "SI value beyond code range": (edited("h = 3.0", "h = 1e16").replace(
        "[run]", '[units]\nsystem = "si"\nlength = 1e-15\n\n[run]'), "h = 1e+16 is 1e+31 in code units"),
    # a value that underflows to 0 in the conversion (5e-324 m in lengths of 1e15 m): refused, not taken as 0
    "SI value lost in code units": (edited("h = 3.0", "h = 5e-324").replace(
        "[run]", '[units]\nsystem = "si"\nlength = 1e15\n\n[run]'), "h = 5e-324 is 0 in code units"),
    "empty device": (edited('precision = "float64"', 'precision = "float64"\ndevice = ""'), "[run] device = ''"),
    "tiny Gaussian cut": (edited("gaussian_cutoff = 3.0", "gaussian_cutoff = 1e-30"), "allowed: a number in [1, 10]"),
    "builder not a string": (edited('builder = "isothermal_shock"', "builder = [1]"), "builder = [1]"),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_scene_is_one_line_exit_2_nothing_written(tmp_path, capsys, monkeypatch, case):
    monkeypatch.setattr("warpsph.memory.available_host_memory", lambda: 8 << 30)  # 8 GiB free, on any host
    text, expected = CASES[case]
    path = tmp_path / "scene.toml"
    path.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--device", device()]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not out.exists()


def test_scene_file_that_is_not_a_text_file_is_one_line(tmp_path, capsys):
    """A directory, a non-UTF-8 file, /dev/zero (read with a bound, not for ever), a file over 1 MiB."""
    (tmp_path / "latin1.toml").write_bytes(BASE.replace("Gingold", "G\xf6ngold").encode("latin-1"))
    (tmp_path / "big.toml").write_text(BASE + "#" * (1 << 20))
    cases = {str(tmp_path): "is a directory", str(tmp_path / "latin1.toml"): "not UTF-8",
             "/dev/zero": "larger than 1048576 bytes", str(tmp_path / "big.toml"): "larger than 1048576 bytes"}
    for path, expected in cases.items():
        assert main(["run", path, "--out", str(tmp_path / "run"), "--device", device()]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "run").exists()


def test_empty_device_argument_is_refused(tmp_path, capsys):
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(tmp_path / "run"), "--device", ""]) == 2
    assert "device '' is unknown" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("out,expected", [("file", "File exists"), ("file/run", "Not a directory"),
                                          ("/proc/warpsph_run", "cannot use as a run folder")])
def test_out_that_cannot_be_a_folder_is_one_line(tmp_path, capsys, out, expected):
    (tmp_path / "file").write_text("x")
    target = out if out.startswith("/") else str(tmp_path / out)
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", target, "--device", device()]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert (tmp_path / "file").read_text() == "x"


def test_max_steps_before_end_time_is_not_done(tmp_path, capsys):
    path = tmp_path / "scene.toml"
    path.write_text(edited('precision = "float64"', 'precision = "float64"\nmax_steps = 3'))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--device", device(), "--quiet"]) == 5
    captured = capsys.readouterr()
    assert "done" not in captured.out
    assert "stopped at run.max_steps = 3 steps, at t = 1.75 before the end time 20" in captured.err


def test_description_round_trips_and_control_characters_stay_off_the_terminal(tmp_path, capsys):
    """A description with a newline, quotes, a backslash and an ESC sequence is written back to
    config.toml and each snapshot as it was (tomli-w), and nothing the program prints carries
    the ESC."""
    from warpsph.config import load_scene
    from warpsph.io import load_snapshot

    text = r'a\nb \"c\" \\d \u001b[2J'  # TOML escapes
    path = tmp_path / "scene.toml"
    path.write_text(edited('description = "Gingold & Monaghan (1982) Sec. 5a: isothermal shock, 94 particles"',
                           f'description = "{text}"').replace("end_time = 20.0", "end_time = 2.0"))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--device", device(), "--quiet"]) == 0
    description = load_scene(path)["scene"]["description"]
    assert description == 'a\nb "c" \\d \x1b[2J'
    assert load_scene(out / "config.toml")["scene"]["description"] == description
    assert load_snapshot(out / "snapshots" / "snap_00002.h5").config["scene"]["description"] == description
    assert main(["run", "--restart", str(out / "snapshots" / "snap_00001.h5"), "--device", device(), "--quiet"]) == 0
    assert main(["run", "--restart", str(tmp_path / "\x1b[31mnope.h5"), "--device", device()]) == 2
    captured = capsys.readouterr()
    assert "\x1b" not in captured.out + captured.err and "\\x1b[31mnope.h5" in captured.err


def test_render_arguments_are_checked(tmp_path, capsys):
    assert main(["render", str(tmp_path), "--fps", "-1"]) == 2
    assert "--fps -1.0; allowed" in capsys.readouterr().err
    assert main(["render", str(tmp_path), "--pixels", "100000"]) == 2
    assert "--pixels 100000; allowed" in capsys.readouterr().err


def test_compare_of_a_run_without_snapshots_is_one_line(tmp_path, capsys):
    (tmp_path / "config.toml").write_text((SCENES / "isothermal_shock.toml").read_text())
    assert main(["compare", str(tmp_path)]) == 2
    assert "no snapshots to compare" in capsys.readouterr().err


def test_compare_into_a_closed_pipe_exits_quietly(tmp_path):
    import subprocess
    import sys

    config = scene("isothermal_shock", **{"run.end_time": 2.0})
    Simulation(config, device=device(), out=tmp_path).run(figure=False)
    code = "import sys; from warpsph.cli import main; sys.exit(main(sys.argv[1:]))"
    reader = subprocess.Popen([sys.executable, "-c", code, "compare", str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE)
    reader.stdout.close()  # `| head -0`: the reader is gone before anything is written
    assert reader.wait(timeout=120) == 141
    assert reader.stderr.read() == b""


def test_unavailable_device_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    absent = f"cuda:{wp.get_cuda_device_count()}"  # one past the last CUDA device here
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(out), "--device", absent]) == 2
    assert absent in capsys.readouterr().err
    assert not out.exists()


def test_existing_run_is_not_overwritten(tmp_path, capsys):
    (tmp_path / "config.toml").write_text("keep me")
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(tmp_path), "--device", device()]) == 2
    assert (tmp_path / "config.toml").read_text() == "keep me"


def blows_up_at_step(sim, step=5):
    """Make a run's positions turn to NaN after step `step`, as an unstable run's would (steps
    launched from Python: the leapfrog of its Step is wrapped)."""
    advance = sim.step.advance

    def poisoned(t_target):
        advance(t_target)
        if sim.step_count == step:
            x = sim.particles.position.numpy()
            x[30, 0] = np.nan
            sim.particles.position.assign(x)

    sim.step.advance = poisoned
    return sim


def test_non_finite_run_stops_and_keeps_snapshots(tmp_path):
    config = scene("isothermal_shock", **{"run.output_interval": 0.5, "run.graph": "off"})  # launched on CUDA too
    sim = blows_up_at_step(Simulation(config, device=device(), out=tmp_path))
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
    sim = BlowsUpInABlock(config, device=device(), out=tmp_path)
    with pytest.raises(SimulationError, match="step ([0-9]+)") as error:
        sim.run(figure=False)
    assert f"step {sim.poisoned_after + 1} " in str(error.value)
    assert (tmp_path / "snapshots" / "snap_00000.h5").exists()
