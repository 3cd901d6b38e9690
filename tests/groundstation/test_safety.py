"""The safety layer's maths (groundstation.safety, docs/safety.md): pair rules sized from the profiles,
the true-separation monitor and its events, the CBF filter (feasibility, minimal deviation, limits, the
age margin, the give-way rule), the [safety] table's errors and the wire's position fields.

Tolerances: the filter's constraints are met to TOL_MPS (1e-6, the solver's own); "minimal deviation"
is checked against a brute-force grid search of the same QP at 0.02 m/s spacing (so within 0.03 m/s)."""

from __future__ import annotations

import copy
import math
import random

import pytest

from groundstation.coordination.state import CoordState, decode, encode
from groundstation.coordination.trigger import EventTrigger
from groundstation.mission import MissionError, parse_mission
from groundstation.profiles import vehicle_profile
from groundstation.safety.filter import (
    TOL_MPS,
    EventGuarantee,
    Neighbour,
    SafetyFilter,
    constraints,
    event_uncertainty_m,
    uncertainty_m,
)
from groundstation.safety.monitor import SeparationMonitor
from groundstation.safety.pairs import pair_key, pair_rule, separation_m
from groundstation.safety.settings import SafetySettings
from tests.generators.conflicts import KINDS, conflict

ASV, QUAD = vehicle_profile("asv"), vehicle_profile("quad")


# ---------------------------------------------------------------------------------------------- pairs
def test_pair_rules_are_sized_from_the_profiles():
    r = pair_rule("asv", "asv")
    assert r.key == "asv-asv" and not r.three_d and r.ceiling_m is None
    assert r.collision_m == pytest.approx(2 * math.hypot(0.52, 0.25))  # MEDUSA hull circle, both boats
    assert r.min_separation_m == pytest.approx(r.collision_m + 0.5)
    q = pair_rule("quad", "quad")
    assert q.three_d and q.collision_m == pytest.approx(2 * math.hypot(0.25, 0.25))
    m = pair_rule("quad", "asv")
    assert m.key == "asv-quad" == pair_key("quad", "asv") and m.ceiling_m == 3.0
    assert m.collision_m == pytest.approx(ASV.collision_radius_m + QUAD.collision_radius_m)
    over = pair_rule("asv", "asv", SafetySettings(min_separation_m={"asv-asv": 4.0}))
    assert over.min_separation_m == 4.0


def test_separation_metrics_per_class_pair():
    asv, quad = pair_rule("asv", "asv"), pair_rule("asv", "quad")
    # Surface pair: horizontal only (a wave's heave is not separation).
    assert separation_m(asv, (0.0, 0.0, 0.0), (3.0, 4.0, 1.0)) == pytest.approx(5.0)
    # Quad pair: 3-D.
    qq = pair_rule("quad", "quad")
    assert separation_m(qq, (0.0, 0.0, -5.0), (0.0, 0.0, -7.0)) == pytest.approx(2.0)
    # ASV / quad: in scope only while the quad is below the clearance (3 m).
    assert separation_m(quad, (0.0, 0.0, 0.0), (1.0, 0.0, -2.0)) == pytest.approx(math.sqrt(5.0))
    assert separation_m(quad, (0.0, 0.0, 0.0), (1.0, 0.0, -3.5)) is None


def test_monitor_min_time_and_events_with_hysteresis():
    mon = SeparationMonitor({"a": "asv", "b": "asv"})
    rule = pair_rule("asv", "asv")
    path = [5.0, 2.0, 1.6, 1.0, 1.1, 1.18, 1.17, 2.0, 1.5, 3.0]  # separation per frame [m]
    events = []
    for k, d in enumerate(path):
        events += mon.update(0.1 * k, {"a": (0.0, 0.0, 0.0), "b": (d, 0.0, 0.0)})
    kinds = [e.kind for e in events]
    # Below the minimum at 1.6 (once), below the collision distance at 1.0; 1.18 / 1.17 are within the
    # 0.05 m hysteresis of 1.154, so no second collision; out to 2.0 and back to 1.5: a second violation.
    assert kinds == ["separation", "collision", "separation"], events
    s = mon.summary()
    assert s["min_separation_m"] == pytest.approx(1.0) and s["at_s"] == pytest.approx(0.3)
    assert s["collisions"] == 1 and s["violations"] == 2 and s["pair"] == "a-b"
    assert s["pairs"]["a-b"]["required_m"] == pytest.approx(rule.min_separation_m)
    assert len(mon.rows) == len(path)


