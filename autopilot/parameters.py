"""The MAVLink parameter table: named, bounded values a ground station can read and set.

Names follow ArduPilot's where one exists (``GUID_TIMEOUT``, ``WP_SPEED``, ``SR0_POSITION``); at
most 16 characters (PARAM_VALUE.param_id). Controller gains are flattened from their frozen
dataclasses (``gains_specs``) and rebuilt from the table when one changes (``gains_from_table``).
Every value is checked against its spec on set: NaN, infinities, out-of-range or non-integral
values for integer parameters are refused and the old value is kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

T = TypeVar("T")

# MAV_PARAM_TYPE values (common.xml) for the two kinds we use.
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

PARAM_ID_LEN = 16


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str
    default: float
    min: float
    max: float
    integer: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or len(self.name) > PARAM_ID_LEN or not self.name.isascii():
            raise ValueError(f"parameter name {self.name!r} must be 1..16 ASCII characters")
        if not (self.min <= self.default <= self.max):
            raise ValueError(
                f"parameter {self.name}: default {self.default} outside [{self.min}, {self.max}]"
            )

    @property
    def mav_type(self) -> int:
        return MAV_PARAM_TYPE_INT32 if self.integer else MAV_PARAM_TYPE_REAL32

    def check(self, value: float) -> str | None:
        """None if ``value`` is acceptable, else the reason it is refused."""
        if not isinstance(value, int | float) or isinstance(value, bool):
            return f"{self.name}: expected a number, got {value!r}"
        if not math.isfinite(value):
            return f"{self.name}: {value} is not finite"
        if value < self.min or value > self.max:
            return f"{self.name}: {value:g} outside [{self.min:g}, {self.max:g}]"
        if self.integer and value != int(value):
            return f"{self.name}: must be an integer, got {value:g}"
        return None


class ParameterTable:
    """Ordered parameters (index = position) with change callbacks."""

    def __init__(self, specs: Iterable[ParamSpec]) -> None:
        self._specs: list[ParamSpec] = []
        self._index: dict[str, int] = {}
        self._values: list[float] = []
        self._watchers: list[tuple[str, Callable[[str, float], None]]] = []
        for spec in specs:
            self.add(spec)

    def add(self, spec: ParamSpec) -> None:
        if spec.name in self._index:
            raise ValueError(f"parameter {spec.name} defined twice")
        self._index[spec.name] = len(self._specs)
        self._specs.append(spec)
        self._values.append(float(int(spec.default)) if spec.integer else float(spec.default))

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> list[str]:
        return [s.name for s in self._specs]

    def index_of(self, name: str) -> int:
        return self._index[name]

    def spec(self, name: str) -> ParamSpec:
        return self._specs[self._index[name]]

    def spec_at(self, index: int) -> ParamSpec:
        return self._specs[index]

    def get(self, name: str) -> float:
        return self._values[self._index[name]]

    def value_at(self, index: int) -> float:
        return self._values[index]

    def watch(self, prefix: str, callback: Callable[[str, float], None]) -> None:
        """Call ``callback(name, value)`` after any parameter starting with ``prefix`` changes."""
        self._watchers.append((prefix, callback))

    def set(self, name: str, value: float) -> tuple[bool, str]:
        """Set ``name``; returns (accepted, reason). On refusal the old value stays."""
        i = self._index.get(name)
        if i is None:
            return False, f"unknown parameter {name!r}"
        spec = self._specs[i]
        reason = spec.check(value)
        if reason is not None:
            return False, reason
        old = self._values[i]
        self._values[i] = float(value)
        for prefix, callback in self._watchers:
            if name.startswith(prefix):
                try:
                    callback(name, float(value))
                except (ValueError, TypeError) as exc:
                    # The owner refused the combination (say out_min > out_max): roll back.
                    self._values[i] = old
                    return False, f"{name}: {exc}"
        return True, ""


# Short names for the PidGains fields (autopilot/pid.py) and common gain words.
_ABBREV = {
    "kp": "P",
    "ki": "I",
    "kd": "D",
    "out_min": "MIN",
    "out_max": "MAX",
    "i_limit": "IMAX",
    "i_zone": "IZON",
    "d_filter_s": "DFLT",
}
_NONNEGATIVE = {"kp", "ki", "kd", "i_limit", "i_zone", "d_filter_s"}
_BOUND = 1.0e6


def _short(part: str) -> str:
    if part in _ABBREV:
        return _ABBREV[part]
    return part.upper()


def _leaves(obj: Any, path: tuple[str, ...] = ()) -> Iterable[tuple[tuple[str, ...], Any]]:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, (*path, f.name))
        else:
            yield (*path, f.name), value


def _param_name(prefix: str, path: tuple[str, ...], aliases: dict[str, str]) -> str:
    parts = [aliases.get(p, _short(p)) for p in path]
    name = "_".join([prefix, *parts])
    if len(name) > PARAM_ID_LEN:
        # Drop underscores, then vowels after the first letter of each part, to fit 16 characters.
        name = prefix + "_" + "".join(parts)
    if len(name) > PARAM_ID_LEN:
        squeezed = [p[0] + "".join(c for c in p[1:] if c not in "AEIOU") for p in parts]
        name = prefix + "_" + "".join(squeezed)
    return name[:PARAM_ID_LEN]


def gains_specs(prefix: str, gains: Any, aliases: dict[str, str] | None = None) -> dict[str, tuple[str, ...]]:
    """Parameter names for every finite numeric leaf of the dataclass ``gains``: name -> field path.

    Infinite defaults (an unlimited integrator, say) are not exposed: MAVLink cannot set them back.
    """
    aliases = aliases or {}
    out: dict[str, tuple[str, ...]] = {}
    for path, value in _leaves(gains):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            continue
        name = _param_name(prefix, path, aliases)
        if name in out:
            raise ValueError(f"gain parameters {out[name]} and {path} both map to {name}; add an alias")
        out[name] = path
    return out


def gains_param_specs(prefix: str, gains: Any, aliases: dict[str, str] | None = None) -> list[ParamSpec]:
    specs = []
    for name, path in gains_specs(prefix, gains, aliases).items():
        value = _get_path(gains, path)
        leaf = path[-1]
        lo = 0.0 if (leaf in _NONNEGATIVE or value > 0) else -_BOUND
        hi = 0.0 if (value < 0 and leaf not in _NONNEGATIVE) else _BOUND
        specs.append(
            ParamSpec(name, float(value), lo, hi, integer=isinstance(value, int), description=".".join(path))
        )
    return specs


def _get_path(obj: Any, path: tuple[str, ...]) -> Any:
    for p in path:
        obj = getattr(obj, p)
    return obj


def _replace_path(obj: T, path: tuple[str, ...], value: Any) -> T:
    if len(path) == 1:
        old = getattr(obj, path[0])
        return dataclasses.replace(obj, **{path[0]: int(value) if isinstance(old, int) else float(value)})
    inner = _replace_path(getattr(obj, path[0]), path[1:], value)
    return dataclasses.replace(obj, **{path[0]: inner})


def gains_from_table(gains: T, names: dict[str, tuple[str, ...]], table: ParameterTable) -> T:
    """A copy of ``gains`` with every exposed field taken from ``table``. Raises ValueError if the
    dataclass refuses the combination."""
    out = gains
    for name, path in names.items():
        if name in table and _get_path(out, path) != table.get(name):
            out = _replace_path(out, path, table.get(name))
    lo_hi = [
        (p, _get_path(out, (*p, "out_min")), _get_path(out, (*p, "out_max")))
        for p in {path[:-1] for path in names.values() if path[-1] == "out_min"}
        if _has_path(out, (*p, "out_max"))
    ]
    for p, lo, hi in lo_hi:
        if lo > hi:
            raise ValueError(f"{'.'.join(p)}.out_min {lo:g} above out_max {hi:g}")
    return out


def _has_path(obj: Any, path: tuple[str, ...]) -> bool:
    try:
        _get_path(obj, path)
    except AttributeError:
        return False
    return True
