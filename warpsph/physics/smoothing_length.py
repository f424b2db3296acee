"""Smoothing-length rules of Sec. 4 and Appendix b.

    fixed         h never changes.
    global        one h for all particles from sum_j sum_k exp(-r_jk^2/h^2) = gamma  (4.1)/(A4),
                  gamma fixed by the initial h; solved by Newton-Raphson at every step
                  (method "newton") or advanced with dh/dt = sum_k dh/dr_k . v_k  (A5)
                  (method "update"), which from (A4) is  dh/dt = h SS (r_jk.v_jk) e_jk / SS r_jk^2 e_jk.
    per_particle  h_j from sum_i exp(-r_ij^2/h_j^2) = sigma  (4.4), solved per particle by Newton.
    adaptive      h_i = eta (m_i/rho_i)^(1/d) solved with the density (physics/adaptive_h.py).
    gravitational one h for all, h = h0 W0 / W: the length scale G M^2/|W| of the gravitational
                  energy W (Sec. 4, Appendix b; the paper's rule for its collapses, from its ref.
                  [10], is of this kind but not spelled out), W taken from the previous step's
                  gravity pass (W0 from the first).

The sums run over the Gaussian's support q < q_max (the kernel's cut-off), self terms included,
each term the Gaussian made continuous at the cut in value and slope as the kernel is
(kernels.py: exp(-q^2) less its taper near q_max). The sums are then smooth in h and in the
positions, and Newton's method converges to any tolerance (a plain cut would jump by exp(-9) ~
1e-4 whenever a neighbour crosses 3h). gamma and sigma carry the same taper, and the rates of
(A5) and the grad-h terms its slope -(1/2)(1/q) dw/dq in place of exp(-q^2).
Sums are reduced per particle and then with a fixed-order device reduction, so they are the same
from run to run on one device: a restart repeats the run bit for bit. The rules are named, with
the constants a restart needs of each, in warpsph/registry.py (H_RULES).
"""

from typing import Any

import numpy as np
import warp as wp

from ..integrate import Clock
from ..gather import fill, neighbour_sum, precision_struct
from ..kernels import GAUSSIAN, kernel_shape, kernel_slope
from ..launch import launch
from ..neighbors import CellGrid
from ..reduction import ColumnSums

_NEWTON_ITERATIONS = 50
# Relative tolerance on (4.1)/(4.4), reachable in each precision. A solve that starts from a
# converged h then leaves it untouched, which is what lets a restart repeat a run bit for bit.
_TOLERANCE = {"float64": 1e-10, "float32": 1e-5}


@wp.func
def rule_gaussian(q2: Any, q_max: Any):
    """The rules' Gaussian at q^2 = r^2/h^2 < q_max^2, continuous at the cut as the kernel is
    (kernels.py: exp(-q^2) less its taper), and its slope part -(1/2)(1/q) dw/dq."""
    q = wp.sqrt(q2)
    edge = wp.exp(-q_max * q_max)
    return kernel_shape(GAUSSIAN, 3, q_max, edge, q), type(q2)(-0.5) * kernel_slope(GAUSSIAN, 3, q_max, edge, q)


RulePairs = precision_struct("RulePairs", lambda s: {
    "v": wp.array(dtype=wp.types.vector(3, s)),
    "q_max": s,
})


@wp.func
def global_h_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Pair ij's terms of (A4), its h-derivative and the (A5) rate's two sums, float64; own = (h, v_i)."""
    h = own[0]
    q2 = r2 / (h * h)
    if q2 < data.q_max * data.q_max:
        w, slope = rule_gaussian(q2, data.q_max)
        e = wp.float64(slope)
        vi = type(rij)(own[1], own[2], own[3])
        return acc + wp.vec4d(wp.float64(w), wp.float64(type(h)(2.0) * q2 / h) * e,
                              wp.float64(wp.dot(rij, vi - data.v[j])) * e, wp.float64(r2) * e)
    return acc


global_h_neighbour_sum = neighbour_sum(global_h_pair)


@wp.kernel
def global_h_sums_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, h: Any, n: int,
                         parts: wp.array2d(dtype=wp.float64)):
    """Parts of (A4) and its h-derivative, and of the two sums of the (A5) rate: thread t sums
    particles t, t + T, ... (warpsph.reduction)."""
    t = wp.tid()
    sums = wp.vec4d(0.0, 0.0, 0.0, 0.0)
    radius = data.q_max * h
    for i in range(t, n, parts.shape[1]):
        vi = data.v[i]
        sums = global_h_neighbour_sum(cells, x, x[i], radius, radius, data, wp.vector(h, vi[0], vi[1], vi[2]), i,
                                      sums)
    for c in range(4):
        parts[c, t] = sums[c]


@wp.func
def gaussian_neighbour_pair(data: Any, own: Any, i: int, j: int, k: int, record: Any, rij: Any, r2: Any, acc: Any):
    """Pair ij's terms of the left side of (4.4) and of its h-derivative at h = own."""
    q2 = r2 / (own * own)
    if q2 < data.q_max * data.q_max:
        w, slope = rule_gaussian(q2, data.q_max)
        return acc + wp.vector(w, type(own)(2.0) * q2 / own * slope)
    return acc


