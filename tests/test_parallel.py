"""The domain split over MPI ranks (warpsph/parallel), run under mpiexec on the CPU device.

Each test launches `mpiexec -n R` (R = 1, 2, 3; mpich from PyPI, the `test` extra) as a
subprocess with a timeout and compares what it wrote with the one-rank run of the same scene
(warpsph.simulation, in this process): the split changes only the order of the sums, so the
runs agree to rounding. Skipped, with the reason, only where no mpiexec is installed.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warpsph.io import load_snapshot
from warpsph.run_folder import read_log
from warpsph.simulation import Simulation

from conftest import SCENES, scene as scene_config

ROOT = Path(__file__).resolve().parent.parent
MPIEXEC = shutil.which("mpiexec", path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install mpich, the test extra)")
SHOCK = SCENES / "isothermal_shock.toml"
FIELDS = ("position", "velocity", "acceleration", "density", "pressure", "smoothing_length", "mass", "id", "fixed")
ENERGY_FIELDS = (*FIELDS, "internal_energy", "sound_speed", "alpha")


def small_scene(tmp_path: Path, scene: Path, name: str, changes: dict) -> Path:
    """A copy of `scene` with the lines `key = ...` of `changes` replaced (key -> new value text)."""
    lines = []
    for line in scene.read_text().splitlines():
        key = line.split("=")[0].strip()
        lines.append(f"{key} = {changes[key]}" if "=" in line and key in changes else line)
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def compare_logs(run: Path, reference: Path, columns: tuple, tolerance: float = 1e-12) -> None:
    """The same steps, dt to `tolerance` relative (a minimum, but of the sums' rounding where h is
    solved), the log's `columns` to `tolerance` of their largest |value|."""
    log, log_reference = read_log(run), read_log(reference)
    assert np.array_equal(log["step"], log_reference["step"])
    assert np.max(np.abs(log["dt"] - log_reference["dt"])) <= tolerance * np.max(log_reference["dt"])
    for column in columns:
        scale = float(np.max(np.abs(log_reference[column])))
        assert np.max(np.abs(log[column] - log_reference[column])) <= tolerance * scale, column


