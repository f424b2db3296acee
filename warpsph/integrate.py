"""Time integration: the variable-step leapfrog (A9), generalised Lax damping (A10) and the step (A12).

With the half-step velocity v^(n-1/2) and dt^n the step that led to x^n, one step is

    v^(n+1/2) = alpha v^(n-1/2) + (1 - alpha) v_s + (dt^n + dt^(n+1))/2 F^n     (A9), (A10)
    x^(n+1)   = x^n + dt^(n+1) v^(n+1/2)

with alpha = 1 for no damping and v_s the smoothed velocity (A11). The first step has dt^0 = 0,
a half kick. Fixed particles never move. A damping term -gamma v (Appendix b: to settle a star
before an encounter) is applied implicitly over the kick, v^(n+1/2) -> v^(n+1/2)/(1 + gamma dt_kick).

The step's clock lives on the device (Leapfrog.clock, one `Clock` struct, float64): the time t^n,
dt^n, dt^(n+1), the time to land on (an output time: dt^(n+1) is cut to reach it exactly), whether the clock has
landed there and waits, and the steps taken. dt^(n+1) from (A12) is chosen on the device too, so
that a step reads nothing back (warpsph.step_graph captures it whole); the host reads the clock
when it needs the time.
"""

from typing import Any

import numpy as np
import warp as wp

from .domain import OPEN
from .launch import launch


@wp.struct
class Clock:
    """The step's clock on the device (Leapfrog.clock holds one): t^n, dt^n, dt^(n+1), the time to
    land on, 1 while landed there and waiting (else 0), and the steps taken."""

    time: wp.float64
    dt_previous: wp.float64
    dt: wp.float64
    target: wp.float64
    waiting: wp.float64
    steps: wp.float64


@wp.func
def switched_alpha(alpha: Any, dt: Any, rate: Any, source: Any, alpha_min: Any, alpha_max: Any):
    """Morris & Monaghan (1997)'s d alpha/dt = -(alpha - alpha_min) rate + source (alpha_max - alpha)
    over dt, implicitly (stable for any dt)."""
    return (alpha + dt * (rate * alpha_min + source * alpha_max)) / (type(dt)(1.0) + dt * (rate + source))


@wp.func
def step_limit(v: Any, acc: Any, h: Any, c: Any):
    """(A12)'s s of one particle, min(h/|v|, sqrt(h/|F|), h/c) (terms with a zero denominator
    impose no limit; 1e300 if none does), in float64."""
    hi = wp.float64(h)
    s = wp.float64(1.0e300)
    speed = wp.float64(wp.length(v))
    force = wp.float64(wp.length(acc))
    cf = wp.float64(c)
    if speed > wp.float64(0.0):
        s = wp.min(s, hi / speed)
    if force > wp.float64(0.0):
        s = wp.min(s, wp.sqrt(hi / force))
    if cf > wp.float64(0.0):
        s = wp.min(s, hi / cf)
    return s


@wp.kernel
def kick_kernel(v: wp.array(dtype=Any), acc: wp.array(dtype=Any), vs: wp.array(dtype=Any),
                fixed: wp.array(dtype=wp.int32), alpha: Any, clock: wp.array(dtype=Clock), n_gas: int,
                damping: Any):
    i = wp.tid()
    if fixed[i] == 0 and clock[0].waiting == wp.float64(0.0):
        dt_kick = type(alpha)(wp.float64(0.5) * (clock[0].dt_previous + clock[0].dt))
        drag = type(alpha)(1.0) / (type(alpha)(1.0) + damping * dt_kick)
        if i < n_gas:
            v[i] = drag * (alpha * v[i] + (type(alpha)(1.0) - alpha) * vs[i] + dt_kick * acc[i])
        else:  # point masses: no Lax damping, there is no fluid to average over
            v[i] = drag * (v[i] + dt_kick * acc[i])


@wp.kernel
def kick_energy_kernel(u: wp.array(dtype=Any), du: wp.array(dtype=Any), alpha: wp.array(dtype=Any),
                       div_v: wp.array(dtype=Any), h: wp.array(dtype=Any), cs: wp.array(dtype=Any),
                       fixed: wp.array(dtype=wp.int32), clock: wp.array(dtype=Clock), switched: int, alpha_min: Any,
                       alpha_max: Any, decay: Any):
    """The adiabatic gas's u^(n+1/2) = u^(n-1/2) + (dt^n + dt^(n+1))/2 du^n, as v in (A9), and with
    Morris & Monaghan (1997)'s switch its alpha over dt^(n+1), implicitly (stable for any dt):
    d alpha/dt = -(alpha - alpha_min)/tau + S (alpha_max - alpha), 1/tau = decay c/h, S = max(-div v, 0)."""
    i = wp.tid()
    if fixed[i] == 0 and clock[0].waiting == wp.float64(0.0):
        u[i] = u[i] + type(alpha_min)(wp.float64(0.5) * (clock[0].dt_previous + clock[0].dt)) * du[i]
        if switched != 0:
            dt = type(alpha_min)(clock[0].dt)
            rate = decay * cs[i] / h[i]
            source = wp.max(-div_v[i], type(dt)(0.0))
            alpha[i] = switched_alpha(alpha[i], dt, rate, source, alpha_min, alpha_max)


