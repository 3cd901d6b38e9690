"""Missions: the mission file format (reader), the dataclasses it builds (schema), and the paths the
vehicles follow (path geometry and tracker, builders)."""

from groundstation.mission.reader import (
    SCHEMA,
    load_mission,
    parse_mission,
    shipped_missions,
)
from groundstation.mission.schema import (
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
    "SCHEMA",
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
