"""Mission files: every shipped mission loads with the report's figures, and every validation error names
the field, the value and the fix."""

from __future__ import annotations

import copy
import math
from pathlib import Path as FsPath

import pytest

from groundstation.mission import MissionError, load_mission, parse_mission, shipped_missions
from groundstation.mission.path import Arc, Line

REPO = FsPath(__file__).resolve().parents[2]
MISSIONS = REPO / "missions"


# What a run spends besides following its path at the nominal speed: the start from rest (the ASV's 1.5 s
# speed filter, the quadcopter's ramp) and capturing the path from where the vehicle drifted while the
# fleet armed and took off (~10-20 s on the demo); a margin below this would end a mission in its last
# segment on any disturbance.
START_ALLOWANCE_S = 20.0


def test_every_shipped_mission_lasts_long_enough_for_its_own_path():
    """A mission whose duration ends before its vehicles can have flown their paths at their nominal speeds
    cannot complete every segment under any preset (asv_lawnmower's 540 s for its 614 s path did not)."""
    for f in shipped_missions(MISSIONS):
        m = load_mission(f)
        for v in m.vehicles:
            needed_s = m.paths()[v.id].length_m / v.nominal_speed_mps + START_ALLOWANCE_S
            assert m.duration_s >= needed_s, (f.stem, v.id, m.duration_s, round(needed_s))


def test_every_shipped_mission_loads():
    files = shipped_missions(MISSIONS)
    names = {f.stem for f in files}
    for required in (
        "table9_asv_arcs",
        "table10_quad_arcs",
        "asv_lawnmower",
        "quad_lawnmower",
        "quad2_parallel_lines",
        "quad2_concentric_arcs",
        "asv2_lawnmower",
        "asv_quad_lawnmower",
        "quad4_lawnmower",
        "asv2_quad2_lawnmower_original",
        "asv2_quad2_lawnmower_modified",
        "asv_racetrack",
    ):
        assert required in names
    for f in files:
        m = load_mission(f)
        assert m.name == f.stem  # file name and mission name agree
        paths = m.paths()
        assert set(paths) == set(m.ids)
        assert m.neighbours().keys() == set(m.ids)
        for v in m.vehicles:
            assert (v.altitude_m is not None) == (v.vehicle_class == "quad")
            assert m.make_guidance(v.id).name == m.guidance_for(v.id).law
            coordinator = m.make_coordinator(v.id)
            assert coordinator.update(0, 0.0, 0.0, [], 0.1) == 0.0  # no neighbours heard yet: no correction


def _arc_diameters(m, vid):
    return [round(s.diameter_m, 9) for s in m.paths()[vid].segments if isinstance(s, Arc)]


