"""CoordState's quick check (``_plainly_valid``) against its full validation: on generated states of every
kind of field value, good and bad, building a state accepts and refuses exactly what the full check alone
does, with the same message (the quick check only spares the full one for plainly good states)."""

from __future__ import annotations

import math
import random

import pytest

from groundstation.coordination import state as cs

GOOD_FLOATS = (0.0, -0.0, 1.5, -3.25e3, 1e308, -1e308, 5e-324)
BAD_NUMBERS = (math.nan, math.inf, -math.inf, True, "1.0", None, 2**70)


def _good(rng: random.Random) -> dict[str, object]:
    kw: dict[str, object] = {
        "vehicle_id": rng.choice(("asv1", "quad2", "q-3_x")),
        "segment": rng.choice((0, 3, 2**32 - 1)),
        "seq": rng.choice((0, 12, 2**32 - 1)),
        "schema": rng.choice((cs.SCHEMA, float(cs.SCHEMA))),
    }
    for name in ("gamma", "gamma_rate", "sim_time_s", "theta_s", "theta_rate", "z"):
        kw[name] = rng.choice(GOOD_FLOATS + (rng.uniform(-1e3, 1e3), 7, -2))  # ints are numbers too
    if rng.random() < 0.8:
        kw["north_m"], kw["east_m"] = rng.uniform(-1e3, 1e3), rng.choice(GOOD_FLOATS)
    if rng.random() < 0.8:
        kw["vn_mps"], kw["ve_mps"] = rng.uniform(-5, 5), rng.choice(GOOD_FLOATS)
    for name in ("speed_mps", "down_m"):
        if rng.random() < 0.8:
            kw[name] = rng.choice(GOOD_FLOATS + (rng.uniform(-10, 10),))
    if rng.random() < 0.5:
        kw["nav_std_m"] = rng.choice((0.0, 2.5, rng.uniform(0.0, 5.0)))
    return kw


def _kwargs(rng: random.Random) -> dict[str, object]:
    """A good state, half the time with one or two fields spoilt (a bad number, a bad count or id, a
    lone half of a pair, another schema)."""
    kw = _good(rng)
    if rng.random() < 0.5:
        for _ in range(rng.choice((1, 2))):
            name = rng.choice(list(kw) + list(cs._OPTIONAL))
            if name == "vehicle_id":
                kw[name] = rng.choice(("bad/id", "", 3, "sp ace", "x" * 300))
            elif name in ("segment", "seq"):
                kw[name] = rng.choice((2**32, -1, 1.0, True, None))
            elif name == "schema":
                kw[name] = rng.choice((1, 3, "2"))
            elif name == "nav_std_m":
                kw[name] = rng.choice(BAD_NUMBERS + (-1.0, -1e-9))
            else:
                kw[name] = rng.choice(BAD_NUMBERS + (1.0,))
    return kw


def _outcome(kw: dict[str, object]) -> str:
    try:
        cs.CoordState(**kw)
    except cs.CoordStateError as exc:
        return f"refused: {exc}"
    return "accepted"


def test_the_quick_check_changes_nothing_but_the_time(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = random.Random(12)
    cases = [_kwargs(rng) for _ in range(4000)]
    quick = [_outcome(kw) for kw in cases]
    monkeypatch.setattr(cs, "_plainly_valid", lambda _s: False)  # the full validation alone
    full = [_outcome(kw) for kw in cases]
    assert quick == full
    # The generator is not trivial: both outcomes occur often, and good states take the quick path.
    assert 0.1 < quick.count("accepted") / len(quick) < 0.9
    monkeypatch.undo()
    good = cs.CoordState("asv1", 1, 0.5, 0.01, 3.0, 30, north_m=1.0, east_m=2.0, speed_mps=0.3, vn_mps=0.1,
                         ve_mps=0.2, down_m=-5.0)
    assert cs._plainly_valid(good)
