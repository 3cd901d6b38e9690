"""Quadcopter rotors: speed limits and an optional first-order motor lag.

The report has no experimental motor model for the quadcopter (section 4.3.6), only the speed
limit; the lag is an option (off in ``quad-cole2018``) for studying its effect. It is advanced with
the exact solution of the first-order ODE over each step, so it is stable for any time constant
and step; the body sees the mean of the speeds at the start and end of the step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def clamp_speed(w_radps: float, w_min: float, w_max: float) -> float:
    """Limit one rotor speed to [w_min, w_max]; a non-finite command stops the rotor."""
    if not math.isfinite(w_radps):
        return w_min
    return min(max(w_radps, w_min), w_max)


class Rotors:
    """Four rotor speeds [w1..w4] rad/s following commanded speeds."""

    def __init__(
        self, w_min_radps: float, w_max_radps: float, *, lag: bool, time_constant_s: float, dt_s: float
    ) -> None:
        self.w_min = w_min_radps
        self.w_max = w_max_radps
        self.lag = lag
        # Exact discretisation of dw/dt = (w_cmd - w)/tau over dt.
        self._decay = math.exp(-dt_s / time_constant_s) if lag else 0.0
        self.speeds_radps = [w_min_radps] * 4
        self._mean = [w_min_radps] * 4

    def reset(self, speeds_radps: Sequence[float]) -> None:
        for i in range(4):
            w = clamp_speed(float(speeds_radps[i]), self.w_min, self.w_max)
            self.speeds_radps[i] = w
            self._mean[i] = w

    def advance(self, commands_radps: Sequence[float]) -> list[float]:
        """Advance one step; returns the speeds the body sees over this step (held, ZOH)."""
        speeds, mean, a = self.speeds_radps, self._mean, self._decay
        for i in range(4):
            cmd = clamp_speed(float(commands_radps[i]), self.w_min, self.w_max)
            if self.lag:
                old = speeds[i]
                new = cmd + (old - cmd) * a
                speeds[i] = new
                mean[i] = 0.5 * (old + new)
            else:
                speeds[i] = cmd
                mean[i] = cmd
        return mean
