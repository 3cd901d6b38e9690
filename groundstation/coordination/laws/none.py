"""No coordination: v_corr = 0 and the neighbours are not looked at (eps stays 0)."""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.coordination.laws.base import LawGains


@dataclass(frozen=True)
class NoneCoordGains(LawGains):
    """No gains."""


class NoCoordination:
    name = "none"
    listens = False  # the coordinator returns 0 before it looks at a neighbour
    predicts_by_default = False
    z = 0.0

    def __init__(self, gains: NoneCoordGains) -> None:
        self.gains = gains

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        return 0.0

    def hold(self) -> None:
        pass

    def reset(self) -> None:
        pass
