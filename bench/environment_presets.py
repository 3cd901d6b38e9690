"""Missions under every [environment] preset, side by side (on demand, not a test; for docs/results.md).

    nice -n 15 .venv/bin/python -m bench.environment_presets [--missions table9_asv_arcs ...]
        [--presets ideal calm moderate rough] [--out /tmp/presets] [--jobs 1] [--write-docs]
        [--from-runs] [--step-cost]

Each mission runs in lockstep under each preset (``groundstation run --environment``); the table gives per
vehicle class the worst cross-track RMS and maximum on arcs and lines (the TRUE ones: under a preset with
the EKF on, from the simulator's truth, truth.csv), whether every segment was completed, the arc
completion spread, the true progress spread after convergence and the estimate's horizontal error (RMS,
worst vehicle). ``--write-docs`` writes that table and the estimate-vs-truth figures into docs/results.md
(its own section) and docs/figures; ``--from-runs`` redraws them from the summaries in ``--out`` without
running. ``--step-cost`` also prints what one physics step of the disturbances costs.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
# The report's tables, the single-vehicle lawnmowers and the cooperative scenarios (docs/results.md).
MISSIONS = ("table9_asv_arcs", "table10_quad_arcs", "asv_lawnmower", "quad_lawnmower", "asv2_lawnmower",
            "asv_quad_lawnmower", "quad4_lawnmower", "asv2_quad2_lawnmower_modified")
PRESETS = ("ideal", "calm", "moderate", "rough")
RESULTS = REPO / "docs" / "results.md"
FIGURES = REPO / "docs" / "figures"
BEGIN = "<!-- environment-presets: written by bench/environment_presets.py -->"
END = "<!-- end of environment-presets -->"
SETTLE_S = 10.0  # the start from rest, left out of the settled arc maximum [s]
FIGURE_MISSION = "asv2_quad2_lawnmower_modified"  # the estimate-vs-truth figures: the demo's fleet


def _worst(summary: dict, vclass: str, key: str) -> float | None:
    values = [v[key] for v in summary["vehicles"].values() if v["class"] == vclass and v.get(key) is not None]
    return max(values) if values else None


def _worst_extra(summary: dict, key: str) -> float | None:
    values = [v["extra"][key] for v in summary["vehicles"].values() if key in v.get("extra", {})]
    return max(values) if values else None


# The report's arc tests (table9/table10) overlay independent single-vehicle runs on one start point: their
# mission files switch the safety filter off themselves ([safety] enabled = false), as the report ran
# each alone.


def _run(mission: str, preset: str, out: Path) -> tuple[dict | None, float, str]:
    mission_file = REPO / "missions" / f"{mission}.toml"
    cmd = [str(Path(sys.executable).with_name("groundstation")), "run", str(mission_file),
           "--lockstep", "--no-record", "--quiet", "--port-base", "auto", "--environment", preset,
           "--out", str(out)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    wall = time.monotonic() - t0
    if p.returncode != 0:
        return None, wall, (p.stderr.strip().splitlines() or ["?"])[-1]
    return json.loads((out / "summary.json").read_text()), wall, ""


def _fmt(x: float | None, unit: str = "") -> str:
    return "-" if x is None else f"{x:.3f}{unit}"


def step_cost(presets: list[str]) -> None:
    from autopilot.nav import NavState
    from groundstation.mission.presets import presets as table
    from sitl.environment import Environment
    from sitl.environment.model import Disturbances
    from sitl.environment.params import ENVIRONMENT_SPECS, EnvironmentSettings

    nav = NavState(0.0, 1.0, 2.0, -10.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for name in presets:
        values = {s.name: s.to_si(s.default) for s in ENVIRONMENT_SPECS}
        for key, wire in table()[name].items():
            spec = next((s for s in ENVIRONMENT_SPECS if s.name == key), None)
            if spec is not None:
                values[key] = spec.to_si(spec.coerce(wire))
        d = Disturbances(Environment(), 0.01)
        d.configure(EnvironmentSettings.from_params(values.__getitem__))
        n = 20_000
        t0 = time.perf_counter()
        for k in range(n):
            if d.active:
                d.sample(k * 0.01, nav)
        per = (time.perf_counter() - t0) / n * 1e6
        print(f"disturbance sample per physics step, preset {name:<9} {per:7.2f} us (active: {d.active})")


COLUMNS = ("mission", "preset", "class", "rms arc [m]", "max arc [m]", f"max arc after {SETTLE_S:g} s [m]",
           "rms line [m]", "max line [m]", "all segments", "arc spread [s]", "true spread [s]",
           "estimate error RMS [m]")


def _settled_arc_max(run_dir: Path) -> dict[str, float]:
    """Per vehicle class, the largest |cross-track| on an arc after the first SETTLE_S of the mission (the
    true one where truth.csv has it): the arcs without the start from rest, where a vehicle that drifted
    before it could arm (the EKF aligning) begins off its path."""
    series = _read_csv(run_dir / "timeseries.csv")
    truth_csv = run_dir / "truth.csv"
    truth = {(r["t_s"], r["vehicle"]): r for r in _read_csv(truth_csv)} if truth_csv.exists() else {}
    paths = json.loads((run_dir / "summary.json").read_text())  # its completion table: the arcs
    arcs = {row["segment"] for row in paths["completion"] if row["kind"] == "arc"}
    out: dict[str, float] = {}
    for r in series:
        if float(r["t_s"]) < SETTLE_S or float(r["gamma"]) >= 1.0 or int(r["segment"]) not in arcs:
            continue
        t = truth.get((r["t_s"], r["vehicle"]))
        e = abs(float((t or r)["cross_track_m"]))
        out[r["vclass"]] = max(out.get(r["vclass"], 0.0), e)
    return out


def _rows(mission: str, preset: str, summary: dict, run_dir: Path) -> list[tuple[str, ...]]:
    """One table row per vehicle class of the run."""
    rows = []
    settled = _settled_arc_max(run_dir) if (run_dir / "timeseries.csv").exists() else {}
    for vclass in sorted({v["class"] for v in summary["vehicles"].values()}):
        worst = [_fmt(_worst(summary, vclass, f"{m}_cross_track_{k}_m")) for k in ("arc", "line")
                 for m in ("rms", "max")]
        worst.insert(2, _fmt(settled.get(vclass)))
        done = "yes" if summary.get("all_segments_completed") else "NO"
        completed = min(v["completed_segments"] for v in summary["vehicles"].values())
        if done == "NO":
            done = f"NO ({completed} of {max(len(summary['completion']), 1)})"
        est = [v["extra"].get("rms_estimate_error_m") for v in summary["vehicles"].values()
               if v["class"] == vclass]
        est_worst = max((e for e in est if e is not None), default=None)
        rows.append((mission, preset, vclass, *worst, done, _fmt(summary.get("max_arc_completion_spread_s")),
                     _fmt(summary["truth"].get("spread_after_convergence_max_s")),
                     _fmt(est_worst) if est_worst is not None else "0 (truth)"))
    return rows


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def truth_figure(run_dir: Path, path: Path, title: str) -> bool:
    """Estimate beside truth for the run's first ASV and first quadcopter: the horizontal track (truth and
    estimate) and the estimate's horizontal error against time. False when the run has no truth.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truth_csv = run_dir / "truth.csv"
    if not truth_csv.exists():
        return False
    truth = _read_csv(truth_csv)
    series = {(r["t_s"], r["vehicle"]): r for r in _read_csv(run_dir / "timeseries.csv")}
    classes: dict[str, str] = {}
    for r in series.values():
        classes.setdefault(r["vclass"], r["vehicle"])
    picks = [classes[c] for c in sorted(classes)]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for vid in picks:
        rows = [r for r in truth if r["vehicle"] == vid]
        est = [series[(r["t_s"], vid)] for r in rows]
        axes[0].plot([float(r["east_m"]) for r in rows], [float(r["north_m"]) for r in rows], lw=1.0,
                     label=f"{vid} truth")
        axes[0].plot([float(e["east_m"]) for e in est], [float(e["north_m"]) for e in est], lw=0.6, ls="--",
                     label=f"{vid} estimate")
        axes[1].plot([float(r["t_s"]) for r in rows], [float(r["error_horizontal_m"]) for r in rows], lw=0.7,
                     label=vid)
    axes[0].set_xlabel("east [m]")
    axes[0].set_ylabel("north [m]")
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_title("track: truth (SIM_STATE) and estimate")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|estimate - truth| horizontal [m]")
    axes[1].set_title("estimate error")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return True


