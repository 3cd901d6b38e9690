"""Safety: keep vehicles apart (docs/safety.md).

- ``pairs``: which pairs can collide, how their separation is measured, their collision distance and
  minimum separation (sized from the classes' profiles, overridden by the mission's ``[safety]``);
- ``filter``: the control-barrier-function filter each agent applies between guidance and the setpoint,
  fed by the neighbours' states on the coordination bus;
- ``monitor``: the ground station's true separations from every vehicle's telemetry (the run's outputs).

Pure maths: no I/O, no transport.
"""

from groundstation.safety.pairs import PairRule, mission_pairs, pair_key, pair_rule, separation_m
from groundstation.safety.settings import SafetySettings

__all__ = ["PairRule", "SafetySettings", "mission_pairs", "pair_key", "pair_rule", "separation_m"]