def test_report_scenarios_carry_the_report_figures():
    t9 = load_mission(MISSIONS / "table9_asv_arcs.toml")
    assert [_arc_diameters(t9, v) for v in t9.ids] == [[16.0], [12.0], [8.0], [4.0]]
    assert {v.nominal_speed_mps for v in t9.vehicles} == {0.5} and t9.coordination.law == "none"
    assert t9.allow_small_arcs
    t10 = load_mission(MISSIONS / "table10_quad_arcs.toml")
    assert [_arc_diameters(t10, v) for v in t10.ids] == [[4.0], [3.0], [2.0], [1.0]]
    asv = load_mission(MISSIONS / "asv_lawnmower.toml")
    p = asv.paths()["asv1"]
    assert len(p) == 5 and p.length_m == pytest.approx(3 * 25 + math.pi * 25)
    # SI radian gains (docs/path-following.md), not the report's degree-form 5 / 0.2.
    assert asv.guidance["asv"].gains.k_p_e == 0.5 and asv.guidance["asv"].gains.k_i_e == 0.04
    quad = load_mission(MISSIONS / "quad_lawnmower.toml")
    assert quad.vehicles[0].altitude_m == 10.0 and quad.guidance["quad"].gains.k_p_e == 2.0
    lines = load_mission(MISSIONS / "quad2_parallel_lines.toml")
    assert [type(s) for s in lines.paths()["quad2"].segments] == [Line]
    assert lines.vehicle("quad1").start.north_m == -0.05
    arcs = load_mission(MISSIONS / "quad2_concentric_arcs.toml")
    assert [_arc_diameters(arcs, v) for v in arcs.ids] == [[20.0], [16.0]]
    two_asv = load_mission(MISSIONS / "asv2_lawnmower.toml")
    assert [len(p) for p in two_asv.paths().values()] == [17, 17]
    assert _arc_diameters(two_asv, "asv1")[:2] == [35.0, 25.0] and _arc_diameters(two_asv, "asv2")[:2] == [
        25.0,
        35.0,
    ]
    assert two_asv.vehicle("asv2").start.north_m == 5.0
    assert two_asv.coordination.gains.k_sync_mps == 1.0
    mixed = load_mission(MISSIONS / "asv_quad_lawnmower.toml")
    assert [v.vehicle_class for v in mixed.vehicles] == ["quad", "asv"]
    q4 = load_mission(MISSIONS / "quad4_lawnmower.toml")
    assert [v.start.north_m for v in q4.vehicles] == [0.0, 2.0, 4.0, 6.0]
    demo = load_mission(MISSIONS / "asv2_quad2_lawnmower_modified.toml")
    orig = load_mission(MISSIONS / "asv2_quad2_lawnmower_original.toml")
    fig33 = load_mission(MISSIONS / "asv2_quad2_lawnmower_modified_report.toml")
    assert fig33.coordination.law == "cole2018_modified" and orig.coordination.law == "cole2018"
    assert (fig33.coordination.gains.k_d, fig33.coordination.gains.k_i) == (5.0, 1.0)
    # The report's scenarios run as the report ran them: per-segment gamma, no speed profile, its integral.
    for m in (orig, fig33, two_asv, mixed, q4, lines, arcs):
        assert m.coordination.settings.progress == "segment" and not m.coordination.settings.feed_forward
    assert fig33.coordination.gains.integrator == "local"
    # The demo flies the defaults: schedule progress, the speed profile, PI consensus with derived gains.
    assert demo.coordination.law == "pi_consensus" and demo.coordination.settings.progress == "schedule"
    assert demo.coordination.settings.feed_forward and not demo.coordination.gains.unresolved
    assert [v.vehicle_class for v in fig33.vehicles] == [v.vehicle_class for v in demo.vehicles]
    assert [v.vehicle_class for v in demo.vehicles] == ["asv", "asv", "quad", "quad"]
    assert [v.start.north_m for v in demo.vehicles] == [0.0, 2.0, 4.0, 6.0]
    assert [v.instance for v in demo.vehicles] == [0, 1, 2, 3]
    assert {k: p.length_m for k, p in demo.paths().items()} == {
        k: p.length_m for k, p in orig.paths().items()
    }
    track = load_mission(MISSIONS / "asv_racetrack.toml")
    assert track.paths()["asv1"].end == pytest.approx((0.0, 0.0), abs=1e-9)
    lossy = load_mission(MISSIONS / "asv2_quad2_lawnmower_tanh_lossy.toml")
    assert lossy.network.loss_table() == {
        "kind": "gilbert_elliott",
        "mean_loss_rate": 0.2,
        "mean_burst_length": 5.0,
    }
    assert lossy.neighbours()["asv1"] == ("quad2", "asv2")


BASE = {
    "name": "t",
    "duration_s": 60.0,
    "home": {"lat_deg": 38.7, "lon_deg": -9.3},
    "coordination": {"law": "cole2018", "k_sync_mps": 0.5, "progress": "segment"},
    "vehicles": [
        {
            "id": "asv1",
            "class": "asv",
            "nominal_speed_mps": 0.5,
            "path": {"builder": "lawnmower", "swath_m": 20.0, "arc_diameter_m": 20.0, "segments": 3},
        },
        {
            "id": "quad1",
            "class": "quad",
            "nominal_speed_mps": 0.5,
            "altitude_m": 10.0,
            "path": {"segments": [{"type": "line", "start": [0.0, 0.0], "end": [0.0, 10.0]}]},
        },
    ],
}


def mission(edit=None):
    data = copy.deepcopy(BASE)
    if edit:
        edit(data)
    return parse_mission(data, "m.toml")


