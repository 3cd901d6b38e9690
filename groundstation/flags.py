"""The command line's values: each flag's type is a function that accepts the text or raises
argparse.ArgumentTypeError naming the value and the fix (argparse adds the flag's name and exits 2).
The table of bounds is docs/running.md, "Bad input"."""

from __future__ import annotations

import argparse
import math

# Bounds of the command line's numbers: beyond them a value is a typo, never a study.
MAX_DURATION_S = 7 * 24 * 3600.0  # a week of sim time
MAX_SPEEDUP = 1e6  # the SITL's own bound (a CPU runs flat out long before)
MAX_JOBS = 256
MAX_SEED = 2**63 - 1


def _number(
    text: str, *, what: str, above: float | None = None, min_value: float | None = None, max_value: float
) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; {what}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite; {what}")
    if above is not None and value <= above:
        raise argparse.ArgumentTypeError(f"{value:g} must be > {above:g}; {what}")
    if min_value is not None and value < min_value:
        raise argparse.ArgumentTypeError(f"{value:g} is below {min_value:g}; {what}")
    if value > max_value:
        raise argparse.ArgumentTypeError(f"{value:g} is above {max_value:g}; {what}")
    return value


def duration_arg(text: str) -> float:
    return _number(
        text,
        what=f"give seconds of sim time in (0, {MAX_DURATION_S:g}], e.g. 60",
        above=0.0,
        max_value=MAX_DURATION_S,
    )


def speedup_arg(text: str) -> float:
    return _number(
        text,
        what=f"give a factor in (0, {MAX_SPEEDUP:g}], e.g. 10 (1 is real time)",
        above=0.0,
        max_value=MAX_SPEEDUP,
    )


def chord_error_arg(text: str) -> float:
    return _number(text, what="give metres > 0, e.g. 0.1", above=0.0, max_value=1000.0)


def _integer(text: str, *, what: str, lo: int, hi: int) -> int:
    try:
        value = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; {what}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"{value} is outside {lo}..{hi}; {what}")
    return value


def seed_arg(text: str) -> int:
    return _integer(text, what="give an integer seed >= 0, e.g. 1", lo=0, hi=MAX_SEED)


def jobs_arg(text: str) -> int:
    return _integer(text, what=f"give a number of parallel runs in 1..{MAX_JOBS}, e.g. 2", lo=1, hi=MAX_JOBS)


def port_base_arg(text: str) -> int | None:
    """'auto' (None: free ports) or the TCP port of instance 0."""
    if text == "auto":
        return None
    return _integer(
        text, what="give a TCP port in 1..65535 (instance i uses base + 10 i), or 'auto'", lo=1, hi=65535
    )


def vehicles_per_sitl_arg(text: str) -> int:
    what = "give the launched vehicles per SITL process, 1..254 (1 = one process each)"
    return _integer(text, what=what, lo=1, hi=254)


def viewer_arg(text: str) -> str:
    if text in ("spawn", "web") or text.startswith(("rerun+http://", "rerun+https://")):
        return text
    raise argparse.ArgumentTypeError(
        f"{text!r}: use 'spawn' (native viewer), 'web' (serve on 127.0.0.1) or a "
        "rerun+http://HOST:PORT/proxy URL"
    )


def kill_arg(text: str) -> tuple[str, float]:
    vid, sep, at = text.partition("@")
    fix = "use ID@SECONDS, e.g. --kill quad2@120"
    if not sep or not vid:
        raise argparse.ArgumentTypeError(f"{text!r}: {fix}")
    return vid, _number(at, what=fix, min_value=0.0, max_value=MAX_DURATION_S)


def environment_arg(text: str) -> str:
    """An [environment] preset name (groundstation/mission/environment_presets.toml)."""
    from groundstation.mission.presets import preset_names

    names = preset_names()
    if text not in names:
        raise argparse.ArgumentTypeError(f"{text!r} is not a preset; use one of {', '.join(names)}")
    return text