def launch(ranks: int, *args, timeout: float = 300) -> subprocess.CompletedProcess:
    """`mpiexec -n ranks python ARGS` from the repository root, this checkout first on the path."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def split_run(ranks: int, out: Path, *args, entry: tuple = ("-m", "warpsph.parallel.run")) -> None:
    done = launch(ranks, *entry, *args, "--out", out, "--quiet", "--device", "cpu")
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def shock_one_rank(tmp_path_factory) -> Path:
    """The isothermal shock (94 particles, 40 steps to t = 20) on one rank, no split."""
    out = tmp_path_factory.mktemp("shock") / "one"
    Simulation.from_scene(SHOCK, device="cpu", out=out).run(figure=False)
    return out


def largest_difference(run: Path, reference: Path, fields: tuple = FIELDS) -> float:
    """The largest difference of any of `fields` of any snapshot, relative to that field's largest
    |value|, after checking that both runs wrote the same snapshots at the same times and steps."""
    names = [p.name for p in sorted((reference / "snapshots").glob("snap_*.h5"))]
    assert [p.name for p in sorted((run / "snapshots").glob("snap_*.h5"))] == names
    worst = 0.0
    for name in names:
        a, b = load_snapshot(run / "snapshots" / name), load_snapshot(reference / "snapshots" / name)
        assert (a.time, a.step) == (b.time, b.step)
        for field in fields:
            scale = float(np.max(np.abs(b.particles[field]))) or 1.0
            worst = max(worst, float(np.max(np.abs(a.particles[field] - b.particles[field]))) / scale)
    return worst


@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_shock_on_ranks_agrees_with_one_rank(shock_one_rank, tmp_path, ranks):
    """Sec. 5a's shock split over 1, 2 and 3 ranks against the unsplit run: every field of every
    snapshot (the rows in id order) to 1e-12 of its largest value, the log's sums likewise. The
    split changes only the order of the neighbour sums and the log's sums (a few ulp a step, and
    the Lax-damped shock does not amplify them): measured 0 (bit for bit) on 1 rank, 1e-15 to 3e-14
    on 2 and 3 (the decomposition follows measured times, so it varies from run to run). Ids,
    fixed flags and masses must match exactly (a particle lost or doubled would not). The log: the
    same steps and dt (a minimum: exact), its energies to 1e-12 relative (measured 1e-16 to 1e-15)."""
    out = tmp_path / f"ranks{ranks}"
    if ranks == 2:  # `mpiexec -n 2 warpsph run SCENE`: the command itself (balance: measured time)
        split_run(ranks, out, SHOCK, entry=("-m", "warpsph.cli", "run"))
    else:
        split_run(ranks, out, SHOCK, "--balance", "time")
    assert largest_difference(out, shock_one_rank) <= 1e-12
    last, reference = load_snapshot(sorted((out / "snapshots").glob("*.h5"))[-1]), \
        load_snapshot(sorted((shock_one_rank / "snapshots").glob("*.h5"))[-1])
    for field in ("id", "fixed", "mass"):
        assert np.array_equal(last.particles[field], reference.particles[field])
    log, log_reference = read_log(out), read_log(shock_one_rank)
    assert np.array_equal(log["step"], log_reference["step"]) and np.array_equal(log["dt"], log_reference["dt"])
    for column in ("kinetic", "internal", "energy", "shock_invariant"):
        scale = float(np.max(np.abs(log_reference[column])))
        assert np.max(np.abs(log[column] - log_reference[column])) <= 1e-12 * scale, column
    # The momentum is zero to rounding: measured against sqrt(2 M K_max), as the shock's own report does.
    scale = np.sqrt(2.0 * reference.particles["mass"].sum() * np.max(log_reference["kinetic"]))
    assert np.max(np.abs(log["momentum_x"] - log_reference["momentum_x"])) <= 1e-12 * scale


@pytest.fixture(scope="module")
def sod_one_rank(tmp_path_factory) -> tuple[Path, Path]:
    """Sod's tube (scenes/shock_tube_1d.toml: adiabatic gas, h rule 'adaptive', viscosity and
    conductivity, periodic in x) with 80 + 10 particles, 60 steps to t = 0.1, on one rank, no split:
    the scene file and the run folder."""
    folder = tmp_path_factory.mktemp("sod")
    scene = small_scene(folder, SCENES / "shock_tube_1d.toml", "sod_small", {"n_left": "80", "end_time": "0.1"})
    Simulation.from_scene(scene, device="cpu", out=folder / "one").run(figure=False)
    return scene, folder / "one"


@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_sod_tube_on_ranks_agrees_with_one_rank(sod_one_rank, tmp_path, ranks):
    """The adiabatic gas with the adaptive h (its solve's h, rho, Omega, the predicted u and v, alpha,
    div v and curl v refreshed on the ghosts) on a periodic axis (the halo by the minimum image:
    the wrap at x = +-1 joins the first and the last rank's ranges) split over 1, 2 and 3 ranks
    against the unsplit run: every field of every snapshot to 1e-12 of its largest value (measured
    1e-15 on 1 rank, 1e-13 on 2 and 3: the acceleration, whose sums cancel most), the steps the
    same, dt and the log's energies to 1e-12 relative (measured: dt 0 to 2e-15, the energies 3e-16
    to 5e-16). Without the periodic halo the 2-rank run differs by 1e-1 at t = 0."""
    scene, reference = sod_one_rank
    out = tmp_path / f"ranks{ranks}"
    split_run(ranks, out, scene)
    assert largest_difference(out, reference, ENERGY_FIELDS) <= 1e-12
    compare_logs(out, reference, ("kinetic", "internal", "energy", "h_max"))


def test_restart_of_the_sod_tube_on_another_number_of_ranks(sod_one_rank, tmp_path):
    """The adiabatic gas's state (u, the predicted u and v, alpha; u^n from each rank's du/dt) through
    a snapshot written as a file a rank and an index (--snapshot-files ranks): the 3-rank run's
    snapshots read back as the unsplit run's to 1e-12 of each field's largest value, each over
    three rank files; its snapshot at t = 0.05 continued on 2 ranks agrees with the unsplit run's
    last snapshot likewise (measured 4e-15)."""
    scene, reference = sod_one_rank
    split_run(3, tmp_path / "three", scene, "--snapshot-files", "ranks")
    assert largest_difference(tmp_path / "three", reference, ENERGY_FIELDS) <= 1e-12
    for index in (tmp_path / "three" / "snapshots").glob("snap_*.h5"):
        ranks = sorted(p.name for p in (index.parent / index.name.replace(".h5", ".ranks")).iterdir())
        assert ranks == ["rank_0000.h5", "rank_0001.h5", "rank_0002.h5"]
    split_run(2, tmp_path / "two", "--restart", tmp_path / "three" / "snapshots" / "snap_00001.h5")
    a, b = (load_snapshot(run / "snapshots" / "snap_00002.h5") for run in (tmp_path / "two", reference))
    assert (a.time, a.step) == (b.time, b.step)
    for field in ENERGY_FIELDS:
        scale = float(np.max(np.abs(b.particles[field]))) or 1.0
        assert np.max(np.abs(a.particles[field] - b.particles[field])) <= 1e-12 * scale, field


@pytest.fixture(scope="module")
def evrard_one_rank(tmp_path_factory) -> tuple[Path, Path]:
    """Evrard's collapse (scenes/evrard_collapse.toml: self-gravity by the direct sum with the
    kernel's softening, the adaptive h with its zeta terms, the adiabatic gas with the switch)
    with 250 particles, 21 steps to t = 0.5, on one rank, no split: the scene file and the run folder."""
    folder = tmp_path_factory.mktemp("evrard")
    scene = small_scene(folder, SCENES / "evrard_collapse.toml", "evrard_small",
                        {"n_particles": "250", "end_time": "0.5", "output_interval": "0.25"})
    Simulation.from_scene(scene, device="cpu", out=folder / "one").run(figure=False)
    return scene, folder / "one"


@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_self_gravitating_collapse_on_ranks_agrees_with_one_rank(evrard_one_rank, tmp_path, ranks):
    """Gravity across ranks (the ring of blocks, ring.py) with the adaptive h and the adiabatic gas,
    on 1, 2 and 3 ranks (re-shared at steps 10 and 20) against the unsplit run: every field of
    every snapshot, positions and accelerations among them, to 1e-10 of its largest value
    (measured: 3e-15, the acceleration; positions 3e-16), the steps the same, dt and the log's
    kinetic, internal, gravitational and total energies to 1e-12 relative (measured: dt 2e-16 to
    9e-16, the energies 3e-16)."""
    scene, reference = evrard_one_rank
    out = tmp_path / f"ranks{ranks}"
    split_run(ranks, out, scene)
    assert largest_difference(out, reference, ENERGY_FIELDS) <= 1e-10
    compare_logs(out, reference, ("kinetic", "internal", "gravitational", "energy", "h_max"))
    momentum = np.sqrt(2.0 * 1.0 * np.max(read_log(reference)["kinetic"]))  # M = 1
    for axis in "xyz":
        assert np.max(np.abs(read_log(out)[f"momentum_{axis}"] - read_log(reference)[f"momentum_{axis}"])) \
            <= 1e-12 * momentum


# The paper's h rules on a split: scene -> (its changes, the tolerance of every field and log column)
PAPER_H_RULES = {
    # h = h0 W0/W (the log's W, summed over the ranks; a re-share passes on the W observed last)
    "pressureless_collapse_paper": ({"n_particles": "250", "end_time": "9e11", "output_interval": "1.5e11"}, 1e-12),
    # (4.1)/(A4) by Newton's method, its sums over the ranks: the iteration stops at a residual of
    # 1e-10 (smoothing_length._TOLERANCE), and the sums' rounding can move where, so h agrees to that
    "isothermal_collapse_paper": ({"n_particles": "250", "end_time": "6e11", "output_interval": "2e11"}, 1e-9),
    # (4.4), each particle's own h, sigma the median of every rank's neighbour counts
    "isothermal_collapse_per_particle_h": ({"n_particles": "250", "end_time": "6e11", "output_interval": "2e11"},
                                           1e-12),
}


@pytest.mark.parametrize("ranks", [2, 3])
@pytest.mark.parametrize("name", PAPER_H_RULES)
def test_the_papers_h_rules_on_ranks_agree_with_one_rank(tmp_path, name, ranks):
    """The collapses with the paper's h rules (250 particles, 10-16 steps to 0.6-0.9 t_ff) on 2 and
    3 ranks against the unsplit run: the steps the same, every field of every snapshot, dt, h_max
    and the energies within the rule's tolerance (PAPER_H_RULES; measured: the gravitational rule
    1.6e-15, the global 1.3e-11 (h 8.8e-11), the per-particle 3.8e-15)."""
    changes, tolerance = PAPER_H_RULES[name]
    scene = small_scene(tmp_path, SCENES / f"{name}.toml", "small", changes)
    Simulation.from_scene(scene, device="cpu", out=tmp_path / "one").run(figure=False)
    split_run(ranks, tmp_path / "split", scene)
    assert largest_difference(tmp_path / "split", tmp_path / "one") <= tolerance
    compare_logs(tmp_path / "split", tmp_path / "one", ("kinetic", "internal", "gravitational", "energy", "h_max"),
                 tolerance)


@pytest.fixture(scope="module")
def tidal_one_rank(tmp_path_factory) -> tuple[Path, Path]:
    """The tidal encounter (scenes/tidal_capture.toml: a polytrope of 30 particles relaxed to t = 6,
    the global h rule, a point mass on the parabola, the single-h softening, direct gravity) to
    t = 40, 64 steps, on one rank: the scene file and the run folder."""
    folder = tmp_path_factory.mktemp("tidal")
    star = {"initial.n_particles": 30, "smoothing_length.h": 1.2, "run.end_time": 6.0, "run.output_interval": 1.5}
    Simulation(scene_config("polytrope_relax", **star), device="cpu", out=folder / "star").run(figure=False)
    path = small_scene(folder, SCENES / "tidal_capture.toml", "tidal_small",
                       {"star_snapshot": f'"{folder / "star"}"', "end_time": "40.0", "output_interval": "10.0"})
    Simulation.from_scene(path, device="cpu", out=folder / "one").run(figure=False)
    return path, folder / "one"


@pytest.mark.parametrize("ranks", [2, 3])
def test_point_masses_on_ranks_agree_with_one_rank(tidal_one_rank, tmp_path, ranks):
    """The point mass on a split: every rank holds it, last in its rows as on one rank; it receives
    gravity from every rank's gas and is a source for all after the gas blocks (ring.py), the log
    sums rank 0's, the snapshot writes it last. Against the unsplit run on 2 and 3 ranks: the steps
    the same, every field of every snapshot to 1e-9 (the global h rule's Newton stop; measured
    1.5e-11), dt, h_max and the energies, W_pm among them, to 1e-9 (measured 1.4e-11 at most), the
    momentum and angular momentum to 1e-12 of their scale sqrt(2 M K_max) (times the star's orbit,
    40, for L; measured 2.3e-16 and 1.7e-16)."""
    scene_file, reference = tidal_one_rank
    out = tmp_path / f"ranks{ranks}"
    split_run(ranks, out, scene_file)
    assert largest_difference(out, reference) <= 1e-9
    compare_logs(out, reference, ("kinetic", "internal", "gravitational", "energy", "h_max", "point_mass_potential"),
                 1e-9)
    log, log_reference = read_log(out), read_log(reference)
    momentum = np.sqrt(2.0 * 2.0 * np.max(log_reference["kinetic"]))  # M = 2: the star and its partner
    for axis in "xyz":
        assert np.max(np.abs(log[f"momentum_{axis}"] - log_reference[f"momentum_{axis}"])) <= 1e-12 * momentum
        assert np.max(np.abs(log[f"angular_{axis}"] - log_reference[f"angular_{axis}"])) <= 1e-12 * 40 * momentum


def test_point_masses_need_the_direct_sum_and_one_snapshot_file(tidal_one_rank, tmp_path):
    """The tree across ranks and the rank files do not carry point masses: one line each, status 2."""
    scene_file, _reference = tidal_one_rank
    tree = tmp_path / "tree.toml"
    tree.write_text(with_line(scene_file.read_text(), "[gravity]", 'method = "tree"'))
    for path, options, message in [
            (tree, [], "point masses are split with gravity by the direct sum only; allowed: [gravity] method = "
                       "'direct', or this scene on one rank"),
            (scene_file, ["--snapshot-files", "ranks"], "point masses are written in one snapshot file only; "
                                                         "allowed: snapshot files 'one', or this scene on one rank")]:
        done = launch(2, "-m", "warpsph.parallel.run", path, *options, "--out", tmp_path / "x", "--quiet",
                      "--device", "cpu", timeout=120)
        assert done.returncode == 2
        assert done.stderr.strip().splitlines() == [f"warpsph: error: {message}"]


@pytest.fixture(scope="module")
def sinks_one_rank(tmp_path_factory) -> tuple[Path, Path]:
    """The dust cloud of 300 particles in solid-body rotation with sinks (scenes/pressureless_collapse.toml
    with the rotating sink case of tests/test_sinks.py) to 1.1 t_ff, on one rank: the scene file and
    the run folder."""
    folder = tmp_path_factory.mktemp("sinks")
    path = small_scene(folder, SCENES / "pressureless_collapse.toml", "sinks_small",
                       {"n_particles": "300", "h": "1.5e14", "end_time": "1.1e12", "output_interval": "2.2e11"})
    text = with_line(path.read_text(), "[initial]", "angular_velocity = 4.3e-13")
    path.write_text(text + "\n[sinks]\naccretion_radius = 6e13\ndensity_threshold = 8.8e-14\n")
    Simulation.from_scene(path, device="cpu", out=folder / "one").run(figure=False)
    return path, folder / "one"


@pytest.mark.parametrize("ranks", [2, 3])
def test_sinks_on_ranks_agree_with_one_rank(sinks_one_rank, tmp_path, ranks):
    """Sinks on a split: rank 0 gathers the whole set each step, plans the joins as one rank would,
    and every rank starts afresh from the joined rows. Against the unsplit run on 2 and 3 ranks:
    the same sink (mass and spin), every field of every snapshot to 1e-12 of its largest value
    (measured 2.1e-15), the steps the same, dt, the energies (the accreted part included) and the
    angular momentum with the spin to 1e-12 (measured 5.2e-14, the accreted energy, a difference)."""
    scene_file, reference = sinks_one_rank
    out = tmp_path / f"ranks{ranks}"
    split_run(ranks, out, scene_file)
    assert largest_difference(out, reference) <= 1e-12
    compare_logs(out, reference, ("kinetic", "gravitational", "energy", "accreted", "sink_mass", "angular_z"))
    assert read_log(reference)["sink_mass"][-1] > 0
    spins = [np.array(load_snapshot(sorted((run / "snapshots").glob("snap_*.h5"))[-1]).integrator["sink_spin"])
             for run in (out, reference)]
    assert np.max(np.abs(spins[0] - spins[1])) <= 1e-12 * np.max(np.abs(spins[1])) and np.any(spins[1])


@pytest.mark.parametrize("ranks", [2, 3])
def test_essential_trees_against_the_direct_sum(ranks):
    """The tree across ranks (essential_trees.py) for the Evrard sphere of 3000 particles shared by
    Morton ranges over 2 ranks, and over 3 with the last holding none: the force against the
    one-rank direct sum within the tree's target (median 1e-3, 99th percentile 1.5e-3, as
    tests/test_tree_gravity.py asks of one rank) and no worse than twice the one-rank tree's median
    (measured: median 1.26e-4, 99th percentile 2.8e-4, the one-rank tree, the CPU's cell walk,
    1.71e-4 and 5.4e-4: the boxes' test is the stricter); potentials within 1e-4 (measured 1.2e-5)."""
    done = launch(ranks, ROOT / "tests" / "mpi" / "essential_trees.py")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"essential trees {ranks} ") and done.stdout.strip().endswith("ok")


