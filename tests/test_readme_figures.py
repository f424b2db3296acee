"""The figures the README and docs quote are the ones docs/results.json recorded (issue 15, item 5).

docs/results.json is written by `python tools/record_results.py` (see its docstring): each entry
holds the measured value, the text a doc shows for it, and the command, commit and machine that
measured it. Here every entry's quote must stand in its doc, exactly once (in the one line its
"line" names, where it names one), so a doc whose number differs from the record fails. Nothing
is run: the test reads two text files.
"""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results.json"
REQUIRED = ("value", "quote", "command", "commit", "machine", "date")


def normalised(text: str) -> str:
    """Runs of white space (line breaks of wrapped prose, aligned columns) as one space."""
    return re.sub(r"\s+", " ", text).strip()


def problems(results: dict, read_doc) -> list[str]:
    """What is wrong between the entries and the docs (`read_doc(name) -> text`); empty when all agree."""
    found = []
    for key, e in sorted(results.items()):
        missing = [field for field in REQUIRED if field not in e or e[field] in (None, "")]
        if missing:
            found.append(f"{key}: no {', '.join(missing)}")
            continue
        doc = e.get("doc", "README.md")
        try:
            text = read_doc(doc)
        except FileNotFoundError:
            found.append(f"{key}: its doc {doc} does not exist")
            continue
        quote = normalised(e["quote"])
        where = text
        if e.get("line"):
            lines = [line for line in text.splitlines() if e["line"] in line]
            if len(lines) != 1:
                found.append(f"{key}: {len(lines)} lines of {doc} hold {e['line']!r} (one must)")
                continue
            where = lines[0]
        count = normalised(where).count(quote)
        if count != 1:
            place = f"the line {e['line']!r} of {doc}" if e.get("line") else doc
            found.append(f"{key}: {place} holds {e['quote']!r} {count} times, not once "
                         f"(recorded {e['value']!r} on {e['machine']}, commit {e['commit']})")
    return found


def read_doc(name: str) -> str:
    return (ROOT / name).read_text()


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads(RESULTS.read_text())


def test_every_quote_stands_in_its_doc(results):
    assert results, "docs/results.json holds no entries"
    assert problems(results, read_doc) == []


def test_entries_say_how_and_where_they_were_measured(results):
    for key, e in results.items():
        assert e["command"].startswith("python "), key
        assert re.fullmatch(r"[0-9a-f]{7,40}(\+dirty)?", e["commit"]), (key, e["commit"])
        assert e["machine"].strip(), key
        assert isinstance(e["value"], (int, float, list)), key


def test_a_changed_number_in_the_readme_is_caught(results):
    """Change one digit of one recorded figure in a copy of its doc: the check must name that entry."""
    readme_keys = [k for k, e in results.items() if e.get("doc", "README.md") == "README.md"
                   and re.search(r"\d", e["quote"])]
    assert readme_keys, "no README figure recorded"
    for key in readme_keys:
        e = results[key]
        text = read_doc("README.md")
        digit = re.search(r"\d", e["quote"])
        changed_quote = e["quote"][:digit.start()] + str((int(digit.group()) + 1) % 10) + e["quote"][digit.end():]
        # the quote's text as the README writes it (wrapped or aligned): replace it where it stands
        pattern = r"\s+".join(re.escape(part) for part in e["quote"].split())
        if e.get("line"):
            lines = text.splitlines()
            k = next(i for i, line in enumerate(lines) if e["line"] in line)
            lines[k] = re.sub(pattern, lambda _m: changed_quote, lines[k], count=1)
            changed = "\n".join(lines)
        else:
            changed = re.sub(pattern, lambda _m: changed_quote, text, count=1)
        assert changed != text, key
        report = problems({key: e}, lambda name: changed if name == "README.md" else read_doc(name))
        assert len(report) == 1 and report[0].startswith(key + ":"), (key, report)


def test_the_checker_reads_wrapped_prose_and_rejects_doubles():
    entry = {"value": 1.5, "quote": "runs 8.4 million particles in 15.6 ms", "command": "python x",
             "commit": "abc1234", "machine": "GPU", "date": "2026-01-01T00:00:00+00:00"}
    wrapped = "It runs 8.4 million\nparticles in 15.6 ms, on one card."
    assert problems({"k": entry}, lambda _n: wrapped) == []
    assert problems({"k": entry}, lambda _n: wrapped + " Again: runs 8.4 million particles in 15.6 ms.") != []
    assert problems({"k": {**entry, "machine": ""}}, lambda _n: wrapped) == ["k: no machine"]
    row = {**entry, "quote": "velocity -0.32%", "line": "| shock, 94 particles |"}
    table = "| shock, 94 particles | velocity -0.32% |\n| shock, 140 particles | velocity -0.32% |"
    assert problems({"k": row}, lambda _n: table) == []
    assert problems({"k": row}, lambda _n: table.replace("-0.32% |\n", "-0.33% |\n")) != []


def test_bench_reports_give_the_gpu_figures_with_the_card_as_machine(tmp_path):
    """tools/bench.py's own tables, with made-up timings (nothing is recorded): the recorder finds
    the rows BENCH_FIGURES names and words them as the README does."""
    import sys

    sys.path.insert(0, str(ROOT / "tools"))
    import bench
    import record_results

    step = [{"N": 8388608, "precision": "float32", "order": "cell", "cells": 2, "neighbours": 57.0,
             "candidates": 210.0, "measured": name, "seconds": seconds, "floor": 1e-3, "bytes": 135.0}
            for name, seconds in (("density+force", 0.015), ("full step", 0.0156), ("graph step", 0.0158))]
    tree = [{"N": 8388608, "precision": "float32", "method": "tree, theta = 0.5", "seconds": 0.1304,
             "interactions": 2799.0, "bytes": 378.0}]
    report = tmp_path / "bench.md"
    report.write_text("# warpsph benchmark: TEST CARD\n\n" + bench.main_table(step, "TEST CARD") + "\n\n"
                      + bench.gravity_table(tree, "TEST CARD") + "\n")
    found, unused = record_results.bench_entries(report)
    quotes = {key: (figure.quote, card) for key, (figure, card) in found.items()}
    assert quotes["gpu.step_8M.ms"] == ("8.4 million particles in 15.6 ms", "TEST CARD")
    assert quotes["gpu.step_8M.particles_per_s"] == ("(5.4e8 particles/s)", "TEST CARD")
    assert quotes["gpu.tree_8M.s"] == ("8.4 million particles in 0.13 s", "TEST CARD")
    assert {row["measured"] for row in unused} == {"density+force", "graph step"}
