"""What the sensors hand the estimator each physics step (the firmware's view of its hardware).

Defined here, in the autopilot, so the firmware never imports the simulator: the SITL's
``sitl.sensors`` fills these from the true state, a real vehicle's drivers would fill them from
hardware. Frames: body axes forward/right/down; NED world frame {G} with its origin at home.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Gyro rates [rad/s] and specific force [m/s^2] in the body frame (at rest, level: z = -g)."""

    gyro_radps: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class GnssFix:
    """One GNSS solution, delivered ``lag`` after ``time_s`` (the epoch it describes)."""

    time_s: float  # the epoch the solution is for (the estimator fuses it against that past state)
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    fix_type: int  # GPS_FIX_TYPE: 1 no fix, 3 3D, 5 RTK float, 6 RTK fixed
    satellites: int
    h_acc_m: float  # the receiver's reported 1-sigma accuracies
    v_acc_m: float
    s_acc_mps: float

    @property
    def has_fix(self) -> bool:
        return self.fix_type >= 3


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """One physics step's readings; ``None`` = nothing new from that sensor this step."""

    time_s: float
    imu: ImuSample
    gnss: GnssFix | None = None  # a solution that arrived this step (after its lag)
    mag_mgauss: tuple[float, float, float] | None = None  # body-frame field
    baro_alt_m: float | None = None  # barometric altitude above home
