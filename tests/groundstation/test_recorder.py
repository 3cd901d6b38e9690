"""RunRecorder: record a synthetic run, read run.rrd back with rerun.chunk.RrdReader and compare with the CSV.

Budget: the recorder tests together take ~10 s here (two short rerun CLI servers included). No viewer is
started: the "web" test runs ``rerun --serve-web`` (headless gRPC proxy + static web server) and the URL test
streams to ``rerun --serve-grpc --save`` (a headless aggregator).
"""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import time
import urllib.request
import warnings
from collections import defaultdict
from pathlib import Path

import pyarrow as pa
import pytest

from groundstation.outputs.recorder import RunRecorder, enu_flu_quaternion_xyzw
from tests.groundstation import synthetic_run
from tests.support import free_port

POSE_RATE_HZ = 2.0


def _wait_port(port: int, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise AssertionError(f"nothing listening on 127.0.0.1:{port} after {timeout_s} s")


def _csv_rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "timeseries.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _record(run_dir: Path, out_dir: Path, **kwargs) -> RunRecorder:
    """Replay a run directory through a recorder (as the run loop would, sample by sample)."""
    rows = _csv_rows(run_dir)
    events = list(csv.DictReader((run_dir / "events.csv").open(newline="")))
    import json

    paths = json.loads((run_dir / "paths.json").read_text())
    last_vehicle = list(synthetic_run.VEHICLES)[-1]
    with RunRecorder(out_dir, synthetic_run.MISSION, synthetic_run.VEHICLES, **kwargs) as rec:
        rec.log_paths(paths)
        k = 0
        for row in rows:
            t = float(row["t_s"])
            while k < len(events) and float(events[k]["t_s"]) <= t:
                e = events[k]
                rec.log_event(float(e["t_s"]), e["vehicle"] or None, e["kind"], e["text"])
                k += 1
            rec.log_sample(t, row["vehicle"], row)
            if row["vehicle"] == last_vehicle:  # the fleet's truth, once per frame as the writer logs it
                rec.log_frame(t, float(row["spread_true_s"]))
    return rec


def _read(rrd: Path):
    """{entity path: [(record batch, is_static)]} and the reader's recordings."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(rrd))
    store = reader.store()  # needs the footer: fails if close() did not finish the file
    chunks = defaultdict(list)
    for chunk in store.stream():
        chunks[chunk.entity_path].append((chunk.to_record_batch(), chunk.is_static))
    return chunks, reader


def _temporal(chunks, entity: str, column: str) -> list[tuple[float, object]]:
    """(sim_time_s, value) rows of one temporal component column, sorted by time."""
    out = []
    for rb, static in chunks[entity]:
        if static or column not in rb.schema.names:
            continue
        times = [ns / 1e9 for ns in rb.column("sim_time").cast(pa.int64()).to_pylist()]
        values = rb.column(column).to_pylist()
        out.extend(zip(times, values, strict=True))
    out.sort(key=lambda tv: tv[0])
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    run_dir = synthetic_run.write_run(tmp_path_factory.mktemp("run"))
    rec = _record(run_dir, run_dir, pose_rate_hz=POSE_RATE_HZ, recording_id="test-run-1")
    chunks, reader = _read(run_dir / "run.rrd")
    return run_dir, rec, chunks, reader


def test_one_recording_with_blueprint_and_z_up_world(recorded):
    run_dir, rec, chunks, reader = recorded
    recs = reader.recordings()
    assert [(r.application_id, r.recording_id) for r in recs] == [("coopsim", "test-run-1")]
    assert len(reader.blueprints()) == 1
    ((rb, static),) = chunks["/world"]
    assert static and "ViewCoordinates:xyz" in rb.schema.names
    # RIGHT_HAND_Z_UP = (Right, Forward, Up) = codes (3, 5, 1) in rerun's ViewDir enum (Up=1 ... Back=6)
    assert rb.column("ViewCoordinates:xyz").to_pylist()[-1] == [[3, 5, 1]]


def test_entity_paths_exist(recorded):
    _, _, chunks, _ = recorded
    for vid, vclass in synthetic_run.VEHICLES.items():
        for suffix in ("path", "pose", "pose/hull", "pose/heading", "pose/label", "trail"):
            assert f"/world/vehicles/{vid}/{suffix}" in chunks, suffix
        for m in (
            "cross_track_m",
            "gamma",
            "eps",
            "v_corr_mps",
            "speed_mps/{}/ref",
            "speed_mps/{}/measured",
            "eps_s/{}/belief",
            "eps_s/{}/truth",
        ):
            name = f"/metrics/{m.format(vid)}" if "{}" in m else f"/metrics/{m}/{vid}"
            assert name in chunks, name
        assert (f"/metrics/altitude_m/{vid}" in chunks) == (vclass == "quad")
    assert "/events" in chunks
    assert "/metrics/spread_true_s" in chunks


def test_truth_beside_belief_equals_csv(recorded):
    """Issue 10: the coordination error the agent believed and the true one, side by side, and the fleet's
    true spread, exactly the timeseries.csv numbers (float64 end to end)."""
    run_dir, _, chunks, _ = recorded
    rows = _csv_rows(run_dir)
    for vid in synthetic_run.VEHICLES:
        mine = [r for r in rows if r["vehicle"] == vid]
        for entity, field in (("belief", "eps_belief_s"), ("truth", "eps_true_s")):
            got = _temporal(chunks, f"/metrics/eps_s/{vid}/{entity}", "Scalars:scalars")
            assert [v for _t, v in got] == [[float(r[field])] for r in mine]
    spread = _temporal(chunks, "/metrics/spread_true_s", "Scalars:scalars")
    first = [r for r in rows if r["vehicle"] == next(iter(synthetic_run.VEHICLES))]
    assert len(spread) == len(first) == 600
    assert [v for _t, v in spread] == [[float(r["spread_true_s"])] for r in first]


def test_sim_time_spans_run_and_scalars_equal_csv(recorded):
    run_dir, _, chunks, _ = recorded
    rows = _csv_rows(run_dir)
    for vid in synthetic_run.VEHICLES:
        mine = [r for r in rows if r["vehicle"] == vid]
        for entity, field in (
            ("cross_track_m", "cross_track_m"),
            ("gamma", "gamma"),
            ("v_corr_mps", "v_corr_mps"),
        ):
            got = _temporal(chunks, f"/metrics/{entity}/{vid}", "Scalars:scalars")
            assert len(got) == len(mine) == 600
            assert got[0][0] == pytest.approx(0.0, abs=1e-9)
            assert got[-1][0] == pytest.approx(59.9, abs=1e-6)  # 60 s at 10 Hz
            for (t, v), r in zip(got, mine, strict=True):
                assert t == float(r["t_s"])  # exact to the nanosecond (rounded, not truncated)
                assert v == [float(r[field])]  # float64 end to end: exact
        ref = _temporal(chunks, f"/metrics/speed_mps/{vid}/ref", "Scalars:scalars")
        meas = _temporal(chunks, f"/metrics/speed_mps/{vid}/measured", "Scalars:scalars")
        assert [v[0] for _, v in ref] == [float(r["speed_ref_mps"]) for r in mine]
        assert [v[0] for _, v in meas] == [float(r["speed_mps"]) for r in mine]
    alt = _temporal(chunks, "/metrics/altitude_m/quad1", "Scalars:scalars")
    quad = [r for r in rows if r["vehicle"] == "quad1"]
    assert [v[0] for _, v in alt] == [-float(r["down_m"]) for r in quad]
    assert all(9.7 < v[0] < 10.3 for _, v in alt)  # the quad flies at 10 m +- 0.2 m


def test_poses_decimated_and_in_enu(recorded):
    run_dir, _, chunks, _ = recorded
    rows = _csv_rows(run_dir)
    for vid in synthetic_run.VEHICLES:
        poses = _temporal(chunks, f"/world/vehicles/{vid}/pose", "Transform3D:translation")
        # 60 s of samples at 10 Hz decimated to 2 Hz: one pose per 0.5 s slot
        assert len(poses) == int(synthetic_run.DURATION_S * POSE_RATE_HZ) == 120
        assert [t for t, _ in poses] == pytest.approx([k / POSE_RATE_HZ for k in range(120)], abs=1e-6)
        by_t = {round(float(r["t_s"]), 3): r for r in rows if r["vehicle"] == vid}
        for t, xyz in poses:
            r = by_t[round(t, 3)]
            # logged as (east, north, altitude) in float32
            assert xyz[0] == pytest.approx(
                [float(r["east_m"]), float(r["north_m"]), -float(r["down_m"])], abs=1e-4
            )
        trail = _temporal(chunks, f"/world/vehicles/{vid}/trail", "LineStrips3D:strips")
        assert len(trail) == 120
        # consecutive trail segments join up: each starts where the previous ended
        for (_, prev), (_, cur) in zip(trail, trail[1:], strict=False):
            assert cur[0][0] == pytest.approx(prev[0][1], abs=1e-6)


def test_path_strips_match_paths_json(recorded):
    import json

    run_dir, _, chunks, _ = recorded
    paths = json.loads((run_dir / "paths.json").read_text())
    for vid, pts in paths.items():
        ((rb, static),) = chunks[f"/world/vehicles/{vid}/path"]
        assert static
        strip = rb.column("LineStrips3D:strips").to_pylist()[0][0]
        assert len(strip) == len(pts)
        for (x, y, z), (n, e, d) in zip(strip, pts, strict=True):
            assert (x, y, z) == pytest.approx((e, n, -d), abs=1e-4)


def test_events_on_text_log(recorded):
    run_dir, _, chunks, _ = recorded
    events = list(csv.DictReader((run_dir / "events.csv").open(newline="")))
    got = _temporal(chunks, "/events", "TextLog:text")
    assert len(got) == len(events) == 6
    assert [t for t, _ in got] == pytest.approx([float(e["t_s"]) for e in events])
    texts = [v[0] if isinstance(v, list) else v for _, v in got]
    assert "[quad1] lost: no heartbeat for 1.5 s, then back" in texts
    levels = [v[0] if isinstance(v, list) else v for _, v in _temporal(chunks, "/events", "TextLog:level")]
    assert levels.count("WARN") == 1 and levels.count("INFO") == 5


def test_attitude_quaternion_matches_frame_change():
    """R_enu_flu = T R_ned_frd B, checked on the rotation matrix, plus two headings by hand."""

    def mat_from_q(x, y, z, w):
        return [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]

    def mul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

    def r_ned(roll, pitch, yaw):  # ZYX, body FRD in NED
        cr, sr, cp, sp, cy, sy = (
            math.cos(roll),
            math.sin(roll),
            math.cos(pitch),
            math.sin(pitch),
            math.cos(yaw),
            math.sin(yaw),
        )
        rz = [[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]
        ry = [[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]
        rx = [[1, 0, 0], [0, cr, -sr], [0, sr, cr]]
        return mul(rz, mul(ry, rx))

    swap = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    flip = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    for roll, pitch, yaw in [(0.1, -0.2, 0.3), (-0.5, 0.4, 2.5), (0.0, 0.0, -3.0), (1.0, -1.2, 1.7)]:
        expected = mul(swap, mul(r_ned(roll, pitch, yaw), flip))
        got = mat_from_q(*enu_flu_quaternion_xyzw(roll, pitch, yaw))
        for i in range(3):
            assert got[i] == pytest.approx(expected[i], abs=1e-12)
    # heading north -> the body x axis (arrow) points +Y (north); heading east -> +X (east)
    assert [row[0] for row in mat_from_q(*enu_flu_quaternion_xyzw(0, 0, 0))] == pytest.approx(
        [0, 1, 0], abs=1e-12
    )
    east = mat_from_q(*enu_flu_quaternion_xyzw(0, 0, math.pi / 2))
    assert [row[0] for row in east] == pytest.approx([1, 0, 0], abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"vehicles": {"a": "boat"}}, "vehicles['a']='boat'"),
        ({"pose_rate_hz": 0.0}, "pose_rate_hz=0.0"),
        ({"viewer": "http://localhost:9876"}, "viewer='http://localhost:9876'"),
        ({"vehicles": {}}, "vehicles is empty"),
    ],
)
def test_bad_arguments_name_the_field(tmp_path, kwargs, needle):
    args = {"vehicles": {"a": "asv"}, **kwargs}
    vehicles = args.pop("vehicles")
    with pytest.raises(ValueError, match="RunRecorder") as info:
        RunRecorder(tmp_path, "m", vehicles, **args)
    assert needle in str(info.value)


def test_bad_samples_name_the_field(tmp_path):
    row = {f: "0" for f in synthetic_run.FIELDS}
    with RunRecorder(tmp_path, "m", {"a": "asv"}) as rec:
        with pytest.raises(ValueError, match="unknown vehicle 'b'"):
            rec.log_sample(0.0, "b", row)
        with pytest.raises(ValueError, match="field gamma='x' is not a number"):
            rec.log_sample(0.0, "a", {**row, "gamma": "x"})
        with pytest.raises(ValueError, match="no field 'speed_mps'"):
            rec.log_sample(0.0, "a", {k: v for k, v in row.items() if k != "speed_mps"})
        rec.log_sample(0.0, "a", {**row, "eps": ""})  # no neighbour heard yet: NaN, not an error
    chunks, _ = _read(tmp_path / "run.rrd")
    ((t, eps),) = _temporal(chunks, "/metrics/eps/a", "Scalars:scalars")
    assert t == 0.0 and math.isnan(eps[0])


def test_url_viewer_gets_the_same_data_as_the_file(tmp_path, recorded):
    """viewer=rerun+http URL: the stream gets the run, and run.rrd is chunked as without a viewer."""
    import rerun_cli

    port = free_port()
    agg = tmp_path / "agg.rrd"
    binary = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
    proc = subprocess.Popen(
        [binary, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port), "--save", str(agg)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        _wait_port(port)
        run_dir = synthetic_run.write_run(tmp_path / "run")
        _record(
            run_dir,
            run_dir,
            viewer=f"rerun+http://127.0.0.1:{port}/proxy",
            recording_id="test-url",
            pose_rate_hz=POSE_RATE_HZ,
            live_latency_s=0.001,  # many small live batches: the file must not see them
        )
        time.sleep(0.3)  # let the aggregator write what it received
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)
    from rerun.chunk import RrdReader

    # an aggregator stopped by SIGINT leaves no footer: read it as a stream
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        agg_reader = RrdReader(str(agg))
        streamed = agg_reader.stream().collect()
    file_store = RrdReader(str(run_dir / "run.rrd")).store()

    def gamma_rows(store):
        return sum(
            c.num_rows for c in store.stream() if c.entity_path == "/metrics/gamma/asv1" and not c.is_static
        )

    assert gamma_rows(file_store) == 600
    assert gamma_rows(streamed) == 600
    assert [r.recording_id for r in agg_reader.recordings()] == ["test-url"]
    # same entities and rows as the file-only recording of the same run, and the same chunking of the
    # batched columns (send_columns); chunks of single log() calls (events, recording properties) are
    # merged by the SDK's time-based batcher and so may differ under load.
    assert _layout(file_store.summary()) == _layout(RrdReader(str(recorded[0] / "run.rrd")).store().summary())


def _layout(summary: str) -> dict[tuple[str, bool], tuple[int, int | None]]:
    """(entity, static) -> (total rows, number of chunks for /metrics and /world columns, else None)."""
    rows: dict[tuple[str, bool], int] = {}
    chunks: dict[tuple[str, bool], int] = {}
    for line in summary.splitlines():
        parts = line.split()
        entity = parts[0]
        fields = dict(p.split("=", 1) for p in parts[1:3])
        key = (entity, fields["static"] == "True")
        rows[key] = rows.get(key, 0) + int(fields["rows"])
        chunks[key] = chunks.get(key, 0) + 1
    batched = ("/metrics", "/world")
    return {k: (rows[k], chunks[k] if k[0].startswith(batched) else None) for k in rows}


def test_web_viewer_served_on_loopback_and_stopped(tmp_path):
    grpc_port, web_port = free_port(), free_port()
    printed: list[str] = []
    rec = RunRecorder(
        tmp_path,
        "m",
        {"a": "asv"},
        viewer="web",
        viewer_port=grpc_port,
        web_port=web_port,
        print_fn=printed.append,
    )
    try:
        server = rec._server
        assert server is not None and server.poll() is None
        assert printed == [
            f"Rerun web viewer: http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
            f"{grpc_port}%2Fproxy"
        ]
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5) as resp:
            assert resp.status == 200 and b"<html" in resp.read(4096).lower()
        rec.log_sample(0.0, "a", {f: "0" for f in synthetic_run.FIELDS})
    finally:
        rec.close()
    assert server.poll() is not None  # close() stopped the server it started
    chunks, _ = _read(tmp_path / "run.rrd")
    assert len(_temporal(chunks, "/metrics/gamma/a", "Scalars:scalars")) == 1


def test_simulator_truth_series_equal_what_was_logged(tmp_path):
    """Issue 15: a vehicle's truth.csv row goes to /metrics/truth/<id>/<quantity>, float64 end to end, beside
    the estimate's /metrics/cross_track_m/<id>."""
    from groundstation.outputs.recorder import TRUTH_SERIES

    vid = next(iter(synthetic_run.VEHICLES))
    rows = []
    with RunRecorder(tmp_path, synthetic_run.MISSION, synthetic_run.VEHICLES) as rec:
        for k in range(50):
            row = {name: math.sin(0.1 * k + j) for j, name in enumerate(TRUTH_SERIES)}
            rows.append(row)
            rec.log_truth(0.1 * k, vid, row)
        rec.flush_samples(to_file=True)
    chunks, _ = _read(tmp_path / "run.rrd")
    for name in TRUTH_SERIES:
        got = _temporal(chunks, f"/metrics/truth/{vid}/{name}", "Scalars:scalars")
        assert [v for _t, v in got] == [[r[name]] for r in rows], name
        assert [round(t, 6) for t, _v in got] == [round(0.1 * k, 6) for k in range(50)]
