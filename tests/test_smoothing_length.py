"""The h rules of Sec. 4 against brute-force sums and an exact homologous expansion."""

import numpy as np
import pytest

from warpsph.config import resolve
from warpsph.simulation import Simulation

Q = 3.0


def shifted_gaussian_sums(x, h_rows):
    """sum_i [exp(-q^2) - C(q)], q = r_ij/h_j < 3, for each j (all pairs, numpy): the Gaussian
    continuous in value and slope at its cut, C = c2 t^2 + c3 t^3 its taper, t = 2 (q - 5/2)."""
    q = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)) / h_rows[:, None]
    e_c = np.exp(-Q * Q)
    t = np.clip(2.0 * (q - Q + 0.5), 0.0, None)
    taper = (3.0 + Q) * e_c * t ** 2 - (2.0 + Q) * e_c * t ** 3
    return np.where(q < Q, np.exp(-q * q) - taper, 0.0).sum(axis=1)


def blob(rule, method="newton", sigma=0.0, velocity=0.0, n=120):
    return Simulation(resolve({
        "run": {"end_time": 1.0, "device": "cpu"},
        "sph": {"dimension": 3},
        "smoothing_length": {"rule": rule, "h": 0.3, "method": method, "sigma": sigma},
        "eos": {"type": "pressureless"},
        "initial": {"builder": "random_blob", "n_particles": n, "seed": 5, "velocity_dispersion": velocity},
    }))


def test_per_particle_h_solves_4_4():
    sim = blob("per_particle", sigma=6.0)
    sim.smoothing.solve()
    h = sim.particles.smoothing_length.numpy()
    x = sim.particles.position.numpy()
    np.testing.assert_allclose(shifted_gaussian_sums(x, h), 6.0, rtol=1e-9)
    # Denser centre, smaller h (4.3).
    radius = np.linalg.norm(x, axis=1)
    assert np.median(h[radius < 0.4]) < np.median(h[radius > 0.8])


def test_global_h_newton_solves_4_1():
    sim = blob("global")
    gamma = sim.smoothing.gamma
    x = sim.particles.position.numpy()
    x *= 1.3  # expand the cloud: h must follow
    sim.particles.position.assign(x)
    h = sim.smoothing.solve()
    total = shifted_gaussian_sums(x, np.full(len(x), h)).sum()
    assert abs(total - gamma) < 1e-9 * gamma
    assert h == pytest.approx(0.3 * 1.3, rel=1e-9)  # (4.1) is scale free: h scales with the cloud


def test_global_h_update_A5_follows_a_homologous_expansion():
    """Particles drifting with v = H x0 have x = x0 (1 + H t); (4.1) then gives h = h0 (1 + H t)
    exactly, and (A5) must track it to the integrator's order."""
    sim = blob("global", method="update")
    x0 = sim.particles.position.numpy()
    H = 0.5
    sim.particles.velocity_half_step.assign(H * x0)
    steps = 50
    dt = 1.0 / steps
    for _ in range(steps):
        sim.integrator.set_step(dt)
        sim.smoothing.advance(sim.integrator.clock)
        sim.integrator.drift()
    h = sim.particles.smoothing_length.numpy()
    assert np.all(h == h[0])
    # The update uses dh/dt at the start of each drift: first order, error ~ H^2 dt t / 2 ~ 2e-3.
    assert h[0] == pytest.approx(0.3 * (1 + H), rel=5e-3)
