"""Coordination laws by name, as :mod:`groundstation.guidance` has its guidance laws: one class and one
gains dataclass per law, in :data:`COORDINATION_LAWS`.

A law turns the coordination error eps (eq. 73, computed by the :class:`Coordinator`) into v_corr, the
correction added to the nominal speed (the report's section 6):

- ``none``: no coordination;
- ``cole2018``: the report's eq. 74;
- ``cole2018_modified``: eq. 75, eq. 74 plus filtered derivative and clamped integral terms;
- ``tanh``: the ISR MEDUSA stack's CPF law;
- ``pi_consensus``: tanh plus a PI-consensus integral on the schedule (the default with schedule
  progress; its gains are derived from the mission when left out).

Adding a law: a module here with its gains dataclass (a :class:`LawGains` whose fields carry their
:class:`~groundstation.coordination.settings.Rule`) and its class, and one entry below. The mission
reader takes the law names, the keys and which of them are required from this registry.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Protocol

from groundstation.coordination.laws.base import LawGains, Linearisation
from groundstation.coordination.laws.cole2018 import Cole2018CoordGains, Cole2018Coordination, v_corr_cole2018
from groundstation.coordination.laws.cole2018_modified import (
    Cole2018ModifiedCoordGains,
    Cole2018ModifiedCoordination,
)
from groundstation.coordination.laws.none import NoCoordination, NoneCoordGains
from groundstation.coordination.laws.pi_consensus import (
    PiConsensusCoordGains,
    PiConsensusCoordination,
    v_corr_pi_p,
)
from groundstation.coordination.laws.tanh import TanhCoordGains, TanhCoordination, v_corr_tanh
from groundstation.coordination.settings import CoordinationError

__all__ = [
    "COORDINATION_LAWS",
    "Cole2018CoordGains",
    "Cole2018Coordination",
    "Cole2018ModifiedCoordGains",
    "Cole2018ModifiedCoordination",
    "CoordinationLaw",
    "LawGains",
    "Linearisation",
    "NoCoordination",
    "NoneCoordGains",
    "PiConsensusCoordGains",
    "PiConsensusCoordination",
    "TanhCoordGains",
    "TanhCoordination",
    "make_coordination_law",
    "v_corr_cole2018",
    "v_corr_pi_p",
    "v_corr_tanh",
]


class CoordinationLaw(Protocol):
    """One vehicle's law, with its memory (one instance per vehicle)."""

    name: str
    gains: Any
    listens: bool  # False: v_corr = 0 without looking at a neighbour (eps stays 0)
    predicts_by_default: bool  # neighbour prediction when the settings leave it unset (segment progress)
    z: float  # the integrator state carried on the wire (PI consensus); 0 without one

    def correction(
        self, eps: float, own: float, dt_s: float, lo_mps: float, hi_mps: float, z_mean: float = 0.0
    ) -> float:
        """v_corr [m/s] before the coordinator's clamp to [lo_mps, hi_mps], from eps, the vehicle's own
        progress (gamma per segment or whole-path, or theta) and the mean of its neighbours' z; the
        limits let an integrating law stop winding up."""
        ...

    def hold(self) -> None:
        """This period had nobody to coordinate with: memories hold, a derivative is primed again."""
        ...

    def reset(self) -> None: ...


# Name -> (gains dataclass, law class). The order is the order mission errors list the names in.
COORDINATION_LAWS: dict[str, tuple[type, type]] = {
    "none": (NoneCoordGains, NoCoordination),
    "cole2018": (Cole2018CoordGains, Cole2018Coordination),
    "cole2018_modified": (Cole2018ModifiedCoordGains, Cole2018ModifiedCoordination),
    "tanh": (TanhCoordGains, TanhCoordination),
    "pi_consensus": (PiConsensusCoordGains, PiConsensusCoordination),
}


def make_coordination_law(law: str, gains: Any = None) -> CoordinationLaw:
    """A coordination law by name; ``gains`` is its gains dataclass, a mapping of gain values, or None for
    the defaults."""
    if law not in COORDINATION_LAWS:
        raise CoordinationError(
            f"coordination.law = {law!r}: unknown; use one of {', '.join(COORDINATION_LAWS)}"
        )
    gains_cls, law_cls = COORDINATION_LAWS[law]
    if gains is None:
        gains = gains_cls()
    elif isinstance(gains, dict):
        allowed = {f.name for f in fields(gains_cls)}
        unknown = sorted(set(gains) - allowed)
        if unknown:
            raise CoordinationError(
                f"coordination.{unknown[0]}: not a gain of law {law!r}; "
                f"its gains: {', '.join(sorted(allowed))}"
            )
        gains = gains_cls(**gains)
    elif type(gains) is not gains_cls:
        raise CoordinationError(
            f"coordination law {law!r} takes {gains_cls.__name__}, got {type(gains).__name__}"
        )
    return law_cls(gains)
