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
    # "off": gamma per segment; "count" | "length": one gamma over the whole path.
    whole_path: str = option(
        "off", Rule("choice", choices=("off", "count", "length"), hint="use 'off', 'count' or 'length'")
    )
    same_segment: bool = option(True, Rule("boolean"))  # eps only from neighbours on the own segment
    include_self: bool = option(False, Rule("boolean"))  # the vehicle counts in its own mean (report code)
    predict_neighbours: bool | None = option(None, Rule("boolean"))  # None: the law's own default
    topology: str = "all"  # see groundstation.coordination.topology
    neighbours: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: types.MappingProxyType({}))

    def __post_init__(self) -> None:
        check_rules(self)

    def predicts(self, law: Any) -> bool:
        """Neighbour prediction for ``law`` (a ``CoordinationLaw``): the setting, or the law's default."""
        return law.predicts_by_default if self.predict_neighbours is None else self.predict_neighbours
