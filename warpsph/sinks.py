"""Sink particles: point masses that take in the gas falling within their accretion radius.

A collapse whose centre goes singular (the isothermal collapse of Sec. 5c at 1.41 t_ff) asks for
ever shorter steps there, and its neighbour searches for ever more candidates, while what matters
for the rest of the cloud is only the mass the centre holds and how it pulls. A sink particle
(Bate, Bonnell & Price 1995, MNRAS 277, 362) replaces that gas by a point mass: the 1D reference
of the collapse (reference/lagrangian_collapse.py) does the same with its innermost shells.

With `[sinks] accretion_radius` = r_acc > 0 every point mass of the run is a sink: after each
step, at the new positions x^(n+1),

  formation   where `density_threshold` > 0 and the densest gas particle is denser than it,
              farther than r_acc from every point mass and the minimum of the gravitational
              potential among the gas within r_acc of it (Federrath et al. 2010, ApJ 713, 269:
              near a sink the potential falls toward it, so the dense gas around a sink forms no
              second one): it and that gas become one new point mass (Bate et al. also ask the
              group to be bound and converging; set the threshold where the gas falls freely);
  merging     two point masses closer than r_acc and bound to each other,
              |v_a - v_b|^2 / 2 < G (m_a + m_b) / |x_a - x_b|, become one (Federrath et al.
              2010 merge sinks within r_acc the same way): a collapsing core that a few sinks
              share ends as one, as the reference's single central mass;
  accretion   a gas particle within r_acc of its nearest point mass s and bound to it,
              |v_j - v_s|^2 / 2 < G m_s / |x_j - x_s| (v at the positions' time), joins s.

Joining conserves mass, momentum and the centre of mass: the sink's mass is the sum, its position
and its (half-step, the leapfrog's) velocity the mass-weighted means. Angular momentum: the
members' motion about their centre of mass, sum m (x - X) x (v - V), would be lost with the
rows; each sink keeps it as its spin (Bate et al. 1995 keep a sink's spin the same way), the sum
of its members' and of the spins of the point masses it merges (joined_spins), and the log's
angular momentum adds the spins to sum m x x v, so that the total is kept through every join. A
spin acts on nothing. A new sink's softening length is r_acc / q_max: its kernel
ends at r_acc, so that outside it the gas feels the sink's exact Newtonian pull. Fixed (wall)
particles are never taken in. A new sink's id is one above the largest id of the run, so that ids
stay unique and point masses come last in id order; the gas a sink takes in leaves its ids unused.

Energy: what a joining removes from the sums of the log (the members' kinetic energy relative to
their centre of mass, their internal energy, their mutual and softened binding) is booked, in the
log's `accreted` column, so that `energy` = kinetic + internal + gravitational + accreted stays
the conserved total (the reference books its accretions the same way).

Most steps nothing joins. may_join tells so on the device, without reading the state back: a
join needs a free gas particle denser than the threshold, or one within r_acc of a point mass,
or two point masses within r_acc of each other (plan_joins asks for these and more), so where
none holds there is no join to plan.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
import warp as wp

from .launch import launch

MARGIN = 1e-4  # may_join's radius and threshold widened by this (relative), past any rounding of plan_joins
# Rows a point mass made here holds where the gas holds its kernel estimates
POINT_ZERO = ("acceleration", "density", "pressure", "sound_speed", "internal_energy_half_step",
              "internal_energy_predicted", "alpha")


@dataclass(frozen=True)
class SinkRule:
    """[sinks] in code units: accretion radius (0: no sinks), density of formation (0: none form)
    and q_max, the kernel's cut in units of h (a new sink's h is radius / q_max)."""

    radius: float
    threshold: float
    q_max: float

    @property
    def enabled(self) -> bool:
        return self.radius > 0.0

    @staticmethod
    def from_config(sinks: dict, q_max: float) -> "SinkRule":
        return SinkRule(sinks["accretion_radius"], sinks["density_threshold"], q_max)


def plan_joins(arrays: dict, gas_count: int, rule: SinkRule) -> np.ndarray | None:
    """The point mass each row joins after this step, or None where nothing joins (or every gas
    particle would: a run keeps at least one, and then no join is made): an int array
    over all rows, -1 for a row that stays, k >= 0 for the k-th point mass of the result (the
    existing point masses first, in order, those that merge as one, then one new sink where one
    forms). `arrays` are the state's numpy rows (position, velocity at the positions' time, mass,
    density, fixed, and `potential`, each row's gravitational potential), point masses last from
    `gas_count` on."""
    x, m = arrays["position"], arrays["mass"]
    n = len(m)
    points = np.arange(gas_count, n)
    r2 = rule.radius ** 2
    target = np.full(n, -1, np.int64)
    target[points] = merged_points(x[points], arrays["velocity"][points], m[points], r2)
    sinks = int(target[points].max()) + 1 if len(points) else 0  # point masses after the merging
    merges = len(points) - sinks
    free = np.arange(gas_count)[arrays["fixed"][:gas_count] == 0]
    if rule.threshold > 0.0 and len(free):
        densest = free[np.argmax(arrays["density"][free])]
        far = len(points) == 0 or np.min(np.sum((x[points] - x[densest]) ** 2, axis=1)) > r2
        if arrays["density"][densest] > rule.threshold and far:
            members = free[np.sum((x[free] - x[densest]) ** 2, axis=1) < r2]
            if arrays["potential"][densest] <= np.min(arrays["potential"][members]):
                target[members] = sinks
                free = free[target[free] < 0]  # the new sink is not a row yet: no pull on the gas this step
    if len(points) and len(free):
        d2 = np.sum((x[free, None, :] - x[None, points, :]) ** 2, axis=2)  # gas x point masses
        nearest = points[np.argmin(d2, axis=1)]
        d2_near = np.min(d2, axis=1)
        dv = arrays["velocity"][free] - arrays["velocity"][nearest]
        bound = 0.5 * np.sum(dv ** 2, axis=1) * np.sqrt(d2_near) < m[nearest]  # G = 1
        taken = (d2_near < r2) & bound
        target[free[taken]] = target[nearest[taken]]
    gas_joins = target[:gas_count] >= 0
    if (not np.any(gas_joins) and merges == 0) or np.all(gas_joins):
        return None  # nothing joins, or all the gas would: a run keeps its gas (no join is made then)
    return target


def merged_points(x: np.ndarray, v: np.ndarray, m: np.ndarray, r2: float) -> np.ndarray:
    """The index each point mass has after the merging of pairs closer than sqrt(r2) and bound
    to each other (module notes; each pair tested with its own masses, G = 1), numbered in the
    order of each merged group's first member."""
    label = np.arange(len(m))
    for a in range(len(m)):
        for b in range(a + 1, len(m)):
            d2 = float(np.sum((x[b] - x[a]) ** 2))
            if d2 < r2 and 0.5 * float(np.sum((v[b] - v[a]) ** 2)) * np.sqrt(d2) < m[a] + m[b]:
                low, high = sorted((label[a], label[b]))
                label[label == high] = low  # each group labelled by its first member
    return np.unique(label, return_inverse=True)[1]


