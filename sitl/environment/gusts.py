"""Random discrete gusts for the quadcopter: MIL-F-8785C's "1-cosine" gust, arriving at random.

One gust is a pulse along the mean wind (docs/environment.md, "Gusts"):

    v(x) = (V_m / 2) (1 - cos(pi x / d_m)),   0 <= x <= 2 d_m                                      (G1)

the MIL-F-8785C discrete gust (its 1-cosine shape, built up over the gust length d_m), carried past the
vehicle by the mean wind as a frozen pattern, so x = V t with V the mean wind speed (at least 1 m/s, as the
Dryden filters take it): a gust lasts 2 d_m / V and peaks at V_m at its middle. Gusts start as a Poisson
process of SIM_GUST_RATE per minute, one at a time (a gust arriving while one is blowing waits for it to
end, which thins the rate a little: measured, not assumed, in the tests); each peaks at SIM_GUST_SPD.
ArduPilot SITL has no discrete gust (its SIM_WIND_TURB is continuous turbulence), so the names are ours.
"""

from __future__ import annotations

import math

import numpy as np

MIN_CARRY_SPEED_MPS = 1.0  # the frozen pattern moves past at least this fast (as the Dryden filters)


def one_minus_cosine_mps(x_m: float, peak_mps: float, length_m: float) -> float:
    """(G1): the gust speed at ``x_m`` into a gust of peak ``peak_mps`` and build-up length ``length_m``."""
    if x_m <= 0.0 or x_m >= 2.0 * length_m:
        return 0.0
    return 0.5 * peak_mps * (1.0 - math.cos(math.pi * x_m / length_m))


class GustTrain:
    """Gusts of peak ``peak_mps`` and length ``length_m`` at ``rate_per_min`` (Poisson), sampled every
    ``dt_s`` from their own generator (switching gusts on changes no other disturbance)."""

    def __init__(self, peak_mps: float, length_m: float, rate_per_min: float, dt_s: float,
                 rng: np.random.Generator) -> None:
        self.dt_s = dt_s
        self._rng = rng
        self.configure(peak_mps, length_m, rate_per_min)
        self._x_m: float | None = None  # distance into the gust blowing now (None: calm between gusts)
        self.started = 0  # gusts so far (the tests count them)

    def configure(self, peak_mps: float, length_m: float, rate_per_min: float) -> None:
        self.peak_mps, self.length_m = peak_mps, length_m
        self._p_start = 1.0 - math.exp(-rate_per_min / 60.0 * self.dt_s)  # a Poisson arrival within a step

    def step(self, carry_mps: float) -> float:
        """The gust speed [m/s] along the mean wind over the next step; ``carry_mps`` the mean wind speed."""
        draw = self._rng.random()  # one draw every step whatever happens: the sequence never shifts
        if self._x_m is None:
            if self.peak_mps <= 0.0 or draw >= self._p_start:
                return 0.0
            self._x_m = 0.0
            self.started += 1
        self._x_m += max(carry_mps, MIN_CARRY_SPEED_MPS) * self.dt_s
        v = one_minus_cosine_mps(self._x_m, self.peak_mps, self.length_m)
        if self._x_m >= 2.0 * self.length_m:
            self._x_m = None
        return v
