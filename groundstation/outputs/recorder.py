"""Rerun recording of one run: always ``DIR/run.rrd``, optionally a live viewer.

Display frame. The world is NED; the viewer shows ``/world`` as RIGHT_HAND_Z_UP with every position logged as
``(east_m, north_m, altitude_m)`` (ENU, altitude = -down) and body attitudes as forward-left-up, so north is
+Y, east +X and the water surface is the XY plane.

Entities (``<id>`` = vehicle id):

- ``/world/vehicles/<id>/path``: planned path (LineStrips3D, static);
- ``/world/vehicles/<id>/pose``: Transform3D (position + attitude) at ``pose_rate_hz``, with static children
  ``hull`` (Boxes3D), ``heading`` (Arrows3D along the body x axis) and ``label`` (Points3D with the id);
- ``/world/vehicles/<id>/trail``: one 2-point line segment per pose; the blueprint's visible time range
  (start of run .. cursor) draws them as the travelled trail;
- ``/metrics/cross_track_m/<id>``, ``/metrics/gamma/<id>``, ``/metrics/eps/<id>``,
  ``/metrics/v_corr_mps/<id>``, ``/metrics/speed_mps/<id>/ref`` and ``.../measured``,
  ``/metrics/altitude_m/<id>`` (flying classes only): Scalars at the full guidance rate;
- coordination truth beside belief: ``/metrics/eps_s/<id>/belief`` (what the agent computed, in seconds
  of schedule) and ``.../truth`` (against its neighbours' true progress now), and the fleet's true
  progress spread ``/metrics/spread_true_s`` (groundstation.outputs.metrics);
- the simulator's truth, for a vehicle navigating on an estimate (truth.csv): ``/metrics/truth/<id>/
  cross_track_m`` (beside the estimate's ``/metrics/cross_track_m/<id>``), ``.../error_horizontal_m``,
  ``.../error_down_m``, ``.../error_yaw_rad`` (estimate minus truth) and the true ``north_m``, ``east_m``,
  ``down_m``;
- ``/events``: TextLog.

Everything temporal is on the ``sim_time`` duration timeline (seconds); the wall-clock ``log_time`` is off.

Cost. :meth:`RunRecorder.log_sample` only appends floats to per-vehicle lists (~5 us). Every
``flush_period_s`` of sim time (30 s; with a live viewer also every ``live_latency_s`` = 0.5 s of wall time)
the lists are handed to one worker thread that sends them with ``send_columns`` (one call per entity per
batch), so no Rerun call runs on the control loop's thread. Each call costs ~0.1-0.3 ms whatever its length,
so big batches are what keeps the cost low (bench/recorder_overhead.py).

Sinks. Rerun 0.41 can tee one stream to several sinks (``set_sinks(FileSink, GrpcSink)``), but then the file
gets the live view's small batches: measured 53 MB instead of 5.8 MB for a 600 s, 4-vehicle run, and ~15x the
CPU. So a live view gets its own RecordingStream with the same recording id (the viewer shows one recording):
the file stream always gets 30 s batches and the same chunks whatever the viewer; the live stream gets
batches every ``live_latency_s`` of wall time.

Longer than ~500 lines: it is one class, whose streams, per-vehicle buffers and worker thread every
method shares; the pure helpers (attitude conversion, colours, time columns) are the small functions at
the end.
"""

from __future__ import annotations

import functools
import math
import os
import queue
import socket
import subprocess
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from groundstation.outputs.colours import natural_key, vehicle_colours
from groundstation.outputs.contract import RECORDING_RRD
from groundstation.profiles import VEHICLE_CLASSES, nouns, vehicle_profile

APPLICATION_ID = "coopsim"
TIMELINE = "sim_time"
VIEWER_MODES = ("spawn", "web")
URL_SCHEMES = ("rerun+http://", "rerun+https://", "rerun://")

# Hull markers are the profiles' (groundstation.profiles). Heading arrows scale with the scene so they
# stay visible on 100 m paths.
_MIN_ARROW_M = 2.0
# Line radii in UI points (the SDK stores them negative): planned path thin, travelled trail bold.
PATH_RADIUS_UI = float(rr.components.Radius.ui_points(0.75))
TRAIL_RADIUS_UI = float(rr.components.Radius.ui_points(2.25))
_SERVER_START_TIMEOUT_S = 15.0
# truth.csv quantities recorded as /metrics/truth/<id>/<quantity> (RunRecorder.log_truth).
TRUTH_SERIES = ("cross_track_m", "error_horizontal_m", "error_down_m", "error_yaw_rad", "north_m", "east_m",
                "down_m")


