"""Self-gravity across the ranks by the direct sum: every rank's particles passed round a ring.

Each rank's receivers are its owned particles. The sources are every rank's owned particles
(position, mass, h: the ghosts are no sources, their owners are), taken in R turns: at turn s
rank r holds the block of rank (r + s) mod R, sums its receivers' gravity over that block with
physics/gravity.py's direct sum (compute_gravity with `sources`: the same pair terms and tiles
as on one rank), and passes the block to rank r - 1 (sendrecv) while it receives the next from
rank r + 1. The R partial accelerations and potentials of each receiver are then added in rank
order, 0, 1, ..., R - 1, so that the sum over the sources runs in the order of the ranks' key
ranges on any rank: on a different number of ranks only its grouping (into blocks, and within a
block the local order) differs, a few ulp of the largest term.

The own block's self term is left out of the potential as on one rank (source j = receiver k:
the owned particles lead the local set); another rank's block holds no receiver. The partials are
kept until the last turn (R arrays of the owned count: the direct sum's sizes, not the tree's).
The blocks and partials go through host memory (numpy, pickled sendrecv).

Point masses (Sec. 5d's star partner, sinks) are held by every rank alike, last in its local set
as on one rank. They receive like the owned gas (every rank's receivers list them, and each sums
their forces the same way: a receiver's sum does not depend on the others, so they move alike)
and are sources after every gas block: each rank sums its gas receivers over them, and its point
masses over each other (their self terms left out), added last, as their rows come last on one
rank.
"""

import numpy as np
import warp as wp

from ..physics.gravity import compute_gravity
from ..state import Particles


class Ring:
    """The hook of Step.ring for one rank: gravity of its receivers (the owned gas, the first of
    `particles`, and the point masses, its last rows) over every rank's owned gas and the point
    masses, added to their acceleration, their potential written."""

    def __init__(self, comm, particles, owned: int):
        """`owned`: the owned gas particles, which lead the local set."""
        self.comm, self.particles, self.owned = comm, particles, owned
        self.points = particles.count - particles.gas_count
        gas = np.arange(owned, dtype=np.int32)
        rows = np.concatenate([gas, np.arange(particles.gas_count, particles.count, dtype=np.int32)])
        self.rows = rows  # every receiver's row
        self.receivers = wp.array(rows, dtype=wp.int32, device=particles.device)
        self.gas_receivers = wp.array(gas, dtype=wp.int32, device=particles.device)

    def block(self, start: int, stop: int) -> dict:
        """Sources: rows start ... stop - 1's positions, masses and h (numpy)."""
        p = self.particles
        return {"position": p.position.numpy()[start:stop], "mass": p.mass.numpy()[start:stop],
                "smoothing_length": p.smoothing_length.numpy()[start:stop]}

    def partial(self, block: dict, own: bool, softening: str, h_max: float, kernel, receivers=None) -> tuple:
        """The acceleration and potential (numpy, a row per receiver of `receivers`, default every
        one) due to one block of sources."""
        p = self.particles
        receivers = self.receivers if receivers is None else receivers
        sources = Particles(block["position"], None, block["mass"], block["smoothing_length"],
                            precision=p.precision, device=p.device)
        acc = wp.zeros_like(p.acceleration)
        phi = wp.zeros_like(p.mass)
        compute_gravity(p, acc, 1.0, softening, h=h_max, accumulate=True, potential=phi, include_self=not own,
                        kernel=kernel, receivers=receivers, sources=sources)
        rows = receivers.numpy()
        return acc.numpy()[rows], phi.numpy()[rows]

    def point_partial(self, points: dict, softening: str, h_max: float, kernel) -> tuple:
        """The receivers' acceleration and potential due to the point masses: the gas receivers'
        over all of them, and the point masses' over each other, their self terms left out."""
        acc, phi = self.partial(points, False, softening, h_max, kernel, self.gas_receivers)
        p = self.particles
        own = Particles(points["position"], None, points["mass"], points["smoothing_length"],
                        precision=p.precision, device=p.device)
        own_acc, own_phi = wp.zeros_like(own.acceleration), wp.zeros_like(own.mass)
        compute_gravity(own, own_acc, 1.0, softening, h=h_max, accumulate=True, potential=own_phi,
                        include_self=False, kernel=kernel)
        acc = np.concatenate([acc, own_acc.numpy()])
        phi = np.concatenate([phi, own_phi.numpy()])
        return acc, phi

    def __call__(self, acceleration, potential, softening: str, h_max: float, kernel) -> None:
        comm = self.comm
        ranks, rank = comm.size, comm.rank
        block, partials = self.block(0, self.owned), {}
        for turn in range(ranks):
            holder = (rank + turn) % ranks
            partials[holder] = self.partial(block, holder == rank, softening, h_max, kernel)
            if turn < ranks - 1:
                block = comm.sendrecv(block, dest=(rank - 1) % ranks, source=(rank + 1) % ranks)
        acc, phi = partials[0]
        for holder in range(1, ranks):
            acc, phi = acc + partials[holder][0], phi + partials[holder][1]
        if self.points:
            points = self.block(self.particles.gas_count, self.particles.count)
            point_acc, point_phi = self.point_partial(points, softening, h_max, kernel)
            acc, phi = acc + point_acc, phi + point_phi
        if len(self.rows):
            total = acceleration.numpy()
            total[self.rows] = total[self.rows] + acc
            values = potential.numpy()
            values[self.rows] = phi
            acceleration.assign(wp.array(total, dtype=acceleration.dtype, device=acceleration.device))
            potential.assign(wp.array(values, dtype=potential.dtype, device=potential.device))
