"""The navigation state the firmware sees (its estimator's output).

In SITL this is the simulated truth handed over each physics step; on a real vehicle it would
come from GPS/IMU fusion. NED world frame {G}, origin at home, Z down; Euler angles roll, pitch,
yaw (ZYX, yaw from North toward East); body rates p, q, r in the body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class NavState:
    time_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_radps: float
    q_radps: float
    r_radps: float

    @property
    def ground_speed_mps(self) -> float:
        """Horizontal speed over ground (report eq. 54)."""
        return math.hypot(self.vn_mps, self.ve_mps)

    @property
    def altitude_m(self) -> float:
        return -self.down_m