@pytest.fixture(scope="module")
def evrard_tree_one_rank(evrard_one_rank) -> tuple[Path, Path]:
    """The collapse of evrard_one_rank with tree gravity (theta 0.5), on one rank, no split."""
    scene, reference = evrard_one_rank
    tree_scene = scene.with_name("evrard_tree.toml")
    tree_scene.write_text(with_line(scene.read_text(), "[gravity]", 'method = "tree"'))
    out = reference.with_name("one_tree")
    Simulation.from_scene(tree_scene, device="cpu", out=out).run(figure=False)
    return tree_scene, out


@pytest.mark.parametrize("ranks", [2, 3])
def test_tree_collapse_on_ranks_agrees_with_one_rank(evrard_tree_one_rank, tmp_path, ranks):
    """The collapse with the tree across ranks (essential_trees.py) on 2 and 3 ranks against the
    unsplit tree run: the steps the same; every field of every snapshot within 1e-4 of its largest
    value (the tree's own force error, ~1e-4, over 21 steps; measured 1.5e-6 and 1.2e-6), dt and the
    log's energies within 1e-6 (measured: dt 6e-8 and 7e-8, the energies 3.8e-8 and 4.5e-8), and the
    total energy kept as on one rank (1.13e-4 over the run on 1, 2 and 3 ranks)."""
    scene, reference = evrard_tree_one_rank
    out = tmp_path / f"ranks{ranks}"
    split_run(ranks, out, scene)
    assert largest_difference(out, reference, ENERGY_FIELDS) <= 1e-4
    compare_logs(out, reference, ("kinetic", "internal", "gravitational", "energy"), tolerance=1e-6)
    energy = read_log(out)["energy"]
    assert np.max(np.abs(energy - energy[0])) / abs(energy[0]) < 2e-4


