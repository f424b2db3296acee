"""Deterministic sums of per-particle quantities, in two fixed-order levels on the device.

A kernel that sums C quantities over n particles takes `parts` (C x T, T = ColumnSums.threads)
and lets thread t add particles t, t + T, t + 2T, ... (neighbouring threads read neighbouring
particles) into parts[:, t]; `totals()` folds the T columns to FOLDED on the device in a fixed
order and adds those on the host. The result depends only on the inputs (restarts repeat runs bit
for bit), costs one read back of C x FOLDED values, and needs no per-particle scratch.
"""

import warp as wp

from .launch import launch

MAX_THREADS = 1 << 18  # one particle per thread up to this N; a GPU stays busy beyond it
FOLDED = 128


@wp.kernel
def fold_kernel(parts: wp.array2d(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    """out[c, t] = sum over j = t, t + T, ... of parts[c, j] (T = out's columns)."""
    c, t = wp.tid()
    total = wp.float64(0.0)
    for j in range(t, parts.shape[1], out.shape[1]):
        total += parts[c, j]
    out[c, t] = total


class ColumnSums:
    """Scratch and fold for C sums over n particles on one device."""

    def __init__(self, columns: int, n: int, device):
        self.threads = max(1, min(MAX_THREADS, n))
        self.parts = wp.zeros((columns, self.threads), dtype=wp.float64, device=device)
        self.folded = wp.zeros((columns, min(FOLDED, self.threads)), dtype=wp.float64, device=device)
        self.device = device

    def fold(self) -> None:
        """Fold `parts` to `folded` on the device, after a kernel has filled them."""
        launch(fold_kernel, dim=self.folded.shape, device=self.device, inputs=[self.parts, self.folded])

    def totals(self):
        """The C sums (numpy float64), after a kernel has filled `parts`."""
        self.fold()
        return self.folded.numpy().sum(axis=1)
