"""The results writer: a run's timeseries rows and events as they happen, its summary at the end, and
the files of the run-output contract (:mod:`groundstation.outputs.contract`).

:meth:`ResultsWriter.record` runs once per vehicle per frame: it only builds the row and appends (the
recorder, if any, buffers its copy the same way); the files are written once, at the end.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from groundstation.angles import wrap_pi
from groundstation.mission import Mission
from groundstation.mission.path import Arc
from groundstation.outputs import metrics
from groundstation.outputs.contract import (
    EVENTS_CSV,
    EVENTS_FIELDS,
    PATHS_JSON,
    RUNINFO_JSON,
    SEPARATION_CSV,
    SEPARATION_FIELDS,
    SUMMARY_JSON,
    SUMMARY_SCHEMA,
    TIMESERIES_CSV,
    TIMESERIES_FIELDS,
    TRUTH_CSV,
    TRUTH_FIELDS,
    Summary,
)

if TYPE_CHECKING:
    from groundstation.coordination.bus import BusCounters
    from groundstation.coordination.netmodel import LinkCounters
    from groundstation.outputs.recorder import RunRecorder
    from groundstation.run.agent import Command, Observation
    from groundstation.run.frames import RunVehicle
    from groundstation.safety.monitor import SeparationMonitor

PATH_POINT_SPACING_M = 0.5  # planned-path polylines (recording, paths.json)


class ResultsWriter:
    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self.recorder: RunRecorder | None = None  # gets every row and event too, once the run opens it
        self.rows: list[dict[str, Any]] = []
        self.events: list[tuple[float, str, str, str]] = []
        self.frames: list[metrics.FrameTruth] = []  # the fleet's true spread, frame by frame
        self.separation: SeparationMonitor | None = None  # the true separations (the run sets it)
        self.truth_rows: list[dict[str, Any]] = []  # truth.csv: vehicles with the simulator's truth only

    def event(self, t_s: float, vehicle: str | None, kind: str, text: str) -> None:
        self.events.append((t_s, vehicle or "", kind, text))
        if self.recorder is not None:
            if vehicle and vehicle not in self.recorder.vehicles:
                # A vehicle of another process (split agents): the recording draws only this process's
                # vehicles, so the event is run-wide there, the vehicle named in its text.
                vehicle, text = None, f"[{vehicle}] {text}"
            self.recorder.log_event(t_s, vehicle, kind, text)

    def record_frame(self, t_s: float, spread_s: float, following: bool, captured: bool) -> None:
        """The fleet's truth in one frame (after every vehicle's :meth:`record`)."""
        self.frames.append(metrics.FrameTruth(t_s, spread_s, following, captured))
        if self.recorder is not None:
            self.recorder.log_frame(t_s, spread_s)

    def record(
        self,
        t_s: float,
        v: RunVehicle,
        obs: Observation,
        cmd: Command,
        eps_true_s: float = 0.0,
        spread_true_s: float = 0.0,
        truth: metrics.TrueFrame | None = None,
    ) -> str:
        """One vehicle's frame: its metrics sample and its timeseries row (belief and truth side by side;
        with the simulator's ``truth``, a truth.csv row beside the estimate too); returns the kind of
        segment it is on ("line", "arc", or "end" once past the end of its path)."""
        agent = v.agent
        track = agent.track
        assert track is not None
        seg = agent.path[track.segment_index]
        kind = "end" if track.finished else ("arc" if isinstance(seg, Arc) else "line")
        if truth is None:
            sample = metrics.Sample(
                t_s,
                track.segment_index,
                kind,
                track.cross_track_error_m,
                cmd.v_corr_mps,
                cmd.eps,
                agent.theta_s,
                eps_true_s,
            )
        else:
            true = truth.state
            error_m = math.hypot(obs.north_m - true.north_m, obs.east_m - true.east_m)
            sample = metrics.Sample(
                t_s,
                track.segment_index,
                kind,
                truth.cross_track_m,
                cmd.v_corr_mps,
                cmd.eps,
                truth.theta_s,
                eps_true_s,
                track.cross_track_error_m,
                error_m,
            )
            truth_row = {
                "t_s": round(t_s, 6),
                "vehicle": v.id,
                **dataclasses.asdict(true),
                "cross_track_m": truth.cross_track_m,
                "gamma": truth.gamma,
                "theta_s": truth.theta_s,
                "error_north_m": obs.north_m - true.north_m,
                "error_east_m": obs.east_m - true.east_m,
                "error_down_m": obs.down_m - true.down_m,
                "error_yaw_rad": wrap_pi(obs.yaw_rad - true.yaw_rad),
                "error_horizontal_m": error_m,
            }
            self.truth_rows.append(truth_row)
            if self.recorder is not None:
                self.recorder.log_truth(t_s, v.id, truth_row)
        v.samples.append(sample)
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
            "theta_s": agent.theta_s,
            "eps_belief_s": agent.eps_belief_s,
            "eps_true_s": eps_true_s,
            "spread_true_s": spread_true_s,
            "feed_forward_mps": cmd.feed_forward_mps,
            "integral_z_s2": agent.coordinator.law.z,
            "safety_dev_mps": getattr(cmd, "safety_dev_mps", 0.0),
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
        published: Mapping[str, int] | None = None,
        interrupted_by: str | None = None,
        sim_time_reached_s: float | None = None,
        bus_counters: BusCounters | None = None,
    ) -> Summary:
        """``interrupted_by``: the signal that stopped the run early (then ``sim_time_reached_s`` is how
        far it got, and the rates are per second of that)."""
        vehicles = list(vehicles)
        per_vehicle = {}
        completions: dict[str, list[float]] = {}
        counts: dict[str, int] = {}
        published = published or {}
        for v in vehicles:
            m = metrics.vehicle_metrics(v.samples)
            m.lost_at_s = v.lost_at_s
            m.states_published = published.get(v.id, 0)
            for (src, dst), c in link_counters.items():
                if src == v.id:
                    m.messages_sent += c.sent
                if dst == v.id:
                    m.messages_delivered += c.delivered
                    m.messages_dropped += c.dropped
            d = m.to_dict()
            d["class"] = v.spec.vehicle_class
            per_vehicle[v.id] = d
            # Completion spreads are between the vehicles that carried on; a lost one is named in "lost".
            if v.lost_at_s is None:
                completions[v.id] = m.segment_completion_s
                counts[v.id] = len(v.agent.path)
        any_path = vehicles[0].agent.path
        kinds = ["arc" if isinstance(seg, Arc) else "line" for seg in any_path.segments]
        if any(len(v.agent.path) != len(any_path) for v in vehicles):
            kinds = []  # paths of different lengths: a segment index is no common kind
        table = metrics.completion_table(completions, counts, kinds)
        spread = [row["spread_s"] for row in table]
        arc_spread = [
            row["spread_s"] for row in table if row["kind"] == "arc" and row["spread_s"] is not None
        ]
        line_spread = [
            row["spread_s"] for row in table if row["kind"] == "line" and row["spread_s"] is not None
        ]
        truth = metrics.coordination_truth(
            self.frames,
            {v.id: v.samples for v in vehicles if v.lost_at_s is None},
            {v.id: v.spec.nominal_speed_mps for v in vehicles},
        )
        # Over the vehicles this process flies (all of them, but in agent mode only its own).
        truth["vehicles"] = sorted(v.id for v in vehicles)
        sent = sum(published.values())
        delivered = sum(c.delivered for c in link_counters.values())
        reached_s = duration_s if sim_time_reached_s is None else sim_time_reached_s
        span = max(reached_s, 1e-9)
        settings = mission.coordination.settings
        if self.separation is not None:
            separation = self.separation.summary()
        else:
            separation = {
                "enabled": mission.safety.enabled,
                "min_separation_m": None,
                "pair": None,
                "at_s": None,
                "collisions": 0,
                "violations": 0,
                "pairs": {},
            }
        return metrics.strict_json(
            {
                "schema": SUMMARY_SCHEMA,
                "mission": mission.name,
                "seed": seed,
                "clock": clock,
                "duration_s": duration_s,
                "interrupted": interrupted_by is not None,
                "interrupted_by": interrupted_by,
                "sim_time_reached_s": reached_s,
                "coordination_law": mission.coordination.law,
                "progress": settings.progress,
                "feed_forward": settings.feed_forward,
                "loss": mission.network.loss_table(),
                "vehicles": per_vehicle,
                "completion_spread_s": spread,
                "completion": table,
                "all_segments_completed": all(not row["not_finished"] for row in table)
                and not any(v.lost_at_s is not None for v in vehicles),
                "max_arc_completion_spread_s": metrics.max_spread(arc_spread),
                "max_line_completion_spread_s": metrics.max_spread(line_spread),
                "truth": truth,
                "messages": {
                    "sent_per_s": sent / span,
                    "delivered_per_s": delivered / span,
                    "sent_per_vehicle_per_s": sent / span / max(len(vehicles), 1),
                    "broadcast": settings.broadcast,
                },
                "lost": {v.id: v.lost_at_s for v in vehicles if v.lost_at_s is not None},
                "rejected_states": [
                    {"sender": sender, "reason": reason, "count": count}
                    for (sender, reason), count in sorted(
                        (bus_counters.rejected_by if bus_counters else {}).items()
                    )
                ],
                "unknown_vehicles": list(bus_counters.unknown_vehicles if bus_counters else ()),
                "links": {
                    f"{s}->{r}": {"sent": c.sent, "delivered": c.delivered, "dropped": c.dropped}
                    for (s, r), c in sorted(link_counters.items())
                },
                "min_separation_m": separation["min_separation_m"],
                "separation": separation,
            }
        )

    def write(self, summary: Summary, polylines: Mapping[str, list[list[float]]]) -> None:
        """timeseries.csv, events.csv, separation.csv, summary.json, paths.json and (with the simulator's
        truth) truth.csv."""
        out = self.out_dir
        out.mkdir(parents=True, exist_ok=True)
        with open(out / TIMESERIES_CSV, "w", newline="") as f:
            _write_dict_rows(f, TIMESERIES_FIELDS, self.rows)
        with open(out / EVENTS_CSV, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(EVENTS_FIELDS)
            for t, vid, kind, text in self.events:
                w.writerow((f"{t:.3f}", vid, kind, text))
        with open(out / SEPARATION_CSV, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(SEPARATION_FIELDS)
            for t, pair, d in self.separation.rows if self.separation is not None else ():
                w.writerow((f"{round(t, 6):.6f}", pair, f"{d:.6f}"))
        if self.truth_rows:  # none when no vehicle navigates on an estimate (the ideal preset)
            with open(out / TRUTH_CSV, "w", newline="") as f:
                _write_dict_rows(f, TRUTH_FIELDS, self.truth_rows)
        text = json.dumps(metrics.strict_json(summary), indent=2, sort_keys=True, allow_nan=False)
        (out / SUMMARY_JSON).write_text(text)
        (out / PATHS_JSON).write_text(json.dumps(metrics.strict_json(polylines), indent=1, allow_nan=False))

    def write_runinfo(self, wall_time_s: float, sim_time_s: float) -> None:
        (self.out_dir / RUNINFO_JSON).write_text(
            json.dumps(
                metrics.strict_json({"wall_time_s": wall_time_s, "sim_time_s": sim_time_s}),
                indent=1,
                allow_nan=False,
            )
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


def _write_dict_rows(f: TextIO, fields: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """What ``csv.DictWriter(f, fields)`` writes for ``rows`` (header, then floats as %.6f, a missing
    field empty, an unknown one a ValueError), without its per-row dict and generator: a demo run writes
    ~30 000 rows."""
    w = csv.writer(f)
    w.writerow(fields)
    names = set(fields)
    for row in rows:
        extra = row.keys() - names
        if extra:
            raise ValueError("dict contains fields not in fieldnames: " + ", ".join(repr(x) for x in extra))
        cells = [row.get(k, "") for k in fields]
        w.writerow([f"{v:.6f}" if isinstance(v, float) else v for v in cells])
