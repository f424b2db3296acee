"""One rank's share of the step: the Step of one rank over its owned particles and their ghosts.

The local particle set is the rank's owned particles (sorted by Morton key, ids breaking ties)
followed by its ghosts (halo.py). The local Step runs every pass over the whole set; the ghosts'
own sums are incomplete (their neighbours lie partly outside the halo), but the ghosts' values
are replaced by their owners' after each stage (Step.refresh_ghosts), and the log's sums and the
snapshots take the owned particles only. The (A12) bound is reduced over the ranks before dt is
chosen (Leapfrog.reduce_step), so every rank's clock steps alike.

Every `sort_interval`-th step (10 where the scene's is 0), and earlier where the halo would
become too thin (halo.py), the particles are shared out again: the key ranges rebalanced by the
measured cost of the forces (decomposition.py), the particles moved to their owners (migrate.py),
the ghosts selected again, and the local Particles and Step rebuilt from the same state a restart
would take (the clock, dt^n, the h rule's constants, the grid's shape).
"""

import time as clock_time

import numpy as np
from mpi4py import MPI

from ..kernels import kernel_spec
from ..state import Particles
from ..step import Step
from . import decomposition
from .halo import Halo
from .migrate import exchange
from .reduce import GlobalDiagnostics, global_minimum

HALO_SKIN = 0.5  # halo width = (1 + HALO_SKIN) x the search radius
DEFAULT_INTERVAL = 10  # steps between two re-shares where the scene does not re-sort
BALANCES = ("time", "count")


