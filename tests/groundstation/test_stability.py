"""Stability limits of the coordination loop (groundstation.coordination.stability): Laplacian modes, the
gain margin against the analytic one, the linear loop simulated at and beyond the bound (decay versus a
limit cycle), derived gains, and the load-time check naming the bound."""

from __future__ import annotations

import copy
import math
import tomllib

import pytest

from groundstation.coordination.laws import Linearisation, PiConsensusCoordGains
from groundstation.coordination.stability import (
    DEFAULT_GAIN_MARGIN,
    DEFAULT_K_I,
    MIN_GAIN_MARGIN,
    LoopModel,
    gain_margin,
    laplacian_eigenvalues,
    phase_margin_deg,
    popov_margin,
    resolve_gains,
)
from groundstation.mission import MissionError, parse_mission
from tests.support import REPO


def _all(n):
    ids = [f"v{i}" for i in range(n)]
    return {v: tuple(w for w in ids if w != v) for v in ids}


def _ring(n):
    ids = [f"v{i}" for i in range(n)]
    return {v: (ids[(k - 1) % n], ids[(k + 1) % n]) for k, v in enumerate(ids)}


def _line(n):
    ids = [f"v{i}" for i in range(n)]
    return {v: tuple(ids[j] for j in (k - 1, k + 1) if 0 <= j < n) for k, v in enumerate(ids)}


def test_laplacian_modes_of_the_topologies():
    # Row-normalised Laplacian I - D^-1 A: all-to-all n / (n - 1); a ring 1 - cos(2 pi k / n); a line of
    # three 1 and 2 (exact values, to rounding).
    assert laplacian_eigenvalues([_all(4)]) == (pytest.approx(4 / 3),)
    assert [x.real for x in laplacian_eigenvalues([_ring(6)])] == pytest.approx([2.0, 1.5, 0.5])
    assert [x.real for x in laplacian_eigenvalues([_line(3)])] == pytest.approx([2.0, 1.0])
    # Several topologies (a topology change): the modes of all of them.
    assert {round(x.real, 6) for x in laplacian_eigenvalues([_all(3), _line(3)])} == {1.5, 2.0, 1.0}


def test_gain_margin_matches_the_integrator_plus_delay_formula():
    # L = K e^{-s tau} / s crosses -180 deg at w = pi / (2 tau), where |L| = K / w: GM = pi / (2 tau K).
    tau, k = 0.35, 0.8
    model = LoopModel(0.0, tau, 0.0, 0.0, 1.0, (1.0,))
    assert gain_margin(Linearisation(k), model) == pytest.approx(math.pi / (2 * tau * k), rel=5e-3)
    # The largest mode sets the margin; a proportional law's margin scales as 1 / gain.
    two = LoopModel(0.0, tau, 0.0, 0.0, 1.0, (2.0, 0.5))
    assert gain_margin(Linearisation(k), two) == pytest.approx(math.pi / (2 * tau * 2 * k), rel=5e-3)
    assert gain_margin(Linearisation(2 * k), model) == pytest.approx(gain_margin(Linearisation(k), model) / 2)
    assert phase_margin_deg(Linearisation(k), model) == pytest.approx(90.0 - math.degrees(k * tau), abs=0.5)


def _simulate(slope: float, model: LoopModel, t_end_s: float = 240.0, dt: float = 0.01) -> list[float]:
    """Two vehicles, theta_i' = v_i / U, v_i = U + the FOPDT speed loop's response to U - slope_sat tanh(..)
    with the loop's delay on the neighbour's and own progress: the linearised model's nonlinear law."""
    u = 1.0 / model.progress_gain
    k_eps = 0.5 * u
    scale = k_eps / slope
    n_delay = int(round(model.delay_s / dt))
    theta = [5.0, 0.0]  # 5 s apart at the start
    speed = [u, u]
    hist = [list(theta) for _ in range(n_delay + 1)]
    diff = []
    for _ in range(int(t_end_s / dt)):
        seen = hist[0]
        for i in range(2):
            eps = seen[i] - seen[1 - i]
            ref = u - k_eps * math.tanh(eps / scale)
            speed[i] += dt / model.speed_time_constant_s * (ref - speed[i])
            theta[i] += speed[i] / u * dt
        hist.append(list(theta))
        hist.pop(0)
        diff.append(theta[0] - theta[1])
    return diff


