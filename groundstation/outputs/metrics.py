"""Run metrics from the recorded time series (pure functions, no I/O).

Cross-track statistics are split by the kind of segment the vehicle was on (line or arc), as the
report's Tables 9-10 and Figs. 18/20 quote them; completion times and their spread across
vehicles are the report's measure of coordination (Figs. 31/33: "within a 2 s margin", "0.05 s").
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True, slots=True)
class Sample:
    """One guidance period of one vehicle."""

    t_s: float
    segment: int
    segment_kind: str  # "line" | "arc" | "end" (holding after the last segment)
    cross_track_m: float
    v_corr_mps: float
    eps: float


@dataclass
class VehicleMetrics:
    rms_cross_track_m: float
    max_cross_track_m: float
    rms_cross_track_line_m: float
    max_cross_track_line_m: float
    rms_cross_track_arc_m: float
    max_cross_track_arc_m: float
    rms_eps: float
    max_abs_v_corr_mps: float
    segment_completion_s: list[float]
    completed_segments: int
    messages_sent: int = 0
    messages_delivered: int = 0
    messages_dropped: int = 0
    lost_at_s: float | None = None
    extra: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def _rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def _max_abs(values: Sequence[float]) -> float:
    return max((abs(v) for v in values), default=math.nan)


def completion_times(samples: Sequence[Sample]) -> list[float]:
    """Sim time at which each segment was completed, in order: the segment index increased, or the
    vehicle reached the end of its last segment (its samples turn to "end")."""
    times: list[float] = []
    for prev, cur in zip(samples, samples[1:], strict=False):
        for _ in range(cur.segment - prev.segment):
            times.append(cur.t_s)
        if cur.segment_kind == "end" and prev.segment_kind != "end":
            times.append(cur.t_s)
    return times


def vehicle_metrics(samples: Sequence[Sample], *, settle_s: float = 0.0) -> VehicleMetrics:
    """Metrics of one vehicle; cross-track statistics skip the first ``settle_s`` seconds."""
    following = [s for s in samples if s.segment_kind in ("line", "arc") and s.t_s >= settle_s]
    e_all = [s.cross_track_m for s in following]
    e_line = [s.cross_track_m for s in following if s.segment_kind == "line"]
    e_arc = [s.cross_track_m for s in following if s.segment_kind == "arc"]
    done = completion_times(samples)
    return VehicleMetrics(
        rms_cross_track_m=_rms(e_all),
        max_cross_track_m=_max_abs(e_all),
        rms_cross_track_line_m=_rms(e_line),
        max_cross_track_line_m=_max_abs(e_line),
        rms_cross_track_arc_m=_rms(e_arc),
        max_cross_track_arc_m=_max_abs(e_arc),
        rms_eps=_rms([s.eps for s in samples if s.segment_kind != "end"]),
        max_abs_v_corr_mps=_max_abs([s.v_corr_mps for s in samples]),
        segment_completion_s=done,
        completed_segments=len(done),
    )


def completion_spread(per_vehicle: dict[str, Sequence[float]]) -> list[float]:
    """Per segment, the time between the first and the last vehicle completing it (segments that
    every vehicle completed)."""
    lists = [list(v) for v in per_vehicle.values()]
    if not lists:
        return []
    n = min(len(v) for v in lists)
    return [max(v[k] for v in lists) - min(v[k] for v in lists) for k in range(n)]


def max_spread(spreads: Iterable[float]) -> float:
    return max(spreads, default=math.nan)
