"""The state estimator (AHRS_EKF_TYPE): the firmware's navigation state from its sensors.

``AHRS_EKF_TYPE`` = 10 (``EkfType.SIM``, our default) hands the firmware the simulator's truth, as
ArduPilot SITL's "SIM" AHRS type; 3 (``EkfType.EKF3``) runs ``ekf.ErrorStateEkf`` on the simulated
IMU, GNSS, compass and barometer (docs/estimation.md).
"""

from __future__ import annotations

from enum import IntEnum


class EkfType(IntEnum):
    """AHRS_EKF_TYPE values we implement (ArduPilot: 0 DCM, 2 EKF2, 3 EKF3, 10 SIM, 11 external)."""

    EKF3 = 3
    SIM = 10
