"""Generated cooperative missions (tests/generators/missions.py) through the full stack: every seed in
lockstep with real SITL processes, MAVLink and the Zenoh bus, in parallel worker processes; prints the
issue-10 targets table (true progress spread after convergence, max |v_corr| after convergence in % of
U_nominal, completion) per seed and the worst per loss class.

    .venv/bin/python -m bench.generated_missions --seeds 100-119 --jobs 2
    .venv/bin/python -m bench.generated_missions --seeds 5 --loss bernoulli:0.9
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from groundstation.outputs.sweep import run_many
from tests.generators.missions import generate, loss_level

REPO = Path(__file__).resolve().parent.parent
# The targets: spread after convergence <= 0.5 s up to 50 % Bernoulli and Gilbert-Elliott, <= 1 s
# at 90 % Bernoulli; max |v_corr| after convergence <= 5 % of U_nominal; every segment completed.
SPREAD_TARGET_S = {"low": 0.5, "high": 1.0}
V_CORR_TARGET_PCT = 5.0


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def parse_loss(text: str | None) -> dict | None:
    if text is None:
        return None
    kind, _, rest = text.partition(":")
    if kind == "none":
        return {"kind": "none"}
    if kind == "bernoulli":
        return {"kind": "bernoulli", "p": float(rest)}
    rate, _, burst = rest.partition("/")
    return {"kind": "gilbert_elliott", "mean_loss_rate": float(rate), "mean_burst_length": float(burst)}


def describe_loss(loss: dict) -> str:
    if loss["kind"] == "bernoulli":
        return f"B {loss['p']:.2f}"
    if loss["kind"] == "gilbert_elliott":
        return f"GE {loss['mean_loss_rate']:.2f}/{loss['mean_burst_length']:g}"
    return "none"


def verdict(mission: dict, summary: dict) -> dict:
    """The targets of one run, from its summary's truth figures."""
    truth = summary["truth"]
    level = loss_level(mission)
    spread = truth["spread_after_convergence_max_s"]
    pct = truth["max_abs_v_corr_after_convergence_pct"]
    done = summary["all_segments_completed"]
    ok = (
        done
        and spread is not None
        and spread <= SPREAD_TARGET_S[level]
        and pct is not None
        and pct <= V_CORR_TARGET_PCT
    )
    return {
        "seed": mission["name"],
        "vehicles": len(mission["vehicles"]),
        "loss": describe_loss(mission["network"]["loss"]),
        "level": level,
        "delay_ms": mission["network"]["delay_ms"] + mission["network"]["jitter_ms"],
        "topology": mission["coordination"]["topology"],
        "converge_s": truth["time_to_converge_s"],
        "spread_max_s": spread,
        "spread_rms_s": truth["spread_after_convergence_rms_s"],
        "v_corr_pct": pct,
        "all_done": done,
        "not_finished": sorted({v for row in summary["completion"] for v in row["not_finished"]}),
        "msgs_per_s": summary["messages"]["sent_per_s"],
        "ok": ok,
    }


def _f(x, d=2) -> str:
    return "-" if x is None else f"{x:.{d}f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100-109")
    ap.add_argument("--loss", default=None, help="none | bernoulli:P | ge:RATE/BURST (default: the seed's)")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "generated")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    loss = parse_loss(args.loss)
    missions = [generate(s, loss=loss) for s in seeds]
    work = [(m["name"], m, str(args.runs / m["name"]), False) for m in missions]
    t0 = time.monotonic()
    summaries = run_many(work, args.jobs)
    wall = time.monotonic() - t0
    rows = [verdict(m, s) for m, s in zip(missions, summaries, strict=True)]
    print(f"{len(rows)} runs in {wall:.0f} s")
    print(
        "| seed | n | loss | delay+jitter ms | topology | converge s | spread max s | spread RMS s | "
        "max v_corr % U | all segments | msgs/s | ok |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['seed']} | {r['vehicles']} | {r['loss']} | {r['delay_ms']:.0f} | {r['topology']} | "
            f"{_f(r['converge_s'], 1)} | {_f(r['spread_max_s'], 3)} | {_f(r['spread_rms_s'], 3)} | "
            f"{_f(r['v_corr_pct'])} | {'yes' if r['all_done'] else 'NO ' + ','.join(r['not_finished'])} | "
            f"{r['msgs_per_s']:.1f} | {'yes' if r['ok'] else 'NO'} |"
        )
    for level in ("low", "high"):
        sub = [r for r in rows if r["level"] == level]
        if not sub:
            continue
        worst_spread = max((r["spread_max_s"] for r in sub if r["spread_max_s"] is not None), default=None)
        worst_v = max((r["v_corr_pct"] for r in sub if r["v_corr_pct"] is not None), default=None)
        print(
            f"worst {level} loss ({len(sub)} runs): spread {_f(worst_spread, 3)} s (target "
            f"{SPREAD_TARGET_S[level]} s), v_corr {_f(worst_v)} % (target {V_CORR_TARGET_PCT} %), "
            f"all segments {sum(r['all_done'] for r in sub)}/{len(sub)}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
