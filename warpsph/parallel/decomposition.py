"""Which rank owns which particles: contiguous ranges of Morton keys, balanced by cost.

The keys are the tree's (physics/tree_gravity.py, `morton_kernel`: 21 bits an axis interleaved,
63 bits) in the bounding cube of all ranks' particles, so that every rank cuts the same curve.
Rank r owns the keys in [s_(r-1), s_r) with s_(-1) = 0 and s_(R-1) = 2^63. Each s_r is found by
bisection on the key (63 halvings, one Allreduce of the R - 1 partial costs each), as the least
key below which the particles' cost reaches (r + 1)/R of the total: every rank ends with about
1/R of the cost. Particles of one key stay on one rank. The cost of a particle is 1 (balance
"count") or its rank's measured time per owned particle over the last interval (balance "time").
"""

import numpy as np
import warp as wp
from mpi4py import MPI

from ..launch import launch
from ..physics.tree_gravity import morton_kernel

KEY_BITS = 63


def global_cube(comm, positions: np.ndarray) -> tuple[np.ndarray, float]:
    """Lower corner and side of the cube bounding every rank's `positions` (n, 3)."""
    lo = np.array(positions.min(axis=0) if len(positions) else np.full(3, np.inf), np.float64)
    hi = np.array(positions.max(axis=0) if len(positions) else np.full(3, -np.inf), np.float64)
    comm.Allreduce(MPI.IN_PLACE, lo, op=MPI.MIN)
    comm.Allreduce(MPI.IN_PLACE, hi, op=MPI.MAX)
    return lo, float(max(hi - lo)) * (1.0 + 1e-9) or 1.0


def morton_keys(positions: np.ndarray, lo: np.ndarray, box: float, device) -> np.ndarray:
    """The 63-bit Morton keys (uint64) of `positions` in the cube (lo, box)."""
    n = len(positions)
    if n == 0:
        return np.zeros(0, np.uint64)
    x = wp.array(np.asarray(positions, np.float64), dtype=wp.vec3d, device=device)
    keys = wp.zeros(n, dtype=wp.uint64, device=device)
    index = wp.zeros(n, dtype=wp.int32, device=device)
    launch(morton_kernel, dim=n, device=device,
           inputs=[x, wp.vec3d(*lo), wp.float64(float(1 << 21) / box), keys, index])
    return keys.numpy()


def splitters(comm, keys: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """The R - 1 key boundaries (uint64, ascending) of the ranks' ranges for these keys and costs."""
    ranks = comm.size
    order = np.argsort(keys, kind="stable")
    sorted_keys, cumulative = keys[order], np.concatenate([[0.0], np.cumsum(cost[order])])
    total = comm.allreduce(float(cumulative[-1]))
    targets = total * np.arange(1, ranks) / ranks
    low = np.zeros(ranks - 1, np.uint64)  # cost below low < target
    high = np.full(ranks - 1, np.uint64(1) << np.uint64(KEY_BITS))  # cost below high >= target
    for _ in range(KEY_BITS + 1):
        middle = low + (high - low) // np.uint64(2)
        below = np.ascontiguousarray(cumulative[np.searchsorted(sorted_keys, middle, side="left")])
        comm.Allreduce(MPI.IN_PLACE, below, op=MPI.SUM)
        reached = below >= targets
        high = np.where(reached, middle, high)
        low = np.where(reached, low, middle)
        if np.all(high - low <= np.uint64(1)):
            break
    return high


def owners(keys: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The rank that owns each key: r with bounds[r-1] <= key < bounds[r]."""
    return np.searchsorted(bounds, keys, side="right").astype(np.int32)
