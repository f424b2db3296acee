"""tools/evrard_resolution.py: the energies of two sizes at common times, their largest differences,
and one-line errors for bad options. Evrard's sphere at N = 100 and 200 to t = 0.5 (12 and 18 steps), direct gravity
(a few seconds on the CPU)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import device

from warpsph import sittings
from warpsph.run_folder import read_log

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

import evrard_resolution  # noqa: E402


def test_two_sizes_give_their_logs_at_common_times_and_the_curves_largest_gaps(tmp_path, capsys):
    """Each row's curves are its own log interpolated at 301 times from 0 to the end (checked here
    against numpy's interpolation of diagnostics.csv read afresh), the differences are the largest
    gaps of those curves over |W(0)| of the larger N, and the total energy of each run is kept to
    the leapfrog's error of these few long steps (measured 3.4e-4 and 1.5e-4 of |E0|; asked 1e-3)."""
    assert evrard_resolution.main(["--sizes", "200,100", "--end-time", "0.5", "--gravity", "direct",
                                   "--device", device(), "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "resolution.json").read_text())
    assert [r["N"] for r in data["rows"]] == [100, 200]
    times = np.linspace(0.0, 0.5, 301)
    logs = {n: read_log(tmp_path / f"n{n}") for n in (100, 200)}
    for row in data["rows"]:
        log = logs[row["N"]]
        assert log["time"][-1] == 0.5 and row["steps"] == log["step"][-1]
        for name in ("kinetic", "internal", "gravitational", "energy"):
            np.testing.assert_allclose(row["curves"][name], np.interp(times, log["time"], log[name]), rtol=1e-14)
        assert row["energy_error_max"] < 1e-3, row["energy_error_max"]
    curve = lambda n, name: np.interp(times, logs[n]["time"], logs[n][name])  # noqa: E731
    scale = abs(logs[200]["gravitational"][0])
    (pair,) = data["differences"]
    for name in ("kinetic", "internal", "gravitational"):
        assert abs(pair[name] - np.max(np.abs(curve(100, name) - curve(200, name))) / scale) < 1e-12
        end = (logs[100][name][-1] - logs[200][name][-1]) / scale  # both logs end at t = 0.5
        assert abs(pair["end"][name] - end) < 1e-12 and abs(end) <= pair[name]
    printed = capsys.readouterr().out
    assert "| 100 |" in printed and "| 200 |" in printed and "100 vs 200" in printed
    assert (tmp_path / "resolution.png").stat().st_size > 10_000
    assert evrard_resolution.main(["--figure", "--out", str(tmp_path)]) == 0  # the table again, from the file
    assert capsys.readouterr().out.startswith((tmp_path / "resolution.md").read_text())
    (tmp_path / "resolution.json").write_text('{"rows": []}')
    assert evrard_resolution.main(["--figure", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (f"evrard_resolution: error: {tmp_path / 'resolution.json'} is not a "
                                       "resolution.json this tool wrote\n")


def test_bad_options_are_one_line(tmp_path, capsys):
    common = ["--out", str(tmp_path), "--device", device()]
    for options, error in [(["--sizes", "100"], "--sizes 100: allowed: two or more particle numbers, each 2 or more"),
                           (["--sizes", "100,x"], "--sizes 100,x: allowed: particle numbers, comma separated "
                                                  "(e.g. 10659,85272)"),
                           (["--end-time", "-1"], "--end-time must be positive, got -1.0"),
                           (["--device", "gpu"], "device 'gpu' is unknown; allowed: auto, cpu, cuda, cuda:N")]:
        assert evrard_resolution.main([*common, *options]) == 2
        assert capsys.readouterr().err == f"evrard_resolution: error: {error}\n"
    assert not (tmp_path / "resolution.json").exists()


def test_resume_keeps_the_rows_of_the_same_code_and_options_and_runs_the_rest(tmp_path, capsys):
    """--resume: a size already in resolution.json from this code, device, gravity and end time is
    not run again (its folder untouched, its row as it was); a new size is run; a row made with
    other options (here another end time) is not taken."""
    common = ["--end-time", "0.2", "--gravity", "direct", "--device", device(), "--out", str(tmp_path)]
    assert evrard_resolution.main(["--sizes", "50,100", *common]) == 0
    first = json.loads((tmp_path / "resolution.json").read_text())["rows"]
    stamp = (tmp_path / "n100" / "diagnostics.csv").stat().st_mtime_ns
    capsys.readouterr()
    assert evrard_resolution.main(["--sizes", "100,150", "--resume", *common]) == 0
    assert "N = 100: " in capsys.readouterr().out.split("kept from")[0]
    rows = json.loads((tmp_path / "resolution.json").read_text())["rows"]
    assert [r["N"] for r in rows] == [100, 150] and rows[0] == first[1]
    assert (tmp_path / "n100" / "diagnostics.csv").stat().st_mtime_ns == stamp
    other = [*common[:1], "0.1", *common[2:]]
    assert evrard_resolution.main(["--sizes", "100,150", "--resume", *other]) == 0
    assert "kept from" not in capsys.readouterr().out
    assert (tmp_path / "n100" / "diagnostics.csv").stat().st_mtime_ns != stamp
    (tmp_path / "resolution.json").write_text("[1, 2]")
    assert evrard_resolution.main(["--sizes", "100,150", "--resume", *common]) == 2
    assert capsys.readouterr().err == (f"evrard_resolution: error: {tmp_path / 'resolution.json'} is not a "
                                       "resolution.json this tool wrote; move it or leave out --resume\n")


class CutOff(Exception):
    pass


def test_a_run_cut_off_goes_on_from_its_last_snapshot_and_ends_as_one_run_would(tmp_path, monkeypatch, capsys):
    """--resume after a sitting cut off half way (here by an exception once t passes 0.1 of 0.2):
    the size goes on from its last snapshot, and its energies at the 301 times are those of the
    same size run in one sitting, to the last bit (restarts repeat a run exactly on one device);
    its wall time is unknown, its sittings 2."""
    common = ["--end-time", "0.2", "--gravity", "direct", "--device", device()]
    assert evrard_resolution.main(["--sizes", "50,100", *common, "--out", str(tmp_path / "whole")]) == 0
    whole = json.loads((tmp_path / "whole" / "resolution.json").read_text())["rows"]

    class CutOffRun(sittings.Simulation):
        def record_state(self, diag):
            if self.time > 0.1:
                raise CutOff
            return super().record_state(diag)

    with monkeypatch.context() as patch:
        patch.setattr(sittings, "Simulation", CutOffRun)
        with pytest.raises(CutOff):
            evrard_resolution.main(["--sizes", "50,100", *common, "--out", str(tmp_path / "cut")])
    capsys.readouterr()
    assert evrard_resolution.main(["--sizes", "50,100", "--resume", *common, "--out", str(tmp_path / "cut")]) == 0
    assert "N = 50: " in (printed := capsys.readouterr().out) and "2 sittings (wall time not known)" in printed
    rows = json.loads((tmp_path / "cut" / "resolution.json").read_text())["rows"]
    assert [r["sittings"] for r in rows] == [2, 1] and rows[0]["wall_s"] is None
    for cut, one in zip(rows, whole):
        assert cut["steps"] == one["steps"] and cut["curves"] == one["curves"]


def test_resume_across_goes_on_under_other_code_and_keeps_each_sittings_key(tmp_path, monkeypatch, capsys):
    """A size cut off at t = 0.1 of 0.2, then resumed after the code changed (code_version patched):
    --resume-across code goes on from its last snapshot (two sittings, the same steps and curves as
    one sitting's run, as the code is in fact unchanged) and keeps both sittings' codes; the size
    that had finished under the other code is kept (plain --resume would start both afresh:
    tests/test_sittings.py)."""
    common = ["--end-time", "0.2", "--gravity", "direct", "--device", device()]
    assert evrard_resolution.main(["--sizes", "50,100", *common, "--out", str(tmp_path / "whole")]) == 0
    whole = json.loads((tmp_path / "whole" / "resolution.json").read_text())["rows"]

    class CutOffRun(sittings.Simulation):
        def record_state(self, diag):
            if self.time > 0.1 and self.particles.count == 100:
                raise CutOff
            return super().record_state(diag)

    cut = ["--sizes", "50,100", *common, "--out", str(tmp_path / "cut")]
    with monkeypatch.context() as patch:
        patch.setattr(sittings, "Simulation", CutOffRun)
        with pytest.raises(CutOff):
            evrard_resolution.main(cut)
    first_code = json.loads((tmp_path / "cut" / "n100" / "sittings_key.json").read_text())["code"]
    monkeypatch.setattr(evrard_resolution, "code_version", lambda *files: "other")
    capsys.readouterr()
    assert evrard_resolution.main([*cut, "--resume", "--resume-across", "code"]) == 0
    rows = json.loads((tmp_path / "cut" / "resolution.json").read_text())["rows"]
    assert [r["sittings"] for r in rows] == [1, 2]
    assert [k["code"] for k in rows[1]["sitting_keys"]] == [first_code, "other"]
    assert rows[1]["steps"] == whole[1]["steps"] and rows[1]["curves"] == whole[1]["curves"]
    assert "N = 100: " in capsys.readouterr().out
    assert evrard_resolution.main([*cut, "--resume", "--resume-across", "code"]) == 0  # both kept now
    assert "kept from" in capsys.readouterr().out.split("N = 100")[1]
    assert evrard_resolution.main([*cut, "--resume-across", "card"]) == 2
    assert capsys.readouterr().err == ("evrard_resolution: error: --resume-across card: allowed: code, device "
                                       "or code,device, with --resume\n")
