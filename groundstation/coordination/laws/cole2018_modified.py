"""The report's modified coordination law, eq. 75: eq. 74's term - K_D d(eps)/dt - K_I int eps.

The derivative is a first-order filtered difference (time constant ``derivative_filter_s``; 0 = plain
backward difference); the first sample after a gap only primes it, so re-entry gives no spike. The
integral is clamped so that K_I |int eps| <= ``integral_limit_mps`` and does not grow while the output
is at its limit in the direction eps pushes it (conditional integration). With nobody to coordinate
with, both memories hold (they do not see the jump). Report values: K_D = 5, K_I = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.coordination.laws.cole2018 import Cole2018CoordGains, Cole2018Coordination, v_corr_cole2018
from groundstation.coordination.settings import Rule, option


@dataclass(frozen=True)
class Cole2018ModifiedCoordGains(Cole2018CoordGains):
    k_d: float = option(5.0, Rule("number", min_value=0.0))  # [m/s per (1/s)]
    k_i: float = option(1.0, Rule("number", min_value=0.0))  # [m/s per s]
    derivative_filter_s: float = option(0.5, Rule("number", min_value=0.0))
    integral_limit_mps: float = option(0.1, Rule("number", min_value=0.0))


class Cole2018ModifiedCoordination(Cole2018Coordination):
    name = "cole2018_modified"

    def __init__(self, gains: Cole2018ModifiedCoordGains) -> None:
        super().__init__(gains)
        self.gains: Cole2018ModifiedCoordGains = gains
        self._integral = 0.0
        self._eps_rate = 0.0
        self._eps_prev: float | None = None

    def correction(self, eps: float, gamma: float, dt_s: float, lo_mps: float, hi_mps: float) -> float:
        g = self.gains
        v = v_corr_cole2018(eps, gamma, g.k_sync_mps, g.k_s, g.denominator)  # eq. 74
        if dt_s > 0.0:
            if self._eps_prev is not None:
                raw = eps - self._eps_prev
                self._eps_rate = (g.derivative_filter_s * self._eps_rate + raw) / (
                    g.derivative_filter_s + dt_s
                )
            self._eps_prev = eps
            out = v - g.k_d * self._eps_rate - g.k_i * self._integral
            if not ((out <= lo_mps and eps > 0.0) or (out >= hi_mps and eps < 0.0)):
                self._integral += eps * dt_s
                if g.k_i > 0.0:
                    lim = g.integral_limit_mps / g.k_i
                    self._integral = min(lim, max(-lim, self._integral))
            v = v - g.k_d * self._eps_rate - g.k_i * self._integral
        return v

    def hold(self) -> None:
        self._eps_prev = None

    def reset(self) -> None:
        self._integral = 0.0
        self._eps_rate = 0.0
        self._eps_prev = None
