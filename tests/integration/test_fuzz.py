"""Garbage in, vehicle still up: 100,000 seeded hostile MAVLink packets over UDP and TCP to a real
SITL process (the corpus: tests/integration/mavlink_fuzz.py; 10^6 of them: bench/fuzz_mavlink.py).

A running ASV (speed-up 5, GUIDED, disarmed) is fed valid-CRC frames of every message id of the
ardupilotmega dialect with typed random fields (NaN, inf, extremes, strings and payloads of random
length), every kind of broken frame, and well-formed orders carrying NaN/inf/huge numbers.

Afterwards the same process (same PID, still running) answers the fuzzed UDP link and a fresh TCP
client; it is still in GUIDED and disarmed, has not moved, kept every parameter the fuzz tried to set
to NaN/inf, has only finite parameters and finite telemetry, and has not had signing switched on.
Its --stats (written at SIGTERM) say no handler raised (handler_errors == 0, the endpoint's count of
exceptions caught around every handler), no physics step failed, and it parsed a frame of every id
of the dialect. Deterministic corpus (a pure function of SEED). Budget: < 60 s wall on 2 busy cores.
"""

from __future__ import annotations

import json
import math
import select
import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.integration import mavlink_fuzz as fz
from tests.integration import sitl_helpers as h

SEED = 20261214
N_PACKETS = 100_000
FUZZ_WALL_S = 60.0


def test_corpus_is_deterministic_covers_every_id_and_is_valid_mavlink() -> None:
    """Same seed, same bytes; every dialect id comes up; pymavlink accepts the typed frames."""
    a = list(fz.Corpus(SEED).packets(2000, "udp"))
    b = list(fz.Corpus(SEED).packets(2000, "udp"))
    assert a == b
    c = fz.Corpus(SEED + 1)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    ok, ids = 0, set()
    n = 3 * len(fz.DIALECT_IDS)
    for _ in range(n):
        msgs = parser.parse_buffer(fz.FLUSH + c.typed("udp")) or []
        good = [m for m in msgs if m.get_type() != "BAD_DATA"]
        ok += len(good)
        ids.update(m.get_msgId() for m in good)
    assert set(c.ids_sent) == fz.DIALECT_IDS  # the shuffled cycle visits every id
    assert ok >= 0.99 * n, ok  # a few strings pymavlink itself cannot decode are the rest
    assert len(ids) >= 0.99 * len(fz.DIALECT_IDS)


def _state(conn) -> tuple[object, object, dict[str, float]]:
    hb = h.wait_msg(conn, "HEARTBEAT", timeout_s=5.0)
    pos = h.wait_msg(conn, "LOCAL_POSITION_NED", timeout_s=5.0)
    params = {}
    for name in fz.PARAMS_POKED:
        conn.mav.param_request_read_send(fz.SYSID, 1, name.encode(), -1)
        pv = h.wait_msg(conn, "PARAM_VALUE", lambda m, n=name: m.param_id == n, timeout_s=5.0)
        params[name] = pv.param_value
    return hb, pos, params


def _all_params(conn) -> dict[str, float]:
    conn.mav.param_request_list_send(fz.SYSID, 1)
    first = h.wait_msg(conn, "PARAM_VALUE", timeout_s=5.0)
    seen = {first.param_id: first.param_value}
    while len(seen) < first.param_count:
        m = h.wait_msg(conn, "PARAM_VALUE", timeout_s=5.0)
        seen[m.param_id] = m.param_value
    return seen


def _finite_fields(msg) -> bool:
    return all(math.isfinite(v) for v in msg.to_dict().values() if isinstance(v, float))


