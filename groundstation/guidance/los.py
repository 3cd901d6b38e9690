"""Line-of-sight guidance: psi_d = psi_path - atan(e / Delta) (see :mod:`groundstation.guidance`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from groundstation.angles import wrap_pi
from groundstation.guidance.base import GuidanceOutput, VehicleKinematics, check_positive, feed_forward


@dataclass(frozen=True)
class LosGains:
    lookahead_m: float = 3.0  # Delta
    curvature_ff_time_s: float = 1.0


class LosGuidance:
    name = "los"

    def __init__(self, gains: LosGains) -> None:
        check_positive(gains, "lookahead_m")
        check_positive(gains, "curvature_ff_time_s", allow_zero=True)
        self.gains = gains

    def reset(self) -> None:
        pass

    def update(
        self, track: Any, vehicle: VehicleKinematics, speed_ref_mps: float, dt_s: float
    ) -> GuidanceOutput:
        g = self.gains
        psi = track.path_heading_rad - math.atan(track.cross_track_error_m / g.lookahead_m)
        psi += feed_forward(track.curvature_1pm, max(speed_ref_mps, 0.0), g.curvature_ff_time_s)
        return GuidanceOutput(wrap_pi(psi), max(0.0, speed_ref_mps))
