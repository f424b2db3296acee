"""Initial-condition builders, one per experiment, named by `[initial] builder` in a scene file.

Each builder module has KEYS (its `[initial]` keys, checked like every other section) and
`build(initial, config) -> dict` returning numpy arrays: position (N, 3), velocity (N, 3),
mass (N,), and optionally fixed (N,), smoothing_length (N,) and point_masses (how many of the
particles, listed last, are point masses).
"""

from importlib import import_module

BUILDERS = {
    "isothermal_shock": "warpsph.scenes.isothermal_shock",
    "random_blob": "warpsph.scenes.random_blob",
    "spherical_cloud": "warpsph.scenes.spherical_cloud",
    "polytrope_star": "warpsph.scenes.polytrope_star",
    "tidal_encounter": "warpsph.scenes.tidal_encounter",
    "sound_wave": "warpsph.scenes.sound_wave",
}


def builder_module(name: str):
    from ..config import ConfigError

    if name not in BUILDERS:
        raise ConfigError(f"[initial] builder = {name!r} is unknown; allowed: {', '.join(BUILDERS)}")
    return import_module(BUILDERS[name])


def builder_keys(name: str):
    return builder_module(name).KEYS


def build_initial(config: dict) -> dict:
    """Numpy arrays of the initial particles for a resolved configuration."""
    initial = config["initial"]
    return builder_module(initial["builder"]).build(initial, config)
