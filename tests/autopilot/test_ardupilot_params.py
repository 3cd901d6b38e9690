"""ArduPilot's parameter names, units and types at the MAVLink boundary, SI inside; the state file
keeps what was changed; param.pck decodes with MAVProxy's own decoder (docs/reference/ardupilot.md
§10, §13)."""

from __future__ import annotations

import math

import pytest
from MAVProxy.modules.lib.param_ftp import ftp_param_decode
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from autopilot.mavlink.ftp import pack_params
from autopilot.parameters import PROJECT_PREFIX
from autopilot.storage import VehicleStore

I8, I16, I32, F = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32,
                   mavlink.MAV_PARAM_TYPE_REAL32)

# (name, wire value, MAV_PARAM_TYPE, SI value the firmware reads): ArduCopter's and Rover's own
# names, units and storage types (their Parameters.cpp and libraries; §10 lists the source of each).
QUAD = [
    ("RTL_ALT", 1500, I32, 15.0),  # cm
    ("ANGLE_MAX", 4500, I16, math.radians(45.0)),  # cdeg
    ("WPNAV_SPEED", 200, F, 2.0),  # cm/s
    ("WPNAV_SPEED_UP", 150, F, 1.5),
    ("WPNAV_ACCEL", 150, F, 1.5),  # cm/s/s
    ("WPNAV_RADIUS", 200, F, 2.0),  # cm
    ("LAND_SPEED", 50, I16, 0.5),  # cm/s
    ("CIRCLE_RADIUS", 1000, F, 10.0),  # cm
    ("PILOT_Y_RATE", 202.5, F, math.radians(202.5)),  # deg/s
    ("DISARM_DELAY", 10, I8, 10.0),
    ("FRAME_CLASS", 1, I8, 1.0),  # quad
    ("FLTMODE_CH", 5, I8, 5.0),
    ("SYSID_THISMAV", 1, I16, 1.0),
    ("FS_GCS_ENABLE", 0, I8, 0.0),
    ("FS_THR_VALUE", 975, I16, 975.0),
    ("FENCE_ALT_MAX", 100.0, F, 100.0),
    ("BATT_CAPACITY", 5000, I32, 5000.0),
    ("SR0_EXTRA1", 10, I16, 10.0),
]
BOAT = [
    ("WP_SPEED", 0.5, F, 0.5),  # Rover keeps m/s
    ("LOIT_RADIUS", 2.0, F, 2.0),
    ("MODE_CH", 8, I8, 8.0),
    ("FS_ACTION", 2, I8, 2.0),
    ("FS_TIMEOUT", 1.5, F, 1.5),
    ("FRAME_CLASS", 2, I8, 2.0),  # boat
    ("MIS_DONE_BEHAVE", 0, I8, 0.0),
]


@pytest.mark.parametrize(("kind", "table"), [("quad", QUAD), ("asv", BOAT)])
def test_names_units_and_types_are_ardupilot_s_and_the_firmware_reads_si(kind, table):
    params = make_firmware(kind).params
    for name, wire, ptype, si in table:
        assert params.wire(name) == pytest.approx(wire), name
        assert params.spec(name).mav_type == ptype, name
        assert params.get(name) == pytest.approx(si, rel=1e-12), name


@pytest.mark.parametrize("kind", ["quad", "asv"])
def test_project_parameters_are_under_one_prefix_and_old_names_are_gone(kind):
    names = make_firmware(kind).params.names()
    ours = [n for n in names if n.startswith(PROJECT_PREFIX)]
    assert f"{PROJECT_PREFIX}SPEED_MAX" in ours and any(n.endswith("_P") for n in ours)
    for gone in ("SPEED_MAX", "NAV_SPEED_K", "WP_SPEED_UP", "WP_ACCEL", "PSC_VELX_P", "ATC_HDG_P"):
        assert gone not in names


def test_a_set_in_cm_is_metres_inside_and_an_integer_type_truncates_as_ap_param():
    params = make_firmware("quad").params
    assert params.set("RTL_ALT", 2000.0).accepted and params.get("RTL_ALT") == 20.0
    assert params.set("RTL_ALT", 2550.6).accepted and params.wire("RTL_ALT") == 2550.0
    ok, note = params.set("RTL_ALT", 1e9)  # beyond @Range 30..300000: the nearest bound, and said so
    assert ok and params.wire("RTL_ALT") == 300_000 and "outside" in note
    assert not params.set("RTL_ALT", math.nan).accepted and params.wire("RTL_ALT") == 300_000


def test_changed_parameters_survive_in_the_state_file(tmp_path):
    path = tmp_path / "vehicle-1.json"
    fw = make_firmware("quad")
    fw.store = VehicleStore(path)
    assert fw.params.set("RTL_ALT", 2500).accepted and fw.params.set("CS_VELX_P", 3.0).accepted
    assert not path.exists() or "RTL_ALT" in path.read_text()
    again = make_firmware("quad")
    again.store = VehicleStore(path)
    assert again.params.wire("RTL_ALT") == 2500 and again.params.get("CS_VELX_P") == 3.0
    assert again.controller.gains.velocity_x.kp == 3.0  # the gain is in force, not only stored
    assert again.params.wire("ANGLE_MAX") == 4500  # defaults are not stored, nor changed


@pytest.mark.parametrize("read_size", [239, 80])
def test_param_pck_decodes_with_mavproxy_s_decoder(read_size):
    params = make_firmware("quad").params
    params.set("RTL_ALT", 2500)
    data = pack_params(params, read_size, with_defaults=True)
    decoded = ftp_param_decode(data)
    assert decoded is not None and len(decoded.params) == len(params)
    values = {name.decode(): value for name, value, _ in decoded.params}
    defaults = {name.decode(): value for name, value, _ in decoded.defaults}
    for name in params.names():
        assert values[name] == pytest.approx(params.wire(name), rel=1e-6), name
    assert values["RTL_ALT"] == 2500 and defaults["RTL_ALT"] == 1500
    # No value straddles a read boundary (AP_Filesystem_Param pads): re-reading one block is safe.
    assert len(data) > read_size