gaussian_neighbour_sums = neighbour_sum(gaussian_neighbour_pair)


@wp.func
def gaussian_neighbour_sum(cells: CellGrid, x: wp.array(dtype=Any), data: Any, i: int, h: Any):
    """The left side of (4.4) for particle i, sum_j exp(-|x_j - x_i|^2/h^2) over q < q_max, and its h-derivative."""
    zero = h - h
    radius = data.q_max * h
    sums = gaussian_neighbour_sums(cells, x, x[i], radius, radius, data, h, i, wp.vector(zero, zero))
    return sums[0], sums[1]


@wp.kernel
def neighbour_count_kernel(cells: CellGrid, x: wp.array(dtype=Any), h: wp.array(dtype=Any), data: Any,
                           count: wp.array(dtype=Any)):
    i = wp.tid()
    s, _ds = gaussian_neighbour_sum(cells, x, data, i, h[i])
    count[i] = s


@wp.kernel
def per_particle_h_kernel(cells: CellGrid, x: wp.array(dtype=Any), data: Any, sigma: Any, iterations: int,
                          tolerance: Any, h: wp.array(dtype=Any)):
    """Newton iteration of (4.4) for each particle's own h, from its previous value."""
    i = wp.tid()
    hi = h[i]
    two = type(hi)(2.0)
    for _it in range(iterations):
        s, ds = gaussian_neighbour_sum(cells, x, data, i, hi)
        g = s - sigma
        if wp.abs(g) <= tolerance * sigma:
            break
        h_new = two * hi
        if ds > type(hi)(0.0):
            h_new = wp.clamp(hi - g / ds, hi / two, two * hi)
        hi = h_new
    h[i] = hi


@wp.kernel
def scale_h_kernel(h: wp.array(dtype=Any), rv: Any, rr: Any, clock: wp.array(dtype=Clock)):
    i = wp.tid()
    h[i] = h[i] + type(rv)(clock[0].dt) * h[i] * rv / rr


@wp.kernel
def largest_kernel(values: wp.array(dtype=Any), out: wp.array(dtype=wp.float64)):
    wp.atomic_max(out, 0, wp.float64(values[wp.tid()]))


def largest(values) -> float:
    """The largest entry of a scalar array, reduced on its device (one value read back)."""
    out = wp.full(1, -np.inf, dtype=wp.float64, device=values.device)
    launch(largest_kernel, dim=len(values), device=values.device, inputs=[values, out])
    return float(out.numpy()[0])


