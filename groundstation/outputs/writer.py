"""The results writer: a run's timeseries rows and events as they happen, its summary at the end, and
the files of the run-output contract (:mod:`groundstation.outputs.contract`).

:meth:`ResultsWriter.record` runs once per vehicle per frame: it only builds the row and appends (the
recorder, if any, buffers its copy the same way); the files are written once, at the end.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.mission import Mission
from groundstation.mission.path import Arc
from groundstation.outputs import metrics
from groundstation.outputs.contract import (
    EVENTS_CSV,
    EVENTS_FIELDS,
    PATHS_JSON,
    RUNINFO_JSON,
    SUMMARY_JSON,
    SUMMARY_SCHEMA,
    TIMESERIES_CSV,
    TIMESERIES_FIELDS,
    Summary,
)

if TYPE_CHECKING:
    from groundstation.coordination.netmodel import LinkCounters
    from groundstation.outputs.recorder import RunRecorder
    from groundstation.run.agent import Command, Observation
    from groundstation.run.frames import RunVehicle

PATH_POINT_SPACING_M = 0.5  # planned-path polylines (recording, paths.json)


class ResultsWriter:
    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self.recorder: RunRecorder | None = None  # gets every row and event too, once the run opens it
        self.rows: list[dict[str, Any]] = []
        self.events: list[tuple[float, str, str, str]] = []

    def event(self, t_s: float, vehicle: str | None, kind: str, text: str) -> None:
        self.events.append((t_s, vehicle or "", kind, text))
        if self.recorder is not None:
            self.recorder.log_event(t_s, vehicle, kind, text)

    def record(self, t_s: float, v: RunVehicle, obs: Observation, cmd: Command) -> str:
        """One vehicle's frame: its metrics sample and its timeseries row; returns the kind of segment it is
        on ("line", "arc", or "end" once past the end of its path)."""
        track = v.agent.track
        assert track is not None
        seg = v.agent.path[track.segment_index]
        kind = "end" if track.finished else ("arc" if isinstance(seg, Arc) else "line")
        v.samples.append(
            metrics.Sample(t_s, track.segment_index, kind, track.cross_track_error_m, cmd.v_corr_mps, cmd.eps)
        )
        tel = v.mav.telemetry
        row = {
            "t_s": round(t_s, 6),
            "vehicle": v.id,
            "vclass": v.spec.vehicle_class,
            "north_m": obs.north_m,
            "east_m": obs.east_m,
            "down_m": obs.down_m,
            "yaw_rad": obs.yaw_rad,
            "roll_rad": tel.roll_rad,
            "pitch_rad": tel.pitch_rad,
            "segment": track.segment_index,
            "gamma": track.gamma,
            "cross_track_m": track.cross_track_error_m,
            "eps": cmd.eps,
            "v_corr_mps": cmd.v_corr_mps,
            "speed_ref_mps": cmd.speed_ref_mps,
            "speed_mps": obs.speed_mps,
            "heading_ref_rad": cmd.heading_ref_rad,
        }
        self.rows.append(row)
        if self.recorder is not None:
            self.recorder.log_sample(t_s, v.id, row)
        return kind

    def summary(
        self,
        mission: Mission,
        *,
        seed: int,
        clock: str,
        duration_s: float,
        vehicles: Iterable[RunVehicle],
        link_counters: Mapping[tuple[str, str], LinkCounters],
    ) -> Summary:
        vehicles = list(vehicles)
        per_vehicle = {}
        completions: dict[str, list[float]] = {}
        for v in vehicles:
            m = metrics.vehicle_metrics(v.samples)
            m.lost_at_s = v.lost_at_s
            for (src, dst), c in link_counters.items():
                if src == v.id:
                    m.messages_sent += c.sent
                if dst == v.id:
                    m.messages_delivered += c.delivered
                    m.messages_dropped += c.dropped
            d = m.to_dict()
            d["class"] = v.spec.vehicle_class
            per_vehicle[v.id] = d
            if v.lost_at_s is None:  # spreads are between the vehicles that carried on
                completions[v.id] = m.segment_completion_s
        spread = metrics.completion_spread(completions)
        any_path = vehicles[0].agent.path
        arc_spread = [s for k, s in enumerate(spread) if k < len(any_path) and isinstance(any_path[k], Arc)]
        line_spread = [
            s for k, s in enumerate(spread) if k < len(any_path) and not isinstance(any_path[k], Arc)
        ]
        return {
            "schema": SUMMARY_SCHEMA,
            "mission": mission.name,
            "seed": seed,
            "clock": clock,
            "duration_s": duration_s,
            "coordination_law": mission.coordination.law,
            "loss": mission.network.loss_table(),
            "vehicles": per_vehicle,
            "completion_spread_s": spread,
            "max_arc_completion_spread_s": metrics.max_spread(arc_spread),
            "max_line_completion_spread_s": metrics.max_spread(line_spread),
            "lost": {v.id: v.lost_at_s for v in vehicles if v.lost_at_s is not None},
            "links": {
                f"{s}->{r}": {"sent": c.sent, "delivered": c.delivered, "dropped": c.dropped}
                for (s, r), c in sorted(link_counters.items())
            },
        }

    def write(self, summary: Summary, polylines: Mapping[str, list[list[float]]]) -> None:
        """timeseries.csv, events.csv, summary.json and paths.json."""
        out = self.out_dir
        out.mkdir(parents=True, exist_ok=True)
        with open(out / TIMESERIES_CSV, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=TIMESERIES_FIELDS)
            w.writeheader()
            for row in self.rows:
                w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
        with open(out / EVENTS_CSV, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(EVENTS_FIELDS)
            for t, vid, kind, text in self.events:
                w.writerow((f"{t:.3f}", vid, kind, text))
        (out / SUMMARY_JSON).write_text(json.dumps(summary, indent=2, sort_keys=True, default=_json_default))
        (out / PATHS_JSON).write_text(json.dumps(polylines, indent=1))

    def write_runinfo(self, wall_time_s: float, sim_time_s: float) -> None:
        (self.out_dir / RUNINFO_JSON).write_text(
            json.dumps({"wall_time_s": wall_time_s, "sim_time_s": sim_time_s}, indent=1)
        )


def path_polylines(vehicles: Iterable[RunVehicle]) -> dict[str, list[list[float]]]:
    """Each vehicle's planned path as NED points ``[north_m, east_m, down_m]`` about every 0.5 m."""
    out = {}
    for v in vehicles:
        pts = []
        for seg in v.agent.path.segments:
            n = max(2, int(seg.length_m / PATH_POINT_SPACING_M))
            for i in range(n + (1 if seg is v.agent.path.segments[-1] else 0)):
                p = seg.point_at(i / n)
                pts.append([round(p[0], 4), round(p[1], 4), v.agent.down_ref_m])
        out[v.id] = pts
    return out


def _json_default(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o).__name__)