# --------------------------------------------------------------------------------------------- filter
def _nb(vid, n, e, vn, ve, *, down=0.0, age=0.0, cls="asv", own="asv", settings=None):
    p = vehicle_profile(cls)
    return Neighbour(
        vid, n, e, down, vn, ve, age, pair_rule(own, cls, settings), p.max_accel_mps2, p.max_speed_mps
    )


def _grid_qp(nominal, cs, radius, step=0.002):
    """Brute force: the feasible grid point nearest ``nominal`` (disc limit only)."""
    best, best_d = None, math.inf
    n = int(radius / step)
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            u = (i * step, j * step)
            if u[0] ** 2 + u[1] ** 2 > radius**2:
                continue
            if all(c.a_n * u[0] + c.a_e * u[1] >= c.b - 1e-9 for c in cs):
                d = math.hypot(u[0] - nominal[0], u[1] - nominal[1])
                if d < best_d:
                    best, best_d = u, d
    return best, best_d


def test_filter_leaves_a_safe_command_alone():
    f = SafetyFilter("q1", {"q1": "quad", "q2": "quad"})
    far = [_nb("q2", 30.0, 0.0, -1.0, 0.0, cls="quad", own="quad", down=-5.0)]
    r = f.filter((0.0, 0.0, -5.0), (1.0, 0.0), 0.0, (1.0, 0.0), 0.0, far)
    assert not r.active and (r.vn_mps, r.ve_mps) == (1.0, 0.0) and r.deviation_mps == 0.0


@pytest.mark.parametrize("seed", range(8))
def test_filter_is_feasible_and_minimal_against_brute_force(seed):
    """Random quad conflicts, give-way off (so the QP is the plain minimal-deviation one): the result
    meets every constraint and is as near the nominal command as the best grid point."""
    rng = random.Random(seed)
    settings = SafetySettings(starboard_bias_deg=0.0)
    f = SafetyFilter("q0", {"q0": "quad", "q1": "quad", "q2": "quad"}, settings)
    nbs = [
        _nb(
            f"q{k}",
            rng.uniform(3.0, 5.0) * math.cos(a),
            rng.uniform(3.0, 5.0) * math.sin(a),
            rng.uniform(-1, 1),
            rng.uniform(-1, 1),
            cls="quad",
            own="quad",
            down=-5.0,
            settings=settings,
        )
        for k, a in ((1, rng.uniform(-1.0, 1.0)), (2, rng.uniform(2.0, 4.0)))
    ]
    nominal = (rng.uniform(0.5, 2.0), rng.uniform(-1.0, 1.0))
    r = f.filter((0.0, 0.0, -5.0), nominal, 0.0, nominal, 0.0, nbs)
    cs = constraints((0.0, 0.0, -5.0), nominal, 0.0, nbs, f.limits, settings)
    assert r.feasible
    u = (r.vn_mps, r.ve_mps)
    if not r.active:  # the nominal command met every constraint: it must be returned untouched
        assert u == nominal and all(c.a_n * u[0] + c.a_e * u[1] >= c.b for c in cs)
        return
    assert all(c.a_n * u[0] + c.a_e * u[1] >= c.b - 10 * TOL_MPS for c in cs)
    assert math.hypot(*u) <= QUAD.max_speed_mps + 1e-9
    _best, best_d = _grid_qp(nominal, cs, QUAD.max_speed_mps, step=0.02)
    assert r.deviation_mps <= best_d + 0.03  # within the grid's resolution (0.02 m/s spacing)


