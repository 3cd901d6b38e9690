"""Mission items: MISSION_ITEM_INT's fields as a value, what each mission type accepts, and where an
item's position is in the vehicle's NED frame.

Validation follows ArduPilot (docs/reference/ardupilot.md §8.2): ``AP_Mission::sanity_check_params``
(NaN only where a parameter may be "unset", never infinity), ``AP_Mission::mavlink_int_to_mission_cmd``
(unknown command: UNSUPPORTED; a command with a location: latitude, longitude and altitude range and
a global frame, else INVALID_PARAM5_X / INVALID_PARAM6_Y / INVALID_PARAM7 / UNSUPPORTED_FRAME), and the
fence and rally converters of ``MissionItemProtocol_Fence.cpp`` / ``MissionItemProtocol_Rally.cpp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.geodetic import Home, geodetic_to_ned

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
LOCATION_ALT_MAX_M = 83000.0  # ArduPilot's Location keeps altitudes in 24 bits of cm: +-83 km

_C = mavlink  # shorter lines below
# NAV commands the modes fly (AUTO skips any other NAV command, as ArduPilot does).
NAV_COMMANDS = frozenset(
    {
        _C.MAV_CMD_NAV_WAYPOINT,
        _C.MAV_CMD_NAV_LOITER_UNLIM,
        _C.MAV_CMD_NAV_LOITER_TURNS,
        _C.MAV_CMD_NAV_LOITER_TIME,
        _C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        _C.MAV_CMD_NAV_LAND,
        _C.MAV_CMD_NAV_TAKEOFF,
        _C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        _C.MAV_CMD_NAV_DELAY,
    }
)
# DO / CONDITION commands the executor or the modes run.
DO_COMMANDS = frozenset(
    {
        _C.MAV_CMD_DO_JUMP,
        _C.MAV_CMD_DO_CHANGE_SPEED,
        _C.MAV_CMD_DO_SET_HOME,
        _C.MAV_CMD_CONDITION_DELAY,
        _C.MAV_CMD_CONDITION_DISTANCE,
    }
)
# Accepted and stored (ground stations put them in plans) but with nothing to act on here: a camera,
# a gimbal, servos; AUTO passes over them as ArduPilot does over a command the vehicle lacks.
STORED_ONLY = frozenset(
    {
        _C.MAV_CMD_CONDITION_YAW,
        _C.MAV_CMD_DO_SET_ROI,
        _C.MAV_CMD_DO_SET_SERVO,
        _C.MAV_CMD_DO_SET_RELAY,
        _C.MAV_CMD_DO_REPEAT_SERVO,
        _C.MAV_CMD_DO_REPEAT_RELAY,
        _C.MAV_CMD_DO_DIGICAM_CONFIGURE,
        _C.MAV_CMD_DO_DIGICAM_CONTROL,
        _C.MAV_CMD_DO_MOUNT_CONTROL,
        _C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        _C.MAV_CMD_DO_LAND_START,
        _C.MAV_CMD_DO_FENCE_ENABLE,
    }
)
MISSION_COMMANDS = NAV_COMMANDS | DO_COMMANDS | STORED_ONLY
# AP_Mission::stored_in_location: the commands whose x, y, z are a position.
LOCATION_COMMANDS = frozenset(
    {
        _C.MAV_CMD_NAV_WAYPOINT,
        _C.MAV_CMD_NAV_LOITER_UNLIM,
        _C.MAV_CMD_NAV_LOITER_TURNS,
        _C.MAV_CMD_NAV_LOITER_TIME,
        _C.MAV_CMD_NAV_LAND,
        _C.MAV_CMD_NAV_TAKEOFF,
        _C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        _C.MAV_CMD_DO_SET_HOME,
        _C.MAV_CMD_DO_LAND_START,
        _C.MAV_CMD_DO_SET_ROI,
    }
)
# Commands whose param4 may be NaN (a yaw left to the vehicle): AP_Mission::sanity_check_params.
_PARAM4_MAY_BE_NAN = frozenset({_C.MAV_CMD_NAV_WAYPOINT, _C.MAV_CMD_NAV_LAND, _C.MAV_CMD_NAV_TAKEOFF})
# x and y are not a latitude/longitude for these (AP_Mission's MISSION_ITEM conversions).
_XY_NOT_LATLON = frozenset({_C.MAV_CMD_DO_DIGICAM_CONTROL, _C.MAV_CMD_DO_DIGICAM_CONFIGURE})

ABSOLUTE_FRAMES = frozenset({_C.MAV_FRAME_MISSION, _C.MAV_FRAME_GLOBAL, _C.MAV_FRAME_GLOBAL_INT})
RELATIVE_FRAMES = frozenset({_C.MAV_FRAME_GLOBAL_RELATIVE_ALT, _C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
# Above terrain: the simulated ground is flat at home's altitude, so these are relative to home.
TERRAIN_FRAMES = frozenset({_C.MAV_FRAME_GLOBAL_TERRAIN_ALT, _C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_FENCE_FRAMES = (ABSOLUTE_FRAMES - {_C.MAV_FRAME_MISSION}) | RELATIVE_FRAMES | TERRAIN_FRAMES
_FENCE_VERTEX = frozenset(
    {_C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION}
)
FENCE_COMMANDS = _FENCE_VERTEX | {
    _C.MAV_CMD_NAV_FENCE_RETURN_POINT,
    _C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    _C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
}


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT: x/y are latitude/longitude in 1e-7 degrees for location commands."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    @classmethod
    def from_message(cls, msg: Any) -> MissionItem:
        """From a decoded MISSION_ITEM_INT (any object with its fields)."""
        return cls(
            int(msg.seq),
            int(msg.frame),
            int(msg.command),
            int(msg.current),
            int(msg.autocontinue),
            float(msg.param1),
            float(msg.param2),
            float(msg.param3),
            float(msg.param4),
            int(msg.x),
            int(msg.y),
            float(msg.z),
            int(getattr(msg, "mission_type", MISSION)),
        )

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    @property
    def has_location(self) -> bool:
        return self.command in LOCATION_COMMANDS

    def renumbered(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    # ---------------------------------------------------------------- storage (strict JSON)
    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": self.frame,
            "command": self.command,
            "autocontinue": self.autocontinue,
            "params": [_json_float(p) for p in self.params],
            "x": self.x,
            "y": self.y,
            "z": _json_float(self.z),
        }

    @classmethod
    def from_dict(cls, seq: int, data: dict[str, Any], mission_type: int) -> MissionItem:
        p = [float(v) for v in data["params"]]
        return cls(
            seq,
            int(data["frame"]),
            int(data["command"]),
            0,
            int(data.get("autocontinue", 1)),
            *p,
            int(data["x"]),
            int(data["y"]),
            float(data["z"]),
            mission_type,
        )


def _json_float(v: float) -> float | str:
    """Strict JSON has no NaN or infinity: those (an unset param4, a z that is no altitude) are kept
    as the text float() reads back ("nan", "inf", "-inf")."""
    return v if math.isfinite(v) else repr(v)


def check_lat(x: int) -> bool:
    return abs(x) <= 900_000_000


def check_lng(y: int) -> bool:
    return abs(y) <= 1_800_000_000


def _sane_params(item: MissionItem) -> int:
    nan_ok_4 = item.command in _PARAM4_MAY_BE_NAN
    codes = (
        mavlink.MAV_MISSION_INVALID_PARAM1,
        mavlink.MAV_MISSION_INVALID_PARAM2,
        mavlink.MAV_MISSION_INVALID_PARAM3,
        mavlink.MAV_MISSION_INVALID_PARAM4,
    )
    for i, (p, code) in enumerate(zip(item.params, codes, strict=True)):
        if math.isinf(p) or (math.isnan(p) and not (i == 3 and nan_ok_4)):
            return code
    return ACCEPTED


def _check_location(item: MissionItem, frames: frozenset[int]) -> int:
    if not check_lat(item.x):
        return mavlink.MAV_MISSION_INVALID_PARAM5_X
    if not check_lng(item.y):
        return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if math.isnan(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if item.frame not in frames:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    return ACCEPTED


def validate(item: MissionItem) -> int:
    """The MAV_MISSION_RESULT for storing ``item`` in its mission type's list."""
    if item.mission_type == FENCE:
        return _validate_fence(item)
    if item.mission_type == RALLY:
        return _validate_rally(item)
    if item.command not in MISSION_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    result = _sane_params(item)
    if result != ACCEPTED:
        return result
    if item.has_location:
        return _check_location(item, ABSOLUTE_FRAMES | RELATIVE_FRAMES | TERRAIN_FRAMES)
    return ACCEPTED


