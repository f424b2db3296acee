"""A run's progress on stderr, drawn by tqdm: simulated time, ETA, steps per second and dt.

On a terminal tqdm redraws one line in place; when stderr is not a terminal (a CI log, a file)
the same line is written as plain text, without carriage returns, at every tenth of the run.
Stages that take wall time without steps (loading the kernels, drawing the figure) get a line of
their own.
"""

import sys
import time

from tqdm import tqdm

BAR_FORMAT = "{l_bar}{bar}| t = {n:.4g}/{total:.4g} [{elapsed}<{remaining}{postfix}]"


class Progress:
    """Progress of one run toward `total`, its end time in the scene's units; silent unless `enabled`."""

    def __init__(self, total: float, enabled: bool, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.bar = None  # drawn from the first state on, after the kernels loaded
        self.last_tenth = -1
        self.first_step, self.start = None, None  # the step count and clock when the first step began

    def note(self, text: str) -> None:
        """A line of its own (above the bar on a terminal)."""
        if self.enabled:
            tqdm.write(f"warpsph: {text}", file=self.stream)

    def update(self, t: float, step: int, dt: float) -> None:
        """The run is at time `t` (scene units) after `step` steps, its last step `dt` long."""
        if not self.enabled:
            return
        if self.first_step is None:  # the ETA counts from the first state, after the kernels loaded
            self.first_step, self.start = step, time.monotonic()
            self.bar = tqdm(total=self.total, file=self.stream, bar_format=BAR_FORMAT, dynamic_ncols=True,
                            disable=not self.tty)
        elapsed = time.monotonic() - self.start
        rate = (step - self.first_step) / elapsed if elapsed > 0 else 0.0
        postfix = f"step {step}, {rate:.3g} steps/s, dt = {dt:.3g}"
        t = min(t, self.total)
        if self.tty:
            self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(t - self.bar.n)
        elif int(10 * t / self.total) > self.last_tenth:
            self.last_tenth = int(10 * t / self.total)
            self.stream.write(tqdm.format_meter(t, self.total, elapsed, bar_format=BAR_FORMAT, ncols=100, ascii=True,
                                                postfix=postfix) + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
