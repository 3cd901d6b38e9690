"""The report's coordination law, eq. 74: v_corr = -k_sync asin(clip(eps / (|gamma_i| + k_s), -1, 1)) 2/pi.

The report's code divides by |eps| + k_s instead (docs/reference/report-code.md §6 and §8.2);
``denominator = "eps"`` selects that, the default ``"gamma"`` is the report's. The clip keeps asin
defined at start-up, where gamma ~ 0. Report values: k_sync = U_nominal, k_s = 0.1 (code 0.01).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.coordination.laws.base import AT_MOST_NOMINAL, LawGains, Linearisation
from groundstation.coordination.settings import CoordinationError, Rule, option


@dataclass(frozen=True)
class Cole2018CoordGains(LawGains):
    SLOWDOWN_FIELD = "k_sync_mps"
    MAIN_GAIN = "k_sync_mps"

    k_sync_mps: float = option(
        0.25,
        Rule("number", min_value=0.0, required=AT_MOST_NOMINAL, required_note=" (report: U_nominal)"),
    )
    k_s: float = option(0.1, Rule("number", min_value=0.0))
    # "gamma": eq. 74's |gamma_i| + k_s; "eps": the report's code's |eps_i| + k_s
    denominator: str = option(
        "gamma",
        Rule("choice", choices=("gamma", "eps"), hint="use 'gamma' (eq. 74) or 'eps' (the report's code)"),
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.k_s <= 0.0 and self.denominator == "eps":
            raise CoordinationError("coordination.k_s = 0 with denominator 'eps' divides 0 by 0; use k_s > 0")

    def linearisation(self) -> Linearisation:
        # d/d(eps) of k_sync asin(eps / (|.| + k_s)) 2/pi at eps = 0 (with 'gamma', the largest slope, at
        # gamma = 0): k_sync 2/pi / k_s.
        slope = self.k_sync_mps * 2.0 / math.pi / self.k_s if self.k_s > 0.0 else math.inf
        return Linearisation(slope)


def v_corr_cole2018(
    eps: float, gamma_i: float, k_sync_mps: float, k_s: float, denominator: str = "gamma"
) -> float:
    """eq. 74, asin argument clipped to [-1, 1]; ``denominator`` 'gamma' (report) or 'eps' (its code)."""
    base = abs(gamma_i) if denominator == "gamma" else abs(eps)
    den = base + k_s
    if den <= 0.0:
        arg = 0.0 if eps == 0.0 else math.copysign(1.0, eps)
    else:
        arg = min(1.0, max(-1.0, eps / den))
    return -k_sync_mps * math.asin(arg) * 2.0 / math.pi


class Cole2018Coordination:
    name = "cole2018"
    listens = True
    predicts_by_default = False
    z = 0.0

    def __init__(self, gains: Cole2018CoordGains) -> None:
        self.gains = gains

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        g = self.gains
        return v_corr_cole2018(eps, own, g.k_sync_mps, g.k_s, g.denominator)

    def hold(self) -> None:
        pass

    def reset(self) -> None:
        pass
