"""warpsph/sittings.py: a run cut off goes on from its last snapshot that loads and ends as one
sitting's run; a finished run is not run again; another key, or resume=False, starts afresh.
The isothermal shock (94 particles, 1D) to t = 6, a snapshot every 1 (a second or two)."""

import json

import pytest

from warpsph import sittings
from warpsph.config import load_scene
from warpsph.run_folder import read_log

from conftest import SCENES, device


class CutOff(Exception):
    pass


def config():
    c = load_scene(SCENES / "isothermal_shock.toml")
    c["run"]["end_time"] = 6.0
    return c


def cut_at(limit):
    class CutOffRun(sittings.Simulation):
        def record_state(self, diag):
            if self.time > limit:
                raise CutOff
            return super().record_state(diag)
    return CutOffRun


def test_a_run_over_three_sittings_ends_as_one_sitting_would(tmp_path, monkeypatch):
    key = {"code": sittings.code_version(), "device": device()}
    assert sittings.run_in_sittings(config(), tmp_path / "whole", device(), key) == 1
    for limit in (2.0, 4.5):
        with monkeypatch.context() as patch, pytest.raises(CutOff):
            patch.setattr(sittings, "Simulation", cut_at(limit))
            sittings.run_in_sittings(config(), tmp_path / "cut", device(), key)
    snapshots = sorted((tmp_path / "cut" / "snapshots").glob("snap_*.h5"))
    snapshots[-1].write_bytes(b"cut off mid-write")  # t = 4: the run goes on from t = 3
    assert sittings.run_in_sittings(config(), tmp_path / "cut", device(), key) == 3
    whole, cut = read_log(tmp_path / "whole"), read_log(tmp_path / "cut")
    assert list(cut) == list(whole)
    for name in whole:
        assert list(cut[name]) == list(whole[name]), name
    stamp = (tmp_path / "cut" / "diagnostics.csv").stat().st_mtime_ns
    assert sittings.run_in_sittings(config(), tmp_path / "cut", device(), key) == 3  # finished: not run again
    assert (tmp_path / "cut" / "diagnostics.csv").stat().st_mtime_ns == stamp
    assert sittings.run_in_sittings(config(), tmp_path / "cut", device(), {**key, "code": "other"}) == 1
    assert json.loads((tmp_path / "cut" / "sittings_key.json").read_text())["code"] == "other"
    assert sittings.run_in_sittings(config(), tmp_path / "cut", device(), key, resume=False) == 1
