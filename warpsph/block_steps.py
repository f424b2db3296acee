"""Individual time steps: hierarchical block steps in powers of two (beyond the paper).

The paper's leapfrog (integrate.py) steps every particle with the one dt of (A12), the smallest
that any particle needs. Here each particle takes its own step, a power-of-two fraction of a
block of length B (the `[run] block_step`, cut to land on the output times), as Phantom and SWIFT
do (Price et al. 2018, Sec. 2.3.5; Springel 2005, Sec. 5):

    dt_i = B / 2^k_i,  k_i the smallest k >= 0 with B / 2^k <= lambda s_i,

s_i being (A12)'s limit for particle i alone (integrate.step_limit; the signal speed of the pair
sums for the adiabatic gas). Time within a block is counted in ticks, B = 2^30 ticks, so every
step begins and ends on whole ticks and a particle's step begins at a multiple of its length.
A step of particle i at tick T is a kick-drift-kick leapfrog with the kicks of consecutive steps
merged, as in (A9):

    v_i <- v_i + (dt_i^old + dt_i^new)/2 a_i(T)          (and u_i with du_i/dt; alpha_i over dt_i^new)

then every particle drifts to the next tick at which some step ends, x_j <- x_j + dt v_j, and
the forces are computed for the particles whose steps end there (the active ones) only: their h
and density, div v and curl v, force and du/dt, and self-gravity, each pass looping over the
active list and summing over all neighbours. The neighbours' velocities and u are those predicted
for that tick from their own step's midpoint, v_j + (t - t_mid,j) a_j (integrate.py's predictor,
which the global step takes at its midpoint too); their h, density and pressure are those of their
last force evaluation. At the block's end every step ends, the forces of all particles are
computed, and a closing half kick synchronises v and u, so that snapshots, the log and restarts
see the state of a global step (dt^n = 0).

A particle's new step may shrink at any of its step ends, and grow only to a length that the
present tick is a multiple of. Saitoh & Makino (2009)'s limiter keeps neighbours within a factor
2: a particle starting a step takes k_i >= max_j k_j - 1 over its neighbours j, so that a quiet
particle next to a shock is not left behind for a long step, and Durier & Dalla Vecchia (2012)'s
wake-up cuts short the step of a particle in mid-step whose active neighbour's new step is more
than twice shorter (wake_up_kernel; docs/physics.md, "Individual time steps").

Momentum and energy are conserved by the pair sums only when both particles of a pair are kicked
together; with individual steps they are kept to the steps' accuracy (docs/physics.md,
"Individual time steps", measures both against the global step).
"""

import math
from typing import Any

import numpy as np
import warp as wp

from .gather import fill, neighbour_sum, precision_struct
from .integrate import step_limit, switched_alpha
from .launch import every_index, launch
from .neighbors import CellGrid
from .reach import own_radius, query_radius, search_radius
from .state import permute

LEVELS = 30
TICKS = 1 << LEVELS  # one block


@wp.func
def ticks_of(level: int):
    """The length in ticks of a step at `level` (B / 2^level)."""
    return wp.int32(TICKS) >> level


@wp.kernel
def wanted_level_kernel(active: wp.array(dtype=wp.int32), v: wp.array(dtype=Any), acc: wp.array(dtype=Any),
                        h: wp.array(dtype=Any), signal: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32),
                        courant: wp.float64, block: wp.float64, wanted: wp.array(dtype=wp.int32),
                        too_short: wp.array(dtype=wp.int32)):
    """Each active particle's level for its own (A12) step, lambda s_i (fixed particles: 0); a
    particle that needs more than LEVELS halvings of the block is counted in too_short."""
    i = active[wp.tid()]
    level = int(0)
    if fixed[i] == 0:
        dt_wanted = courant * step_limit(v[i], acc[i], h[i], signal[i])
        dt = block
        while dt > dt_wanted and level <= LEVELS:
            dt = dt * wp.float64(0.5)
            level += 1
        if level > LEVELS:
            wp.atomic_add(too_short, 0, 1)
            level = LEVELS
    wanted[i] = level


LevelPairs = precision_struct("LevelPairs", lambda s: {"level": wp.array(dtype=wp.int32), "h": wp.array(dtype=s),
                                                       "q_max": wp.float64, "wake": wp.array(dtype=wp.int32)})


@wp.func
def level_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """The largest level among the neighbours that i's pair sums reach (r < q_max max(h_i, h_j))."""
    reach = search_radius(data.q_max, wp.max(data.h[i], data.h[j]))
    if r2 < reach * reach:
        return wp.max(acc, data.level[j])
    return acc


level_max = neighbour_sum(level_pair)


