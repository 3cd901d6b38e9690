"""Conflict missions (tests/generators/conflicts.py) through the full stack, with the safety filter on
and off: prints, per geometry, class and loss, the minimum TRUE separation against the mission's
minimum and the collision distance, whether every vehicle completed, and the time lost to the conflict
(the last vehicle's finish with safety on minus the same mission's without safety, whose vehicles pass
through each other). The table in docs/results.md ("Keeping vehicles apart").

    .venv/bin/python -m bench.conflicts --seeds 1 --jobs 2
    .venv/bin/python -m bench.conflicts --seeds 1-3 --kinds crossing,head_on --classes quad
    .venv/bin/python -m bench.conflicts --broadcast event --losses bernoulli50,ge30x20
    .venv/bin/python -m bench.conflicts --kinds crossing --classes asv_quad_low,asv_quad_high
    .venv/bin/python -m bench.conflicts --environment moderate   # navigating on standard GNSS (S4g)

Classes: asv, quad (two of one class), asv_quad_low / asv_quad_high (an ASV crossed by a quadcopter at
1 m, below the pair's 1.43 m minimum, or at 6 m, above the 3 m surface clearance: out of scope, the
separation column then says "-"); asv_quad_* fly the crossing only, other kinds are skipped for them.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench.generated_missions import parse_seeds
from groundstation.outputs.sweep import run_many
from tests.generators.conflicts import KINDS, conflict

LOSSES = {
    "none": None,
    "bernoulli50": {"kind": "bernoulli", "p": 0.5},
    "ge30x20": {"kind": "gilbert_elliott", "mean_loss_rate": 0.3, "mean_burst_length": 20.0},
}


def _finish_s(summary: dict) -> float | None:
    times = [
        v["segment_completion_s"][-1] if v["segment_completion_s"] else None
        for v in summary["vehicles"].values()
    ]
    return None if None in times else max(times)


MIXED_ALTITUDES_M = {"asv_quad_low": 1.0, "asv_quad_high": 6.0}


ENVIRONMENT = {"preset": "ideal"}  # set by --environment


def _conflict(kind: str, vclass: str, seed: int, **kw) -> dict:
    if vclass in MIXED_ALTITUDES_M:
        m = conflict(kind, "asv_quad", seed, altitude_m=MIXED_ALTITUDES_M[vclass], **kw)
    else:
        m = conflict(kind, vclass, seed, **kw)
    m["environment"] = dict(ENVIRONMENT)
    return m


def _mission(kind: str, vclass: str, seed: int, loss: str, broadcast: str) -> dict:
    m = _conflict(kind, vclass, seed, loss=LOSSES[loss])
    m["coordination"]["broadcast"] = broadcast
    return m


def _m(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--classes", default="asv,quad")
    ap.add_argument("--losses", default=",".join(LOSSES))
    ap.add_argument("--broadcast", default="periodic", help="periodic, event or both: periodic,event")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--environment",
        default="ideal",
        help="[environment] preset of every mission (docs/environment.md); the separations are the TRUE ones",
    )
    args = ap.parse_args(argv)
    ENVIRONMENT["preset"] = args.environment
    cases = [
        (k, c, s, loss, b)
        for s in parse_seeds(args.seeds)
        for k in args.kinds.split(",")
        for c in args.classes.split(",")
        for loss in args.losses.split(",")
        for b in args.broadcast.split(",")
        if k == "crossing" or c not in MIXED_ALTITUDES_M
    ]
    offs = sorted({(k, c, s) for k, c, s, _, _ in cases})
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        work = [
            (
                f"{k}-{c}-{s}-{loss}-{b}",
                _mission(k, c, s, loss, b),
                str(base / f"{k}-{c}-{s}-{loss}-{b}"),
                False,
            )
            for k, c, s, loss, b in cases
        ] + [
            (
                f"{k}-{c}-{s}-off",
                _conflict(k, c, s, safety={"enabled": False}),
                str(base / f"{k}-{c}-{s}-off"),
                False,
            )
            for k, c, s in offs
        ]
        summaries = dict(
            zip([w[0] for w in work], run_many(work, jobs=args.jobs, progress=True), strict=True)
        )
    print(
        "| geometry | class | seed | loss | broadcast | min separation on [m] | at [s] | minimum [m] "
        "| off [m] | collision [m] | completed | time lost [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for k, c, s, loss, b in cases:
        on, off = summaries[f"{k}-{c}-{s}-{loss}-{b}"], summaries[f"{k}-{c}-{s}-off"]
        failed = on.get("error") or off.get("error")
        if failed:  # a run that did not finish: its row says so, the table goes on
            print(f"| {k} | {c} | {s} | {loss} | {b} | run failed: {failed} |||||||")
            continue
        (p_on,) = on["separation"]["pairs"].values()
        (p_off,) = off["separation"]["pairs"].values()
        f_on, f_off = _finish_s(on), _finish_s(off)
        lost = f"{f_on - f_off:.1f}" if f_on is not None and f_off is not None else "-"
        print(
            f"| {k} | {c} | {s} | {loss} | {b} | {_m(p_on['min_separation_m'])} | "
            f"{'-' if p_on['at_s'] is None else format(p_on['at_s'], '.1f')} | "
            f"{p_on['required_m']:.2f} | {_m(p_off['min_separation_m'])} | {p_on['collision_m']:.2f} | "
            f"{'yes' if on['all_segments_completed'] else 'NO'} | {lost} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
