"""VehicleLink: the ground station's MAVLink connection to one vehicle (SITL or real).

Any pymavlink ``mavutil`` connection string works (``tcp:127.0.0.1:5760``, ``udpin:0.0.0.0:14550``,
``udpout:...``). Only standard MAVLink 2 / ardupilotmega messages are used, so the same link drives
ArduPilot SITL or a real autopilot. Every wait has a bound and raises ``LinkError`` naming what
did not arrive.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

# SET_POSITION_TARGET_* type_mask bits (MAVLink POSITION_TARGET_TYPEMASK).
_IGNORE_POS = 0b000000000111
_IGNORE_VEL = 0b000000111000
_IGNORE_ACC = 0b000111000000
_IGNORE_YAW = 0b010000000000
_IGNORE_YAW_RATE = 0b100000000000
MASK_VELOCITY_YAW = _IGNORE_POS | _IGNORE_ACC | _IGNORE_YAW_RATE
MASK_POSITION_YAW = _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW_RATE
# Every field ignored: in lockstep it advances the vehicle's clock one frame and changes nothing.
MASK_TICK = _IGNORE_POS | _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW | _IGNORE_YAW_RATE

# What ``VehicleTelemetry`` is built from, and how often it is needed (s; -1 = off); HEARTBEAT,
# COMMAND_ACK and STATUSTEXT are not streams. Everything else a vehicle streams by default (GPS,
# SYS_STATUS, VFR_HUD, ...) costs the vehicle an encode and this side a parse per message and
# is not read here: ``use_streams(ground_station_streams(frame_s))`` switches it off (docs/performance.md).
UNUSED_STREAMS = (
    "SYS_STATUS",
    "GPS_RAW_INT",
    "NAV_CONTROLLER_OUTPUT",
    "POSITION_TARGET_LOCAL_NED",
    "GLOBAL_POSITION_INT",
    "VFR_HUD",
    "SYSTEM_TIME",
    "BATTERY_STATUS",
    "SERVO_OUTPUT_RAW",
    "MISSION_CURRENT",
    # What an ArduPilot vehicle also streams (its RAW_SENS, EXT_STAT, EXTRA1, EXTRA3, RC_CHAN groups).
    "RAW_IMU",
    "SCALED_IMU",
    "SCALED_PRESSURE",
    "POWER_STATUS",
    "MEMINFO",
    "AHRS2",
    "EKF_STATUS_REPORT",
    "VIBRATION",
    "RC_CHANNELS",
    # The simulator's truth (a SITL's SIM_STATE / SIMSTATE, docs/estimation.md): off unless a run asks
    # for it; VehicleTelemetry keeps SIM_STATE's apart from the vehicle's own estimate.
    "SIMSTATE",
    "SIM_STATE",
)


def ground_station_streams(frame_s: float, *, truth: bool = False) -> dict[str, float]:
    """Stream intervals [s] for a ground station running one guidance frame every ``frame_s``:
    position and attitude once a frame, landed state once a second, the rest off; with ``truth`` (the
    vehicle navigates on an estimate) also the simulator's SIM_STATE once a frame
    (groundstation.vehicles.truth) and GPS_RAW_INT once a second (its h_acc: the safety margin)."""
    intervals = {"LOCAL_POSITION_NED": frame_s, "ATTITUDE": frame_s, "EXTENDED_SYS_STATE": 1.0}
    intervals.update({name: -1.0 for name in UNUSED_STREAMS})
    if truth:
        intervals["SIM_STATE"] = frame_s
        intervals["GPS_RAW_INT"] = 1.0  # its h_acc, for the safety layer's margin (changes slowly)
    return intervals


_READ_CHUNK_B = 65536


class LinkError(RuntimeError):
    """A vehicle did not answer as expected within its bound."""


@dataclass
class VehicleTelemetry:
    """The latest of what the vehicle reported (NED, SI units, sim time from time_boot_ms)."""

    time_boot_ms: int = -1
    north_m: float = math.nan
    east_m: float = math.nan
    down_m: float = math.nan
    vn_mps: float = math.nan
    ve_mps: float = math.nan
    vd_mps: float = math.nan
    roll_rad: float = math.nan
    pitch_rad: float = math.nan
    yaw_rad: float = math.nan
    armed: bool = False
    custom_mode: int = -1
    mav_type: int = -1
    landed_state: int = 0
    # SIM_STATE (a SITL's truth, never the vehicle's estimate): geodetic position, NED velocity, attitude.
    truth_lat_deg: float = math.nan
    truth_lon_deg: float = math.nan
    truth_alt_m: float = math.nan
    truth_vn_mps: float = math.nan
    truth_ve_mps: float = math.nan
    truth_vd_mps: float = math.nan
    truth_roll_rad: float = math.nan
    truth_pitch_rad: float = math.nan
    truth_yaw_rad: float = math.nan
    # time_boot_ms of the LOCAL_POSITION_NED that came after the last SIM_STATE (-1: none yet): SIM_STATE
    # has no time stamp of its own; a SITL sends it before the LOCAL_POSITION_NED of the same instant.
    truth_time_boot_ms: int = -1
    truth_pending: bool = False
    # GPS_RAW_INT's h_acc: the receiver's own horizontal accuracy estimate [m] (NaN: none reported). What
    # the safety layer counts as the vehicle's position uncertainty while it navigates on an estimate.
    gnss_h_acc_m: float = math.nan
    statustext: list[tuple[int, str]] = field(default_factory=list)

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vn_mps, self.ve_mps)


class VehicleLink:
    """One MAVLink connection to one vehicle (its system id ``target_system``)."""

    def __init__(self, connection: str, *, source_system: int = 255, timeout_s: float = 10.0) -> None:
        self.connection = connection
        self.timeout_s = timeout_s
        try:
            self.mav = mavutil.mavlink_connection(
                connection,
                source_system=source_system,
                source_component=mavlink.MAV_COMP_ID_MISSIONPLANNER,
                dialect="ardupilotmega",
                autoreconnect=False,
            )
        except Exception as exc:  # pymavlink raises assorted types for a bad or unreachable device
            raise LinkError(f"cannot open MAVLink connection {connection!r}: {exc}") from exc
        self.telemetry = VehicleTelemetry()
        self.closed_reason: str | None = None
        if hasattr(self.mav, "handle_eof"):
            # pymavlink's TCP link prints and retries on a closed socket; a vehicle that has gone is
            # reported once, as a LinkError, instead.
            self.mav.handle_eof = lambda: self._peer_closed("connection closed by the vehicle")
            self.mav.handle_disconnect = lambda: self._peer_closed("connection reset by the vehicle")
        self.target_system = 0
        self.target_component = 1
        self._acks: dict[int, int] = {}
        # Chunked reads need a socket-like connection whose recv(n) returns what has arrived.
        self._chunked = isinstance(self.mav, mavutil.mavtcp | mavutil.mavudp)

    def _peer_closed(self, why: str) -> None:
        self.closed_reason = why
        raise LinkError(f"{self.connection}: {why}")

    # ----------------------------------------------------------------- receiving
    def _handle(self, msg) -> None:
        t = msg.get_type()
        tel = self.telemetry
        if t == "HEARTBEAT":
            if msg.get_srcComponent() != 1 and self.target_system:
                return
            if msg.type == mavlink.MAV_TYPE_GCS:
                return
            if not self.target_system:
                self.target_system = msg.get_srcSystem()
            if msg.get_srcSystem() != self.target_system:
                return
            tel.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            tel.custom_mode = msg.custom_mode
            tel.mav_type = msg.type
            return
        if self.target_system and msg.get_srcSystem() != self.target_system:
            return
        if t == "LOCAL_POSITION_NED":
            tel.time_boot_ms = msg.time_boot_ms
            tel.north_m, tel.east_m, tel.down_m = msg.x, msg.y, msg.z
            tel.vn_mps, tel.ve_mps, tel.vd_mps = msg.vx, msg.vy, msg.vz
            if tel.truth_pending:
                tel.truth_time_boot_ms, tel.truth_pending = msg.time_boot_ms, False
        elif t == "ATTITUDE":
            tel.roll_rad, tel.pitch_rad, tel.yaw_rad = msg.roll, msg.pitch, msg.yaw
        elif t == "SIM_STATE":
            tel.truth_lat_deg, tel.truth_lon_deg = msg.lat_int * 1e-7, msg.lon_int * 1e-7
            tel.truth_alt_m = msg.alt
            tel.truth_vn_mps, tel.truth_ve_mps, tel.truth_vd_mps = msg.vn, msg.ve, msg.vd
            tel.truth_roll_rad, tel.truth_pitch_rad, tel.truth_yaw_rad = msg.roll, msg.pitch, msg.yaw
            tel.truth_pending = True
        elif t == "GPS_RAW_INT":
            h_acc_mm = getattr(msg, "h_acc", 0)  # a MAVLink 2 extension: 0 = not reported
            tel.gnss_h_acc_m = h_acc_mm * 1e-3 if h_acc_mm and msg.fix_type >= 3 else math.nan
        elif t == "EXTENDED_SYS_STATE":
            tel.landed_state = msg.landed_state
        elif t == "COMMAND_ACK":
            self._acks[msg.command] = msg.result
        elif t == "STATUSTEXT":
            tel.statustext.append((msg.severity, msg.text))
            del tel.statustext[:-50]

    def pump(self, *, block_s: float = 0.0) -> int:
        """Read what has arrived (waiting up to ``block_s`` for the first message); returns the count."""
        if not self._chunked:
            return self._pump_by_message(block_s)
        n = self._read_available()
        if n == 0 and block_s > 0.0:
            self.mav.select(block_s)
            n = self._read_available()
        return n

    def _pump_by_message(self, block_s: float) -> int:
        n = 0
        msg = self.mav.recv_match(blocking=block_s > 0.0, timeout=block_s if block_s > 0.0 else None)
        while msg is not None:
            if msg.get_type() != "BAD_DATA":
                self._handle(msg)
                n += 1
            msg = self.mav.recv_match(blocking=False)
        return n

    def _read_available(self) -> int:
        """Everything the socket holds, read in large chunks and parsed in one go. pymavlink's
        ``recv_match`` reads each message with two ``recv`` calls of the exact length; on a lockstep
        link that is most of this side's receive cost. Messages go through ``post_message`` as
        there, so mavutil's own state (``messages``, sequence and loss counters) stays right."""
        mav = self.mav
        n = 0
        for _ in range(64):  # bounded: a vehicle flooding the link cannot starve the others
            data = mav.recv(_READ_CHUNK_B)
            if not data:
                break
            if mav.first_byte:
                mav.auto_mavlink_version(data)
            msgs = mav.mav.parse_buffer(data)
            if not msgs:
                continue
            for msg in msgs:
                mav.post_message(msg)
                if msg.get_type() != "BAD_DATA":
                    self._handle(msg)
                    n += 1
        return n

    def use_streams(self, intervals_s: dict[str, float], *, poke: Callable[[], None] | None = None) -> None:
        """SET_MESSAGE_INTERVAL for each stream (interval in s; <= 0 = off). A vehicle that refuses
        one (an older firmware) keeps its default for it; nothing else depends on the answer."""
        for name, interval in intervals_s.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}", None)
            if msg_id is None:
                raise ValueError(f"use_streams: {name!r} is not a MAVLink message name")
            us = -1.0 if interval <= 0 else interval * 1e6
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), us, poke=poke)

    def wait(
        self,
        what: str,
        predicate: Callable[[VehicleTelemetry], bool],
        timeout_s: float | None = None,
        *,
        poke: Callable[[], None] | None = None,
    ) -> None:
        """Pump until ``predicate(telemetry)`` holds; ``poke`` is called between reads (e.g. a clock tick)."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while not predicate(self.telemetry):
            if self.closed_reason is not None:
                raise LinkError(f"{self.connection}: {self.closed_reason} while waiting for {what}")
            if time.monotonic() > deadline:
                raise LinkError(f"{self.connection}: timed out waiting for {what}")
            if poke is not None:
                poke()
            self.pump(block_s=0.05)

    def wait_heartbeat(self, timeout_s: float | None = None) -> None:
        self.wait("a heartbeat", lambda tel: self.target_system != 0 and tel.mav_type >= 0, timeout_s)
        self.mav.target_system = self.target_system
        self.mav.target_component = self.target_component

    def wait_position_after(self, time_boot_ms: int, timeout_s: float | None = None) -> None:
        """Wait for LOCAL_POSITION_NED stamped at or after ``time_boot_ms`` (lockstep frame end)."""
        self.wait(
            f"LOCAL_POSITION_NED at t >= {time_boot_ms} ms",
            lambda tel: tel.time_boot_ms >= time_boot_ms,
            timeout_s,
        )

    # ----------------------------------------------------------------- commands
    @property
    def is_copter(self) -> bool:
        return self.telemetry.mav_type == mavlink.MAV_TYPE_QUADROTOR

    def mode_number(self, name: str) -> int:
        mapping = mavutil.mode_mapping_acm if self.is_copter else mavutil.mode_mapping_rover
        for number, mode_name in mapping.items():
            if mode_name == name.upper():
                return number
        raise LinkError(f"mode {name!r} unknown for this vehicle; known: {', '.join(mapping.values())}")

    def mode_name(self) -> str:
        mapping = mavutil.mode_mapping_acm if self.is_copter else mavutil.mode_mapping_rover
        return mapping.get(self.telemetry.custom_mode, f"MODE({self.telemetry.custom_mode})")

    def command(
        self,
        command: int,
        *params: float,
        timeout_s: float | None = None,
        poke: Callable[[], None] | None = None,
    ) -> int:
        """Send COMMAND_LONG and return the MAV_RESULT of its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        self._acks.pop(command, None)
        self.mav.mav.command_long_send(self.target_system, self.target_component, command, 0, *p)
        self.wait(
            f"COMMAND_ACK for command {command}", lambda _tel: command in self._acks, timeout_s, poke=poke
        )
        return self._acks.pop(command)

    def _require(self, result: int, what: str) -> None:
        if result != mavlink.MAV_RESULT_ACCEPTED:
            reasons = "; ".join(text for _sev, text in self.telemetry.statustext[-3:])
            raise LinkError(
                f"{self.connection}: {what} refused (MAV_RESULT {result}){': ' + reasons if reasons else ''}"
            )

    def set_mode(self, name: str, *, poke: Callable[[], None] | None = None) -> None:
        number = self.mode_number(name)
        self._require(
            self.command(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, poke=poke
            ),
            f"mode {name}",
        )
        # ACCEPTED means the mode is in force (ArduPilot acknowledges after switching); the next
        # heartbeat confirms it, but in lockstep that may be a whole second of sim time away.
        self.telemetry.custom_mode = number

    def arm(self, *, force: bool = False, poke: Callable[[], None] | None = None) -> None:
        self._require(
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0, poke=poke), "arming"
        )
        self.telemetry.armed = True

    def disarm(self, *, poke: Callable[[], None] | None = None) -> None:
        self._require(self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, poke=poke), "disarming")

    def takeoff(self, altitude_m: float, *, poke: Callable[[], None] | None = None) -> None:
        self._require(
            self.command(
                mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, altitude_m, poke=poke
            ),
            "takeoff",
        )

    # ----------------------------------------------------------------- setpoints
    def _setpoint(
        self,
        mask: int,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw_rad: float,
        time_boot_ms: int = 0,
    ) -> None:
        self.mav.mav.set_position_target_local_ned_send(
            time_boot_ms,
            self.target_system,
            self.target_component,
            mavlink.MAV_FRAME_LOCAL_NED,
            mask,
            *pos,
            *vel,
            0.0,
            0.0,
            0.0,
            yaw_rad,
            0.0,
        )

    def send_velocity_yaw(self, vn_mps: float, ve_mps: float, vd_mps: float, yaw_rad: float) -> None:
        self._setpoint(MASK_VELOCITY_YAW, (0.0, 0.0, 0.0), (vn_mps, ve_mps, vd_mps), yaw_rad)

    def send_position_yaw(self, north_m: float, east_m: float, down_m: float, yaw_rad: float) -> None:
        self._setpoint(MASK_POSITION_YAW, (north_m, east_m, down_m), (0.0, 0.0, 0.0), yaw_rad)

    def send_param(self, name: str, value: float) -> None:
        """PARAM_SET, not waited for: the vehicle answers with PARAM_VALUE, and a lockstep SITL applies
        it before the next setpoint on this link, so it takes effect from the next frame on."""
        self.mav.mav.param_set_send(
            self.target_system,
            self.target_component,
            name.encode("ascii"),
            float(value),
            mavlink.MAV_PARAM_TYPE_REAL32,
        )

    def send_tick(self) -> None:
        """A setpoint that sets nothing: in lockstep it advances the vehicle one frame."""
        self._setpoint(MASK_TICK, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)

    def close(self) -> None:
        try:
            self.mav.close()
        except OSError:
            pass