def test_below_the_bound_the_loop_settles_and_beyond_it_it_cycles():
    """The bound is real and conservative: at the smallest accepted margin (2) the tanh law's loop decays to
    nothing (no limit cycle), at a margin of 0.8 (the linear loop unstable) it cycles at the saturation."""
    model = LoopModel(0.1, 0.2, 0.95, 0.6, 1.0 / 0.25, (2.0,))
    per_unit = gain_margin(Linearisation(1.0), model)
    accepted = _simulate(per_unit / MIN_GAIN_MARGIN, model)
    last = accepted[-6000:]  # the last 60 s
    assert max(abs(x) for x in last) < 1e-3 * 5.0
    rejected = _simulate(per_unit / 0.8, model)
    tail = rejected[-6000:]
    assert max(tail) - min(tail) > 0.2  # a sustained oscillation (measured ~1.5 s peak to peak)
    # The Popov criterion of the proportional sector [0, k_p] holds at the accepted gain: absolute
    # stability, hence no limit cycle, for any law in that sector (-1 / GM = -0.5 here, to 1 %).
    assert popov_margin(Linearisation(per_unit / MIN_GAIN_MARGIN), model) == pytest.approx(-0.5, rel=0.01)
    assert popov_margin(Linearisation(per_unit / 0.8), model) < -1.0


def test_derived_gains_sit_inside_the_bound():
    model = LoopModel(0.1, 0.2, 0.95, 0.6, 1.0 / 0.25, laplacian_eigenvalues([_ring(6)]))
    g = resolve_gains(PiConsensusCoordGains(), model, [0.25, 0.4])
    # k_eps half the smallest nominal speed; slope 0.1 U_min (a 0.5 s error asks for 5 % of U) unless the
    # bound is nearer; no integral (DEFAULT_K_I); a margin of at least DEFAULT_GAIN_MARGIN.
    assert g.k_eps_mps == pytest.approx(0.125)
    assert g.k_eps_mps / g.eps_scale_s == pytest.approx(0.1 * 0.25)
    assert g.k_i == DEFAULT_K_I == 0.0 and gain_margin(g.linearisation(), model) >= DEFAULT_GAIN_MARGIN
    # A mission's own integral counts in the margin: PI consensus with K_I at the slope's bandwidth / 10.
    with_i = resolve_gains(PiConsensusCoordGains(k_i=0.1 * 0.025**2 * 4.0), model, [0.25, 0.4])
    assert 0.0 < gain_margin(with_i.linearisation(), model) < gain_margin(g.linearisation(), model)
    # A mission's own value is kept.
    assert resolve_gains(PiConsensusCoordGains(eps_scale_s=9.0), model, [0.25]).eps_scale_s == 9.0
    # Long delays make the bound the limit: the margin is then exactly the default.
    slow = LoopModel(0.1, 3.0, 0.95, 0.6, 1.0 / 0.25, (2.0,))
    g = resolve_gains(PiConsensusCoordGains(), slow, [0.25])
    assert gain_margin(g.linearisation(), slow) == pytest.approx(DEFAULT_GAIN_MARGIN, rel=1e-3)


def test_a_mission_above_the_bound_is_rejected_naming_the_bound_and_the_fix():
    data = tomllib.loads((REPO / "missions" / "asv2_quad2_lawnmower_modified.toml").read_text())
    # The "documented maximum gain": tanh with k_eps = U and a knee of 0.01 (per-segment gamma).
    data["coordination"] = {"law": "tanh", "k_eps_mps": 0.25, "tanh_eps_scale": 0.01, "topology": "ring"}
    with pytest.raises(MissionError) as info:
        parse_mission(copy.deepcopy(data), source="m.toml")
    text = str(info.value)
    assert text.startswith("m.toml: coordination: law 'tanh' gives the coordination loop a gain margin of")
    assert "below the stability bound 2" in text and "the largest safe gains are" in text
    assert "lower k_eps_mps to <= " in text and "raise tanh_eps_scale to >= " in text
    assert "check_stability = false" in text
    # Within the bound it loads, and the margin is kept on the mission.
    data["coordination"]["tanh_eps_scale"] = 3.0
    assert parse_mission(copy.deepcopy(data), source="m.toml").coordination.gain_margin >= MIN_GAIN_MARGIN
    # The report's scenario that sits at the bound runs only with the check off (as the report ran it).
    data["coordination"] = {
        "law": "tanh",
        "k_eps_mps": 0.25,
        "tanh_eps_scale": 0.01,
        "check_stability": False,
    }
    assert parse_mission(copy.deepcopy(data), source="m.toml").coordination.gain_margin < 1.0
