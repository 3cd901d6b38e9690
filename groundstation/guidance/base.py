"""What every guidance law shares: its inputs and output, gain checks, the curvature feed-forward and the
integral memory (the laws themselves are in cole2018.py, los.py, ilos.py; the registry in ``__init__``)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

FF_LIMIT_RAD = math.pi / 4.0


class GuidanceError(ValueError):
    """Bad guidance law name or gains: the message names the field and the fix."""


class PathInput(NamedTuple):
    """The part of a :class:`groundstation.mission.path.TrackState` guidance needs (a TrackState works
    as is)."""

    segment_index: int
    cross_track_error_m: float
    path_heading_rad: float
    curvature_1pm: float


class VehicleKinematics(NamedTuple):
    """The vehicle as telemetry shows it, NED."""

    north_m: float
    east_m: float
    yaw_rad: float
    speed_mps: float
    course_rad: float | None = None  # direction of the velocity over ground; None if unknown


class GuidanceOutput(NamedTuple):
    heading_ref_rad: float  # [-pi, pi)
    speed_ref_mps: float  # >= 0


def check_positive(obj: Any, name: str, allow_zero: bool = False) -> None:
    value = getattr(obj, name)
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (isinstance(value, int | float) and math.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise GuidanceError(f"{type(obj).__name__}.{name} = {value!r}: must be a finite number {bound}")


def feed_forward(curvature_1pm: float, speed_mps: float, time_s: float) -> float:
    ff = curvature_1pm * speed_mps * time_s
    return min(FF_LIMIT_RAD, max(-FF_LIMIT_RAD, ff))


class IntegratingLaw:
    """The memory an integrating law keeps: its integral [m s or m], cleared on a segment switch when
    the gains ask (``reset_integral_on_switch``), so one segment's offset does not bias the next."""

    def __init__(self) -> None:
        self.integral = 0.0
        self._segment: int | None = None

    def reset(self) -> None:
        self.integral = 0.0
        self._segment = None

    def _on_segment(self, segment_index: int, reset_on_switch: bool) -> None:
        if reset_on_switch and self._segment is not None and segment_index != self._segment:
            self.integral = 0.0
        self._segment = segment_index
