"""Coordination bus over real Zenoh sessions on loopback (multicast scouting and shared memory off).

Budget: this file and test_netmodel.py together stay under 60 s on 2 cores (measured 2.5-4 s idle, about
7 s with both cores busy).
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import zenoh

from groundstation.coordination.bus import BusConfig, BusError, CoordinationBus, state_key
from groundstation.coordination.netmodel import BernoulliLoss, LinkModel, NetModel
from groundstation.coordination.state import CoordState, CoordStateError, decode, encode
from tests.groundstation import bus_peer
from tests.support import free_port

HERE = Path(__file__).resolve().parent
PEER_SCRIPT = HERE / "bus_peer.py"


@contextmanager
def _pair(mission: str, **config) -> Iterator[tuple[CoordinationBus, CoordinationBus]]:
    """Two sessions in this process: A listens on a free loopback port, B connects to it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with CoordinationBus(BusConfig(mission, listen=(endpoint,), **config)) as a:
        with CoordinationBus(BusConfig(mission, connect=(endpoint,), **config)) as b:
            yield a, b


def _state(vid: str, k: int, period_s: float = 0.1) -> CoordState:
    return CoordState(vid, segment=0, gamma=0.01 * k, gamma_rate=0.1, sim_time_s=k * period_s, seq=k)


def _lockstep(a_agent, b_agent, periods: int) -> list[tuple[int | None, int | None]]:
    """Both agents publish period k, wait for each other's non-dropped state k, and read what they see."""
    seen = []
    for k in range(periods):
        a_agent.publish(_state(a_agent.vehicle_id, k))
        b_agent.publish(_state(b_agent.vehicle_id, k))
        assert a_agent.wait_for([b_agent.vehicle_id], seq=k, timeout_s=5.0)
        assert b_agent.wait_for([a_agent.vehicle_id], seq=k, timeout_s=5.0)
        at_a = a_agent.neighbour_states().get(b_agent.vehicle_id)
        at_b = b_agent.neighbour_states().get(a_agent.vehicle_id)
        seen.append((at_a[0].seq if at_a else None, at_b[0].seq if at_b else None))
    return seen


# -- the message -------------------------------------------------------------------------------------


def test_coordstate_round_trips_exactly_and_is_small() -> None:
    s = CoordState(
        "asv1", 3, 1.0 / 3.0, -0.0123, 12.345678901234, 77, north_m=1e-7, east_m=-5.5, speed_mps=0.5
    )
    assert decode(encode(s)) == s
    bare = CoordState("asv1", 3, 0.25, 0.0, 1.0, 1)
    assert decode(encode(bare)) == bare
    # Schema 2: 61 bytes of header (seq, segment, gamma and its rate, theta and its rate, z, sim time) + id.
    assert len(encode(bare)) == 61 + len("asv1")
    assert len(encode(s)) == 61 + 4 + 24
    full = CoordState(
        "asv1", 3, 0.25, 0.01, 1.0, 1, theta_s=-3.5, theta_rate=1.02, z=0.125, vn_mps=0.3, ve_mps=-0.1
    )
    assert decode(encode(full)) == full and len(encode(full)) == 61 + 4 + 16


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"", "too short"),
        (b"\x00" * 70, "not a coordination state"),
        # Schema 1 carried the previous segment's gamma rate on a switch frame: refused.
        (b"CS\x01" + b"\x00" * 70, "schema 1"),
        (encode(CoordState("asv1", 0, 0.5, 0.0, 1.0, 1))[:-2], "truncated"),
        (encode(CoordState("asv1", 0, 0.5, 0.0, 1.0, 1)) + b"x", "truncated or padded"),
    ],
)
def test_decode_rejects_garbage_with_a_clear_error(payload: bytes, match: str) -> None:
    with pytest.raises(CoordStateError, match=match):
        decode(payload)


def test_coordstate_fields_are_checked_by_name() -> None:
    with pytest.raises(CoordStateError, match="gamma"):
        CoordState("asv1", 0, math.nan, 0.0, 0.0, 0)
    with pytest.raises(CoordStateError, match="vehicle_id"):
        CoordState("asv/1", 0, 0.0, 0.0, 0.0, 0)
    with pytest.raises(CoordStateError, match="seq"):
        CoordState("asv1", 0, 0.0, 0.0, 0.0, -1)
    with pytest.raises(CoordStateError, match="east_m"):
        CoordState("asv1", 0, 0.0, 0.0, 0.0, 0, north_m=1.0)
    with pytest.raises(BusError, match="mode"):
        BusConfig("m", mode="mesh")


