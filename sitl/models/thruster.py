"""One MEDUSA thruster: command shaping, transport delay, first-order lag, thrust curve.

Chain (report section 3.1.2; ISR farol ``sim.yaml`` / ``AUV.cpp``): saturation +-100 %, dead-zone
(|x| < 8.6 % -> 0), integer-percent quantisation, pure transport delay 0.345 s, first-order lag
K0/(s + K0) with K0 = 7.2115 rad/s (eq. 21), RPM = 45 x %, thrust = 1.77778e-6 x RPM x |RPM| [N]
(eq. 22, 4/1500^2 = 1.77778e-6).

The delay and the lag are discretised exactly for a command held over each physics step, also
when the delay is not a whole number of steps (0.345 s = 34.5 steps of 10 ms): the delayed
command switches part-way through a step, so each step is two exact first-order segments. The
thrust applied over a step comes from the exact mean of the lag output over that step, so that
holding it constant (zero-order hold in the integrator) adds no half-step delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.paramfile import ParamError


@dataclass(frozen=True)
class ThrusterParams:
    max_pct: float  # saturation of the normalised command [%]
    dead_zone_pct: float  # |command| below this gives no thrust [%]
    quantum_pct: float  # command resolution [%]; 0 = continuous
    delay_s: float  # pure transport delay [s]
    pole_radps: float  # first-order lag pole K0 [rad/s]
    rpm_per_pct: float  # propeller speed per percent [RPM/%]
    thrust_coeff_n_per_rpm2: float  # thrust = coeff * RPM * |RPM| [N/RPM^2]

    def __post_init__(self) -> None:
        positive = ("max_pct", "pole_radps", "rpm_per_pct", "thrust_coeff_n_per_rpm2")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ParamError(f"thruster.{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("dead_zone_pct", "quantum_pct", "delay_s"):
            if getattr(self, name) < 0.0:
                raise ParamError(f"thruster.{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.dead_zone_pct >= self.max_pct:
            raise ParamError(
                f"thruster.dead_zone_pct: must be below max_pct ({self.max_pct}), got {self.dead_zone_pct!r}"
            )

    @property
    def max_thrust_n(self) -> float:
        """Thrust at full command [N] (36 N for MEDUSA)."""
        rpm = self.rpm_per_pct * self.max_pct
        return self.thrust_coeff_n_per_rpm2 * rpm * rpm


def shape_command(params: ThrusterParams, command_pct: float) -> float:
    """Saturation, dead-zone, quantisation of a commanded percentage; non-finite input gives 0."""
    if not math.isfinite(command_pct):
        return 0.0
    x = min(max(command_pct, -params.max_pct), params.max_pct)
    mag = abs(x)
    if mag < params.dead_zone_pct:
        return 0.0
    q = params.quantum_pct
    if q > 0.0:
        # Round half away from zero, symmetric for port and starboard (Python's round() is not).
        mag = min(math.floor(mag / q + 0.5) * q, params.max_pct)
    return math.copysign(mag, x)


def thrust_n(params: ThrusterParams, delivered_pct: float) -> float:
    """Thrust [N] for a delivered percentage: RPM = k x %, F = c RPM |RPM| (eq. 22)."""
    rpm = params.rpm_per_pct * delivered_pct
    return params.thrust_coeff_n_per_rpm2 * rpm * abs(rpm)


class Thruster:
    """The chain of one thruster, advanced one physics step of ``dt_s`` at a time."""

    def __init__(self, params: ThrusterParams, dt_s: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"physics_dt_s must be a finite time > 0 s, got {dt_s!r}")
        self.params = params
        self.dt_s = dt_s
        whole = math.floor(params.delay_s / dt_s + 1e-9)
        frac_s = params.delay_s - whole * dt_s
        if frac_s < 1e-9 * dt_s:
            frac_s = 0.0
        self._whole = whole
        p = params.pole_radps
        # Segment 1 (length frac_s) still sees the older command u[k-whole-1]; segment 2 sees u[k-whole].
        self._t1 = frac_s
        self._t2 = dt_s - frac_s
        self._a1 = math.exp(-p * self._t1)
        self._a2 = math.exp(-p * self._t2)
        # Mean over a segment of length t starting at y0 with input u: u + (y0 - u) * g.
        self._g1 = (1.0 - self._a1) / (p * self._t1) if self._t1 > 0.0 else 1.0
        self._g2 = (1.0 - self._a2) / (p * self._t2)
        self._buf = [0.0] * (whole + 2)
        self._pos = 0
        self.command_pct = 0.0  # shaped command entering the delay line
        self.output_pct = 0.0  # lag output now [%]
        self.mean_pct = 0.0  # mean lag output over the last step [%]
        self.thrust_n = 0.0  # thrust held over the last step [N]

    def reset(self) -> None:
        self._buf = [0.0] * len(self._buf)
        self._pos = 0
        self.command_pct = self.output_pct = self.mean_pct = self.thrust_n = 0.0

    def step(self, command_pct: float) -> float:
        """Advance one step with ``command_pct`` held; returns the thrust over the step [N]."""
        shaped = shape_command(self.params, command_pct)
        self.command_pct = shaped
        buf = self._buf
        n = len(buf)
        buf[self._pos] = shaped
        u_new = buf[(self._pos - self._whole) % n]
        u_old = buf[(self._pos - self._whole - 1) % n]
        self._pos = (self._pos + 1) % n
        y0 = self.output_pct
        y1 = u_old + (y0 - u_old) * self._a1
        mean1 = u_old + (y0 - u_old) * self._g1
        y2 = u_new + (y1 - u_new) * self._a2
        mean2 = u_new + (y1 - u_new) * self._g2
        self.output_pct = y2
        self.mean_pct = (self._t1 * mean1 + self._t2 * mean2) / self.dt_s
        self.thrust_n = thrust_n(self.params, self.mean_pct)
        return self.thrust_n