def enu_flu_quaternion_xyzw(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """Attitude of the body (forward-left-up) in the ENU display frame, from NED roll/pitch/yaw.

    R_enu_flu = T R_ned_frd(yaw, pitch, roll) B with T the NED->ENU swap and B = diag(1, -1, -1), which equals
    the ZYX rotation with yaw' = pi/2 - yaw, pitch' = -pitch, roll' = roll (REP 103).
    """
    hy = 0.5 * (0.5 * math.pi - yaw_rad)
    hp = -0.5 * pitch_rad
    hr = 0.5 * roll_rad
    cy, sy = math.cos(hy), math.sin(hy)
    cp, sp = math.cos(hp), math.sin(hp)
    cr, sr = math.cos(hr), math.sin(hr)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def _float(row: dict[str, Any], name: str, vehicle: str) -> float:
    try:
        value = row[name]
    except KeyError:
        raise ValueError(
            f"log_sample: vehicle {vehicle!r}: row has no field {name!r}; pass the timeseries.csv fields"
        ) from None
    if value is None or value == "":
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"log_sample: vehicle {vehicle!r}: field {name}={value!r} is not a number") from None


class _Buffer:
    """Columns of one vehicle since the last flush (plain lists: cheap appends on the control loop)."""

    __slots__ = (
        "t",
        "cross_track",
        "gamma",
        "eps",
        "v_corr",
        "speed_ref",
        "speed",
        "altitude",
        "eps_belief",
        "eps_true",
        "pose_t",
        "pose_xyz",
        "pose_q",
        "trail",
    )

    def __init__(self) -> None:
        self.t: list[float] = []
        self.cross_track: list[float] = []
        self.gamma: list[float] = []
        self.eps: list[float] = []
        self.v_corr: list[float] = []
        self.speed_ref: list[float] = []
        self.speed: list[float] = []
        self.altitude: list[float] = []
        self.eps_belief: list[float] = []
        self.eps_true: list[float] = []
        self.pose_t: list[float] = []
        self.pose_xyz: list[tuple[float, float, float]] = []
        self.pose_q: list[tuple[float, float, float, float]] = []
        self.trail: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = []

    def extend(self, other: _Buffer) -> None:
        for name in self.__slots__:
            getattr(self, name).extend(getattr(other, name))


