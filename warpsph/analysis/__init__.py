"""Experiment-specific measurement against references: what `warpsph compare` prints and the
figure each run draws, each experiment's functions named in warpsph/experiments.py and looked
up from the run's configuration."""

from pathlib import Path

from ..config import ConfigError, load_scene
from ..experiments import EXPERIMENTS, experiment_of, figure_file, function


def _experiment(run_dir):
    """(the run's experiment name or None, its configuration)."""
    config = load_scene(Path(run_dir) / "config.toml")
    return experiment_of(config), config


def _experiment_has(config: dict, field: str) -> bool:
    """Whether runs of this resolved configuration have an experiment that names `field`."""
    name = experiment_of(config)
    return name is not None and getattr(EXPERIMENTS[name], field) is not None


def has_comparison(config: dict) -> bool:
    """Whether runs of this resolved configuration have a reference to compare with."""
    return _experiment_has(config, "compare")


def has_figure(config: dict) -> bool:
    """Whether runs of this resolved configuration draw a figure (their experiment's)."""
    return _experiment_has(config, "figure")


def conservation(run_dir) -> str:
    """Drifts of the conserved sums over the run's log: energy against the largest of its kinetic,
    internal and gravitational parts; momentum against sqrt(2 M K_max), the momentum scale of the
    motions, and angular momentum against that times the particles' rms radius (M and the radius
    from the first snapshot)."""
    import numpy as np

    from ..io import load_snapshot
    from ..run_folder import RunFolder, read_log

    log = read_log(run_dir)
    first = load_snapshot(RunFolder(run_dir).initial_snapshot()).particles
    parts = [log[k] for k in ("kinetic", "internal", "gravitational") if k in log]
    energy = np.max(np.abs(log["energy"] - log["energy"][0])) / max(np.max(np.abs(a)) for a in parts)
    momentum_scale = np.sqrt(2.0 * first["mass"].sum() * np.max(log["kinetic"]))
    radius = np.sqrt(np.mean(np.sum(first["position"] ** 2, axis=1)))

    def change(prefix):
        vectors = np.stack([log[f"{prefix}_{c}"] for c in "xyz"], axis=1)
        return np.max(np.linalg.norm(vectors - vectors[0], axis=1))

    if momentum_scale == 0:
        return f"conservation over {len(log['step']) - 1} steps: nothing moved"
    config = load_scene(Path(run_dir) / "config.toml")
    dissipation = [name for name, on in (("Lax damping", config["sph"]["lax_alpha"] < 1),
                                         ("the damping term", config["run"]["damping"] > 0)) if on]
    caveat = f" (removed on purpose by {' and '.join(dissipation)})" if dissipation else ""
    return (f"conservation over {len(log['step']) - 1} steps: energy {energy:.2e}{caveat} of the largest of its parts; "
            f"momentum {change('momentum') / momentum_scale:.2e} of sqrt(2 M K_max); angular momentum "
            f"{change('angular') / (momentum_scale * radius):.2e} of that times the rms radius")


def compare(run_dir) -> str:
    """The comparison report of a run folder against its reference, as text."""
    if not (Path(run_dir) / "config.toml").exists():
        raise ConfigError(f"{run_dir}: not a run folder (no config.toml)")
    name, config = _experiment(run_dir)
    if name is None or EXPERIMENTS[name].compare is None:
        raise ConfigError(f"{run_dir}: builder {config['initial']['builder']!r} has no reference to compare with")
    from ..run_folder import RunFolder

    folder = RunFolder(run_dir)
    if not folder.snapshot_paths():
        raise ConfigError(f"{run_dir}: no snapshots to compare (the run wrote none yet)")
    origin = folder.origin()
    if origin is not None and EXPERIMENTS[name].whole_run:
        raise ConfigError(f"{run_dir}: a restart of {origin['restart_of']}; the {config['initial']['builder']} "
                          f"comparison measures the whole run: compare the run it came from, or restart in place")
    return function(EXPERIMENTS[name].compare)(run_dir, config) + "\n" + conservation(run_dir)


def make_figure(run_dir):
    """Draw the experiment's figure into the run folder, RUN/<experiment>.png; returns its path
    (None if it has none)."""
    name, config = _experiment(run_dir)
    if name is None or EXPERIMENTS[name].figure is None:
        return None
    path = Path(run_dir) / figure_file(name)
    function(EXPERIMENTS[name].figure)(run_dir, config, path)
    return path
