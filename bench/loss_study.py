"""Packet-loss study on generated cooperative missions (tests/generators/missions.py): the same seeds at
every loss level, Bernoulli 0-90 % and Gilbert-Elliott in 2 s bursts, periodic and event-triggered
broadcasting; every run in lockstep through SITL processes, MAVLink and the Zenoh bus. Writes
docs/loss-study.md and docs/figures/loss-study.png (`make results`).

Figures are the TRUE ones (groundstation.outputs.metrics): true progress spread after convergence, max
|v_corr| after convergence in % of U_nominal, every segment completed, coordination traffic.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bench.generated_missions import SPREAD_TARGET_S, V_CORR_TARGET_PCT, describe_loss, verdict  # noqa: E402
from groundstation.mission.presets import preset_names  # noqa: E402
from groundstation.outputs.sweep import run_many  # noqa: E402
from tests.generators.missions import generate  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SEEDS = (301, 302, 303)
LOSSES = (
    {"kind": "none"},
    {"kind": "bernoulli", "p": 0.1},
    {"kind": "bernoulli", "p": 0.3},
    {"kind": "bernoulli", "p": 0.5},
    {"kind": "bernoulli", "p": 0.7},
    {"kind": "bernoulli", "p": 0.9},
    {"kind": "gilbert_elliott", "mean_loss_rate": 0.1, "mean_burst_length": 20.0},
    {"kind": "gilbert_elliott", "mean_loss_rate": 0.3, "mean_burst_length": 20.0},
    {"kind": "gilbert_elliott", "mean_loss_rate": 0.5, "mean_burst_length": 20.0},
)
# Event-triggered broadcasting at these levels too (describe_loss labels).
EVENT_AT = ("none", "B 0.50", "B 0.90", "GE 0.30/20")
COLUMNS = (
    "broadcast",
    "loss",
    "runs",
    "all_segments",
    "spread_worst_s",
    "spread_median_s",
    "v_corr_worst_pct",
    "sent_per_vehicle_per_s",
    "dropped_pct",
)


def _work(
    runs: Path,
    environment: str = "ideal",
    levels: tuple[str, ...] | None = None,
    seeds: tuple[int, ...] = SEEDS,
) -> tuple[list[tuple], list[tuple[str, dict]]]:
    work, labels = [], []
    for loss in LOSSES:
        if levels is not None and describe_loss(loss) not in levels:
            continue
        for broadcast in ("periodic", "event"):
            if broadcast == "event" and describe_loss(loss) not in EVENT_AT:
                continue
            for seed in seeds:
                m = generate(seed, loss=loss)
                m["coordination"]["broadcast"] = broadcast
                if environment != "ideal":  # the mission's [environment] preset (docs/environment.md)
                    m["environment"] = {"preset": environment}
                # A mission name is a Zenoh key chunk: letters, digits, "_" and "-" only.
                level = "".join(c if c.isalnum() else "_" for c in describe_loss(loss))
                m["name"] = f"{m['name']}-{broadcast}-{level}"
                work.append((m["name"], m, str(runs / m["name"]), False))
                labels.append((broadcast, m))
    return work, labels


def _rows(labels: list[tuple[str, dict]], summaries: list[dict]) -> list[dict]:
    groups: dict[tuple[str, str], list[tuple[dict, dict]]] = {}
    for (broadcast, m), s in zip(labels, summaries, strict=True):
        groups.setdefault((broadcast, describe_loss(m["network"]["loss"])), []).append((m, s))
    rows = []
    for (broadcast, loss), runs in groups.items():
        verdicts = [verdict(m, s) for m, s in runs]
        spreads = [v["spread_max_s"] for v in verdicts if v["spread_max_s"] is not None]
        links = [c for _m, s in runs for c in s["links"].values()]
        sent = sum(c["sent"] for c in links)
        rows.append(
            {
                "broadcast": broadcast,
                "loss": loss,
                "runs": len(runs),
                "all_segments": sum(v["all_done"] for v in verdicts),
                "spread_worst_s": max(spreads) if len(spreads) == len(runs) else float("nan"),
                "spread_median_s": statistics.median(spreads) if spreads else float("nan"),
                "v_corr_worst_pct": max((v["v_corr_pct"] or 0.0) for v in verdicts),
                "sent_per_vehicle_per_s": statistics.mean(
                    s["messages"]["sent_per_vehicle_per_s"] for _m, s in runs
                ),
                "dropped_pct": 100.0 * sum(c["dropped"] for c in links) / sent if sent else 0.0,
            }
        )
    return rows


def _figure(rows: list[dict], path: Path, environment: str = "ideal", seeds: tuple[int, ...] = SEEDS) -> None:
    present = {r["loss"] for r in rows}
    losses = [describe_loss(loss) for loss in LOSSES if describe_loss(loss) in present]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for broadcast, marker in (("periodic", "o"), ("event", "s")):
        sub = {r["loss"]: r for r in rows if r["broadcast"] == broadcast}
        xs = [k for k, name in enumerate(losses) if name in sub]
        names = [losses[k] for k in xs]
        axes[0].plot(
            xs, [sub[n]["spread_worst_s"] for n in names], marker=marker, label=f"{broadcast}, worst"
        )
        axes[0].plot(
            xs,
            [sub[n]["spread_median_s"] for n in names],
            marker=marker,
            linestyle=":",
            label=f"{broadcast}, median",
        )
        axes[1].plot(
            xs, [sub[n]["v_corr_worst_pct"] for n in names], marker=marker, label=f"{broadcast}, worst"
        )
    axes[0].axhline(SPREAD_TARGET_S["low"], color="grey", linewidth=0.8, linestyle="--")
    axes[0].axhline(SPREAD_TARGET_S["high"], color="grey", linewidth=0.8, linestyle="-.")
    axes[1].axhline(V_CORR_TARGET_PCT, color="grey", linewidth=0.8, linestyle="--")
    for ax, title, unit in (
        (axes[0], "true progress spread after convergence", "spread [s]"),
        (axes[1], "max |v_corr| after convergence", "% of U_nominal"),
    ):
        ax.set_xticks(range(len(losses)))
        ax.set_xticklabels(losses, fontsize=7)
        ax.set_xlabel("loss (Bernoulli p; Gilbert-Elliott mean rate / mean burst in messages at 10 Hz)")
        ax.set_title(title)
        ax.set_ylabel(unit)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"Generated cooperative missions (seeds {', '.join(map(str, seeds))}): coordination against loss"
        + ("" if environment == "ideal" else f", environment {environment}")
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "-" if v != v else f"{v:.3g}"
    return str(v)


def _subset_args(args: argparse.Namespace) -> str:
    """The --levels / --seeds of a study run on a subset, as its command line gives them."""
    out = ""
    if args.levels:
        out += " --levels " + " ".join(f'"{level}"' if " " in level else level for level in args.levels)
    if tuple(args.seeds) != SEEDS:
        out += " --seeds " + " ".join(map(str, args.seeds))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "loss-study")
    ap.add_argument("--docs", type=Path, default=REPO / "docs")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument(
        "--environment",
        default="ideal",
        choices=preset_names(),
        help="every run under this [environment] preset (docs/environment.md); not ideal: the files get "
        "the preset's name (loss-study-PRESET.md, figures/loss-study-PRESET.png, runs/loss-study-PRESET)",
    )
    ap.add_argument("--levels", nargs="+", default=None, metavar="LABEL",
                    help='only these loss levels, by label ("none", "B 0.50", "GE 0.30/20"; default: all)')
    ap.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS), help="generator seeds")
    ap.add_argument("--from-csv", action="store_true", help="redraw from RUNS/results.csv without running")
    ap.add_argument("--from-runs", action="store_true",
                    help="tabulate the runs in RUNS that have a summary (a study stopped early), run nothing")
    args = ap.parse_args(argv)
    suffix = "" if args.environment == "ideal" else f"-{args.environment}"
    if suffix and args.runs == REPO / "runs" / "loss-study":
        args.runs = REPO / "runs" / f"loss-study{suffix}"
    csv_path = args.runs / "results.csv"
    wall = None
    if args.from_csv:
        with open(csv_path) as f:
            rows = [
                {k: (float(v) if k.endswith(("_s", "_pct")) else v) for k, v in r.items()}
                for r in csv.DictReader(f)
            ]
    else:
        levels = tuple(args.levels) if args.levels else None
        work, labels = _work(args.runs, args.environment, levels, tuple(args.seeds))
        t0 = time.monotonic()
        if args.from_runs:
            done = [(item, label) for item, label in zip(work, labels, strict=True)
                    if (Path(item[2]) / "summary.json").exists()]
            labels = [label for _item, label in done]
            summaries = [json.loads((Path(item[2]) / "summary.json").read_text()) for item, _label in done]
            rows = _rows(labels, summaries)
            print(f"{len(done)} of {len(work)} runs have a summary")
        else:
            rows = _rows(labels, run_many(work, args.jobs))
            wall = time.monotonic() - t0
        args.runs.mkdir(parents=True, exist_ok=True)
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(rows)
    figures = args.docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    png = figures / f"loss-study{suffix}.png"
    _figure(rows, png, args.environment, tuple(args.seeds))
    doc_path = args.docs / f"loss-study{suffix}.md"
    doc = doc_path.read_text() if doc_path.exists() else ""
    notes = doc.split("<!-- notes -->", 1)[1] if "<!-- notes -->" in doc else "\n"
    md = [
        "# Packet-loss study" + (f" under the `{args.environment}` environment" if suffix else ""),
        "",
        "Generated cooperative missions (tests/generators/missions.py, seeds "
        f"{', '.join(map(str, args.seeds))}: "
        "2-6 ASVs and quadcopters on concentric lanes, uncoordinated starts, their own delays, topologies, "
        "currents and wind"
        + (
            f"; every run also under the `{args.environment}` [environment] preset: its sensors, EKF, wind, "
            "current and waves, docs/environment.md"
            if suffix
            else ""
        )
        + "), the same seeds at every loss level, each run in lockstep through SITL "
        "processes, MAVLink and the Zenoh bus with the default coordination (docs/coordination.md). The "
        "loss model acts per directed link at the bus (seeded). Figures are true ones, measured from every "
        + ("vehicle's true state (SIM_STATE, truth.csv)" if suffix else "vehicle's own telemetry")
        + ": the worst and median of the runs' true progress spread after "
        "convergence, the worst max |v_corr| after convergence in % of U_nominal, how many runs completed "
        "every segment, states sent per vehicle per second. Targets (issue 10): spread <= 0.5 s up to 50 % "
        "Bernoulli and Gilbert-Elliott bursts, <= 1 s at 90 %; |v_corr| <= 5 %. Regenerate with "
        + (
            f"`python -m bench.loss_study --environment {args.environment}{_subset_args(args)}` (bench"
            if suffix
            else "`make results` (bench"
        )
        + "/loss_study.py"
        + (f"; {len(rows)} rows from {sum(r['runs'] for r in rows)} runs in {wall:.0f} s" if wall else "")
        + ").",
        "",
        f"![loss study](figures/loss-study{suffix}.png)",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for r in rows:
        md.append("| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |")
    md += ["", "<!-- notes -->" + notes.rstrip("\n")]
    doc_path.write_text("\n".join(md) + "\n")
    print(f"wrote {doc_path} and {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
