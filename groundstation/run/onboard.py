"""``groundstation run MISSION --onboard``: the same paths flown by the vehicles themselves, in AUTO.

Bring-up is the ground-station run's (connect, GUIDED and armed, the flying classes at their
altitude: :mod:`groundstation.run.bringup`), so both runs start from the same state at t = 0. Then
each vehicle gets its path as a mission over MAVLink (:func:`groundstation.mission.export.vehicle_items`:
the lines, the arcs as chords within the chord error, the nominal speed by DO_CHANGE_SPEED; uploaded by
:func:`groundstation.vehicles.missions.upload_mission`) and is switched to AUTO. From there the ground
station only watches: every frame it reads the telemetry, tracks the vehicle on its path with the
same tracker as path following (cross-track error, segment switching, progress) and writes the same
rows, events and summary (:mod:`groundstation.outputs.writer`); in lockstep its setpoint is a pure clock
tick. Nothing coordinates the vehicles: there is no way to adjust one vehicle's speed to another's
progress on board, so ``v_corr`` and ``eps`` are 0, ``heading_ref_rad`` is unknown (NaN: the autopilot's
own), ``speed_ref_mps`` is the nominal speed uploaded, and the summary's coordination law reads
"none (onboard AUTO)".
"""

from __future__ import annotations

import math

from groundstation.mission import Mission
from groundstation.mission.export import DEFAULT_CHORD_ERROR_M, vehicle_items
from groundstation.outputs.contract import Summary
from groundstation.run.agent import Command
from groundstation.run.mission_run import MissionRun
from groundstation.run.options import RunError, RunOptions
from groundstation.vehicles.link import LinkError
from groundstation.vehicles.missions import upload_mission

ONBOARD_LAW = "none (onboard AUTO)"


class OnboardRun(MissionRun):
    def __init__(
        self, mission: Mission, options: RunOptions, chord_error_m: float = DEFAULT_CHORD_ERROR_M
    ) -> None:
        super().__init__(mission, options)
        self.chord_error_m = chord_error_m
        summary = self.writer.summary

        def onboard_summary(*args, **kwargs) -> Summary:
            s = summary(*args, **kwargs)
            s["coordination_law"] = ONBOARD_LAW
            return s

        self.writer.summary = onboard_summary  # type: ignore[method-assign]

    def _start_missions(self) -> None:
        for v in self.vehicles.values():
            items = vehicle_items(self.mission, v.id, self.chord_error_m)
            try:
                upload_mission(v.mav, items)
                v.mav.set_mode("AUTO")
            except LinkError as exc:
                raise RunError(f"vehicle {v.id!r}: {exc}") from exc
            self.event(v.id, "mission", f"{len(items)} mission items uploaded; AUTO")

    def fly(self) -> None:
        self._start_missions()
        n_frames = int(round(self.duration_s / self.dt_s))
        last_progress = -1.0
        for k in range(n_frames + 1):
            self.t_s = k * self.dt_s
            self._kill_due()
            live = [v for v in self.vehicles.values() if v.live]
            if not live:
                raise RunError("every vehicle was lost")
            observations = {}
            truths = {}
            for v in live:
                observations[v.id] = obs = self._observation(v)
                v.agent.observe(obs)
                truths[v.id] = self._true_frame(v, obs)
            # The truth is measured as in a ground-station run (each vehicle's theta on the schedule, from
            # its own telemetry), so the two runs' spreads compare.
            eps_true, spread = self._record_truth(live, truths)
            senders = {}
            for v in live:
                obs = observations[v.id]
                nominal = v.spec.nominal_speed_mps
                cmd = Command(obs.yaw_rad, math.nan, nominal, 0.0, 0.0, nominal)
                kind = self.writer.record(self.t_s, v, obs, cmd, eps_true[v.id], spread, truths[v.id])
                if v.agent.track is not None and v.agent.track.switched:
                    self.event(v.id, "segment", f"segment {v.agent.track.segment_index} ({kind})")
                senders[v.id] = v.mav.send_tick
            if k == n_frames:
                break
            if self._fault_changes:
                self._faults_due()
            self.clock.frame(senders)
            last_progress = self.show_progress(live, last_progress, "onboard  ")
        self._clear_progress()