class RankStep:
    """The Step interface the run driver reads (warpsph.simulation), over this rank's share.

    `owned` is this rank's first share (numpy arrays of Particles.numpy()'s names: any split of
    the particles over the ranks; the first re-share balances it), `grid_shape` the neighbour
    grid's shape for the whole set (every rank's grid uses it)."""

    def __init__(self, comm, code: dict, domain, owned: dict, integ: dict, time: float, steps: int, grid_shape,
                 grid_radius, balance: str = "time"):
        self.comm, self.code, self.domain, self.balance = comm, code, domain, balance
        self.grid_shape = tuple(grid_shape)
        self.interval = code["run"]["sort_interval"] or DEFAULT_INTERVAL
        self.ordering = None  # the driver's graph blocks ask; the rank step re-sorts itself
        self.shares = 0  # re-shares so far (migrations)
        self._seconds, self._evaluations, self._shared_at = 0.0, 0, None
        self.step = None
        self._share(owned, integ, time, steps, grid_radius)

    # ---- the Step interface -------------------------------------------------------------------
    @property
    def integrator(self):
        return self.step.integrator

    @property
    def smoothing(self):
        return self.step.smoothing

    @property
    def particles(self):
        return self.step.particles

    def take(self, t_target: float) -> None:
        """One whole step toward t_target, as Step.take, the particles shared out again when due."""
        self.step.advance(t_target)
        self.step.entry_radius = self.step.grid.radius
        self.evaluate_forces()

    def evaluate_forces(self) -> None:
        """The forces at the present positions, the particles first shared out again when due."""
        steps = self.integrator.steps
        if self._shared_at != steps and (steps % self.interval == 0 or self._halo_too_thin()):
            self._share(self.owned_arrays(), self._integ(), self.integrator.time, steps, self.step.grid.radius)
        start = clock_time.perf_counter()
        self.step.forces()
        self._seconds += clock_time.perf_counter() - start
        self._evaluations += 1

    def synchronise(self, arrays: dict) -> None:
        self.step.synchronise(arrays)

    def restart_state(self) -> dict:
        return self.step.restart_state()

    def gas_gravitational_energy(self, gravitational: float, point_mass_potential: float) -> float:
        return gravitational  # no point masses in a split run (run.py refuses them)

    blocks = None  # individual time steps need the adiabatic gas, which the split refuses (run.split_blocker)

    @property
    def logged_dt(self) -> float:
        return self.step.logged_dt

    def steps_too_short(self) -> int:
        return 0

    def h_solve_failures(self) -> int:
        return self.comm.allreduce(self.step.h_solve_failures())

    # ---- the share ----------------------------------------------------------------------------
    @property
    def owned(self) -> int:
        return self.step.ghosts.owned

    def owned_arrays(self) -> dict:
        """This rank's owned particles as numpy (Particles.numpy()'s names), in local order."""
        return {name: values[: self.owned].copy() for name, values in self.step.particles.numpy().items()}

    def _integ(self) -> dict:
        """What a Step rebuilt at the present state needs beyond the particles (as a restart)."""
        return {"dt_previous": self.integrator.dt_previous, **self.smoothing.constants()}

    def _cost(self, count: int) -> np.ndarray:
        """Each owned particle's cost for the balance: 1, or the measured seconds of the forces per
        particle per evaluation since the last share (1 before any is measured)."""
        if self.balance == "count" or self._evaluations == 0 or count == 0:
            return np.ones(count)
        return np.full(count, self._seconds / (self._evaluations * count))

    def _halo_too_thin(self) -> bool:
        """Whether a particle may have come within the search radius of a rank that has no ghost of it."""
        moved = self.step.particles.position.numpy()[: self.owned] - self._selected_at
        largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", moved, moved)))) if len(moved) else 0.0
        largest = self.comm.allreduce(largest, op=MPI.MAX)
        return 2.0 * largest + self.step.kernel.q_max * self.smoothing.h_max >= self.halo.width

    def _share(self, owned: dict, integ: dict, time: float, steps: int, grid_radius) -> None:
        """Share the particles out by key range, select the ghosts and rebuild the local Step."""
        comm, code = self.comm, self.code
        device = code["run"]["device"]
        lo, box = decomposition.global_cube(comm, owned["position"])
        keys = decomposition.morton_keys(owned["position"], lo, box, device)
        bounds = decomposition.splitters(comm, keys, self._cost(len(keys)))
        owned = exchange(comm, {**owned, "key": keys}, decomposition.owners(keys, bounds))
        order = np.lexsort((owned["id"], owned["key"]))
        owned = {name: values[order] for name, values in owned.items()}
        keys = owned.pop("key")
        h_max = comm.allreduce(float(np.max(owned["smoothing_length"], initial=0.0)), op=MPI.MAX)
        if code["smoothing_length"]["rule"] == "fixed":
            integ = {**integ, "h_start": h_max}  # every rank's search radius the whole set's, as on one rank
        sph = code["sph"]
        q_max = kernel_spec(sph["kernel"], sph["dimension"], sph["gaussian_cutoff"]).q_max
        self.halo = Halo(comm, owned["position"], keys, (1.0 + HALO_SKIN) * q_max * h_max)
        ghosts = self.halo.gather(owned)
        local = {name: np.concatenate([owned[name], ghosts[name]]) for name in owned}
        self.step = Step(code, self._particles(local), self.domain, integ, time, steps, self.grid_shape, grid_radius)
        self.step.ordering = None
        self.step.ghosts, self.halo.particles = self.halo, self.step.particles
        self.step.integrator.reduce_step = global_minimum(comm)
        self.diagnostics = GlobalDiagnostics(comm, self.step.particles, self.halo.owned, self.step.eos,
                                             self.step.potential)
        self._selected_at = owned["position"].copy()
        self._seconds, self._evaluations, self._shared_at = 0.0, 0, steps
        self.shares += 1

    def _particles(self, arrays: dict) -> Particles:
        """A Particles set holding `arrays` bit for bit (Particles.numpy()'s names)."""
        code = self.code
        p = Particles(arrays["position"], arrays["velocity_half_step"], arrays["mass"], arrays["smoothing_length"],
                      arrays["fixed"], arrays["id"], code["run"]["precision"], code["run"]["device"], 0,
                      arrays.get("internal_energy_half_step"))
        p.set_arrays({name: arrays[name] for name in p.carried})
        return p
