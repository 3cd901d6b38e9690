"""Wall time of a whole mission in lockstep (issue 6, target 1), on demand; not a test.

    .venv/bin/python -m bench.mission_wall_time [--runs 3] [--mission FILE] [--profile] [--top 25]
        [--layouts 1,2,4] [--no-record] [--baseline DIR]

Each run is ``groundstation run MISSION --lockstep --port-base auto --out DIR --quiet`` in a fresh
process (as a user runs it); the wall time is the ground station's own figure (runinfo.json: from the
bus opening to the results written, SITL start-up included) and the process's total. ``--profile``
runs the ground station under cProfile and sets COOPSIM_PROFILE so every SITL profiles itself, then
prints the top functions of each by own time (tottime) and cumulative time, and the CPU time of every
process. The runs also check determinism: every run's timeseries.csv must be identical.
``--layouts 1,2,4`` runs each round once per ``--vehicles-per-sitl`` value, interleaved (so the
machine's load falls on all of them alike), and prints each layout's median wall and CPU and its ratio
to the first layout's. ``--baseline DIR`` adds, in every round and first, a run of another source tree
(e.g. ``git archive <commit> | tar -x -C DIR``: the code before a change) with the same interpreter,
so before and after are measured side by side under the same load.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MISSION = REPO / "missions" / "asv2_quad2_lawnmower_modified.toml"


def _run_once(
    mission: Path,
    out: Path,
    profile_dir: Path | None,
    minimal_streams: bool,
    duration_s: float | None,
    extra: list[str] | None = None,
    tree: Path = REPO,
) -> dict:
    cmd = [sys.executable]
    env = dict(os.environ)
    if profile_dir is not None:
        profile_dir.mkdir(parents=True, exist_ok=True)
        cmd += ["-m", "cProfile", "-o", str(profile_dir / "groundstation.prof")]
        env["COOPSIM_PROFILE"] = str(profile_dir)
    stats_dir = out.parent / (out.name + "-sitl-stats")
    env["COOPSIM_STATS"] = str(stats_dir)
    module = "bench.mission_wall_time" if minimal_streams else "groundstation.cli"
    cmd += [
        "-m",
        module,
        "run",
        str(mission),
        "--lockstep",
        "--port-base",
        "auto",
        "--out",
        str(out),
        "--quiet",
    ]
    if duration_s is not None:
        cmd += ["--duration", f"{duration_s:g}"]
    cmd += extra or []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"run failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    info = json.loads((out / "runinfo.json").read_text())
    digest = hashlib.sha256((out / "timeseries.csv").read_bytes()).hexdigest()[:16]
    files = sorted(stats_dir.glob("stats-*.json"))
    sitl = [json.loads(f.read_text()) for f in files]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # stats-<sysid>-<pid>.json: vehicles hosted by one process each report that process's CPU
    per_process = {f.stem.rsplit("-", 1)[1]: s["cpu_s"] for f, s in zip(files, sitl, strict=True)}
    sitl_cpu = sum(per_process.values())
    return {
        "wall_s": info["wall_time_s"],
        "process_wall_s": wall,
        "sim_s": info["sim_time_s"],
        # User + system CPU of the ground station and its SITLs (all are children waited for).
        "cpu_s": cpu,
        "sitl_cpu_s": sitl_cpu,
        "gs_cpu_s": cpu - sitl_cpu,  # the ground station, its recorder process and interpreter starts
        "sitl": sitl,
        "sitl_processes": len(per_process),
        "digest": digest,
        "load": os.getloadavg()[0],
    }


def _print_profile(path: Path, top: int, title: str) -> None:
    out = io.StringIO()
    st = pstats.Stats(str(path), stream=out)
    total = st.total_tt  # type: ignore[attr-defined]
    print(f"\n=== {title}: {total:.2f} s profiled CPU ===")
    for key in ("tottime", "cumulative"):
        out.seek(0)
        out.truncate()
        st.sort_stats(key).print_stats(top)
        lines = out.getvalue().splitlines()
        start = next((i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls")), 0)
        print(f"--- by {key} ---")
        for line in lines[start : start + top + 1]:
            print(line.replace(str(REPO) + "/", ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mission", type=Path, default=DEFAULT_MISSION)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="cProfile the ground station and every SITL")
    ap.add_argument("--top", type=int, default=25, help="functions listed per profile")
    ap.add_argument("--duration", type=float, default=None, help="override the mission duration [s]")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run directories here")
    ap.add_argument(
        "--minimal-streams",
        action="store_true",
        help="preview of a runner change: after each heartbeat the ground station asks the vehicle for "
        "only the streams it reads (VehicleLink.use_streams(ground_station_streams(frame)))",
    )
    ap.add_argument(
        "--layouts",
        default=None,
        metavar="N,N,...",
        help="--vehicles-per-sitl values to compare, interleaved in every round (e.g. 1,2,4)",
    )
    ap.add_argument("--no-record", action="store_true", help="pass --no-record (no Rerun recording)")
    ap.add_argument("--baseline", type=Path, default=None, help="another source tree, run first each round")
    args = ap.parse_args()
    base = args.keep or Path(tempfile.mkdtemp(prefix="coopsim-wall-"))
    layouts: list[int | str | None] = [int(n) for n in args.layouts.split(",")] if args.layouts else [None]
    if args.baseline is not None:
        layouts.insert(0, "base")
    results = []
    by_layout: dict[int | str | None, list[dict]] = {n: [] for n in layouts}
    for i in range(args.runs):
        for n in layouts:
            tag = f"run{i}" if n is None else f"run{i}-base" if n == "base" else f"run{i}-per{n}"
            out = base / tag
            prof = base / f"profile{i}" if args.profile else None
            extra = (["--no-record"] if args.no_record else []) + (
                [] if n in (None, "base") else ["--vehicles-per-sitl", str(n)]
            )
            tree = args.baseline if n == "base" else REPO
            r = _run_once(args.mission, out, prof, args.minimal_streams, args.duration, extra, tree)
            results.append(r)
            by_layout[n].append(r)
            per_sitl = "  ".join(
                f"{s['vehicle']}{s['sysid']} {s['cpu_s']:.1f}/{s['busy_s']:.1f}" for s in r["sitl"]
            )
            print(
                f"{tag}: {r['sitl_processes']} SITL processes  wall {r['wall_s']:6.2f} s "
                f"(process {r['process_wall_s']:6.2f} s)  "
                f"x{r['sim_s'] / r['wall_s']:6.1f} real time  CPU {r['cpu_s']:6.2f} s (ground station "
                f"{r['gs_cpu_s']:.1f}, SITLs {r['sitl_cpu_s']:.1f}: CPU/in-frame s {per_sitl})  load "
                f"{r['load']:.1f}  timeseries {r['digest']}",
                flush=True,
            )
    walls = [r["wall_s"] for r in results]
    print(
        f"\n{args.mission.name}: {len(walls)} runs, wall min {min(walls):.2f} s  median "
        f"{statistics.median(walls):.2f} s  max {max(walls):.2f} s; real-time factor "
        f"{results[0]['sim_s'] / statistics.median(walls):.1f} x (median)"
        + ("  [profiled: slower]" if args.profile else "")
    )
    cpus = [r["cpu_s"] for r in results]
    print(
        f"CPU (all processes) min {min(cpus):.2f} s  median {statistics.median(cpus):.2f} s  max "
        f"{max(cpus):.2f} s: a CPU-bound floor of {statistics.median(cpus) / (os.cpu_count() or 1):.2f} s "
        f"on {os.cpu_count()} cores"
    )
    if len(layouts) > 1:
        first = by_layout[layouts[0]]
        w0 = statistics.median(r["wall_s"] for r in first)
        c0 = statistics.median(r["cpu_s"] for r in first)
        for n in layouts:
            rs = by_layout[n]
            w = statistics.median(r["wall_s"] for r in rs)
            c = statistics.median(r["cpu_s"] for r in rs)
            loads = ", ".join(f"{r['load']:.1f}" for r in rs)
            label = "baseline tree" if n == "base" else "this tree" if n is None else f"vehicles per SITL {n}"
            print(
                f"{label}: "
                f"{rs[0]['sitl_processes']} processes  wall median {w:6.2f} s "
                f"(x{rs[0]['sim_s'] / w:5.1f} real time, {w / w0:4.2f} of layout {layouts[0]})  CPU median "
                f"{c:6.2f} s ({c / c0:4.2f})  "
                f"SITL CPU {statistics.median(r['sitl_cpu_s'] for r in rs):.1f} s  "
                f"load {loads}"
            )
    digests = {r["digest"] for r in results}
    print("deterministic: " + ("yes (identical timeseries.csv)" if len(digests) == 1 else f"NO: {digests}"))
    if args.profile:
        prof = base / f"profile{args.runs - 1}"
        _print_profile(prof / "groundstation.prof", args.top, "ground station")
        for p in sorted(prof.glob("sitl-*.prof")):
            _print_profile(p, args.top, p.stem)
    print(f"\nrun directories: {base}")


def _groundstation_with_minimal_streams(argv: list[str]) -> int:
    """The ground station CLI with one change the runner does not (yet) make: every link asks its
    vehicle for the ground station's streams only, right after the first heartbeat."""
    from groundstation import cli
    from groundstation.vehicles.link import VehicleLink, ground_station_streams

    plain = VehicleLink.wait_heartbeat

    def wait_heartbeat(self: VehicleLink, timeout_s: float | None = None) -> None:
        plain(self, timeout_s)
        self.use_streams(ground_station_streams(0.1))

    VehicleLink.wait_heartbeat = wait_heartbeat  # type: ignore[method-assign]
    return cli.main(argv)


if __name__ == "__main__":
    if sys.argv[1:2] == ["run"]:
        sys.exit(_groundstation_with_minimal_streams(sys.argv[1:]))
    main()
