"""The simulator's truth at the ground station (groundstation.vehicles.truth): SIM_STATE's latitude and
longitude back to NED about the vehicle's home, against the SITL's own conversion (autopilot.geodetic),
and which vehicles ask for it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.geodetic import Home, ned_to_geodetic
from groundstation.vehicles.link import ground_station_streams
from groundstation.vehicles.truth import DEG7_M, geodetic_to_local, wants_truth


@pytest.mark.parametrize("seed", range(5))
def test_local_ned_inverts_the_sitls_conversion(seed):
    """Drawn homes (any latitude within +-70 deg, longitudes either side of the antimeridian) and points
    within 2 km: the ground station's inverse of the SITL's tangent plane is exact to 1e-6 m (rounding); with
    SIM_STATE's 1e-7 degree integers in between, within half a step per axis."""
    rng = np.random.default_rng(seed)
    home = Home(float(rng.uniform(-70, 70)), float(rng.choice([rng.uniform(-180, 180), 179.99999])),
                float(rng.uniform(-10, 100)))
    for _ in range(50):
        n, e, d = (float(x) for x in rng.uniform(-2000, 2000, 3))
        lat, lon, alt = ned_to_geodetic(home, n, e, d)
        lon = (lon + 180.0) % 360.0 - 180.0
        got = geodetic_to_local((home.lat_deg, home.lon_deg, home.alt_m), lat, lon, alt)
        assert got == pytest.approx((n, e, d), abs=1e-6)
        q = geodetic_to_local((home.lat_deg, home.lon_deg, home.alt_m), round(lat * 1e7) * 1e-7,
                              round(lon * 1e7) * 1e-7, alt)
        assert abs(q[0] - n) <= 0.5 * DEG7_M * 1.01  # the meridian radius is within 1 % of a
        assert abs(q[1] - e) <= 0.5 * DEG7_M * 1.01 * math.cos(math.radians(home.lat_deg)) + 1e-6


def test_which_vehicles_ask_for_the_truth():
    assert not wants_truth({})  # the ideal preset: the estimate is the truth (AHRS_EKF_TYPE 10)
    assert not wants_truth({"AHRS_EKF_TYPE": 10.0, "SIM_WIND_SPD": 5.0})
    assert wants_truth({"AHRS_EKF_TYPE": 3.0})
    assert ground_station_streams(0.1)["SIM_STATE"] == -1.0
    assert ground_station_streams(0.1, truth=True)["SIM_STATE"] == pytest.approx(0.1)
