"""Record the measured figures the README and docs quote into docs/results.json.

    python tools/record_results.py                       # every cheap measurement (seconds on a CPU)
    python tools/record_results.py --only shock_94       # the measurements whose name starts so
    python tools/record_results.py --only pressureless_collapse   # an expensive one: only when named
    python tools/record_results.py --list                # the registry and what results.json holds
    python tools/record_results.py --from-bench bench.md --bench-command "python tools/bench.py ..."
                                                         # GPU figures from a tools/bench.py report
    python tools/record_results.py --device cuda:0 --only isothermal_collapse_20000 --runs runs/record
                                                         # a run longer than a sitting: call again
                                                         # after a cut-off, it goes on from its last snapshot

Each entry of docs/results.json is

    "KEY": {"value": number or list, "quote": the text the doc shows, "doc": "README.md",
            "line": (optional) a text that marks the one line of the doc where the quote stands,
            "command": the command that measured it, "commit": git's short HEAD (+dirty),
            "machine": CPU model and cores, or the GPU's name, "date": UTC, ISO 8601}

The quote is made from the value by the measurement's own format, so a doc that quotes an entry
quotes exactly what was measured; tests/test_readme_figures.py fails when the doc's text differs.
Where one number could stand in several places (a table whose rows repeat the same words), the
entry names its row with "line".

Adding a measurement: write a function that takes a `Context` and returns {key: Figure(...)}
(or {key: (value, quote)}), and register it under a name with `@measurement("name")`; keys should
start with that name. Pass expensive=True when it takes more than a minute on a laptop's CPU: it
then runs only when `--only` names it. Keep the measuring in warpsph or tools/ (call it, do not
copy it here); here only the choice of numbers and their wording.

GPU figures come from tools/bench.py reports (its markdown, `--out FILE` or the printed text):
BENCH_FIGURES says which row and column each README figure is and how it is worded; the machine
is the device column of the bench table (the card's name). Rows found that no figure uses are
listed, so a new one is one more BENCH_FIGURES entry.
"""

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's warpsph, installed or not

RESULTS = ROOT / "docs" / "results.json"


# ---- what an entry is -----------------------------------------------------------------------------

@dataclass
class Figure:
    """A measured value and the text a doc shows for it (made from the value by `fmt`)."""

    value: Any
    fmt: str | Callable[[Any], str]
    line: str | None = None   # marks the doc's one line where the quote stands (tables)
    doc: str | None = None    # default: the measurement's doc

    @property
    def quote(self) -> str:
        return self.fmt(self.value) if callable(self.fmt) else self.fmt.format(self.value)


@dataclass
class Context:
    """What a measurement gets: the device, a scratch folder, and the command line being run."""

    device: str
    scratch: Path
    command: str
    runs: Path | None = None  # --runs: scene runs kept here, and continued where cut off


@dataclass
class Measurement:
    func: Callable[[Context], dict]
    expensive: bool
    doc: str
    about: str


REGISTRY: dict[str, Measurement] = {}


def measurement(name: str, *, expensive: bool = False, doc: str = "README.md"):
    """Register `func(context) -> {key: Figure}` under `name` (see the module's docstring)."""
    def register(func):
        REGISTRY[name] = Measurement(func, expensive, doc, (func.__doc__ or "").strip().splitlines()[0])
        return func
    return register


def sci(digits: int) -> Callable[[float], str]:
    """A number in the README's exponent style: 5.4e8, 4.7e13 (not Python's 5.4e+08)."""
    def text(v: float) -> str:
        mantissa, _, exponent = f"{v:.{digits - 1}e}".partition("e")
        return f"{mantissa}e{int(exponent)}"
    return text


# ---- the measurements -----------------------------------------------------------------------------

def _run_scene(scene: str, ctx: Context, edit: Callable[[dict], None] | None = None, folder: str = "") -> Path:
    """Run a scene file into a fresh folder of the scratch space (named `folder`, default the
    scene's stem) through warpsph's API; the folder. With --runs DIR the folder is DIR/<folder>
    instead, and a run there cut off before its end by the same code on the same device with the
    same configuration goes on from its last snapshot (warpsph/sittings.py)."""
    from warpsph.config import load_scene
    from warpsph.sittings import code_version, run_in_sittings

    config = load_scene(ROOT / scene)
    if edit is not None:
        edit(config)
    out = (ctx.runs or ctx.scratch) / (folder or Path(scene).stem)
    kept = ctx.runs is not None  # the key matters only where a run may be continued
    key = {"code": code_version(ROOT / scene), "device": machine(ctx.device), "config": config} if kept else {}
    run_in_sittings(config, out, ctx.device, key, resume=kept)
    return out