def test_isothermal_collapse_from_a_guess_of_h_on_three_ranks(tmp_path):
    """Sec. 5c's collapse (SI units, the isothermal gas's gather force with Omega and zeta, gravity)
    with 200 particles, 10 steps to 1e12 s, whose first solve starts from the scene's guess of h
    and outgrows the first halo (the forces evaluated again in a wider one): on 3 ranks against the
    unsplit run, every field to 1e-10 (measured 4e-15; positions 3e-16) and dt and the log's
    energies to 1e-12 (measured 1.5e-15 and 4e-16). Without the scene's sinks, which the split
    does not take (nor would they form by 1e12 s)."""
    scene = small_scene(tmp_path, SCENES / "isothermal_collapse.toml", "collapse_small",
                        {"n_particles": "200", "end_time": "1.0e12", "output_interval": "2.5e11",
                         "accretion_radius": "0.0", "density_threshold": "0.0"})
    Simulation.from_scene(scene, device="cpu", out=tmp_path / "one").run(figure=False)
    split_run(3, tmp_path / "three", scene)
    assert largest_difference(tmp_path / "three", tmp_path / "one") <= 1e-10
    compare_logs(tmp_path / "three", tmp_path / "one", ("kinetic", "internal", "gravitational", "energy"))


def test_ring_gravity_against_the_whole_sum():
    """The ring's sum (ring.py) for 130 particles of unequal masses and h, 3 of them point masses
    (on every rank), over 3 ranks, the last holding none of the gas, each softening: accelerations and potentials
    against compute_gravity over the whole set to 1e-13 of their largest value (measured 9.3e-16 and 8.2e-16)."""
    done = launch(3, ROOT / "tests" / "mpi" / "ring.py")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ring 3 ") and done.stdout.strip().endswith("ok")


