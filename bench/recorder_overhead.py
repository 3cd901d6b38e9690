"""Wall-time overhead of the Rerun recorder on a synthetic 600 s, 4-vehicle, 10 Hz run.

The baseline loop does what the run loop does per guidance period without the recorder: build each vehicle's
row and write it to timeseries.csv. The recorded loop does the same plus RunRecorder.log_sample per row, an
event every 30 s, the planned paths at the start and close() at the end (file sink only, as in CI).

Run: ``.venv/bin/python -m bench.recorder_overhead [--repeat 3]``. Prints the figures; target: recorder cost
< 10 % of a run's wall time. Two reference runs: real time (600 s of wall time) and the baseline loop itself,
which is far faster than any real run (it has no physics, no MAVLink, no guidance); and the run wall time at
which the recorder would reach 10 %.
"""

from __future__ import annotations

import argparse
import csv
import math
import tempfile
import time
from pathlib import Path

from groundstation.outputs.contract import TIMESERIES_FIELDS
from groundstation.profiles import vehicle_profile

DURATION_S = 600.0
RATE_HZ = 10.0
VEHICLES = {"asv1": "asv", "asv2": "asv", "quad1": "quad", "quad2": "quad"}
FIELDS = list(TIMESERIES_FIELDS)


def _row(t: float, k: int, vid: str, vclass: str) -> dict[str, object]:
    """A lawnmower-ish sample: 100 m lanes 10 m apart, 1 m/s; values only need to look plausible."""
    lane = int(t // 100.0)
    along = t - 100.0 * lane
    north = along if lane % 2 == 0 else 100.0 - along
    return {
        "t_s": t,
        "vehicle": vid,
        "vclass": vclass,
        "north_m": north,
        "east_m": 10.0 * lane + 2.0 * k + 0.1 * math.sin(t),
        "down_m": -10.0 if vehicle_profile(vclass).flies else 0.0,
        "yaw_rad": 0.0 if lane % 2 == 0 else math.pi,
        "roll_rad": 0.01 * math.sin(t),
        "pitch_rad": -0.03 if vehicle_profile(vclass).flies else 0.0,
        "segment": lane,
        "gamma": along / 100.0,
        "cross_track_m": 0.1 * math.sin(t),
        "eps": 0.01 * math.cos(t),
        "v_corr_mps": 0.05 * math.sin(0.3 * t),
        "speed_ref_mps": 1.0 + 0.05 * math.sin(0.3 * t),
        "speed_mps": 1.0,
        "heading_ref_rad": 0.0 if lane % 2 == 0 else math.pi,
    }


def run(out_dir: Path, record: bool) -> dict[str, float]:
    n = int(round(DURATION_S * RATE_HZ))
    rec = None
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if record:
        from groundstation.outputs.recorder import RunRecorder

        rec = RunRecorder(out_dir, "bench", VEHICLES, recording_id="bench")
        rec.log_paths({vid: [(0.0, 10.0 * j, 0.0) for j in range(7)] for vid in VEHICLES})
    sample_s = 0.0
    with (out_dir / "timeseries.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        for step in range(n):
            t = step / RATE_HZ
            for k, (vid, vclass) in enumerate(VEHICLES.items()):
                row = _row(t, k, vid, vclass)
                writer.writerow(row)
                if rec is not None:
                    s0 = time.perf_counter()
                    rec.log_sample(t, vid, row)
                    if step % 300 == 0:
                        rec.log_event(t, vid, "segment", f"lane {int(t // 100.0)}")
                    sample_s += time.perf_counter() - s0
    loop_s = time.perf_counter() - wall0
    close_s = 0.0
    if rec is not None:
        c0 = time.perf_counter()
        rec.close()
        close_s = time.perf_counter() - c0
    return {
        "wall_s": time.perf_counter() - wall0,
        "cpu_s": time.process_time() - cpu0,
        "loop_s": loop_s,
        "sample_s": sample_s,
        "close_s": close_s,
        "samples": n * len(VEHICLES),
        "rrd_bytes": (out_dir / "run.rrd").stat().st_size if record else 0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each kind; the best is reported")
    args = parser.parse_args(argv)
    t_import = time.perf_counter()
    import groundstation.outputs.recorder  # noqa: F401  (import cost counted once, reported apart)

    import_s = time.perf_counter() - t_import
    base, rec = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for kind, store in (("base", base), ("rec", rec)):
                d = Path(tmp) / f"{kind}{i}"
                d.mkdir()
                store.append(run(d, record=kind == "rec"))
    b = min(base, key=lambda r: r["wall_s"])
    r = min(rec, key=lambda r: r["wall_s"])
    extra = r["wall_s"] - b["wall_s"]
    n_veh, n_samples = len(VEHICLES), r["samples"]
    print(f"synthetic run: {DURATION_S:.0f} s sim, {n_veh} vehicles, {RATE_HZ:.0f} Hz -> {n_samples} samples")
    print(
        f"import groundstation.outputs.recorder (rerun): {import_s:.2f} s "
        "(once per process, not counted below)"
    )
    print(f"baseline loop (rows + CSV):  wall {b['wall_s']:.3f} s, cpu {b['cpu_s']:.3f} s")
    print(f"with recorder:               wall {r['wall_s']:.3f} s, cpu {r['cpu_s']:.3f} s")
    per_sample_us = 1e6 * r["sample_s"] / n_samples
    print(f"  log_sample on the loop's thread: {r['sample_s']:.3f} s = {per_sample_us:.1f} us/sample")
    print(f"  close() (last batch + footer):   {r['close_s']:.3f} s")
    print(f"  run.rrd: {r['rrd_bytes'] / 1e6:.2f} MB")
    print(f"recorder cost: +{extra:.3f} s wall, +{r['cpu_s'] - b['cpu_s']:.3f} s cpu")
    print(f"  vs a real-time run (600 s wall): {100 * extra / DURATION_S:.3f} %")
    print(f"  vs the baseline loop alone (no physics/MAVLink/guidance): {100 * extra / b['wall_s']:.0f} %")
    ten = 10.0 * extra
    print(
        f"  < 10 % of any run that takes > {ten:.1f} s of wall time (speed-up below {DURATION_S / ten:.0f}x)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
