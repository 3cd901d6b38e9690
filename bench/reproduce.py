"""Regenerate docs/results.md: the report's result tables beside ours, through the full stack.

`make results` runs this (and the packet-loss study, bench/loss_study.py). Every scenario is a shipped
mission file run in lockstep (SITL processes, MAVLink, Zenoh), in parallel worker processes. The
single-vehicle ASV scenarios run with both ASV parameter sets, `medusa` (ISR) and `medusa-cole2018` (the
report's code); each cooperative scenario runs twice: as the report ran it (the mission file: per-segment
gamma, no speed profile) and with the ground station's defaults (its [coordination] table replaced by
the defaults: schedule progress, the speed profile, PI consensus with derived gains).
"""

from __future__ import annotations

import argparse
import copy
import math
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from groundstation.mission import parse_mission
from groundstation.mission.path import Arc
from groundstation.outputs.sweep import run_many
from groundstation.profiles import vehicle_profile

REPO = Path(__file__).resolve().parent.parent
MISSIONS = REPO / "missions"

# Report Tables 9 and 10: arc diameter [m] -> (e_max [m], e_RMS [m]).
TABLE9 = {16.0: (0.1555, 0.1037), 12.0: (0.1969, 0.1495), 8.0: (0.4229, 0.3121), 4.0: (0.8014, 0.5025)}
TABLE10 = {4.0: (0.0963, 0.0378), 3.0: (0.1164, 0.0460), 2.0: (0.1674, 0.0551), 1.0: (0.2417, 0.0638)}
# Why our numbers differ where they do (one line each in the output).
WHY = {
    "table9": "ours is lower: the path follower runs the report's eq. 62-63 with gains retuned for radians "
    "(K_Pe 0.5, K_Ie 0.04 as bandwidths) and curvature feed-forward (docs/path-following.md), where the "
    "report's degree-tuned gains and its code's arc cross-track sign bug off Y = 0 "
    "(docs/reference/report-code.md §5) left the ASV swinging about the arc",
    "table10": "ours is lower: quad guidance gains retuned for radians (K_Pe 2, K_Ie 1) with curvature "
    "feed-forward and a speed ramp; the report's gains saturate |psi_c| <= 1 at 2.5 cm and its "
    "figure includes the end-of-path position hold (docs/reference/report-code.md §7)",
    "fig18": "ours is lower: same retuned guidance; the report's 4.5 mm is read off Fig. 18",
    "coop": "the report's scenarios run eq. 74/75 as the report's code did (|eps| + 0.01, average over all "
    "vehicles, docs/coordination.md); the largest correction comes at the start, when all vehicles "
    "have gamma near 0 and the quadcopters have just reached altitude, and the outer lanes need "
    "+-0.2 m/s on the arcs that only v_corr can give without a speed profile; the same fleet with the "
    "defaults (the `defaults` rows) needs 0.002 m/s (0.8 % of U)",
}
PARAM_SETS = ("medusa", "medusa-cole2018")


@dataclass(frozen=True)
class Scenario:
    key: str
    mission: str
    title: str
    report: str  # what the report says, in words or numbers


COOPERATIVE = (
    Scenario(
        "quad2_lines",
        "quad2_parallel_lines",
        "2 quads, parallel lines (Fig. 23)",
        "coordination reached quickly and kept",
    ),
    Scenario(
        "quad2_arcs",
        "quad2_concentric_arcs",
        "2 quads, concentric arcs 20/16 m (Fig. 24)",
        "equal gamma gradients; UAV2's eps stays high",
    ),
    Scenario("asv2", "asv2_lawnmower", "2 ASVs lawnmower (Fig. 25/26)", "good; no drift"),
    Scenario(
        "asv_quad",
        "asv_quad_lawnmower",
        "ASV + quad lawnmower (Fig. 27/28)",
        "v_corr settles in ~50 s on lines",
    ),
    Scenario("quad4", "quad4_lawnmower", "4 quads lawnmower (Fig. 29/30)", "v_corr spikes at arc ends"),
    Scenario(
        "asv2_quad2_original",
        "asv2_quad2_lawnmower_original",
        "2 ASVs + 2 quads, eq. 74 (Fig. 31/32)",
        "arcs completed within 2 s",
    ),
    Scenario(
        "asv2_quad2_modified",
        "asv2_quad2_lawnmower_modified_report",
        "2 ASVs + 2 quads, eq. 75 (Fig. 33/34)",
        "arcs completed within 0.05 s; max abs(v_corr) 0.025 m/s",
    ),
)
MODES = ("report", "defaults")


def _load(name: str) -> dict:
    return tomllib.loads((MISSIONS / f"{name}.toml").read_text())


def _vehicle_params(v: dict) -> str:
    return v.get("params", vehicle_profile(v["class"]).params)


