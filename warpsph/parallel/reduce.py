"""Reductions over the ranks, in a fixed order.

The step's bound s of (A12) is a minimum, exact in any order: one Allreduce(MIN). A sum is taken
in two levels: each rank sums its owned particles as one rank would (warpsph.reduction, in its own
array order), then the R partial sums are gathered to every rank and added in rank order, so that
every rank holds the same value bit for bit and a run repeats itself on the same number of
ranks. On a different number of ranks the first level's order differs: the sums agree to a few
ulp of the largest term (about 1e-16 relative for sums of one sign).
"""

import numpy as np
import warp as wp
from mpi4py import MPI

from ..diagnostics import COLUMNS, Diagnostics


def global_minimum(comm):
    """The hook of Leapfrog.reduce_step: its one-value device array replaced by the minimum over ranks."""

    def reduce(values: wp.array) -> None:
        values.assign(wp.array([comm.allreduce(float(values.numpy()[0]), op=MPI.MIN)], dtype=values.dtype,
                               device=values.device))

    return reduce


def rank_order_sum(comm, partial: np.ndarray) -> np.ndarray:
    """sum over ranks r = 0, 1, ... of partial_r, added in that order on every rank."""
    total = np.zeros_like(partial, dtype=np.float64)
    for values in comm.allgather(np.asarray(partial, np.float64)):
        total = total + values
    return total


class RowsView:
    """Rows start ... stop - 1 of a Particles set (the owned gas, or the point masses), as the
    passes see a set: its first `gas` rows gas, the rest point masses."""

    def __init__(self, particles, start: int, stop: int, gas: int):
        for name in ("position", "velocity_half_step", "acceleration", "mass", "density", "fixed",
                     "internal_energy_half_step", "du_dt"):
            array = getattr(particles, name)
            setattr(self, name, array[start:stop] if len(array) else array)
        self.scalar, self.device = particles.scalar, particles.device
        self.count, self.gas_count = stop - start, gas


class GlobalDiagnostics:
    """The run log's sums (diagnostics.py) over every rank's owned particles, in rank order: the
    owned gas (the first `owned` rows) and, on rank 0, the point masses (the rows from the set's
    gas_count on, which every rank holds alike)."""

    def __init__(self, comm, particles, owned: int, eos, potential=None):
        self.comm = comm
        parts = [(0, owned, owned)] + ([(particles.gas_count, particles.count, 0)]
                                       if particles.count > particles.gas_count and comm.rank == 0 else [])
        self.local = [Diagnostics(RowsView(particles, start, stop, gas), eos,
                                  None if potential is None else potential[start:stop]) for start, stop, gas in parts]

    def measure(self, clock) -> dict:
        for local in self.local:
            local.sum_on_device(clock)
        totals = rank_order_sum(self.comm, sum(local.folded.numpy().sum(axis=1) for local in self.local))
        return {name: float(totals[k]) for k, name in enumerate(COLUMNS)}
