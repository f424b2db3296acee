"""Ghost particles: the particles of other ranks within the halo width of a rank's region.

A rank's region is the union of boxes bounding its owned particles cell by cell, the cells those
of the Morton keys' top REGION_LEVEL levels (a key range is a few such cells, so the boxes follow
its shape where one bounding box would not). Every rank sends each other rank the owned
particles within `width` of one of that rank's boxes; the receiver appends them after its own
particles (in the senders' rank order), so the neighbour grid finds them and every sum over a
neighbourhood of an owned particle is complete while its neighbours stay within `width`.

On the periodic axes of the domain the distance to a box is the minimum image's (the box and the
point both lie in the periodic box; the local neighbour grid then pairs a ghost with its minimum
image as on one rank).

Between two selections the ghosts are the same particles; `refresh(stage)` copies their new
values from the owners after the stages of Step.forces whose results a neighbour reads (STAGES):
the h rule 'adaptive''s solve (h, density, Omega, zeta) or the density; with them the adiabatic
gas's u and v predicted for the present positions and its viscosity's alpha (the EOS is then
applied locally, giving the owners' pressure and sound speed bit for bit); div v and curl v
(the adiabatic gas's switch and limiter); and, at the end, the acceleration and smoothed
velocity, so that the local leapfrog moves the ghosts exactly as their owners move them. Every
array a neighbour sum reads of a neighbour is thus the owner's. The rank step (rank_step.py)
selects the ghosts again before the halo is too thin: while 2 (largest displacement since the
selection) + (search radius) < width.

The values go through host memory (numpy, mpi4py's alltoall); on a GPU this is a device-to-host
copy each way (CUDA-aware transfers are not built).
"""

import numpy as np
import warp as wp

from ..domain import OPEN

REGION_LEVEL = 5  # the Morton cells of the regions' boxes: 2^(3 x 5) at most in 3D, 2^5 in 1D
PREDICTED = ("velocity_predicted", "internal_energy_predicted", "alpha")  # the adiabatic gas's (else empty)
STAGES = {"h": ("smoothing_length", "density", "omega", "zeta", *PREDICTED), "density": ("density", *PREDICTED),
          "gradient": ("div_v", "curl_v"), "forces": ("acceleration", "smoothed_velocity")}


def region_boxes(positions: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """(k, 2, 3): the lower and upper corners of the owned particles of each occupied cell."""
    if len(positions) == 0:
        return np.zeros((0, 2, 3))
    cells = keys >> np.uint64(63 - 3 * REGION_LEVEL)
    unique, which = np.unique(cells, return_inverse=True)
    lower = np.full((len(unique), 3), np.inf)
    upper = np.full((len(unique), 3), -np.inf)
    np.minimum.at(lower, which, positions)
    np.maximum.at(upper, which, positions)
    return np.stack([lower, upper], axis=1)


def within(positions: np.ndarray, boxes: np.ndarray, width: float, domain=OPEN) -> np.ndarray:
    """Whether each point lies within `width` of at least one box (at exactly `width` too), on the
    domain's periodic axes by the nearest of the point's images one box size either side."""
    period = np.asarray(domain.size, np.float64)
    near = np.zeros(len(positions), bool)
    for lower, upper in boxes:
        gap = np.full(positions.shape, np.inf)
        for shift in (-1.0, 0.0, 1.0) if domain.is_periodic else (0.0,):
            image = positions + shift * period  # period 0 on open axes: the point itself
            gap = np.minimum(gap, np.maximum(np.maximum(lower - image, image - upper), 0.0))
        near |= np.einsum("ij,ij->i", gap, gap) <= width * width
    return near


def displacement(moved: np.ndarray, domain=OPEN) -> np.ndarray:
    """Displacements (n, 3) of wrapped positions, on the periodic axes the minimum image's."""
    period = np.asarray(domain.size, np.float64)
    safe = np.where(period > 0.0, period, 1.0)
    return np.where(period > 0.0, moved - safe * np.round(moved / safe), moved)


class Halo:
    """Which owned particles go to which rank as ghosts, and how many ghosts come from each."""

    def __init__(self, comm, positions: np.ndarray, keys: np.ndarray, width: float, domain=OPEN):
        """Select the ghosts of the owned `positions` (with their Morton keys) for halo `width`."""
        self.comm, self.width = comm, width
        self.owned = len(positions)
        boxes = comm.allgather(region_boxes(positions, keys))
        self.send = [np.zeros(0, np.int64) if rank == comm.rank else
                     np.flatnonzero(within(positions, boxes[rank], width, domain)) for rank in range(comm.size)]
        self.received = comm.alltoall([len(s) for s in self.send])
        self.count = int(sum(self.received))
        self.particles = None

    def gather(self, arrays: dict) -> dict:
        """The ghosts' rows of every array of `arrays` (the owned particles' numpy arrays)."""
        incoming = self.comm.alltoall([{name: values[s] for name, values in arrays.items()} for s in self.send])
        return {name: np.concatenate([part[name] for part in incoming]) for name in arrays}

    def refresh(self, stage: str) -> None:
        """Overwrite the ghosts' values of the arrays of `stage` (STAGES) with their owners'."""
        p = self.particles
        for name in STAGES[stage]:
            array = getattr(p, name)
            if array is None or len(array) == 0:
                continue
            values = array.numpy()
            incoming = self.comm.alltoall([values[s] for s in self.send])
            ghosts = np.concatenate(incoming)
            if len(ghosts):
                wp.copy(array, wp.array(ghosts, dtype=array.dtype, device=array.device), dest_offset=self.owned)
