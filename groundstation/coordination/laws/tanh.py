"""The ISR MEDUSA stack's CPF coordination law: v_corr = -k_eps tanh(eps / tanh_eps_scale).

Neighbour prediction is on by default, as in ISR's stack. ISR's value: k_eps = 1, with gamma in
path-length units. With schedule progress eps is in seconds, and ``tanh_eps_scale`` is the error [s] at
the knee.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.coordination.laws.base import AT_MOST_NOMINAL, LawGains, Linearisation
from groundstation.coordination.settings import Rule, option


@dataclass(frozen=True)
class TanhCoordGains(LawGains):
    SLOWDOWN_FIELD = "k_eps_mps"
    MAIN_GAIN = "k_eps_mps"

    k_eps_mps: float = option(0.25, Rule("number", min_value=0.0, required=AT_MOST_NOMINAL))
    # eps is divided by this before tanh. 1 is the ISR form (gamma in path-length units); with the
    # report's per-segment gamma (0..1) errors are ~0.01, so ~0.01 puts them in tanh's knee.
    tanh_eps_scale: float = option(1.0, Rule("number", above=0.0))

    def linearisation(self) -> Linearisation:
        return Linearisation(self.k_eps_mps / self.tanh_eps_scale)


def v_corr_tanh(eps: float, k_eps_mps: float, eps_scale: float = 1.0) -> float:
    """ISR CPF: v_c = -k_eps tanh(eps / eps_scale) (eps_scale = 1 is the ISR stack's form)."""
    return -k_eps_mps * math.tanh(eps / eps_scale)


class TanhCoordination:
    name = "tanh"
    listens = True
    predicts_by_default = True
    z = 0.0

    def __init__(self, gains: TanhCoordGains) -> None:
        self.gains = gains

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        g = self.gains
        return v_corr_tanh(eps, g.k_eps_mps, g.tanh_eps_scale)

    def hold(self) -> None:
        pass

    def reset(self) -> None:
        pass
