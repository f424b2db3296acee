"""Particles: one struct-of-arrays of Warp arrays on one device, in one precision.

Positions and velocities live in vec3 whatever the dimension; unused components stay zero.
The velocity kept is the leapfrog's half-step velocity v^(n-1/2) (A9); `synchronised_velocity`
gives v at the positions' time.
"""

from typing import Any

import numpy as np
import warp as wp

from .launch import launch
from .runtime import scalar_type

_NUMPY = {"float64": np.float64, "float32": np.float32}

# Arrays a snapshot carries, with their per-particle shape: "vec" is (N, 3), "scalar" is (N,).
CARRIED_ARRAYS = {
    "position": "vec", "velocity_half_step": "vec", "acceleration": "vec",
    "mass": "scalar", "smoothing_length": "scalar", "density": "scalar",
    "pressure": "scalar", "sound_speed": "scalar",
}
# ... and, for the adiabatic gas (eos.py), what its step carries from one step to the next: u^(n-1/2),
# the u and v predicted for the positions x^n (physics/hydro.py) and the viscosity's alpha.
ENERGY_ARRAYS = {"internal_energy_half_step": "scalar", "internal_energy_predicted": "scalar",
                 "velocity_predicted": "vec", "alpha": "scalar"}


class Particles:
    """All per-particle arrays of one run.

    position, velocity_half_step, acceleration: vec3 arrays; smoothed_velocity: the vec3 v_s of
    (A11), None until Lax damping first needs it (physics/smoothing.py; it is recomputed each step);
    mass, smoothing_length, density, pressure, sound_speed: scalar arrays;
    fixed (int32, 1 for particles that never move: the shock's boundary particles), id (int32).
    The last `point_masses` particles are point masses: no pressure, no density, no part in the
    SPH sums; they feel and exert gravity through their own softening h (Sec. 5d). SPH passes run
    over the first `gas_count`.
    """

    def __init__(self, position, velocity, mass, smoothing_length, fixed=None, ids=None,
                 precision="float64", device="cpu", point_masses=0, internal_energy=None):
        n = len(mass)
        self.count = n
        self.gas_count = n - int(point_masses)
        self.precision = precision
        self.device = device
        self.scalar, self.vector = scalar_type(precision)
        dtype = _NUMPY[precision]

        def vec(a):
            a = np.zeros((n, 3), dtype) if a is None else np.asarray(a, dtype).reshape(n, 3)
            return wp.array(a, dtype=self.vector, device=device)

        def sca(a):
            a = np.zeros(n, dtype) if a is None else np.broadcast_to(np.asarray(a, dtype), (n,)).copy()
            return wp.array(a, dtype=self.scalar, device=device)

        self.position = vec(position)
        self.velocity_half_step = vec(velocity)
        self.acceleration = vec(None)
        self.smoothed_velocity = None
        self.mass = sca(mass)
        self.smoothing_length = sca(smoothing_length)
        self.density = sca(None)
        self.pressure = sca(None)
        self.sound_speed = sca(None)
        fixed = np.zeros(n, np.int32) if fixed is None else np.asarray(fixed, np.int32)
        ids = np.arange(n, dtype=np.int32) if ids is None else np.asarray(ids, np.int32)
        self.fixed = wp.array(fixed, dtype=wp.int32, device=device)
        # The grad-h factor Omega and gravity's h-term zeta of the h rule 'adaptive' (made by it;
        # empty otherwise): recomputed at every solve, so neither is carried by reorder or snapshots.
        self.omega = wp.empty(0, dtype=self.scalar, device=device)
        self.zeta = wp.empty(0, dtype=self.scalar, device=device)
        self.id = wp.array(ids, dtype=wp.int32, device=device)
        # The adiabatic gas's arrays (ENERGY_ARRAYS, and du/dt, div v, |curl v| and the largest
        # signal speed of each step's passes); empty unless `internal_energy` (u^0 per particle) is given.
        self.evolves_energy = internal_energy is not None
        empty = (lambda: sca(None)) if self.evolves_energy else (lambda: wp.empty(0, dtype=self.scalar, device=device))
        self.internal_energy_half_step = sca(internal_energy) if self.evolves_energy else empty()
        self.internal_energy_predicted = sca(internal_energy) if self.evolves_energy else empty()
        self.velocity_predicted = vec(velocity) if self.evolves_energy else wp.empty(0, dtype=self.vector,
                                                                                    device=device)
        self.alpha, self.du_dt, self.div_v, self.curl_v, self.signal_speed = (empty() for _ in range(5))

    @property
    def carried(self) -> tuple:
        """The names of the arrays a snapshot carries and a re-sort permutes."""
        return (*CARRIED_ARRAYS, *(ENERGY_ARRAYS if self.evolves_energy else ()))

    def numpy(self) -> dict:
        """Every array as numpy, keyed by the snapshot's names (plus 'fixed' and 'id')."""
        out = {name: getattr(self, name).numpy() for name in self.carried}
        out["fixed"] = self.fixed.numpy()
        out["id"] = self.id.numpy()
        return out

    def set_arrays(self, arrays: dict) -> None:
        """Overwrite arrays from numpy (same count), bit for bit: used by restart."""
        for name, values in arrays.items():
            target = getattr(self, name)
            target.assign(wp.array(np.ascontiguousarray(values), dtype=target.dtype, device=self.device))


@wp.kernel
def _gather_kernel(source: wp.array(dtype=Any), order: wp.array(dtype=wp.int32), target: wp.array(dtype=Any)):
    i = wp.tid()
    target[i] = source[order[i]]


def reorder(particles: Particles, order: wp.array) -> None:
    """Permute every per-particle array so that new index i holds old particle order[i]
    (ids travel with the particles; `order` must keep point masses last). The smoothed velocity
    is not carried: each step makes it afresh before it is used."""
    for name in (*particles.carried, "fixed", "id"):
        permute(getattr(particles, name), order)


def permute(array: wp.array, order: wp.array) -> None:
    """array[i] <- array[order[i]] for every i of `array` (order as long)."""
    permuted = wp.empty_like(array)
    gather_rows(array, order, permuted)
    array.assign(permuted)


def gather_rows(source: wp.array, rows: wp.array, target: wp.array) -> None:
    """target[i] <- source[rows[i]] for every i of `rows` (int32, on source's device)."""
    launch(_gather_kernel, dim=len(rows), device=source.device, inputs=[source, rows, target])