def _validate_fence(item: MissionItem) -> int:
    if item.frame not in _FENCE_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if not math.isfinite(item.param1):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if item.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.command in _FENCE_VERTEX and not 0 <= item.param1 <= 255:
        return mavlink.MAV_MISSION_INVALID_PARAM1  # the vertex count
    return ACCEPTED


def _validate_rally(item: MissionItem) -> int:
    if item.command != mavlink.MAV_CMD_NAV_RALLY_POINT:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame not in RELATIVE_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if not check_lat(item.x):
        return mavlink.MAV_MISSION_INVALID_PARAM5_X
    if not check_lng(item.y):
        return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if not (math.isfinite(item.z) and -32768 <= item.z <= 32767):
        return mavlink.MAV_MISSION_INVALID_PARAM7  # ArduPilot keeps rally altitudes in 16 bits
    return ACCEPTED


# -------------------------------------------------------------------- MISSION_ITEM (float x, y)
def from_float_item(msg: Any) -> tuple[MissionItem | None, int]:
    """A MISSION_ITEM converted to MISSION_ITEM_INT as ArduPilot does
    (AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT): degrees times 1e7, latitude and longitude
    checked first. Returns (item, MAV_MISSION_ACCEPTED) or (None, the refusal)."""
    command = int(msg.command)
    x, y = float(msg.x), float(msg.y)
    if command in _XY_NOT_LATLON:
        xi, yi = _to_int(x), _to_int(y)
    else:
        if not (math.isfinite(x) and abs(x) <= 90.0):
            return None, mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (math.isfinite(y) and abs(y) <= 180.0):
            return None, mavlink.MAV_MISSION_INVALID_PARAM6_Y
        xi, yi = int(round(x * 1e7)), int(round(y * 1e7))
    item = MissionItem(
        int(msg.seq),
        int(msg.frame),
        command,
        int(msg.current),
        int(msg.autocontinue),
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
        xi,
        yi,
        float(msg.z),
        int(getattr(msg, "mission_type", MISSION)),
    )
    return item, ACCEPTED


