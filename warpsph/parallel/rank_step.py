"""One rank's share of the step: the Step of one rank over its owned particles and their ghosts.

The local particle set is the rank's owned particles (sorted by Morton key, ids breaking ties)
followed by its ghosts (halo.py). The local Step's passes that take a list of receivers (the h
rule 'adaptive''s solve, the adiabatic gas's passes, gravity) run over the owned particles alone,
the others over the whole set; the ghosts' own sums would be incomplete (their neighbours lie
partly outside the halo), but the ghosts' values are replaced by their owners' after each stage
(Step.refresh_ghosts; after the h solve the largest h of every rank becomes the step's h_max),
and the log's sums and the snapshots take the owned particles only. Point masses (few: a star's
partner, sinks) are on every rank, last in its local set as on one rank (after the ghosts), never
migrating: every rank's gas passes find them as one rank's do (the adaptive h's zeta terms pair
the gas with them), every rank moves them alike (ring.py), and rank 0's enter the log and
snapshots. The h rules of one h for all sum the owned rows and add the ranks' sums (the Step's
`share`, this object: sum_over_ranks, all_values), so that every rank solves for the same h.
Gravity is the direct sum
over every rank's owned particles, passed round a ring (ring.py), or the tree: each rank's own,
and the parts of the other ranks' trees that its particles need (essential_trees.py). The (A12) bound is reduced over
the ranks before dt is chosen (Leapfrog.reduce_step), so every rank's clock steps alike; the
ghosts enter the bound with their owners' v, a and h and a signal speed of 0 (the adiabatic gas's
force pass skips them), so they bound dt no tighter than their owners do.

Every `sort_interval`-th step (10 where the scene's is 0), and earlier where the halo would
become too thin (halo.py; for a solved h, were h_max to grow by H_GROWTH), the particles are
shared out again: the key ranges rebalanced by the measured cost of the forces
(decomposition.py), the particles moved to their owners (migrate.py), the ghosts selected again,
and the local Particles and Step rebuilt from the same state a restart would take (the clock,
dt^n, the h rule's constants, the grid's shape). Where the h solve's h_max outgrows the halo all
the same (a first step from a scene's guess of h, a fast expansion), the forces are evaluated
again from the h the solve started from, shared out with a halo for the solved h_max: the same
solve, now with every neighbour.
"""

import time as clock_time

import numpy as np
import warp as wp
from mpi4py import MPI

from ..kernels import kernel_spec
from ..state import Particles
from ..step import Step
from . import decomposition
from .halo import Halo, displacement
from .migrate import exchange
from .reduce import GlobalDiagnostics, global_minimum, rank_order_sum
from .essential_trees import EssentialTrees
from .ring import Ring

HALO_SKIN = 0.5  # halo width = (1 + HALO_SKIN) x the search radius
H_GROWTH = 1.2  # re-share where h_max grown by this (rules other than 'fixed') would outgrow the halo
DEFAULT_INTERVAL = 10  # steps between two re-shares where the scene does not re-sort
BALANCES = ("time", "count")


class HaloTooThin(Exception):
    """Raised from the h solve's refresh (all ranks alike) where the solved h_max outgrew the halo."""

    def __init__(self, h_max: float):
        super().__init__(f"h_max {h_max:.6g} outgrew the halo")
        self.h_max = h_max


