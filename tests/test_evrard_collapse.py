"""Evrard's adiabatic collapse: gravity, shocks and the energy equation together keep E = K + U + W."""

from warpsph.analysis.evrard_collapse import measure
from warpsph.simulation import Simulation

from conftest import device, scene


def test_evrard_collapse_keeps_its_energy(tmp_path):
    """N = 250 to t = 3 (collapse, bounce, settling): |E - E0|/|E0| at most 1e-3 (Phantom's figure
    at N ~ 1e4 is 5e-3; the sums conserve E exactly and leave only the time integration's error,
    measured 2.0e-4 here, 1.0e-4 at N = 500), momentum to rounding; the kinetic energy peaks
    (measured at t = 0.78) before the outer shell's free-fall time (pi/2) sqrt(R^3/(2 G M)) = 1.11,
    when the inner shells have bounced."""
    config = scene("evrard_collapse", **{"initial.n_particles": 250, "run.output_interval": 1.0})
    sim = Simulation(config, device=device(), out=tmp_path / "run")
    sim.run(figure=False)
    m = measure(tmp_path / "run")
    assert m["end_time"] == 3.0
    assert m["energy_error_max"] < 1e-3, m
    assert 0.5 < m["t_kinetic_peak"] < 1.11, m
    state = sim.state()
    momentum = (state["mass"][:, None] * state["velocity"]).sum(axis=0)
    assert abs(momentum).max() < 1e-13 * (state["mass"].sum() * abs(state["velocity"]).max())


def test_individual_time_steps_keep_the_energy(tmp_path):
    """The same collapse (N = 250 to t = 3) with individual time steps (block_steps.py), gravity summed
    for the active particles only: |E - E0|/|E0| within the global test's 1e-3 (measured 2.6e-4,
    the global step 2.0e-4), the particles on more than one level of the block (measured levels
    3 and 4 at t = 3; 90 335 particle steps against the global step's 97 750 at this coarse N)."""
    config = scene("evrard_collapse", **{"initial.n_particles": 250, "run.output_interval": 1.0,
                                         "run.time_steps": "individual", "run.block_step": 1.0 / 16})
    sim = Simulation(config, device=device(), out=tmp_path / "run")
    sim.run(figure=False)
    m = measure(tmp_path / "run")
    assert m["end_time"] == 3.0
    assert m["energy_error_max"] < 1e-3, m
    levels = sim.step.blocks.level.numpy()
    assert levels.max() > levels.min(), levels
