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
