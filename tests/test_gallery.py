"""docs/gallery.md shows every figure under docs/, each with a command, and links only files that exist."""

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_gallery_shows_every_figure():
    text = (DOCS / "gallery.md").read_text()
    shown = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    figures = sorted(str(p.relative_to(DOCS)) for p in DOCS.rglob("*.png"))
    assert sorted(shown) == figures
    for link in re.findall(r"\]\(([^)]+)\)", text):
        assert (DOCS / link).is_file(), link


def test_every_figure_has_its_command():
    sections = (DOCS / "gallery.md").read_text().split("\n### ")[1:]
    assert sections
    for section in sections:
        assert re.search(r"`(warpsph|python tools/)[^`]*`", section), section.splitlines()[0]