def _shock(n: int, scene: str, ctx: Context) -> dict:
    from warpsph.analysis import compare
    from warpsph.analysis.isothermal_shock import measure
    from warpsph.config import load_scene

    run = _run_scene(scene, ctx)
    config = load_scene(run / "config.toml")
    m = measure(run, config)  # what `warpsph compare` prints, as numbers
    c = config["eos"]["sound_speed"]
    row = f"| shock, {n} particles |"
    figures = {
        f"shock_{n}.speed": Figure(m["shock_speed"] / c, "shock speed {:.3f} c_s", line=row),
        f"shock_{n}.speed_exact": Figure(m["shock_speed_exact"] / c, "exact {:.3f}", line=row),
        f"shock_{n}.speed_error": Figure(m["shock_speed"] / m["shock_speed_exact"] - 1, "error " + "{:+.2%}", line=row),
        f"shock_{n}.density_error": Figure(m["rho_star"] / m["rho_star_exact"] - 1,
                                           "intermediate density {:+.2%}", line=row),
        f"shock_{n}.velocity_error": Figure(m["v_star"] / m["v_star_exact"] - 1, "velocity {:+.2%}", line=row),
    }
    if n == 94:  # the Quick start shows the whole comparison `warpsph run` prints at its end
        text = compare(run)
        figures[f"shock_{n}.compare"] = Figure(
            [m["shock_speed"] / c, m["shock_speed_exact"] / c, m["rho_star"], m["rho_star_exact"],
             m["v_star"] / c, m["v_star_exact"] / c], lambda _v, text=text: text)
    return figures


@measurement("shock_94")
def shock_94(ctx: Context) -> dict:
    """Isothermal shock (Sec. 5a), 94 particles: scenes/isothermal_shock.toml and its `warpsph compare`."""
    return _shock(94, "scenes/isothermal_shock.toml", ctx)


@measurement("shock_140")
def shock_140(ctx: Context) -> dict:
    """Isothermal shock (Sec. 5a), 140 particles: scenes/isothermal_shock_140.toml and its comparison."""
    return _shock(140, "scenes/isothermal_shock_140.toml", ctx)


def _measured_scene(scene: str, ctx: Context, measure: Callable, n: int | None = None) -> tuple[dict, str, str]:
    """Run a scene (with n_particles = `n` where given) and measure it as `warpsph compare` does:
    (measurements, the run's name: the scene's, with _<n> where given, the README table row that
    quotes them, marked by the name in backticks)."""
    from warpsph.config import load_scene

    name = Path(scene).stem + (f"_{n}" if n else "")
    edit = None if n is None else (lambda config: config["initial"].update(n_particles=n))
    run = _run_scene(scene, ctx, edit, folder=name)
    return measure(run, load_scene(run / "config.toml")), name, f"| `{name}`"


def _pressureless_collapse(scene: str, ctx: Context) -> dict:
    from warpsph.analysis.spherical_collapse import measure_pressureless

    m, name, row = _measured_scene(scene, ctx, measure_pressureless)
    pct = lambda v: ", ".join(f"{100 * x:.1f}%" for x in v)
    return {
        f"{name}.radius_error": Figure(m["errors"]["radius"], lambda v: f"radius {pct(v)}", line=row),
        f"{name}.density_error": Figure(m["errors"]["density"], lambda v: f"density {pct(v)}", line=row),
        f"{name}.smoothed_density_error": Figure(m["errors"]["smoothed_density"],
                                                 lambda v: f"against the exact smoothed with h: {pct(v)}", line=row),
        f"{name}.band_worst": Figure(
            [*m["band"], m["band_worst"]],
            lambda v: f"worst radial bin across {sci(2)(v[0])}-{sci(2)(v[1])} m: {100 * v[2]:.1f}%", line=row),
        f"{name}.energy_drift": Figure(m["energy_drift"], "energy {:.2%}", line=row),
    }


@measurement("pressureless_collapse", expensive=True)
def pressureless_collapse(ctx: Context) -> dict:
    """Pressureless collapse (Sec. 5b), N = 2000 to 0.936 t_ff, h per particle (~1 min on a CPU)."""
    return _pressureless_collapse("scenes/pressureless_collapse.toml", ctx)


@measurement("pressureless_collapse_paper", expensive=True)
def pressureless_collapse_paper(ctx: Context) -> dict:
    """Pressureless collapse (Sec. 5b), N = 2000 to 0.936 t_ff, the paper's single h (~1 min on a CPU)."""
    return _pressureless_collapse("scenes/pressureless_collapse_paper.toml", ctx)


@measurement("pressureless_convergence", expensive=True)
def pressureless_convergence(ctx: Context) -> dict:
    """The default dust collapse at N = 500, 2000 and 8000 (tools/collapse_convergence.py; ~3 min on a CPU):
    the worst radial bin's density error and the radius error of the second quarter of the mass."""
    sys.path.insert(0, str(ROOT / "tools"))
    import collapse_convergence

    rows = [collapse_convergence.run_one("pressureless_collapse", n, ctx.device, ctx.scratch / "convergence", 20000)
            for n in (500, 2000, 8000)]
    return {
        "pressureless_convergence.band_worst": Figure(
            [r["band_worst"] for r in rows], lambda v: "worst radial bin " + ", ".join(f"{100 * x:.1f}%" for x in v)),
        "pressureless_convergence.radius_second_quarter": Figure(
            [r["errors"]["radius"][1] for r in rows],
            lambda v: "radius in the second quarter of the mass " + ", ".join(f"{100 * x:.2f}%" for x in v)),
    }