def test_base_mission_is_valid_and_has_defaults():
    m = mission()
    assert m.clock.mode == "lockstep" and m.guidance_rate_hz == 10.0 and m.end_behaviour == "hold"
    assert m.vehicle("asv1").connection == "launch" and [v.instance for v in m.vehicles] == [0, 1]
    assert m.vehicle("asv1").params == "medusa"
    assert m.vehicle("quad1").start.yaw_deg == pytest.approx(90.0)  # the path's start heading
    assert m.network.loss_kind == "none"


def _expect(edit, *fragments):
    with pytest.raises(MissionError) as info:
        mission(edit)
    msg = str(info.value)
    assert msg.startswith("m.toml: ")
    for frag in fragments:
        assert frag in msg, msg
    return msg


def test_error_unknown_key_with_suggestion():
    def edit(d):
        d["vehicles"][0]["nominal_speed"] = 0.5

    _expect(edit, "vehicles[0] (asv1).nominal_speed: unknown key", "did you mean 'nominal_speed_mps'?")

    def edit_top(d):
        d["durration_s"] = 1.0

    _expect(edit_top, "durration_s: unknown key", "did you mean 'duration_s'?")


def test_error_wrong_type():
    def edit(d):
        d["vehicles"][0]["nominal_speed_mps"] = "0.5"

    _expect(
        edit,
        "vehicles[0] (asv1).nominal_speed_mps: expected a number, got string '0.5'",
        "write `nominal_speed_mps = 0.5`",
    )

    def edit_bool(d):
        d["allow_small_arcs"] = "yes"

    _expect(edit_bool, "allow_small_arcs: expected true or false, got string 'yes'")


def test_error_missing_field_and_bad_choice():
    def edit(d):
        del d["home"]["lat_deg"]

    _expect(edit, "home.lat_deg: missing; add `lat_deg = 38.7`")

    def edit_class(d):
        d["vehicles"][0]["class"] = "asb"

    _expect(edit_class, "vehicles[0] (asv1).class: 'asb' is not one of asv, quad (did you mean 'asv'?)")


def test_error_arc_below_minimum_turn_diameter_and_the_ways_around_it():
    def small(d):
        d["vehicles"][0]["path"]["arc_diameter_m"] = 8.0

    _expect(
        small,
        "vehicles[0] (asv1).path: segment 1 is an arc of diameter 8 m",
        "below the asv minimum turn diameter 10 m (report section 5.3)",
        "allow_small_arcs = true",
    )

    def allowed(d):
        small(d)
        d["allow_small_arcs"] = True

    assert _arc_diameters(mission(allowed), "asv1") == [8.0]

    def lowered(d):
        small(d)
        d["min_turn_diameter_m"] = {"asv": 5.0}

    mission(lowered)

    def quad_small(d):
        d["vehicles"][1]["path"] = {
            "segments": [{"type": "arc", "start": [0, 0], "end": [2, 0], "direction": "cw"}]
        }

    _expect(quad_small, "arc of diameter 2 m, below the quad minimum turn diameter 3 m")


def test_error_discontinuous_path():
    def edit(d):
        d["vehicles"][1]["path"]["segments"].append(
            {"type": "line", "start": [0.0, 12.0], "end": [5.0, 12.0]}
        )

    _expect(
        edit,
        "vehicles[1] (quad1).path: segment 1 starts at (0, 12) but segment 0 ends at (0, 10), 2 m apart",
        "make each segment start where the previous one ends",
    )


def test_error_duplicate_ids_and_instances():
    def dup(d):
        d["vehicles"][1]["id"] = "asv1"

    _expect(dup, "vehicles[1].id: 'asv1' is already used by vehicles[0]; give every vehicle its own id")

    def dup_instance(d):
        d["vehicles"][0]["instance"] = 3
        d["vehicles"][1]["instance"] = 3

    _expect(dup_instance, "vehicles[1] (quad1).instance: 3 is already used by vehicle 'asv1'")


@pytest.mark.parametrize(
    "conn",
    ["udp:127.0.0.1:14550", "udpin:0.0.0.0:14550", "udpout:localhost:14551", "tcp:127.0.0.1:5760", "launch"],
)
def test_valid_connection_strings(conn):
    def edit(d):
        d["vehicles"][0]["connection"] = conn

    assert mission(edit).vehicle("asv1").connection == conn