def _arc_tables(results: dict, presets: list[str], out: Path) -> list[str]:
    """Tables 9 and 10 per arc diameter: the report's (ideal) RMS / max beside ours under every preset, and
    the max after the start (SETTLE_S), all TRUE figures."""
    from bench.reproduce import TABLE9, TABLE10, _diameters, _load

    lines: list[str] = []
    for mission, report, title in (("table9_asv_arcs", TABLE9, "Table 9, ASV"),
                                   ("table10_quad_arcs", TABLE10, "Table 10, quadcopter")):
        if not any(results.get((mission, p), (None,))[0] for p in presets):
            continue
        head = ["d_arc [m]", "report RMS / max"] + [f"{p} RMS / max (after {SETTLE_S:g} s)" for p in presets]
        lines += ["", f"{title} arcs at 0.5 m/s, cross-track [m]:", "", "| " + " | ".join(head) + " |",
                  "|" + "---|" * len(head)]
        diameters = _diameters(_load(mission))
        for vid, d in sorted(diameters.items(), key=lambda kv: -kv[1]):
            rep = report.get(d, (math.nan, math.nan))
            cells = [f"{d:g}", f"{rep[1]:.4f} / {rep[0]:.4f}"]
            for p in presets:
                summary = results.get((mission, p), (None,))[0]
                if summary is None:
                    cells.append("-")
                    continue
                v = summary["vehicles"][vid]
                after = _settled_vehicle_max(out / mission / p, vid)
                cells.append(f"{_fmt(v['rms_cross_track_arc_m'])} / {_fmt(v['max_cross_track_arc_m'])} "
                             f"({_fmt(after)})")
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def _settled_vehicle_max(run_dir: Path, vid: str) -> float | None:
    """One vehicle's largest |cross-track| on its (one) arc after SETTLE_S (true where truth.csv has it)."""
    if not (run_dir / "timeseries.csv").exists():
        return None
    truth_csv = run_dir / "truth.csv"
    truth = {r["t_s"]: r for r in _read_csv(truth_csv) if r["vehicle"] == vid} if truth_csv.exists() else {}
    series = _read_csv(run_dir / "timeseries.csv")
    values = [abs(float(truth.get(r["t_s"], r)["cross_track_m"])) for r in series
              if r["vehicle"] == vid and float(r["t_s"]) >= SETTLE_S and float(r["gamma"]) < 1.0]
    return max(values) if values else None


