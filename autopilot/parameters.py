"""The MAVLink parameter table: named, bounded values a ground station can read and set.

Every parameter ArduPilot also has carries ArduPilot's name, unit and storage type (``RTL_ALT`` INT32
in cm, ``ANGLE_MAX`` INT16 in cdeg, ``WPNAV_SPEED`` REAL32 in cm/s); the project's own are under the
``CS_`` prefix (``PROJECT_PREFIX``). A value exists twice: as the *wire* value, in the parameter's
own unit and type (what PARAM_VALUE, parameter files, param.pck and the state file carry), and as the
SI value the firmware reads with ``get`` (metres, seconds, radians): ``si = wire / scale``, computed
once when the value is set, so the control loops never convert (docs/reference/ardupilot.md §10).

Setting follows ArduPilot's ``AP_Param::set_float`` (docs/reference/ardupilot.md §10): NaN and
infinities are refused; an integer type takes the value plus 0.01 towards its sign, truncated, and
kept within the type's limits. Then, unlike ArduPilot, which stores any value and leaves the limits
to the code using it, the value is constrained to the parameter's documented range (ArduPilot's
``@Range``) and the caller is told (docs/sitl.md, "Parameters"). Controller gains are flattened
from their frozen dataclasses (``gains_specs``) and rebuilt from the table when one changes
(``gains_from_table``); an owner refusing a combination rolls the value back.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple, TypeVar

T = TypeVar("T")

# MAV_PARAM_TYPE values (common.xml) of ArduPilot's four storage types (GCS_MAVLINK::mav_param_type).
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
INT8, INT16, INT32, REAL32 = (MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32,
                              MAV_PARAM_TYPE_REAL32)
_INT_LIMITS = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(2**31), 2**31 - 1)}
_FLOAT32_MAX = 3.4028234663852886e38
# AP_Param's ap_var_type numbers, what param.pck stores per entry (AP_Filesystem_Param.cpp).
AP_PARAM_TYPE = {INT8: 1, INT16: 2, INT32: 3, REAL32: 4}

PARAM_ID_LEN = 16
PROJECT_PREFIX = "CS_"  # parameters ArduPilot does not have (or has with another meaning)

# Scales: wire units per SI unit.
CM = 100.0  # cm, cm/s, cm/s/s per m, m/s, m/s/s
CDEG = 18000.0 / math.pi  # centidegrees per radian
DEG = 180.0 / math.pi  # degrees (or deg/s) per radian (or rad/s)


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: its default and range are wire values (as ArduPilot documents them)."""

    name: str
    default: float
    min: float
    max: float
    integer: bool = False  # shorthand for ptype=INT32
    description: str = ""
    ptype: int = 0  # MAV_PARAM_TYPE; 0 = INT32 if integer else REAL32
    unit: str = ""  # ArduPilot's @Units of the wire value ("cm", "cdeg", "s", "Hz", "PWM", ...)
    scale: float = 1.0  # wire units per SI unit

    def __post_init__(self) -> None:
        if not self.name or len(self.name) > PARAM_ID_LEN or not self.name.isascii():
            raise ValueError(f"parameter name {self.name!r} must be 1..16 ASCII characters")
        ptype = self.ptype or (INT32 if self.integer else REAL32)
        if ptype not in AP_PARAM_TYPE:
            raise ValueError(f"parameter {self.name}: type {ptype} is not one of ArduPilot's")
        object.__setattr__(self, "ptype", ptype)
        object.__setattr__(self, "integer", ptype != REAL32)
        if not (self.min <= self.default <= self.max):
            raise ValueError(
                f"parameter {self.name}: default {self.default} outside [{self.min}, {self.max}]"
            )
        if self.integer:
            lo, hi = _INT_LIMITS[ptype]
            if self.min < lo or self.max > hi or any(v != int(v) for v in (self.min, self.max, self.default)):
                raise ValueError(f"parameter {self.name}: range or default not integers of its type")
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"parameter {self.name}: scale must be > 0")

    @property
    def mav_type(self) -> int:
        return self.ptype

    def to_si(self, wire: float) -> float:
        return wire / self.scale if self.scale != 1.0 else wire

    def check(self, value: float) -> str | None:
        """None if ``value`` can be stored at all, else why not (not a number, not finite)."""
        if not isinstance(value, int | float) or isinstance(value, bool):
            return f"{self.name}: expected a number, got {value!r}"
        if not math.isfinite(value):
            return f"{self.name}: {value} is not finite"
        return None

    def stored(self, value: float) -> float:
        """What the storage type makes of ``value``: AP_Param::set_float adds 0.01 towards the
        sign before truncating to an integer type and keeps it within the type's limits."""
        if self.integer:
            lo, hi = _INT_LIMITS[self.ptype]
            v = value + (0.01 if value >= 0 else -0.01)
            return float(int(max(lo, min(hi, v))))
        return float(max(-_FLOAT32_MAX, min(_FLOAT32_MAX, value)))

    def coerce(self, value: float) -> float:
        """The wire value ``value`` becomes: stored in the type, then within our range."""
        return max(self.min, min(self.max, self.stored(value)))


