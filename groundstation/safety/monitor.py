"""The ground station's truth of separation: every frame, the distance of every pair that can collide,
from each vehicle's own telemetry (never from what the agents heard), the minimum per pair with its
time, and the collision / separation events (groundstation.safety.pairs for the rules).

An event fires when a pair enters the zone (a ``collision`` below the collision distance, a
``separation`` below the mission's minimum) and again only after it has left it by ``HYSTERESIS_M``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from groundstation.safety.pairs import PairRule, mission_pairs, separation_m
from groundstation.safety.settings import SafetySettings

HYSTERESIS_M = 0.05  # a pair must leave a zone by this much before entering it counts again


@dataclass
class PairTrack:
    rule: PairRule
    min_m: float = math.inf
    at_s: float | None = None
    collisions: int = 0
    violations: int = 0
    in_collision: bool = False
    in_violation: bool = False


@dataclass(frozen=True)
class SeparationEvent:
    t_s: float
    kind: str  # "collision" | "separation"
    a: str
    b: str
    separation_m: float
    limit_m: float

    @property
    def text(self) -> str:
        what = "collision distance" if self.kind == "collision" else "minimum separation"
        return f"{self.a} and {self.b} {self.separation_m:.2f} m apart, below the {what} {self.limit_m:.2f} m"


class SeparationMonitor:
    def __init__(self, classes: Mapping[str, str], settings: SafetySettings | None = None) -> None:
        self.settings = settings or SafetySettings()
        self.pairs = {pair: PairTrack(rule) for pair, rule in mission_pairs(classes, self.settings).items()}
        self.rows: list[tuple[float, str, float]] = []  # (t_s, "a-b", separation_m) for separation.csv
        self.latest: dict[str, float] = {}  # the last frame's separations, "a-b" -> m (pairs in scope)

    def update(
        self, t_s: float, positions: Mapping[str, tuple[float, float, float]]
    ) -> list[SeparationEvent]:
        """One frame: ``positions`` of the live vehicles (mission-frame NED) -> the events it starts."""
        events = []
        self.latest = {}
        for (a, b), track in self.pairs.items():
            pa, pb = positions.get(a), positions.get(b)
            if pa is None or pb is None:
                continue
            d = separation_m(track.rule, pa, pb)
            if d is None:
                track.in_collision = track.in_violation = False
                continue
            self.rows.append((t_s, f"{a}-{b}", d))
            self.latest[f"{a}-{b}"] = d
            if d < track.min_m:
                track.min_m, track.at_s = d, t_s
            rule = track.rule
            if d < rule.collision_m and not track.in_collision:
                track.in_collision = True
                track.collisions += 1
                events.append(SeparationEvent(t_s, "collision", a, b, d, rule.collision_m))
            elif d > rule.collision_m + HYSTERESIS_M:
                track.in_collision = False
            if d < rule.min_separation_m and not track.in_violation:
                track.in_violation = True
                track.violations += 1
                events.append(SeparationEvent(t_s, "separation", a, b, d, rule.min_separation_m))
            elif d > rule.min_separation_m + HYSTERESIS_M:
                track.in_violation = False
        return events

    def summary(self) -> dict:
        """The summary's ``separation`` table (strict JSON: a pair never in scope has nulls)."""
        pairs = {}
        best: tuple[float, str, float | None] | None = None
        for (a, b), t in self.pairs.items():
            name = f"{a}-{b}"
            seen = math.isfinite(t.min_m)
            pairs[name] = {
                "classes": t.rule.key,
                "min_separation_m": t.min_m if seen else None,
                "at_s": t.at_s,
                "required_m": t.rule.min_separation_m,
                "collision_m": t.rule.collision_m,
                "collisions": t.collisions,
                "violations": t.violations,
            }
            if seen and (best is None or t.min_m < best[0]):
                best = (t.min_m, name, t.at_s)
        return {
            "enabled": self.settings.enabled,
            "min_separation_m": best[0] if best else None,
            "pair": best[1] if best else None,
            "at_s": best[2] if best else None,
            "collisions": sum(t.collisions for t in self.pairs.values()),
            "violations": sum(t.violations for t in self.pairs.values()),
            "pairs": pairs,
        }
