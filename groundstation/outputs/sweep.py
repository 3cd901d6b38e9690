"""`groundstation sweep SPEC`: run a grid of missions varied over a base mission, tabulate the results.

A sweep spec is TOML::

    name = "loss_study"
    base = "../missions/asv2_quad2_lawnmower_modified.toml"   # relative to the spec file
    jobs = 2                        # parallel runs (default: one per core)
    [set]                           # applied to every run (dotted keys into the mission file)
    duration_s = 600.0
    [grid]                          # every combination of these is one run
    "network.loss" = [{kind = "none"}, {kind = "bernoulli", p = 0.3}]
    "coordination.law" = ["cole2018", "cole2018_modified"]

``--cluster tcp://HOST:PORT`` runs the same grid on a Dask distributed cluster instead
(groundstation.outputs.cluster): same runs, same tables.

Dotted keys address the mission file's tables (``vehicles.0.nominal_speed_mps`` indexes the vehicle
list). Runs are lockstep, each in its own process started with ``spawn`` (Zenoh and Rerun hang after
``fork``) with its own SITLs on free ports, so they run side by side and repeat exactly.
"""

from __future__ import annotations

import argparse
import copy
import csv
import itertools
import math
import multiprocessing
import os
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_PARENT_POLL_S = 0.5  # how often a worker checks that the sweep that started it is still there


class SweepError(ValueError):
    """A malformed sweep spec: the message names the field and the fix."""


@dataclass(frozen=True)
class SweepSpec:
    name: str
    base: Path
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    fixed: Mapping[str, Any]
    jobs: int | None = None
    record: bool = False


def _read_toml(path: Path, what: str) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{path}: no such {what} file; check the path") from None
    except IsADirectoryError:
        raise SweepError(f"{path}: is a directory; give the {what} file (TOML)") from None
    except UnicodeDecodeError:
        raise SweepError(f"{path}: is not a text file; a {what} is TOML text") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SweepError(f"{path}: cannot read the {what} ({exc})") from None


def load_spec(path: Path) -> SweepSpec:
    """Read and check a spec: every dotted key must address the base mission (checked here, before any
    run starts), every field its type."""
    data = _read_toml(path, "sweep spec")
    allowed = {"name", "base", "grid", "set", "jobs", "record"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise SweepError(f"{path}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    if "base" not in data or not isinstance(data["base"], str):
        raise SweepError(f'{path}: base = "path/to/mission.toml" is required (relative to the spec)')
    base = (path.parent / data["base"]).resolve()
    if not base.is_file():
        raise SweepError(f"{path}: base mission {base} does not exist")
    base_data = _read_toml(base, "base mission")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise SweepError(f"{path}: name = {name!r}: use letters, digits, '_' and '-' (it names the runs)")
    grid = data.get("grid", {})
    if not isinstance(grid, dict) or not grid:
        raise SweepError(
            f'{path}: [grid] needs at least one key with a list of values, e.g. "network.seed" = [1, 2]'
        )
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: grid.{key} must be a non-empty list of values, got {values!r}")
        check_dotted(base_data, key, f"{path}: grid.{key}")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise SweepError(f"{path}: set must be a table of dotted keys ([set]), got {fixed!r}")
    for key in fixed:
        check_dotted(base_data, key, f"{path}: set.{key}")
    jobs = data.get("jobs")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 256):
        raise SweepError(f"{path}: jobs must be a whole number in 1..256, got {jobs!r}")
    record = data.get("record", False)
    if not isinstance(record, bool):
        raise SweepError(f"{path}: record must be true or false, got {record!r}")
    return SweepSpec(
        name=name,
        base=base,
        grid=tuple((k, tuple(v)) for k, v in grid.items()),
        fixed=dict(fixed),
        jobs=jobs,
        record=record,
    )


def check_dotted(data: Any, key: str, where: str) -> None:
    """``key`` can be set in ``data`` (the base mission): every part before the last addresses an
    existing table, or an index within an existing array; the message names the part that does not."""
    node = data
    parts = key.split(".")
    if not all(parts):
        raise SweepError(
            f'{where}: {key!r} has an empty part; write keys like "vehicles.0.nominal_speed_mps"'
        )
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = ".".join(parts[: depth + 1])
        if isinstance(node, list):
            if not part.isdigit():
                raise SweepError(
                    f"{where}: {'.'.join(parts[:depth]) or '(top)'} is an array; index it with a number "
                    f"(e.g. {'.'.join([*parts[:depth], '0', *parts[depth + 1 :]])}), not {part!r}"
                )
            if int(part) >= len(node):
                raise SweepError(
                    f"{where}: {here}: index {part} is beyond the {len(node)} entries of "
                    f"{'.'.join(parts[:depth])}; use 0..{len(node) - 1}"
                )
            node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                return
            node = node.get(part, {})
        else:
            raise SweepError(
                f"{where}: {'.'.join(parts[:depth])} is a {type(node).__name__} value in the base mission, "
                f"not a table; {key!r} cannot address a key inside it"
            )


def set_dotted(data: dict, key: str, value: Any) -> None:
    """Set ``a.b.0.c`` in nested tables/lists, creating tables on the way (``check_dotted`` first)."""
    parts = key.split(".")
    node: Any = data
    for part in parts[:-1]:
        if isinstance(node, list):
            node = node[int(part)]
            continue
        if part not in node or not isinstance(node[part], dict | list):
            node[part] = {}
        node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = copy.deepcopy(value)
    else:
        node[last] = copy.deepcopy(value)


def points(spec: SweepSpec) -> list[dict[str, Any]]:
    keys = [k for k, _ in spec.grid]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(v for _, v in spec.grid))]


