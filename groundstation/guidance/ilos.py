"""Integral line-of-sight guidance in the form of MSS ``ILOSpsi`` (see :mod:`groundstation.guidance`)."""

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
class IlosGains:
    lookahead_m: float = 3.0  # Delta (MSS: typically 5-20 m for ships; a few metres for MEDUSA-size craft)
    kappa: float = 0.5  # integral gain (MSS SIMotter: 0.001 for the Otter; 0.5 in our MEDUSA anchor)
    curvature_ff_time_s: float = 1.0
    integral_limit_m: float = 50.0  # |y_int| bound; the integrator is self-limiting, this is a backstop
    reset_integral_on_switch: bool = False  # keep the crab-angle estimate across segments


class IlosGuidance(IntegratingLaw):
    name = "ilos"

    def __init__(self, gains: IlosGains) -> None:
        check_positive(gains, "lookahead_m")
        check_positive(gains, "integral_limit_m")
        for f in ("kappa", "curvature_ff_time_s"):
            check_positive(gains, f, allow_zero=True)
        super().__init__()
        self.gains = gains

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        self._on_segment(track.segment_index, g.reset_integral_on_switch)
        e = track.cross_track_error_m
        delta = g.lookahead_m
        y_int = self.integral  # [m]
        psi = track.path_heading_rad - math.atan((e + g.kappa * y_int) / delta)
        psi += feed_forward(track.curvature_1pm, max(speed_ref_mps, 0.0), g.curvature_ff_time_s)
        # MSS ILOSpsi: the update shrinks as the LOS angle saturates, which limits windup by itself.
        y_int += dt_s * delta * e / (delta * delta + (e + g.kappa * y_int) ** 2)
        self.integral = min(g.integral_limit_m, max(-g.integral_limit_m, y_int))
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))