@wp.kernel
def predict_kernel(v: wp.array(dtype=Any), acc: wp.array(dtype=Any), u: wp.array(dtype=Any),
                   du: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32), clock: wp.array(dtype=Clock),
                   v_predicted: wp.array(dtype=Any), u_predicted: wp.array(dtype=Any)):
    """The adiabatic gas's v and u at x^(n+1), predicted from the half step with the last rates:
    v^(n+1/2) + (dt^(n+1)/2) a^n and u^(n+1/2) + (dt^(n+1)/2) du^n (Springel 2005's predictor), for
    the EOS and the viscosity."""
    i = wp.tid()
    if clock[0].waiting == wp.float64(0.0):
        half = type(u[i])(wp.float64(0.5) * clock[0].dt)
        if fixed[i] == 0:
            v_predicted[i] = v[i] + half * acc[i]
            u_predicted[i] = u[i] + half * du[i]
        else:
            v_predicted[i] = v[i]
            u_predicted[i] = u[i]


@wp.kernel
def drift_kernel(x: wp.array(dtype=Any), v: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32),
                 clock: wp.array(dtype=Clock)):
    i = wp.tid()
    if fixed[i] == 0 and clock[0].waiting == wp.float64(0.0):
        x[i] = x[i] + type(v[i][0])(clock[0].dt) * v[i]


@wp.kernel
def time_step_kernel(v: wp.array(dtype=Any), acc: wp.array(dtype=Any), h: wp.array(dtype=Any),
                     cs: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32), s_min: wp.array(dtype=wp.float64)):
    """(A12): s = min_j (h/|v_j|, sqrt(h/|F_j|), h/c_j) over moving particles (terms with a zero
    denominator impose no limit)."""
    i = wp.tid()
    if fixed[i] == 0:
        wp.atomic_min(s_min, 0, step_limit(v[i], acc[i], h[i], cs[i]))


@wp.kernel
def choose_step_kernel(s_min: wp.array(dtype=wp.float64), courant: wp.float64, clock: wp.array(dtype=Clock)):
    """dt^(n+1) = lambda s (A12), cut to land on the target time; a clock already there waits."""
    gap = clock[0].target - clock[0].time
    clock[0].waiting = wp.float64(0.0)
    dt = courant * s_min[0]
    if gap <= wp.float64(0.0):
        clock[0].waiting = wp.float64(1.0)
        dt = wp.float64(0.0)
    elif dt >= gap:
        dt = gap
    clock[0].dt = dt


@wp.kernel
def finish_step_kernel(clock: wp.array(dtype=Clock)):
    """t^(n+1) (the target itself where the step lands on it), dt^(n+1) kept as the next dt^n."""
    if clock[0].waiting == wp.float64(0.0):
        if clock[0].dt >= clock[0].target - clock[0].time:
            clock[0].time = clock[0].target
        else:
            clock[0].time = clock[0].time + clock[0].dt
        clock[0].dt_previous = clock[0].dt
        clock[0].steps = clock[0].steps + wp.float64(1.0)


@wp.kernel
def finish_block_kernel(clock: wp.array(dtype=Clock), time: wp.float64):
    """The clock after a block of individual time steps (block_steps.py): at its end, synchronised
    (dt^n = 0: the velocities are v^n), one step more."""
    clock[0].time = time
    clock[0].dt_previous = wp.float64(0.0)
    clock[0].dt = wp.float64(0.0)
    clock[0].steps = clock[0].steps + wp.float64(1.0)


@wp.kernel
def set_target_kernel(clock: wp.array(dtype=Clock), target: wp.float64):
    clock[0].target = target


@wp.kernel
def set_step_kernel(clock: wp.array(dtype=Clock), dt: wp.float64):
    clock[0].dt = dt