# -- in one process ----------------------------------------------------------------------------------


def test_two_sessions_exchange_states_and_events() -> None:
    with _pair("t-exchange") as (a, b):
        va, vb = a.agent("v1"), b.agent("v2")
        assert a.wait_alive(["v1", "v2"], timeout_s=5.0)
        assert b.wait_alive(["v1", "v2"], timeout_s=5.0)
        seen = _lockstep(va, vb, 20)
        assert seen == [(k, k) for k in range(20)]
        got, visible_at = va.neighbour_states()["v2"]
        assert got == _state("v2", 19)
        assert visible_at == pytest.approx(1.9)
        assert a.counters().links[("v2", "v1")].delivered == 20
        assert b.counters().links[("v1", "v2")].delivered == 20

        b.publish_event({"kind": "mode", "vehicle": "v2", "text": "AUTO"})
        deadline = time.monotonic() + 5.0
        events: list[dict] = []
        while not events and time.monotonic() < deadline:
            events = a.events()
            time.sleep(0.005)
        assert events == [{"schema": 1, "kind": "mode", "vehicle": "v2", "text": "AUTO"}]


def test_agents_in_one_process_hear_only_their_neighbours() -> None:
    # Line topology v1 - v2 - v3 on a single session: local agents hear each other through Zenoh too.
    with CoordinationBus(BusConfig("t-local")) as bus:
        v1 = bus.agent("v1", neighbours=["v2"])
        v2 = bus.agent("v2", neighbours=["v1", "v3"])
        v3 = bus.agent("v3", neighbours=["v2"])
        for agent in (v1, v2, v3):
            agent.publish(_state(agent.vehicle_id, 0))
        assert v2.wait_for(["v1", "v3"], seq=0, timeout_s=5.0)
        assert v1.wait_for(["v2", "v3"], seq=0, timeout_s=5.0)  # v3's arrival is waited for, then ignored
        assert set(v1.neighbour_states()) == {"v2"}
        assert set(v2.neighbour_states()) == {"v1", "v3"}
        assert set(v3.neighbour_states()) == {"v2"}
        # liveliness tokens travel on their own: wait (bounded) rather than read at once
        assert bus.wait_alive(["v1", "v2", "v3"], timeout_s=5.0), bus.alive()
        assert bus.alive() == {"v1", "v2", "v3"}
        assert ("v3", "v1") not in bus.counters().links


def test_bernoulli_30_percent_loss_is_seeded_and_repeatable() -> None:
    periods = 500
    net = LinkModel(BernoulliLoss(0.3))

    def run(seed: int) -> tuple[list, dict]:
        with _pair("t-loss", seed=seed, link=net) as (a, b):
            va, vb = a.agent("v1"), b.agent("v2")
            assert a.wait_alive(["v2"], 5.0) and b.wait_alive(["v1"], 5.0)
            seen = _lockstep(va, vb, periods)
            return seen, {**a.counters().links, **b.counters().links}

    seen1, counters1 = run(seed=2024)
    seen2, counters2 = run(seed=2024)
    assert seen1 == seen2
    assert counters1 == counters2
    for link in (("v1", "v2"), ("v2", "v1")):
        c = counters1[link]
        assert c.sent == periods
        # Binomial: 4 sigma = 4 * sqrt(0.3 * 0.7 / 500) = 0.082 around 0.7 delivered.
        assert abs(c.delivered / periods - 0.7) < 4.0 * math.sqrt(0.21 / periods)
        # The bus dropped exactly what the pure model says for (seed, link, seq).
        model_link = NetModel(2024, net).link(*link)
        assert c.dropped == sum(model_link.lost(k) for k in range(periods))
    # What v1 sees of v2 at period k: the newest delivered seq <= k.
    lost = NetModel(2024, net).link("v2", "v1")
    newest = None
    for k, (at_v1, _at_v2) in enumerate(seen1):
        if not lost.lost(k):
            newest = k
        assert at_v1 == newest

    seen3, _ = run(seed=2025)
    assert seen3 != seen1

    # The same two agents on one session in one process see exactly the same.
    with CoordinationBus(BusConfig("t-loss-local", seed=2024, link=net)) as bus:
        assert _lockstep(bus.agent("v1"), bus.agent("v2"), periods) == seen1


