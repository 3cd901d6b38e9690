"""A lateral offset of the path (docs/safety.md, S9): guidance follows a lane parallel to the vehicle's
path, ``offset_m`` to starboard (> 0) or port (< 0), while the safety layer asks for it to pass a
vehicle ahead on the same lane; the offset moves at a bounded lateral rate both ways, so entering it
and returning to the path are turns the class can make."""

from __future__ import annotations

import dataclasses
from typing import Any


def offset_track(track: Any, offset_m: float) -> Any:
    """The tracker's state as guidance sees it on the offset lane: the cross-track error from the lane
    (e > 0 starboard of the lane), the rest unchanged. Offset 0 returns ``track`` itself."""
    if offset_m == 0.0:
        return track
    return dataclasses.replace(track, cross_track_error_m=track.cross_track_error_m - offset_m)


class LaneOffset:
    """The offset held in guidance: it goes toward the requested one at most at ``rate_mps`` lateral
    speed, and back to 0 at the same rate when nothing is requested."""

    def __init__(self) -> None:
        self.offset_m = 0.0

    def step(self, target_m: float, rate_mps: float, dt_s: float) -> float:
        step = rate_mps * dt_s
        self.offset_m += min(step, max(-step, target_m - self.offset_m))
        return self.offset_m