def test_filter_respects_the_asv_limits_and_keeps_a_feasible_stop():
    """Head-on at 5 m: the ASV may not reverse or turn faster than its limit: its velocity stays within
    +-psi of its heading and within its top speed; stopping meets the constraint (h >= 0 there)."""
    f = SafetyFilter("a1", {"a1": "asv", "a2": "asv"})
    nb = [_nb("a2", 5.0, 0.0, -0.5, 0.0)]
    r = f.filter((0.0, 0.0, 0.0), (0.5, 0.0), 0.0, (0.5, 0.0), 0.0, nb)
    assert r.active and r.feasible
    psi = min(math.pi / 2, ASV.max_turn_rate_radps * ASV.speed_lag_s)
    speed = math.hypot(r.vn_mps, r.ve_mps)
    assert speed <= ASV.max_speed_mps + 1e-9
    if speed > 1e-6:
        assert abs(math.atan2(r.ve_mps, r.vn_mps)) <= psi + 1e-6
    assert r.vn_mps >= 0.0  # never backwards
    # It gives way to starboard: the hull is told to turn right (heading > 0 from north), not to stop dead.
    assert r.heading_rad is not None and 0.0 < r.heading_rad <= math.pi / 2


def test_filter_pushes_out_a_pair_inside_its_minimum():
    f = SafetyFilter("q1", {"q1": "quad", "q2": "quad"}, SafetySettings(starboard_bias_deg=0.0))
    nb = [_nb("q2", 0.8, 0.0, 0.0, 0.0, cls="quad", own="quad", down=-5.0)]
    r = f.filter((0.0, 0.0, -5.0), (0.0, 0.0), 0.0, (0.0, 0.0), 0.0, nb)
    assert r.active and r.vn_mps < -0.01  # away from the neighbour ahead


@pytest.mark.parametrize("altitude_m", [1.0, 2.5, 3.5, 8.0])
def test_a_quadcopter_gives_way_to_an_asv_only_below_the_surface_clearance(altitude_m):
    """ASV-quad: in scope only while the quadcopter is below surface_clearance_m (3 m). A quadcopter
    flying at an ASV 2 m ahead: below it, the filter slows or turns it (the 3-D distance counts the
    height); above it, the command goes through untouched."""
    f = SafetyFilter("q1", {"q1": "quad", "a1": "asv"}, SafetySettings(starboard_bias_deg=0.0))
    nb = [_nb("a1", 2.0, 0.0, 0.0, 0.0, cls="asv", own="quad")]
    r = f.filter((0.0, 0.0, -altitude_m), (1.0, 0.0), 0.0, (1.0, 0.0), 0.0, nb)
    if altitude_m < pair_rule("quad", "asv").ceiling_m:
        assert r.active and r.vn_mps < 1.0 - 0.05, r
    else:
        assert not r.active and (r.vn_mps, r.ve_mps) == (1.0, 0.0), r


def test_uncertainty_grows_with_age_and_makes_the_filter_more_cautious():
    assert uncertainty_m(0.0, 0.6, 1.0, 0.5) == 0.0
    assert uncertainty_m(1.0, 0.6, 1.0, 0.5) == pytest.approx(0.3)  # a t^2 / 2
    assert uncertainty_m(10.0, 0.6, 1.0, 0.5) == pytest.approx(15.0)  # (v_max + |v|) t
    f = SafetyFilter("q1", {"q1": "quad", "q2": "quad"})
    nominal = (1.0, 0.0)
    speeds = []
    for age in (0.0, 0.5, 1.0, 2.0):
        # The state is ``age`` old; its position moved on at its velocity puts it 5 m ahead now.
        nb = [_nb("q2", 5.0 + 0.5 * age, 0.0, -0.5, 0.0, cls="quad", own="quad", down=-5.0, age=age)]
        r = f.filter((0.0, 0.0, -5.0), (1.0, 0.0), 0.0, nominal, 0.0, nb)
        speeds.append(r.vn_mps)
    # Older news, slower approach (never faster): loss makes the filter more cautious, never blind.
    assert all(b <= a + 1e-9 for a, b in zip(speeds, speeds[1:], strict=False)), speeds
    assert speeds[-1] < speeds[0] - 0.05, speeds