def test_delay_holds_states_back_until_receiver_sim_time() -> None:
    link = LinkModel(delay_s=0.25, jitter_s=0.1)
    with _pair("t-delay", seed=5, link=link) as (a, b):
        va, vb = a.agent("v1"), b.agent("v2")
        assert a.wait_alive(["v2"], 5.0) and b.wait_alive(["v1"], 5.0)
        for k in range(10):
            vb.publish(_state("v2", k))  # sent at sim time 0.0, 0.1, ..., 0.9
        assert va.wait_for(["v2"], seq=9, timeout_s=5.0)
        model = NetModel(5, link).link("v2", "v1")
        assert va.neighbour_states(sim_time_s=0.2) == {}  # nothing can be visible before 0.25
        for t in (0.3, 0.5, 0.8, 1.2, 1.3):
            visible = [k for k in range(10) if 0.1 * k + model.delay_s(k) <= t + 1e-9]
            got = va.neighbour_states(sim_time_s=t).get("v2")
            if visible:
                assert got is not None
                assert got[0].seq == max(visible)
                assert got[1] == pytest.approx(got[0].sim_time_s + model.delay_s(got[0].seq))
            else:
                assert got is None


def test_wait_for_skips_model_drops_and_times_out_on_silence() -> None:
    cut = {("v2", "v1"): LinkModel(BernoulliLoss(1.0))}
    with CoordinationBus(BusConfig("t-wait", links=cut)) as bus:
        v1 = bus.agent("v1")
        # v2 has never spoken: a state the model drops is not waited for, any other is.
        assert v1.wait_for(["v2"], seq=0, timeout_s=0.0)
        assert not v1.wait_for(["v3"], seq=0, timeout_s=0.05)
        assert v1.missing(["v2", "v3"], seq=0) == {"v3"}
        assert not v1.wait_for(["v3"], sim_time_s=0.0, timeout_s=0.05)


def test_garbage_on_the_state_key_is_counted_and_dropped() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with CoordinationBus(BusConfig("t-garbage", listen=(endpoint,))) as bus:
        gs = bus.agent("gs")
        cfg = BusConfig("t-garbage", connect=(endpoint,)).zenoh_config()
        with zenoh.open(cfg) as raw:
            pub = raw.declare_publisher(state_key("t-garbage", "v9"))
            deadline = time.monotonic() + 5.0
            while not pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.005)
            pub.put(b"\xff" * 80)  # garbage
            pub.put(b"CS\x07" + b"\x00" * 80)  # a schema from the future
            pub.put(encode(_state("v8", 0)))  # a valid state on another vehicle's key
            raw.put("coopsim/t-garbage/events", b"[not json")
            pub.put(encode(_state("v9", 0)))  # then a good one: the bus still works
            assert gs.wait_for(["v9"], seq=0, timeout_s=5.0)
            pub.undeclare()
        c = bus.counters()
        assert c.states_rejected == 3
        assert c.states_received == 1
        assert c.events_rejected == 1
        garbage, future, spoofed, event = c.recent_rejects
        assert "not a coordination state" in garbage
        assert "schema 7 is not supported" in future
        assert "'v8'" in spoofed and "'v9'" in spoofed
        assert "event" in event
        assert set(gs.neighbour_states(sim_time_s=0.0)) == {"v9"}


def test_event_triggered_frames_complete_without_a_state_every_frame() -> None:
    """With event-triggered sending a frame may carry no state; the frame marker (plumbing, outside the link
    model) tells a lockstep receiver the frame is complete, and which state to wait for."""
    sent_at = {0, 3, 7}
    link = LinkModel(BernoulliLoss(0.5))
    drops = {k for k in range(10) if NetModel(5, link).link("v2", "v1").lost(k)}
    with _pair("t-frames", seed=5, link=link) as (a, b):
        va, vb = a.agent("v1"), b.agent("v2")
        assert a.wait_alive(["v2"], timeout_s=5.0)
        last = None
        seen = []
        for k in range(10):
            if k in sent_at:
                vb.publish(_state("v2", k))
                last = k
            vb.publish_frame(k, last)
            assert va.wait_for(["v2"], seq=k, timeout_s=5.0, frames=True)
            got = va.neighbour_states(sim_time_s=0.1 * k).get("v2")
            seen.append(got[0].seq if got else None)
        # The newest state sent so far and not dropped is the one heard, every frame.
        expected, heard = [], None
        for k in range(10):
            if k in sent_at and k not in drops:
                heard = k
            expected.append(heard)
        assert seen == expected
        # Markers are not coordination traffic: the link counted the three states only.
        c = a.counters().links[("v2", "v1")]
        assert c.sent == 3 and c.delivered == 3 - len(sent_at & drops)
        # A receiver waiting for a frame whose marker has not come times out and names the sender.
        assert not va.wait_for(["v2"], seq=10, timeout_s=0.2, frames=True)
        assert va.missing(["v2"], seq=10, frames=True) == {"v2"}


