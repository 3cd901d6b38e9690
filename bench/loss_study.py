"""Packet-loss study: the 2 ASV + 2 quad lawnmower against Bernoulli loss 0-50 % and Gilbert-Elliott
bursts, for each coordination law. Writes docs/loss-study.md and docs/figures/loss-study.png.

The grid is the sweep spec missions/sweeps/loss_study.toml, run with groundstation.sweep.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from groundstation.sweep import load_spec, run_sweep  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", type=Path, default=REPO / "missions" / "sweeps" / "loss_study.toml")
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "loss-study")
    ap.add_argument("--docs", type=Path, default=REPO / "docs")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    spec = load_spec(args.spec)
    rows = run_sweep(spec, args.runs, args.jobs)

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
        (axes[0], "max arc-completion spread", "s"),
        (axes[1], "RMS coordination error", "-"),
    ):
        ax.set_xticks(range(len(losses)))
        ax.set_xticklabels([lbl.replace("kind=", "").replace(" ", "\n") for lbl in losses], fontsize=8)
        ax.set_title(title)
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend(title="coordination law")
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
