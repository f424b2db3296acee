"""The tree across ranks (warpsph/parallel/essential_trees.py) against the one-rank direct sum and
tree on the whole set (tests/test_parallel.py runs it under mpiexec).

    mpiexec -n 3 python tests/mpi/essential_trees.py

The Evrard sphere of 3000 particles (rho ~ 1/r, h = 0.8 (m/rho)^(1/3)), kernel softening, theta
0.5, shared out by contiguous ranges of Morton keys (as the split shares them; on 3 ranks the last
holds none): every owned particle's acceleration (added to what was there) against the one-rank
direct sum. Prints one line on rank 0: the median and 99th percentile of the relative force
error, the one-rank tree's beside them, the potential's median, and "ok", or raises.
"""

import numpy as np
import warp as wp
from mpi4py import MPI

from warpsph.kernels import kernel_spec
from warpsph.parallel import decomposition
from warpsph.parallel.essential_trees import EssentialTrees
from warpsph.physics.gravity import compute_gravity
from warpsph.physics.tree_gravity import GravityTree
from warpsph.runtime import init_warp
from warpsph.scenes.evrard_sphere import build
from warpsph.state import Particles

N = 3000


def relative(a, reference):
    return np.linalg.norm(a - reference, axis=1) / np.linalg.norm(reference, axis=1)


def main() -> None:
    init_warp()
    comm = MPI.COMM_WORLD
    initial = build({"mass": 1.0, "radius": 1.0, "u_factor": 0.05, "n_particles": N},
                    {"eos": {"type": "adiabatic"}, "sph": {"dimension": 3}, "smoothing_length": {"eta": 0.8}})
    x, m, h = initial["position"], initial["mass"], initial["smoothing_length"]
    kernel = kernel_spec("gaussian", 3, 3.0)
    h_max = float(h.max())
    whole = Particles(x, None, m, h)
    direct, phi_direct = wp.zeros_like(whole.acceleration), wp.zeros_like(whole.mass)
    compute_gravity(whole, direct, 1.0, "kernel", h=h_max, accumulate=False, potential=phi_direct, include_self=False,
                    kernel=kernel)
    tree = GravityTree(whole, 0.5)
    tree.build()
    one, phi_one = wp.zeros_like(whole.acceleration), wp.zeros_like(whole.mass)
    tree.walk(one, 1.0, "kernel", h_max, accumulate=False, potential=phi_one, kernel=kernel)
    lo, hi = x.min(axis=0), x.max(axis=0)
    keys = decomposition.morton_keys(x, lo, float((hi - lo).max()), "cpu")
    order = np.argsort(keys, kind="stable")
    sharing = comm.size - 1 if comm.size >= 3 else comm.size  # from 3 ranks on, the last holds none
    ends = np.linspace(0, N, sharing + 1).astype(int)
    mine = order[ends[comm.rank]:ends[comm.rank + 1]] if comm.rank < sharing else order[:0]
    before = np.random.default_rng(3).normal(0.0, 1.0, (N, 3))  # what the pressure pass left
    part = Particles(x[mine], None, m[mine], h[mine])
    acc = wp.array(before[mine].reshape(len(mine), 3), dtype=wp.vec3d)
    phi = wp.zeros(len(mine), dtype=wp.float64)
    EssentialTrees(comm, part, len(mine), 0.5)(acc, phi, "kernel", h_max, kernel)
    rows = comm.gather((mine, acc.numpy() - before[mine], phi.numpy()), root=0)
    if comm.rank == 0:
        split, phi_split = np.zeros((N, 3)), np.zeros(N)
        for index, a, p in rows:
            split[index], phi_split[index] = a, p
        err, err_one = relative(split, direct.numpy()), relative(one.numpy(), direct.numpy())
        phi_err = np.median(np.abs(phi_split / phi_direct.numpy() - 1.0))
        assert np.median(err) < 1e-3 and np.percentile(err, 99) < 1.5e-3, (np.median(err), np.percentile(err, 99))
        assert np.median(err) < 2.0 * np.median(err_one), (np.median(err), np.median(err_one))
        assert phi_err < 1e-4, phi_err
        print(f"essential trees {comm.size} median {np.median(err):.2e} p99 {np.percentile(err, 99):.2e} "
              f"(one rank: {np.median(err_one):.2e} {np.percentile(err_one, 99):.2e}) potential {phi_err:.1e} ok")


if __name__ == "__main__":
    main()
