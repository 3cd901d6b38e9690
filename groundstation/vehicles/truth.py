"""The simulator's truth at the ground station: SIM_STATE (a SITL's true state, never the vehicle's
estimate) as a NED state in the vehicle's local frame, beside what the vehicle reports.

Which vehicles are asked for it: those whose estimate is not the truth, i.e. whose SITL runs its EKF on
simulated sensors (AHRS_EKF_TYPE 3 in the mission's [environment] preset or overrides). Under
AHRS_EKF_TYPE 10 (the ``ideal`` preset, ArduPilot SITL's EKF_TYPE 10) LOCAL_POSITION_NED *is* the truth,
and at a finer resolution than SIM_STATE's (float metres against 1e-7 degree integers, about 1.1 cm), so
the run keeps using it and its outputs stay bit for bit what they were (docs/estimation.md).

SIM_STATE carries latitude and longitude as 1e-7 degree integers (lat_int, lon_int): the truth's
horizontal resolution is 1.11 cm north and 1.11 cos(lat) cm east, an RMS quantisation error of
resolution / sqrt(12), about 3 mm per axis; altitude and velocities are float32. It has no time stamp:
in lockstep the SITL sends the frame's telemetry at the frame's end, SIM_STATE before the frame's closing
LOCAL_POSITION_NED, so the SIM_STATE read with a frame's LOCAL_POSITION_NED is that frame's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# WGS-84 semi-major axis and first eccentricity squared: the tangent plane our SITL converts NED to
# latitude/longitude with (a plane at home with the meridian and normal radii of curvature there).
WGS84_A_M = 6378137.0
WGS84_E2 = (1.0 / 298.257223563) * (2.0 - 1.0 / 298.257223563)
EKF_TYPE_TRUTH = 10  # AHRS_EKF_TYPE: the firmware navigates on the simulator's truth
DEG7_M = math.radians(1e-7) * WGS84_A_M  # one 1e-7 degree step of latitude, about 1.11 cm


@dataclass(frozen=True, slots=True)
class TruthState:
    """The true state of a vehicle in its local NED frame (origin: its own home), SI units."""

    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


def radii_m(lat_deg: float) -> tuple[float, float]:
    """(north, east) metres per radian of latitude / longitude at ``lat_deg`` (WGS-84 meridian radius and
    normal radius times cos(lat))."""
    lat = math.radians(lat_deg)
    s = math.sin(lat)
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    return WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w), WGS84_A_M / w * math.cos(lat)


def geodetic_to_local(
    home: tuple[float, float, float], lat_deg: float, lon_deg: float, alt_m: float
) -> tuple[float, float, float]:
    """(lat, lon, alt above mean sea level) -> NED [m] from ``home`` = (lat_deg, lon_deg, alt_m)."""
    home_lat, home_lon, home_alt = home
    m_n, m_e = radii_m(home_lat)
    d_lon = (lon_deg - home_lon + 180.0) % 360.0 - 180.0
    return math.radians(lat_deg - home_lat) * m_n, math.radians(d_lon) * m_e, home_alt - alt_m


def wants_truth(sitl_defaults: dict[str, float]) -> bool:
    """Whether a vehicle with these SITL defaults navigates on an estimate (so its truth is worth asking
    for): AHRS_EKF_TYPE set and not 10."""
    return int(sitl_defaults.get("AHRS_EKF_TYPE", EKF_TYPE_TRUTH)) != EKF_TYPE_TRUTH
