"""The experiments, one entry each: what builds a run's particles, what the run is measured against,
what `warpsph compare` prints and the figure a run draws.

    builder    `[initial] builder = NAME` in a scene file: the module warpsph/scenes/NAME.py (its
               KEYS and build(initial, config))
    when       which runs of that builder are this experiment, from their resolved configuration
               (None: every run); a run is the first entry that matches, or none
    reference  the solver of the exact or reference solution (warpsph/reference/); None where the
               comparison is with a conservation law (Evrard's collapse: the total energy)
    compare    report(run_dir, config) -> text: what `warpsph compare RUN` prints
    figure     figure(run_dir, config, path): draws the figure a run ends with, RUN/<experiment>.png
    profile    profile(snapshot, x) -> {quantity: values}: the reference at positions x, which
               `warpsph render --kind profile` draws beside the particles
    whole_run  the comparison needs every snapshot from t = 0 (an orbit's passage), so a restart
               into a new folder cannot be compared

Functions are named "module:function" and imported only when they are used: reading a scene file
(warpsph.config) imports none of them, and no Warp. Adding an experiment is one entry here, with
its builder (warpsph/scenes/), reference (warpsph/reference/) and comparison (warpsph/analysis/).
"""

from dataclasses import dataclass
from importlib import import_module
from typing import Callable


@dataclass(frozen=True)
class Experiment:
    description: str
    builder: str
    when: Callable[[dict], bool] | None = None
    reference: str | None = None
    compare: str | None = None
    figure: str | None = None
    profile: str | None = None
    whole_run: bool = False


def at_rest(config: dict) -> bool:
    """Whether a spherical cloud starts at rest, as the paper's references of it do (else it is a
    rotating_collapse)."""
    return config["initial"].get("angular_velocity", 0.0) == 0.0


EXPERIMENTS = {
    "isothermal_shock": Experiment(
        "Sec. 5a, Fig. 4: the isothermal shock against the exact Riemann solution",
        builder="isothermal_shock",
        reference="warpsph.reference.isothermal_riemann:solve_isothermal_riemann",
        compare="warpsph.analysis.isothermal_shock:report",
        figure="warpsph.analysis.isothermal_shock:figure",
        profile="warpsph.analysis.isothermal_shock:profile"),
    "pressureless_collapse": Experiment(
        "Sec. 5b, Fig. 5: the pressureless collapse against the exact free fall of shells",
        builder="spherical_cloud",
        when=lambda config: config["eos"]["type"] == "pressureless" and at_rest(config),
        reference="warpsph.reference.free_fall:FreeFallCloud",
        compare="warpsph.analysis.spherical_collapse:report",
        figure="warpsph.analysis.spherical_collapse:figure"),
    "isothermal_collapse": Experiment(
        "Sec. 5c, Fig. 6: the isothermal collapse against the 1D Lagrangian code, 50 and 300 shells",
        builder="spherical_cloud",
        when=lambda config: config["eos"]["type"] == "isothermal" and at_rest(config),
        reference="warpsph.reference.lagrangian_collapse:run_collapse",
        compare="warpsph.analysis.isothermal_collapse:report",
        figure="warpsph.analysis.isothermal_collapse:figure"),
    "rotating_collapse": Experiment(
        "beyond the paper: a cloud in solid-body rotation collapsing, its angular momentum through the sinks' spins",
        builder="spherical_cloud",
        when=lambda config: not at_rest(config),
        compare="warpsph.analysis.rotating_collapse:report",
        figure="warpsph.analysis.rotating_collapse:figure"),
    "polytrope_relax": Experiment(
        "Sec. 5d: the n = 1.5 polytrope relaxed to equilibrium against Lane-Emden",
        builder="polytrope_star",
        reference="warpsph.reference.polytrope:Polytrope",
        compare="warpsph.analysis.tidal_capture:report_relaxed",
        figure="warpsph.analysis.tidal_capture:figure_relaxed"),
    "tidal_capture": Experiment(
        "Sec. 5d, Fig. 7: the relaxed star's encounter with a point mass against the normal modes l = 2, 3",
        builder="tidal_encounter",
        reference="warpsph.reference.tidal_capture:capture_orbit",
        compare="warpsph.analysis.tidal_capture:report_encounter",
        figure="warpsph.analysis.tidal_capture:figure_encounter",
        whole_run=True),
    "shock_tube": Experiment(
        "Sod (1978)'s shock tube, adiabatic gas with artificial viscosity, against the exact Riemann solution",
        builder="shock_tube",
        reference="warpsph.reference.ideal_riemann:solve_ideal_riemann",
        compare="warpsph.analysis.shock_tube:report",
        figure="warpsph.analysis.shock_tube:figure",
        profile="warpsph.analysis.shock_tube:profile"),
    "evrard_collapse": Experiment(
        "Evrard (1988)'s adiabatic collapse of a cold rho ~ 1/r sphere: energy conservation through the bounce",
        builder="evrard_sphere",
        compare="warpsph.analysis.evrard_collapse:report",
        figure="warpsph.analysis.evrard_collapse:figure"),
    "sedov_blast": Experiment(
        "the Sedov-Taylor point blast in adiabatic gas against the similarity solution, 1D to 3D",
        builder="sedov_blast",
        reference="warpsph.reference.sedov:solve_sedov",
        compare="warpsph.analysis.sedov_blast:report",
        figure="warpsph.analysis.sedov_blast:figure",
        profile="warpsph.analysis.sedov_blast:profile"),
    "kelvin_helmholtz": Experiment(
        "McNally et al. (2012)'s Kelvin-Helmholtz instability, 2D adiabatic shear layers, against linear theory",
        builder="kelvin_helmholtz",
        reference="warpsph.reference.kelvin_helmholtz:linear_mode_amplitude",
        compare="warpsph.analysis.kelvin_helmholtz:report",
        figure="warpsph.analysis.kelvin_helmholtz:figure"),
    "sound_wave": Experiment("a linear sound wave in a periodic box (the [domain] section)", builder="sound_wave"),
    "random_blob": Experiment("a uniform random ball or box (the conservation tests, the benchmarks)",
                              builder="random_blob"),
}


def builders() -> tuple:
    """The builders' names, `[initial] builder`'s allowed values, in the table's order."""
    return tuple(dict.fromkeys(e.builder for e in EXPERIMENTS.values()))


def builder_module_name(builder: str) -> str:
    """The module of a builder (warpsph/scenes/BUILDER.py)."""
    return f"warpsph.scenes.{builder}"


def experiment_of(config: dict) -> str | None:
    """The name of the experiment a resolved configuration runs (None: no entry matches)."""
    builder = config["initial"]["builder"]
    for name, e in EXPERIMENTS.items():
        if e.builder == builder and (e.when is None or e.when(config)):
            return name
    return None


def function(name: str) -> Callable:
    """The function (or class) "module:attribute" names, imported now."""
    module, attribute = name.split(":")
    return getattr(import_module(module), attribute)


def figure_file(name: str) -> str:
    """The file name of experiment `name`'s figure in a run folder."""
    return f"{name}.png"


def figure_files() -> tuple:
    """The names of the figures runs draw into their folders (an overwrite removes them)."""
    return tuple(figure_file(name) for name, e in EXPERIMENTS.items() if e.figure is not None)
