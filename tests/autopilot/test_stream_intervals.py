"""SET_MESSAGE_INTERVAL's range (autopilot/mavlink/streams.py): what GET_MESSAGE_INTERVAL's int32
field could not report back, and rates above 1 kHz, are refused with nothing changed."""

from __future__ import annotations

import math

import pytest

from autopilot.mavlink.streams import MAX_INTERVAL_US, MIN_INTERVAL_US, LinkStreams


@pytest.mark.parametrize(
    "interval_us",
    [math.nan, math.inf, -math.inf, 1e30, MAX_INTERVAL_US + 1, 2.0**32, -2, -1e9, 1, MIN_INTERVAL_US - 1],
)
def test_refused_intervals_change_nothing(interval_us):
    s = LinkStreams()
    s.group_hz["EXTRA1"] = 10
    s.reschedule(0.0)
    before = dict(s.schedule)
    assert not s.set_interval("ATTITUDE", interval_us, 0.0)
    assert s.overrides == {} and s.schedule == before and s.interval_s("ATTITUDE") == 0.1


def test_accepted_intervals_fit_an_int32_report():
    s = LinkStreams()
    assert s.set_interval("ATTITUDE", MAX_INTERVAL_US, 0.0)
    assert round(s.interval_s("ATTITUDE") * 1e6) == MAX_INTERVAL_US <= 2**31 - 1
    assert s.set_interval("ATTITUDE", MIN_INTERVAL_US, 0.0)
    assert s.interval_s("ATTITUDE") == pytest.approx(1e-3)
    assert s.set_interval("ATTITUDE", -1, 0.0) and s.interval_s("ATTITUDE") < 0  # stop
    assert s.set_interval("ATTITUDE", 0, 0.0) and "ATTITUDE" not in s.overrides  # default again
