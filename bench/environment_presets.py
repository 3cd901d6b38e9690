"""Missions under every [environment] preset, side by side (on demand, not a test; for docs/results.md).

    nice -n 15 .venv/bin/python -m bench.environment_presets [--missions table9_asv_arcs ...]
        [--presets ideal calm moderate rough] [--out /tmp/presets] [--step-cost]

Each mission runs in lockstep under each preset (``groundstation run --environment``, one run at a time);
the table gives per vehicle class the worst cross-track RMS and maximum on arcs and lines, whether every
segment was completed, and the arc completion spread. ``--step-cost`` also prints what one physics step
of the disturbances costs (the per-step sample and the vehicle's feel(), per preset).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
MISSIONS = ("table9_asv_arcs", "table10_quad_arcs", "asv2_quad2_lawnmower_modified",
            "quad2_concentric_arcs")
PRESETS = ("ideal", "calm", "moderate", "rough")


def _worst(summary: dict, vclass: str, key: str) -> float | None:
    values = [v[key] for v in summary["vehicles"].values() if v["class"] == vclass and v.get(key) is not None]
    return max(values) if values else None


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
        d = Disturbances(Environment(), 0.01, 1)
        d.configure(EnvironmentSettings.from_params(values.__getitem__))
        n = 20_000
        t0 = time.perf_counter()
        for k in range(n):
            if d.active:
                d.sample(k * 0.01, nav)
        per = (time.perf_counter() - t0) / n * 1e6
        print(f"disturbance sample per physics step, preset {name:<9} {per:7.2f} us (active: {d.active})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", nargs="*", default=list(MISSIONS))
    ap.add_argument("--presets", nargs="+", default=list(PRESETS))
    ap.add_argument("--out", type=Path, default=Path("/tmp/coopsim-presets"))
    ap.add_argument("--step-cost", action="store_true")
    args = ap.parse_args()
    if args.step_cost:
        step_cost(args.presets)
    header = (f"{'mission':<32} {'preset':<9} {'class':<5}{'rms arc':>10}{'max arc':>10}{'rms line':>10}"
              f"{'max line':>10} {'all segs':>8} {'arc spread':>10} {'wall':>7}")
    print(header)
    for mission in args.missions:
        for preset in args.presets:
            summary, wall, error = _run(mission, preset, args.out / mission / preset)
            if summary is None:
                print(f"{mission:<32} {preset:<9} failed: {error}")
                continue
            classes = sorted({v["class"] for v in summary["vehicles"].values()})
            for vclass in classes:
                worst = [_fmt(_worst(summary, vclass, f"{m}_cross_track_{k}_m"))
                         for k in ("arc", "line") for m in ("rms", "max")]
                cells = "".join(f"{w:>10}" for w in worst)
                done = str(summary.get("all_segments_completed"))
                spread = _fmt(summary.get("max_arc_completion_spread_s"))
                print(f"{mission:<32} {preset:<9} {vclass:<5}{cells} {done:>8} {spread:>10} {wall:6.0f}s")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
