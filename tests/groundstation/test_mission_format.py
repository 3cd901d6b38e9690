"""The issue-10 mission keys (docs/missions.md): per-vehicle environment, per-segment speeds, per-link network
overrides, scheduled outages, topology changes, event-triggered broadcasting, the progress and
feed-forward switches; every bad value rejected naming the file, the field, the value and the fix."""

from __future__ import annotations

import copy

import pytest

from groundstation.coordination.netmodel import LinkModel, NetModel
from groundstation.mission import MissionError, parse_mission

BASE = {
    "name": "fmt",
    "duration_s": 60.0,
    "home": {"lat_deg": 38.7, "lon_deg": -9.3},
    "coordination": {"law": "pi_consensus"},
    "vehicles": [
        {
            "id": "asv1",
            "class": "asv",
            "nominal_speed_mps": 0.5,
            "path": {
                "segments": [
                    {"type": "line", "start": [0.0, 0.0], "end": [0.0, 10.0]},
                    {"type": "line", "start": [0.0, 10.0], "end": [0.0, 30.0]},
                ]
            },
        },
        {
            "id": "quad1",
            "class": "quad",
            "nominal_speed_mps": 0.5,
            "altitude_m": 10.0,
            "path": {
                "segments": [
                    {"type": "line", "start": [3.0, 0.0], "end": [3.0, 10.0]},
                    {"type": "line", "start": [3.0, 10.0], "end": [3.0, 40.0]},
                ]
            },
        },
        {
            "id": "quad2",
            "class": "quad",
            "nominal_speed_mps": 0.8,
            "altitude_m": 10.0,
            "path": {
                "segments": [
                    {"type": "line", "start": [6.0, 0.0], "end": [6.0, 10.0]},
                    {"type": "line", "start": [6.0, 10.0], "end": [6.0, 30.0]},
                ]
            },
        },
    ],
}


def _load(edit=None):
    data = copy.deepcopy(BASE)
    if edit:
        edit(data)
    return parse_mission(data, source="m.toml")


def _error(edit, *fragments):
    with pytest.raises(MissionError) as info:
        _load(edit)
    text = str(info.value)
    assert text.startswith("m.toml: "), text
    for f in fragments:
        assert f in text, text
    return text


def test_environment_goes_to_the_vehicle_s_sitl():
    def edit(d):
        d["vehicles"][0]["environment"] = {"current_ne_mps": [-0.1, 0.05]}
        d["vehicles"][1]["environment"] = {"wind_ned_mps": [2.0, 0.0, 0.0]}

    m = _load(edit)
    # "--opt=value": a negative component must not read as an option of its own.
    assert m.vehicle("asv1").environment.sitl_args() == ["--current=-0.1,0.05"]
    assert m.vehicle("quad1").environment.sitl_args() == ["--wind=2,0,0"]
    assert m.vehicle("quad2").environment.sitl_args() == []
    _error(
        lambda d: d["vehicles"][1].update(environment={"current_ne_mps": [0.1, 0.0]}),
        "vehicles[1] (quad1).environment.current_ne_mps",
        "[0.1, 0.0]",
        "does not feel the current",
        "remove current_ne_mps",
    )
    _error(
        lambda d: d["vehicles"][0].update(environment={"current_ne_mps": [0.1]}),
        "environment.current_ne_mps",
        "expected an array of 2 finite numbers",
    )
    _error(
        lambda d: d["vehicles"][0].update(environment={"curent_ne_mps": [0.1, 0.0]}),
        "unknown key; did you mean 'current_ne_mps'?",
    )


def test_schedule_speeds_and_per_segment_speeds():
    m = _load()
    # The first segment (10 m) at 0.5 m/s for everybody: 20 s; the second is quad1's 30 m at 0.5: 60 s.
    assert m.schedule["quad2"].durations_s == pytest.approx((20.0, 60.0))
    assert m.schedule["asv1"].speeds_mps == pytest.approx((0.5, 20.0 / 60.0))
    m = _load(lambda d: d["vehicles"][1].update(segment_speeds_mps=[0.5, 1.0]))
    assert m.schedule["asv1"].durations_s == pytest.approx((20.0, 40.0))  # now asv1's 20 m at 0.5 m/s
    _error(
        lambda d: d["vehicles"][1].update(segment_speeds_mps=[0.5]),
        "vehicles[1] (quad1).segment_speeds_mps: 1 speeds for a path of 2 segments",
    )
    _error(
        lambda d: d["vehicles"][0].update(segment_speeds_mps=[0.5, 1.5]),
        "segment_speeds_mps",
        "1.5",
        "above 1",
        "use values <= 1",
    )


