"""The SITL's parameter files over MAVLink (lockstep): --defaults are what PARAM_REQUEST_READ reads
at boot, and a --param-schedule change is in force from the first frame whose steps start at or after
its time, read back at that frame (the GNSS outage of a mission is delivered this way by name)."""

from __future__ import annotations

from tests.integration import sitl_helpers as h

mavlink = h.mavlink


def _read(conn, name: str) -> float:
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    msg = h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == name, timeout_s=5.0, what=name)
    return float(msg.param_value)


def test_defaults_and_schedule_read_back_at_their_frames(processes, tmp_path):
    (tmp_path / "d.parm").write_text("SIM_TIDE_SPEED 0.1\nSIM_WIND_TURB 0.5\nNOT_OURS_YET 3\n")
    (tmp_path / "s.txt").write_text("0.5 SIM_WIND_SPD 7\n1.05 SIM_ENGINE_FAIL 1\n")
    sitl = h.start_sitl(processes, "quad", "--lockstep", "--defaults", str(tmp_path / "d.parm"),
                        "--param-schedule", str(tmp_path / "s.txt"))
    conn = h.connect(sitl.url)
    try:
        # PARAM_VALUE carries a float32: 0.1 to its precision.
        assert abs(_read(conn, "SIM_TIDE_SPEED") - 0.1) < 1e-7 and _read(conn, "SIM_WIND_TURB") == 0.5
        seen = []
        for _ in range(12):  # frames of 100 ms: frame k runs the steps from (k - 1) x 0.1 s
            h.tick(conn)
            seen.append((_read(conn, "SIM_WIND_SPD"), _read(conn, "SIM_ENGINE_FAIL")))
        # 0.5 s: set before the step starting at 0.5 s, the first of frame 6; 1.05 s: inside frame 11.
        assert [w for w, _ in seen] == [0.0] * 5 + [7.0] * 7
        assert [f for _, f in seen] == [0.0] * 10 + [1.0] * 2
    finally:
        conn.close()
