"""Coordination laws: eq. 73-75, the ISR tanh law with prediction, the same-segment rule, whole-path
gamma, topologies, and closed-loop behaviour on concentric arcs (the report's Fig. 24 set-up)."""

from __future__ import annotations

import math

import pytest

from groundstation.coordination import (
    COORDINATION_LAWS,
    CoordinationError,
    CoordinationSettings,
    Coordinator,
    NeighbourState,
    coordination_error,
    make_coordination_law,
    make_topology,
    v_corr_cole2018,
    v_corr_tanh,
    validate_no_reverse,
)
from groundstation.mission.path import Arc, Path

SEG = CoordinationSettings(progress="segment")  # the report's per-segment gamma (eq. 71-74)


def test_eq73_mean_over_neighbours():
    assert coordination_error(0.5, [0.4, 0.3]) == pytest.approx(0.15)
    assert coordination_error(0.5, []) == 0.0


def test_eq74_value_clip_and_code_variant():
    v = v_corr_cole2018(0.05, 0.5, k_sync_mps=0.25, k_s=0.1)
    assert v == pytest.approx(-0.25 * math.asin(0.05 / 0.6) * 2 / math.pi)
    # At start-up gamma ~ 0: the report's argument eps / k_s = 5 is out of asin's domain; clipped to 1.
    assert v_corr_cole2018(0.5, 0.0, 0.25, 0.1) == pytest.approx(-0.25)
    assert v_corr_cole2018(-0.5, 0.0, 0.25, 0.1) == pytest.approx(0.25)
    # The code's |eps| + k_s: argument 0.5 / 0.6, inside the domain without clipping.
    assert v_corr_cole2018(0.5, 0.0, 0.25, 0.1, "eps") == pytest.approx(
        -0.25 * math.asin(0.5 / 0.6) * 2 / math.pi
    )
    assert v_corr_tanh(0.3, 1.0) == pytest.approx(-math.tanh(0.3))


def _ns(vid, gamma, segment=0, rate=0.0, t=0.0):
    return NeighbourState(vid, segment, gamma, rate, t)


def _law(name="cole2018", **gains):
    return make_coordination_law(name, gains)


def _gains(name="cole2018", **gains):
    return COORDINATION_LAWS[name][0](**gains)


def test_coordinator_laws_and_no_reverse_clamp():
    c = Coordinator("a", _law("cole2018", k_sync_mps=0.25, k_s=0.1), 0.25, settings=SEG)
    v = c.update(0, 0.5, 10.0, [_ns("b", 0.45), _ns("c", 0.35)], 0.1)
    assert c.eps == pytest.approx(0.1)
    assert v == pytest.approx(-0.25 * math.asin(0.1 / 0.6) * 2 / math.pi)
    # eq. 75 with a huge K_I still cannot reverse the vehicle: v_corr >= -U_nominal.
    law = _law("cole2018_modified", k_sync_mps=0.25, k_d=0.0, k_i=100.0, integral_limit_mps=10.0)
    c = Coordinator("a", law, 0.25, settings=SEG)
    for k in range(200):
        v = c.update(0, 0.9, k * 0.1, [_ns("b", 0.1, t=k * 0.1)], 0.1)
        assert v >= -0.25 - 1e-12
    assert v == pytest.approx(-0.25)
    with pytest.raises(
        CoordinationError,
        match=r"k_sync_mps = 0.5 m/s exceeds the nominal speed of vehicle 'a'.*set k_sync_mps <= 0.25",
    ):
        Coordinator("a", _law(k_sync_mps=0.5), 0.25, settings=SEG)
    validate_no_reverse(_gains(k_sync_mps=0.25), {"a": 0.25})  # the report's k_sync = U is allowed
    with pytest.raises(CoordinationError, match="k_eps_mps"):
        validate_no_reverse(_gains("tanh", k_eps_mps=1.0), {"a": 0.5})


