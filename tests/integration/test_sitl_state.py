"""The SITL's persistent state file (--state-dir, --wipe), as ArduPilot SITL's eeprom.bin and -w."""

from __future__ import annotations

import json

from tests.integration import sitl_helpers as h


def test_state_dir_is_where_the_vehicle_keeps_its_state_and_wipe_clears_it(processes, tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    path = state / "vehicle-7.json"
    path.write_text(json.dumps({"format": "coopsim-vehicle-state", "version": 1,
                                "sections": {"probe": {"kept": True}}}))
    sitl = h.start_sitl(processes, "asv", "--lockstep", "--state-dir", str(state), sysid=7)
    assert processes.stop(sitl.proc) == 0
    assert json.loads(path.read_text())["sections"] == {"probe": {"kept": True}}  # read, kept, not rewritten
    sitl = h.start_sitl(processes, "asv", "--lockstep", "--state-dir", str(state), "--wipe", sysid=7)
    assert processes.stop(sitl.proc) == 0
    assert not path.exists()


def test_a_broken_state_file_is_one_error_line_naming_the_file_and_the_fix(processes, tmp_path):
    (tmp_path / "vehicle-1.json").write_text("not json")
    proc = processes.python("-m", "sitl", "--vehicle", "quad", "--no-udp", "--tcp-port", "0",
                            "--state-dir", str(tmp_path))
    out, _ = proc.communicate(timeout=30)
    text = out.decode()
    assert proc.returncode == 2 and "Traceback" not in text
    assert "coopsim-sitl: error:" in text and "vehicle-1.json" in text and "--wipe" in text


def test_parameters_set_over_mavlink_survive_a_restart_in_their_own_units(processes, tmp_path):
    """ArduPilot keeps parameters in eeprom.bin; here in the state file's ``params`` section, as wire
    values (RTL_ALT INT32 cm), only those that differ from the default."""
    sitl = h.start_sitl(processes, "quad", "--lockstep", "--state-dir", str(tmp_path), sysid=3)
    conn = h.connect(sitl.url)
    conn.mav.param_set_send(3, 1, b"RTL_ALT", 2500, h.mavlink.MAV_PARAM_TYPE_INT32)
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "RTL_ALT").param_value == 2500
    conn.close()
    assert processes.stop(sitl.proc) == 0
    saved = json.loads((tmp_path / "vehicle-3.json").read_text())["sections"]["params"]
    # The change, in cm, and the system id --sysid set (as ArduPilot SITL's --sysid sets SYSID_THISMAV).
    assert saved == {"RTL_ALT": 2500, "SYSID_THISMAV": 3}
    sitl = h.start_sitl(processes, "quad", "--lockstep", "--state-dir", str(tmp_path), sysid=3)
    conn = h.connect(sitl.url)
    conn.mav.param_request_read_send(3, 1, b"RTL_ALT", -1)
    echo = h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "RTL_ALT")
    assert (echo.param_value, echo.param_type) == (2500, h.mavlink.MAV_PARAM_TYPE_INT32)
    assert processes.stop(sitl.proc) == 0
