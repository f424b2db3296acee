"""The rotating collapse (scenes/rotating_collapse.toml, warpsph/analysis/rotating_collapse.py): a
cloud in solid-body rotation whose ring forms sinks, checked against the conservation laws."""

import numpy as np

from warpsph.analysis.rotating_collapse import measure
from warpsph.cli import main
from warpsph.run_folder import RunFolder, read_log
from warpsph.simulation import Simulation

from conftest import device, scene

SMALL = {"initial.n_particles": 300, "smoothing_length.h": 1.3e14, "sinks.accretion_radius": 2e13,
         "sinks.density_threshold": 1e-13, "run.output_interval": 2e11}


def test_the_angular_momentum_budget_adds_up_to_the_logs_total(tmp_path, capsys):
    """N = 300 to 1.5 t_ff (134 steps; sinks at a threshold 3.5x lower than the scene's, for the
    coarser gas): 10 sinks take in 15% of the mass. At every snapshot the budget read from it
    (numpy: the gas's and the sinks' sum m x x v, and the spins) adds up to the log's L_z (summed
    on the device with the spins) to 1e-12 of L_z(0) (measured 4e-16), which stays at its start to
    1e-12 (measured 4.3e-16: the leapfrog and the central pair forces keep it, the spins keep what
    the joins take in); the spins hold 5.0e-3 of it, the orbits 2.6e-2 (asked: more than 1e-3,
    so a lost spin would show). The energy, the accreted part included, to 1e-3 of |W|
    (measured 9.4e-5, the step's error). `warpsph compare` prints the same report; the figure is drawn."""
    config = scene("rotating_collapse", **SMALL)
    Simulation(config, device=device(), out=tmp_path).run()
    m = measure(tmp_path, config)
    log = read_log(tmp_path)
    lz0 = m["l_start"]
    for b, path in zip(m["budgets"], RunFolder(tmp_path).snapshot_paths()):
        row = np.flatnonzero(np.isclose(log["time"], b["time"], rtol=1e-12))[-1]
        assert abs(b["gas"] + b["orbits"] + b["spins"] - log["angular_z"][row]) < 1e-12 * lz0, path.name
    last = m["budgets"][-1]
    assert last["sinks"] >= 2 and last["sink_mass"] > 0.05 * last["mass"]
    assert last["spins"] > 1e-3 * lz0 and last["orbits"] > 1e-3 * lz0
    assert m["angular_drift"] < 1e-12, m["angular_drift"]
    assert m["energy_drift"] < 1e-3, m["energy_drift"]
    assert (tmp_path / "rotating_collapse.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main(["compare", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Rotating collapse, 300 particles") and f"{m['angular_drift']:.1e} of |L(0)|" in out