def _label(value: Any) -> str:
    if isinstance(value, dict):
        return " ".join(f"{k}={v}" for k, v in value.items())
    return str(value)


def row_from_summary(point: Mapping[str, Any], summary: Mapping[str, Any]) -> dict[str, Any]:
    """One results row: the grid values and the run's headline figures (None and the reason for a run
    that failed)."""
    if "error" in summary:
        row = {k: _label(v) for k, v in point.items()}
        row.update(dict.fromkeys(ROW_FIGURES))
        row["error"] = summary["error"]
        return row
    vehicles = summary["vehicles"].values()

    def mean(key: str) -> float:
        vals = [m[key] for m in vehicles if m[key] is not None and math.isfinite(m[key])]
        return sum(vals) / len(vals) if vals else math.nan

    links = summary["links"].values()
    sent = sum(c["sent"] for c in links)
    dropped = sum(c["dropped"] for c in links)
    row = {k: _label(v) for k, v in point.items()}
    row.update(
        {
            "all_segments_done": all(
                m["completed_segments"] >= max(len(m["segment_completion_s"]), 1) for m in vehicles
            ),
            "min_completed_segments": min(m["completed_segments"] for m in vehicles),
            "max_arc_spread_s": summary["max_arc_completion_spread_s"],
            "max_line_spread_s": summary["max_line_completion_spread_s"],
            "rms_eps": mean("rms_eps"),
            "rms_e_line_m": mean("rms_cross_track_line_m"),
            "rms_e_arc_m": mean("rms_cross_track_arc_m"),
            "max_abs_v_corr_mps": max((m["max_abs_v_corr_mps"] or 0.0) for m in vehicles),
            # The true figures (groundstation.outputs.metrics): after convergence, from the telemetry.
            "true_spread_after_convergence_s": summary["truth"]["spread_after_convergence_max_s"],
            "max_abs_v_corr_after_convergence_pct": summary["truth"]["max_abs_v_corr_after_convergence_pct"],
            "sent_per_s": summary["messages"]["sent_per_s"],
            "dropped_pct": 100.0 * dropped / sent if sent else 0.0,
            "lost": ",".join(summary["lost"]) or "-",
        }
    )
    return row


ROW_FIGURES = (
    "all_segments_done",
    "min_completed_segments",
    "max_arc_spread_s",
    "max_line_spread_s",
    "rms_eps",
    "rms_e_line_m",
    "rms_e_arc_m",
    "max_abs_v_corr_mps",
    "true_spread_after_convergence_s",
    "max_abs_v_corr_after_convergence_pct",
    "sent_per_s",
    "dropped_pct",
    "lost",
)


def _run_point(args: tuple[str, dict, str, bool]) -> dict:
    """Worker: one mission run (in a spawned process)."""
    base_text, data, out_dir, record = args
    from groundstation.mission import MissionError, parse_mission
    from groundstation.run.mission_run import MissionRun, RunOptions
    from groundstation.run.options import RunError
    from groundstation.vehicles.fleet import LaunchError
    from groundstation.vehicles.link import LinkError

    try:
        mission = parse_mission(data, source=base_text)
        opts = RunOptions(clock="lockstep", port_base=None, out_dir=Path(out_dir), quiet=True, record=record)
        return MissionRun(mission, opts).run()
    except (MissionError, RunError, LaunchError, LinkError) as exc:
        # One failed run is a row saying why; the rest of the grid goes on.
        return {"error": str(exc)}


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    jobs: int | None = None,
    *,
    progress: bool = True,
    cluster: str | None = None,
) -> list[dict]:
    """``cluster``: a Dask scheduler's address (groundstation.outputs.cluster); None: local processes."""
    base = tomllib.loads(spec.base.read_text())
    grid_points = points(spec)
    work = []
    for k, point in enumerate(grid_points):
        data = copy.deepcopy(base)
        for key, value in spec.fixed.items():
            set_dotted(data, key, value)
        for key, value in point.items():
            set_dotted(data, key, value)
        data["name"] = f"{base.get('name', 'mission')}-{spec.name}-{k:03d}"
        work.append((str(spec.base), data, str(out_dir / f"run{k:03d}"), spec.record))
    # Validate every point before starting anything, so a typo costs nothing.
    from groundstation.mission import parse_mission

    for (_src, data, _out, _rec), point in zip(work, grid_points, strict=True):
        parse_mission(copy.deepcopy(data), source=f"{spec.base} with {point}")
    out_dir.mkdir(parents=True, exist_ok=True)
    if cluster is not None:
        from groundstation.outputs.cluster import run_on_cluster

        summaries = run_on_cluster(work, cluster, spec.name, progress=progress)
    else:
        summaries = run_many(work, jobs or spec.jobs, progress=progress)
    rows = [row_from_summary(p, s) for p, s in zip(grid_points, summaries, strict=True)]
    if any("error" in r for r in rows):
        for r in rows:
            r.setdefault("error", "-")
    write_tables(rows, out_dir, spec.name)
    return rows


