"""Scene files: TOML -> a validated, fully resolved run configuration.

A scene file has the sections below; every key is checked for its name, type and range, and any
error names the section, the key and what is allowed. Missing keys take the defaults listed here,
and the resolved configuration (every key, defaults filled in) is written into each run folder and
each snapshot, so a run is described completely by its own output. The names of the kernels,
equations of state, force forms, h rules and softenings are warpsph/registry.py's; this module
imports no Warp.
"""

import math
import re
import sys
from dataclasses import dataclass
from typing import Any, Callable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

from .registry import (AXES, EOS, FORCE_FORMS, H_RULES, KERNELS, SOFTENINGS, VISCOSITIES, VISCOSITY_SWITCHES, described,
                       names)

REQUIRED = object()
MAX_SCENE_BYTES = 1 << 20  # a scene file (and a snapshot's configuration) is at most 1 MiB
MAX_CONFIG_CHARS = MAX_SCENE_BYTES
MAX_STRING = 10_000  # characters of a string value (a description is copied into every snapshot)
MAX_PARTICLES = 1_000_000_000  # the neighbour grid's int32 key arrays hold 2N entries, below 2^31
MAX_OUTPUTS = 100_000  # snapshots a run may write (end_time / output_interval)
MAX_STEPS = 1_000_000_000
# Every number of a scene, once in code units, is 0 or of a magnitude in this range: wider than any
# run needs when [units] sets the code units near the problem's scales, and well inside float64
# (a product of two such values is still finite and normal).
CODE_RANGE = (1e-30, 1e30)
NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")


class ConfigError(ValueError):
    """A scene file that cannot be run; the message is one line naming the key and what is allowed."""


@dataclass(frozen=True)
class Key:
    """One key of a section: its type, default, and an optional check with the text of what it allows."""

    name: str
    kind: type
    default: Any = REQUIRED
    allowed: str = ""
    check: Callable[[Any], bool] | None = None
    choices: tuple = ()
    doc: str = ""
    unit: str = ""  # a dimension of units.DIMENSIONS: converted to code units for SI scenes


def positive(name, default=REQUIRED, doc="", unit="", high=math.inf):
    """A number > 0 (and <= high, where given)."""
    allowed = "a number > 0" + (f" and <= {high:g}" if high < math.inf else "")
    return Key(name, float, default, allowed, lambda v: 0 < v <= high and math.isfinite(v), doc=doc, unit=unit)


def choice(name, options, default=REQUIRED, doc=""):
    return Key(name, str, default, "one of " + ", ".join(options), choices=tuple(options), doc=doc)


def _numbers(values, low=-math.inf):
    """Whether `values` are numbers (not booleans), finite and > low."""
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > low
               for v in values)


def number(name, default=REQUIRED, doc="", unit=""):
    return Key(name, float, default, "a finite number", math.isfinite, doc=doc, unit=unit)


def integer(name, low, default=REQUIRED, doc="", high=MAX_PARTICLES):
    return Key(name, int, default, f"an integer in {low} ... {high}", lambda v: low <= v <= high, doc=doc)