def joined_rows(rows: dict, target: np.ndarray, gas_count: int, rule: SinkRule) -> tuple[dict, int]:
    """The particle rows after the joins of `target` (plan_joins), and how many are point masses:
    the gas that stays, in its order, then the point masses, each the mass-weighted join of its
    old rows (none for a new sink, several where point masses merge) and its members (module
    notes). `rows` are Particles.numpy()'s arrays."""
    stays = np.flatnonzero(target < 0)
    sinks = int(target.max()) + 1
    out = {name: np.concatenate([values[stays], np.zeros((sinks,) + values.shape[1:], values.dtype)])
           for name, values in rows.items()}
    m = rows["mass"]
    for k in range(sinks):
        rows_k = np.flatnonzero(target == k)
        old = rows_k[rows_k >= gas_count]
        mass = m[rows_k].sum()
        row = len(stays) + k
        for name in ("position", "velocity_half_step", "velocity_predicted"):
            if name in rows:
                out[name][row] = np.sum(m[rows_k, None] * rows[name][rows_k], axis=0) / mass
        out["mass"][row] = mass
        if len(old):  # an existing point mass keeps its softening and id (merged: the first's)
            out["smoothing_length"][row] = rows["smoothing_length"][old[0]]
            out["id"][row] = rows["id"][old[0]]
        else:  # a new sink: kernel support r_acc, an id above every other (point masses last in id order)
            out["smoothing_length"][row] = rule.radius / rule.q_max
            out["id"][row] = max(int(rows["id"].max()), int(out["id"].max())) + 1
        for name in POINT_ZERO:
            if name in out:
                out[name][row] = 0
        out["fixed"][row] = 0
    return out, sinks