# -- across processes --------------------------------------------------------------------------------


def _finish(proc, timeout_s: float) -> str:
    """Wait (bounded) for a child to exit; assert it exited 0, showing its output if not."""
    rc = proc.wait(timeout=timeout_s)
    out = proc.stdout.read().decode()
    assert rc == 0, f"child exited {rc}:\n{out}"
    return out


def _peer_args(mission: str, endpoint: str, vehicle: str, *extra: str) -> list[str]:
    return [str(PEER_SCRIPT), "--mission", mission, "--connect", endpoint, "--vehicle", vehicle, *extra]


def test_state_from_another_process_arrives_exactly(processes) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    n = 50
    with CoordinationBus(BusConfig("t-proc", listen=(endpoint,))) as bus:
        gs = bus.agent("gs")
        proc = processes.python(*_peer_args("t-proc", endpoint, "v2", "--partner", "gs", "--count", str(n)))
        assert bus.wait_alive(["v2"], timeout_s=10.0)
        gs.publish(_state("gs", 0))
        assert gs.wait_for(["v2"], seq=n - 1, timeout_s=10.0)
        got, _visible = gs.neighbour_states(sim_time_s=100.0)["v2"]
        assert got == bus_peer.expected_state("v2", n - 1)
        assert bus.counters().links[("v2", "gs")].sent == n
        report = json.loads(_finish(proc, 10.0).strip().splitlines()[-1])
        assert report == {"published": n, "heard": {"gamma": 0.0, "seq": 0}}
        assert bus.wait_alive(["v2"], timeout_s=5.0, present=False)


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "hung"])
def test_vanished_process_leaves_alive_within_its_lease(processes, how: signal.Signals) -> None:
    # Killed: its TCP link closes at once. Hung (SIGSTOP, socket still open): only the lease expiry tells.
    lease_ms = 1000
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with CoordinationBus(BusConfig("t-kill", listen=(endpoint,), lease_ms=lease_ms)) as bus:
        bus.agent("gs")
        proc = processes.python(*_peer_args("t-kill", endpoint, "v3", "--hold", "--lease-ms", str(lease_ms)))
        assert bus.wait_alive(["v3"], timeout_s=10.0)
        os.kill(proc.pid, how)
        try:
            # Bound: the lease plus 1 s of slack for a loaded 2-core machine.
            assert bus.wait_alive(["v3"], timeout_s=lease_ms / 1000.0 + 1.0, present=False)
            assert bus.alive() == {"gs"}
        finally:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)


def test_process_that_never_closes_its_bus_still_exits(processes) -> None:
    # The worst case for docs/reference/zenoh-and-rerun.md pitfall 1: data flowed both ways, then exit
    # without close().
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with CoordinationBus(BusConfig("t-exit", listen=(endpoint,))) as bus:
        gs = bus.agent("gs")
        proc = processes.python(
            *_peer_args("t-exit", endpoint, "v4", "--partner", "gs", "--count", "5", "--no-close")
        )
        assert bus.wait_alive(["v4"], timeout_s=10.0)
        gs.publish(_state("gs", 0))
        assert gs.wait_for(["v4"], seq=4, timeout_s=10.0)
        # An abort in interpreter finalisation would show as -SIGABRT and "FATAL" in the output.
        out = _finish(proc, 15.0)
        assert '"published": 5' in out
        assert "FATAL" not in out and "Traceback" not in out


def test_agent_processes_in_client_mode_hear_each_other_through_the_ground_station(processes) -> None:
    # Star: the ground station's peer session routes between vehicle processes in client mode.
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    n = 10
    with CoordinationBus(BusConfig("t-star", listen=(endpoint,))) as bus:
        procs = {
            me: processes.python(
                *_peer_args(
                    "t-star",
                    endpoint,
                    me,
                    "--mode",
                    "client",
                    "--partner",
                    other,
                    "--count",
                    str(n),
                    "--partner-seq",
                    str(n - 1),
                )
            )
            for me, other in (("v5", "v6"), ("v6", "v5"))
        }
        for me, other in (("v5", "v6"), ("v6", "v5")):
            report = json.loads(_finish(procs[me], 15.0).strip().splitlines()[-1])
            expected = bus_peer.expected_state(other, n - 1)
            assert report == {"published": n, "heard": {"gamma": expected.gamma, "seq": n - 1}}
        # The ground station, an observer here, saw both streams too.
        latest = bus.latest_states()
        assert latest["v5"] == bus_peer.expected_state("v5", n - 1)
        assert latest["v6"] == bus_peer.expected_state("v6", n - 1)
