"""Parameter files the SITL reads at start: ``--defaults FILE`` (ArduPilot SITL's flag) and
``--param-schedule FILE`` (ours): docs/sitl.md, "Parameter files".

A defaults file is a .parm file, one ``NAME VALUE`` per line (a comma or whitespace between, as
MAVProxy and Mission Planner write them; ``#`` starts a comment). A schedule has one ``T_S NAME VALUE``
per line: at sim time T_S seconds the SITL sets NAME to VALUE, before the physics step that starts at
or after T_S (in lockstep, the same step on every run). Every bad line is a ValueError naming the
flag, the file, the line number, the field and the fix.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from autopilot.parameters import PARAM_ID_LEN

_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")
MAX_SCHEDULE_S = 7 * 24 * 3600.0  # a week of sim time, as a mission's duration


@dataclass(frozen=True, slots=True)
class ParamLine:
    name: str
    value: float
    where: str  # "--defaults FILE:LINE", for messages
    time_s: float = 0.0  # schedules only


def _read(flag: str, path: str) -> list[tuple[list[str], str]]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{flag} {path}: no such file; give an existing parameter file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or "not UTF-8 text"
        raise ValueError(f"{flag} {path}: cannot read it ({reason}); give a readable text file") from None
    rows = []
    for number, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0].replace(",", " ").strip()
        if body:
            rows.append((body.split(), f"{flag} {path}:{number}"))
    return rows


def _name(text: str, where: str) -> str:
    if len(text) > PARAM_ID_LEN or not _NAME.match(text):
        raise ValueError(f"{where}: NAME {text!r} is not a parameter name; use 1-{PARAM_ID_LEN} capitals, "
                         "digits and '_', e.g. SIM_WIND_SPD")
    return text


def _number(text: str, field: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {field} {text!r} is not a number; give e.g. 2.5") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {field} {text!r} is not finite; give a finite number")
    return value


def read_defaults(path: str, flag: str = "--defaults") -> list[ParamLine]:
    """The ``NAME VALUE`` lines of a .parm file, in file order."""
    out = []
    for fields, where in _read(flag, path):
        if len(fields) != 2:
            got = " ".join(fields)
            raise ValueError(f"{where}: expected NAME VALUE, got {got!r}; one parameter per line, "
                             "e.g. SIM_WIND_SPD 5")
        out.append(ParamLine(_name(fields[0], where), _number(fields[1], "VALUE", where), where))
    return out


def read_schedule(path: str, flag: str = "--param-schedule") -> list[ParamLine]:
    """The ``T_S NAME VALUE`` lines of a schedule, by time (file order among equal times)."""
    out = []
    for fields, where in _read(flag, path):
        if len(fields) != 3:
            got = " ".join(fields)
            raise ValueError(f"{where}: expected T_S NAME VALUE, got {got!r}; one change per "
                             "line, e.g. 30 SIM_ENGINE_MUL 0.5")
        t_s = _number(fields[0], "T_S", where)
        if not 0.0 <= t_s <= MAX_SCHEDULE_S:
            raise ValueError(f"{where}: T_S {t_s:g} is outside 0..{MAX_SCHEDULE_S:g} s; give the sim time "
                             "in seconds from the SITL's start")
        out.append(ParamLine(_name(fields[1], where), _number(fields[2], "VALUE", where), where, t_s))
    out.sort(key=lambda p: p.time_s)  # stable: file order among equal times
    return out