def joined_spins(rows: dict, target: np.ndarray, gas_count: int, spins: np.ndarray) -> np.ndarray:
    """The spins (point masses after the joins of `target` x 3) that the rows' angular momentum
    leaves to the point masses (module notes): for each, the spins of the point masses it joins
    (`spins`, one row per point mass before, in row order) plus its members' sum m (x - X) x (v - V)
    about their centre of mass X, V, with v the half-step velocity that joined_rows averages. The
    log's v at the positions' time adds dt/2 times the accelerations, whose torques sum to zero
    before the join and after it (central pair forces), so the log's sum m x x v plus the spins is
    the same on either side. `rows`: mass, position and velocity_half_step."""
    m, x, v = rows["mass"], rows["position"], rows["velocity_half_step"]
    out = np.zeros((int(target.max()) + 1, 3))
    for k in range(len(out)):
        members = np.flatnonzero(target == k)
        weights = m[members] / m[members].sum()
        about = x[members] - weights @ x[members]
        relative = v[members] - weights @ v[members]
        out[k] = spins[members[members >= gas_count] - gas_count].sum(axis=0) + \
            np.sum(m[members, None] * np.cross(about, relative), axis=0)
    return out


@wp.kernel
def may_join_kernel(x: wp.array(dtype=Any), rho: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32),
                    points: int, count: int, r2: wp.float64, threshold: wp.float64, flag: wp.array(dtype=wp.int32)):
    """flag[0] = 1 where gas row i (free) is denser than `threshold` (> 0) or within sqrt(r2) of a
    point mass (rows points ... count - 1)."""
    i = wp.tid()
    if fixed[i] == 0:
        if threshold > wp.float64(0.0) and wp.float64(rho[i]) > threshold:
            wp.atomic_max(flag, 0, 1)
        for k in range(points, count):
            d = x[i] - x[k]
            if wp.float64(wp.dot(d, d)) < r2:
                wp.atomic_max(flag, 0, 1)


def may_join(particles, rows: int, rule: SinkRule) -> bool:
    """Whether gas rows 0 ... rows - 1 of `particles` or its point masses could join this step (the
    module notes: False means plan_joins finds nothing); one flag read back, and the point masses'
    positions (few)."""
    p = particles
    r2 = rule.radius ** 2 * (1.0 + MARGIN)
    flag = wp.zeros(1, dtype=wp.int32, device=p.device)
    if rows:
        launch(may_join_kernel, dim=rows, device=p.device,
               inputs=[p.position, p.density, p.fixed, p.gas_count, p.count, wp.float64(r2),
                       wp.float64(rule.threshold * (1.0 - MARGIN)), flag])
    if p.count - p.gas_count > 1:
        x = p.position[p.gas_count:].numpy().astype(np.float64)
        d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2)
        if np.any(d2[np.triu_indices(len(x), 1)] < r2):
            return True
    return bool(flag.numpy()[0])
