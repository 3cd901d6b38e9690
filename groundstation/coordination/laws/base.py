"""What every coordination law's gains share: checked against their fields' rules once, in
``__post_init__``, the largest slowdown the law can ask for (no vehicle may reverse), and the law's
linearisation at eps = 0 (the stability bound of :mod:`groundstation.coordination.stability`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from groundstation.coordination.settings import check_rules

# The value a mission is asked for when it leaves out a law's main gain.
AT_MOST_NOMINAL = "<at most the smallest nominal speed>"


@dataclass(frozen=True)
class Linearisation:
    """A law at eps = 0, in its output's m/s per unit of eps (seconds of schedule or a segment fraction).

    The P slope is the largest slope of the law: every law here is a sector nonlinearity whose slope is
    largest at 0 (asin with |eps| + k_s, tanh), which is what the circle criterion needs.
    """

    k_p: float  # [m/s per unit eps]
    k_d: float = 0.0  # [m/s per unit eps/s]
    derivative_filter_s: float = 0.0
    k_i: float = 0.0  # [m/s per unit eps s]
    # The integral acts through the graph Laplacian (PI consensus): its gain in a mode of eigenvalue
    # lambda is k_i lambda^2 instead of the local integrator's k_i lambda.
    consensus_integral: bool = False
    integral_leak_s: float = math.inf

    def scaled(self, factor: float) -> Linearisation:
        return Linearisation(
            self.k_p * factor,
            self.k_d * factor,
            self.derivative_filter_s,
            self.k_i * factor,
            self.consensus_integral,
            self.integral_leak_s,
        )


@dataclass(frozen=True)
class LawGains:
    """Base of the gains dataclasses; a law with a slowdown names the gain that bounds it."""

    SLOWDOWN_FIELD: ClassVar[str] = ""  # the gain [m/s] that bounds the law's slowdown; "" = none
    # The gain a stability error names as the one to lower (its fix), and its unit.
    MAIN_GAIN: ClassVar[str] = ""

    def __post_init__(self) -> None:
        check_rules(self)

    @property
    def max_slowdown_mps(self) -> float:
        """The largest speed reduction the law's main term can ask for."""
        value = getattr(self, self.SLOWDOWN_FIELD) if self.SLOWDOWN_FIELD else 0.0
        return 0.0 if value is None else value

    def linearisation(self) -> Linearisation:
        """The law at eps = 0 (no correction: slope 0)."""
        return Linearisation(0.0)

    @property
    def unresolved(self) -> tuple[str, ...]:
        """Gains left to the mission (None): the stability module derives them."""
        return ()
