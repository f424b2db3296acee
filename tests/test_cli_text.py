"""What the command tells a newcomer: its version, help without tracker references, particle counts."""

import re

import pytest

from warpsph import __version__
from warpsph.cli import main, parser, particle_count


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"warpsph {__version__}"


@pytest.mark.parametrize("command", [None, "run", "compare", "render", "info"])
def test_help_cites_no_issue_numbers(command):
    top = parser()
    helps = top.format_help()
    if command is not None:
        helps = top._subparsers._group_actions[0].choices[command].format_help()
    assert helps.strip()
    assert not re.search(r"issue|#\d", helps, re.IGNORECASE)


@pytest.mark.parametrize("kinds, text", [
    ({"gas": 94, "fixed": 20, "point masses": 0}, "94 gas + 20 fixed particles"),
    ({"gas": 2000, "fixed": 0, "point masses": 0}, "2000 gas particles"),
    ({"gas": 1000, "fixed": 0, "point masses": 1}, "1000 gas particles + 1 point mass"),
])
def test_particle_count(kinds, text):
    assert particle_count(kinds) == text


def test_the_last_line_names_a_figure_only_where_one_is_drawn(tmp_path, capsys):
    """The random blob's experiment draws no figure (the shock's does): the run's last line says
    what its folder holds, and the folder holds no PNG."""
    from conftest import SCENES, device

    scene = tmp_path / "blob.toml"  # to t = 0.4, inside the scene's limit of 37 steps
    scene.write_text((SCENES / "random_blob_cloud.toml").read_text().replace("end_time = 1.5", "end_time = 0.4"))
    out_dir = tmp_path / "run"
    assert main(["run", str(scene), "--out", str(out_dir), "--quiet", "--device", device()]) == 0
    out = capsys.readouterr().out
    assert f"; snapshots and diagnostics.csv are in {out_dir}\n" in out
    assert not list(out_dir.glob("*.png"))
    shock = tmp_path / "shock"
    assert main(["run", str(SCENES / "isothermal_shock.toml"), "--out", str(shock), "--quiet", "--device", device()]) == 0
    assert f"; snapshots, diagnostics.csv and the figure are in {shock}\n" in capsys.readouterr().out
    assert (shock / "isothermal_shock.png").is_file()
