"""The step captured once as a graph and replayed: a CUDA graph on a GPU (Warp replays the same
capture on the CPU), so that a step costs one launch from Python and no read back.

One replay is the step from x^n to x^(n+1) and what the next one needs at x^(n+1):

    dt^(n+1) (A12), kick (A9)/(A10), drift   (warpsph.integrate, dt chosen on the device)
    -> grid, density, pressure, force, gravity (direct sum), smoothed velocity
    -> the diagnostics' sums at x^(n+1), kept in row n+1 - first_step of `rows`, with t and dt^n.

The host replays a block of steps, then reads the clock and the block's rows (the log's lines)
at once. A step that lands on the target time (an output time) leaves the clock waiting there:
replays after it change nothing (the forces and sums at the landed state are recomputed alike), so
a block may overrun a landing. Only a step whose shape never changes can be captured: no h or tree
bounds read back (`graph_blocker`).
"""

import warp as wp

from .integrate import Clock
from .launch import launch


@wp.kernel
def keep_row_kernel(folded: wp.array2d(dtype=wp.float64), clock: wp.array(dtype=Clock),
                    first_step: wp.array(dtype=wp.float64), rows: wp.array3d(dtype=wp.float64),
                    times: wp.array2d(dtype=wp.float64)):
    """Copy the folded diagnostics of the present step into its row of the block."""
    c, t = wp.tid()
    row = int(clock[0].steps - first_step[0])
    rows[row, c, t] = folded[c, t]
    if c == 0 and t == 0:
        times[row, 0] = clock[0].time
        times[row, 1] = clock[0].dt_previous


def graph_blocker(code: dict) -> str | None:
    """Why this configuration's step cannot be captured (None: it can)."""
    rule = code["smoothing_length"]["rule"]
    if rule != "fixed":
        return f"smoothing_length.rule '{rule}' sets h on the host each step (only 'fixed' can be captured)"
    if code["gravity"]["enabled"] and code["gravity"]["method"] == "tree":
        return "gravity.method 'tree' reads its bounds back at each build (only 'direct' can be captured)"
    if code["sinks"]["accretion_radius"] > 0.0:
        return "sinks take in gas on the host after each step"
    return None


class StepGraph:
    """The captured Step (step.py), with room for the rows of `block` steps."""

    def __init__(self, step, block: int):
        self.step = step
        self.block = block
        device = step.particles.device
        folded = step.diagnostics.folded
        self.rows = wp.zeros((block, *folded.shape), dtype=wp.float64, device=device)
        self.times = wp.zeros((block, 2), dtype=wp.float64, device=device)
        self.first_step = wp.zeros(1, dtype=wp.float64, device=device)
        self.graph = None

    def _body(self) -> None:
        step = self.step
        step.leapfrog()
        step.forces()
        step.diagnostics.sum_on_device(step.integrator.clock)
        folded = step.diagnostics.folded
        launch(keep_row_kernel, dim=folded.shape, device=step.particles.device,
               inputs=[folded, step.integrator.clock, self.first_step, self.rows, self.times])

    def replay(self, steps: int):
        """Take up to `steps` steps from the present state (fewer if the clock lands and waits);
        return the rows read back: (step, time, dt^n, folded diagnostics) of each new state."""
        it = self.step.integrator
        start = it.steps
        self.first_step.fill_(start + 1)
        if self.graph is None:
            wp.load_module(module=__name__, device=self.step.particles.device)
            with wp.ScopedCapture(device=self.step.particles.device) as capture:
                self._body()
            self.graph = capture.graph
        for _ in range(steps):
            wp.capture_launch(self.graph)
        it.read()
        count = it.steps - start
        rows, times = self.rows.numpy()[:count], self.times.numpy()[:count]
        return [(start + 1 + k, float(times[k, 0]), float(times[k, 1]), rows[k]) for k in range(count)]