def _isothermal_collapse(scene: str, ctx: Context, n: int | None = None) -> dict:
    from warpsph.analysis.isothermal_collapse import measure

    m, name, row = _measured_scene(scene, ctx, measure, n)
    pct = lambda v: "none compared" if v is None else f"{100 * v:.1f}%"
    pair = lambda key: [m["at_tff"][key], m["last"][key]]
    sinks = {} if m["last"]["run_sink_mass_fraction"] == 0 else {f"{name}.sink_mass": Figure(
        [m["last"]["run_sink_mass_fraction"], m["last"]["sink_mass_fraction"]],
        lambda v: f"its sink holds {100 * v[0]:.1f}% of the mass at 1.5 t_ff (the reference's {100 * v[1]:.1f}%)",
        line=row)}
    floor = {} if m["last"]["floor"] is None else {f"{name}.estimator_floor": Figure(
        pair("floor"), lambda v: f"the same estimator on the reference's mass profile: {pct(v[0])}, {pct(v[1])}",
        line=row)}
    return {**sinks, **floor,
        f"{name}.radius_error": Figure(pair("radius_error"),
                                       lambda v: f"mass profile r/r_ref(M) - 1: {pct(v[0])}, {pct(v[1])}", line=row),
        f"{name}.density_error_all": Figure(pair("median_all"), lambda v: f"{pct(v[0])}, {pct(v[1])}", line=row),
        f"{name}.density_error": Figure(pair("median"), lambda v: f"{pct(v[0])}, {pct(v[1])}", line=row),
        f"{name}.density_error_smoothed": Figure(pair("median_smoothed"), lambda v: f"{pct(v[0])}, {pct(v[1])}",
                                                 line=row),
        f"{name}.energy_drift": Figure(m["energy_drift"], "{:.2%}", line=row),
    }


@measurement("isothermal_collapse", expensive=True)
def isothermal_collapse(ctx: Context) -> dict:
    """Isothermal collapse (Sec. 5c), N = 2000 to 1.5 t_ff, h per particle (~20 s on 2 CPU cores)."""
    return _isothermal_collapse("scenes/isothermal_collapse.toml", ctx)


@measurement("isothermal_collapse_400", expensive=True)
def isothermal_collapse_400(ctx: Context) -> dict:
    """Isothermal collapse (Sec. 5c), N = 400 to 1.5 t_ff, h per particle (seconds)."""
    return _isothermal_collapse("scenes/isothermal_collapse_400.toml", ctx)


@measurement("isothermal_collapse_8000", expensive=True)
def isothermal_collapse_8000(ctx: Context) -> dict:
    """Isothermal collapse (Sec. 5c), the default scene at N = 8000, direct gravity (~4 min on 2 CPU cores)."""
    return _isothermal_collapse("scenes/isothermal_collapse.toml", ctx, n=8000)


@measurement("isothermal_collapse_20000", expensive=True)
def isothermal_collapse_20000(ctx: Context) -> dict:
    """Isothermal collapse (Sec. 5c), the default scene at N = 20 000, direct gravity (~34 min on 2 CPU cores)."""
    return _isothermal_collapse("scenes/isothermal_collapse.toml", ctx, n=20000)


@measurement("isothermal_collapse_paper", expensive=True)
def isothermal_collapse_paper(ctx: Context) -> dict:
    """Isothermal collapse (Sec. 5c), N = 2000 to 1.5 t_ff, the paper's single h and (2.19)."""
    return _isothermal_collapse("scenes/isothermal_collapse_paper.toml", ctx)


def _at_sizes(scene: str, key: str, sizes: tuple, ctx: Context, run: dict | None = None) -> list[Path]:
    """Run a scene once for each of `sizes` as its [initial] `key` (and the [run] changes `run`),
    each into its own folder; the folders."""
    def edit(config, n):
        config["initial"][key] = n
        config["run"].update(run or {})

    return [_run_scene(scene, ctx, lambda c, n=n: edit(c, n), folder=f"{Path(scene).stem}_{n}") for n in sizes]


def listed(text: Callable[[float], str], before: str = "", after: str = "") -> Callable[[list], str]:
    """A list of values as `before` + the values, each by `text`, joined by ", " + `after`."""
    return lambda values: before + ", ".join(text(v) for v in values) + after


