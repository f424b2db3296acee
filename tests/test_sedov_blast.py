"""The Sedov-Taylor blast (scenes/sedov_blast_2d.toml, warpsph/scenes/sedov_blast.py) against the
similarity solution (warpsph/reference/sedov.py): the shock radius, energy and momentum, on the
CPU in 2D at 32^2 and 64^2 particles."""

from types import SimpleNamespace

import numpy as np
import pytest

from warpsph.analysis.sedov_blast import measure, shock_radii
from warpsph.config import ConfigError
from warpsph.scenes.sedov_blast import build
from warpsph.simulation import Simulation

from conftest import device, scene


@pytest.fixture(scope="module")
def blasts(tmp_path_factory):
    base = tmp_path_factory.mktemp("sedov")
    out = {}
    for n in (32, 64):
        folder = base / f"n{n}"
        Simulation(scene("sedov_blast_2d", **{"initial.n": n}), device=device(), out=folder).run(figure=False)
        out[n] = measure(folder)
    return out


def test_shock_radius_follows_the_similarity_solution(blasts):
    """R_half, the half level of the binned density's outer flank, against R = xi0 (E t^2/rho0)^(1/4)
    at t = 0.1 (R = 0.365): measured +4.34% at 32^2 and +2.50% at 64^2 particles (R/dx = 12 and 23),
    x1.74 a doubling; the exact shock lies between R_peak, the profile's peak (measured -3.6% and
    -2.6%), and R_half at both. The kernel's smoothing alone puts R_half +0.6% to +0.9% out at
    64^2 (the exact profile smoothed by the quintic spline at the shock's h, 0.010-0.0125): the
    rest is the scheme's own lead, and falls with h too (128^2 at courant 0.3: +1.55%; the courant
    number does not move it: +2.50% at 64^2 with 0.3 as with 0.2)."""
    last = {n: blasts[n]["radii"][-1] for n in blasts}
    assert abs(last[64]["time"] - 0.1) < 1e-12
    assert 0 < last[64]["error"] < 0.03, last[64]
    assert last[32]["error"] / last[64]["error"] > 1.5, (last[32]["error"], last[64]["error"])
    for n in blasts:
        assert last[n]["peak"] < last[n]["exact"] < last[n]["half"], last[n]


def test_energy_and_momentum_are_conserved(blasts):
    """E = sum m (v^2/2 + u) to within Phantom's own Sedov test tolerance, 2e-4 (measured 1.1e-4 and
    1.3e-4 at 32^2 and 64^2 with courant 0.2; it is lost in the first ~0.01 while the hot centre
    accelerates and falls as courant^1.7: 2.5e-4 at 0.3, 3.8e-5 at 0.1); the lattice and the deposit
    are symmetric under reflection through the centre and the pair forces antisymmetric, so
    momentum stays at rounding (measured 1.9e-17 and 2.5e-17 of sum m |v|); u stays positive (at least u0)."""
    for n, m in blasts.items():
        assert m["energy_drift"] < 2e-4, (n, m["energy_drift"])
        assert m["momentum"] < 1e-14, (n, m["momentum"])
        assert m["u_min"] > 0, (n, m["u_min"])


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_the_blast_holds_exactly_E(dim):
    config = scene("sedov_blast_2d")
    config["sph"]["dimension"] = dim
    config["domain"].update(periodic=["x", "y", "z"][:dim], lower=[-0.5] * dim, size=[1.0] * dim)
    config["initial"].update(n=16, energy=2.5, p0=1e-3)
    state = build(config["initial"], config)
    gamma = config["eos"]["gamma"]
    u0 = 1e-3 / (gamma - 1.0)
    assert len(state["mass"]) == 16**dim
    assert np.isclose(np.sum(state["mass"] * (state["internal_energy"] - u0)), 2.5, rtol=1e-13, atol=0)
    assert np.isclose(np.sum(state["mass"]), 1.0, rtol=1e-13)
    heated = state["internal_energy"] > u0 * (1 + 1e-12)
    r = np.linalg.norm(state["position"], axis=1)
    assert r[heated].max() < 2 * 2.4 / 16 and np.all(np.abs(np.sum(state["position"][heated], axis=0)) < 1e-12)


def test_half_level_of_a_smoothed_jump_is_the_jump():
    """The estimator on a jump rho0 -> 3 rho0 at r = 0.3, smoothed symmetrically (a tanh of width
    0.01), the density falling inwards from r = 0.27: R_half within a tenth of a shell of 0.3,
    R_peak behind it, at the top of the ramp."""
    rng = np.random.default_rng(1)
    r = rng.uniform(0.0, 0.5, 200_000)
    rho = 2.0 - np.tanh((r - 0.3) / 0.01) - 10.0 * np.maximum(0.27 - r, 0.0)
    snap = SimpleNamespace(particles={"position": np.stack([r, 0 * r, 0 * r], axis=1), "density": rho,
                                      "mass": np.ones_like(r)},
                           config={"sph": {"dimension": 1}, "initial": {"n": 200, "rho0": 1.0}})
    radii = shock_radii(snap)
    assert abs(radii["half"] - 0.3) < 0.1 * 0.5 / 200 and 0.26 < radii["peak"] < 0.29, radii


def test_the_box_must_be_the_unit_box():
    config = scene("sedov_blast_2d")
    config["domain"]["size"] = [2.0, 2.0]
    with pytest.raises(ConfigError, match=r"lower = \[-0.5, -0.5\], size = \[1.0, 1.0\]") as error:
        build(config["initial"], config)
    assert "\n" not in str(error.value)


def test_individual_steps_wake_the_gas_the_blast_reaches(tmp_path):
    """Individual time steps with a block as long as the output interval (0.02): the cold gas takes
    steps of up to 0.02 while the blast's take ~1e-4, so the shock reaches particles in the middle
    of long steps. Durier & Dalla Vecchia's wake-up (block_steps.py) cuts their steps short; the
    shock radius then follows the global step's at every output: measured at 48^2 within 1e-4 of
    the radius (errors +7.48%, +4.85%, +5.09%, +3.69%, +3.57% against the global step's +7.48%,
    +4.84%, +5.08%, +3.70%, +3.57%); without the wake-up the shock runs ahead (+8.2% at t = 0.1)
    and 12% of the energy is lost. The energy with individual steps: measured 1.35e-3 (global
    1.3e-4; the pair sums conserve it exactly only where both particles are kicked together)."""
    runs = {}
    for mode in ("global", "individual"):
        folder = tmp_path / mode
        config = scene("sedov_blast_2d", **{"initial.n": 48, "run.time_steps": mode, "run.block_step": 0.02})
        Simulation(config, device=device(), out=folder).run(figure=False)
        runs[mode] = measure(folder)
    glob, ind = runs["global"]["radii"], runs["individual"]["radii"]
    assert len(glob) == len(ind) == 5
    for g, i in zip(glob, ind):
        assert abs(g["time"] - i["time"]) < 1e-12
        assert abs(i["error"] - g["error"]) < 2e-3, (g, i)
    assert runs["individual"]["energy_drift"] < 3e-3, runs["individual"]["energy_drift"]