def _to_int(v: float) -> int:
    return int(v) if math.isfinite(v) and abs(v) < 2**31 else 0


def float_xy(item: MissionItem) -> tuple[float, float]:
    """x, y as MISSION_ITEM carries them (degrees for a location)."""
    if item.command in _XY_NOT_LATLON:
        return float(item.x), float(item.y)
    return item.x * 1e-7, item.y * 1e-7


# -------------------------------------------------------------------- positions
def altitude_amsl(item: MissionItem, home_alt_m: float) -> float:
    """The item's altitude above mean sea level: relative and terrain frames add home's."""
    if item.frame in RELATIVE_FRAMES or item.frame in TERRAIN_FRAMES:
        return item.z + home_alt_m
    return item.z


def item_ned(
    item: MissionItem, origin: Home, home_alt_m: float, here: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Where a location item points in the NED frame of ``origin`` (the EKF origin). A zero
    latitude and longitude means the current position, a zero altitude the current altitude (ArduPilot's
    ``Location::sanitize`` and ``ModeAuto::loc_from_cmd``); ``here`` is the vehicle's NED position."""
    if item.x == 0 and item.y == 0:
        north, east = here[0], here[1]
    else:
        north, east, _ = geodetic_to_ned(origin, item.lat_deg, item.lon_deg, origin.alt_m)
    down = here[2] if item.z == 0 else origin.alt_m - altitude_amsl(item, home_alt_m)
    return north, east, down
