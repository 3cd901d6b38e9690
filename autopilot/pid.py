"""One PID for every inner loop: derivative on the measurement, conditional-integration
anti-windup, output limits and optional angle wrapping (report eq. 52-53)."""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class PidGains:
    """Gains and limits of one loop. ``kd`` multiplies minus the measurement's rate, so it is
    positive for a damping term (the report writes the same term with a negative K_D)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    out_min: float = -math.inf
    out_max: float = math.inf
    # Integral contribution (ki * integral) is also clamped to this magnitude.
    i_limit: float = math.inf
    # Integrate only while |error| is below this (the report's KI_lim); inf = always.
    i_zone: float = math.inf
    # First-order filter time constant on the derivative of the measurement [s]; 0 = none.
    d_filter_s: float = 0.0


class Pid:
    """u = kp*e + ki*int(e) - kd*d(measurement)/dt, clamped to [out_min, out_max].

    Conditional integration: the integral does not grow while the output is saturated in the
    direction the error pushes it, so it recovers at once when the error changes sign.
    """

    def __init__(self, gains: PidGains, *, wrap: bool = False) -> None:
        self.gains = gains
        self.wrap = wrap
        self.integral = 0.0
        self._last_meas: float | None = None
        self._d_meas = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self._last_meas = None
        self._d_meas = 0.0

    def update(
        self,
        setpoint: float,
        measurement: float,
        dt_s: float,
        *,
        measurement_rate: float | None = None,
        feedforward: float = 0.0,
    ) -> float:
        """One control step. Pass ``measurement_rate`` when a sensor measures it (a gyro, say);
        otherwise it is differenced from successive measurements."""
        g = self.gains
        error = setpoint - measurement
        if self.wrap:
            error = wrap_pi(error)
        if measurement_rate is None:
            if self._last_meas is None or dt_s <= 0.0:
                rate = 0.0
            else:
                delta = measurement - self._last_meas
                rate = (wrap_pi(delta) if self.wrap else delta) / dt_s
            if g.d_filter_s > 0.0 and self._last_meas is not None:
                a = dt_s / (g.d_filter_s + dt_s)
                self._d_meas += a * (rate - self._d_meas)
                rate = self._d_meas
            else:
                self._d_meas = rate
        else:
            rate = measurement_rate
        self._last_meas = measurement

        p_term = g.kp * error
        d_term = -g.kd * rate
        i_term = g.ki * self.integral
        unsat = p_term + i_term + d_term + feedforward
        saturated_high = unsat >= g.out_max and error > 0.0
        saturated_low = unsat <= g.out_min and error < 0.0
        if g.ki != 0.0 and abs(error) < g.i_zone and not (saturated_high or saturated_low):
            self.integral += error * dt_s
            if math.isfinite(g.i_limit):
                lim = g.i_limit / abs(g.ki)
                self.integral = min(max(self.integral, -lim), lim)
            i_term = g.ki * self.integral
        out = p_term + i_term + d_term + feedforward
        return min(max(out, g.out_min), g.out_max)
