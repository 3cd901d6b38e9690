"""Compass: the Earth's field (the firmware's fixed WMM value near Lisbon) rotated into the body,
plus white noise on each axis (SIM_MAG_RND, mGauss)."""

from __future__ import annotations

from autopilot.mavlink.sensor_messages import EARTH_FIELD_MGAUSS
from autopilot.nav import NavState
from sitl.sensors.imu import to_body
from sitl.sensors.noise import Normals
from sitl.sensors.params import MagParams


class Compass:
    def __init__(self, params: MagParams, normals: Normals) -> None:
        self.params = params
        self.normals = normals

    def sample(self, truth: NavState) -> tuple[float, float, float]:
        b = to_body(*EARTH_FIELD_MGAUSS, truth.roll_rad, truth.pitch_rad, truth.yaw_rad)
        s = self.params.noise_mgauss
        x = self.normals.take(3)
        return b[0] + s * x[0], b[1] + s * x[1], b[2] + s * x[2]
