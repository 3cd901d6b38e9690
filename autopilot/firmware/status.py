"""What a firmware reports about itself and takes from a pilot: SYS_STATUS sensor bits, HEARTBEAT
state, the battery, and the RC / ground-station inputs the MAVLink endpoint hands over.

A mixin of ``Firmware`` (autopilot/firmware/base.py), kept apart so the base stays about arming,
modes and the update loop. The SYS_STATUS bits follow ArduPilot's GCS_MAVLINK::send_sys_status and
its vehicles' update_sensor_status_flags (docs/reference/ardupilot.md §12): GEOFENCE as AC_Fence's
``sys_status_*``, RC_RECEIVER present once RC input has come and unhealthy in an RC failsafe,
BATTERY unhealthy in a battery failsafe.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import BattFailsafe

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

# Present and enabled always, healthy once the EKF is up (GPS, AHRS) or always (the rest).
_SENSORS_BASE = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
)
_BATTERY = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
_AHRS = mavlink.MAV_SYS_STATUS_AHRS
_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_GEOFENCE = mavlink.MAV_SYS_STATUS_GEOFENCE
_RC = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
_ALWAYS = _SENSORS_BASE | _BATTERY | _GPS | _AHRS | _PREARM


class VehicleStatus:
    """Methods of ``Firmware`` (``self`` is one)."""

    def system_status(self: Firmware) -> int:
        if self.failsafes.any_triggered:
            return mavlink.MAV_STATE_CRITICAL  # any failsafe triggered (both vehicles)
        return mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY

    def landed_state(self: Firmware) -> int:
        return mavlink.MAV_LANDED_STATE_ON_GROUND

    def vtol_state(self: Firmware) -> int:
        return mavlink.MAV_VTOL_STATE_UNDEFINED

    def sensors(self: Firmware) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, health) bitmasks."""
        present = enabled = _ALWAYS
        health = _SENSORS_BASE
        if self.ekf_ready:
            health |= _GPS | _AHRS
        if not self.prearm_failures():
            health |= _PREARM
        if self.battery.failsafe == BattFailsafe.NONE:
            health |= _BATTERY
        fence = self.fence
        f_present, f_enabled, f_healthy = fence.sys_status(fence.shapes(self.missions.store, self.home))
        if f_present:
            present |= _GEOFENCE
        if f_enabled:
            enabled |= _GEOFENCE
        if f_healthy:
            health |= _GEOFENCE
        if self.rc.seen:
            present |= _RC
            enabled |= _RC
            if not self.failsafes.radio:
                health |= _RC
        return present, enabled, health

    def battery_state(self: Firmware) -> tuple[float, float, int]:
        """(voltage_v, current_a, remaining_pct) of the pack."""
        b = self.battery
        return b.voltage, b.current_a, b.remaining_pct

    @property
    def battery_consumed_mah(self: Firmware) -> float:
        return self.battery.consumed_mah

    def banner(self: Firmware) -> list[str]:
        """STATUSTEXT lines ArduPilot sends on a parameter download (its send_banner)."""
        return [self.banner_text]

    def set_sysid(self: Firmware, sysid: int) -> None:
        """SYSID_THISMAV as the process was started (--sysid, or instance + 1): not saved."""
        self._saving_params = False
        try:
            self.params.set("SYSID_THISMAV", sysid)
        finally:
            self._saving_params = True

    # ---------------------------------------------------------------- inputs from MAVLink
    def heartbeat_from(self: Firmware, sysid: int) -> None:
        """A HEARTBEAT arrived from ``sysid``: the GCS failsafe counts SYSID_MYGCS's."""
        if sysid == self.params.get("SYSID_MYGCS"):
            self.failsafes.gcs_seen(self.time_s)

    def rc_override(self: Firmware, sysid: int, values: list[int]) -> bool:
        """RC_CHANNELS_OVERRIDE from ``sysid``: only SYSID_MYGCS's count (it is also a heartbeat)."""
        if sysid != self.params.get("SYSID_MYGCS"):
            return False
        self.rc.override_message(values, self.time_s)
        self.failsafes.gcs_seen(self.time_s)
        self.failsafes.next_s = 0.0  # the RC loop runs at the next step
        return True

    def manual_control(
        self: Firmware, sysid: int, target: int, own_sysid: int, axes: tuple[int, ...]
    ) -> bool:
        """MANUAL_CONTROL (x, y, z, r): from SYSID_MYGCS, aimed at this vehicle."""
        if sysid != self.params.get("SYSID_MYGCS") or target != own_sysid:
            return False
        x, y, z, r = axes
        self.rc.manual_control(self.manual_axes, x, y, z, r, self.time_s)
        self.failsafes.gcs_seen(self.time_s)  # "considered to be a 'heartbeat'" (GCS_Common.cpp)
        self.failsafes.next_s = 0.0  # the RC loop runs at the next step
        return True

    def _mode_switch(self: Firmware, number: int) -> None:
        """The flight-mode switch moved to a position whose FLTMODEn / MODEn is ``number``."""
        self.set_mode(number)