def test_event_trigger_sends_when_the_position_or_velocity_prediction_would_be_off():
    trig = EventTrigger(0.05, 1.0, 1.0, position_m=0.1, velocity_mps=0.1)
    trig.sent(0.0, 0.0, 1.0, (0.0, 0.0, -5.0), (1.0, 0.0))
    # Progress on time in every case: only the motion decides.
    assert not trig.due(0.5, 0.5, (0.5, 0.05, -5.0), (1.0, 0.05))  # 0.05 m, 0.05 m/s off: silent
    assert trig.due(0.5, 0.5, (0.5, 0.15, -5.0), (1.0, 0.0))  # 0.15 m to the side
    assert trig.due(0.5, 0.5, (0.5, 0.0, -5.15), (1.0, 0.0))  # 0.15 m down
    assert trig.due(0.5, 0.5, (0.5, 0.0, -5.0), (0.85, 0.0))  # 0.15 m/s slower
    plain = EventTrigger(0.05, 1.0, 1.0)  # safety off: progress only, as issue 10 built it
    plain.sent(0.0, 0.0, 1.0, (0.0, 0.0, -5.0), (1.0, 0.0))
    assert not plain.due(0.5, 0.5, (0.5, 3.0, -5.0), (0.0, 1.0))


def _flight(rng: random.Random, a_max: float, v_max: float, t_end: float, dt: float = 0.01):
    """A random flight within the class's bounds: the acceleration wanders inside |a| <= a_max, the
    velocity is held within v_max (a clipped step never changes it by more than a_max dt)."""
    p, v = [0.0, 0.0, -5.0], [rng.uniform(-1, 1) * v_max / 2, rng.uniform(-1, 1) * v_max / 2]
    a = [0.0, 0.0]
    out = []
    for _ in range(int(round(t_end / dt)) + 1):
        out.append((tuple(p), tuple(v)))
        a = [x + rng.gauss(0.0, 0.4 * a_max) for x in a]
        size = math.hypot(*a)
        if size > a_max:
            a = [x * a_max / size for x in a]
        v_new = [v[0] + a[0] * dt, v[1] + a[1] * dt]
        speed = math.hypot(*v_new)
        if speed > v_max:
            v_new = [x * v_max / speed for x in v_new]
        # Trapezoidal: exact for a constant acceleration (no integration error above a t^2 / 2).
        p = [p[0] + 0.5 * (v[0] + v_new[0]) * dt, p[1] + 0.5 * (v[1] + v_new[1]) * dt, p[2]]  # altitude held
        v = v_new
    return out