@measurement("shock_tube_1d")
def shock_tube_1d(ctx: Context) -> dict:
    """Sod's tube, adiabatic gas (beyond the paper): scenes/shock_tube_1d.toml at 320, 640 and 1280
    particles per unit length of the left state (seconds on a CPU)."""
    from warpsph.analysis.shock_tube import measure

    runs = [measure(run) for run in _at_sizes("scenes/shock_tube_1d.toml", "n_left", (320, 640, 1280), ctx)]
    counts = [r["n_particles"] // 2 for r in runs]  # the unit tube |x| < 1/2 holds half of them
    return {
        "shock_tube_1d.l1_density": Figure([r["errors"]["rho"] for r in runs],
                                           listed(sci(2), after=" at " + ", ".join(map(str, counts)) + " particles")),
        "shock_tube_1d.energy_drift": Figure([r["energy_drift"] for r in runs], listed(sci(2), "energy kept to ")),
    }


@measurement("shock_tube_3d", expensive=True)
def shock_tube_3d(ctx: Context) -> dict:
    """Sod's tube in 3D (beyond the paper): scenes/shock_tube.toml (hexagonal lattices) at 128
    particles a unit length of the left state (82 944 particles) and at 64 (18 432: the box 8 rows
    wide, as the search radius must stay below half its width) to t = 0.2 (about 4 minutes on a
    2-core CPU)."""
    return _tube_3d("scenes/shock_tube.toml", "shock_tube_3d", (64, 8), ctx, history=True)


@measurement("shock_tube_3d_cubic", expensive=True)
def shock_tube_3d_cubic(ctx: Context) -> dict:
    """The 3D tube from cubic lattices: scenes/shock_tube_cubic.toml (82 944 particles) and at 64
    cells a unit length (18 432) to t = 0.2 (about 5 minutes on a 2-core CPU)."""
    return _tube_3d("scenes/shock_tube_cubic.toml", "shock_tube_3d_cubic", (64, 8), ctx, history=True)


def _tube_at(name: str, n_left: int, cross_section: int, ctx: Context) -> dict:
    """scenes/shock_tube.toml at n_left particles a unit length of the left state and cross_section
    rows across: its L1(rho), energy, and star states either side of the contact."""
    from warpsph.analysis.shock_tube import measure

    m = measure(_run_scene("scenes/shock_tube.toml", ctx, _tube_lattice(n_left, cross_section), folder=name))
    return {
        f"{name}.l1_density": Figure([m["errors"]["rho"], m["n_particles"]],
                                     lambda v: f"L1(rho) {v[0]:.2e} at {v[1]:,} particles".replace(",", " ")),
        f"{name}.energy_drift": Figure(m["energy_drift"], "energy kept to {:.1e}"),
        f"{name}.star": Figure([m["star_bias"]["rho"], m["star_bias"]["p"], m["star_right"]["rho"], m["star_right"]["p"]],
                               lambda v: f"star state left of the contact {v[0]:+.2%} / {v[1]:+.2%}, right of it "
                                         f"{v[2]:+.2%} / {v[3]:+.2%} (density / pressure)"),
    }


@measurement("shock_tube_3d_phantom_spacing", expensive=True)
def shock_tube_3d_phantom_spacing(ctx: Context) -> dict:
    """scenes/shock_tube.toml at 112 particles a unit length of the left state, 12 rows across (72 576
    particles): the spacing and count of Phantom's tube in `XHALF=1 tools/phantom_sod.sh 112`
    (about 2 minutes on a 2-core CPU)."""
    return _tube_at("shock_tube_3d_phantom_spacing", 112, 12, ctx)


@measurement("shock_tube_3d_narrow", expensive=True)
def shock_tube_3d_narrow(ctx: Context) -> dict:
    """scenes/shock_tube.toml at 256 particles a unit length of the left state in a box 8 rows across
    (73 728 particles; a planar flow on lattices does not depend on the width, which must only hold
    two search radii): the finest tube of ~80 000 particles (about 7 minutes on a 2-core CPU)."""
    return _tube_at("shock_tube_3d_narrow", 256, 8, ctx)


@measurement("shock_tube_3d_close_packed", expensive=True)
def shock_tube_3d_close_packed(ctx: Context) -> dict:
    """The 3D tube from close-packed lattices: scenes/shock_tube_close_packed.toml (82 944 particles)
    and at 36 cells a unit length, 5 across (16 200) to t = 0.2 (about 6 minutes on a 2-core CPU)."""
    return _tube_3d("scenes/shock_tube_close_packed.toml", "shock_tube_3d_close_packed", (36, 5), ctx)


def _tube_lattice(n_left: int, cross_section: int) -> Callable[[dict], None]:
    """The edit of a 3D tube scene to n_left sites a unit length on the left and cross_section
    right-hand rows across, in the box those fill (warpsph.scenes.shock_tube.box_size)."""
    from warpsph.scenes.shock_tube import box_size

    def edit(config):
        config["initial"].update(n_left=n_left, cross_section=cross_section)
        config["domain"]["size"] = [2.0, *box_size(config["initial"])]

    return edit


def _tube_3d(scene: str, name: str, coarse: tuple, ctx: Context, history: bool = False) -> dict:
    """A 3D tube scene at a coarser lattice (`coarse`: n_left and cross_section, the box as wide as
    that many right-hand cells) and as it stands: its L1(rho), energy and momentum figures (and
    with `history` the star pressure either side of the contact at each snapshot of both)."""
    from warpsph.analysis.shock_tube import measure, star_pressure_text, star_pressures

    stem = Path(scene).stem
    runs = [measure(_run_scene(scene, ctx, _tube_lattice(*coarse), folder=f"{stem}_coarse")),
            measure(_run_scene(scene, ctx))]
    counts = [r["n_particles"] for r in runs]
    return {
        f"{name}.l1_density": Figure([r["errors"]["rho"] for r in runs],
                                     listed(sci(2), after=" at " + ", ".join(f"{n:,}".replace(",", " ")
                                                                            for n in counts) + " particles")),
        f"{name}.energy_drift": Figure([r["energy_drift"] for r in runs], listed(sci(2), "energy kept to ")),
        f"{name}.momentum": Figure(max(r["momentum"] for r in runs), "momentum to {:.0e}".format),
        f"{name}.star_bias": Figure([r["star_bias"]["rho"] for r in runs],
                                    listed("{:+.1%}".format, "the star state's density left of the contact ",
                                           " of the exact")),
        **{f"{name}.star_pressure_{which}": Figure(star_pressures(run["history"]), star_pressure_text)
           for which, run in zip(("coarse", "fine"), runs) if history},
    }


@measurement("sedov_blast_2d")
def sedov_blast_2d(ctx: Context) -> dict:
    """The Sedov-Taylor blast (beyond the paper), 2D: scenes/sedov_blast_2d.toml at 32^2, 64^2 and
    128^2 particles (a few minutes on a CPU)."""
    from warpsph.analysis.sedov_blast import measure

    runs = [measure(run) for run in _at_sizes("scenes/sedov_blast_2d.toml", "n", (32, 64, 128), ctx)]
    return {
        "sedov_blast_2d.radius_error": Figure([r["radii"][-1]["error"] for r in runs],
                                              listed("{:+.2%}".format, "shock radius ")),
        "sedov_blast_2d.energy_drift": Figure([r["energy_drift"] for r in runs], listed(sci(2), "energy kept to ")),
    }


@measurement("sedov_blast_3d", expensive=True)
def sedov_blast_3d(ctx: Context) -> dict:
    """The Sedov-Taylor blast in 3D: scenes/sedov_blast.toml at 32^3 particles (the scene has 96^3)
    to t = 0.08 (about 20 minutes on a 2-core CPU)."""
    from warpsph.analysis.sedov_blast import measure

    m = measure(_at_sizes("scenes/sedov_blast.toml", "n", (32,), ctx)[0])
    return {
        "sedov_blast_3d.radius_error": Figure(m["radii"][-1]["error"], "shock radius {:+.2%} at 32^3 particles"),
        "sedov_blast_3d.energy_drift": Figure(m["energy_drift"], "energy kept to {:.1e} in 3D"),
    }


@measurement("kelvin_helmholtz_small")
def kelvin_helmholtz_small(ctx: Context) -> dict:
    """The Kelvin-Helmholtz instability (beyond the paper): scenes/kelvin_helmholtz_small.toml at 32
    and 48 particles a row to t = 1.1 (about a minute on a CPU)."""
    from warpsph.analysis.kelvin_helmholtz import measure
    from warpsph.config import load_scene

    runs = [measure(run, load_scene(run / "config.toml"))
            for run in _at_sizes("scenes/kelvin_helmholtz_small.toml", "n_x", (32, 48), ctx, {"end_time": 1.1})]
    return {
        "kelvin_helmholtz_small.rate": Figure([r["growth_rate"] for r in runs], listed("{:.3f}".format, "growth rate ")),
        "kelvin_helmholtz_small.error": Figure([r["error"] for r in runs],
                                               listed("{:+.1%}".format, after=" of linear theory's")),
        "kelvin_helmholtz_small.sigma": Figure(runs[0]["sigma"], "{:.3f}"),
    }


@measurement("kelvin_helmholtz_128", expensive=True)
def kelvin_helmholtz_128(ctx: Context) -> dict:
    """The Kelvin-Helmholtz instability at 128 particles a row (24 576 particles; the production
    scene scenes/kelvin_helmholtz.toml has 256) to t = 1.1 (about 15 minutes on a 2-core CPU)."""
    from warpsph.analysis.kelvin_helmholtz import measure
    from warpsph.config import load_scene

    run = _at_sizes("scenes/kelvin_helmholtz.toml", "n_x", (128,), ctx, {"end_time": 1.1})[0]
    m = measure(run, load_scene(run / "config.toml"))
    return {
        "kelvin_helmholtz_128.rate": Figure(m["growth_rate"], "growth rate {:.3f} at 128 particles a row"),
        "kelvin_helmholtz_128.error": Figure(m["error"], "{:+.1%} of linear theory's sigma"),
    }


@measurement("evrard_collapse", expensive=True)
def evrard_collapse(ctx: Context) -> dict:
    """Evrard's adiabatic collapse (beyond the paper): scenes/evrard_collapse.toml at N = 500 and 2000
    to t = 3 (about 12 minutes on a CPU)."""
    from warpsph.analysis.evrard_collapse import measure

    runs = [measure(run) for run in _at_sizes("scenes/evrard_collapse.toml", "n_particles", (500, 2000), ctx)]
    return {
        "evrard_collapse.energy_error": Figure([r["energy_error_max"] for r in runs],
                                               listed(sci(2), "|E - E0|/|E0| at most ")),
        "evrard_collapse.kinetic_peak": Figure([r["kinetic_peak"] for r in runs],
                                               listed("{:.3f}".format, "kinetic energy peaks at ")),
        "evrard_collapse.gravitational_min": Figure([r["gravitational_min"] for r in runs],
                                                    listed("{:.3f}".format, "W reaches ")),
    }


@measurement("evrard_collapse_tree", expensive=True)
def evrard_collapse_tree(ctx: Context) -> dict:
    """Evrard's collapse at Phantom's size: scenes/evrard_collapse.toml at N = 1332 and 10 659 (8x)
    to t = 3 with tree gravity (theta 0.5) and individual time steps (about an hour on a 2-core CPU)."""
    from warpsph.analysis.evrard_collapse import measure

    def edit(config, n):
        config["initial"]["n_particles"] = n
        config["gravity"]["method"] = "tree"
        config["run"]["time_steps"] = "individual"

    runs = [measure(_run_scene("scenes/evrard_collapse.toml", ctx, lambda c, n=n: edit(c, n),
                               folder=f"evrard_collapse_tree_{n}")) for n in (1332, 10659)]
    return {
        "evrard_collapse_tree.energy_error": Figure([r["energy_error_max"] for r in runs],
                                                    listed(sci(2), "|E - E0|/|E0| at most ")),
        "evrard_collapse_tree.kinetic_peak": Figure([r["kinetic_peak"] for r in runs],
                                                    listed("{:.3f}".format, "kinetic energy peaks at ")),
        "evrard_collapse_tree.gravitational_min": Figure([r["gravitational_min"] for r in runs],
                                                         listed("{:.3f}".format, "W reaches ")),
    }


@measurement("evrard_resolution", expensive=True)
def evrard_resolution(ctx: Context) -> dict:
    """Evrard's collapse at N = 10 659 and 8x (85 272) to t = 3, tree gravity at theta 0.5:
    tools/evrard_resolution.py into runs/evrard_resolution (minutes on a GPU, many hours on a CPU),
    keeping a size it finished before on the same code (--resume)."""
    return _evrard_resolution(ctx, "evrard_resolution", (10659, 85272))


@measurement("evrard_resolution_small", expensive=True)
def evrard_resolution_small(ctx: Context) -> dict:
    """The same at N = 1332 and 8x (10 659), tools/evrard_resolution.py into
    runs/evrard_resolution_small (some 15 minutes on a 2-core CPU)."""
    return _evrard_resolution(ctx, "evrard_resolution_small", (1332, 10659))


def _evrard_resolution(ctx: Context, name: str, sizes: tuple) -> dict:
    out = ROOT / "runs" / name
    command = [sys.executable, str(ROOT / "tools" / "evrard_resolution.py"), "--device", ctx.device,
               "--sizes", ",".join(str(n) for n in sizes), "--resume", "--out", str(out)]
    subprocess.run(command, check=True, cwd=ROOT)
    data = json.loads((out / "resolution.json").read_text())
    rows, pair = data["rows"], data["differences"][0]
    spelled = [f"{n:,}".replace(",", " ") for n in sizes]
    return {
        f"{name}.energy_error": Figure([r["energy_error_max"] for r in rows],
                                       listed(sci(2), "|E - E0|/|E0| at most ", f" at N = {', '.join(spelled)}")),
        f"{name}.curve_difference": Figure(
            [pair["kinetic"], pair["internal"], pair["gravitational"]],
            listed(sci(2), f"K, U and W of N = {spelled[0]} within ", " of |W(0)| of the 8x run's")),
    }


@measurement("tidal_80", expensive=True)
def tidal_80(ctx: Context) -> dict:
    """Tidal capture (Sec. 5d), N = 80: tools/tidal_sweep.py's relaxation and seven encounters."""
    out = ctx.scratch / "tidal_sweep"
    command = [sys.executable, str(ROOT / "tools" / "tidal_sweep.py"), "--n", "80", "--device", ctx.device,
               "--out", str(out)]
    subprocess.run(command, check=True, cwd=ROOT)
    results = json.loads((out / "N80" / "results.json").read_text())
    ratios = {int(e["delta0"]): e["sph_inverse_a"] / e["theory_inverse_a"] for e in results["encounters"]}
    close = [abs(ratios[d] - 1) for d in sorted(ratios) if d <= 8]
    return {"tidal_80.inverse_a_over_theory": Figure(
        [ratios[d] for d in sorted(ratios)],
        lambda v: f"1/a over theory at delta0 = 12 is {v[-1]:.2f}"),
        "tidal_80.inverse_a_close": Figure(
            close, lambda v: f"within {100 * min(v):.0f}-{100 * max(v):.0f}% of the normal-mode theory for delta0 = 4-8")}


@measurement("density", expensive=True)
def density(ctx: Context) -> dict:
    """Kernel estimation (Sec. 3-4): Fig. 1's errors and clusters, Table I (tools/reproduce_density.py's parts)."""
    sys.path.insert(0, str(ROOT / "tools"))
    import numpy as np
    import reproduce_density as rd

    fig1, _poly = rd.figure1(ctx.scratch, ctx.device)
    gauss = [row for row in fig1 if row[0] == "gaussian"]
    polynomial = [row for row in fig1 if row[0] == "polynomial"][0]
    table = rd.table_one(ctx.device)
    jittered = np.mean([np.median(r[6]) for r in table]) / (np.mean([rd.PAPER_TABLE_I[s][2] for s in
                                                                     rd.TABLE_I_SIGMA]) * 1e-3)
    return {
        "density.fig1_gaussian_mean_error": Figure([g[2] for g in gauss],
                                                   lambda v: f"within {100 * max(v):.0f}% at N = 50"),
        "density.fig1_polynomial_cluster_interval": Figure(polynomial[5], "clusters particles {:.1f}h apart"),
        "density.table1_jittered_over_paper": Figure(float(jittered), "averages {:.1f}x the paper's"),
    }


# ---- GPU figures from tools/bench.py reports --------------------------------------------------------

# key -> which table ("step" or "gravity"), the row's cells, the column, a conversion, the wording.
BENCH_FIGURES = {
    "gpu.step_8M.ms": dict(table="step", row={"N": "8,388,608", "precision": "float32", "order": "cell",
                                              "cells/radius": "2", "measured": "full step"},
                           column="ms/step", wording="8.4 million particles in {:.3g} ms"),
    "gpu.step_8M.particles_per_s": dict(table="step", row={"N": "8,388,608", "precision": "float32",
                                                           "order": "cell", "cells/radius": "2",
                                                           "measured": "full step"},
                                        column="particles/s", wording=lambda v: f"({sci(2)(v)} particles/s)"),
    "gpu.graph_20k.ms": dict(table="step", row={"N": "20,000", "precision": "float32", "order": "cell",
                                                "measured": "graph step"},
                             column="ms/step", wording="20 000 particles then take {:.2g} ms a step"),
    "gpu.full_20k.ms": dict(table="step", row={"N": "20,000", "precision": "float32", "order": "cell",
                                               "measured": "full step"},
                            column="ms/step", wording="a step instead of {:.3g} ms"),
    "gpu.tree_8M.s": dict(table="gravity", row={"N": "8,388,608", "method": "tree, theta = 0.5"},
                          column="ms", scale=1e-3, wording="8.4 million particles in {:.2g} s"),
}


def parse_bench(text: str) -> list[dict]:
    """The rows of every table of a tools/bench.py report: [{"table": "step"|"gravity"|..., column: cell}]."""
    rows, header, kind = [], None, None
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.lstrip().startswith("|") else None
        if cells is None:
            header = None
            continue
        if header is None:
            header = cells
            kind = ("step" if "ms/step" in cells else "gravity" if "method" in cells
                    else "accuracy" if "theta" in cells else "parts")
        elif not all(set(c) <= set("-:") for c in cells):
            rows.append({"table": kind, **dict(zip(header, cells))})
    return rows


def bench_entries(path: Path) -> tuple[dict, list[dict]]:
    """Entries for the BENCH_FIGURES found in a bench report (markdown; or JSON {"device", "rows"}), and
    the rows no figure used."""
    text = path.read_text()
    if path.suffix == ".json":
        data = json.loads(text)
        rows = [{"table": r.get("table", "step"), "device": data["device"], **{k: str(v) for k, v in r.items()}}
                for r in data["rows"]]
    else:
        rows = parse_bench(text)
    entries, used = {}, set()
    for key, spec in BENCH_FIGURES.items():
        for index, row in enumerate(rows):
            if row["table"] == spec["table"] and all(row.get(k) == v for k, v in spec["row"].items()):
                value = float(row[spec["column"]].replace(",", "")) * spec.get("scale", 1.0)
                figure = Figure(value, spec["wording"], line=spec.get("line"), doc=spec.get("doc"))
                entries[key] = (figure, row.get("device", "unknown device"))
                used.add(index)
                break
    return entries, [row for index, row in enumerate(rows) if index not in used and row["table"] in ("step", "gravity")]


# ---- bookkeeping ------------------------------------------------------------------------------------

def git_commit() -> str:
    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True).stdout.strip()
    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    # results.json itself is what a recording changes: it does not make the measured code dirty
    changed = git("status", "--porcelain", "--", ".", ":(exclude)docs/results.json")
    return commit + ("+dirty" if changed else "")


