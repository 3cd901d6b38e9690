"""The water current: a mean (SIM_TIDE_SPEED from SIM_TIDE_DIR, ArduPilot's tide) plus a slow variation.

The variation is a first-order Gauss-Markov process per horizontal axis (north, east), sampled exactly:

    c+ = a c + sigma sqrt(1 - a^2) n,   a = exp(-dt / T)                                         (C1)

with sigma = SIM_CURR_VAR and T = SIM_CURR_TC (ours; ArduPilot's tide is constant). Its one-sided PSD
is 2 sigma^2 T / (1 + (w T)^2) / pi per axis: tidal and wind-driven currents change over minutes to hours,
so T of minutes makes the current drift slowly under a mission, not jitter. The hull model treats the
current as constant over a step (quasi-steady: the variation is slow beside the hull's time constants).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.environment.params import EnvironmentSettings


class CurrentField:
    """The current [m/s] north and east, one sample per physics step."""

    def __init__(self, settings: EnvironmentSettings, dt_s: float, rng: np.random.Generator) -> None:
        self.dt_s = dt_s
        self._rng = rng
        self.settings = settings
        n = rng.standard_normal(2)
        sigma = settings.current_var_mps
        self._var = [float(sigma * n[0]), float(sigma * n[1])]  # stationary from the start
        self._buf: list[float] = []
        self._k = 0
        self.configure(settings)

    def configure(self, settings: EnvironmentSettings) -> None:
        self.settings = settings
        self._a = math.exp(-self.dt_s / settings.current_tc_s)
        self._b = settings.current_var_mps * math.sqrt(1.0 - self._a * self._a)

    def _normal(self) -> float:
        if self._k >= len(self._buf):
            self._buf = self._rng.standard_normal(4096).tolist()
            self._k = 0
        value = self._buf[self._k]
        self._k += 1
        return value

    def mean_ne_mps(self) -> tuple[float, float]:
        s = self.settings
        to = s.tide_from_rad + math.pi  # ArduPilot's tide: the direction it comes from
        return s.tide_speed_mps * math.cos(to), s.tide_speed_mps * math.sin(to)

    def step(self) -> tuple[float, float]:
        """The current over the next step: mean plus (C1)."""
        mn, me = self.mean_ne_mps()
        if self._b > 0.0:
            self._var[0] = self._a * self._var[0] + self._b * self._normal()
            self._var[1] = self._a * self._var[1] + self._b * self._normal()
        elif self.settings.current_var_mps == 0.0:
            self._var[0] = self._var[1] = 0.0
        return mn + self._var[0], me + self._var[1]
