"""Run folders never mix runs: a folder is claimed (locked) before any work, --overwrite removes the
old run's files first, the log is flushed row by row and continued by a restart without gaps or
repeated steps, and a write that fails is one line, exit status 4, with earlier snapshots intact."""

import os
import subprocess
import sys

import numpy as np
import pytest

from warpsph.cli import main
from warpsph.config import ConfigError, load_scene
from warpsph.io import load_snapshot
from warpsph.run_folder import LOG_NAME, RunFolder, read_log
from warpsph.simulation import Simulation

from conftest import SCENES, device, scene

SHORT = {"run.end_time": 4.0, "run.output_interval": 1.0}


def short_scene(tmp_path, end_time: float):
    path = tmp_path / f"shock_{end_time:g}.toml"
    path.write_text((SCENES / "isothermal_shock.toml").read_text().replace("end_time = 20.0", f"end_time = {end_time}"))
    return str(path)


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_overwrite_removes_the_old_runs_files_and_nothing_else(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", short_scene(tmp_path, 8.0), "--out", str(out), "--device", device(), "--quiet"]) == 0
    assert len(RunFolder(out).snapshot_paths()) == 9
    (out / "notes.txt").write_text("mine")
    assert main(["run", short_scene(tmp_path, 3.0), "--out", str(out), "--device", device(), "--quiet",
                 "--overwrite"]) == 0
    names = [p.name for p in RunFolder(out).snapshot_paths()]
    assert names == [f"snap_{k:05d}.h5" for k in range(4)]  # not the old run's snap_00004 ... 8
    assert (out / "notes.txt").read_text() == "mine"
    assert read_log(out)["time"][-1] == 3.0
    assert "t = 3 " in capsys.readouterr().out


def test_a_folder_in_use_is_refused(tmp_path):
    config = scene("isothermal_shock", **SHORT)
    first = Simulation(config, device=device(), out=tmp_path / "run")
    with pytest.raises(ConfigError, match="in use by another warpsph run"):
        Simulation(config, device=device(), out=tmp_path / "run")
    first.run(figure=False)  # the first run gives the folder up when it ends
    with pytest.raises(ConfigError, match="gave its folder up"):
        first.run(figure=False)
    with pytest.raises(ConfigError, match="already holds a run"):
        Simulation(config, device=device(), out=tmp_path / "run")
    Simulation(config, device=device(), out=tmp_path / "run", overwrite=True).run(figure=False)


def test_a_second_process_is_refused_while_the_folder_is_claimed(tmp_path):
    out = tmp_path / "run"
    RunFolder(out).claim()
    code = "import sys; from warpsph.cli import main; sys.exit(main(sys.argv[1:]))"
    result = subprocess.run([sys.executable, "-c", code, "run", short_scene(tmp_path, 2.0), "--out", str(out),
                             "--device", device(), "--quiet"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert f"in use by another warpsph run (pid {os.getpid()})" in one_line(result.stderr)
    assert sorted(os.listdir(out)) == [".lock"]


def test_a_folder_whose_run_is_writing_its_first_files_is_in_use(tmp_path):
    """The second claim comes while the first run has its lock and a temporary config file but no
    config.toml yet: it is told the folder is in use, not that the folder holds no run."""
    first = RunFolder(tmp_path / "run")
    first.claim()
    (tmp_path / "run" / ".config.toml.partial").write_text("[scene]\n")
    with pytest.raises(ConfigError, match="in use by another warpsph run"):
        RunFolder(tmp_path / "run").claim()
    first.release()


def test_restart_into_a_folder_holding_another_run_is_refused(tmp_path):
    config = scene("isothermal_shock", **SHORT)
    Simulation(config, device=device(), out=tmp_path / "a").run(figure=False)
    Simulation(config, device=device(), out=tmp_path / "b").run(figure=False)
    with pytest.raises(ConfigError, match="already holds a run"):
        Simulation.from_snapshot(RunFolder(tmp_path / "a").snapshot_path(2), device=device(), out=tmp_path / "b")


def test_a_non_empty_folder_without_a_run_is_refused(tmp_path, capsys):
    (tmp_path / "thesis.tex").write_text("keep")
    for overwrite in ([], ["--overwrite"]):
        assert main(["run", short_scene(tmp_path, 2.0), "--out", str(tmp_path), "--device", device(), *overwrite]) == 2
        assert "not empty and holds no run" in one_line(capsys.readouterr().err)
    assert sorted(os.listdir(tmp_path)) == ["shock_2.toml", "thesis.tex"]


def test_a_run_refused_before_any_work_leaves_no_folder(tmp_path, monkeypatch):
    monkeypatch.setattr("warpsph.memory.available_host_memory", lambda: 8 << 30)  # 8 GiB free, on any host
    config = scene("isothermal_shock", **{"initial.n_particles": 900_000_000})  # needs ~550 GiB
    with pytest.raises(ConfigError, match="GiB"):
        Simulation(config, device=device(), out=tmp_path / "run")
    assert not (tmp_path / "run").exists()


class ReadsItsLog(Simulation):
    """Checks, at every snapshot, that the log on disk already holds every row up to it."""

    def record_state(self, diag):
        going_on = super().record_state(diag)
        with open(self.out.path / LOG_NAME) as f:
            self.rows_on_disk.append((len(f.readlines()) - 1, self.step_count + 1))
        return going_on


def test_the_log_is_on_disk_row_by_row(tmp_path):
    sim = ReadsItsLog(scene("isothermal_shock", **SHORT), device=device(), out=tmp_path)
    sim.rows_on_disk = []
    sim.run(figure=False)
    assert len(sim.rows_on_disk) == 9 and all(rows == steps for rows, steps in sim.rows_on_disk)


def test_restart_after_a_crash_continues_the_log_without_gaps_or_repeats(tmp_path):
    Simulation(scene("isothermal_shock", **SHORT), device=device(), out=tmp_path).run(figure=False)
    whole = (tmp_path / LOG_NAME).read_text()
    lines = whole.splitlines(keepends=True)
    (tmp_path / LOG_NAME).write_text("".join(lines[:6]) + lines[6][:20])  # a crash: the last row cut short
    Simulation.from_snapshot(RunFolder(tmp_path).snapshot_path(2), device=device()).run(figure=False)
    assert (tmp_path / LOG_NAME).read_text() == whole
    assert np.array_equal(read_log(tmp_path)["step"], np.arange(len(lines) - 1))


LIMITED_FILES = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), int(sys.argv[1])))
from warpsph.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("limit,failing,kept", [
    (30_000, "snapshots/snap_00000.h5", "no snapshots are kept"),
    (50_000, "isothermal_shock.png", "snapshots snap_00000.h5 ... snap_00004.h5 are kept"),
])
def test_a_full_disk_is_one_line_exit_4_and_keeps_earlier_snapshots(tmp_path, limit, failing, kept):
    """Files limited to `limit` bytes (RLIMIT_FSIZE: a write past it fails with EFBIG, as on a full
    disk). The shock's snapshots are 40 kB and its figure 58 kB: at 30 kB the first snapshot
    fails, at 50 kB the figure, after every snapshot was written. The same run without the limit
    first, so that Warp's kernel cache and matplotlib's font cache, written on first use, are
    there already (a fresh machine would otherwise fail on them, not on the run's own files)."""
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-c", LIMITED_FILES, str(1 << 40), "run", short_scene(tmp_path, 4.0), "--out",
                    str(tmp_path / "warm"), "--device", device(), "--quiet"], capture_output=True, timeout=120,
                   check=True)
    result = subprocess.run([sys.executable, "-c", LIMITED_FILES, str(limit), "run", short_scene(tmp_path, 4.0),
                             "--out", str(out), "--device", device(), "--quiet"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 4, result.stderr
    line = one_line(result.stderr)
    assert f"{out / failing}: cannot write (File too large); {kept}" in line
    assert not [p for p in out.rglob("*") if "partial" in p.name]
    for path in RunFolder(out).snapshot_paths():
        load_snapshot(path)
    assert len(RunFolder(out).snapshot_paths()) == (0 if limit < 40_000 else 5)


def test_restart_in_place_onto_a_log_with_a_gap_is_refused(tmp_path):
    """Rows lost before the snapshot's step (the log damaged, not merely cut after it): the restart
    would leave a gap, so it is refused and the log left as it was."""
    Simulation(scene("isothermal_shock", **SHORT), device=device(), out=tmp_path).run(figure=False)
    lines = (tmp_path / LOG_NAME).read_text().splitlines(keepends=True)
    damaged = "".join(lines[:3] + lines[4:])  # step 2's row gone
    (tmp_path / LOG_NAME).write_text(damaged)
    with pytest.raises(ConfigError, match="only up to 1; continuing it would leave a gap"):
        Simulation.from_snapshot(RunFolder(tmp_path).snapshot_path(3), device=device()).run(figure=False)
    assert (tmp_path / LOG_NAME).read_text() == damaged
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name or p.name == ".lock"]


KILLED_AFTER_SNAPSHOT_3 = """
import os, signal, sys
sys.path.insert(0, sys.argv[1])
from conftest import scene
from warpsph.simulation import Simulation


class Killed(Simulation):
    def record_state(self, diag):
        going_on = super().record_state(diag)
        if self.next_output == 4:  # snapshot 3 written: die as kill -9 would, nothing flushed or closed
            os.kill(os.getpid(), signal.SIGKILL)
        return going_on


Killed(scene("isothermal_shock", **{"run.end_time": 6.0, "run.output_interval": 1.0}), device=sys.argv[3],
       out=sys.argv[2]).run(figure=False)
"""


def test_after_kill_9_the_log_holds_every_row_and_a_restart_continues_it_bit_for_bit(tmp_path):
    """A run killed by SIGKILL right after snapshot 3: the log on disk holds every row up to it,
    the lock it held does not block the restart, and the restart in place from snapshot 3 leaves
    the log and the last snapshot byte for byte those of an uninterrupted run."""
    out = tmp_path / "killed"
    tests = str(SCENES.parent / "tests")
    result = subprocess.run([sys.executable, "-c", KILLED_AFTER_SNAPSHOT_3, tests, str(out), device()], capture_output=True,
                            timeout=120)
    assert result.returncode == -9
    snap3 = load_snapshot(RunFolder(out).snapshot_path(3))
    assert np.array_equal(read_log(out)["step"], np.arange(snap3.step + 1))
    whole = tmp_path / "whole"
    Simulation(scene("isothermal_shock", **{"run.end_time": 6.0, "run.output_interval": 1.0}), device=device(),
               out=whole).run(figure=False)
    assert main(["run", "--restart", str(RunFolder(out).snapshot_path(3)), "--device", device(), "--quiet"]) == 0
    assert (out / LOG_NAME).read_bytes() == (whole / LOG_NAME).read_bytes()
    last = load_snapshot(RunFolder(out).snapshot_path(6)), load_snapshot(RunFolder(whole).snapshot_path(6))
    for name, values in last[0].particles.items():
        assert np.array_equal(values, last[1].particles[name]), name


def test_two_runs_started_together_into_one_folder_do_not_mix(tmp_path):
    """Two processes, a 2-unit and an 8-unit shock, into one --out at once: one runs, the other is
    refused in one line (the folder in use, or already holding the first's run), and the folder
    holds one run: its configuration's end time is its last snapshot's time."""
    out = tmp_path / "run"
    code = "import sys; from warpsph.cli import main; sys.exit(main(sys.argv[1:]))"
    runs = [subprocess.Popen([sys.executable, "-c", code, "run", short_scene(tmp_path, t), "--out", str(out),
                              "--device", device(), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True) for t in (2.0, 8.0)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in runs]
    assert sorted(rc for rc, _ in results) == [0, 2], results
    refusal = one_line(next(err for rc, err in results if rc == 2))
    assert "in use by another warpsph run" in refusal or "already holds a run" in refusal
    end_time = load_snapshot(RunFolder(out).snapshot_paths()[-1]).config["run"]["end_time"]
    assert load_snapshot(RunFolder(out).snapshot_paths()[-1]).time == end_time
    assert read_log(out)["time"][-1] == end_time
    assert load_scene(out / "config.toml")["run"]["end_time"] == end_time
    assert len(RunFolder(out).snapshot_paths()) == int(end_time) + 1


def test_restart_of_a_stray_snapshot_in_place_is_refused_untouched(tmp_path, capsys):
    """A snapshot outside RUN/snapshots/: its 'run folder' (two levels up) holds no run, so the
    restart in place is refused, and nothing (not even a lock) is written there."""
    Simulation(scene("isothermal_shock", **SHORT), device=device(), out=tmp_path / "run").run(figure=False)
    stray = tmp_path / "a" / "b" / "snap.h5"
    stray.parent.mkdir(parents=True)
    stray.write_bytes(RunFolder(tmp_path / "run").snapshot_path(1).read_bytes())
    assert main(["run", "--restart", str(stray), "--device", device()]) == 2
    assert "holds no run (no config.toml) to continue" in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "run"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]
