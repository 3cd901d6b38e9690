"""One TOML table being read, with errors that name the file, the field, the value and the fix."""

from __future__ import annotations

import difflib
import math
from typing import Any

from groundstation.mission.schema import MissionError

# The default of a key that must be given.
REQUIRED: Any = object()
# No number in a mission is meaningful beyond this (a typo like 1e308 would overflow the arithmetic
# downstream); fields with a physical range check a tighter one.
NUMBER_LIMIT = 1e9
INTEGER_LIMIT = 2**63 - 1
# Distances in the mission plane: the local tangent plane about [home] is good to a few cm over 100 km.
MAX_EXTENT_M = 1e5


def toml_type(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "table"
    return type(value).__name__


class Table:
    """One TOML table being read: tracks which keys were used, so leftovers are reported as unknown."""

    def __init__(self, data: Any, where: str, source: str) -> None:
        if not isinstance(data, dict):
            raise MissionError(f"{source}: {where}: expected a table, got {toml_type(data)} {data!r}")
        self.data = data
        self.where = where
        self.source = source
        self.used: set[str] = set()

    def error(self, key: str, message: str) -> MissionError:
        loc = f"{self.where}.{key}" if self.where else key
        return MissionError(f"{self.source}: {loc}: {message}")

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any, example: str) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is REQUIRED:
                raise self.error(key, f"missing; add `{key} = {example}`")
            return default
        return self.data[key]

    def _absent(self, key: str, default: Any) -> bool:
        return key not in self.data and default is not REQUIRED

    def number(
        self,
        key: str,
        default: Any = REQUIRED,
        *,
        example: str = "1.0",
        min_value: float | None = None,
        above: float | None = None,
        max_value: float | None = None,
        allow_inf: bool = False,
    ) -> float:
        value = self.get(key, default, example)
        if self._absent(key, default):
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(
                key, f"expected a number, got {toml_type(value)} {value!r}; write `{key} = {example}`"
            )
        value = float(value)
        if not math.isfinite(value) and not (allow_inf and value == math.inf):
            raise self.error(key, f"{value!r} is not finite; give a finite number such as {example}")
        if math.isfinite(value) and abs(value) > NUMBER_LIMIT and max_value is None:
            raise self.error(
                key,
                f"{value:g} is beyond +-{NUMBER_LIMIT:g}, outside any mission; give a value such as "
                f"{example}",
            )
        if min_value is not None and value < min_value:
            raise self.error(key, f"{value:g} is below {min_value:g}; use a value >= {min_value:g}")
        if above is not None and value <= above:
            raise self.error(key, f"{value:g} must be > {above:g}; use a value above {above:g}")
        if max_value is not None and value > max_value:
            raise self.error(key, f"{value:g} is above {max_value:g}; use a value <= {max_value:g}")
        return value

    def integer(
        self,
        key: str,
        default: Any = REQUIRED,
        *,
        example: str = "1",
        min_value: int | None = None,
        max_value: int = INTEGER_LIMIT,
    ) -> int:
        value = self.get(key, default, example)
        if self._absent(key, default):
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(
                key, f"expected an integer, got {toml_type(value)} {value!r}; write `{key} = {example}`"
            )
        if min_value is not None and value < min_value:
            raise self.error(key, f"{value} is below {min_value}; use an integer >= {min_value}")
        if value > max_value:
            raise self.error(key, f"{value} is above {max_value}; use an integer <= {max_value}")
        return value

    def string(
        self,
        key: str,
        default: Any = REQUIRED,
        *,
        choices: tuple[str, ...] | None = None,
        example: str = '"x"',
    ) -> str:
        if choices and example == '"x"':
            example = f'"{choices[0]}"'
        value = self.get(key, default, example)
        if self._absent(key, default):
            return value
        if not isinstance(value, str):
            raise self.error(
                key, f"expected a string, got {toml_type(value)} {value!r}; write `{key} = {example}`"
            )
        if choices is not None and value not in choices:
            hint = difflib.get_close_matches(value, choices, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise self.error(key, f"{value!r} is not one of {', '.join(choices)}{extra}")
        return value

    def boolean(self, key: str, default: Any = REQUIRED) -> bool:
        value = self.get(key, default, "true")
        if self._absent(key, default):
            return value
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {toml_type(value)} {value!r}")
        return value

    def point(self, key: str, default: Any = REQUIRED) -> tuple[float, float]:
        value = self.get(key, default, "[0.0, 0.0]")
        if self._absent(key, default):
            return value
        if (
            not isinstance(value, list)
            or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.error(key, f"expected [north_m, east_m], two numbers, got {value!r}")
        if not all(math.isfinite(v) and abs(v) <= MAX_EXTENT_M for v in value):
            raise self.error(
                key,
                f"{value!r}: each coordinate must be finite and within +-{MAX_EXTENT_M:g} m of home "
                "(the local tangent plane); move [home] nearer the path",
            )
        return (float(value[0]), float(value[1]))

    def numbers(
        self,
        key: str,
        default: Any = REQUIRED,
        *,
        count: int | None = None,
        example: str = "[0.0, 0.0]",
        above: float | None = None,
        max_value: float | None = None,
    ) -> tuple[float, ...]:
        """An array of numbers (``count`` of them if given), each finite, > ``above``, <= ``max_value``."""
        value = self.get(key, default, example)
        if self._absent(key, default):
            return value
        if (
            not isinstance(value, list)
            or not value
            or (count is not None and len(value) != count)
            or any(
                isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) for v in value
            )
        ):
            n = f"{count} " if count is not None else ""
            raise self.error(
                key, f"expected an array of {n}finite numbers, got {value!r}; e.g. {key} = {example}"
            )
        for v in value:
            if above is not None and v <= above:
                raise self.error(key, f"{v:g} in {value!r} must be > {above:g}")
            if max_value is not None and v > max_value:
                raise self.error(
                    key, f"{v:g} in {value!r} is above {max_value:g}; use values <= {max_value:g}"
                )
        return tuple(float(v) for v in value)

    def tables(self, key: str) -> list[Table]:
        """An array of tables (``[[key]]``), each as a :class:`Table`; [] if absent."""
        self.used.add(key)
        raw = self.data.get(key, [])
        if not isinstance(raw, list):
            raise self.error(
                key, f"expected an array of tables ([[{self._child(key)}]]), got {toml_type(raw)}"
            )
        return [Table(item, f"{self._child(key)}[{k}]", self.source) for k, item in enumerate(raw)]

    def table(self, key: str, required: bool = False) -> Table | None:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise self.error(key, f"missing; add a [{self._child(key)}] table")
            return None
        return Table(self.data[key], self._child(key), self.source)

    def _child(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def finish(self, allowed_extra: tuple[str, ...] = ()) -> None:
        unknown = sorted(set(self.data) - self.used - set(allowed_extra))
        if unknown:
            key = unknown[0]
            allowed = sorted(self.used | set(allowed_extra))
            hint = difflib.get_close_matches(key, allowed, n=1)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise self.error(key, f"unknown key{extra}; allowed keys here: {', '.join(allowed)}")