def test_eq75_filtered_derivative_and_integral_clamp():
    base = dict(k_sync_mps=0.0, k_i=0.0, k_d=1.0)
    raw = Coordinator("a", _law("cole2018_modified", **base, derivative_filter_s=0.0), 0.5, settings=SEG)
    filt = Coordinator("a", _law("cole2018_modified", **base, derivative_filter_s=0.9), 0.5, settings=SEG)
    for c in (raw, filt):
        c.update(0, 0.50, 0.0, [_ns("b", 0.50)], 0.1)  # primes the filter: no spike on the first sample
        assert c.v_corr_mps == 0.0
    # eps steps by 0.01 in one 0.1 s period: d(eps)/dt = 0.1 /s.
    assert raw.update(0, 0.51, 0.1, [_ns("b", 0.50)], 0.1) == pytest.approx(-0.1)
    assert filt.update(0, 0.51, 0.1, [_ns("b", 0.50)], 0.1) == pytest.approx(-0.1 * 0.1 / (0.9 + 0.1))
    # Integral: K_I |int eps| is held at integral_limit_mps.
    law = _law("cole2018_modified", k_sync_mps=0.0, k_d=0.0, k_i=1.0, integral_limit_mps=0.05)
    c = Coordinator("a", law, 0.5, settings=SEG)
    for k in range(1000):
        v = c.update(0, 0.6, k * 0.1, [_ns("b", 0.5)], 0.1)
    assert v == pytest.approx(-0.05)


def test_tanh_with_neighbour_prediction_and_timeout():
    c = Coordinator(
        "a",
        _law("tanh", k_eps_mps=0.5),
        0.5,
        settings=CoordinationSettings(neighbour_timeout_s=5.0, progress="segment"),
    )
    # Neighbour at gamma 0.40 two seconds ago moving at 0.01 /s: predicted 0.42.
    v = c.update(0, 0.50, 12.0, [_ns("b", 0.40, rate=0.01, t=10.0)], 0.1)
    assert c.eps == pytest.approx(0.08)
    assert v == pytest.approx(-0.5 * math.tanh(0.08))
    # Older than the timeout: ignored, no correction.
    assert c.update(0, 0.50, 20.0, [_ns("b", 0.40, rate=0.01, t=10.0)], 0.1) == 0.0
    # Prediction is off by default for the asin laws.
    c2 = Coordinator("a", _law(k_sync_mps=0.5), 0.5, settings=SEG)
    c2.update(0, 0.50, 12.0, [_ns("b", 0.40, rate=0.01, t=10.0)], 0.1)
    assert c2.eps == pytest.approx(0.10)


def test_same_segment_rule_and_whole_path():
    c = Coordinator("a", _law(k_sync_mps=0.25), 0.25, settings=SEG)
    # b has moved on to segment 1 (gamma 0.02): excluded, c on our segment counts.
    c.update(0, 0.97, 0.0, [_ns("b", 0.02, segment=1), _ns("c", 0.95)], 0.1)
    assert c.eps == pytest.approx(0.02)
    # Nobody on our segment: no correction (a trailing vehicle is not told to slow down by 0.97 - 0.02).
    assert c.update(0, 0.97, 0.0, [_ns("b", 0.02, segment=1)], 0.1) == 0.0 and not c.active
    # Without the rule, the wrong comparison the report describes happens.
    loose = Coordinator(
        "a",
        _law(k_sync_mps=0.25),
        0.25,
        settings=CoordinationSettings(same_segment=False, progress="segment"),
    )
    loose.update(0, 0.97, 0.0, [_ns("b", 0.02, segment=1)], 0.1)
    assert loose.eps == pytest.approx(0.95)
    # One gamma over the whole path (by count): a at 0.97 of segment 0 is just behind b at 0.02 of segment 1.
    tables = {v: (0.0, 0.5, 1.0) for v in ("a", "b")}
    whole = Coordinator(
        "a",
        _law(k_sync_mps=0.25),
        0.25,
        progress_tables=tables,
        settings=CoordinationSettings(whole_path="count", progress="segment"),
    )
    whole.update(0, 0.97, 0.0, [_ns("b", 0.02, segment=1)], 0.1)
    assert whole.eps == pytest.approx(0.485 - 0.51)
    assert whole.v_corr_mps > 0.0  # behind: speed up
    with pytest.raises(CoordinationError, match="progress_tables"):
        Coordinator("a", _law(), 0.25, settings=CoordinationSettings(whole_path="length", progress="segment"))


