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

A refresh is one MPI_Alltoallv an array: the rows each rank sends are packed on the device
(a gather over the sent rows, in receiving rank order) and the received rows land in the ghosts'
slots (after the owned particles, in sending rank order), with no pickling and no Python loop over
ranks. The buffers MPI reads and writes (`buffers`):
- "host" (the default): host memory. On the CPU device those are the particle arrays themselves
  (numpy views, no copy); on a GPU, pinned (page-locked) host buffers, one pair a dtype, kept for
  the selection's life: a device-to-host copy of the packed rows, MPI, a host-to-device copy.
- "device": the device arrays handed to MPI as they are (their __cuda_array_interface__), for an
  MPI built CUDA-aware; with any other MPI this crashes in the library, so it is never the default.
The first selection (`gather`, at each re-share) sends every array at once through pickled
alltoall: it runs once every sort_interval steps.
"""

import numpy as np
import warp as wp

from ..domain import OPEN
from ..state import gather_rows

REGION_LEVEL = 5  # the Morton cells of the regions' boxes: 2^(3 x 5) at most in 3D, 2^5 in 1D
PREDICTED = ("velocity_predicted", "internal_energy_predicted", "alpha")  # the adiabatic gas's (else empty)
STAGES = {"h": ("smoothing_length", "density", "omega", "zeta", *PREDICTED), "density": ("density", *PREDICTED),
          "gradient": ("div_v", "curl_v"), "forces": ("acceleration", "smoothed_velocity")}
BUFFERS = ("host", "device")  # what MPI reads and writes in a refresh (module docstring)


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

    def __init__(self, comm, positions: np.ndarray, keys: np.ndarray, width: float, domain=OPEN,
                 buffers: str = "host"):
        """Select the ghosts of the owned `positions` (with their Morton keys) for halo `width`;
        `buffers` (BUFFERS) what the refreshes hand to MPI."""
        self.comm, self.width, self.buffers = comm, width, buffers
        self.owned = len(positions)
        boxes = comm.allgather(region_boxes(positions, keys))
        self.send = [np.zeros(0, np.int64) if rank == comm.rank else
                     np.flatnonzero(within(positions, boxes[rank], width, domain)) for rank in range(comm.size)]
        self.received = comm.alltoall([len(s) for s in self.send])
        self.count = int(sum(self.received))
        self.particles = None
        self._rows = None  # the sent rows on the particles' device, in receiving rank order
        self._staged = {}  # on a GPU with buffers "host": pinned (send, receive) host buffers by dtype

    def gather(self, arrays: dict) -> dict:
        """The ghosts' rows of every array of `arrays` (the owned particles' numpy arrays)."""
        incoming = self.comm.alltoall([{name: values[s] for name, values in arrays.items()} for s in self.send])
        return {name: np.concatenate([part[name] for part in incoming]) for name in arrays}

    def refresh(self, stage: str) -> None:
        """Overwrite the ghosts' values of the arrays of `stage` (STAGES) with their owners'."""
        for name in STAGES[stage]:
            array = getattr(self.particles, name)
            if array is not None and len(array) > 0:
                self.exchange(array)

    def exchange(self, array: wp.array) -> None:
        """Overwrite the ghosts' rows of `array` (owned rows first, then the ghosts) with their
        owners' rows: one Alltoallv through the buffers of `self.buffers`."""
        if self._rows is None:
            self._rows = wp.array(np.concatenate(self.send).astype(np.int32), dtype=wp.int32, device=array.device)
        packed = wp.empty(len(self._rows), dtype=array.dtype, device=array.device)
        if len(self._rows):
            gather_rows(array, self._rows, packed)
        ghosts = (array[self.owned: self.owned + self.count] if self.count else  # Warp has no empty slice
                  wp.empty(0, dtype=array.dtype, device=array.device))
        scalars = wp.types.type_size(array.dtype)  # MPI counts scalars: a vector row is `scalars` of them
        sent = scalars * np.array([len(s) for s in self.send])
        received = scalars * np.array(self.received)
        layout = lambda counts: (counts, np.concatenate([[0], np.cumsum(counts)[:-1]]))
        send_buffer, receive_buffer, back = self._buffers(packed, ghosts)
        self.comm.Alltoallv([send_buffer, layout(sent)], [receive_buffer, layout(received)])
        if back is not None and self.count:
            wp.copy(ghosts, back)

    def _buffers(self, packed: wp.array, ghosts: wp.array) -> tuple:
        """What MPI reads (the packed rows) and writes (the ghosts' rows) in one exchange, and the
        host buffer to copy into the ghosts afterwards (None where MPI wrote them in place)."""
        device = packed.device
        if device.is_cpu:
            return packed.numpy().reshape(-1), ghosts.numpy().reshape(-1), None
        if self.buffers == "device":
            wp.synchronize_device(device)
            return packed, ghosts, None
        send_host, receive_host = self._pinned(packed.dtype, len(packed))
        wp.copy(send_host, packed)
        wp.synchronize_device(device)
        return send_host.numpy().reshape(-1), receive_host.numpy().reshape(-1), receive_host

    def _pinned(self, dtype, sent: int) -> tuple:
        """The pinned host buffers (sent rows, received rows) for arrays of `dtype`, made once."""
        if dtype not in self._staged:
            self._staged[dtype] = (wp.empty(sent, dtype=dtype, device="cpu", pinned=True),
                                   wp.empty(self.count, dtype=dtype, device="cpu", pinned=True))
        return self._staged[dtype]