SECTIONS = {
    "scene": [
        Key("name", str, "scene", "a file name of 1-100 letters, digits, '_', '-' or '.', not starting with '.'",
            lambda v: NAME.fullmatch(v) is not None, doc="name used for the default run folder (runs/<name>)"),
        Key("description", str, "", f"a string of at most {MAX_STRING} characters"),
    ],
    "run": [
        positive("end_time", doc="time to stop", unit="time"),
        Key("output_interval", float, 0.0, "a number >= 0 (0: end_time/20)", lambda v: v >= 0 and math.isfinite(v),
            unit="time"),
        Key("device", str, "auto", "auto, cpu, cuda or cuda:N",
            lambda v: v in ("auto", "cpu", "cuda") or (v.startswith("cuda:") and v[5:].isdigit())),
        choice("precision", ("float64", "float32"), "float64"),
        Key("courant", float, 0.25, "a number in [1e-4, 1]", lambda v: 1e-4 <= v <= 1,
            doc="lambda of (A12) (below 1e-4 a run takes 10^4 times the steps it needs)"),
        integer("max_steps", 1, 10_000_000, high=MAX_STEPS),
        integer("sort_interval", 0, 10, high=1_000_000,
                doc="re-sort the gas into neighbour-grid order every this many steps (0: never)"),
        Key("cells_per_radius", int, 2, "1, 2, 3 or 4", lambda v: v in (1, 2, 3, 4),
            doc="neighbour-grid cells across the cell radius: q_max h for the rules of one h, q_max times "
                "each h level's largest h where h varies (speed only; 2 was 5% faster than 1 on an H100)"),
        choice("graph", ("auto", "on", "off"), "auto",
               doc="capture the step once and replay it (a CUDA graph): auto = on a GPU where the step "
                   "allows it (h rule fixed, no tree); on = also on the CPU"),
        Key("damping", float, 0.0, "a number >= 0", lambda v: v >= 0 and math.isfinite(v), unit="rate",
            doc="gamma of a damping term -gamma v, to relax a star to equilibrium (Appendix b)"),
        integer("cpu_threads", 0, 0, high=1024,
                doc="CPU device: the threads the pair passes are split over, 0 for every core (the results "
                    "are the same bit for bit; warpsph/launch.py)"),
        choice("time_steps", ("global", "individual"), "global",
               doc="global: every particle takes (A12)'s smallest step; individual: each its own, in "
                   "power-of-two fractions of a block (warpsph/block_steps.py; the log has one row a block)"),
        Key("block_step", float, 0.0, "a number >= 0 (0: output_interval/16)", lambda v: v >= 0 and math.isfinite(v),
            unit="time", doc="individual time steps: the longest step, a block (cut to land on the output times)"),
    ],
    "sph": [
        Key("dimension", int, REQUIRED, "1, 2 or 3", lambda v: v in (1, 2, 3)),
        choice("kernel", names(KERNELS), "gaussian", doc=described(KERNELS)),
        Key("gaussian_cutoff", float, 3.0, "a number in [1, 10]", lambda v: 1 <= v <= 10,
            doc="Gaussian cut-off radius in units of h (below 1 the cut kernel keeps under half its mass in "
                "3D; beyond 10 exp(-q^2) is below 1e-43)"),
        choice("pressure_force", names(FORCE_FORMS), "symmetric", doc=described(FORCE_FORMS)),
        Key("lax_alpha", float, 1.0, "a number in [0, 1]", lambda v: 0 <= v <= 1, doc="(A10); 1 = no damping"),
    ],
    "smoothing_length": [
        choice("rule", names(H_RULES), "fixed", doc="Sec. 4: " + described(H_RULES)),
        positive("h", doc="initial smoothing length", unit="length"),
        choice("method", ("newton", "update"), "newton", doc="global rule: Newton-Raphson or (A5)"),
        Key("grad_h_terms", bool, False, "true or false",
            doc="global rule: include the dh/dr terms of (2.26)/(A3) that the paper omits"),
        Key("sigma", float, 0.0, f"a number in 0 ... {MAX_PARTICLES} (0: from the initial h)",
            lambda v: 0 <= v <= MAX_PARTICLES,
            doc="(4.4) for the per_particle rule"),
        Key("eta", float, 1.0, "a number in [0.5, 3]", lambda v: 0.5 <= v <= 3.0,
            doc="adaptive rule: h = eta (m/rho)^(1/d)"),
    ],
    "units": [
        choice("system", ("code", "si"), "code",
               doc="code: every number is in code units; si: scene values and all output in SI"),
        Key("length", float, 1.0, "a number in 1e-15 ... 1e30 (m: a nucleus to beyond the observable universe)",
            lambda v: 1e-15 <= v <= 1e30, doc="si: the code unit of length, in m"),
        Key("mass", float, 1.0, "a number in 1e-30 ... 1e60 (kg: an electron to beyond the observable universe)",
            lambda v: 1e-30 <= v <= 1e60, doc="si: the code unit of mass, in kg (the time unit follows from G = 1)"),
    ],
    "gravity": [
        Key("enabled", bool, False, "true or false", doc="Gaussian-softened self-gravity, G = 1 in code units"),
        choice("softening", names(SOFTENINGS), "single", doc=described(SOFTENINGS)),
        choice("method", ("direct", "tree"), "direct",
               doc="direct O(N^2) sum, or Barnes-Hut tree with monopole and quadrupole moments"),
        Key("opening_angle", float, 0.5, "a number in (0, 1]", lambda v: 0 < v <= 1, doc="tree: theta"),
    ],
    "domain": [
        Key("periodic", list, [], "a list of distinct axes from 'x', 'y', 'z' (empty: open)",
            lambda v: all(isinstance(a, str) and a in AXES for a in v) and len(set(v)) == len(v),
            doc="the periodic axes (warpsph.domain); the others are open, walls being fixed particles"),
        Key("lower", list, [], "a list of finite numbers, one per axis of [sph] dimension", _numbers,
            doc="the periodic box's lower corner", unit="length"),
        Key("size", list, [], "a list of numbers > 0, one per axis of [sph] dimension",
            lambda v: _numbers(v, 0.0), doc="the periodic box's size along each axis", unit="length"),
    ],
    "eos": [
        choice("type", names(EOS), doc=described(EOS)),
        positive("sound_speed", 1.0, doc="isothermal", unit="velocity"),
        positive("K", 1.0, doc="polytropic: P = K rho^gamma", unit="polytropic_constant"),
        Key("gamma", float, 5.0 / 3.0, "a number in (1, 10]", lambda v: 1 < v <= 10,
            doc="polytropic and adiabatic (rho^gamma of a density of 1e30 code units stays finite up to 10)"),
    ],
    "viscosity": [
        choice("type", names(VISCOSITIES), "none", doc="adiabatic gas only: " + described(VISCOSITIES)),
        Key("alpha", float, 1.0, "a number in [0, 10]", lambda v: 0 <= v <= 10,
            doc="alpha of the viscosity (the switch's starting value and, with 'constant', its value)"),
        choice("switch", names(VISCOSITY_SWITCHES), "constant", doc=described(VISCOSITY_SWITCHES)),
        Key("alpha_min", float, 0.1, "a number in [0, 10]", lambda v: 0 <= v <= 10, doc="morris_monaghan: the floor"),
        Key("alpha_max", float, 1.0, "a number in [0, 10]", lambda v: 0 <= v <= 10,
            doc="morris_monaghan: the ceiling the source drives alpha toward"),
        Key("decay", float, 0.1, "a number in (0, 1]", lambda v: 0 < v <= 1,
            doc="morris_monaghan: sigma of the decay time tau = h/(sigma c) (Morris & Monaghan 1997: 0.1-0.2)"),
        Key("balsara", bool, False, "true or false",
            doc="Balsara (1995) limiter: alpha times |div v|/(|div v| + |curl v| + 1e-4 c/h), less viscosity in shear"),
        Key("conductivity", float, 0.0, "a number in [0, 10]", lambda v: 0 <= v <= 10,
            doc="alpha_u of Price (2008)'s artificial conductivity, signal speed sqrt(|P_i - P_j|/rho_ij) (0: none)"),
    ],
    "sinks": [
        Key("accretion_radius", float, 0.0, "a number >= 0 (0: no sinks)", lambda v: v >= 0 and math.isfinite(v),
            unit="length", doc="point masses take in the bound gas within this radius (warpsph/sinks.py)"),
        Key("density_threshold", float, 0.0, "a number >= 0 (0: none form)", lambda v: v >= 0 and math.isfinite(v),
            unit="density", doc="a sink forms at the densest gas particle once it is denser than this"),
    ],
}