def _section(table: list[tuple[str, ...]], figures: list[tuple[str, str]], wall_s: float | None,
             runs: int, arc_tables: list[str] = ()) -> str:
    lines = [
        BEGIN,
        "## Under the environment presets (issue 15)",
        "",
        "Every mission below in lockstep under each `[environment]` preset (`groundstation run --environment "
        "PRESET`; the presets' numbers and sources: docs/environment.md), through SITL processes, MAVLink "
        "and the Zenoh bus (`python -m bench.environment_presets --write-docs`"
        + (f"; {runs} runs in {wall_s:.0f} s of wall time" if wall_s else "")
        + "). Per vehicle class, the worst vehicle's cross-track figures: under calm, moderate and rough the "
        "vehicles navigate on their EKF and every figure is the TRUE one (from the simulator's SIM_STATE, "
        "truth.csv; groundstation/vehicles/truth.py), not what the vehicle believed; under ideal the "
        "estimate is the truth. true spread: the largest progress spread after convergence "
        "(docs/coordination.md; "
        "`-` when the fleet never held 0.25 s for 10 s); estimate error: the RMS horizontal distance between "
        "the vehicle's estimate and its true position (worst vehicle). Tables 9 and 10 run with the safety "
        "filter off (their vehicles are independent tests sharing one start point). Under moderate and "
        "rough the GNSS is "
        "the standard grade (2.1 m bias random walk): the vehicles follow their paths as their estimate sees "
        "them, metres off in truth, as a real vehicle on an uncorrected GNSS does.",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in table]
    lines += list(arc_tables)
    for name, caption in figures:
        lines += ["", f"![{caption}](figures/{name})", "", caption]
    lines += ["", END]
    return "\n".join(lines) + "\n"


