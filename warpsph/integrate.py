"""Time integration: the variable-step leapfrog (A9), generalised Lax damping (A10) and the step (A12).

With the half-step velocity v^(n-1/2) and dt^n the step that led to x^n, one step is

    v^(n+1/2) = alpha v^(n-1/2) + (1 - alpha) v_s + (dt^n + dt^(n+1))/2 F^n     (A9), (A10)
    x^(n+1)   = x^n + dt^(n+1) v^(n+1/2)

with alpha = 1 for no damping and v_s the smoothed velocity (A11). The first step has dt^0 = 0,
a half kick. Fixed particles never move. A damping term -gamma v (Appendix b: to settle a star
before an encounter) is applied implicitly over the kick, v^(n+1/2) -> v^(n+1/2)/(1 + gamma dt_kick).
"""

from typing import Any

import warp as wp

from .launch import launch


@wp.kernel
def kick_kernel(v: wp.array(dtype=Any), acc: wp.array(dtype=Any), vs: wp.array(dtype=Any),
                fixed: wp.array(dtype=wp.int32), alpha: Any, dt_kick: Any, n_gas: int, damping: Any):
    i = wp.tid()
    if fixed[i] == 0:
        drag = type(alpha)(1.0) / (type(alpha)(1.0) + damping * dt_kick)
        if i < n_gas:
            v[i] = drag * (alpha * v[i] + (type(alpha)(1.0) - alpha) * vs[i] + dt_kick * acc[i])
        else:  # point masses: no Lax damping, there is no fluid to average over
            v[i] = drag * (v[i] + dt_kick * acc[i])


@wp.kernel
def drift_kernel(x: wp.array(dtype=Any), v: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32), dt: Any):
    i = wp.tid()
    if fixed[i] == 0:
        x[i] = x[i] + dt * v[i]


@wp.kernel
def time_step_kernel(v: wp.array(dtype=Any), acc: wp.array(dtype=Any), h: wp.array(dtype=Any),
                     cs: wp.array(dtype=Any), fixed: wp.array(dtype=wp.int32), s_min: wp.array(dtype=wp.float64)):
    """(A12): s = min_j (h/|v_j|, sqrt(h/|F_j|), h/c_j) over moving particles (terms with a zero
    denominator impose no limit)."""
    i = wp.tid()
    if fixed[i] == 0:
        hi = wp.float64(h[i])
        s = wp.float64(1.0e300)
        speed = wp.float64(wp.length(v[i]))
        force = wp.float64(wp.length(acc[i]))
        c = wp.float64(cs[i])
        if speed > wp.float64(0.0):
            s = wp.min(s, hi / speed)
        if force > wp.float64(0.0):
            s = wp.min(s, wp.sqrt(hi / force))
        if c > wp.float64(0.0):
            s = wp.min(s, hi / c)
        wp.atomic_min(s_min, 0, s)


class Leapfrog:
    """The integrator's state beyond the particles: the previous step dt^n."""

    def __init__(self, particles, courant: float, dt_previous: float = 0.0, damping: float = 0.0):
        self.particles = particles
        self.courant = courant
        self.damping = damping
        self.dt_previous = dt_previous
        self._s_min = wp.zeros(1, dtype=wp.float64, device=particles.device)

    def stable_step(self) -> float:
        """lambda * s from (A12), at the present velocities, forces and sound speeds."""
        p = self.particles
        self._s_min.fill_(1.0e300)
        launch(time_step_kernel, dim=p.count, device=p.device,
               inputs=[p.velocity_half_step, p.acceleration, p.smoothing_length, p.sound_speed, p.fixed,
                       self._s_min])
        return self.courant * float(self._s_min.numpy()[0])

    def kick(self, dt: float, alpha: float) -> None:
        """v^(n+1/2) from v^(n-1/2), with damping alpha < 1 blending in the smoothed velocity."""
        p = self.particles
        launch(kick_kernel, dim=p.count, device=p.device,
               inputs=[p.velocity_half_step, p.acceleration,
                       p.smoothed_velocity if alpha < 1.0 else p.velocity_half_step, p.fixed,
                       p.scalar(alpha), p.scalar(0.5 * (self.dt_previous + dt)), p.gas_count,
                       p.scalar(self.damping)])

    def drift(self, dt: float) -> None:
        p = self.particles
        launch(drift_kernel, dim=p.count, device=p.device, inputs=[p.position, p.velocity_half_step, p.fixed,
                                                                   p.scalar(dt)])
        self.dt_previous = dt