@pytest.mark.parametrize("seed", range(6))
def test_event_bound_holds_for_a_random_flight_and_latency(seed):
    """(S4e) on true quantities: a sender flies a random trajectory within its class's bounds and
    broadcasts event-triggered; each state reaches the receiver after a random latency (0-200 ms, as the
    generated missions' delay and jitter). At every frame the receiver's prediction of the sender is off
    by no more than the filter's rho_e: the tolerance is 1e-9 m (rounding). Then the same flight with
    every state of a 3 s burst lost: the bound grows once a state is overdue, and stays within S4."""
    rng = random.Random(seed)
    cls = rng.choice(("asv", "quad"))
    prof = vehicle_profile(cls)
    flight = _flight(rng, prof.max_accel_mps2, prof.max_speed_mps, 60.0)
    delay = rng.uniform(0.0, 0.15)
    for burst in (None, (20.0, 23.0)):
        trig = EventTrigger(0.05, 1.0, 1.0, position_m=0.1, velocity_mps=0.1)
        f = SafetyFilter("me", {"me": "asv", "nb": cls}, event_max_silence_s=1.0, dt_s=0.1)
        in_flight: list[tuple[float, CoordState]] = []
        latest: CoordState | None = None
        growth_seen = False
        for k in range(600):
            t = 0.1 * k
            p, v = flight[10 * k]
            if trig.due(t, t, p, v):
                trig.sent(t, t, 1.0, p, v)
                state = CoordState(
                    "nb", 0, 0.0, 0.0, t, k, north_m=p[0], east_m=p[1], vn_mps=v[0], ve_mps=v[1], down_m=p[2]
                )
                if burst is None or not burst[0] <= t < burst[1]:
                    in_flight.append((t + delay + rng.uniform(0.0, 0.05), state))
            for due_t, st in [x for x in in_flight if x[0] <= t + 1e-9]:
                in_flight.remove((due_t, st))
                if latest is None or st.sim_time_s > latest.sim_time_s:
                    latest = st
            if latest is None:
                continue
            (nb,) = f.neighbours([latest], t)
            age = nb.age_s
            err = math.sqrt(
                (p[0] - nb.north_m - nb.vn_mps * age) ** 2
                + (p[1] - nb.east_m - nb.ve_mps * age) ** 2
                + (p[2] - nb.down_m) ** 2
            )
            s4 = uncertainty_m(age, prof.max_accel_mps2, prof.max_speed_mps, math.hypot(nb.vn_mps, nb.ve_mps))
            assert nb.rho_m <= s4 + 1e-12  # never more cautious than the age alone makes it (S4)
            if burst is None:
                assert err <= nb.rho_m + 1e-9, (cls, t, age, err, nb.rho_m)
                assert nb.rho_m <= 0.1 + 0.1 * 0.35 + 0.5 * prof.max_accel_mps2 * 0.35**2 + 1e-9
            else:
                growth_seen |= nb.rho_m > 0.3
        if burst is not None:
            assert growth_seen  # an overdue state: the margin grows (cautious, never blind)


def test_event_margin_is_the_senders_bound_until_a_state_is_overdue():
    g = EventGuarantee(1.0, 0.1, 0.1)
    on_time = [event_uncertainty_m(a, g, 0.3, 1.5, 3.0, 1.0) for a in (0.2, 0.6, 0.9, 1.3)]
    # While states can still be on time: the sender's 0.1 m plus the growth over the latency (0.3 s).
    assert on_time[1:] == pytest.approx([0.1 + 0.1 * 0.3 + 0.75 * 0.09] * 3)
    assert on_time[0] == pytest.approx(uncertainty_m(0.2, 1.5, 3.0, 1.0))  # S4 is smaller yet
    # Overdue by 1 s: growth over that second.
    assert event_uncertainty_m(2.0, g, 0.3, 1.5, 3.0, 1.0) == pytest.approx(0.1 + 0.1 + 0.75)
    # The periodic margin (S4) at the same ages: what an event-triggered silence used to cost.
    assert uncertainty_m(0.9, 1.5, 3.0, 1.0) > 3 * on_time[2]


def test_near_a_partner_the_age_counts_again_and_the_sender_says_so():
    """(S4n): within the pair's minimum + event_near_m (here 5 m) a receiver counts the age (S4, valid
    whatever the sender did) and the sender's filter reports ``near`` (it then sends every period);
    farther, the sender's bound (S4e); out of every horizon, ``in_range`` False (no position trigger)."""
    f = SafetyFilter(
        "a1", {"a1": "asv", "a2": "asv"}, SafetySettings(event_near_m=5.0), event_max_silence_s=1.0
    )
    minimum = pair_rule("asv", "asv").min_separation_m
    for gap, near, in_range in ((3.0, True, True), (8.0, False, True), (40.0, False, False)):
        st = CoordState(
            "a2", 0, 0.5, 0.0, 9.2, 92, north_m=minimum + gap, east_m=0.0, vn_mps=0.0, ve_mps=0.0, down_m=0.0
        )
        (nb,) = f.neighbours([st], 10.0, (0.0, 0.0, 0.0))
        assert (nb.rho_m is None) == near, (gap, nb)
        f.filter((0.0, 0.0, 0.0), (0.3, 0.0), 0.0, (0.3, 0.0), 0.0, [nb])
        assert (f.near, f.in_range) == (near, in_range), gap


