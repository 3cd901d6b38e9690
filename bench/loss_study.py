"""Packet-loss study: the 2 ASV + 2 quad lawnmower against Bernoulli loss 0-50 % and Gilbert-Elliott
bursts, for each coordination law. Writes docs/loss-study.md and docs/figures/loss-study.png.

The grid is the sweep spec missions/sweeps/loss_study.toml, run with groundstation.outputs.sweep.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from groundstation.outputs.sweep import load_spec, run_sweep  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
FINDINGS = """## What it shows

- With neighbour prediction (the shipped missions' setting), Bernoulli loss up to 50 % and
  Gilbert-Elliott bursts (mean 10 states = 1 s) leave both of the report's laws where they are without
  loss: at 10 Hz a vehicle still hears each neighbour every few periods and the prediction bridges
  the gaps. Without prediction the same 30 % loss slows the whole fleet (docs/coordination.md).
- eq. 75 (modified) keeps every arc completion within one guidance period (0.0 s) at every loss
  level; eq. 74 (original) keeps 1.8-1.9 s, the report's "within 2 s".
- tanh (ISR) with k_eps = 0.25 m/s and eps scaled by 0.01 (`tanh_eps_scale`: the ISR law expects a
  gamma in path length, the report's is per segment) sits between the two: arc spread 0.8-0.9 s,
  RMS eps 0.0011, at every loss level. Unscaled (tanh(eps)), the same law asked for ~1 mm/s per
  0.5 % of a segment and the fleet drifted to a 51 s spread (docs/coordination.md).
"""


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _short(label: str) -> str:
    """'kind=bernoulli p=0.3' -> 'B 0.3'; 'kind=gilbert_elliott mean_loss_rate=0.3 mean_burst_length=10.0'
    -> 'GE 0.3/10'."""
    fields = dict(part.split("=", 1) for part in label.split())
    kind = fields.get("kind", label)
    if kind == "bernoulli":
        return f"B {fields['p']}"
    if kind == "gilbert_elliott":
        return f"GE {fields['mean_loss_rate']}/{float(fields['mean_burst_length']):g}"
    return kind


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", type=Path, default=REPO / "missions" / "sweeps" / "loss_study.toml")
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "loss-study")
    ap.add_argument("--docs", type=Path, default=REPO / "docs")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--from-csv", action="store_true", help="redraw from RUNS/results.csv without running")
    args = ap.parse_args(argv)
    if args.from_csv:
        with open(args.runs / "results.csv") as f:
            rows = [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(f)]
    else:
        rows = run_sweep(load_spec(args.spec), args.runs, args.jobs)

    laws = sorted({r["coordination.law"] for r in rows})
    losses = list(dict.fromkeys(r["network.loss"] for r in rows))
    figures = args.docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for law in laws:
        sub = [r for r in rows if r["coordination.law"] == law]
        x = list(range(len(sub)))
        axes[0].plot(x, [r["max_arc_spread_s"] for r in sub], marker="o", label=law)
        axes[1].plot(x, [r["rms_eps"] for r in sub], marker="o", label=law)
    for ax, title, unit in (
        (axes[0], "max arc-completion spread", "spread [s] (symlog)"),
        (axes[1], "RMS coordination error", "RMS eps [gamma units] (symlog)"),
    ):
        ax.set_xticks(range(len(losses)))
        ax.set_xticklabels([_short(lbl) for lbl in losses], fontsize=7)
        ax.set_xlabel("loss model (Bernoulli p; Gilbert-Elliott mean rate / mean burst length)")
        ax.set_title(title)
        ax.set_ylabel(unit)
        # tanh sits two orders of magnitude above the report's laws: a linear axis hides them.
        ax.set_yscale("symlog", linthresh=0.1 if ax is axes[0] else 1e-3)
        ax.set_ylim(0.0, 3.0 * max(line.get_ydata().max() for line in ax.get_lines()))
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, title="coordination law", loc="outside right center")
    fig.suptitle("2 ASVs + 2 quadcopters lawnmower: coordination against packet loss")
    png = figures / "loss-study.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)

    cols = [
        "coordination.law",
        "network.loss",
        "min_completed_segments",
        "max_arc_spread_s",
        "rms_eps",
        "max_abs_v_corr_mps",
        "dropped_pct",
    ]
    md = [
        "# Packet-loss study",
        "",
        "The demo mission (2 ASVs + 2 quadcopters, report Fig. 31-34 set-up) in lockstep, the loss model "
        "applied per directed link at the Zenoh bus (seeded). Regenerate with `make results`.",
        "",
        "![loss study](figures/loss-study.png)",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for r in rows:
        md.append(
            "| " + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |"
        )
    (args.docs / "loss-study.md").write_text("\n".join(md) + "\n")
    print(f"wrote {args.docs / 'loss-study.md'} and {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