def run_many(
    work: list[tuple[str, dict, str, bool]],
    jobs: int | None = None,
    *,
    progress: bool = True,
    runner: Callable[[tuple[str, dict, str, bool]], dict] | None = None,
) -> list[dict]:
    """Run (source, mission data, out dir, record) items in spawned worker processes; summaries in order.

    A worker that dies (killed, out of memory) breaks the whole pool, taking the runs beside it down too;
    those runs are then repeated one at a time, each in a fresh worker, so only the run whose own worker
    dies again is lost, as a row saying so. Never a hang: ``multiprocessing.Pool`` waited forever for a
    dead worker's result."""
    run = runner or _run_point
    n_jobs = max(1, min(jobs or (os.cpu_count() or 1), len(work)))
    summaries: list[dict] = [{}] * len(work)
    t0 = time.monotonic()
    done = 0

    def finished(k: int, summary: dict) -> None:
        nonlocal done
        summaries[k] = summary
        done += 1
        if progress:
            _progress(done, len(work), time.monotonic() - t0)

    broken = _run_pool(run, work, list(range(len(work))), n_jobs, finished)
    for k in broken:  # one at a time: whichever worker dies now is this run's own
        if _run_pool(run, work, [k], 1, finished):
            finished(k, {"error": f"run {k} ({work[k][0]}): its worker process died twice; see its "
                                  f"out dir {work[k][2]} and rerun it alone"})
    if progress:
        print(file=sys.stderr)
    return summaries


def _run_pool(run, work: list, indices: list[int], n_jobs: int, finished) -> list[int]:  # noqa: ANN001
    """Run ``work[k]`` for k in ``indices``; the indices whose runs a dead worker took down."""
    ctx = multiprocessing.get_context("spawn")
    broken: list[int] = []
    with ProcessPoolExecutor(n_jobs, mp_context=ctx, initializer=_follow_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(run, work[k]): k for k in indices}
        for f in as_completed(futures):
            k = futures[f]
            try:
                summary = f.result()
            except BrokenProcessPool:
                broken.append(k)
                continue
            finished(k, summary)
    return sorted(broken)


def _follow_parent(parent_pid: int) -> None:
    """Worker start-up: end this worker once the sweep that started it has gone, however it went (a
    SIGKILL gives the pool no chance to stop its workers); the worker's SITLs follow by their lifeline."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="follow-parent", daemon=True).start()


def _progress(done: int, total: int, elapsed_s: float) -> None:
    width = 30
    filled = int(width * done / total)
    eta = elapsed_s / done * (total - done)
    print(
        f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs, {elapsed_s:.0f} s, "
        f"~{eta:.0f} s left",
        end="",
        file=sys.stderr,
        flush=True,
    )


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return "nan" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)


def write_tables(rows: list[dict], out_dir: Path, name: str) -> tuple[Path, Path]:
    csv_path = out_dir / "results.csv"
    md_path = out_dir / "results.md"
    if not rows:
        csv_path.write_text("")
        md_path.write_text(f"# {name}\n\nno runs\n")
        return csv_path, md_path
    fields = list(rows[0])
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    lines = [f"# Sweep {name}", "", "| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in fields) + " |" for r in rows]
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def sweep_from_args(args: argparse.Namespace) -> int:
    from groundstation.mission import MissionError
    from groundstation.outputs.cluster import ClusterError

    try:
        spec = load_spec(args.spec)
        out = args.out or Path("runs") / f"sweep-{spec.name}"
        rows = run_sweep(spec, out, args.jobs, cluster=getattr(args, "cluster", None))
    except (SweepError, MissionError, ClusterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print((out / "results.md").read_text())
    print(f"results: {out}/results.csv, {out}/results.md ({len(rows)} runs)")
    return 0
