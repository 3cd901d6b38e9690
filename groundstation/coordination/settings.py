"""The coordination settings every law shares, the rules by which a coordination field is read and
checked, and the error for a bad coordination set-up.

A field's :class:`Rule` (in its dataclass field's metadata) is the one statement of what the field may
hold: the mission reader reads the ``[coordination]`` key by it, and the dataclass's ``__post_init__``
checks it for callers that build the dataclass themselves.
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import Field, dataclass, field, fields
from typing import Any


class CoordinationError(ValueError):
    """Bad coordination set-up: the message names the field and the fix."""


@dataclass(frozen=True)
class Rule:
    """How one coordination field is given and which values it may take."""

    kind: str  # "number" | "choice" | "boolean"
    min_value: float | None = None  # number: >= this
    above: float | None = None  # number: > this
    allow_inf: bool = False  # number: +inf allowed (e.g. a timeout that never fires)
    choices: tuple[str, ...] = ()  # choice: the allowed strings
    hint: str = ""  # the fix named in a check's error
    auto: bool = False  # number: None allowed, meaning "derived from the mission" (stability module)
    required: str = ""  # non-empty: a mission must give the field; the value shown in the error
    required_note: str = ""  # appended to the "missing" error


def option(default: Any, rule: Rule) -> Any:
    """A dataclass field with its :class:`Rule`."""
    return field(default=default, metadata={"rule": rule})


def rules(cls: Any) -> list[tuple[Field, Rule]]:
    """The fields of a dataclass that carry a :class:`Rule`, in field order."""
    return [(f, f.metadata["rule"]) for f in fields(cls) if "rule" in f.metadata]


def check_rules(obj: Any) -> None:
    """Raise :class:`CoordinationError` for the first field of ``obj`` outside its rule."""
    for f, rule in rules(obj):
        value = getattr(obj, f.name)
        if rule.kind == "number" and value is None and rule.auto:
            continue
        if rule.kind == "number":
            usable = math.isfinite(value) or (rule.allow_inf and value == math.inf)
            if rule.min_value is not None:
                ok, bound = usable and value >= rule.min_value, f">= {rule.min_value:g}"
            elif rule.above is not None:
                ok, bound = usable and value > rule.above, f"> {rule.above:g}"
            else:
                ok, bound = usable, ""
            if not ok:
                what = bound if rule.allow_inf else f"a finite number {bound}".rstrip()
                hint = f" {rule.hint}" if rule.hint else ""
                raise CoordinationError(f"coordination.{f.name} = {value!r}: must be {what}{hint}")
        elif rule.kind == "choice" and value not in rule.choices:
            raise CoordinationError(f"coordination.{f.name} = {value!r}: {rule.hint}")


@dataclass(frozen=True)
class CoordinationSettings:
    """How a vehicle picks and weighs its neighbours' states, whatever the law.

    Field order is the order the mission reader reads the keys in (numbers, then choices, then
    booleans), so the first bad key of a table is the one reported.
    """

    # Neighbour states older than this [s] are ignored (inf: never).
    neighbour_timeout_s: float = option(
        math.inf, Rule("number", above=0.0, allow_inf=True, hint="(inf = never)")
    )
    # Schedule progress: a neighbour is predicted at its own theta rate for at most this age [s], at the
    # schedule's 1 s/s beyond (a rate measured seconds ago says little about now).
    prediction_horizon_s: float = option(1.0, Rule("number", min_value=0.0))
    # Event-triggered broadcasting: send when the neighbours' prediction of this vehicle would be off by
    # more than event_threshold_s, and at least every event_max_silence_s.
    event_threshold_s: float = option(0.05, Rule("number", above=0.0))
    event_max_silence_s: float = option(1.0, Rule("number", above=0.0))
    # "schedule": theta [s] on the fleet's common timetable (the default); "segment": the report's gamma
    # per segment (eq. 71-72) with the same-segment rule or whole_path.
    progress: str = option(
        "schedule",
        Rule(
            "choice",
            choices=("schedule", "segment"),
            hint="use 'schedule' (the default) or 'segment' (the report's per-segment gamma)",
        ),
    )
    # "off": gamma per segment; "count" | "length": one gamma over the whole path (segment progress).
    whole_path: str = option(
        "off", Rule("choice", choices=("off", "count", "length"), hint="use 'off', 'count' or 'length'")
    )
    # "periodic": a state every guidance period; "event": event-triggered (ISR's ETC, Kang et al.).
    broadcast: str = option(
        "periodic", Rule("choice", choices=("periodic", "event"), hint="use 'periodic' or 'event'")
    )
    # The speed profile: u_ik = L_ik / T_k on the schedule, the law only corrects (false: the nominal speed
    # everywhere, as the report ran its scenarios).
    feed_forward: bool = option(True, Rule("boolean"))
    same_segment: bool = option(True, Rule("boolean"))  # segment progress: eps only from the own segment
    include_self: bool = option(False, Rule("boolean"))  # the vehicle counts in its own mean (report code)
    # Reject a mission whose loop sits above the stability bound (groundstation.coordination.stability);
    # false only to run a scenario as the report ran it.
    check_stability: bool = option(True, Rule("boolean"))
    predict_neighbours: bool | None = option(None, Rule("boolean"))  # None: on with schedule progress,
    # else the law's own default
    topology: str = "all"  # see groundstation.coordination.topology
    neighbours: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: types.MappingProxyType({}))

    def __post_init__(self) -> None:
        check_rules(self)

    def predicts(self, law: Any) -> bool:
        """Neighbour prediction for ``law`` (a ``CoordinationLaw``): the setting, or on with schedule
        progress, or the law's default with segment progress."""
        if self.predict_neighbours is not None:
            return self.predict_neighbours
        return self.progress == "schedule" or law.predicts_by_default

    @property
    def event_triggered(self) -> bool:
        return self.broadcast == "event"