def machine(device: str) -> str:
    """'CPU: <model>, <n> cores' or the GPU's name."""
    from warpsph import runtime

    name = runtime.device_name(device)
    if name.startswith("CPU"):
        return f"{name}, {os.cpu_count()} cores"
    return name


def load_results() -> dict:
    return json.loads(RESULTS.read_text()) if RESULTS.exists() else {}


def save_results(results: dict) -> None:
    check_distinct(results)
    RESULTS.write_text(json.dumps(dict(sorted(results.items())), indent=1, ensure_ascii=False) + "\n")


def check_distinct(results: dict) -> None:
    """Two entries of one doc (and one line) must not share a quote, or neither could be checked."""
    seen = {}
    for key, e in results.items():
        place = (e.get("doc", "README.md"), e.get("line"), e["quote"])
        if place in seen:
            raise SystemExit(f"record_results.py: {key} and {seen[place]} both quote {e['quote']!r} "
                             f"in {place[0]}: give them different wordings or lines")
        seen[place] = key


def entry(figure: Figure, doc: str, command: str, commit: str, where: str, date: str) -> dict:
    e = {"value": figure.value, "quote": figure.quote, "doc": figure.doc or doc}
    if figure.line:
        e["line"] = figure.line
    return {**e, "command": command, "commit": commit, "machine": where, "date": date}


