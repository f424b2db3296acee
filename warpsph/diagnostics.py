"""Conserved quantities, summed on the device each step.

At step n the velocity at the positions' time is v^n = v^(n-1/2) + (dt^n/2) F^n (exact for the
leapfrog without damping). The sums are

    kinetic          sum m v^2/2
    internal         sum m U(rho)                 (U' = P/rho^2, see eos.py); the adiabatic gas's sum m u^n
    gravitational    1/2 sum_k!=j E_kj, the pair energies of physics/gravity.py (0 without gravity)
    point_mass_potential  sum over point masses of m_k phi_k (= W_gp + 2 W_pp), so that the gas's
                     own energy is W_gg = W - (that) + W_pp
    energy           kinetic + internal + gravitational  (conserved by (2.23) with constant h); the
                     run's log adds the energy sinks have taken in (warpsph/sinks.py, `accreted`)
    momentum_x/y/z   sum m v
    angular_x/y/z    sum m r x v; the run's log adds the sinks' spins (warpsph/sinks.py)
    shock_invariant  sum (v^2/2 + c^2 ln rho)     Sec. 5a's invariant, per unit particle mass.

The paper prints the last as (1/2) sum (xdot^2 + c^2 ln rho); the factor 1/2 on the logarithm is a
misprint: with U = c^2 ln rho the conserved energy of its equations of motion is the sum above
(equal masses), which is what is logged.
"""

from typing import Any

import warp as wp

from .eos import eos_internal_energy
from .integrate import Clock
from .launch import launch
from .reduction import ColumnSums

sums_vector = wp.types.vector(length=12, dtype=wp.float64)

COLUMNS = ("kinetic", "internal", "gravitational", "energy", "momentum_x", "momentum_y", "momentum_z",
           "angular_x", "angular_y", "angular_z", "shock_invariant", "point_mass_potential")
DESCRIPTIONS = {
    "kinetic": "kinetic energy, sum m v^2/2", "internal": "internal energy, sum m U(rho)",
    "gravitational": "gravitational energy, 1/2 sum over pairs of the pair energies (0 without gravity)",
    "energy": "kinetic + internal + gravitational (+ accreted, in the log)",
    **{f"momentum_{a}": f"momentum, sum m v_{a}" for a in "xyz"},
    **{f"angular_{a}": f"angular momentum, sum m (r x v)_{a} (+ the sinks' spins, in the log)" for a in "xyz"},
    "shock_invariant": "Sec. 5a's invariant per unit particle mass, sum (v^2/2 + c^2 ln rho)",
    "point_mass_potential": "sum over point masses of m phi (the gas's own W is W less this plus W_pp)",
}
QUANTITIES = {"kinetic": "energy", "internal": "energy", "gravitational": "energy", "energy": "energy",
              **{f"momentum_{a}": "momentum" for a in "xyz"}, **{f"angular_{a}": "angular_momentum" for a in "xyz"},
              "shock_invariant": "specific_energy", "point_mass_potential": "energy"}

# The run log's columns (RUN/diagnostics.csv): (name, quantity of warpsph.units, or "" for a count; what it is).
LOG = (("step", "", "steps taken"), ("time", "time", "simulated time"), ("dt", "time", "the last step's length"),
       ("h_max", "length", "the largest smoothing length"),
       *((name, QUANTITIES[name], DESCRIPTIONS[name]) for name in COLUMNS),
       ("accreted", "energy", "energy the sinks have taken in (warpsph/sinks.py), part of the log's energy"),
       ("sink_mass", "mass", "mass the point masses hold (the sinks', warpsph/sinks.py)"))
LOG_COLUMNS = [name for name, _quantity, _text in LOG]