def test_restart_of_a_three_rank_run_on_two_ranks(shock_one_rank, tmp_path):
    """A 3-rank run's snapshot at t = 8 continued on 2 ranks into a new folder: its snapshots from
    t = 8 on agree with the unsplit run's to 1e-12 (measured: as the uninterrupted split runs)."""
    three = tmp_path / "three"
    split_run(3, three, SHOCK, "--balance", "count")
    two = tmp_path / "two"
    split_run(2, two, "--restart", three / "snapshots" / "snap_00008.h5", "--balance", "count")
    worst = 0.0
    for path in sorted((two / "snapshots").glob("snap_*.h5")):
        a, b = load_snapshot(path), load_snapshot(shock_one_rank / "snapshots" / path.name)
        assert (a.time, a.step) == (b.time, b.step)
        for field in FIELDS:
            scale = float(np.max(np.abs(b.particles[field]))) or 1.0
            worst = max(worst, float(np.max(np.abs(a.particles[field] - b.particles[field]))) / scale)
    assert path.name == "snap_00020.h5"
    assert worst <= 1e-12


def test_no_particle_lost_or_doubled_over_a_thousand_migrations():
    """48 particles of distinct masses drifting through a periodic cube (some jump across it),
    shared out over 3 ranks 1000 times (alternately by count and by an unequal cost): after every
    migration the ranks hold 48 particles (by count within one of 16 each); at the end the ids are
    0 ... 47 once each and every mass is its own, bit for bit; every 50th time the ghosts hold every
    particle of another rank within the halo width of an owned one (brute force), none twice and
    no owned one. Measured: about 7300 particles moved."""
    done = launch(3, ROOT / "tests" / "mpi" / "migrations.py", 1000)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("migrations 1000 moved ") and done.stdout.strip().endswith("ok")
    assert int(done.stdout.split()[3]) > 1000  # particles did move between ranks


