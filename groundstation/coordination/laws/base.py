"""What every coordination law's gains share: checked against their fields' rules once, in
``__post_init__``, and the largest slowdown the law can ask for (no vehicle may reverse)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from groundstation.coordination.settings import check_rules

# The value a mission is asked for when it leaves out a law's main gain.
AT_MOST_NOMINAL = "<at most the smallest nominal speed>"


@dataclass(frozen=True)
class LawGains:
    """Base of the gains dataclasses; a law with a slowdown names the gain that bounds it."""

    SLOWDOWN_FIELD: ClassVar[str] = ""  # the gain [m/s] that bounds the law's slowdown; "" = none

    def __post_init__(self) -> None:
        check_rules(self)

    @property
    def max_slowdown_mps(self) -> float:
        """The largest speed reduction the law's main term can ask for."""
        return getattr(self, self.SLOWDOWN_FIELD) if self.SLOWDOWN_FIELD else 0.0