def test_vehicle_survives_100k_hostile_packets_over_udp_and_tcp(processes, tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    stats_file = tmp_path / "stats.json"
    sitl = h.start_sitl(processes, "asv", "--speedup", "5", "--stats", str(stats_file), sysid=fz.SYSID,
                        udp_out=[listener.getsockname()[1]], ready_timeout_s=30.0)
    pid = sitl.proc.pid
    r, _, _ = select.select([listener], [], [], 10.0)
    assert r, "no UDP telemetry from the vehicle within 10 s"
    _, vehicle_udp = listener.recvfrom(65536)

    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn)
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    h.wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == h.ROVER["GUIDED"], what="in GUIDED")
    hb0, pos0, params0 = _state(conn)
    assert not hb0.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    conn.close()

    run = fz.fuzz(sitl.proc, listener, vehicle_udp, sitl.tcp_port, N_PACKETS, SEED, FUZZ_WALL_S)
    udp, tcp_peer = run.peers

    # Still the same, running process; it answered every ping while being fuzzed.
    assert sitl.proc.poll() is None and sitl.proc.pid == pid
    assert run.total == N_PACKETS and min(run.sent.values()) >= 0.45 * N_PACKETS
    assert set(run.corpus.ids_sent) == fz.DIALECT_IDS  # every id of the dialect was sent
    # The hostile values reached the firmware and were refused there (its STATUSTEXTs say so).
    texts = udp.texts | tcp_peer.texts
    assert any("non-finite" in t for t in texts), sorted(texts)
    assert any(t.startswith("Param refused") for t in texts), sorted(texts)

    # It answers on the fuzzed UDP link: PARAM_REQUEST_READ by index, COMMAND_LONG with an ACK.
    pv = udp.request(lambda m: m.param_request_read_encode(fz.SYSID, 1, b"", 0), "PARAM_VALUE",
                     lambda m: m.param_index == 0)
    assert pv.param_id == "SYSID_THISMAV"  # parameter 0
    version_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    ack = udp.request(lambda m: m.command_long_encode(fz.SYSID, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                      version_id, 0, 0, 0, 0, 0, 0),
                      "COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    tcp_peer.sock.close()

    # And to a brand-new TCP client, in the same state: GUIDED, disarmed, not moved, params kept.
    conn = h.connect(sitl.url)
    hb1, pos1, params1 = _state(conn)
    assert (hb1.type, hb1.autopilot, hb1.get_srcSystem()) == (
        mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, fz.SYSID)
    assert hb1.custom_mode == h.ROVER["GUIDED"]
    assert not hb1.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    moved_m = h.distance_m((pos0.x, pos0.y, pos0.z), (pos1.x, pos1.y, pos1.z))
    assert moved_m < 0.01, f"disarmed vehicle moved {moved_m:.3f} m during the fuzz"
    assert params1 == params0, "a NaN/inf PARAM_SET was accepted"
    assert not hb1._signed, "fuzz switched MAVLink signing on"  # noqa: SLF001 - pymavlink's flag
    params = _all_params(conn)
    bad = {k: v for k, v in params.items() if not math.isfinite(v)}
    assert not bad, f"non-finite parameters after the fuzz: {bad}"
    for name in ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "SYS_STATUS"):
        msg = h.wait_msg(conn, name, timeout_s=5.0)
        assert _finite_fields(msg), msg
    assert h.command(conn, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == 0
    home = h.wait_msg(conn, "HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 38.6936) < 1e-6 and abs(home.longitude * 1e-7 + 9.22) < 1e-6
    conn.close()
    listener.close()

    # No handler raised, no step failed, and frames of every id were parsed (the stats at SIGTERM).
    assert processes.stop(sitl.proc) == 0
    stats = json.loads(stats_file.read_text())
    assert stats["handler_errors"] == 0 and stats["step_errors"] == 0, stats
    parsed = {int(k) for k in stats["rx_by_id"]}
    assert parsed >= fz.DIALECT_IDS, sorted(fz.DIALECT_IDS - parsed)
    log = sitl.proc.stdout.read().decode("utf-8", "replace")
    problems = [line for line in log.splitlines() if "error" in line.lower() or "Traceback" in line]
    assert not problems, "\n".join(problems[:20])
    print(f"fuzz: {run.total} packets in {run.wall_s:.1f} s, kinds {run.corpus.counts}, "
          f"ids {len(run.corpus.ids_sent)}, parsed {stats['rx_messages']}, refusals {len(texts)}")
