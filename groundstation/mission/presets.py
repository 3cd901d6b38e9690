"""The [environment] presets as data (``environment_presets.toml`` beside this module; numbers and
sources in docs/environment.md): per preset, the parameters every vehicle's SITL gets at boot."""

from __future__ import annotations

import math
import re
import tomllib
import types
from collections.abc import Mapping
from functools import cache
from pathlib import Path

PRESETS_FILE = Path(__file__).with_name("environment_presets.toml")
DEFAULT_PRESET = "ideal"
PARAM_NAME = re.compile(r"^[A-Z][A-Z0-9_]{0,15}$")  # a MAVLink parameter id: 16 characters at most
MAX_PARAM_VALUE = 1.0e7  # beyond this a value is a typo (the SITL constrains each to its own range)
# The GNSS receiver's switch, what a gnss_outage fault turns off and on again (ArduPilot SITL's name;
# the sensors' parameters, sitl/sensors).
GNSS_ENABLE_PARAM = "SIM_GPS1_ENABLE"
ENGINE_MUL_PARAM = "SIM_ENGINE_MUL"
ENGINE_FAIL_PARAM = "SIM_ENGINE_FAIL"


# A preset's tables: the disturbances, the sensors and estimator, and the firmware settings a vehicle needs
# outside the ideal case (environment_presets.toml's header).
PRESET_PARTS = ("disturbances", "sensors", "firmware")


class PresetError(ValueError):
    pass


@cache
def presets() -> Mapping[str, Mapping[str, float]]:
    """{preset: {parameter: value}}, disturbances, sensors and firmware together, in file order."""
    try:
        data = tomllib.loads(PRESETS_FILE.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise PresetError(f"{PRESETS_FILE}: cannot read the presets ({exc}); reinstall coopsim") from None
    out: dict[str, Mapping[str, float]] = {}
    for name, table in data.items():
        values: dict[str, float] = {}
        for part in PRESET_PARTS:
            for key, value in table.get(part, {}).items():
                check = param_problem(key, value)
                if check:
                    raise PresetError(f"{PRESETS_FILE}: {name}.{part}.{key}: {check}")
                values[key] = float(value)
        out[name] = types.MappingProxyType(values)
    if DEFAULT_PRESET not in out or out[DEFAULT_PRESET]:
        raise PresetError(f"{PRESETS_FILE}: the {DEFAULT_PRESET!r} preset must exist and set nothing")
    return types.MappingProxyType(out)


def preset_names() -> tuple[str, ...]:
    return tuple(presets())


def param_problem(name: object, value: object) -> str | None:
    """None if ``name = value`` can go into a .parm file, else what is wrong and the fix."""
    if not isinstance(name, str) or not PARAM_NAME.match(name):
        return f"{name!r} is not a parameter name; use 1-16 capitals, digits and '_', e.g. SIM_WIND_SPD"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"expected a number, got {value!r}; write {name} = 2.5"
    if not math.isfinite(value) or abs(value) > MAX_PARAM_VALUE:
        return f"{value!r} is not a finite number within +-{MAX_PARAM_VALUE:g}"
    return None
