"""Missions: the mission file format (reader), the dataclasses it builds (schema), and the paths the
vehicles follow (path geometry and tracker, builders)."""

from groundstation.mission.reader import (
    DEFAULT_GUIDANCE,
    SCHEMA,
    VEHICLE_CLASSES,
    load_mission,
    parse_mission,
    shipped_missions,
)
from groundstation.mission.schema import (
    DEFAULT_MIN_TURN_DIAMETER_M,
    ArcSpec,
    ClockSpec,
    CoordinationSpec,
    GuidanceSpec,
    Home,
    LineSpec,
    Mission,
    MissionError,
    NetworkSpec,
    PathSpec,
    StartPose,
    VehicleSpec,
)

__all__ = [
    "DEFAULT_GUIDANCE",
    "DEFAULT_MIN_TURN_DIAMETER_M",
    "SCHEMA",
    "VEHICLE_CLASSES",
    "ArcSpec",
    "ClockSpec",
    "CoordinationSpec",
    "GuidanceSpec",
    "Home",
    "LineSpec",
    "Mission",
    "MissionError",
    "NetworkSpec",
    "PathSpec",
    "StartPose",
    "VehicleSpec",
    "load_mission",
    "parse_mission",
    "shipped_missions",
]
