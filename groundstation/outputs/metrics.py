"""Run metrics from the recorded time series (pure functions, no I/O).

Cross-track statistics are split by the kind of segment the vehicle was on (line or arc), as the
report's Tables 9-10 and Figs. 18/20 quote them; completion times and their spread across
vehicles are the report's measure of coordination (Figs. 31/33: "within a 2 s margin", "0.05 s").

Truth. Every frame the ground station takes every live vehicle's theta [s] on the fleet's schedule from
its own telemetry (not from what the agents heard), from the simulator's true state (SIM_STATE,
:class:`TrueFrame`) when the vehicle navigates on an estimate (then the cross-track statistics and the
separations are the true ones too, and the estimate's figures go to the vehicle's ``extra``): the true
spread is max - min theta over the live vehicles, and a vehicle's true eps is its theta minus the mean of
its N_i's true thetas now (as eq. 73, with ``include_self`` as the mission's). The summary's
coordination figures come from these:

- time to converge: once every vehicle has captured its path (|e| <= CAPTURE_M on a line or arc:
  coordination cannot hold while a vehicle is still turning onto its path), the start of the first
  stretch of CONVERGED_HOLD_S in which the true spread stays <= CONVERGED_S (settled, as a settling
  time is: a spread passing through zero at speed during the catch-up is not convergence);
- after convergence (from then until the last vehicle finishes): the true spread's max and RMS, and the
  largest |v_corr| of a vehicle following its path, also as % of that vehicle's nominal speed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from groundstation.vehicles.truth import TruthState

CONVERGED_S = 0.25  # true spread [s] that counts as converged (half the 0.5 s target)
CONVERGED_HOLD_S = 10.0  # ... for this long, in one stretch
CAPTURE_M = 1.0  # |cross-track error| [m] below which a vehicle has captured its path


@dataclass(frozen=True, slots=True)
class Sample:
    """One guidance period of one vehicle."""

    t_s: float
    segment: int
    segment_kind: str  # "line" | "arc" | "end" (holding after the last segment)
    cross_track_m: float
    v_corr_mps: float
    eps: float
    theta_s: float = 0.0  # true progress on the schedule [s]
    eps_true_s: float = 0.0  # true coordination error [s]
    # With the simulator's truth (TrueFrame): cross_track_m is the true one, this what the vehicle's
    # estimate gave (NaN without truth: then the estimate is the truth, AHRS_EKF_TYPE 10).
    cross_track_estimate_m: float = math.nan
    estimate_error_m: float = math.nan  # horizontal distance estimate - truth [m]


@dataclass(frozen=True, slots=True)
class TrueFrame:
    """One vehicle's true state in one frame (the simulator's SIM_STATE, in the mission's NED frame) and
    the truth metrics from it: the cross-track error and theta on the segment its agent follows."""

    state: TruthState  # in the mission's NED frame
    cross_track_m: float
    gamma: float
    theta_s: float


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
    states_published: int = 0  # coordination states this vehicle sent (one per link counts in messages_sent)
    rms_eps_true_s: float = math.nan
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
    extra: dict[str, float] = {}
    est = [s for s in following if math.isfinite(s.cross_track_estimate_m)]
    if est:  # the truth was there: what the estimate alone would have given, and its error
        e_est_arc = [s.cross_track_estimate_m for s in est if s.segment_kind == "arc"]
        e_est_line = [s.cross_track_estimate_m for s in est if s.segment_kind == "line"]
        errors = [s.estimate_error_m for s in samples if math.isfinite(s.estimate_error_m)]
        extra = {
            "rms_cross_track_estimate_m": _rms([s.cross_track_estimate_m for s in est]),
            "rms_cross_track_estimate_line_m": _rms(e_est_line),
            "max_cross_track_estimate_line_m": _max_abs(e_est_line),
            "rms_cross_track_estimate_arc_m": _rms(e_est_arc),
            "max_cross_track_estimate_arc_m": _max_abs(e_est_arc),
            "rms_estimate_error_m": _rms(errors),
            "max_estimate_error_m": _max_abs(errors),
            "truth_frames": float(len(errors)),
        }
    return VehicleMetrics(
        rms_cross_track_m=_rms(e_all),
        max_cross_track_m=_max_abs(e_all),
        rms_cross_track_line_m=_rms(e_line),
        max_cross_track_line_m=_max_abs(e_line),
        rms_cross_track_arc_m=_rms(e_arc),
        max_cross_track_arc_m=_max_abs(e_arc),
        rms_eps=_rms([s.eps for s in samples if s.segment_kind != "end"]),
        rms_eps_true_s=_rms([s.eps_true_s for s in samples if s.segment_kind != "end"]),
        max_abs_v_corr_mps=_max_abs([s.v_corr_mps for s in samples]),
        segment_completion_s=done,
        completed_segments=len(done),
        extra=extra,
    )


def true_progress(
    thetas: Mapping[str, float], neighbours: Mapping[str, Sequence[str]], include_self: bool = False
) -> tuple[dict[str, float], float]:
    """Each vehicle's true eps [s] (eq. 73 on the true thetas of its live neighbours) and the true spread
    max - min theta [s] over the vehicles in ``thetas`` (the live ones)."""
    eps: dict[str, float] = {}
    for vid, theta in thetas.items():
        others = [thetas[n] for n in neighbours.get(vid, ()) if n in thetas and n != vid]
        if not others:
            eps[vid] = 0.0
            continue
        if include_self:
            others.append(theta)
        eps[vid] = theta - math.fsum(others) / len(others)
    spread = max(thetas.values()) - min(thetas.values()) if thetas else 0.0
    return eps, spread


@dataclass(frozen=True, slots=True)
class FrameTruth:
    """The fleet in one frame: the true spread, whether anybody is still following its path, and whether
    every live vehicle has captured its path (|e| <= CAPTURE_M)."""

    t_s: float
    spread_s: float
    following: bool
    captured: bool


def coordination_truth(
    frames: Sequence[FrameTruth],
    samples: Mapping[str, Sequence[Sample]],
    nominal_speeds_mps: Mapping[str, float],
    converged_s: float = CONVERGED_S,
    hold_s: float = CONVERGED_HOLD_S,
) -> dict[str, Any]:
    """The summary's truth figures (module docstring); None for what there is nothing to measure."""
    t_capture = next((f.t_s for f in frames if f.captured), None)
    t_conv = None
    if t_capture is not None:
        start = None
        for f in frames:
            if f.t_s < t_capture:
                continue
            if not f.following or f.spread_s > converged_s:
                start = None
                if not f.following:
                    break
                continue
            if start is None:
                start = f.t_s
            if f.t_s - start >= hold_s - 1e-9:
                t_conv = start
                break
    after = [f.spread_s for f in frames if t_conv is not None and f.t_s >= t_conv and f.following]
    v_max, v_pct, worst = None, None, None
    if t_conv is not None:
        for vid, rows in samples.items():
            following = [abs(s.v_corr_mps) for s in rows if s.t_s >= t_conv and s.segment_kind != "end"]
            if not following:
                continue
            m = max(following)
            pct = 100.0 * m / nominal_speeds_mps[vid]
            if v_pct is None or pct > v_pct:
                v_max, v_pct, worst = m, pct, vid
    return {
        "converged_threshold_s": converged_s,
        "converged_hold_s": hold_s,
        "capture_threshold_m": CAPTURE_M,
        "time_to_capture_s": t_capture,
        "time_to_converge_s": t_conv,
        "spread_after_convergence_max_s": max(after) if after else None,
        "spread_after_convergence_rms_s": _rms(after) if after else None,
        "spread_max_s": max((f.spread_s for f in frames if f.following), default=None),
        "max_abs_v_corr_after_convergence_mps": v_max,
        "max_abs_v_corr_after_convergence_pct": v_pct,
        "max_abs_v_corr_after_convergence_vehicle": worst,
    }


def completion_table(
    per_vehicle: Mapping[str, Sequence[float]], segment_counts: Mapping[str, int], kinds: Sequence[str]
) -> list[dict[str, Any]]:
    """Every segment: its kind, the spread between the first and the last vehicle completing it (None with
    fewer than one finisher), and the vehicles that have it on their path but did not complete it."""
    out = []
    for k in range(max(segment_counts.values(), default=0)):
        having = [v for v, n in segment_counts.items() if n > k]
        done = {v: per_vehicle[v][k] for v in having if len(per_vehicle.get(v, ())) > k}
        out.append(
            {
                "segment": k,
                "kind": kinds[k] if k < len(kinds) else "mixed",
                "spread_s": (max(done.values()) - min(done.values())) if done else None,
                "completed": sorted(done),
                "not_finished": sorted(v for v in having if v not in done),
            }
        )
    return out


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (summary.json is strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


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
