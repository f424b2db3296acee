"""The ring's direct sum (warpsph/parallel/ring.py) against the one-rank sum over the whole set
(tests/test_parallel.py runs it under mpiexec).

    mpiexec -n 3 python tests/mpi/ring.py

130 particles of unequal masses and h, the last POINTS of them point masses, the gas shared out
(on 3 ranks or more unevenly: the last holds none) and the point masses held by every rank, last
in its rows, each softening of physics/gravity.py: every rank's accelerations (added to what was
there) and potentials against compute_gravity on all particles. Prints one line on rank 0: the
largest differences relative to the largest |value|, and "ok", or raises.
"""

import numpy as np
import warp as wp
from mpi4py import MPI

from warpsph.kernels import kernel_spec
from warpsph.parallel.ring import Ring
from warpsph.physics.gravity import compute_gravity
from warpsph.runtime import init_warp
from warpsph.state import Particles

N = 130
POINTS = 3
TOLERANCE = 1e-13  # a sum over 130 terms in another grouping: a few ulp of the largest term


def main() -> None:
    init_warp()
    comm = MPI.COMM_WORLD
    rng = np.random.default_rng(7)
    x, m, h = rng.normal(0.0, 1.0, (N, 3)), rng.uniform(0.5, 2.0, N), rng.uniform(0.2, 0.6, N)
    before = rng.normal(0.0, 1.0, (N, 3))  # what the pressure pass left in the acceleration
    sharing = comm.size - 1 if comm.size >= 3 else comm.size  # from 3 ranks on, the last holds none
    gas = N - POINTS
    ends = np.linspace(0, gas, sharing + 1).astype(int)
    owned = np.arange(ends[comm.rank], ends[comm.rank + 1]) if comm.rank < sharing else np.arange(0)
    mine = np.concatenate([owned, np.arange(gas, N)])
    kernel = kernel_spec("gaussian", 3, 3.0)
    worst_acc = worst_phi = 0.0
    for softening in ("kernel", "per_particle", "single"):
        whole = Particles(x, None, m, h)
        acc = wp.array(before, dtype=wp.vec3d)
        phi = wp.zeros(N, dtype=wp.float64)
        compute_gravity(whole, acc, 1.0, softening, h=0.5, accumulate=True, potential=phi, include_self=False,
                        kernel=kernel)
        part = Particles(x[mine], None, m[mine], h[mine], point_masses=len(mine) - len(owned))
        count = part.count
        ring_acc = wp.array(before[mine].reshape(count, 3), dtype=wp.vec3d)
        ring_phi = wp.zeros(count, dtype=wp.float64)
        Ring(comm, part, len(owned))(ring_acc, ring_phi, softening, 0.5, kernel)
        if count:
            a, p = acc.numpy()[mine], phi.numpy()[mine]
            worst_acc = max(worst_acc, float(np.max(np.abs(ring_acc.numpy() - a))) / float(np.max(np.abs(a))))
            worst_phi = max(worst_phi, float(np.max(np.abs(ring_phi.numpy() - p))) / float(np.max(np.abs(p))))
    worst_acc, worst_phi = comm.allreduce(worst_acc, op=MPI.MAX), comm.allreduce(worst_phi, op=MPI.MAX)
    assert worst_acc <= TOLERANCE and worst_phi <= TOLERANCE, (worst_acc, worst_phi)
    if comm.rank == 0:
        print(f"ring {comm.size} acceleration {worst_acc:.1e} potential {worst_phi:.1e} ok")


if __name__ == "__main__":
    main()