class Leapfrog:
    """The integrator's state beyond the particles: the device clock (above).

    `step(alpha)` is the whole step on the device; `time`, `dt_previous` and `steps` are the
    clock as last read (`read()`)."""

    def __init__(self, particles, courant: float, dt_previous: float = 0.0, damping: float = 0.0,
                 time: float = 0.0, steps: int = 0, domain=OPEN, viscosity: dict | None = None):
        """`viscosity`: the [viscosity] section of an adiabatic gas (its switch), None otherwise."""
        self.particles = particles
        self.viscosity = viscosity
        self.domain = domain
        self.courant = courant
        self.damping = damping
        device = particles.device
        start = Clock()
        start.time, start.dt_previous, start.dt = wp.float64(time), wp.float64(dt_previous), wp.float64(0.0)
        start.target, start.waiting, start.steps = wp.float64(np.inf), wp.float64(0.0), wp.float64(steps)
        self.clock = wp.array([start], dtype=Clock, device=device)
        self._s_min = wp.zeros(1, dtype=wp.float64, device=device)
        # The domain split's global minimum of the (A12) bound (warpsph/parallel/reduce.py), applied
        # to the one-value device array before dt is chosen; None on one rank.
        self.reduce_step = None
        self.time, self.dt_previous, self.steps = float(time), float(dt_previous), int(steps)

    def read(self) -> None:
        """Copy the clock to the host (one read back)."""
        clock = self.clock.numpy()[0]
        self.time, self.dt_previous, self.steps = float(clock["time"]), float(clock["dt_previous"]), int(clock["steps"])

    def set_target(self, t_target: float) -> None:
        """The time the next steps land on (dt is cut to reach it, then the clock waits there)."""
        launch(set_target_kernel, dim=1, device=self.particles.device, inputs=[self.clock, wp.float64(t_target)])

    def set_step(self, dt: float) -> None:
        """Take dt^(n+1) = dt from the host instead of (A12) for the next kick and drift."""
        launch(set_step_kernel, dim=1, device=self.particles.device, inputs=[self.clock, wp.float64(dt)])

    def choose_step(self) -> None:
        """dt^(n+1) on the device: (A12), cut to land on the target (no read back)."""
        p = self.particles
        self._s_min.fill_(1.0e300)
        launch(time_step_kernel, dim=p.count, device=p.device,
               inputs=[p.velocity_half_step, p.acceleration, p.smoothing_length,
                       p.signal_speed if p.evolves_energy else p.sound_speed, p.fixed, self._s_min])
        if self.reduce_step is not None:
            self.reduce_step(self._s_min)
        launch(choose_step_kernel, dim=1, device=p.device, inputs=[self._s_min, wp.float64(self.courant), self.clock])

    def kick(self, alpha: float) -> None:
        """v^(n+1/2) from v^(n-1/2) over (dt^n + dt^(n+1))/2, damping alpha < 1 blending in the
        smoothed velocity."""
        p = self.particles
        launch(kick_kernel, dim=p.count, device=p.device,
               inputs=[p.velocity_half_step, p.acceleration,
                       p.smoothed_velocity if alpha < 1.0 else p.velocity_half_step, p.fixed,
                       p.scalar(alpha), self.clock, p.gas_count, p.scalar(self.damping)])
        if p.evolves_energy:
            v, s = self.viscosity, p.scalar
            launch(kick_energy_kernel, dim=p.gas_count, device=p.device,
                   inputs=[p.internal_energy_half_step, p.du_dt, p.alpha, p.div_v, p.smoothing_length, p.sound_speed,
                           p.fixed, self.clock, int(v["type"] != "none" and v["switch"] != "constant"),
                           s(v["alpha_min"]), s(v["alpha_max"]), s(v["decay"])])

    def drift(self) -> None:
        """x^(n+1) = x^n + dt^(n+1) v^(n+1/2), wrapped into the box on the domain's periodic axes."""
        p = self.particles
        if p.evolves_energy:  # before the drift: a^n and du^n are still the last step's
            launch(predict_kernel, dim=p.gas_count, device=p.device,
                   inputs=[p.velocity_half_step, p.acceleration, p.internal_energy_half_step, p.du_dt, p.fixed,
                           self.clock, p.velocity_predicted, p.internal_energy_predicted])
        launch(drift_kernel, dim=p.count, device=p.device, inputs=[p.position, p.velocity_half_step, p.fixed,
                                                                   self.clock])
        self.domain.wrap(p.position)

    def finish(self) -> None:
        """Advance the clock past the step just drifted."""
        launch(finish_step_kernel, dim=1, device=self.particles.device, inputs=[self.clock])

    def finish_block(self, time: float) -> None:
        """The clock at the end of a block of individual time steps, ending at `time` (read back)."""
        launch(finish_block_kernel, dim=1, device=self.particles.device, inputs=[self.clock, wp.float64(time)])
        self.read()

    def step(self, alpha: float, before_drift=None) -> None:
        """One whole step on the device, no read back: dt^(n+1), kick, `before_drift()` if given
        (the (A5) h update), drift, clock."""
        self.choose_step()
        self.kick(alpha)
        if before_drift is not None:
            before_drift()
        self.drift()
        self.finish()