def _check_value(section: str, key: Key, value):
    where = f"[{section}] {key.name}"
    if isinstance(value, bool) != (key.kind is bool):
        raise ConfigError(f"{where} = {value!r} has the wrong type; allowed: {key.allowed}")
    if key.kind is float and isinstance(value, int):
        value = float(value)
    if not isinstance(value, key.kind):
        raise ConfigError(f"{where} = {value!r} has the wrong type; allowed: {key.allowed}")
    if isinstance(value, str) and len(value) > MAX_STRING:
        raise ConfigError(f"{where} is a string of {len(value)} characters; allowed: at most {MAX_STRING}")
    if isinstance(value, str) and "\x00" in value:  # every string is copied into the snapshots' HDF5 text
        raise ConfigError(f"{where} holds a NUL character; allowed: text without NUL (HDF5 text cannot hold one)")
    if key.kind is list and key.check is not None and key.check(value):
        value = [float(v) if isinstance(v, int) else v for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r} is not finite; allowed: {key.allowed}")
    if key.choices and value not in key.choices:
        raise ConfigError(f"{where} = {value!r} is unknown; allowed: {key.allowed}")
    if key.check is not None and not key.check(value):
        raise ConfigError(f"{where} = {value!r} is out of range; allowed: {key.allowed}")
    return value


