"""Guided setpoints: what a SET_POSITION_TARGET_* asks for, decoded into a ``GuidedTarget`` in {G}.

The type-mask bits and frames are MAVLink's (docs/reference/ardupilot.md §2.1). Decoding refuses,
with the reason the firmware reports, what no vehicle here can fly: x without y, no usable field,
non-finite values and absurd magnitudes. Whether the current mode takes the target is the
firmware's and the mode's business, not this module's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.geodetic import Home, geodetic_to_ned
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

# POSITION_TARGET_TYPEMASK bits (set = ignore), docs/reference/ardupilot.md §2.1.
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_ACCEL = 64 | 128 | 256
FORCE_SET = 512
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
IGNORE_ALL = 0x0DFF  # every field ignored (FORCE_SET aside): a pure clock tick

# Limits beyond which a setpoint is "absurd" for these vehicles, not merely ambitious.
ABSURD_DISTANCE_M = 100_000.0
ABSURD_SPEED_MPS = 100.0
ABSURD_YAW_RATE_RADPS = 20.0

# SET_POSITION_TARGET_LOCAL_NED frames -> (relative to the vehicle's position, rotated by its yaw).
LOCAL_FRAMES: dict[int, tuple[bool, bool]] = {
    mavlink.MAV_FRAME_LOCAL_NED: (False, False),
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED: (True, False),
    mavlink.MAV_FRAME_BODY_NED: (False, True),
    mavlink.MAV_FRAME_BODY_OFFSET_NED: (True, True),
}
# SET_POSITION_TARGET_GLOBAL_INT frames: altitude above home, or above mean sea level.
GLOBAL_RELATIVE_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
GLOBAL_ABSOLUTE_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})


@dataclass(frozen=True, slots=True)
class GuidedTarget:
    """What a guided setpoint asks for, in {G} (NED from home). None = not commanded."""

    received_s: float
    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    vn_mps: float | None = None
    ve_mps: float | None = None
    vd_mps: float | None = None
    yaw_rad: float | None = None
    yaw_rate_radps: float | None = None

    @property
    def has_position(self) -> bool:
        return self.north_m is not None

    @property
    def has_velocity(self) -> bool:
        return self.vn_mps is not None

    @property
    def times_out(self) -> bool:
        """Velocity, heading and rate targets expire after GUID_TIMEOUT; position targets persist."""
        return not self.has_position

    def type_mask(self) -> int:
        mask = IGNORE_ACCEL
        if self.north_m is None:
            mask |= IGNORE_X | IGNORE_Y
        if self.down_m is None:
            mask |= IGNORE_Z
        if self.vn_mps is None:
            mask |= IGNORE_VX | IGNORE_VY
        if self.vd_mps is None:
            mask |= IGNORE_VZ
        if self.yaw_rad is None:
            mask |= IGNORE_YAW
        if self.yaw_rate_radps is None:
            mask |= IGNORE_YAW_RATE
        return mask


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a setpoint was not taken: the STATUSTEXT and the key it is rate-limited under."""

    text: str
    key: str


def global_to_ned(
    frame: int, type_mask: int, lat_int: int, lon_int: int, alt_m: float, home: Home
) -> tuple[float, float, float] | Refusal:
    """The {G} position of a SET_POSITION_TARGET_GLOBAL_INT in one of the global frames
    (NaN when its position fields are ignored)."""
    pos = (math.nan, math.nan, math.nan)
    if (type_mask & (IGNORE_X | IGNORE_Y | IGNORE_Z)) != (IGNORE_X | IGNORE_Y | IGNORE_Z):
        lat, lon = lat_int * 1e-7, lon_int * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or not math.isfinite(alt_m):
            return Refusal("Guided: bad lat/lon target ignored", "absurd")
        amsl = alt_m + home.alt_m if frame in GLOBAL_RELATIVE_FRAMES else alt_m
        pos = geodetic_to_ned(home, lat, lon, amsl)
    return pos


def decode(
    mask: int,
    pos: tuple[float, float, float],
    vel: tuple[float, float, float],
    yaw: float,
    yaw_rate: float,
    *,
    offset: bool,
    body: bool,
    nav: NavState | None,
    now_s: float,
) -> GuidedTarget | Refusal | None:
    """The target the fields not ignored by ``mask`` ask for; ``offset`` = relative to the
    vehicle's position, ``body`` = rotated by its yaw. None when there is no navigation state yet
    (nothing to be relative to): dropped without a word."""
    use_x, use_y, use_z = not mask & IGNORE_X, not mask & IGNORE_Y, not mask & IGNORE_Z
    use_v = not mask & IGNORE_VX or not mask & IGNORE_VY
    use_vz = not mask & IGNORE_VZ
    use_yaw, use_rate = not mask & IGNORE_YAW, not mask & IGNORE_YAW_RATE
    if use_x != use_y:
        return Refusal("Setpoint ignored: x and y must come together", "mask")
    used = [
        c
        for c, u in (
            (pos[0], use_x),
            (pos[1], use_y),
            (pos[2], use_z),
            (vel[0], use_v),
            (vel[1], use_v),
            (vel[2], use_vz),
            (yaw, use_yaw),
            (yaw_rate, use_rate),
        )
        if u
    ]
    if not used:
        return Refusal("Setpoint ignored: no usable field", "mask")
    if not all(math.isfinite(c) for c in used):
        return Refusal("Setpoint ignored: non-finite value", "nan")
    if (
        use_x
        and max(abs(pos[0]), abs(pos[1])) > ABSURD_DISTANCE_M
        or use_z
        and abs(pos[2]) > ABSURD_DISTANCE_M
        or use_v
        and math.hypot(vel[0], vel[1]) > ABSURD_SPEED_MPS
        or use_vz
        and abs(vel[2]) > ABSURD_SPEED_MPS
        or use_rate
        and abs(yaw_rate) > ABSURD_YAW_RATE_RADPS
    ):
        return Refusal("Setpoint ignored: absurd value", "absurd")
    if nav is None:
        return None
    c, s = math.cos(nav.yaw_rad), math.sin(nav.yaw_rad)
    north = east = down = vn = ve = vd = None
    if use_x:
        x, y = pos[0], pos[1]
        if body:
            x, y = c * x - s * y, s * x + c * y
        if offset:
            x, y = nav.north_m + x, nav.east_m + y
        north, east = x, y
    if use_z:
        down = pos[2] + (nav.down_m if offset else 0.0)
    if use_v:
        vx, vy = vel[0], vel[1]
        if body:
            vx, vy = c * vx - s * vy, s * vx + c * vy
        vn, ve = vx, vy
    if use_vz:
        vd = vel[2]
    return GuidedTarget(
        received_s=now_s,
        north_m=north,
        east_m=east,
        down_m=down,
        vn_mps=vn,
        ve_mps=ve,
        vd_mps=vd,
        yaw_rad=wrap_pi(yaw) if use_yaw else None,
        yaw_rate_radps=yaw_rate if use_rate and not use_yaw else None,
    )