@pytest.mark.parametrize(
    "conn",
    [
        "127.0.0.1:5760",
        "tcp:127.0.0.1",
        "serial:/dev/ttyUSB0:57600",
        "tcp:127.0.0.1:70000",
        "udp::14550",
        "Launch",
    ],
)
def test_error_bad_connection_string(conn):
    def edit(d):
        d["vehicles"][0]["connection"] = conn

    _expect(
        edit,
        f"vehicles[0] (asv1).connection: {conn!r} is not a valid connection",
        "udp:HOST:PORT",
        "tcp:HOST:PORT",
        '"launch"',
    )


def test_error_k_sync_above_nominal_speed():
    def edit(d):
        d["vehicles"][1]["nominal_speed_mps"] = 0.25

    _expect(
        edit,
        "coordination.k_sync_mps = 0.5 m/s exceeds the nominal speed of vehicle 'quad1' (0.25 m/s)",
        "set k_sync_mps <= 0.25",
    )


def test_error_altitude_rules():
    def no_alt(d):
        del d["vehicles"][1]["altitude_m"]

    _expect(no_alt, "vehicles[1] (quad1).altitude_m: missing; add `altitude_m = 10.0`")

    def asv_alt(d):
        d["vehicles"][0]["altitude_m"] = 5.0

    _expect(asv_alt, "vehicles[0] (asv1).altitude_m: an ASV stays on the surface; remove altitude_m")


def test_error_topology_clock_network_guidance():
    def explicit(d):
        d["coordination"]["topology"] = "explicit"
        d["coordination"]["neighbours"] = {"asv1": ["quad9"], "quad1": ["asv1"]}

    _expect(explicit, "topology.neighbours.asv1: neighbour 'quad9' is not a vehicle id")

    def speedup(d):
        d["clock"] = {"mode": "speedup", "speedup": 0.0}

    _expect(speedup, "clock.speedup: 0 must be > 0")

    def loss(d):
        d["network"] = {"loss": {"kind": "bernoulli", "p": 1.5}}

    _expect(loss, "network.loss.p: 1.5 is above 1; use a value <= 1")

    def loss_kind(d):
        d["network"] = {"loss": {"kind": "gilbert"}}

    _expect(loss_kind, "network.loss.kind: 'gilbert' is not one of none, bernoulli, gilbert_elliott")

    def gain(d):
        d["guidance"] = {"asv": {"law": "los", "k_p_e": 5.0}}

    _expect(gain, "guidance.asv.k_p_e: unknown key", "lookahead_m")

    def lookahead(d):
        d["guidance"] = {"asv": {"law": "los", "lookahead_m": 0.0}}

    _expect(lookahead, "guidance.asv.lookahead_m = 0.0: must be a finite number > 0")

    def law(d):
        d["coordination"]["law"] = "asin"

    _expect(law, "coordination.law: 'asin' is not one of none, cole2018, cole2018_modified, tanh")


def test_shared_multi_lawnmower_and_whole_path_count():
    def edit(d):
        for v in d["vehicles"]:
            del v["path"]
        d["path"] = {
            "builder": "multi_lawnmower",
            "swath_m": 20.0,
            "min_arc_diameter_m": 25.0,
            "lateral_offset_m": 5.0,
            "segments": 5,
        }
        d["coordination"]["whole_path"] = "count"

    m = mission(edit)
    assert _arc_diameters(m, "asv1") == [35.0, 25.0] and _arc_diameters(m, "quad1") == [25.0, 35.0]
    assert m.progress_tables()["asv1"] == pytest.approx((0.0, 0.2, 0.4, 0.6, 0.8, 1.0))

    def mismatch(d):
        d["coordination"]["whole_path"] = "count"

    _expect(mismatch, 'coordination.whole_path: "count" needs the same number of segments on every path')


def test_loader_file_errors(tmp_path):
    with pytest.raises(MissionError, match="no such mission file"):
        load_mission(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nduration_s = = 3\n')
    with pytest.raises(MissionError, match=r"bad.toml: not valid TOML: .*line 2"):
        load_mission(bad)