def resolve_section(section: str, keys: list[Key], table: dict) -> dict:
    """Check one table against its keys and fill in the defaults."""
    if not isinstance(table, dict):
        raise ConfigError(f"[{section}] must be a table of keys")
    known = {k.name for k in keys}
    for name in table:
        if name not in known:
            raise ConfigError(f"[{section}] has an unknown key '{name}'; allowed: {', '.join(sorted(known))}")
    out = {}
    for key in keys:
        if key.name in table:
            out[key.name] = _check_value(section, key, table[key.name])
        elif key.default is REQUIRED:
            raise ConfigError(f"[{section}] {key.name} is missing; required: {key.allowed}")
        else:
            out[key.name] = list(key.default) if isinstance(key.default, list) else key.default
    return out


def resolve(data: dict) -> dict:
    """The resolved configuration (plain nested dict) of a parsed scene file."""
    from .scenes import builder_keys

    allowed = list(SECTIONS) + ["initial"]
    for name in data:
        if name not in allowed:
            raise ConfigError(f"unknown section [{name}]; allowed: {', '.join(allowed)}")
    out = {name: resolve_section(name, keys, data.get(name, {})) for name, keys in SECTIONS.items()}
    if out["gravity"]["enabled"] and out["gravity"]["softening"] == "single" \
            and out["smoothing_length"]["rule"] == "per_particle":
        raise ConfigError("[gravity] softening = 'single' needs one h for all particles; with [smoothing_length] "
                          "rule = 'per_particle' allowed: softening = 'per_particle'")
    if out["smoothing_length"]["rule"] == "gravitational" and not out["gravity"]["enabled"]:
        raise ConfigError("[smoothing_length] rule = 'gravitational' needs [gravity] enabled = true")
    _check_adaptive(out)
    _check_domain(out)
    _check_energy(out)
    if out["run"]["output_interval"] == 0.0:
        out["run"]["output_interval"] = out["run"]["end_time"] / 20.0
    if out["run"]["block_step"] == 0.0:
        out["run"]["block_step"] = out["run"]["output_interval"] / 16.0
    _check_individual_steps(out)
    _check_sinks(out)
    if out["run"]["end_time"] / out["run"]["output_interval"] > MAX_OUTPUTS:
        raise ConfigError(f"[run] end_time / output_interval = {out['run']['end_time'] / out['run']['output_interval']:.3g}"
                          f" snapshots; allowed: at most {MAX_OUTPUTS}")
    initial = data.get("initial")
    if not isinstance(initial, dict) or "builder" not in initial:
        raise ConfigError("[initial] builder is missing; it names the initial conditions (see warpsph/scenes)")
    builder = initial["builder"]
    if not isinstance(builder, str):
        raise ConfigError(f"[initial] builder = {builder!r} has the wrong type; allowed: a builder's name")
    keys = builder_keys(builder)
    out["initial"] = {"builder": builder, **resolve_section("initial", keys, {k: v for k, v in initial.items()
                                                                               if k != "builder"})}
    check_code_units(out)
    return out