def assert_kept(run: Path, reference: Path, count: int) -> None:
    """A stopped run kept exactly its snapshots 0 ... count - 1, each the unsplit shock's to 1e-12
    (positions, of the largest coordinate, x_max = 171)."""
    kept = sorted((run / "snapshots").glob("snap_*.h5"))
    assert [p.name for p in kept] == [f"snap_{k:05d}.h5" for k in range(count)]
    for path in kept:
        a, b = load_snapshot(path), load_snapshot(reference / "snapshots" / path.name)
        assert np.max(np.abs(a.particles["position"] - b.particles["position"])) <= 1e-12 * 171.0


def test_a_failing_rank_ends_the_run_with_one_line(shock_one_rank, tmp_path):
    """Rank 1 of 2 raises in the forces of step 14 (t = 7, before its snapshot): the launch ends (no
    rank waits for it) with a non-zero status and one line on stderr naming the rank and the error;
    the snapshots written before (t = 0 ... 6) are kept, complete and those of the unsplit run to 1e-12."""
    out = tmp_path / "failed"
    done = launch(2, ROOT / "tests" / "mpi" / "failing_rank.py", 14, SHOCK, "--out", out, "--quiet", "--device", "cpu",
                  timeout=120)
    assert done.returncode != 0
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("warpsph: error on rank 1 of 2: RuntimeError: injected failure at step 14")
    assert_kept(out, shock_one_rank, 7)