class RankStep:
    """The Step interface the run driver reads (warpsph.simulation), over this rank's share.

    `owned` is this rank's first share (numpy arrays of Particles.numpy()'s names: any split of
    the particles over the ranks; the first re-share balances it), `grid_shape` the neighbour
    grid's shape for the whole set (every rank's grid uses it), `points` the point masses' rows
    (every rank holds them all, last in its local set as on one rank; they never migrate)."""

    def __init__(self, comm, code: dict, domain, owned: dict, integ: dict, time: float, steps: int, grid_shape,
                 grid_radius, balance: str = "time", buffers: str = "host", points: dict | None = None):
        self.comm, self.code, self.domain, self.balance, self.buffers = comm, code, domain, balance, buffers
        self.grid_shape = tuple(grid_shape)
        self.interval = code["run"]["sort_interval"] or DEFAULT_INTERVAL
        self.ordering = None  # the driver's graph blocks ask; the rank step re-sorts itself
        self.shares = 0  # re-shares so far (migrations)
        self._seconds, self._evaluations, self._shared_at = 0.0, 0, None
        self.step = None
        self._growth = 1.0 if code["smoothing_length"]["rule"] == "fixed" else H_GROWTH
        points = points if points is not None else {name: values[:0] for name, values in owned.items()}
        self._share(owned, points, integ, time, steps, grid_radius)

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
        self.step.entry_grid = (self.step.grid.radius, self.step.grid.cell_radius)
        self.evaluate_forces()

    def evaluate_forces(self) -> None:
        """The forces at the present positions, the particles first shared out again when due."""
        steps = self.integrator.steps
        if self._shared_at != steps and (steps % self.interval == 0 or self._halo_too_thin(self._growth)):
            self._share(*self.rows(), self._integ(), self.integrator.time, steps, self.step.grid.radius)
        start = clock_time.perf_counter()
        solve_from = self.step.particles.smoothing_length.numpy()[: self.owned].copy() if self._growth > 1.0 else None
        try:
            self.step.forces(self._receivers)
        except HaloTooThin as thin:  # the same solve again, from the same h, in a halo as wide as it needs
            owned, points = self.rows()
            owned["smoothing_length"] = solve_from
            self._share(owned, points, self._integ(), self.integrator.time, steps, self.step.grid.radius, thin.h_max)
            self.step.forces(self._receivers)
        self._seconds += clock_time.perf_counter() - start
        self._evaluations += 1

    def synchronise(self, arrays: dict, du_dt=None) -> None:
        self.step.synchronise(arrays, du_dt)

    def refresh(self, stage: str) -> None:
        """The hook of Step.ghosts: the ghosts' values of `stage` from their owners; after the h
        solve the step's h_max the largest h of every rank's owned particles (as on one rank)."""
        self.halo.refresh(stage)
        if stage == "h":
            h = self.step.particles.smoothing_length.numpy()[: self.owned]
            self.step.smoothing.h_max = self.comm.allreduce(float(np.max(h, initial=0.0)), op=MPI.MAX)
            if self._halo_too_thin():
                raise HaloTooThin(self.step.smoothing.h_max)

    def sum_over_ranks(self, values: list) -> list:
        """The hook of SmoothingLength: each of `values` (this rank's sums over its owned rows) summed
        over the ranks in rank order, the same on every rank (reduce.py)."""
        return [float(v) for v in rank_order_sum(self.comm, np.asarray(values, np.float64))]

    def all_values(self, values: np.ndarray) -> np.ndarray:
        """The hook of SmoothingLength: every rank's `values` (of its owned rows), in rank order."""
        return np.concatenate(self.comm.allgather(np.asarray(values)))

    def restart_state(self) -> dict:
        return self.step.restart_state()

    def gas_gravitational_energy(self, gravitational: float, point_mass_potential: float) -> float:
        """As Step's (every rank holds the point masses alike, so every rank's is the same)."""
        return self.step.gas_gravitational_energy(gravitational, point_mass_potential)

    blocks = None  # the split refuses individual time steps (run.split_blocker)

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
        return self.halo.owned

    def rates(self) -> tuple:
        """du/dt of the owned gas and of the point masses (numpy; (None, None) unless the gas
        evolves its energy)."""
        p = self.step.particles
        if not p.evolves_energy:
            return None, None
        du = p.du_dt.numpy()
        return du[: self.owned].copy(), du[p.gas_count:].copy()

    def rows(self, potential: bool = False) -> tuple:
        """(this rank's owned gas, the point masses: every rank's the same) as numpy, in local order,
        Particles.numpy()'s names (and with `potential` the gravity pass's); one read of the set."""
        p = self.step.particles
        arrays = p.numpy()
        if potential:
            arrays["potential"] = self.step.potential.numpy()
        return ({name: values[: self.owned].copy() for name, values in arrays.items()},
                {name: values[p.gas_count:].copy() for name, values in arrays.items()})

    def _integ(self) -> dict:
        """What a Step rebuilt at the present state needs beyond the particles (as a restart, but
        with the gravitational h rule's W observed last, which the coming solve takes: a restart's
        constants() keep the W that set the present h, for the forces of the state it starts from)."""
        return {"dt_previous": self.integrator.dt_previous, "grid_cell_radius": self.step.grid.cell_radius,
                **self.smoothing.constants(), "w_last": self.smoothing.w_last}

    def _cost(self, count: int) -> np.ndarray:
        """Each owned particle's cost for the balance: 1, or the measured seconds of the forces per
        particle per evaluation since the last share (1 before any is measured)."""
        if self.balance == "count" or self._evaluations == 0 or count == 0:
            return np.ones(count)
        return np.full(count, self._seconds / (self._evaluations * count))

    def _halo_too_thin(self, growth: float = 1.0) -> bool:
        """Whether a particle may have come within the search radius (h_max grown by `growth`) of a
        rank that has no ghost of it."""
        moved = displacement(self.step.particles.position.numpy()[: self.owned] - self._selected_at, self.domain)
        largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", moved, moved)))) if len(moved) else 0.0
        largest = self.comm.allreduce(largest, op=MPI.MAX)
        return 2.0 * largest + self.step.kernel.q_max * self.smoothing.h_max * growth >= self.halo.width

    def _share(self, owned: dict, points: dict, integ: dict, time: float, steps: int, grid_radius,
               reach: float = 0.0) -> None:
        """Share the particles out by key range, select the ghosts (for a search radius of q_max
        times the larger of `reach` and the largest h) and rebuild the local Step, the point masses
        (`points`, every rank's alike) last."""
        comm, code = self.comm, self.code
        device = code["run"]["device"]
        lo, box = decomposition.global_cube(comm, owned["position"])
        keys = decomposition.morton_keys(owned["position"], lo, box, device)
        bounds = decomposition.splitters(comm, keys, self._cost(len(keys)))
        owned = exchange(comm, {**owned, "key": keys}, decomposition.owners(keys, bounds))
        order = np.lexsort((owned["id"], owned["key"]))
        owned = {name: values[order] for name, values in owned.items()}
        keys = owned.pop("key")
        h_max = comm.allreduce(float(np.max(np.concatenate([owned["smoothing_length"], points["smoothing_length"]]),
                                            initial=0.0)), op=MPI.MAX)  # the point masses' too, as on one rank
        if code["smoothing_length"]["rule"] == "fixed" or not integ.get("h_start"):
            integ = {**integ, "h_start": h_max}  # every rank's search radius the whole set's, as on one rank
        sph = code["sph"]
        q_max = kernel_spec(sph["kernel"], sph["dimension"], sph["gaussian_cutoff"]).q_max
        self.halo = Halo(comm, owned["position"], keys, (1.0 + HALO_SKIN) * q_max * max(h_max, reach), self.domain,
                         self.buffers)
        ghosts = self.halo.gather(owned)
        local = {name: np.concatenate([owned[name], ghosts[name], points[name]]) for name in owned}
        self.step = Step(code, self._particles(local, len(points["mass"])), self.domain, integ, time, steps,
                         self.grid_shape, grid_radius, share=self)
        self.step.ordering = None
        self.step.ghosts, self.halo.particles = self, self.step.particles
        self._receivers = wp.array(np.arange(self.halo.owned, dtype=np.int32), dtype=wp.int32, device=device)
        if code["gravity"]["enabled"] and code["gravity"]["method"] == "tree":
            self.step.tree = None  # each rank's tree is of its owned particles, walked in essential_trees
            self.step.ring = EssentialTrees(comm, self.step.particles, self.halo.owned,
                                            code["gravity"]["opening_angle"])
        elif code["gravity"]["enabled"]:
            self.step.ring = Ring(comm, self.step.particles, self.halo.owned)
        self.step.integrator.reduce_step = global_minimum(comm)
        self.diagnostics = GlobalDiagnostics(comm, self.step.particles, self.halo.owned, self.step.eos,
                                             self.step.potential)
        self._selected_at = owned["position"].copy()
        self._seconds, self._evaluations, self._shared_at = 0.0, 0, steps
        self.shares += 1

    def _particles(self, arrays: dict, point_masses: int) -> Particles:
        """A Particles set holding `arrays` bit for bit (Particles.numpy()'s names)."""
        code = self.code
        p = Particles(arrays["position"], arrays["velocity_half_step"], arrays["mass"], arrays["smoothing_length"],
                      arrays["fixed"], arrays["id"], code["run"]["precision"], code["run"]["device"],
                      point_masses, arrays.get("internal_energy_half_step"))
        p.set_arrays({name: arrays[name] for name in p.carried})
        return p