class SetResult(NamedTuple):
    accepted: bool
    reason: str  # why refused, or, when accepted, "" or how the value was constrained


class ParameterTable:
    """Ordered parameters (index = position) with change callbacks."""

    def __init__(self, specs: Iterable[ParamSpec]) -> None:
        self._specs: list[ParamSpec] = []
        self._index: dict[str, int] = {}
        self._wire: list[float] = []
        self._values: list[float] = []  # SI, what get() returns
        self._watchers: list[tuple[str, Callable[[str, float], None]]] = []
        for spec in specs:
            self.add(spec)

    def add(self, spec: ParamSpec) -> None:
        if spec.name in self._index:
            raise ValueError(f"parameter {spec.name} defined twice")
        self._index[spec.name] = len(self._specs)
        self._specs.append(spec)
        wire = float(spec.default)
        self._wire.append(wire)
        self._values.append(spec.to_si(wire))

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
        """The SI value (metres, seconds, radians ...) the firmware uses."""
        return self._values[self._index[name]]

    def wire(self, name: str) -> float:
        """The value in the parameter's own unit, as a ground station sees it."""
        return self._wire[self._index[name]]

    def value_at(self, index: int) -> float:
        """The wire value of parameter number ``index`` (PARAM_VALUE)."""
        return self._wire[index]

    def changed(self) -> dict[str, float]:
        """Wire values that differ from their defaults (what the state file keeps)."""
        return {s.name: w for s, w in zip(self._specs, self._wire, strict=True) if w != float(s.default)}

    def watch(self, prefix: str, callback: Callable[[str, float], None]) -> None:
        """Call ``callback(name, si_value)`` after any parameter starting with ``prefix`` changes."""
        self._watchers.append((prefix, callback))

    def _check(self, name: str, value: float) -> tuple[int, ParamSpec, float, str] | SetResult:
        """(index, spec, the wire value it becomes, a note if constrained), or the refusal."""
        i = self._index.get(name)
        if i is None:
            return SetResult(False, f"unknown parameter {name!r}")
        spec = self._specs[i]
        reason = spec.check(value)
        if reason is not None:
            return SetResult(False, reason)
        wire = spec.coerce(float(value))
        note = ""
        if wire != spec.stored(float(value)):
            note = f"{name} {value:g} outside {spec.min:g}..{spec.max:g}, set to {wire:g}"
        return i, spec, wire, note

    def set_default(self, name: str, value: float) -> SetResult:
        """ArduPilot SITL's ``--defaults``: ``value`` (wire) becomes the parameter's default, so the
        state file, which keeps what differs from the defaults, does not store it and a saved value
        still overrides it. Refused and constrained as ``set``."""
        checked = self._check(name, value)
        if isinstance(checked, SetResult):
            return checked
        i, spec, wire, note = checked
        was_default = self._wire[i] == float(spec.default)
        result = self.set(name, value) if was_default else SetResult(True, note)
        if result.accepted:
            self._specs[i] = dataclasses.replace(spec, default=wire)
        return result

    def set(self, name: str, value: float) -> SetResult:
        """Set ``name`` to the wire value ``value``. Refused (old value kept) when unknown, not
        finite, or refused by its owner; constrained to the range otherwise."""
        checked = self._check(name, value)
        if isinstance(checked, SetResult):
            return checked
        i, spec, wire, note = checked
        old_wire, old_si = self._wire[i], self._values[i]
        self._wire[i] = wire
        si = self._values[i] = spec.to_si(wire)
        for prefix, callback in self._watchers:
            if name.startswith(prefix):
                try:
                    callback(name, si)
                except (ValueError, TypeError) as exc:
                    # The owner refused the combination (say out_min > out_max): roll back.
                    self._wire[i], self._values[i] = old_wire, old_si
                    return SetResult(False, f"{name}: {exc}")
        return SetResult(True, note)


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
    """REAL32 parameters (the gains are SI, scale 1) for ``gains_specs``."""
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