def test_a_rank_file_that_cannot_be_written_ends_the_run_with_one_line(shock_one_rank, tmp_path):
    """Rank 1 of 2 cannot write its file of snapshot 3 (--snapshot-files ranks; tests/mpi/
    failing_write.py): every rank stops with the output error's status, one line from rank 0 names
    the file, snapshots 0 ... 2 are kept (indexes over rank files, those of the unsplit run to 1e-12)
    and no index of snapshot 3 is written."""
    out = tmp_path / "unwritable"
    done = launch(2, ROOT / "tests" / "mpi" / "failing_write.py", 3, SHOCK, "--out", out, "--snapshot-files", "ranks",
                  "--quiet", "--device", "cpu", timeout=120)
    assert done.returncode == 4, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("warpsph: error: ") and "snap_00003.ranks/rank_0001.h5: cannot write" in lines[0]
    assert_kept(out, shock_one_rank, 3)


def test_bad_input_is_one_line_from_rank_zero(tmp_path):
    """A scene the split cannot run (individual time steps): one line, status 2, nothing written."""
    path = tmp_path / "scene.toml"
    path.write_text(with_line((SCENES / "evrard_collapse.toml").read_text(), "[run]", 'time_steps = "individual"'))
    done = launch(2, "-m", "warpsph.parallel.run", path, "--out", tmp_path / "x", "--quiet", "--device", "cpu",
                  timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "warpsph: error: [run] time_steps 'individual' is not split; allowed: 'global', or this scene on one rank"]
    assert not (tmp_path / "x").exists()


