"""The report's guidance law, eq. 62-63 (see :mod:`groundstation.guidance`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from groundstation.angles import wrap_pi
from groundstation.guidance.base import (
    GuidanceOutput,
    IntegratingLaw,
    VehicleKinematics,
    check_positive,
    feed_forward,
)


@dataclass(frozen=True)
class Cole2018Gains:
    """Report eq. 62-63. Report values: ASV K_Pe 5, K_Ie 0.2; quadcopter K_Pe 10, K_Ie 1."""

    k_p_e: float = 5.0  # [m/s per m]
    k_i_e: float = 0.2  # [m/s per m s]
    # Floor of the speed eq. 63 divides by, so a stopped vehicle does not divide by 0.
    min_speed_mps: float = 0.05
    compensate_sideslip: bool = False
    curvature_ff_time_s: float = 0.0
    reset_integral_on_switch: bool = True  # the report's code resets int e at every segment change


class Cole2018Guidance(IntegratingLaw):
    """Report eq. 62-63 (see the module docstring)."""

    name = "cole2018"

    def __init__(self, gains: Cole2018Gains) -> None:
        for f in ("k_p_e", "min_speed_mps"):
            check_positive(gains, f)
        for f in ("k_i_e", "curvature_ff_time_s"):
            check_positive(gains, f, allow_zero=True)
        super().__init__()
        self.gains = gains

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        self._on_segment(track.segment_index, g.reset_integral_on_switch)
        # eq. 63 divides by U_ref so that e' = U sin(psi_c) is K_Pe e whatever the speed; divided by the
        # larger of the reference and the measured speed, the loop gain never exceeds K_Pe when the
        # reference drops below the vehicle's actual speed (a chattering v_corr: issue 10).
        u_ref = max(speed_ref_mps, vehicle.speed_mps, g.min_speed_mps)
        e = track.cross_track_error_m
        candidate = self.integral + e * dt_s  # [m s]
        if g.k_i_e > 0.0:
            limit = u_ref / g.k_i_e
            candidate = min(limit, max(-limit, candidate))
        psi_c = -(g.k_p_e * e + g.k_i_e * candidate) / u_ref  # eq. 63
        if abs(psi_c) <= 1.0 or (psi_c > 0.0) != (e < 0.0):
            self.integral = candidate  # conditional integration: hold while saturated the same way
        else:
            psi_c = -(g.k_p_e * e + g.k_i_e * self.integral) / u_ref
        psi_c = min(1.0, max(-1.0, psi_c))  # |psi_c| <= 1
        psi = track.path_heading_rad + math.asin(psi_c)  # eq. 62, added to the path heading
        if g.compensate_sideslip and vehicle.course_rad is not None:
            psi -= wrap_pi(vehicle.course_rad - vehicle.yaw_rad)
        psi += feed_forward(track.curvature_1pm, u_ref, g.curvature_ff_time_s)
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))
