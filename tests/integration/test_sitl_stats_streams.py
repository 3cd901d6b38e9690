"""SITL timing statistics (--stats, written at SIGTERM) and the ground station's stream request
(VehicleLink.use_streams + chunked reads). Real processes, real TCP, real pymavlink. Budget: ~10 s.

No timing is asserted: the statistics' bookkeeping is (every paced step is timed, lockstep frames
are counted exactly), not how late the steps were on this machine."""

from __future__ import annotations

import json
import time

from groundstation.vehicles.link import UNUSED_STREAMS, VehicleLink, ground_station_streams
from tests.integration import sitl_helpers as h


def test_paced_stats_written_at_sigterm(processes, tmp_path):
    stats_file = tmp_path / "stats.json"
    sitl = h.start_sitl(processes, "quad", "--speedup", "2", "--stats", str(stats_file))
    conn = h.connect(sitl.url)
    h.wait_msg(conn, "LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 1000, timeout_s=20.0,
               what="1 s of sim time")
    conn.close()
    assert processes.stop(sitl.proc) == 0
    s = json.loads(stats_file.read_text())
    assert s["vehicle"] == "quad" and s["clock"] == "paced" and s["speedup"] == 2.0
    assert s["steps"] >= 100  # at least the 1 s of sim time seen above
    assert s["steps_timed"] == s["steps"]  # every paced step is timed
    assert 0 <= s["late_steps"] <= s["steps_timed"]
    assert s["late_fraction"] == s["late_steps"] / s["steps_timed"]
    assert sum(s["late_by_ms"].values()) == s["late_steps"]
    # Late means more than one physics step of wall time: 10 ms / speed-up 2.
    assert abs(s["threshold_s"] - 0.005) < 1e-12
    assert abs(s["sim_time_s"] - s["steps"] * 0.01) < 1e-9
    assert s["worst_lateness_s"] >= 0.0 and s["busy_s"] > 0.0


def test_lockstep_stats_count_frames(processes, tmp_path):
    stats_file = tmp_path / "stats.json"
    sitl = h.start_sitl(processes, "asv", "--lockstep", "--stats", str(stats_file))
    conn = h.connect(sitl.url)
    for k in range(1, 8):
        assert h.tick(conn).time_boot_ms == 100 * k
    conn.close()
    assert processes.stop(sitl.proc) == 0
    s = json.loads(stats_file.read_text())
    assert s["clock"] == "lockstep" and s["frames"] == 7 and s["steps"] == 70
    assert s["steps_timed"] == 0 and s["late_steps"] == 0  # no deadlines in lockstep


def test_use_streams_leaves_what_the_ground_station_reads(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    link = VehicleLink(sitl.url, timeout_s=10.0)
    try:
        link.wait_heartbeat(10.0)
        link.use_streams(ground_station_streams(0.1))
        link.pump()
        link.mav.messages.clear()
        for k in range(1, 31):
            link.send_tick()
            link.wait_position_after(100 * k, 10.0)
            # Chunked reads keep frames in order: the telemetry is exactly this frame's.
            assert link.telemetry.time_boot_ms == 100 * k
        seen = set(link.mav.messages)
        assert {"LOCAL_POSITION_NED", "ATTITUDE", "EXTENDED_SYS_STATE", "HEARTBEAT"} <= seen
        assert not seen & set(UNUSED_STREAMS), seen & set(UNUSED_STREAMS)
        assert seen <= {"LOCAL_POSITION_NED", "ATTITUDE", "EXTENDED_SYS_STATE", "HEARTBEAT", "STATUSTEXT",
                        "HOME_POSITION"}, seen
        # 30 frames of 100 ms after the request: ATTITUDE stamped with the last frame's sim time.
        assert link.mav.messages["ATTITUDE"].time_boot_ms == link.telemetry.time_boot_ms
    finally:
        link.close()


def test_chunked_pump_sees_every_frame_at_default_streams(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    link = VehicleLink(sitl.url, timeout_s=10.0)
    try:
        link.wait_heartbeat(10.0)
        deadline = time.monotonic() + 20.0
        stamps = []
        for _ in range(25):
            assert time.monotonic() < deadline
            sent = max(link.telemetry.time_boot_ms, 0)
            link.send_tick()
            link.wait_position_after(sent + 100, 10.0)
            stamps.append(link.telemetry.time_boot_ms)
        assert stamps == [100 * (k + 1) for k in range(25)]
        # Default streams: GPS_RAW_INT (2 Hz) and friends arrive through the chunked path too.
        assert "GPS_RAW_INT" in link.mav.messages and "VFR_HUD" in link.mav.messages
    finally:
        link.close()