def test_an_unknown_buffer_kind_is_one_line(tmp_path):
    """--buffers takes host or device: anything else is one line, status 2, nothing written."""
    done = launch(2, "-m", "warpsph.parallel.run", SHOCK, "--buffers", "nccl", "--out", tmp_path / "x", "--quiet",
                  "--device", "cpu", timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["warpsph: error: buffers 'nccl' is not allowed; allowed: host, device"]
    assert not (tmp_path / "x").exists()


def with_line(scene: str, section: str, line: str) -> str:
    """A scene file's text with `line` added at the top of its `section` (e.g. "[gravity]")."""
    assert f"\n{section}\n" in scene
    return scene.replace(f"\n{section}\n", f"\n{section}\n{line}\n", 1)


@pytest.mark.parametrize("scene, section, line, message", [
    ("evrard_collapse", "[run]", 'time_steps = "individual"',
     "[run] time_steps 'individual' is not split; allowed: 'global', or this scene on one rank"),
    ("isothermal_collapse", "[gravity]", 'method = "tree"',
     "[sinks] are split with gravity by the direct sum only; allowed: [gravity] method = 'direct', or this scene "
     "on one rank")])
def test_settings_not_split_are_one_line(tmp_path, scene, section, line, message):
    """Individual time steps, and sinks (the default isothermal collapse has them) with the tree, are
    refused by the split with one line (status 2)."""
    path = tmp_path / "scene.toml"
    path.write_text(with_line((SCENES / f"{scene}.toml").read_text(), section, line))
    done = launch(2, "-m", "warpsph.parallel.run", path, "--out", tmp_path / "x", "--quiet", "--device", "cpu",
                  timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"warpsph: error: {message}"]


def test_grad_h_terms_are_not_split_in_one_line(tmp_path):
    """The global rule's grad-h terms (their sums are not split) are refused with one line (status 2)."""
    text = (SCENES / "isothermal_collapse_paper.toml").read_text()
    assert "grad_h_terms = false" in text
    path = tmp_path / "scene.toml"
    path.write_text(text.replace("grad_h_terms = false", "grad_h_terms = true"))
    done = launch(2, "-m", "warpsph.parallel.run", path, "--out", tmp_path / "x", "--quiet", "--device", "cpu",
                  timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "warpsph: error: [smoothing_length] grad_h_terms are not split; allowed: false, or this scene on one rank"]


def test_one_rank_runs_import_no_mpi():
    """A one-rank run (the command's module, a Simulation's steps) imports neither mpi4py nor the
    split: the package is reached only under an MPI launch or by name."""
    code = ("import sys; from warpsph import cli; from warpsph.simulation import Simulation; "
            f"s = Simulation.from_scene({str(SHOCK)!r}, device='cpu'); s.step.evaluate_forces(); s.step.take(1.0); "
            "print('mpi4py' in sys.modules, 'warpsph.parallel' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k not in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={**env, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["False", "False"], done.stderr