class SmoothingLength:
    """Applies one rule of Sec. 4 to a Particles set; `h_max` is the largest h, for search radii."""

    def __init__(self, rule: str, method: str, gaussian_cutoff: float, particles, grid, state: dict | None = None,
                 adaptive=None, share=None):
        """`state` is what constants() returned for the interrupted run (restarts), or holds only
        a given sigma; gamma (A4) and sigma (4.4) default to their values for the present h.
        `adaptive`: the AdaptiveH solver of rule 'adaptive'. `share`: on a domain split, this
        process's share (warpsph.parallel.rank_step.RankStep): its first `owned` gas rows are its
        own, the rest ghosts, and the rules' sums over the whole set are the owned rows' summed over
        the ranks (share.sum_over_ranks) and their values gathered from every rank (share.all_values)."""
        state = state or {}
        self.rule = rule
        self.adaptive = adaptive
        self.method = method
        self.q_max = gaussian_cutoff
        self.particles = particles
        self.grid = grid
        self.share = share
        self.rows = particles.gas_count if share is None else share.owned  # the rows this process sums
        self._sums = ColumnSums(4, self.rows, particles.device) if rule == "global" else None
        h_present = float(np.max(particles.smoothing_length.numpy()))
        self.h_max = state.get("h_start") or h_present
        self.h_start = self.h_max
        self.h_initial = state.get("h_initial") or h_present
        self.w_initial, self.w_last = state.get("w_initial"), state.get("w_last")
        self.w_solved = self.w_last  # the W that set the present h (the state a restart needs)
        self.gamma = state.get("gamma")
        self.sigma = state.get("sigma")
        if rule == "global" and self.gamma is None:
            self.gamma = self._global_sums(self.h_max)[0]
        elif rule == "per_particle" and self.sigma is None:
            self.sigma = float(np.median(self._neighbour_counts()))

    def constants(self) -> dict:
        """The rule's constants and the last solve's start, kept in snapshots for restarts."""
        return {"gamma": self.gamma, "sigma": self.sigma, "h_start": self.h_start,
                "w_initial": self.w_initial, "w_last": self.w_solved, "h_initial": self.h_initial}

    def observe_gravitational_energy(self, energy: float) -> None:
        """The gas's own gravitational energy W (point masses left out), for the 'gravitational'
        rule's next step."""
        if self.w_initial is None:
            self.w_initial = energy
        self.w_last = energy

    def _global_sums(self, h: float):
        """The sums of (A4) (less its constant), its h-derivative and the (A5) rate's two sums at h."""
        p = self.particles
        self.grid.build(self.q_max * h)
        launch(global_h_sums_kernel, dim=self._sums.threads, device=p.device,
               inputs=[self.grid.cells, p.position, self._pairs(), p.scalar(h), self.rows, self._sums.parts])
        totals = [float(v) for v in self._sums.totals()]
        return totals if self.share is None else self.share.sum_over_ranks(totals)

    def _pairs(self):
        """What the rules' pair sums read: the half-step velocities and the Gaussian's cut."""
        p = self.particles
        return fill(RulePairs(p.scalar), v=p.velocity_half_step, q_max=p.scalar(self.q_max))

    def rule_h_derivative(self) -> float:
        """d/dh of the left side of (4.1) at the present h and positions (global rule)."""
        return self._global_sums(self.h_max)[1]

    def _neighbour_counts(self) -> np.ndarray:
        """sum_i exp(-r_ij^2/h_j^2) for each j at the current h (the left side of (4.4)), of every
        rank's owned rows on a split."""
        p = self.particles
        self.grid.build(self.q_max * self.h_max)
        count = wp.zeros_like(p.smoothing_length)
        launch(neighbour_count_kernel, dim=p.gas_count, device=p.device,
               inputs=[self.grid.cells, p.position, p.smoothing_length, self._pairs(), count])
        counts = count.numpy()[: self.rows]
        return counts if self.share is None else self.share.all_values(counts)

    def solve(self, receivers=None, reach=None) -> float:
        """Set h for the current positions (rules global/newton, gravitational, per_particle,
        adaptive: of the particles `receivers` lists only where given, and the SearchReach `reach`
        at the solved h where given); return h_max."""
        p = self.particles
        self.h_start = self.h_max
        if self.rule == "global" and self.method == "newton":
            h = self.h_max
            for _ in range(_NEWTON_ITERATIONS):
                s, ds, _, _ = self._global_sums(h)
                if abs(s - self.gamma) <= _TOLERANCE[p.precision] * self.gamma:
                    break
                h = min(max(h - (s - self.gamma) / ds, 0.5 * h), 2.0 * h)
            p.smoothing_length[: p.gas_count].fill_(p.scalar(h))  # point masses keep their own
            self.h_max = h
        elif self.rule == "gravitational" and self.w_last is not None:
            self.w_solved = self.w_last
            self.h_max = self.h_initial * self.w_initial / self.w_last
            p.smoothing_length[: p.gas_count].fill_(p.scalar(self.h_max))
        elif self.rule == "adaptive":
            # the cells of the last build (a restart's are the snapshot's): the solve's sums, hence
            # its h, depend on the state alone
            self.grid.build(self.adaptive.kernel.q_max * self.h_max, self.grid.cell_radius, by_h=False)
            self.adaptive.solve(receivers, reach)
            self.h_max = largest(p.smoothing_length[: p.gas_count])
        elif self.rule == "per_particle":
            self.grid.build(self.q_max * self.h_max, self.grid.cell_radius, by_h=False)
            launch(per_particle_h_kernel, dim=p.gas_count, device=p.device,
                   inputs=[self.grid.cells, p.position, self._pairs(), p.scalar(self.sigma), _NEWTON_ITERATIONS,
                           p.scalar(_TOLERANCE[p.precision]), p.smoothing_length])
            self.h_max = largest(p.smoothing_length)
        return self.h_max

    def advance(self, clock) -> None:
        """The (A5) update over the coming drift, dt^(n+1) of the integrator's `clock`, with the new
        half-step velocities."""
        if self.rule == "global" and self.method == "update":
            _, _, rv, rr = self._global_sums(self.h_max)
            p = self.particles
            launch(scale_h_kernel, dim=p.count, device=p.device,
                   inputs=[p.smoothing_length, p.scalar(rv), p.scalar(rr), clock])
            self.h_max = float(p.smoothing_length[0:1].numpy()[0])
