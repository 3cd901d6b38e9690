"""The report's modified coordination law, eq. 75: eq. 74's term - K_D d(eps)/dt - K_I int eps.

The derivative is a first-order filtered difference (time constant ``derivative_filter_s``; 0 = plain
backward difference); the first sample after a gap only primes it, so re-entry gives no spike. The
integral (:mod:`groundstation.coordination.laws.integral`) is ``integrator = "consensus"`` by default
(PI consensus: -K_I (z_i - mean z_j), no common-mode offset possible) or ``"local"``, the report's
-K_I int eps_i. It does not grow while the output is at its limit in the direction eps pushes it
(conditional integration) and is clamped to the vehicle's speed margin, or to +/- ``integral_limit_mps``
when a mission gives one (the report's anti-windup). With nobody to coordinate with, both memories hold
(they do not see the jump). Report values: K_D = 5, K_I = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.coordination.laws.base import Linearisation
from groundstation.coordination.laws.cole2018 import Cole2018CoordGains, Cole2018Coordination, v_corr_cole2018
from groundstation.coordination.laws.integral import Integral
from groundstation.coordination.settings import Rule, option


@dataclass(frozen=True)
class Cole2018ModifiedCoordGains(Cole2018CoordGains):
    k_d: float = option(5.0, Rule("number", min_value=0.0))  # [m/s per (1/s)]
    k_i: float = option(1.0, Rule("number", min_value=0.0))  # [m/s per s]
    derivative_filter_s: float = option(0.5, Rule("number", min_value=0.0))
    # None: the vehicle's own speed margin (no reverse, class top speed); a number: K_I |int| <= it.
    integral_limit_mps: float | None = option(None, Rule("number", min_value=0.0, auto=True))
    integrator: str = option(
        "consensus",
        Rule(
            "choice",
            choices=("consensus", "local"),
            hint="use 'consensus' (PI consensus, no common mode) or 'local' (the report's eq. 75)",
        ),
    )

    def linearisation(self) -> Linearisation:
        base = super().linearisation()
        return Linearisation(
            base.k_p,
            self.k_d,
            self.derivative_filter_s,
            self.k_i,
            consensus_integral=self.integrator == "consensus",
        )


class Cole2018ModifiedCoordination(Cole2018Coordination):
    name = "cole2018_modified"

    def __init__(self, gains: Cole2018ModifiedCoordGains) -> None:
        super().__init__(gains)
        self.gains: Cole2018ModifiedCoordGains = gains
        self._int = Integral(
            gains.k_i, consensus=gains.integrator == "consensus", limit_mps=gains.integral_limit_mps
        )
        self._eps_rate = 0.0
        self._eps_prev: float | None = None

    @property
    def z(self) -> float:
        return self._int.z

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        g = self.gains
        v = v_corr_cole2018(eps, own, g.k_sync_mps, g.k_s, g.denominator)  # eq. 74
        if dt_s > 0.0:
            if self._eps_prev is not None:
                raw = eps - self._eps_prev
                self._eps_rate = (g.derivative_filter_s * self._eps_rate + raw) / (
                    g.derivative_filter_s + dt_s
                )
            self._eps_prev = eps
            v -= g.k_d * self._eps_rate
            v += self._int.term(eps, v, z_mean, dt_s, lo_mps, hi_mps)
        return v

    def hold(self) -> None:
        self._eps_prev = None

    def reset(self) -> None:
        self._int.reset()
        self._eps_rate = 0.0
        self._eps_prev = None