def test_neighbour_set_and_include_self():
    c = Coordinator("a", _law(k_sync_mps=0.25), 0.25, neighbours=["b"], settings=SEG)
    c.update(0, 0.5, 0.0, [_ns("a", 0.0), _ns("b", 0.4), _ns("c", 0.0)], 0.1)  # self and c are ignored
    assert c.eps == pytest.approx(0.1)
    c_self = Coordinator(
        "a", _law(k_sync_mps=0.25), 0.25, settings=CoordinationSettings(include_self=True, progress="segment")
    )
    c_self.update(0, 0.5, 0.0, [_ns("b", 0.4)], 0.1)  # the report's code: mean over all, self included
    assert c_self.eps == pytest.approx(0.05)


def test_topologies():
    ids = ["v1", "v2", "v3", "v4"]
    all_ = make_topology("all", ids)
    assert all_("v2") == ("v1", "v3", "v4")
    ring = make_topology("ring", ids)
    assert ring("v1") == ("v4", "v2") and ring("v4") == ("v3", "v1")
    line = make_topology("line", ids)
    assert line("v1") == ("v2",) and line("v3") == ("v2", "v4")
    assert make_topology("ring", ["a", "b"])("a") == ("b",)
    explicit = make_topology("explicit", ids, {"v1": ["v2"], "v2": ["v1"], "v3": [], "v4": ["v1", "v2"]})
    assert explicit("v4") == ("v1", "v2") and explicit("v3") == ()
    with pytest.raises(CoordinationError, match="neighbour 'v9' is not a vehicle id"):
        make_topology("explicit", ids, {"v1": ["v9"], "v2": [], "v3": [], "v4": []})
    with pytest.raises(CoordinationError, match="vehicle 'v4' is missing"):
        make_topology("explicit", ids, {"v1": [], "v2": [], "v3": []})
    with pytest.raises(CoordinationError, match="lists itself"):
        make_topology("explicit", ids, {"v1": ["v1"], "v2": [], "v3": [], "v4": []})
    with pytest.raises(CoordinationError, match="unknown; use one of all, ring, line, explicit"):
        make_topology("star", ids)


def _run_concentric(law: tuple[str, dict] | None, t_end_s: float = 60.0):
    """Fig. 24 kinematics: two vehicles on half circles of 20 and 16 m at U = 0.5 m/s; gamma' = (U + v)/L."""
    lengths = [Path([Arc.from_endpoints((0.0, 0.0), (d, 0.0), -1)]).length_m for d in (20.0, 16.0)]
    ids = ["q1", "q2"]
    gamma = [0.0, 0.0]
    coords = [Coordinator(v, _law(law[0], **law[1]), 0.5, settings=SEG) for v in ids] if law else None
    dt = 0.1
    worst_speed = math.inf
    eps_log = []
    for k in range(round(t_end_s / dt)):
        t = k * dt
        states = [NeighbourState(ids[i], 0, gamma[i], 0.5 / lengths[i], t) for i in range(2)]
        v = [c.update(0, gamma[i], t, states, dt) for i, c in enumerate(coords)] if coords else [0.0, 0.0]
        for i in range(2):
            speed = 0.5 + v[i]
            worst_speed = min(worst_speed, speed)
            gamma[i] = min(1.0, gamma[i] + speed / lengths[i] * dt)
        eps_log.append(gamma[0] - gamma[1])
    return eps_log, worst_speed


