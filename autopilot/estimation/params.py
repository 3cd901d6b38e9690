"""The estimator's parameters in ArduPilot's names (AP_AHRS, AP_NavEKF3, Copter/Rover ekf_check).

AHRS_EKF_TYPE defaults to 10 (the simulator's truth) here, where ArduPilot SITL defaults to 3 (EKF3):
today's results stay bit for bit unless a mission asks for sensors (docs/sitl.md, docs/estimation.md).
The EK3_ noise defaults are EKF3's Copter defaults as we read AP_NavEKF3.cpp; the gates are in
hundredths of a standard deviation, as ArduPilot keeps them.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.estimation import EkfType
from autopilot.parameters import INT8, INT16, ParameterTable, ParamSpec

FS_EKF_THRESH_DEFAULT = 0.8


def ekf_specs(fs_ekf_action_default: int, fs_ekf_action_max: int) -> list[ParamSpec]:
    p = ParamSpec
    return [
        p("AHRS_EKF_TYPE", int(EkfType.SIM), 3, 10, ptype=INT8,
          description="3: EKF3 on the simulated sensors; 10: the simulator's truth (SITL only)"),
        p("EK3_GYRO_P_NSE", 0.015, 0.0001, 0.1, unit="rad/s", description="gyro noise (process)"),
        p("EK3_ACC_P_NSE", 0.35, 0.01, 1.0, unit="m/s/s", description="accelerometer noise (process)"),
        p("EK3_GBIAS_P_NSE", 0.001, 0.0, 0.001, unit="rad/s/s", description="gyro bias random walk"),
        p("EK3_ABIAS_P_NSE", 0.003, 0.0, 0.02, unit="m/s/s/s", description="accel bias random walk"),
        p("EK3_VELNE_M_NSE", 0.3, 0.05, 5.0, unit="m/s", description="GNSS horizontal velocity noise"),
        p("EK3_VELD_M_NSE", 0.5, 0.05, 5.0, unit="m/s", description="GNSS vertical velocity noise"),
        p("EK3_POSNE_M_NSE", 0.5, 0.001, 10.0, unit="m", description="GNSS horizontal position noise"),
        p("EK3_ALT_M_NSE", 2.0, 0.01, 100.0, unit="m", description="barometer altitude noise"),
        p("EK3_MAG_M_NSE", 0.05, 0.001, 0.5, unit="Gauss", description="magnetometer noise"),
        p("EK3_VEL_I_GATE", 500, 100, 1000, ptype=INT16, description="GNSS velocity gate, 0.01 sigma"),
        p("EK3_POS_I_GATE", 500, 100, 1000, ptype=INT16, description="GNSS position gate, 0.01 sigma"),
        p("EK3_HGT_I_GATE", 500, 100, 1000, ptype=INT16, description="height gate, 0.01 sigma"),
        p("EK3_MAG_I_GATE", 300, 100, 1000, ptype=INT16, description="magnetometer gate, 0.01 sigma"),
        p("FS_EKF_ACTION", fs_ekf_action_default, 0, fs_ekf_action_max, ptype=INT8,
          description="EKF failsafe action (Copter 1 land, 2 AltHold, 3 land even in STABILIZE; "
                      "Rover 0 off, 1 Hold, 2 report only)"),
        p("FS_EKF_THRESH", FS_EKF_THRESH_DEFAULT, 0.0, 1.0,
          description="EKF failsafe variance threshold (0 disables the check)"),
    ]


@dataclass(frozen=True, slots=True)
class EkfNoise:
    """The filter's tuning in SI units (from the EK3_ parameters; gates in standard deviations)."""

    gyro_radps: float = 0.015
    accel_mps2: float = 0.35
    gyro_bias_radps2: float = 0.001
    accel_bias_mps3: float = 0.003
    vel_ne_mps: float = 0.3
    vel_d_mps: float = 0.5
    pos_ne_m: float = 0.5
    alt_m: float = 2.0
    mag_gauss: float = 0.05
    vel_gate: float = 5.0
    pos_gate: float = 5.0
    hgt_gate: float = 5.0
    mag_gate: float = 3.0

    @classmethod
    def from_table(cls, t: ParameterTable) -> EkfNoise:
        g = t.get
        return cls(
            g("EK3_GYRO_P_NSE"), g("EK3_ACC_P_NSE"), g("EK3_GBIAS_P_NSE"), g("EK3_ABIAS_P_NSE"),
            g("EK3_VELNE_M_NSE"), g("EK3_VELD_M_NSE"), g("EK3_POSNE_M_NSE"), g("EK3_ALT_M_NSE"),
            g("EK3_MAG_M_NSE"), g("EK3_VEL_I_GATE") / 100.0, g("EK3_POS_I_GATE") / 100.0,
            g("EK3_HGT_I_GATE") / 100.0, g("EK3_MAG_I_GATE") / 100.0,
        )
