"""Self-gravity across the ranks by the tree: each rank's locally essential tree sent to the others.

Each rank builds the Barnes-Hut tree (physics/tree_gravity.py) of its owned particles alone (the
ghosts are no sources, their owners are) and walks it for its own receivers as on one rank. For
every other rank it then takes what that rank's particles need of its tree: the box bounding
their positions (and their largest h) is walked as the group walk walks a group's box, so that a
node is accepted only where Barnes' test holds at the box's nearest point (hence for every point
inside it) and its cell lies beyond the near field of the box's largest h and the node's; the accepted nodes (centre of
mass, mass, quadrupole) and the particles of the leaves reached (position, mass, h) are sent
(alltoall, through host memory). Each rank adds the fields of what it received, the senders in
rank order, to its own walk's, with the same node and pair fields as the walks (node_field,
leaf_field), for every owned receiver.

The force so differs from the one-rank tree's by the tree's own error (another set of nodes is
accepted near the ranks' boundaries, each within Barnes' test), not to rounding: a split run
agrees with the unsplit tree run to that error, and with the direct sum as the tree does. Cost:
the received nodes and particles are summed for every receiver (no walk): a box bounding a rank's
particles is large, so the near field it needs is the other ranks' particles near the whole
boundary; fine at the few ranks and sizes of a CPU, the first thing to replace (a walk of the
received nodes by the receivers' groups) at scale.
"""

import numpy as np
import warp as wp

from ..physics.tree_gravity import GravityTree, essential_field
from ..state import Particles


class EssentialTrees:
    """The hook of Step.ring with [gravity] method 'tree': gravity of the owned particles (the first
    `owned` of `particles`) from every rank's owned particles, added to their acceleration, their
    potential written."""

    def __init__(self, comm, particles, owned: int, theta: float):
        self.comm, self.particles, self.owned, self.theta = comm, particles, owned, theta

    def _own(self) -> Particles:
        """This rank's sources and receivers: the owned particles' positions, masses and h."""
        p, n = self.particles, self.owned
        return Particles(p.position.numpy()[:n], None, p.mass.numpy()[:n], p.smoothing_length.numpy()[:n],
                         precision=p.precision, device=p.device)

    def __call__(self, acceleration, potential, softening: str, h_max: float, kernel) -> None:
        comm, n = self.comm, self.owned
        own = self._own() if n else None
        box = None
        if n:
            x = own.position.numpy()
            box = (x.min(axis=0), x.max(axis=0), float(own.smoothing_length.numpy().max()))
        boxes = comm.allgather(box)
        acc = wp.zeros(n, dtype=acceleration.dtype, device=acceleration.device)
        phi = wp.zeros(n, dtype=potential.dtype, device=potential.device)
        outgoing = [None] * comm.size
        if n:
            tree = GravityTree(own, self.theta)
            tree.build()
            tree.walk(acc, 1.0, softening, h_max, accumulate=False, potential=phi, kernel=kernel)
            for rank, other in enumerate(boxes):
                if rank != comm.rank and other is not None:
                    outgoing[rank] = tree.essential(other[0], other[1], other[2], h_max, softening, kernel)
        incoming = comm.alltoall(outgoing)
        for essential in incoming:  # the senders in rank order
            if essential is not None:
                essential_field(own.position, own.smoothing_length, essential, acc, phi, 1.0, softening, h_max,
                                kernel)
        if n:
            total = acceleration.numpy()
            total[:n] = total[:n] + acc.numpy()
            values = potential.numpy()
            values[:n] = phi.numpy()
            acceleration.assign(wp.array(total, dtype=acceleration.dtype, device=acceleration.device))
            potential.assign(wp.array(values, dtype=potential.dtype, device=potential.device))