def test_per_link_overrides_and_scheduled_outages():
    def edit(d):
        d["network"] = {
            "delay_ms": 20.0,
            "links": [
                {
                    "from": "asv1",
                    "to": "quad1",
                    "both_ways": True,
                    "delay_ms": 150.0,
                    "loss": {"kind": "bernoulli", "p": 0.5},
                },
            ],
            "outages": [
                {"start_s": 10.0, "end_s": 12.0, "vehicles": ["quad2"]},
                {"start_s": 30.0, "end_s": 31.0, "links": [["asv1", "quad1"]], "both_ways": False},
            ],
        }

    net = _load(edit).network
    assert {(ls.sender, ls.receiver) for ls in net.links} == {("asv1", "quad1"), ("quad1", "asv1")}
    assert all(ls.delay_ms == 150.0 and ls.jitter_ms == 0.0 and ls.loss["p"] == 0.5 for ls in net.links)
    assert net.worst_delay_s == pytest.approx(0.15)
    cut_q2, cut_one = net.outages
    assert ("quad2", "asv1") in cut_q2.pairs and ("quad1", "quad2") in cut_q2.pairs and len(cut_q2.pairs) == 4
    assert cut_one.pairs == {("asv1", "quad1")}
    _error(
        lambda d: d.update(network={"links": [{"from": "asv1", "to": "asv9"}]}),
        "network.links[0].to",
        "'asv9' is not a vehicle id",
        "known: asv1, quad1, quad2",
    )
    _error(
        lambda d: d.update(network={"outages": [{"start_s": 5.0, "end_s": 4.0, "vehicles": ["asv1"]}]}),
        "network.outages[0].end_s",
        "must be > 5",
    )
    _error(
        lambda d: d.update(network={"outages": [{"start_s": 5.0, "end_s": 6.0}]}),
        "network.outages[0].links",
        "no link is cut",
    )
    # The link model is a pure function of the seq: an outage is a range of seq, lost for sure.
    nm = NetModel(1, LinkModel(), outages={("a", "b"): ((100, 119),)})
    assert [nm.link("a", "b").lost(s) for s in (99, 100, 119, 120)] == [False, True, True, False]
    assert not nm.link("b", "a").lost(110)


def test_topology_changes_in_time_windows():
    def edit(d):
        d["coordination"]["topology_changes"] = [
            {
                "start_s": 20.0,
                "end_s": 40.0,
                "topology": "explicit",
                "neighbours": {"asv1": [], "quad1": ["quad2"], "quad2": ["quad1"]},
            },
        ]

    m = _load(edit)
    assert m.neighbours_at(10.0)["asv1"] == ("quad1", "quad2")
    assert m.neighbours_at(25.0)["asv1"] == () and m.neighbours_at(40.0)["asv1"] == ("quad1", "quad2")
    assert m.heard()["quad1"] == ("asv1", "quad2")
    c = m.make_coordinator("asv1")
    assert c.neighbours_at(25.0) == frozenset() and c.neighbours_at(45.0) == {"quad1", "quad2"}
    _error(
        lambda d: d["coordination"].update(
            topology_changes=[
                {"start_s": 0.0, "end_s": 5.0, "topology": "ring"},
                {"start_s": 4.0, "end_s": 9.0, "topology": "line"},
            ]
        ),
        "topology_changes[1].start_s",
        "overlaps",
    )


def test_event_triggered_broadcasting_and_the_progress_switches():
    m = _load(lambda d: d["coordination"].update(broadcast="event", event_threshold_s=0.1))
    assert m.coordination.settings.event_triggered and m.coordination.settings.event_threshold_s == 0.1
    _error(
        lambda d: d["coordination"].update(broadcast="sometimes"),
        "coordination.broadcast",
        "'sometimes' is not one of periodic, event",
    )
    _error(
        lambda d: d["coordination"].update(
            law="cole2018", k_sync_mps=0.5, progress="segment", broadcast="event"
        ),
        "coordination.broadcast",
        'needs progress = "schedule"',
    )
    _error(
        lambda d: d["coordination"].update(law="cole2018", k_sync_mps=0.5),
        "coordination.denominator",
        "'gamma' divides by the per-segment gamma",
    )
    report = _load(
        lambda d: d["coordination"].update(
            law="cole2018", k_sync_mps=0.5, progress="segment", feed_forward=False
        )
    )
    assert report.agent_options("asv1")["feed_forward"] is False
    assert _load().agent_options("asv1")["feed_forward"] is True
