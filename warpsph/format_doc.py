"""docs/snapshot_format.md, written from the code's own tables: every snapshot field and attribute
and every diagnostics.csv column, with its units.

    python -m warpsph.format_doc > docs/snapshot_format.md

tests/test_format_doc.py fails when the file differs from what this writes.
"""

from .io import DESCRIPTIONS, INTEGRATOR_DESCRIPTIONS
from .diagnostics import LOG
from .snapshot_checks import FLAGS, FORMAT_VERSION, RESTART_ARRAYS, VECTORS
from .units import Units

INTRO = f"""# Snapshot and log format

Written by `python -m warpsph.format_doc` from the code's tables; do not edit by hand.

A snapshot is one HDF5 file (format `warpsph-snapshot`, version {FORMAT_VERSION}). Every dataset has the
attributes `description`, `units` and `cgs_factor`. `units` is a string that unyt parses
(`unyt.Unit(s)`; the code units need yt's `code_*` units registered) and astropy too
(`astropy.units.Unit(s)`; astropy writes `dimensionless` as `""`); `cgs_factor` multiplies a value
in the file to give cgs. The file's unit system is
the root attribute `unit_system`: `SI`, or `code (G = 1)` for scenes with `[units] system = "code"`,
whose units (`code_length`, `code_mass`, `code_time`) have no physical scale: their `cgs_factor`
is NaN. Units that depend on the dimension d of the run are given for d = 1 / 2 / 3. Integer
fields are `dimensionless`.

The rows of `/particles` are in id order (`id` = 0 ... N-1, or with gaps where sinks took gas in:
a new sink's id is one above the run's largest); `run_order` gives each row's place in
the run's memory, where the gas is kept in neighbour-grid order, so that a restart continues bit
for bit. Point masses (`point_mass` = 1) come last. `warpsph export` writes the same data in the
layouts of other codes (SWIFT, Gadget, VTK, XDMF); its SWIFT and Gadget files hold their numbers in
Gadget's default units (1 kpc, 1e10 Msun, 1 km/s), which yt and swiftsimio both read by themselves
(`warpsph/export.py` says what each reads).
"""


def _units(quantity: str, system: str) -> str:
    names = [Units(system, dim=d).unit_string(quantity) for d in (1, 2, 3)]
    return names[0] if len(set(names)) == 1 else " / ".join(names)


def _cgs(quantity: str) -> str:
    factors = [f"{Units('si', dim=d).cgs_factor(quantity):g}" for d in (1, 2, 3)]
    return factors[0] if len(set(factors)) == 1 else " / ".join(factors)


def particle_table() -> list:
    rows = ["| field | shape, type | units (SI) | cgs factor (SI) | units (code) | description |",
            "|---|---|---|---|---|---|"]
    for name, (description, quantity) in DESCRIPTIONS.items():
        shape = ("(N, 3)" if name in VECTORS else "(N,)") + (", int32" if name in FLAGS else ", float")
        rows.append(f"| `{name}` | {shape} | `{_units(quantity, 'si')}` | {_cgs(quantity)} | "
                    f"`{_units(quantity, 'code')}` | {description} |")
    return rows


def log_table() -> list:
    rows = ["| column | units (SI) | units (code) | description |", "|---|---|---|---|"]
    for name, quantity, description in LOG:
        rows.append(f"| `{name}` | `{_units(quantity, 'si')}` | `{_units(quantity, 'code')}` | {description} |")
    return rows


def document() -> str:
    """The whole of docs/snapshot_format.md."""
    integrator = [f"| `{k}` | {v} |" for k, v in INTEGRATOR_DESCRIPTIONS.items()]
    parts = [
        INTRO,
        "## `/` (root attributes)\n",
        "`format`, `format_version`, `code`, `code_version`, `time` (in the scene's units), `step`, "
        "`dimension`, `precision`, `units` (`si` or `code`), `unit_system`, `length_unit_m`, `mass_unit_kg`, "
        "`time_unit_s` (the code units in SI; G = 1 inside), `scene`, `config_toml` (the resolved "
        "configuration as TOML).\n",
        "## `/particles`\n",
        "Floats are float64 in SI scenes and of the run's precision in code-unit scenes.\n",
        *particle_table(), "",
        "## `/integrator` (attributes, code units)\n",
        "The state a restart needs beside the particles; NaN where the run's rules do not use it.\n",
        "| attribute | meaning |", "|---|---|", *integrator, "",
        "## `/restart` and `/config`\n",
        f"`/restart` (SI scenes only): {', '.join(f'`{n}`' for n in RESTART_ARRAYS)} in code units, rows as "
        "in `/particles`, values exactly as the run held them. `/config/<section>`: the resolved configuration, "
        "one attribute per key.\n",
        "## Index snapshots (split runs with `--snapshot-files ranks`)\n",
        "A split run may write each snapshot as one file per rank and an index: "
        "`snapshots/snap_KKKKK.ranks/rank_RRRR.h5` hold rank R's particles (format `warpsph-rank-file`, "
        "attributes `snapshot`, `time`, `step`, `rank`, `ranks`, `first_row`, `rows`; its `/particles` and "
        "`/restart` as above, the rows in the rank's memory order), and `snapshots/snap_KKKKK.h5` is the "
        "snapshot itself, with the root attributes, "
        "`/config` and `/integrator` above, every `/particles` and `/restart` dataset an HDF5 virtual dataset "
        "over the rank files (named relative to the index). A reader of HDF5 reads it as any snapshot; its "
        "rows are in rank order (`run_order` = 0 ... N-1): sort by `id` for id order (`load_snapshot` does). "
        "The rows of a missing rank file read as the fill value (NaN, -1) in HDF5 itself; warpsph checks "
        "every rank file before it reads.\n",
        "## `diagnostics.csv`\n",
        "One row per step, in the scene's units (SI or code); a header line names the columns.\n",
        *log_table(),
    ]
    return "\n".join(parts) + "\n"


if __name__ == "__main__":
    print(document(), end="")
