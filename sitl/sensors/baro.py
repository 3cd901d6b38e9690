"""Barometer: altitude above home + a linear drift (SIM_BARO_DRIFT, m/s since boot) + white noise
(SIM_BARO_RND, m), as ArduPilot SITL's baro model (without its delay and glitch)."""

from __future__ import annotations

from autopilot.nav import NavState
from sitl.sensors.noise import Normals
from sitl.sensors.params import BaroParams


class Barometer:
    def __init__(self, params: BaroParams, normals: Normals) -> None:
        self.params = params
        self.normals = normals

    def sample(self, truth: NavState) -> float | None:
        p = self.params
        if not p.enabled:
            return None
        return -truth.down_m + p.drift_mps * truth.time_s + p.noise_m * self.normals.next()