def test_closed_loop_concentric_arcs():
    free, _ = _run_concentric(None)
    eq74, slowest74 = _run_concentric(("cole2018", dict(k_sync_mps=0.5, k_s=0.1)))
    eq75, slowest75 = _run_concentric(
        ("cole2018_modified", dict(k_sync_mps=0.5, k_s=0.1, k_d=5.0, k_i=1.0, integral_limit_mps=0.2))
    )
    t40 = 400  # index of t = 40 s
    # Uncoordinated, the vehicle on the shorter arc runs ahead: 40 s x 0.5 x (1/25.1 - 1/31.4) = 0.16.
    assert free[t40] == pytest.approx(-0.16, abs=0.01)
    # eq. 74 is proportional with a gain k_sync 2/pi / (|gamma| + k_s) that falls as gamma grows (a ~35 s
    # time constant here), so an error remains (the report: it "remains high throughout"). Measured: 0.079.
    assert 0.02 < abs(eq74[t40]) < 0.6 * abs(free[t40])
    # eq. 75's integral removes most of it (the report: steady-state error "all but vanished"). Measured:
    # 0.0017 at 40 s, within 0.01 from 10 s on.
    assert abs(eq75[t40]) < abs(eq74[t40]) / 5
    assert max(abs(e) for e in eq75[100:]) < 0.01
    assert slowest74 >= 0.0 and slowest75 >= 0.0  # nobody reverses


def test_tanh_eps_scale_puts_per_segment_errors_in_the_knee():
    # ISR form: eps = 0.005 of a segment asks for almost nothing
    assert v_corr_tanh(0.005, 0.25) == pytest.approx(-0.25 * math.tanh(0.005))
    assert v_corr_tanh(0.005, 0.25, 0.01) == pytest.approx(-0.25 * math.tanh(0.5))
    with pytest.raises(CoordinationError, match="tanh_eps_scale"):
        _gains("tanh", tanh_eps_scale=0.0)


def test_law_registry_and_checks():
    """One gains dataclass per law, checked once when it is built; the shared settings apart."""
    assert list(COORDINATION_LAWS) == ["none", "cole2018", "cole2018_modified", "tanh", "pi_consensus"]
    derived = {"pi_consensus": {"k_eps_mps": 0.1, "eps_scale_s": 5.0, "k_i": 1e-3}}
    for name, (gains_cls, law_cls) in COORDINATION_LAWS.items():
        law = make_coordination_law(name, derived.get(name))
        assert type(law) is law_cls and law.name == name and type(law.gains) is gains_cls
    # pi_consensus gains left to the mission cannot fly before they are derived.
    with pytest.raises(CoordinationError, match="needs k_eps_mps, eps_scale_s, k_i"):
        make_coordination_law("pi_consensus")
    with pytest.raises(
        CoordinationError, match="unknown; use one of none, cole2018, cole2018_modified, tanh, pi_consensus"
    ):
        make_coordination_law("asin")
    with pytest.raises(CoordinationError, match="k_d: not a gain of law 'cole2018'"):
        make_coordination_law("cole2018", {"k_d": 1.0})
    with pytest.raises(CoordinationError, match="takes Cole2018CoordGains"):
        make_coordination_law("cole2018", _gains("cole2018_modified"))
    with pytest.raises(CoordinationError, match=r"coordination.k_i = -1.0: must be a finite number >= 0"):
        _gains("cole2018_modified", k_i=-1.0)
    with pytest.raises(CoordinationError, match="divides 0 by 0"):
        _gains("cole2018_modified", k_s=0.0, denominator="eps")
    with pytest.raises(CoordinationError, match="use 'gamma' \\(eq. 74\\) or 'eps'"):
        _gains("cole2018", denominator="abs")
    with pytest.raises(CoordinationError, match=r"neighbour_timeout_s = 0.0: must be > 0 \(inf = never\)"):
        CoordinationSettings(neighbour_timeout_s=0.0)
    with pytest.raises(CoordinationError, match="use 'off', 'count' or 'length'"):
        CoordinationSettings(whole_path="all")
    # Prediction: the law's default unless the settings say.
    assert CoordinationSettings().predicts(make_coordination_law("tanh"))
    assert not SEG.predicts(make_coordination_law("cole2018"))
    assert CoordinationSettings().predicts(make_coordination_law("cole2018"))  # schedule progress: always
    assert CoordinationSettings(predict_neighbours=True).predicts(make_coordination_law("cole2018"))


def test_no_coordination_leaves_eps_alone():
    c = Coordinator("a", make_coordination_law("none"), 0.5, settings=SEG)
    assert c.update(0, 0.9, 1.0, [_ns("b", 0.1)], 0.1) == 0.0
    assert c.eps == 0.0 and not c.active