def _check_adaptive(out: dict) -> None:
    """The combinations the h rule 'adaptive' and the kernel softening allow."""
    sph, gravity = out["sph"], out["gravity"]
    if out["smoothing_length"]["rule"] == "adaptive":
        if sph["pressure_force"] != "symmetric":
            raise ConfigError("[smoothing_length] rule = 'adaptive' derives its force from the Lagrangian; "
                              "allowed: [sph] pressure_force = 'symmetric'")
        if gravity["enabled"] and gravity["softening"] != "kernel":
            raise ConfigError("[smoothing_length] rule = 'adaptive' with gravity conserves energy only with the "
                              "kernel's own softening; allowed: [gravity] softening = 'kernel'")
    if gravity["enabled"] and gravity["softening"] == "kernel":
        if sph["kernel"] != "gaussian" or sph["dimension"] != 3:
            raise ConfigError("[gravity] softening = 'kernel' is the potential of the 3D Gaussian; allowed: "
                              "[sph] kernel = 'gaussian' with dimension = 3")
        if out["smoothing_length"]["rule"] == "per_particle":
            raise ConfigError("[gravity] softening = 'kernel' with h per particle needs its h-terms; allowed: "
                              "[smoothing_length] rule = 'adaptive', 'fixed', 'global' or 'gravitational'")
        if out["smoothing_length"]["grad_h_terms"]:
            raise ConfigError("[smoothing_length] grad_h_terms = true carries the h-terms of the single "
                              "softening; allowed with [gravity] softening = 'kernel': grad_h_terms = false")


def _check_energy(out: dict) -> None:
    """The adiabatic gas and its viscosity: the energy equation needs h that it can differentiate."""
    adiabatic = out["eos"]["type"] == "adiabatic"
    if out["viscosity"]["type"] != "none" and not adiabatic:
        raise ConfigError("[viscosity] type = %r acts on the energy equation; allowed with [eos] type = %r: "
                          "type = 'none'" % (out["viscosity"]["type"], out["eos"]["type"]))
    if adiabatic:
        rule = out["smoothing_length"]["rule"]
        if rule not in ("adaptive", "fixed"):
            raise ConfigError(f"[eos] type = 'adiabatic' conserves energy with h that follows rho or stays fixed; "
                              f"allowed: [smoothing_length] rule = 'adaptive' or 'fixed', not {rule!r}")
        if out["sph"]["pressure_force"] != "symmetric":
            raise ConfigError("[eos] type = 'adiabatic' takes du/dt from the symmetric force's pair sum; "
                              "allowed: [sph] pressure_force = 'symmetric'")
        if out["sph"]["lax_alpha"] != 1.0:
            raise ConfigError("[sph] lax_alpha < 1 (Lax damping) removes kinetic energy without heating the gas; "
                              "allowed with [eos] type = 'adiabatic': lax_alpha = 1 and a [viscosity]")


def _require(setting: str, needs: list, otherwise: str) -> None:
    """One line naming every (condition, text) of `needs` that `setting` needs and does not have."""
    missing = [text for ok, text in needs if not ok]
    if missing:
        raise ConfigError(f"{setting} needs " + " and ".join(missing) + f"; allowed otherwise: {otherwise}")


def _check_individual_steps(out: dict) -> None:
    """What individual time steps (warpsph/block_steps.py) are built for: the adiabatic gas with h
    per particle from its density, undamped."""
    run = out["run"]
    if run["time_steps"] != "individual":
        return
    needs = [(out["eos"]["type"] == "adiabatic", "[eos] type = 'adiabatic'"),
             (out["smoothing_length"]["rule"] == "adaptive", "[smoothing_length] rule = 'adaptive'"),
             (run["damping"] == 0.0, "[run] damping = 0"),
             (run["graph"] != "on", "[run] graph = 'auto' or 'off'")]
    _require("[run] time_steps = 'individual'", needs, "time_steps = 'global'")


def _check_sinks(out: dict) -> None:
    """Sinks pull by gravity and are made on the host between whole steps."""
    sinks = out["sinks"]
    if sinks["density_threshold"] > 0.0 and sinks["accretion_radius"] == 0.0:
        raise ConfigError("[sinks] density_threshold > 0 forms sinks of the accretion radius; required with it: "
                          "accretion_radius > 0")
    if sinks["accretion_radius"] == 0.0:
        return
    needs = [(out["gravity"]["enabled"], "[gravity] enabled = true"),
             (out["run"]["time_steps"] == "global", "[run] time_steps = 'global'"),
             (out["run"]["graph"] != "on", "[run] graph = 'auto' or 'off'")]
    _require("[sinks] accretion_radius > 0", needs, "accretion_radius = 0")