@wp.kernel
def diagnostics_kernel(x: wp.array(dtype=Any), v: wp.array(dtype=Any), acc: wp.array(dtype=Any),
                       m: wp.array(dtype=Any), rho: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32),
                       phi: wp.array(dtype=Any), u_half: wp.array(dtype=Any), du: wp.array(dtype=Any),
                       clock: wp.array(dtype=Clock), eos_kind: int, eos_a: Any,
                       eos_b: Any, n: int, n_gas: int, out: wp.array2d(dtype=wp.float64)):
    """Thread t sums particles t, t + T, t + 2T, ... into out[:, t] (warpsph.reduction); v^n
    from the half-step velocity and dt^n of the integrator's clock."""
    t = wp.tid()
    stride = out.shape[1]
    half_dt = type(eos_a)(wp.float64(0.5) * clock[0].dt_previous)
    sums = sums_vector()
    for i in range(t, n, stride):
        vi = v[i]
        if fixed[i] == 0:
            vi = vi + half_dt * acc[i]
        else:
            vi = vi - vi
        mi = wp.float64(m[i])
        u = wp.float64(0.0)
        if i < n_gas:
            ui = rho.dtype(0.0)
            if u_half.shape[0] > 0:  # the adiabatic gas's u^n = u^(n-1/2) + (dt^n/2) du^n, as v^n
                ui = u_half[i] + half_dt * du[i]
            u = wp.float64(eos_internal_energy(eos_kind, eos_a, eos_b, rho[i], ui))
        grav = wp.float64(0.0)
        if phi.shape[0] > 0:
            grav = wp.float64(0.5) * mi * wp.float64(phi[i])
        v2 = wp.float64(wp.dot(vi, vi))
        ang = wp.cross(x[i], vi)
        kinetic = wp.float64(0.5) * mi * v2
        sums[0] += kinetic
        sums[1] += mi * u
        sums[2] += grav
        sums[3] += kinetic + mi * u + grav
        sums[4] += mi * wp.float64(vi[0])
        sums[5] += mi * wp.float64(vi[1])
        sums[6] += mi * wp.float64(vi[2])
        sums[7] += mi * wp.float64(ang[0])
        sums[8] += mi * wp.float64(ang[1])
        sums[9] += mi * wp.float64(ang[2])
        sums[10] += wp.float64(0.5) * v2 + u
        if i >= n_gas:
            sums[11] += wp.float64(2.0) * grav
    for c in range(12):
        out[c, t] = sums[c]


class Diagnostics:
    """Sums of COLUMNS for one Particles set and equation of state; `potential` is the gravity
    pass's per-particle potential (pairs j != k), or None without gravity.

    The sums are warpsph.reduction's: deterministic, one read back per step."""

    def __init__(self, particles, eos, potential=None):
        self.particles = particles
        self.eos = eos
        self.potential = potential if potential is not None else wp.empty(0, dtype=particles.scalar,
                                                                          device=particles.device)
        self._sums = ColumnSums(len(COLUMNS), particles.count, particles.device)

    def sum_on_device(self, clock) -> None:
        """The sums at the present state, folded on the device into `folded` (no read back);
        `clock` is the integrator's (for dt^n)."""
        p = self.particles
        s = p.scalar
        launch(diagnostics_kernel, dim=self._sums.threads, device=p.device,
               inputs=[p.position, p.velocity_half_step, p.acceleration, p.mass, p.density, p.fixed,
                       self.potential, p.internal_energy_half_step, p.du_dt, clock, self.eos.kind, s(self.eos.a), s(self.eos.b),
                       p.count, p.gas_count, self._sums.parts])
        self._sums.fold()

    @property
    def folded(self):
        """The folded sums of the last sum_on_device (COLUMNS x FOLDED, on the device)."""
        return self._sums.folded

    @staticmethod
    def row(folded) -> dict:
        """COLUMNS -> value, from folded sums read back to the host (numpy)."""
        totals = folded.sum(axis=1)
        return {name: float(totals[k]) for k, name in enumerate(COLUMNS)}

    def measure(self, clock) -> dict:
        self.sum_on_device(clock)
        return self.row(self.folded.numpy())
