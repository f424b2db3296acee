"""tools/bench_versions.py: a git ref exported and benchmarked from its own copy (CPU, tiny N)."""

import shutil
import sys
from pathlib import Path

import pytest

from conftest import device

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import bench_versions  # noqa: E402


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                    reason="needs git and a git checkout")
def test_a_ref_is_exported_and_timed_from_its_copy(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench_versions, "VERSIONS", tmp_path)
    assert bench_versions.main(["export", "HEAD"]) == 0
    assert (tmp_path / "HEAD" / "tools" / "bench.py").exists()
    assert bench_versions.main(["run", "HEAD", "--", "--device", device(), "--sizes", "1024", "--order", "cell",
                                "--repeats", "1", "--warmup", "0"]) == 0
    out = capsys.readouterr().out
    assert "1. HEAD: N = 1,024 float32 cell cells/radius 2: density+force" in out
    assert "warpsph benchmark" in (tmp_path / "HEAD.log").read_text()


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_unknown_refs_and_missing_copies_are_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench_versions, "VERSIONS", tmp_path)
    assert bench_versions.main(["export", "no-such-ref"]) == 2
    assert bench_versions.main(["run", "no-such-ref"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bench_versions: 'no-such-ref' is not a git ref of this checkout",
                   f"bench_versions: no copy of no-such-ref in {tmp_path}: run `export` first"]
