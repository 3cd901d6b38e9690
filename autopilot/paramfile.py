"""Load parameter sets (TOML data files) into frozen dataclasses, with errors that name the field.

Used by ``autopilot`` for controller gains and by ``sitl`` for physics, so each vehicle's numbers
live in one data file per package instead of literals in code. Each package passes its own folder
(``autopilot.PARAMS_DIR``, ``sitl.PARAMS_DIR``): this module never looks a package up by name, so
it cannot pull ``sitl`` into the firmware.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ParamError(ValueError):
    """A parameter file is malformed: the message names the file, the field and the fix."""


def _type_ok(value: Any, tp: Any) -> bool:
    if tp is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is bool:
        return isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_type_ok(v, args[0]) for v in value)
        return len(value) == len(args) and all(_type_ok(v, a) for v, a in zip(value, args, strict=True))
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in typing.get_args(tp))
    if tp is type(None):
        return value is None
    return True


def _convert(value: Any, tp: Any) -> Any:
    if tp is float:
        return float(value)
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0]) for v in value)
        return tuple(_convert(v, a) for v, a in zip(value, args, strict=True))
    return value


def from_mapping(cls: type[T], data: dict[str, Any], where: str) -> T:
    """Build dataclass ``cls`` from ``data``; nested dataclass fields take nested tables."""
    if not isinstance(data, dict):
        raise ParamError(f"{where}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParamError(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed keys are {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        tp = hints[name]
        key = f"{where}.{name}"
        if name not in data:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise ParamError(f"{key}: missing; add `{name} = ...` to the file")
        value = data[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = from_mapping(tp, value, key)  # type: ignore[arg-type]
            continue
        if not _type_ok(value, tp):
            raise ParamError(f"{key}: expected {getattr(tp, '__name__', tp)}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ParamError(f"{key}: must be finite, got {value!r}")
        kwargs[name] = _convert(value, tp)
    return cls(**kwargs)


def available(params_dir: Path) -> list[str]:
    """Names of the parameter sets in ``params_dir``."""
    return sorted(p.stem for p in params_dir.glob("*.toml"))


def load(cls: type[T], params_dir: Path, name: str) -> T:
    """Load parameter set ``name`` (file ``<params_dir>/<name>.toml``) into ``cls``."""
    path = params_dir / f"{name}.toml"
    if not path.is_file():
        # Named as the package sees it (sitl/params), not by the absolute path of this checkout.
        where = f"{params_dir.parent.name}/{params_dir.name}"
        raise ParamError(
            f"parameter set {name!r} not found in {where}; available: {', '.join(available(params_dir))}"
        )
    return load_file(cls, path)


def load_file(cls: type[T], path: Path) -> T:
    """Load one parameter file into ``cls``; top-level ``schema``, ``description`` and ``source`` are
    metadata. ``extends = "<name>"`` starts from set ``<name>`` of the same folder and overrides it key by
    key (tables merge), so a variant states only what it changes."""
    return from_mapping(cls, _read_set(path, ()), path.name)


def _read_set(path: Path, seen: tuple[str, ...]) -> dict[str, Any]:
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path}: not valid TOML ({exc})") from exc
    for key in ("schema", "description", "source"):
        data.pop(key, None)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ParamError(f"{path.name}.extends: expected the name of a parameter set, got {base!r}")
    if base in seen or base == path.stem:
        chain = " -> ".join((*seen, path.stem, base))
        raise ParamError(f"{path.name}.extends: {base!r} extends itself ({chain}); break the cycle")
    base_path = path.with_name(f"{base}.toml")
    if not base_path.is_file():
        raise ParamError(
            f"{path.name}.extends: parameter set {base!r} not found; available: "
            f"{', '.join(available(path.parent))}"
        )
    return _merged(_read_set(base_path, (*seen, path.stem)), data)


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        both_tables = isinstance(value, dict) and isinstance(out.get(key), dict)
        out[key] = _merged(out[key], value) if both_tables else value
    return out
