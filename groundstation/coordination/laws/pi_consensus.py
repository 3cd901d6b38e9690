"""PI consensus on the schedule (the new default law): v_corr = -k_eps tanh(eps / eps_scale_s)
- K_I (z_i - mean over N_i of z_j), z_i' = eps_i.

The proportional term is ISR's tanh law (docs/reference/literature.md §1.3) with eps in seconds of the
fleet's schedule: linear with slope k_eps / eps_scale_s for small errors, saturated at k_eps for large
ones (an 8 m start offset asks for k_eps, not for a full stop). The integral is PI consensus
(:mod:`groundstation.coordination.laws.integral`): it removes steady errors (a current, a slow inner
loop, an arc's crab) without ever building a fleet-wide offset, integrates only inside the linear band
(``integral_band_s``, default a tenth of eps_scale_s) and may leak (``integral_leak_s``, default none;
the field trial's CPF script ran a leaky PI, literature.md §1.3).

Gains a mission leaves out are derived from the mission (:mod:`groundstation.coordination.stability`):
k_eps half the smallest nominal speed, eps_scale_s so that a 0.5 s error asks for 5 % of the nominal
speed (or less, to stay a factor 2 inside the stability bound), K_I none (measured: no steady bias is
left for it with the speed profile, and it overshoots on slowly converging graphs; a mission may set it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from groundstation.coordination.laws.base import LawGains, Linearisation
from groundstation.coordination.laws.integral import Integral
from groundstation.coordination.settings import CoordinationError, Rule, option


@dataclass(frozen=True)
class PiConsensusCoordGains(LawGains):
    SLOWDOWN_FIELD = "k_eps_mps"
    MAIN_GAIN = "eps_scale_s"

    k_eps_mps: float | None = option(None, Rule("number", above=0.0, auto=True))
    eps_scale_s: float | None = option(None, Rule("number", above=0.0, auto=True))
    k_i: float | None = option(None, Rule("number", min_value=0.0, auto=True))  # [m/s per s^2]
    integral_leak_s: float = option(
        math.inf, Rule("number", above=0.0, allow_inf=True, hint="(inf = no leak)")
    )
    integral_band_s: float | None = option(None, Rule("number", above=0.0, auto=True))
    integral_limit_mps: float | None = option(None, Rule("number", min_value=0.0, auto=True))

    @property
    def unresolved(self) -> tuple[str, ...]:
        return tuple(n for n in ("k_eps_mps", "eps_scale_s", "k_i") if getattr(self, n) is None)

    def linearisation(self) -> Linearisation:
        if self.unresolved:
            raise CoordinationError(f"pi_consensus: {', '.join(self.unresolved)} not derived yet")
        return Linearisation(
            self.k_eps_mps / self.eps_scale_s,
            k_i=self.k_i,
            consensus_integral=True,
            integral_leak_s=self.integral_leak_s,
        )

    def with_values(self, **values: float) -> PiConsensusCoordGains:
        return replace(self, **values)


def v_corr_pi_p(eps: float, k_eps_mps: float, eps_scale_s: float) -> float:
    """The proportional term: -k_eps tanh(eps / eps_scale_s)."""
    return -k_eps_mps * math.tanh(eps / eps_scale_s)


class PiConsensusCoordination:
    name = "pi_consensus"
    listens = True
    predicts_by_default = True

    def __init__(self, gains: PiConsensusCoordGains) -> None:
        if gains.unresolved:
            raise CoordinationError(
                f"coordination law 'pi_consensus' needs {', '.join(gains.unresolved)}; give them or let the "
                "mission derive them (groundstation.coordination.stability.resolve_gains)"
            )
        self.gains = gains
        # Integrate only near agreement (a tenth of the linear range by default): the catch-up after an
        # uncoordinated start is the P term's, and an integral wound up there would overshoot.
        band = gains.integral_band_s if gains.integral_band_s is not None else 0.1 * gains.eps_scale_s
        self._int = Integral(
            gains.k_i,
            consensus=True,
            limit_mps=gains.integral_limit_mps,
            leak_s=gains.integral_leak_s,
            band=band,
        )

    @property
    def z(self) -> float:
        return self._int.z

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        g = self.gains
        v = v_corr_pi_p(eps, g.k_eps_mps, g.eps_scale_s)
        if dt_s > 0.0:
            v += self._int.term(eps, v, z_mean, dt_s, lo_mps, hi_mps)
        return v

    def hold(self) -> None:
        pass

    def reset(self) -> None:
        self._int.reset()