def test_filter_reads_neighbours_from_bus_states_only_with_positions():
    f = SafetyFilter("a1", {"a1": "asv", "a2": "asv", "q1": "quad"})
    full = CoordState("a2", 0, 0.5, 0.0, 9.5, 95, north_m=1.0, east_m=2.0, vn_mps=0.1, ve_mps=0.0, down_m=0.0)
    bare = CoordState("q1", 0, 0.5, 0.0, 10.0, 100)  # no position: cannot be used
    nbs = f.neighbours([full, bare], 10.0)
    assert [n.vehicle_id for n in nbs] == ["a2"] and nbs[0].age_s == pytest.approx(0.5)


def test_wire_carries_down():
    s = CoordState("q1", 0, 0.5, 0.0, 1.0, 1, north_m=1.0, east_m=2.0, vn_mps=0.1, ve_mps=0.2, down_m=-7.5)
    back = decode(encode(s))
    assert back == s and back.down_m == -7.5
    assert len(encode(s)) == 61 + 2 + 16 + 16 + 8


# ---------------------------------------------------------------------------------------------- table
BASE = conflict("crossing", "asv", 1)


def _err(safety) -> str:
    data = copy.deepcopy(BASE)
    data["safety"] = safety
    with pytest.raises(MissionError) as info:
        parse_mission(data, source="m.toml")
    return str(info.value)


def test_safety_is_on_by_default_with_profile_minimums():
    m = parse_mission(copy.deepcopy(BASE), source="m.toml")
    assert m.safety.enabled and m.safety.min_separation_m == {}
    data = copy.deepcopy(BASE)
    data["safety"] = {"enabled": False, "alpha_1ps": 1.0, "min_separation_m": {"asv-asv": 3.0}}
    m = parse_mission(data, source="m.toml")
    assert (
        not m.safety.enabled and m.safety.alpha_1ps == 1.0 and m.safety.min_separation_m == {"asv-asv": 3.0}
    )
    data["safety"] = {"event_position_m": 0.3, "event_velocity_mps": 0.2}
    m = parse_mission(data, source="m.toml")
    assert (m.safety.event_position_m, m.safety.event_velocity_mps) == (0.3, 0.2)


@pytest.mark.parametrize(
    ("safety", "needles"),
    [
        ({"enabled": "yes"}, ["m.toml", "safety.enabled", "'yes'", "true or false"]),
        ({"alpha_1ps": 0.0}, ["safety.alpha_1ps", "must be > 0"]),
        ({"share": 1.5}, ["safety.share", "1.5", "<= 1"]),
        ({"event_position_m": 0.0}, ["safety.event_position_m", "must be > 0"]),
        ({"event_velocity_mps": -1.0}, ["safety.event_velocity_mps", "-1", "must be > 0"]),
        ({"event_near_m": -1.0}, ["safety.event_near_m", "-1", ">= 0"]),
        (
            {"min_separation_m": {"asv-asv": 0.5}},
            ["safety.min_separation_m.asv-asv", "0.5 m", "collision distance 1.15 m", "at least 1.15"],
        ),
        ({"min_separation_m": {"boat-asv": 2.0}}, ["boat-asv", "not a class pair", '"asv-quad"']),
        ({"min_separation_m": {"asv-quad": 2.0, "quad-asv": 2.0}}, ["quad-asv", "already given"]),
        ({"min_separation_m": {"asv-asv": "2"}}, ["asv-asv", "expected a number", "string"]),
        ({"enable": False}, ["safety.enable", "unknown key", "did you mean 'enabled'"]),
    ],
)
def test_bad_safety_keys_name_file_field_value_and_fix(safety, needles):
    text = _err(safety)
    for needle in needles:
        assert needle in text, (needle, text)


def test_generator_makes_every_kind_for_both_classes():
    for kind in KINDS:
        for vclass in ("asv", "quad"):
            m = parse_mission(conflict(kind, vclass, 3), source=kind)
            assert len(m.vehicles) == 2 and {v.vehicle_class for v in m.vehicles} == {vclass}