def _check_domain(out: dict) -> None:
    """The periodic axes lie within the dimension and have a box; gravity stays open."""
    domain, dim = out["domain"], out["sph"]["dimension"]
    for axis in domain["periodic"]:
        if AXES.index(axis) >= dim:
            raise ConfigError(f"[domain] periodic names axis '{axis}' beyond [sph] dimension = {dim}; allowed: "
                              f"{', '.join(repr(a) for a in AXES[:dim])}")
    for name in ("lower", "size"):
        if domain[name] and len(domain[name]) != dim:
            raise ConfigError(f"[domain] {name} = {domain[name]!r} has {len(domain[name])} numbers; allowed: "
                              f"{dim}, one per axis of [sph] dimension")
    if domain["periodic"] and not domain["size"]:
        raise ConfigError(f"[domain] size is missing; required with periodic axes: a list of {dim} numbers > 0")
    if domain["periodic"] and out["gravity"]["enabled"]:
        raise ConfigError("[domain] periodic with [gravity] enabled = true: periodic gravity needs Ewald sums, "
                          "not built; allowed: periodic = [] or enabled = false")


def check_code_units(config: dict) -> None:
    """Every number of a resolved configuration, converted to code units, is 0 where the scene's is
    0, else within CODE_RANGE (a number that underflows to 0 in the conversion is out of range)."""
    from .units import config_to_code

    low, high = CODE_RANGE
    code = config_to_code(config, section_keys(config))
    for section, table in code.items():
        for key, value in table.items():
            given = config[section][key]
            pairs = zip(value, given) if isinstance(value, list) else [(value, given)]
            for number, stated in pairs:
                if section == "units" or isinstance(number, bool) or not isinstance(number, (int, float)):
                    continue
                if not (stated == 0 or low <= abs(number) <= high):
                    raise ConfigError(f"[{section}] {key} = {config[section][key]!r} is {number:.3g} in code units; "
                                      f"allowed: 0 or a magnitude in {low:g} ... {high:g} in code units (set [units] "
                                      f"length and mass near the problem's scales)")


def output_count(code: dict) -> int:
    """The most snapshots a run of a configuration (in code units) writes: indices 0 ... this - 1."""
    run = code["run"]
    return int(math.ceil(run["end_time"] / run["output_interval"])) + 2


def section_keys(config: dict) -> dict:
    """The Key lists of every section of a resolved configuration, [initial] from its builder."""
    from .scenes import builder_keys

    return {**SECTIONS, "initial": builder_keys(config["initial"]["builder"])}


def parse_toml(text: str) -> dict:
    """TOML text as a dict; not TOML (or nested too deeply to parse) is a ConfigError."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"not valid TOML ({e})") from None
    except RecursionError:
        raise ConfigError("not valid TOML here (nested too deeply); allowed: tables of numbers, strings and "
                          "booleans") from None


def parse_setting(text: str) -> tuple[str, str, Any]:
    """A tool's `--set section.key=value` (the value in TOML) as (section, key, value); anything else
    a ConfigError naming it."""
    name, sep, value = text.partition("=")
    section, dot, key = name.strip().partition(".")
    if not sep or not dot or not section or not key.strip():
        raise ConfigError(f"--set {text!r}: give section.key=value (value in TOML)")
    try:
        return section, key.strip(), parse_toml(f"v = {value.strip()}")["v"]
    except ConfigError:
        raise ConfigError(f"--set {text!r}: the value is not TOML (strings in quotes)") from None


def load_scene(path) -> dict:
    """Read (at most MAX_SCENE_BYTES) and resolve a scene file; every problem is a ConfigError
    naming the file."""
    from .files import read_bounded

    data = read_bounded(path, MAX_SCENE_BYTES, "scene file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start}); a scene file is TOML, UTF-8") from None
    try:
        return resolve(parse_toml(text))
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def to_toml(config: dict) -> str:
    """A resolved configuration as TOML text, readable by load_scene; written by tomli-w, so that
    every string (quotes, backslashes, newlines, control characters) comes back as it was."""
    return tomli_w.dumps(config)


def from_toml(text: str) -> dict:
    """Parse and resolve TOML text (the inverse of to_toml)."""
    return resolve(parse_toml(text))