def _with_asv_params(data: dict, params: str) -> dict:
    """The mission with every vehicle that flies one of the ASV parameter sets switched to ``params``."""
    data = copy.deepcopy(data)
    for v in data["vehicles"]:
        if _vehicle_params(v) in PARAM_SETS:
            v["params"] = params
    return data


def _with_defaults(data: dict) -> dict:
    """The mission with the ground station's default coordination (the topology kept) and a duration that
    covers its schedule (no vehicle above its nominal speed: the outer lanes no longer speed up on arcs)."""
    data = copy.deepcopy(data)
    data["coordination"] = {"law": "pi_consensus", "topology": data["coordination"].get("topology", "all")}
    schedule_s = parse_mission(copy.deepcopy(data), source="reproduce").schedule.total_s
    data["duration_s"] = max(data["duration_s"], math.ceil(1.05 * schedule_s + 30.0))
    return data


def _diameters(data: dict) -> dict[str, float]:
    mission = parse_mission(copy.deepcopy(data), source="reproduce")
    out = {}
    for vid, path in mission.paths().items():
        arcs = [s for s in path.segments if isinstance(s, Arc)]
        out[vid] = round(arcs[0].diameter_m, 3) if arcs else math.nan
    return out


def _f(x, digits: int = 4) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


ONBOARD_BEGIN = "<!-- onboard-comparison: written by bench/onboard_compare.py -->"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results.md")
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "reproduce")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)

    work, labels = [], []

    def add(label: tuple, data: dict) -> None:
        labels.append(label)
        work.append((label[0], data, str(args.runs / "-".join(label)), False))

    for params in PARAM_SETS:
        add(("table9", params), _with_asv_params(_load("table9_asv_arcs"), params))
        add(("asv_lawnmower", params), _with_asv_params(_load("asv_lawnmower"), params))
    add(("table10", "quad"), _load("table10_quad_arcs"))
    add(("quad_lawnmower", "quad"), _load("quad_lawnmower"))
    for sc in COOPERATIVE:
        data = _load(sc.mission)
        add((sc.key, "report"), data)
        add((sc.key, "defaults"), _with_defaults(data))
    t0 = time.monotonic()
    results = dict(zip(labels, run_many(work, args.jobs), strict=True))
    wall = time.monotonic() - t0

    lines = [
        "# Results: the report's figures beside ours",
        "",
        "Regenerated by `make results` (bench/reproduce.py) from the shipped mission files, every run "
        "in lockstep through SITL processes, MAVLink and the Zenoh bus. "
        f"{len(work)} runs took {wall:.0f} s of wall time on this machine.",
        "",
    ]
    differ: list[str] = []

    lines += [
        "## Table 9: ASV minimum arc diameter (0.5 m/s)",
        "",
        "| d_arc [m] | report e_max | report e_RMS | "
        + " | ".join(f"{p} e_max | {p} e_RMS" for p in PARAM_SETS)
        + " |",
        "|---|---|---|" + "---|---|" * 2,
    ]
    diam9 = _diameters(_load("table9_asv_arcs"))
    for vid, d in sorted(diam9.items(), key=lambda kv: -kv[1]):
        rep = TABLE9.get(d, (math.nan, math.nan))
        cells = [f"{d:g}", _f(rep[0]), _f(rep[1])]
        for p in PARAM_SETS:
            m = results[("table9", p)]["vehicles"][vid]
            cells += [_f(m["max_cross_track_arc_m"]), _f(m["rms_cross_track_arc_m"])]
            if p == "medusa" and abs(m["rms_cross_track_arc_m"] - rep[1]) > 0.1 * rep[1]:
                differ.append(
                    f"- Table 9, d = {d:g} m, e_RMS {m['rms_cross_track_arc_m']:.4f} m vs "
                    f"{rep[1]} m: {WHY['table9']}."
                )
        lines.append("| " + " | ".join(cells) + " |")

    lines += [
        "",
        "## Table 10: quadcopter minimum arc diameter (0.5 m/s)",
        "",
        "| d_arc [m] | report e_max | report e_RMS | ours e_max | ours e_RMS |",
        "|---|---|---|---|---|",
    ]
    diam10 = _diameters(_load("table10_quad_arcs"))
    for vid, d in sorted(diam10.items(), key=lambda kv: -kv[1]):
        rep = TABLE10.get(d, (math.nan, math.nan))
        m = results[("table10", "quad")]["vehicles"][vid]
        lines.append(
            f"| {d:g} | {_f(rep[0])} | {_f(rep[1])} | {_f(m['max_cross_track_arc_m'])} | "
            f"{_f(m['rms_cross_track_arc_m'])} |"
        )
        if abs(m["rms_cross_track_arc_m"] - rep[1]) > 0.1 * rep[1]:
            differ.append(
                f"- Table 10, d = {d:g} m, e_RMS {m['rms_cross_track_arc_m']:.4f} m vs {rep[1]} m: "
                f"{WHY['table10']}."
            )

    lines += [
        "",
        "## Single-vehicle lawnmowers (Figs. 17-20)",
        "",
        "| vehicle | set | max abs(e) lines [m] | max abs(e) arcs [m] | RMS e [m] | segment ends [s] "
        "| report |",
        "|---|---|---|---|---|---|---|",
    ]
    q = results[("quad_lawnmower", "quad")]["vehicles"]["quad1"]
    lines.append(
        f"| quad | quad-cole2018 | {_f(q['max_cross_track_line_m'])} | {_f(q['max_cross_track_arc_m'])} | "
        f"{_f(q['rms_cross_track_m'])} | {', '.join(f'{t:.0f}' for t in q['segment_completion_s'])} | "
        "arcs max 0.0045 m; ends 80/205/290/410 s |"
    )
    if abs(q["max_cross_track_arc_m"] - 0.0045) > 0.1 * 0.0045:
        differ.append(
            f"- Fig. 18, quad arc max abs(e) {q['max_cross_track_arc_m']:.4f} m vs 0.0045 m: {WHY['fig18']}."
        )
    for p in PARAM_SETS:
        a = results[("asv_lawnmower", p)]["vehicles"]["asv1"]
        lines.append(
            f"| ASV | {p} | {_f(a['max_cross_track_line_m'])} | {_f(a['max_cross_track_arc_m'])} | "
            f"{_f(a['rms_cross_track_m'])} | {', '.join(f'{t:.0f}' for t in a['segment_completion_s'])} | "
            "an order of magnitude above the quad's |"
        )

    lines += [
        "",
        "## Cooperative path following (Figs. 23-34)",
        "",
        "Each scenario as the report ran it (`report`: the mission file, per-segment gamma, no speed "
        "profile) and with the ground station's defaults (`defaults`: schedule progress, speed profile, PI "
        "consensus). "
        "arc / line spread: time between the first and the last vehicle completing a segment (max over "
        "segments); true spread: the largest max - min of the vehicles' progress on the schedule after "
        "convergence (docs/coordination.md), from every vehicle's own telemetry; v_corr: the largest after "
        "convergence, in m/s and % of the nominal speed (the report's Fig. 34 quotes the whole run's).",
        "",
        "| scenario | mode | segments done (min) | max arc spread [s] | max line spread [s] | true spread "
        "after convergence [s] | max abs(v_corr) whole run [m/s] | max abs(v_corr) after convergence [m/s] "
        "(% U) | report |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for sc in COOPERATIVE:
        for mode in MODES:
            s = results[(sc.key, mode)]
            vs = s["vehicles"].values()
            truth = s["truth"]
            pct = truth["max_abs_v_corr_after_convergence_pct"]
            lines.append(
                f"| {sc.title} | {mode} | {min(m['completed_segments'] for m in vs)} | "
                f"{_f(s['max_arc_completion_spread_s'], 2)} | {_f(s['max_line_completion_spread_s'], 2)} | "
                f"{_f(truth['spread_after_convergence_max_s'], 2)} | "
                f"{_f(max(m['max_abs_v_corr_mps'] or 0.0 for m in vs))} | "
                f"{_f(truth['max_abs_v_corr_after_convergence_mps'])} ({_f(pct, 1)} %) | {sc.report} |"
            )
    spread_mod = results[("asv2_quad2_modified", "report")]["max_arc_completion_spread_s"]
    if spread_mod > 0.05:
        differ.append(f"- Fig. 33, arc completion spread {spread_mod:.2f} s vs 0.05 s: {WHY['coop']}.")
    vmax = max(
        m["max_abs_v_corr_mps"] for m in results[("asv2_quad2_modified", "report")]["vehicles"].values()
    )
    if abs(vmax - 0.025) > 0.1 * 0.025:
        differ.append(f"- Fig. 34, max abs(v_corr) {vmax:.3f} m/s vs 0.025 m/s: {WHY['coop']}.")
    spread_orig = results[("asv2_quad2_original", "report")]["max_arc_completion_spread_s"]
    if spread_orig > 2.0:
        differ.append(f"- Fig. 31, arc completion spread {spread_orig:.2f} s vs within 2 s: {WHY['coop']}.")
    lines += ["", "## Where our numbers differ from the report's", ""] + (differ or ["- none beyond 10 %"])
    lines += ["", "Packet-loss study: docs/loss-study.md (bench/loss_study.py); under the moderate preset: "
              "docs/loss-study-moderate.md (`--environment moderate`)."]
    # The onboard comparison is bench/onboard_compare.py's: kept as it stands.
    old = args.out.read_text() if args.out.exists() else ""
    kept = old[old.index(ONBOARD_BEGIN) :] if ONBOARD_BEGIN in old else ""
    args.out.write_text("\n".join(lines) + "\n" + ("\n" + kept if kept else ""))
    print(f"wrote {args.out} ({len(work)} runs, {wall:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