@wp.func
def wake_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Neighbour j (r < q_max max(h_i, h_j)) of active particle i is to take level_i - 1 at least."""
    reach = search_radius(data.q_max, wp.max(data.h[i], data.h[j]))
    if r2 < reach * reach:
        wp.atomic_max(data.wake, j, data.level[i] - 1)
    return acc


wake_neighbours = neighbour_sum(wake_pair)


@wp.kernel
def limited_level_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, active: wp.array(dtype=wp.int32),
                         radius: Any, reach: wp.array(dtype=Any), tick: int, limited: wp.array(dtype=wp.int32)):
    """The level an active particle's new step takes (into `limited`): its wanted level (`data.level`
    holds it for the active particles, the present one for the others), raised to one below its
    neighbours' largest (the limiter), and raised until the step's length divides the present tick."""
    i = active[wp.tid()]
    neighbours = level_max(cells, x, x[i], query_radius(reach, i, data.q_max, radius),
                           own_radius(reach, i, data.q_max, data.h[i], radius), data, 0, i, int(0))
    new = wp.max(data.level[i], neighbours - 1)
    while tick % ticks_of(new) != 0:
        new += 1
    limited[i] = new


@wp.kernel
def wake_level_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, active: wp.array(dtype=wp.int32),
                      radius: Any, reach: wp.array(dtype=Any)):
    """Each active particle i raises the least level of the neighbours its pair sums reach to
    level_i - 1 (data.wake: an atomic maximum, so the result does not depend on the order)."""
    i = active[wp.tid()]
    wake_neighbours(cells, x, x[i], query_radius(reach, i, data.q_max, radius),
                    own_radius(reach, i, data.q_max, data.h[i], radius), data, 0, i, int(0))


@wp.kernel
def wake_up_kernel(wake: wp.array(dtype=wp.int32), level: wp.array(dtype=wp.int32),
                   begin: wp.array(dtype=wp.int32), last_ticks: wp.array(dtype=wp.int32), tick: int,
                   tick_dt: wp.float64, v: wp.array(dtype=Any), acc: wp.array(dtype=Any), u: wp.array(dtype=Any),
                   du: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32)):
    """Durier & Dalla Vecchia (2012)'s wake-up: a particle in the middle of a step more than twice
    as long as an active neighbour's new one has its step cut to end at the first tick past the
    present one that its neighbour's level allows (a multiple of B / 2^wake), and the part of its
    opening kick that belonged to the cut-off time taken back, (dt - dt')/2 of a and du/dt, so that
    its velocity and u are again those of its (shorter) step's midpoint."""
    j = wp.tid()
    if begin[j] != tick and wake[j] > level[j]:
        length = ticks_of(wake[j])
        end = (tick / length + 1) * length
        if end < begin[j] + last_ticks[j]:
            cut = end - begin[j]
            if fixed[j] == 0:
                dt_back = type(u[j])(wp.float64(0.5) * wp.float64(last_ticks[j] - cut) * tick_dt)
                v[j] = v[j] - dt_back * acc[j]
                u[j] = u[j] - dt_back * du[j]
            last_ticks[j] = cut
            level[j] = wake[j]


@wp.kernel
def block_kick_kernel(active: wp.array(dtype=wp.int32), v: wp.array(dtype=Any), acc: wp.array(dtype=Any),
                      u: wp.array(dtype=Any), du: wp.array(dtype=Any), alpha: wp.array(dtype=Any),
                      div_v: wp.array(dtype=Any), h: wp.array(dtype=Any), cs: wp.array(dtype=Any),
                      fixed: wp.array(dtype=wp.int32), level: wp.array(dtype=wp.int32),
                      last_ticks: wp.array(dtype=wp.int32), begin: wp.array(dtype=wp.int32), tick: int,
                      tick_dt: wp.float64, closing: int, switched: int, alpha_min: Any, alpha_max: Any, decay: Any):
    """The merged kick of each active particle, (dt^old + dt^new)/2 (dt^new = 0 at the block's
    closing kick), its alpha over dt^new (the switch of integrate.kick_energy_kernel), and its
    new step's start."""
    i = active[wp.tid()]
    new_ticks = int(0)
    if closing == 0:
        new_ticks = ticks_of(level[i])
    if fixed[i] == 0:
        dt_kick = type(alpha_min)(wp.float64(0.5) * (wp.float64(last_ticks[i]) + wp.float64(new_ticks)) * tick_dt)
        v[i] = v[i] + dt_kick * acc[i]
        u[i] = u[i] + dt_kick * du[i]
        if switched != 0 and new_ticks > 0:
            dt = type(alpha_min)(wp.float64(new_ticks) * tick_dt)
            rate = decay * cs[i] / h[i]
            source = wp.max(-div_v[i], type(dt)(0.0))
            alpha[i] = switched_alpha(alpha[i], dt, rate, source, alpha_min, alpha_max)
    last_ticks[i] = new_ticks
    begin[i] = tick


@wp.kernel
def next_tick_kernel(begin: wp.array(dtype=wp.int32), last_ticks: wp.array(dtype=wp.int32),
                     next_tick: wp.array(dtype=wp.int32)):
    i = wp.tid()
    wp.atomic_min(next_tick, 0, begin[i] + last_ticks[i])


@wp.kernel
def block_drift_kernel(x: wp.array(dtype=Any), v: wp.array(dtype=Any), acc: wp.array(dtype=Any),
                       u: wp.array(dtype=Any), du: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32),
                       begin: wp.array(dtype=wp.int32), last_ticks: wp.array(dtype=wp.int32), tick: int, next_tick: int,
                       tick_dt: wp.float64, v_predicted: wp.array(dtype=Any), u_predicted: wp.array(dtype=Any),
                       rho: wp.array(dtype=Any), h: wp.array(dtype=Any), div_v: wp.array(dtype=Any), dim: int):
    """v and u predicted for the next tick from each particle's step midpoint (the global step's
    predictor, integrate.predict_kernel, at any point of the step), the drift to it, and rho and h
    carried along by the continuity equation, rho <- rho exp(-div v dt), h <- h exp(div v dt/d)
    (for the inactive particles' neighbours; the active ones solve theirs afresh)."""
    i = wp.tid()
    if fixed[i] == 0:
        ahead = type(u[i])((wp.float64(next_tick - begin[i]) - wp.float64(0.5) * wp.float64(last_ticks[i])) * tick_dt)
        v_predicted[i] = v[i] + ahead * acc[i]
        u_predicted[i] = u[i] + ahead * du[i]
        dt = type(u[i])(wp.float64(next_tick - tick) * tick_dt)
        x[i] = x[i] + dt * v[i]
        rho[i] = rho[i] * wp.exp(-div_v[i] * dt)
        h[i] = h[i] * wp.exp(div_v[i] * dt / type(dt)(dim))
    else:
        v_predicted[i] = v[i]
        u_predicted[i] = u[i]


