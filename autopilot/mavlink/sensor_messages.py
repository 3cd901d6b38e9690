"""The sensor, estimator, power and RC messages ArduPilot streams (docs/reference/ardupilot.md §12),
from what the simulated vehicle knows: a mixin of ``TelemetryMessages`` (messages.py).

- RAW_IMU / SCALED_IMU: the specific force in the body frame (the velocity change since the last
  report, minus gravity; -1000 mG on z at rest, level), body rates and a fixed Earth field rotated
  into the body (the IMU and magnetometer are ideal: no noise, no bias);
- SCALED_PRESSURE: the ISA pressure and temperature at the vehicle's altitude above sea level;
- VIBRATION: zero (nothing vibrates in the simulation), no clipping;
- EKF_STATUS_REPORT: ArduPilot's healthy flags once the EKF is up (attitude, velocities, positions,
  predicted positions), attitude only before, and small constant variances;
- POWER_STATUS, MEMINFO: a 5 V supply with the brick valid, fixed free memory;
- EKF_STATUS_REPORT with AHRS_EKF_TYPE 3: the EKF's flags (aiding, constant-position mode, GPS
  glitching) and the square roots of its innovation test ratios, as EKF3 reports them;
- SIM_STATE and SIMSTATE: the simulator's truth (``Firmware.sim_truth``), apart from every other
  message, which reports the estimate (as ArduPilot SITL's simulator sends them);
- AHRS2: the estimator's attitude and position (the one estimator here);
- RC_CHANNELS: the RC input (autopilot/rc.py), RSSI 255 = unknown;
- FENCE_STATUS: while the fence is enabled only (as ArduPilot's ``fence_send_mavlink_status``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.ekf import Aiding, quat_from_euler
from autopilot.geodetic import ned_to_geodetic
from autopilot.mavlink.fields import _boot_ms, _deg7, _finite_or, _i16, _i32, _u16

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

GRAVITY_MPS2 = 9.80665  # GRAVITY_MSS
# Earth's field near Lisbon (WMM, north/east/down, milligauss): fixed, wherever the vehicle is.
EARTH_FIELD_MGAUSS = (276.0, -8.0, 340.0)
EKF_HEALTHY = (
    mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT | mavlink.EKF_POS_HORIZ_REL
    | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS | mavlink.EKF_PRED_POS_HORIZ_REL
    | mavlink.EKF_PRED_POS_HORIZ_ABS
)
EKF_STARTING = mavlink.EKF_ATTITUDE | mavlink.EKF_CONST_POS_MODE
EKF_VARIANCE = 0.02
FREE_MEMORY_B = 131072


def isa(alt_m: float) -> tuple[float, float]:
    """(pressure hPa, temperature degC) of the ISA troposphere at ``alt_m`` above sea level."""
    t = 15.0 - 0.0065 * alt_m
    p = 1013.25 * max(0.0, 1.0 - 2.25577e-5 * alt_m) ** 5.25588
    return p, t


def to_body(
    n: float, e: float, d: float, roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """A NED vector in the body frame (R^T v, ZYX Euler angles); the simulated sensors use it too."""
    cr, sr, cp = math.cos(roll), math.sin(roll), math.cos(pitch)
    sp, cy, sy = math.sin(pitch), math.cos(yaw), math.sin(yaw)
    x = cp * cy * n + cp * sy * e - sp * d
    y = (sr * sp * cy - cr * sy) * n + (sr * sp * sy + cr * cy) * e + sr * cp * d
    z = (cr * sp * cy + sr * sy) * n + (cr * sp * sy - sr * cy) * e + cr * cp * d
    return x, y, z


class SensorMessages:
    """Builders ``_msg_<name>`` for the messages above (``self.fw`` is the firmware)."""

    fw: Firmware
    _last_velocity: tuple[float, float, float, float] | None

    def _imu(self) -> tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int], int]:
        n = self.fw.nav
        if n is None:
            return (0, 0, -1000), (0, 0, 0), (0, 0, 0), 2500
        last = self._last_velocity
        a = (0.0, 0.0, 0.0)
        if last is not None and n.time_s > last[0]:
            dt = n.time_s - last[0]
            a = ((n.vn_mps - last[1]) / dt, (n.ve_mps - last[2]) / dt, (n.vd_mps - last[3]) / dt)
        self._last_velocity = (n.time_s, n.vn_mps, n.ve_mps, n.vd_mps)
        att = (n.roll_rad, n.pitch_rad, n.yaw_rad)
        f = to_body(a[0], a[1], a[2] - GRAVITY_MPS2, *att)
        acc = tuple(_i16(v * 1000.0 / GRAVITY_MPS2) for v in f)
        gyro = tuple(_i16(v * 1000.0) for v in (n.p_radps, n.q_radps, n.r_radps))
        mag = tuple(_i16(v) for v in to_body(*EARTH_FIELD_MGAUSS, *att))
        _, alt = self._alt()
        return acc, gyro, mag, _i16(isa(alt)[1] * 100)  # type: ignore[return-value]

    def _alt(self) -> tuple[Any, float]:
        n = self.fw.nav
        home = self.fw.home
        return n, home.alt_m if n is None else home.alt_m - n.down_m

    def _msg_raw_imu(self, mav: Any, now_s: float) -> Any:
        acc, gyro, mag, temp = self._imu()
        return mav.raw_imu_encode(int(now_s * 1e6), *acc, *gyro, *mag, 0, temp)

    def _msg_scaled_imu(self, mav: Any, now_s: float) -> Any:
        acc, gyro, mag, temp = self._imu()
        return mav.scaled_imu_encode(_boot_ms(now_s), *acc, *gyro, *mag, temp)

    def _msg_scaled_pressure(self, mav: Any, now_s: float) -> Any:
        _, alt = self._alt()
        p, t = isa(_finite_or(alt))
        return mav.scaled_pressure_encode(_boot_ms(now_s), p, 0.0, _i16(t * 100), 0)

    def _msg_vibration(self, mav: Any, now_s: float) -> Any:
        return mav.vibration_encode(int(now_s * 1e6), 0.0, 0.0, 0.0, 0, 0, 0)

    def _msg_ekf_status_report(self, mav: Any, now_s: float) -> Any:
        fw = self.fw
        ekf = fw.ekf
        if fw.uses_ekf and ekf is not None:
            vel, pos, hgt, mag = (_finite_or(v) for v in ekf.variances())
            return mav.ekf_status_report_encode(ekf_flags(ekf, now_s), vel, pos, hgt, mag, 0.0, 0.0)
        flags = EKF_HEALTHY if fw.ekf_ready else EKF_STARTING
        v = EKF_VARIANCE
        return mav.ekf_status_report_encode(flags, v, v, v, v, 0.0, 0.0)

    def _sim_truth(self) -> tuple[Any, float, float, float]:
        fw = self.fw
        n = fw.sim_truth if fw.sim_truth is not None else fw.nav
        if n is None:
            return None, fw.home.lat_deg, fw.home.lon_deg, fw.home.alt_m
        lat, lon, alt = ned_to_geodetic(fw.home, n.north_m, n.east_m, n.down_m)
        return n, lat, lon, alt

    def _msg_sim_state(self, mav: Any, now_s: float) -> Any:
        """The truth: attitude (and its quaternion), body rates, position, NED velocity; no
        accelerations (0)."""
        n, lat, lon, alt = self._sim_truth()
        if n is None:
            return mav.sim_state_encode(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                        lat, lon, alt, 0.0, 0.0, 0.0, 0.0, 0.0, _deg7(lat), _deg7(lon))
        q = quat_from_euler(n.roll_rad, n.pitch_rad, n.yaw_rad)
        return mav.sim_state_encode(*q, n.roll_rad, n.pitch_rad, n.yaw_rad, 0.0, 0.0, 0.0, n.p_radps,
                                    n.q_radps, n.r_radps, lat, lon, alt, 0.0, 0.0, n.vn_mps, n.ve_mps,
                                    n.vd_mps, _deg7(lat), _deg7(lon))

    def _msg_simstate(self, mav: Any, now_s: float) -> Any:
        n, lat, lon, _ = self._sim_truth()
        if n is None:
            return mav.simstate_encode(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, _deg7(lat), _deg7(lon))
        return mav.simstate_encode(n.roll_rad, n.pitch_rad, n.yaw_rad, 0.0, 0.0, 0.0, n.p_radps, n.q_radps,
                                   n.r_radps, _deg7(lat), _deg7(lon))

    def _msg_power_status(self, mav: Any, now_s: float) -> Any:
        return mav.power_status_encode(5000, 0, mavlink.MAV_POWER_STATUS_BRICK_VALID)

    def _msg_meminfo(self, mav: Any, now_s: float) -> Any:
        return mav.meminfo_encode(0, min(FREE_MEMORY_B, 65535), FREE_MEMORY_B)

    def _msg_ahrs2(self, mav: Any, now_s: float) -> Any:
        n, alt = self._alt()
        lat, lon, _ = self._geo()  # type: ignore[attr-defined]
        if n is None:
            return mav.ahrs2_encode(0.0, 0.0, 0.0, alt, _deg7(lat), _deg7(lon))
        return mav.ahrs2_encode(n.roll_rad, n.pitch_rad, n.yaw_rad, alt, _deg7(lat), _deg7(lon))

    def _msg_rc_channels(self, mav: Any, now_s: float) -> Any:
        count, values = self.fw.rc.raw()
        return mav.rc_channels_encode(_boot_ms(now_s), count, *(_u16(v) for v in values), 255)

    def _msg_fence_status(self, mav: Any, now_s: float) -> Any | None:
        fence = self.fw.fence
        if not fence.enabled:
            return None
        return mav.fence_status_encode(
            int(fence.breaches != 0),
            fence.breach_count,
            fence.breach_type(),
            _i32(fence.breach_time_s * 1000) & 0xFFFFFFFF,
            mavlink.FENCE_MITIGATE_UNKNOWN,
        )


def ekf_flags(ekf: Any, now_s: float) -> int:
    """EKF_STATUS_REPORT flags of the EKF (EKF3's getFilterStatus, in what we model)."""
    if not ekf.initialised:
        return mavlink.EKF_UNINITIALIZED
    flags = mavlink.EKF_ATTITUDE
    if ekf.aiding == Aiding.ABSOLUTE:
        flags |= EKF_HEALTHY & ~mavlink.EKF_POS_VERT_ABS
    else:
        flags |= mavlink.EKF_CONST_POS_MODE
    if now_s - ekf.last_height_fused_s < 5.0:
        flags |= mavlink.EKF_POS_VERT_ABS
    if ekf.glitching:
        flags |= mavlink.EKF_GPS_GLITCHING
    return flags