class RunRecorder:
    """Records one run to ``out_dir/run.rrd`` (one recording id, application ``coopsim``).

    ``viewer``: ``None`` file only; ``"spawn"`` also spawns the native viewer on ``viewer_port``; ``"web"``
    also starts ``rerun --serve-web --bind 127.0.0.1`` (gRPC proxy on ``viewer_port``, web viewer on
    ``web_port``; stopped by ``close()``) and prints the browser URL; a ``rerun+http://host:port/proxy`` URL
    also streams to that viewer or server.

    ``pose_rate_hz``: poses and trail points per second of sim time (scalars keep every sample).
    ``recording_id``: default ``<mission>-<random>``; give the same id to several recorders (processes) to
    make one recording. ``flush_period_s``: sim time per batch written to the file; ``live_latency_s``: wall
    time per batch sent to a live viewer. ``print_fn`` receives the web viewer's URL.
    Not thread-safe: call ``log_*`` from one thread (the run loop's).
    """

    def __init__(
        self,
        out_dir: Path,
        mission: str,
        vehicles: dict[str, str],
        *,
        viewer: str | None = None,
        pose_rate_hz: float = 10.0,
        recording_id: str | None = None,
        flush_period_s: float = 30.0,
        live_latency_s: float = 0.5,
        viewer_port: int = 9876,
        web_port: int = 9090,
        print_fn: Callable[[str], None] = print,
    ) -> None:
        if not vehicles:
            raise ValueError("RunRecorder: vehicles is empty; pass {vehicle id: vehicle class}")
        for vid, vclass in vehicles.items():
            if vclass not in VEHICLE_CLASSES:
                raise ValueError(
                    f"RunRecorder: vehicles[{vid!r}]={vclass!r}; use one of {', '.join(VEHICLE_CLASSES)}"
                )
        if not (isinstance(pose_rate_hz, int | float) and pose_rate_hz > 0 and math.isfinite(pose_rate_hz)):
            raise ValueError(
                f"RunRecorder: pose_rate_hz={pose_rate_hz!r}; use a positive rate in Hz, e.g. 10.0"
            )
        if viewer is not None and viewer not in VIEWER_MODES and not viewer.startswith(URL_SCHEMES):
            raise ValueError(
                f"RunRecorder: viewer={viewer!r}; use None, 'spawn', 'web' or a URL like "
                "rerun+http://127.0.0.1:9876/proxy"
            )
        if not flush_period_s > 0:
            raise ValueError(
                f"RunRecorder: flush_period_s={flush_period_s!r}; use a positive sim-time period [s]"
            )
        if not live_latency_s > 0:
            raise ValueError(
                f"RunRecorder: live_latency_s={live_latency_s!r}; use a positive wall-time period [s]"
            )

        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.rrd_path = self.out_dir / RECORDING_RRD
        self.mission = mission
        self.vehicles = dict(vehicles)
        self._flying = {vid: vehicle_profile(vclass).flies for vid, vclass in self.vehicles.items()}
        self.pose_rate_hz = float(pose_rate_hz)
        self.flush_period_s = float(flush_period_s)
        # Sim-time batches keep file-only recordings deterministic; a live view also needs a wall-clock bound
        # (a lockstep run can pass 30 s of sim time in a second, a real-time run takes 30 s).
        self.live_latency_s = float(live_latency_s) if viewer is not None else math.inf
        self._next_flush_wall = time.monotonic() + self.live_latency_s
        self.recording_id = recording_id or f"{mission}-{uuid.uuid4().hex[:12]}"
        self.viewer = viewer
        self.viewer_url: str | None = None
        self.web_url: str | None = None
        self.viewer_port = int(viewer_port)
        self.web_port = int(web_port)
        self._server: subprocess.Popen | None = None
        self._print = print_fn
        self._colours = vehicle_colours(list(self.vehicles))
        self._buffers = {vid: _Buffer() for vid in self.vehicles}
        self._spread_t: list[float] = []  # the fleet's true spread, one value per frame
        # Safety: each pair's true separation and each vehicle's filter deviation, since the last flush.
        self._separation: dict[str, tuple[list[float], list[float]]] = {}
        self._safety_dev: dict[str, tuple[list[float], list[float]]] = {}
        self._truth: dict[str, tuple[list[float], list[float]]] = {}  # "<id>/<quantity>" -> series
        self._file_safety: dict[str, dict[str, tuple[list[float], list[float]]]] = {}  # worker's, to the file
        self._spread: list[float] = []
        self._pose_index: dict[str, int] = {}
        self._t0: dict[str, float] = {}
        self._last_xyz: dict[str, tuple[float, float, float]] = {}
        self._next_flush_t: float | None = None
        self._closed = False
        self._error: BaseException | None = None

        # Worker side: samples already sent live but not yet to the file.
        self._file_batch = {vid: _Buffer() for vid in self.vehicles}
        self._file_spread: tuple[list[float], list[float]] = ([], [])

        self.blueprint = self._blueprint()
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
        self.rec.set_log_time_enabled(False)
        self.rec.set_sinks(rr.FileSink(str(self.rrd_path)), default_blueprint=self.blueprint)
        self.live: rr.RecordingStream | None = None
        if viewer is not None:
            self.live = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
            self.live.set_log_time_enabled(False)
            try:
                self._open_live_sink()
            except BaseException:
                self.rec.disconnect()
                self._stop_server()
                raise
        self._streams = [self.rec] if self.live is None else [self.rec, self.live]

        self._jobs: queue.SimpleQueue[Callable[[], None] | None] = queue.SimpleQueue()
        self._worker = threading.Thread(target=self._work, name="rerun-recorder", daemon=True)
        self._worker.start()
        self._submit(self._log_static)

    # ------------------------------------------------------------------------------------------ sinks

    def _open_live_sink(self) -> None:
        """The live stream: same recording id as the file, so the viewer shows one recording."""
        assert self.live is not None
        if self.viewer == "spawn":
            self.live.spawn(port=self.viewer_port, connect=False, default_blueprint=self.blueprint)
            url = f"rerun+http://127.0.0.1:{self.viewer_port}/proxy"
        elif self.viewer == "web":
            url = self._start_web_server()
        else:
            url = str(self.viewer)
        self.viewer_url = url
        self.live.set_sinks(rr.GrpcSink(url), default_blueprint=self.blueprint)

    def _start_web_server(self) -> str:
        """``rerun --serve-web`` bound to 127.0.0.1 (the SDK's serve_web_viewer binds 0.0.0.0)."""
        import rerun_cli

        binary = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
        args = [
            binary,
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(self.viewer_port),
            "--web-viewer-port",
            str(self.web_port),
            "--server-memory-limit",
            "512MiB",
        ]
        self._server = subprocess.Popen(
            args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
        )
        deadline = time.monotonic() + _SERVER_START_TIMEOUT_S
        while True:
            if self._server.poll() is not None:
                raise RuntimeError(
                    f"RunRecorder: `{' '.join(args)}` exited with {self._server.returncode}; "
                    f"is port {self.viewer_port} or {self.web_port} in use? pass viewer_port=/web_port="
                )
            if all(_port_open(p) for p in (self.viewer_port, self.web_port)):
                break
            if time.monotonic() > deadline:
                self._stop_server()
                raise RuntimeError(
                    f"RunRecorder: rerun web server not listening after {_SERVER_START_TIMEOUT_S} s"
                )
            time.sleep(0.05)
        grpc_url = f"rerun+http://127.0.0.1:{self.viewer_port}/proxy"
        self.web_url = f"http://127.0.0.1:{self.web_port}/?url={quote(grpc_url, safe='')}"
        self._print(f"Rerun web viewer: {self.web_url}")
        return grpc_url

    def _stop_server(self) -> None:
        proc, self._server = self._server, None
        if proc is None or proc.poll() is not None:
            return
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5.0)

    # ------------------------------------------------------------------------------------- blueprint

    def _blueprint(self) -> rrb.Blueprint:
        whole_run = rrb.VisibleTimeRange(
            TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
        )
        # Without an explicit x range the 0.41 web viewer opened each plot on a ~50 s window around the
        # cursor, so a file opened at the end of the run showed only its last seconds: show the whole run.
        everything = rrb.TimeRangeBoundary.infinite()
        run_axis = rrb.TimeAxis(view_range=rrb.TimeRange(start=everything, end=everything))

        def plot(name: str, origin: str) -> rrb.TimeSeriesView:
            return rrb.TimeSeriesView(
                name=name, origin=origin, axis_x=run_axis, plot_legend=rrb.Corner2D.RightBottom
            )

        series = [
            plot("Cross-track error [m]", "/metrics/cross_track_m"),
            plot("Coordination state gamma [-]", "/metrics/gamma"),
            plot("Coordination error eps [s]: belief (light) vs truth", "/metrics/eps_s"),
            plot("True progress spread [s]", "/metrics/spread_true_s"),
            plot("Correction speed v_corr [m/s]", "/metrics/v_corr_mps"),
            plot("Speed: reference vs measured [m/s]", "/metrics/speed_mps"),
            plot("True separation per pair [m]", "/metrics/separation_m"),
            plot("Safety filter: change of the velocity [m/s]", "/metrics/safety_dev_mps"),
        ]
        flying = [vclass for vid, vclass in self.vehicles.items() if self._flying[vid]]
        if flying:
            title = nouns(flying)
            series.append(plot(f"{title[:1].upper()}{title[1:]} altitude [m]", "/metrics/altitude_m"))
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(
                    rrb.Spatial3DView(
                        name="World (x east, y north, z up) [m]", origin="/world", time_ranges=[whole_run]
                    ),
                    rrb.TextLogView(name="Events", origin="/events"),
                    row_shares=[3, 1],
                ),
                rrb.Vertical(*series),
                column_shares=[3, 2],
            ),
            # Side panels collapsed and a compact time panel: the five plots need the height for their
            # legends (4 vehicles); every panel can be opened from the viewer's top bar.
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed"),
        )

    # --------------------------------------------------------------------------------------- worker

    def _submit(self, job: Callable[[], None]) -> None:
        if self._closed:
            raise RuntimeError("RunRecorder: already closed; create a new recorder for a new run")
        if self._error is not None:
            raise RuntimeError(
                f"RunRecorder: logging to {self.rrd_path} failed: {self._error!r}"
            ) from self._error
        self._jobs.put(job)

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is not None:
                continue
            try:
                job()
            except BaseException as exc:  # re-raised by close() on the caller's thread
                self._error = exc

    # ---------------------------------------------------------------------------------- static data

    def _log_static(self, scale_m: float = 0.0) -> None:
        for rec in self._streams:
            self._log_static_to(rec, scale_m)

    def _log_static_to(self, rec: rr.RecordingStream, scale_m: float) -> None:
        rec.send_recording_name(f"{self.mission} ({self.recording_id})")
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        arrow_m = max(_MIN_ARROW_M, scale_m / 25.0)
        for vid, vclass in self.vehicles.items():
            rgb = self._colours[vid]
            base = f"world/vehicles/{vid}"
            rec.log(
                f"{base}/pose/hull",
                rr.Boxes3D(
                    half_sizes=[vehicle_profile(vclass).hull_half_sizes_m], colors=[rgb], fill_mode="solid"
                ),
                static=True,
            )
            rec.log(
                f"{base}/pose/heading",
                rr.Arrows3D(vectors=[(arrow_m, 0.0, 0.0)], colors=[rgb], radii=[arrow_m / 40.0]),
                static=True,
            )
            rec.log(
                f"{base}/pose/label",
                rr.Points3D(
                    [(0.0, 0.0, 0.0)],
                    radii=[arrow_m / 20.0],
                    colors=[rgb],
                    labels=[f"{vid} ({vclass})"],
                    show_labels=True,
                ),
                static=True,
            )
            # Trail: full colour, 3x as wide as the light planned path, in screen points (visible at any zoom;
            # with centimetre tracking errors the two coincide). Static colour and radius only: a static
            # `strips` (even empty) shadows the temporal segments and the viewer draws no trail at all.
            trail_style = rr.LineStrips3D.from_fields(colors=[rgb], radii=[TRAIL_RADIUS_UI])
            rec.log(f"{base}/trail", trail_style, static=True)
            light = _light(rgb)
            for prefix in ("metrics/cross_track_m", "metrics/gamma", "metrics/eps", "metrics/v_corr_mps"):
                rec.log(
                    f"{prefix}/{vid}", rr.SeriesLines(colors=[rgb], names=[vid], widths=[1.5]), static=True
                )
            rec.log(
                f"metrics/eps_s/{vid}/belief",
                rr.SeriesLines(colors=[light], names=[f"{vid} belief"], widths=[1.0]),
                static=True,
            )
            rec.log(
                f"metrics/eps_s/{vid}/truth",
                rr.SeriesLines(colors=[rgb], names=[f"{vid} truth"], widths=[1.5]),
                static=True,
            )
            rec.log(
                f"metrics/speed_mps/{vid}/ref",
                rr.SeriesLines(colors=[light], names=[f"{vid} ref"], widths=[1.0]),
                static=True,
            )
            rec.log(
                f"metrics/speed_mps/{vid}/measured",
                rr.SeriesLines(colors=[rgb], names=[f"{vid} measured"], widths=[1.5]),
                static=True,
            )
            if self._flying[vid]:
                rec.log(
                    f"metrics/altitude_m/{vid}",
                    rr.SeriesLines(colors=[rgb], names=[vid], widths=[1.5]),
                    static=True,
                )

        rec.log(
            "metrics/spread_true_s",
            rr.SeriesLines(colors=[(60, 60, 60)], names=["true spread"], widths=[1.5]),
            static=True,
        )

    def log_frame(self, t_s: float, spread_true_s: float) -> None:
        """The fleet's true progress spread in one frame (buffered with the samples)."""
        self._spread_t.append(float(t_s))
        self._spread.append(float(spread_true_s))

    def log_separation(self, t_s: float, separations_m: dict[str, float]) -> None:
        """The true separation of every pair in scope this frame (``"a-b"`` -> m; buffered)."""
        t = float(t_s)
        for pair, d in separations_m.items():
            ts, ds = self._separation.setdefault(pair, ([], []))
            ts.append(t)
            ds.append(float(d))

    def log_truth(self, t_s: float, vehicle: str, row: dict[str, Any]) -> None:
        """The simulator's truth for one vehicle in one frame (``row`` holds the truth.csv fields):
        ``/metrics/truth/<id>/<quantity>`` beside the estimate's ``/metrics/cross_track_m/<id>``; buffered."""
        t = float(t_s)
        for name in TRUTH_SERIES:
            ts, vs = self._truth.setdefault(f"{vehicle}/{name}", ([], []))
            ts.append(t)
            vs.append(_float(row, name, vehicle))

    def log_paths(self, paths: dict[str, list[tuple[float, float, float]]]) -> None:
        """Planned path polyline per vehicle, NED points ``(north_m, east_m, down_m)`` (static)."""
        strips: dict[str, list[tuple[float, float, float]]] = {}
        extent = 0.0
        for vid, points in paths.items():
            if vid not in self.vehicles:
                raise ValueError(
                    f"log_paths: unknown vehicle {vid!r}; known: {sorted(self.vehicles, key=natural_key)}"
                )
            try:
                enu = [(float(p[1]), float(p[0]), -float(p[2])) for p in points]
            except (TypeError, IndexError, ValueError):
                raise ValueError(
                    f"log_paths: vehicle {vid!r}: each point must be (north_m, east_m, down_m)"
                ) from None
            strips[vid] = enu
            if enu:
                xs, ys = [p[0] for p in enu], [p[1] for p in enu]
                extent = max(extent, max(xs) - min(xs), max(ys) - min(ys))

        light = {vid: _light(self._colours[vid]) for vid in strips}

        def job() -> None:
            self._log_static(scale_m=extent)  # marker sizes follow the scene's size
            for vid, enu in strips.items():
                for rec in self._streams:
                    rec.log(
                        f"world/vehicles/{vid}/path",
                        # No label: a path label sits mid-path on top of the vehicles' own labels.
                        rr.LineStrips3D([enu], colors=[light[vid]], radii=[PATH_RADIUS_UI]),
                        static=True,
                    )

        self._submit(job)

    # --------------------------------------------------------------------------------------- samples

    def log_sample(self, t_s: float, vehicle: str, row: dict[str, Any]) -> None:
        """One guidance period of one vehicle (``row`` holds the timeseries.csv fields); buffered."""
        buf = self._buffers.get(vehicle)
        if buf is None:
            raise ValueError(
                f"log_sample: unknown vehicle {vehicle!r}; known: {sorted(self.vehicles, key=natural_key)}"
            )
        t = float(t_s)
        # Parse the whole row before touching the buffers, so a bad row leaves them consistent.
        down = _float(row, "down_m", vehicle)
        values = (
            _float(row, "cross_track_m", vehicle),
            _float(row, "gamma", vehicle),
            _float(row, "eps", vehicle),
            _float(row, "v_corr_mps", vehicle),
            _float(row, "speed_ref_mps", vehicle),
            _float(row, "speed_mps", vehicle),
            # Truth and belief (rows written before issue 10 have neither: NaN, not an error).
            _float(row, "eps_belief_s", vehicle) if "eps_belief_s" in row else math.nan,
            _float(row, "eps_true_s", vehicle) if "eps_true_s" in row else math.nan,
        )
        # Pose decimation: keep the first sample in each 1/pose_rate_hz slot counted from the first sample.
        t0 = self._t0.get(vehicle, t)
        slot = math.floor((t - t0) * self.pose_rate_hz + 1e-6)
        pose = None
        if slot > self._pose_index.get(vehicle, -1):
            xyz = (_float(row, "east_m", vehicle), _float(row, "north_m", vehicle), -down)
            q = enu_flu_quaternion_xyzw(
                _float(row, "roll_rad", vehicle),
                _float(row, "pitch_rad", vehicle),
                _float(row, "yaw_rad", vehicle),
            )
            pose = (xyz, q)

        self._t0.setdefault(vehicle, t)
        if "safety_dev_mps" in row:
            ts, ds = self._safety_dev.setdefault(vehicle, ([], []))
            ts.append(t)
            ds.append(_float(row, "safety_dev_mps", vehicle))
        buf.t.append(t)
        buf.cross_track.append(values[0])
        buf.gamma.append(values[1])
        buf.eps.append(values[2])
        buf.v_corr.append(values[3])
        buf.speed_ref.append(values[4])
        buf.speed.append(values[5])
        buf.eps_belief.append(values[6])
        buf.eps_true.append(values[7])
        buf.altitude.append(-down)
        if pose is not None:
            xyz, q = pose
            self._pose_index[vehicle] = slot
            buf.pose_t.append(t)
            buf.pose_xyz.append(xyz)
            buf.pose_q.append(q)
            buf.trail.append((self._last_xyz.get(vehicle, xyz), xyz))
            self._last_xyz[vehicle] = xyz

        if self._next_flush_t is None:
            self._next_flush_t = t + self.flush_period_s
        elif t >= self._next_flush_t:
            self._next_flush_t = t + self.flush_period_s
            self._next_flush_wall = time.monotonic() + self.live_latency_s
            self.flush_samples(to_file=True)
        elif self.live is not None and time.monotonic() >= self._next_flush_wall:
            self._next_flush_wall = time.monotonic() + self.live_latency_s
            self.flush_samples(to_file=False)

    def flush_samples(self, to_file: bool = True) -> None:
        """Hand the buffered samples to the worker (log_sample calls it).

        The live stream gets every batch at once; the file gets them gathered up to each sim-time flush
        (``to_file``), so run.rrd holds the same chunks whatever the viewer (big chunks: small file, cheap).
        """
        batches = [(vid, buf) for vid, buf in self._buffers.items() if buf.t]
        for vid, _ in batches:
            self._buffers[vid] = _Buffer()
        spread = (self._spread_t, self._spread)
        self._spread_t, self._spread = [], []
        safety = {"separation_m": self._separation, "safety_dev_mps": self._safety_dev, "truth": self._truth}
        self._separation, self._safety_dev, self._truth = {}, {}, {}
        if any(safety.values()) or to_file:
            self._submit(lambda: self._send_safety(safety, to_file))
        if batches or to_file or spread[0]:
            self._submit(lambda: self._send_batches(batches, to_file, spread))

    def _send_batches(
        self, batches: list[tuple[str, _Buffer]], to_file: bool, spread: tuple[list[float], list[float]]
    ) -> None:
        if self.live is not None and (batches or spread[0]):
            self._send(self.live, batches, spread)
        for vid, b in batches:
            self._file_batch[vid].extend(b)
        self._file_spread[0].extend(spread[0])
        self._file_spread[1].extend(spread[1])
        if to_file:
            pending = [(vid, b) for vid, b in self._file_batch.items() if b.t]
            self._file_batch = {vid: _Buffer() for vid in self.vehicles}
            file_spread, self._file_spread = self._file_spread, ([], [])
            self._send(self.rec, pending, file_spread)

    def _send_safety(
        self, safety: dict[str, dict[str, tuple[list[float], list[float]]]], to_file: bool
    ) -> None:
        """The safety series: to the live stream at once, to the file gathered up to each sim-time flush
        (as the samples: the same chunks in run.rrd whatever the viewer)."""
        if self.live is not None:
            self._send_series(self.live, safety)
        for name, series in safety.items():
            for key, (ts, values) in series.items():
                t0, v0 = self._file_safety.setdefault(name, {}).setdefault(key, ([], []))
                t0.extend(ts)
                v0.extend(values)
        if to_file:
            pending, self._file_safety = self._file_safety, {}
            self._send_series(self.rec, pending)

    @staticmethod
    def _send_series(
        rec: rr.RecordingStream, safety: dict[str, dict[str, tuple[list[float], list[float]]]]
    ) -> None:
        for name, series in safety.items():
            for key, (ts, values) in series.items():
                if ts:
                    rec.send_columns(
                        f"metrics/{name}/{key}",
                        indexes=[rr.TimeColumn(TIMELINE, duration=_sim_time_ns(ts))],
                        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
                        strict=True,
                    )

    def _send(
        self,
        rec: rr.RecordingStream,
        batches: list[tuple[str, _Buffer]],
        spread: tuple[list[float], list[float]] = ([], []),
    ) -> None:
        # Lists become arrays here, on the worker: send_columns converts ndarrays ~8x faster than lists.
        send = functools.partial(rec.send_columns, strict=True)  # errors raise, not warn
        f64 = np.float64
        if spread[0]:
            send(
                "metrics/spread_true_s",
                indexes=[rr.TimeColumn(TIMELINE, duration=_sim_time_ns(spread[0]))],
                columns=rr.Scalars.columns(scalars=np.asarray(spread[1], dtype=f64)),
            )
        for vid, b in batches:
            times = [rr.TimeColumn(TIMELINE, duration=_sim_time_ns(b.t))]
            for path, values in (
                (f"metrics/cross_track_m/{vid}", b.cross_track),
                (f"metrics/gamma/{vid}", b.gamma),
                (f"metrics/eps/{vid}", b.eps),
                (f"metrics/v_corr_mps/{vid}", b.v_corr),
                (f"metrics/speed_mps/{vid}/ref", b.speed_ref),
                (f"metrics/speed_mps/{vid}/measured", b.speed),
                (f"metrics/eps_s/{vid}/belief", b.eps_belief),
                (f"metrics/eps_s/{vid}/truth", b.eps_true),
            ):
                send(path, indexes=times, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=f64)))
            if self._flying[vid]:
                altitude = np.asarray(b.altitude, dtype=f64)
                send(f"metrics/altitude_m/{vid}", indexes=times, columns=rr.Scalars.columns(scalars=altitude))
            if b.pose_t:
                n = len(b.pose_t)
                pose_times = [rr.TimeColumn(TIMELINE, duration=_sim_time_ns(b.pose_t))]
                send(
                    f"world/vehicles/{vid}/pose",
                    indexes=pose_times,
                    columns=rr.Transform3D.columns(
                        translation=np.asarray(b.pose_xyz, dtype=np.float32).reshape(n, 3),
                        quaternion=np.asarray(b.pose_q, dtype=np.float32).reshape(n, 4),
                    ),
                )
                strips = np.asarray(b.trail, dtype=np.float32).reshape(n, 2, 3)  # one 2-point strip per pose
                send(
                    f"world/vehicles/{vid}/trail",
                    indexes=pose_times,
                    columns=rr.LineStrips3D.columns(strips=strips).partition(np.ones(n, dtype=np.int32)),
                )

    # ---------------------------------------------------------------------------------------- events

    def log_event(self, t_s: float, vehicle: str | None, kind: str, text: str) -> None:
        """A run event (mode change, vehicle lost, segment done ...) on the text log at ``t_s``."""
        if vehicle is not None and vehicle != "" and vehicle not in self.vehicles:
            raise ValueError(
                f"log_event: unknown vehicle {vehicle!r}; known: {sorted(self.vehicles, key=natural_key)}"
                " (or None for a run-wide event)"
            )
        lowered = kind.lower()
        level = (
            "ERROR"
            if any(w in lowered for w in ("error", "fail", "crash", "collision"))
            else "WARN"
            if any(w in lowered for w in ("lost", "drop", "timeout", "warn", "abort", "separation"))
            else "INFO"
        )
        who = f"[{vehicle}] " if vehicle else ""
        line = f"{who}{kind}: {text}"
        t = float(t_s)

        def job() -> None:
            for rec in self._streams:
                rec.send_columns(
                    "events",
                    indexes=[rr.TimeColumn(TIMELINE, duration=_sim_time_ns([t]))],
                    columns=rr.TextLog.columns(text=[line], level=[level]),
                    strict=True,
                )

        self._submit(job)

    # ----------------------------------------------------------------------------------------- close

    def close(self) -> None:
        """Send what is buffered, finish ``run.rrd`` (footer) and stop a web server started here."""
        if self._closed:
            return
        try:
            self.flush_samples(to_file=True)
        finally:
            self._closed = True
            self._jobs.put(None)
            self._worker.join()
            try:
                for rec in self._streams:
                    rec.disconnect()  # flushes, and writes the file's footer
            finally:
                self._stop_server()
        if self._error is not None:
            raise RuntimeError(
                f"RunRecorder: logging to {self.rrd_path} failed: {self._error!r}"
            ) from self._error

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _light(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """The vehicle's colour mixed 55 % toward white: references (planned path, speed ref)."""
    return tuple(int(c + 0.55 * (255 - c)) for c in rgb)  # type: ignore[return-value]


def _sim_time_ns(times_s: list[float]) -> np.ndarray:
    """Seconds -> timedelta64[ns], rounded (the SDK truncates float arrays: 4.1 s -> 4.099999999 s)."""
    return np.rint(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _port_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0