@wp.kernel
def scatter_active_kernel(active: wp.array(dtype=wp.int32), source: wp.array(dtype=wp.int32),
                          target: wp.array(dtype=wp.int32)):
    i = active[wp.tid()]
    target[i] = source[i]


@wp.kernel
def ending_kernel(begin: wp.array(dtype=wp.int32), last_ticks: wp.array(dtype=wp.int32), tick: int,
                  flags: wp.array(dtype=wp.int32)):
    i = wp.tid()
    flags[i] = wp.where(begin[i] + last_ticks[i] == tick, 1, 0)


@wp.kernel
def compact_kernel(flags: wp.array(dtype=wp.int32), offsets: wp.array(dtype=wp.int32),
                   active: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if flags[i] != 0:
        active[offsets[i]] = i


class BlockSteps:
    """Individual time steps (module docstring) for a Particles set of gas only: the active list,
    each particle's level, its last step and its step's start.

    Used by Step.take in place of the global leapfrog: open(block), then kick() and drift() in
    turn, the forces of `receivers()` after each drift, until `ended`; then close()."""

    def __init__(self, particles, courant: float, viscosity: dict, dimension: int, shortest: float = 0.0):
        """`shortest`: the last block's shortest step of the interrupted run (a restart's log)."""
        p = self.particles = particles
        self.dimension = dimension
        self.courant = courant
        self.viscosity = viscosity
        n, device = p.gas_count, p.device
        self.level = wp.zeros(n, dtype=wp.int32, device=device)
        self.wanted = wp.zeros(n, dtype=wp.int32, device=device)
        self._wake = wp.zeros(n, dtype=wp.int32, device=device)
        self.last_ticks = wp.zeros(n, dtype=wp.int32, device=device)  # 0: synchronised (the block's start)
        self.begin = wp.zeros(n, dtype=wp.int32, device=device)
        self.active = wp.clone(every_index(n, device))
        self._flags = wp.zeros(n, dtype=wp.int32, device=device)
        self._offsets = wp.zeros(n, dtype=wp.int32, device=device)
        self._next = wp.zeros(1, dtype=wp.int32, device=device)
        self._too_short = wp.zeros(1, dtype=wp.int32, device=device)
        self.active_count = n
        self.tick = 0
        self.block = 0.0
        self.shortest = shortest  # the shortest step of the last block
        self.particle_steps = 0  # force evaluations of gas particles, all blocks so far

    def receivers(self):
        """The active particles' indices (the first active_count entries of an int32 array)."""
        return self.active[: self.active_count]

    @property
    def ended(self) -> bool:
        return self.tick == TICKS

    def open(self, block: float) -> None:
        """Start a block of length `block` from a synchronised state whose forces are known (every
        particle active)."""
        self.block, self.tick = float(block), 0
        self._too_short.zero_()
        self.shortest = self.block
        self.active_count = self.particles.gas_count
        wp.copy(self.active, every_index(self.active_count, self.particles.device))

    def kick(self, grid, kernel, h_max: float, reach) -> None:
        """The active particles' new levels (wanted, limited by their neighbours', found within q_max
        times the search `reach` of warpsph/reach.py, or q_max h_max for an empty one) and their kicks."""
        p, active, n = self.particles, self.receivers(), self.active_count
        launch(wanted_level_kernel, dim=n, device=p.device,
               inputs=[active, p.velocity_half_step, p.acceleration, p.smoothing_length, p.signal_speed, p.fixed,
                       wp.float64(self.courant), wp.float64(self.block), self.wanted, self._too_short])
        launch(scatter_active_kernel, dim=n, device=p.device, inputs=[active, self.wanted, self.level])
        data = fill(LevelPairs(p.scalar), level=self.level, h=p.smoothing_length, q_max=wp.float64(kernel.q_max),
                    wake=self._wake)
        radius = p.scalar(kernel.q_max * h_max)
        launch(limited_level_kernel, dim=n, device=p.device,
               inputs=[grid.cells, p.position, data, active, radius, reach, self.tick, self.wanted])
        launch(scatter_active_kernel, dim=n, device=p.device, inputs=[active, self.wanted, self.level])
        self._kick(closing=False)
        if n < p.gas_count:  # some particles are mid-step: wake those too far behind (one launch: atomics)
            self._wake.zero_()
            launch(wake_level_kernel, dim=n, device=p.device, inputs=[grid.cells, p.position, data, active, radius, reach])
            launch(wake_up_kernel, dim=p.gas_count, device=p.device,
                   inputs=[self._wake, self.level, self.begin, self.last_ticks, self.tick,
                           wp.float64(self.block / TICKS), p.velocity_half_step, p.acceleration,
                           p.internal_energy_half_step, p.du_dt, p.fixed])

    def _kick(self, closing: bool) -> None:
        p, v = self.particles, self.viscosity
        s = p.scalar
        launch(block_kick_kernel, dim=self.active_count, device=p.device,
               inputs=[self.receivers(), p.velocity_half_step, p.acceleration, p.internal_energy_half_step, p.du_dt,
                       p.alpha, p.div_v, p.smoothing_length, p.sound_speed, p.fixed, self.level, self.last_ticks,
                       self.begin, self.tick, wp.float64(self.block / TICKS), int(closing),
                       int(v["type"] != "none" and v["switch"] != "constant"), s(v["alpha_min"]), s(v["alpha_max"]),
                       s(v["decay"])])

    def drift(self, domain) -> None:
        """Every particle to the next tick at which a step ends (predicted v and u for it); the
        particles whose steps end there become the active ones."""
        p = self.particles
        self._next.fill_(TICKS)
        launch(next_tick_kernel, dim=p.gas_count, device=p.device, inputs=[self.begin, self.last_ticks, self._next])
        next_tick = int(self._next.numpy()[0])
        tick_dt = wp.float64(self.block / TICKS)
        launch(block_drift_kernel, dim=p.gas_count, device=p.device,
               inputs=[p.position, p.velocity_half_step, p.acceleration, p.internal_energy_half_step, p.du_dt,
                       p.fixed, self.begin, self.last_ticks, self.tick, next_tick, tick_dt, p.velocity_predicted,
                       p.internal_energy_predicted, p.density, p.smoothing_length, p.div_v, self.dimension])
        domain.wrap(p.position)
        self.shortest = min(self.shortest, (next_tick - self.tick) * self.block / TICKS)
        self.tick = next_tick
        launch(ending_kernel, dim=p.gas_count, device=p.device, inputs=[self.begin, self.last_ticks, self.tick,
                                                                        self._flags])
        wp.utils.array_scan(self._flags, self._offsets, inclusive=False)
        launch(compact_kernel, dim=p.gas_count, device=p.device, inputs=[self._flags, self._offsets, self.active])
        ends = np.concatenate([self._offsets[-1:].numpy(), self._flags[-1:].numpy()])
        self.active_count = int(ends.sum())
        self.particle_steps += self.active_count

    def reorder(self, order) -> None:
        """Permute the per-particle step arrays as state.reorder permuted the particles."""
        for array in (self.level, self.last_ticks, self.begin):
            permute(array, order)

    def close(self) -> None:
        """The closing half kick of every particle at the block's end: v and u synchronised."""
        self._kick(closing=True)

    def too_short(self) -> int:
        """Particles that asked for a step below the block / 2^LEVELS (one read back)."""
        return int(self._too_short.numpy()[0])


def block_length(gap: float, block_step: float) -> float:
    """The block that lands on a time `gap` ahead in whole blocks no longer than block_step."""
    return gap / math.ceil(gap / block_step * (1.0 - 1e-12))