def write_docs(text: str, path: Path = RESULTS) -> None:
    doc = path.read_text() if path.exists() else ""
    if BEGIN in doc:
        head, rest = doc.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n") if END in rest else ""
        doc = head + text + ("\n" + tail if tail else "")
    else:
        doc = doc.rstrip("\n") + "\n\n" + text
    path.write_text(doc)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", nargs="*", default=list(MISSIONS))
    ap.add_argument("--presets", nargs="+", default=list(PRESETS))
    ap.add_argument("--out", type=Path, default=Path("/tmp/coopsim-presets"))
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (each is a ground station + SITLs)")
    ap.add_argument("--write-docs", action="store_true", help="the table and figures into docs/results.md")
    ap.add_argument("--from-runs", action="store_true", help="read the summaries in --out, run nothing")
    ap.add_argument("--step-cost", action="store_true")
    args = ap.parse_args()
    if args.step_cost:
        step_cost(args.presets)
    work = [(m, p) for m in args.missions for p in args.presets]
    t0 = time.monotonic()
    if args.from_runs:
        results = {}
        for m, p in work:
            f = args.out / m / p / "summary.json"
            found = f.exists()
            results[(m, p)] = (json.loads(f.read_text()), math.nan, "") if found else (None, 0.0, "no run")
    else:
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            done = pool.map(lambda mp: _run(mp[0], mp[1], args.out / mp[0] / mp[1]), work)
            results = dict(zip(work, done, strict=True))
    wall = None if args.from_runs else time.monotonic() - t0
    print(" | ".join(COLUMNS) + " | wall [s]")
    table: list[tuple[str, ...]] = []
    for m, p in work:
        summary, run_wall, error = results[(m, p)]
        if summary is None:
            print(f"{m} | {p} | failed: {error}")
            table.append((m, p, "-", *(["-"] * 5), f"failed: {error}", "-", "-", "-"))
            continue
        for row in _rows(m, p, summary, args.out / m / p):
            table.append(row)
            print(" | ".join(row) + f" | {run_wall:.0f}")
    if args.write_docs:
        FIGURES.mkdir(parents=True, exist_ok=True)
        figures = []
        for p in args.presets:
            name = f"truth-{FIGURE_MISSION}-{p}.png"
            caption = (f"{FIGURE_MISSION} under {p}: each class's first vehicle, its true track (SIM_STATE) "
                       "beside its estimate, and the estimate's horizontal error.")
            if truth_figure(args.out / FIGURE_MISSION / p, FIGURES / name, f"{FIGURE_MISSION}, {p}"):
                figures.append((name, caption))
        write_docs(_section(table, figures, wall, len(work), _arc_tables(results, args.presets, args.out)))
        print(f"wrote {RESULTS} and {len(figures)} figures in {FIGURES}")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