def now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()


def selected(only: list[str] | None) -> list[str]:
    """Cheap measurements by default; with --only, every one whose name starts with a given prefix
    (or that a given key prefix belongs to)."""
    if not only:
        return [name for name, m in REGISTRY.items() if not m.expensive]
    return [name for name in REGISTRY if any(name.startswith(p) or p.startswith(name + ".") or p == name
                                             for p in only)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", metavar="KEY_PREFIX", help="run only these measurements (the "
                    "expensive ones run only when named here)")
    ap.add_argument("--list", action="store_true", help="list the measurements and the recorded entries")
    ap.add_argument("--from-bench", type=Path, metavar="FILE", help="record BENCH_FIGURES from a tools/bench.py "
                    "report (markdown, as --out writes or as printed)")
    ap.add_argument("--bench-command", default="python tools/bench.py (its arguments are not in the report)",
                    metavar="COMMAND", help="with --from-bench: the bench.py command line that wrote FILE")
    ap.add_argument("--device", default="cpu", help="Warp device for the measurements (default cpu)")
    ap.add_argument("--runs", type=Path, default=None, metavar="DIR",
                    help="keep the scene runs in DIR and continue one cut off (same code, device and "
                         "configuration) from its last snapshot, for runs longer than one sitting")
    args = ap.parse_args(argv)
    results = load_results()

    if args.list:
        for name, m in REGISTRY.items():
            print(f"{name:<28}{'expensive' if m.expensive else 'cheap':<14}{m.doc:<12}{m.about}")
        for key in BENCH_FIGURES:
            print(f"{key:<28}{'--from-bench':<14}{'README.md':<12}from a tools/bench.py report")
        print(f"\n{RESULTS.relative_to(ROOT)}: {len(results)} entries")
        for key, e in sorted(results.items()):
            print(f"  {key:<44}{e['quote'][:40]!r:<44}{e['machine']}, {e['commit']}, {e['date']}")
        return 0

    commit, date = git_commit(), now()
    if args.from_bench:
        found, unused = bench_entries(args.from_bench)
        command = f"{args.bench_command}; python tools/record_results.py --from-bench {args.from_bench.name}"
        for key, (figure, device_name) in found.items():
            results[key] = entry(figure, "README.md", command, commit, device_name, date)
            print(f"{key}: {figure.quote!r} ({device_name})")
        for row in unused:
            print("unused bench row (add a BENCH_FIGURES entry to quote it):", row)
        if not found:
            print(f"record_results.py: no BENCH_FIGURES row in {args.from_bench}", file=sys.stderr)
        save_results(results)
        return 0 if found else 1

    names = selected(args.only)
    if not names:
        raise SystemExit(f"record_results.py: no measurement matches {args.only}; see --list")
    where = machine(args.device)
    for name in names:
        m = REGISTRY[name]
        command = "python tools/record_results.py --only " + name + (
            "" if args.device == "cpu" else f" --device {args.device}")
        with tempfile.TemporaryDirectory(prefix=f"record_{name}_") as scratch:
            ctx = Context(args.device, Path(scratch), command, args.runs)
            print(f"{name}: {m.about}", flush=True)
            figures = m.func(ctx)
        results = load_results()  # as it is now: a measurement's entries are saved as soon as they are made
        for key, figure in figures.items():
            if isinstance(figure, tuple):
                figure = Figure(figure[0], lambda _v, q=figure[1]: q)
            results[key] = entry(figure, m.doc, command, commit, where, date)
            print(f"  {key} = {figure.value!r}: {figure.quote!r}", flush=True)
        save_results(results)
        print(f"wrote {RESULTS.relative_to(ROOT)} ({len(results)} entries; machine: {where}; commit {commit})",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
