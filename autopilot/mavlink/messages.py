"""Telemetry messages built from the firmware's state, and the clamps that keep every field in
its wire range (a non-finite value is sent as 0, never raises).

``TelemetryMessages.build(name, mav, now_s)`` encodes message ``name`` with ``mav`` (any pymavlink
MAVLink object: it only encodes) at sim time ``now_s``. Actuator outputs are reported through the
firmware's ``output_scaling`` (its profile's), so nothing here knows the vehicle class.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.base import Firmware
from autopilot.firmware.setpoints import IGNORE_ALL
from autopilot.geodetic import ned_to_geodetic
from autopilot.mavlink.fields import _boot_ms, _cdeg, _deg7, _finite_or, _i16, _i32, _pwm, _u16
from autopilot.mavlink.missions import mission_current
from autopilot.mavlink.sensor_messages import SensorMessages
from autopilot.mavlink.streams import MSG_IDS

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    # The mission protocol in its INT form only, with fence and rally lists (autopilot.mission).
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL


class TelemetryMessages(SensorMessages):
    """Builds the messages the endpoint streams or sends on request, for one firmware (the
    sensors, estimator and RC messages are ``SensorMessages``')."""

    def __init__(
        self,
        firmware: Firmware,
        sysid: int,
        start_unix_s: float,
        actuator_outputs: Callable[[], Sequence[float]] | None = None,
    ) -> None:
        self.fw = firmware
        self.sysid = sysid
        self.start_unix_s = start_unix_s
        self._actuator_outputs = actuator_outputs
        self._last_velocity: tuple[float, float, float, float] | None = None  # (t, vn, ve, vd): RAW_IMU
        self._builders: dict[str, Callable[[Any, float], Any]] = {
            name: getattr(self, f"_msg_{name.lower()}") for name in MSG_IDS
        }

    def build(self, name: str, mav: Any, now_s: float) -> Any:
        """Message ``name`` now; raises (KeyError, or whatever a broken state raises) on failure."""
        return self._builders[name](mav, now_s)

    def _geo(self) -> tuple[float, float, float]:
        n = self.fw.nav
        if n is None:
            return self.fw.home.lat_deg, self.fw.home.lon_deg, self.fw.home.alt_m
        return ned_to_geodetic(self.fw.home, n.north_m, n.east_m, n.down_m)

    def _msg_heartbeat(self, mav: Any, now_s: float) -> Any:
        fw = self.fw
        return mav.heartbeat_encode(
            fw.mav_type, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, fw.base_mode(), fw.mode, fw.system_status(), 3
        )

    def _msg_sys_status(self, mav: Any, now_s: float) -> Any:
        present, enabled, health = self.fw.sensors()
        volt, amp, pct = self.fw.battery_state()
        return mav.sys_status_encode(
            present, enabled, health, 200, _u16(volt * 1000), _i16(amp * 100), pct, 0, 0, 0, 0, 0, 0
        )

    def _msg_gps_raw_int(self, mav: Any, now_s: float) -> Any:
        fw, n = self.fw, self.fw.nav
        if fw.uses_ekf:
            return self._gps_raw_from_receiver(mav, now_s)
        lat, lon, alt = self._geo()
        ready = fw.ekf_ready
        vel = _u16(n.ground_speed_mps * 100) if n else 0
        cog = _cdeg(math.atan2(n.ve_mps, n.vn_mps)) if n and n.ground_speed_mps > 0.05 else 0
        return mav.gps_raw_int_encode(
            int(now_s * 1e6),
            3 if ready else 1,
            _deg7(lat),
            _deg7(lon),
            _i32(alt * 1000),
            80,
            120,
            vel,
            cog,
            12 if ready else 0,
            _i32(alt * 1000),
            300,
            500,
            100,
            0,
            0,
        )

    def _gps_raw_from_receiver(self, mav: Any, now_s: float) -> Any:
        """AHRS_EKF_TYPE 3: the receiver's last solution (its fix, satellites, accuracy), not the
        estimate; no fix yet: NO_FIX at home."""
        fix = self.fw.ekf.fix if self.fw.ekf is not None else None
        home = self.fw.home
        if fix is None or not fix.has_fix:
            sats = fix.satellites if fix is not None else 0
            return mav.gps_raw_int_encode(int(now_s * 1e6), 1, 0, 0, 0, 65535, 65535, 0, 0, sats, 0, 0, 0, 0,
                                          0, 0)
        lat, lon, alt = ned_to_geodetic(home, fix.north_m, fix.east_m, fix.down_m)
        speed = math.hypot(fix.vn_mps, fix.ve_mps)
        cog = _cdeg(math.atan2(fix.ve_mps, fix.vn_mps)) if speed > 0.05 else 0
        return mav.gps_raw_int_encode(
            int(fix.time_s * 1e6), fix.fix_type, _deg7(lat), _deg7(lon), _i32(alt * 1000), 121, 200,
            _u16(speed * 100), cog, fix.satellites, _i32(alt * 1000), _i32(fix.h_acc_m * 1000),
            _i32(fix.v_acc_m * 1000), _i32(fix.s_acc_mps * 1000), 0, 0,
        )

    def _msg_global_position_int(self, mav: Any, now_s: float) -> Any:
        n = self.fw.nav
        lat, lon, alt = self._geo()
        if n is None:
            return mav.global_position_int_encode(
                _boot_ms(now_s), _deg7(lat), _deg7(lon), _i32(alt * 1000), 0, 0, 0, 0, 0
            )
        return mav.global_position_int_encode(
            _boot_ms(now_s),
            _deg7(lat),
            _deg7(lon),
            _i32(alt * 1000),
            _i32((self.fw.home_ned[2] - n.down_m) * 1000),  # above home
            _i16(n.vn_mps * 100),
            _i16(n.ve_mps * 100),
            _i16(n.vd_mps * 100),
            _cdeg(n.yaw_rad),
        )

    def _msg_local_position_ned(self, mav: Any, now_s: float) -> Any:
        n = self.fw.nav
        if n is None:
            return mav.local_position_ned_encode(_boot_ms(now_s), 0, 0, 0, 0, 0, 0)
        return mav.local_position_ned_encode(
            _boot_ms(now_s), n.north_m, n.east_m, n.down_m, n.vn_mps, n.ve_mps, n.vd_mps
        )

    def _msg_attitude(self, mav: Any, now_s: float) -> Any:
        n = self.fw.nav
        if n is None:
            return mav.attitude_encode(_boot_ms(now_s), 0, 0, 0, 0, 0, 0)
        return mav.attitude_encode(
            _boot_ms(now_s), n.roll_rad, n.pitch_rad, n.yaw_rad, n.p_radps, n.q_radps, n.r_radps
        )

    def _msg_vfr_hud(self, mav: Any, now_s: float) -> Any:
        n = self.fw.nav
        _, _, alt = self._geo()
        if n is None:
            return mav.vfr_hud_encode(0, 0, 0, 0, alt, 0)
        heading = int(round(math.degrees(_finite_or(n.yaw_rad)))) % 360
        return mav.vfr_hud_encode(
            n.ground_speed_mps, n.ground_speed_mps, heading, self._throttle_pct(), alt, -n.vd_mps
        )

    def _outputs(self) -> list[float]:
        if self._actuator_outputs is not None:
            return [float(v) for v in self._actuator_outputs()]
        return list(self.fw.actuators)

    def _throttle_pct(self) -> int:
        out = self._outputs()
        if not out:
            return 0
        return int(min(100, max(0, round(_finite_or(self.fw.output_scaling.throttle_pct(out))))))

    def _msg_extended_sys_state(self, mav: Any, now_s: float) -> Any:
        return mav.extended_sys_state_encode(self.fw.vtol_state(), self.fw.landed_state())

    def _msg_battery_status(self, mav: Any, now_s: float) -> Any:
        volt, amp, pct = self.fw.battery_state()
        cell = _u16(volt * 1000 / 4)
        cells = [cell] * 4 + [65535] * 6
        return mav.battery_status_encode(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            _i16(amp * 100),
            _i32(self.fw.battery_consumed_mah),
            -1,
            pct,
        )

    def _msg_system_time(self, mav: Any, now_s: float) -> Any:
        return mav.system_time_encode(int((self.start_unix_s + now_s) * 1e6), _boot_ms(now_s))

    def _msg_nav_controller_output(self, mav: Any, now_s: float) -> Any:
        o = self.fw.nav_output
        return mav.nav_controller_output_encode(
            0.0,
            0.0,
            _i16(math.degrees(o.nav_bearing_rad)),
            _i16(math.degrees(o.target_bearing_rad)),
            _u16(o.wp_dist_m),
            o.alt_error_m,
            o.speed_error_mps,
            0.0,
        )

    def _msg_position_target_local_ned(self, mav: Any, now_s: float) -> Any:
        t = self.fw.position_target()
        if t is None:
            return mav.position_target_local_ned_encode(
                _boot_ms(now_s), mavlink.MAV_FRAME_LOCAL_NED, IGNORE_ALL, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        return mav.position_target_local_ned_encode(
            _boot_ms(now_s),
            mavlink.MAV_FRAME_LOCAL_NED,
            t.type_mask(),
            t.north_m or 0.0,
            t.east_m or 0.0,
            t.down_m or 0.0,
            t.vn_mps or 0.0,
            t.ve_mps or 0.0,
            t.vd_mps or 0.0,
            0,
            0,
            0,
            t.yaw_rad or 0.0,
            t.yaw_rate_radps or 0.0,
        )

    def _msg_servo_output_raw(self, mav: Any, now_s: float) -> Any:
        out = self._outputs()
        pwm_us = self.fw.output_scaling.pwm_us
        pwm = [_pwm(pwm_us(v)) for v in out]
        pwm = (pwm + [0] * 8)[:8]
        return mav.servo_output_raw_encode(int(now_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _msg_mission_current(self, mav: Any, now_s: float) -> Any:
        return mission_current(mav, self.fw)

    def _msg_home_position(self, mav: Any, now_s: float) -> Any:
        h = self.fw.home_point
        x, y, z = self.fw.home_ned
        return mav.home_position_encode(
            _deg7(h.lat_deg),
            _deg7(h.lon_deg),
            _i32(h.alt_m * 1000),
            x,
            y,
            z,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(now_s * 1e6),
        )

    def _msg_autopilot_version(self, mav: Any, now_s: float) -> Any:
        return mav.autopilot_version_encode(
            CAPABILITIES | self.fw.extra_capabilities,
            FLIGHT_SW_VERSION,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0xC0051A0000000000 | self.sysid,
        )
