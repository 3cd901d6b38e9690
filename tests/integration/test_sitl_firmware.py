"""The firmware's pure logic without processes or sockets: flat-earth geodesy, the parameter
table, setpoint frames and masks, and a firmware that keeps going on a non-finite state."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from autopilot.firmware.rover import RoverMode
from autopilot.geodetic import DEFAULT_HOME, Home, geodetic_to_ned, ned_to_geodetic
from autopilot.parameters import ParameterTable, ParamSpec
from tests.autopilot.firmware_helpers import nav


def test_flat_earth_round_trip_and_scale():
    home = Home(38.6936, -9.22, 12.0)
    lat, lon, alt = ned_to_geodetic(home, 3000.0, -4000.0, -25.0)
    n, e, d = geodetic_to_ned(home, lat, lon, alt)
    assert max(abs(n - 3000.0), abs(e + 4000.0), abs(d + 25.0)) < 1e-6 and alt == 37.0
    m_n, m_e = home.meters_per_rad
    # One degree of latitude at 38.7 deg N is 111.0 km, of longitude 86.9 km (WGS-84).
    assert math.radians(1) * m_n == pytest.approx(111_013, abs=20)
    assert math.radians(1) * m_e == pytest.approx(86_950, abs=50)
    with pytest.raises(ValueError, match="lat_deg"):
        Home.parse("95,0")
    with pytest.raises(ValueError, match="LAT,LON"):
        Home.parse("1")


def test_parameter_table_refuses_non_finite_constrains_to_the_range_and_rolls_back():
    table = ParameterTable([ParamSpec("GAIN", 1.0, 0.0, 10.0), ParamSpec("COUNT", 3, 0, 5, integer=True)])
    seen = []

    def owner(name: str, value: float) -> None:
        if value > 8.0:
            raise ValueError("too stiff")
        seen.append(value)

    table.watch("GAIN", owner)
    assert table.set("GAIN", 2.5) == (True, "") and seen == [2.5]
    for bad in (math.nan, math.inf, -math.inf):
        ok, reason = table.set("GAIN", bad)
        assert not ok and "GAIN" in reason and table.get("GAIN") == 2.5
    # Out of range: stored at the bound, and said so (ArduPilot would store the value as given).
    assert table.set("GAIN", -1.0) == (True, "GAIN -1 outside 0..10, set to 0") and table.get("GAIN") == 0.0
    ok, reason = table.set("GAIN", 11.0)  # constrained to 10, which the owner refuses: rolled back
    assert not ok and "too stiff" in reason and table.get("GAIN") == 0.0
    # Integer types: AP_Param::set_float adds 0.01 towards the sign and truncates.
    assert table.set("COUNT", 2.5) == (True, "") and table.get("COUNT") == 2.0
    assert table.set("COUNT", 3.995) == (True, "") and table.get("COUNT") == 4.0
    assert table.spec("COUNT").mav_type == mavlink.MAV_PARAM_TYPE_INT32
    with pytest.raises(ValueError, match="16"):
        ParamSpec("A_NAME_LONGER_THAN_16", 0.0, 0.0, 1.0)


def test_body_and_offset_frames_rotate_and_shift():
    fw = make_firmware("asv", home=DEFAULT_HOME)
    yaw = math.radians(90.0)
    fw.update(nav(2.5, north_m=10.0, east_m=-4.0, yaw_rad=yaw), 0.01)
    assert fw.set_mode(RoverMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    # BODY_NED velocity: 1 m/s forward while facing east is 1 m/s east.
    assert fw.setpoint_local(mavlink.MAV_FRAME_BODY_NED, 0x0DC7, (0, 0, 0), (1.0, 0.0, 0.0), 0.0, 0.0)
    assert fw.target.vn_mps == pytest.approx(0.0, abs=1e-12) and fw.target.ve_mps == pytest.approx(1.0)
    # LOCAL_OFFSET_NED position: relative to where the vehicle is.
    assert fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_OFFSET_NED, 0x0DF8, (2.0, 3.0, 0.0), (0, 0, 0), 0.0, 0.0)
    assert (fw.target.north_m, fw.target.east_m) == (12.0, -1.0)
    # Unsupported frame, or x without y: refused with a reason.
    assert not fw.setpoint_local(mavlink.MAV_FRAME_GLOBAL, 0x0DF8, (1, 1, 0), (0, 0, 0), 0.0, 0.0)
    assert not fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, 0x0DFA, (1, 1, 0), (0, 0, 0), 0.0, 0.0)
    texts = [t for _, t in fw.outbox]
    assert any("frame" in t for t in texts) and any("x and y" in t for t in texts)


@pytest.mark.parametrize("kind", ["asv", "quad"])
def test_non_finite_state_idles_the_actuators_and_blocks_arming(kind):
    fw = make_firmware(kind)
    fw.update(nav(3.0), 0.01)
    assert fw.arm() == mavlink.MAV_RESULT_ACCEPTED
    out = fw.update(nav(3.01, north_m=math.nan), 0.01)
    assert all(v == 0.0 for v in out)
    assert "navigation state not finite" in fw.prearm_failures()
    assert not fw.sensors()[2] & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    # State finite again: the loops run again.
    fw.update(nav(3.02), 0.01)
    assert fw.prearm_failures() == []
