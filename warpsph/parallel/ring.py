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
"""

import numpy as np
import warp as wp

from ..physics.gravity import compute_gravity
from ..state import Particles


class Ring:
    """The hook of Step.ring for one rank: gravity of the owned particles (the first of `particles`)
    over every rank's owned particles, added to their acceleration, their potential written."""

    def __init__(self, comm, particles, receivers: wp.array):
        """`receivers`: the int32 indices 0 ... owned - 1 (the owned particles lead the local set)."""
        self.comm, self.particles, self.receivers, self.owned = comm, particles, receivers, len(receivers)

    def block(self) -> dict:
        """This rank's sources: the owned particles' positions, masses and h (numpy)."""
        p, n = self.particles, self.owned
        return {"position": p.position.numpy()[:n], "mass": p.mass.numpy()[:n],
                "smoothing_length": p.smoothing_length.numpy()[:n]}

    def partial(self, block: dict, own: bool, softening: str, h_max: float, kernel) -> tuple:
        """The receivers' acceleration and potential (numpy, owned rows) due to one block."""
        p = self.particles
        sources = Particles(block["position"], None, block["mass"], block["smoothing_length"],
                            precision=p.precision, device=p.device)
        acc = wp.zeros_like(p.acceleration)
        phi = wp.zeros_like(p.mass)
        compute_gravity(p, acc, 1.0, softening, h=h_max, accumulate=True, potential=phi, include_self=not own,
                        kernel=kernel, receivers=self.receivers, sources=sources)
        return acc.numpy()[: self.owned], phi.numpy()[: self.owned]

    def __call__(self, acceleration, potential, softening: str, h_max: float, kernel) -> None:
        comm = self.comm
        ranks, rank = comm.size, comm.rank
        block, partials = self.block(), {}
        for turn in range(ranks):
            holder = (rank + turn) % ranks
            partials[holder] = self.partial(block, holder == rank, softening, h_max, kernel)
            if turn < ranks - 1:
                block = comm.sendrecv(block, dest=(rank - 1) % ranks, source=(rank + 1) % ranks)
        acc, phi = partials[0]
        for holder in range(1, ranks):
            acc, phi = acc + partials[holder][0], phi + partials[holder][1]
        n = self.owned
        if n:
            total = acceleration.numpy()
            total[:n] = total[:n] + acc
            values = potential.numpy()
            values[:n] = phi
            acceleration.assign(wp.array(total, dtype=acceleration.dtype, device=acceleration.device))
            potential.assign(wp.array(values, dtype=potential.dtype, device=potential.device))
