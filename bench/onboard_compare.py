"""Ground-station path following beside the same paths flown onboard in AUTO, for docs/results.md.

Runs a mission twice in lockstep through the whole stack: ``groundstation run MISSION`` (path following
and coordination on the ground station) and ``groundstation run MISSION --onboard`` (each path uploaded
as a mission of lines and chords, flown by the vehicle's AUTO). Prints a markdown section and, with
``--write``, puts it into docs/results.md between the markers below (``make results`` keeps it).

    python -m bench.onboard_compare [--mission missions/asv2_quad2_lawnmower_modified.toml] [--write]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from groundstation.mission.export import DEFAULT_CHORD_ERROR_M

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "docs" / "results.md"
BEGIN = "<!-- onboard-comparison: written by bench/onboard_compare.py -->"
END = "<!-- end of onboard-comparison -->"
DEMO = REPO / "missions" / "asv2_quad2_lawnmower_modified.toml"


INTRO = " ".join(
    """`{mission}` twice in lockstep (`python -m bench.onboard_compare`): path following and coordination on
the ground station (`groundstation run`), then each vehicle's path uploaded as an ArduPilot mission and
flown in AUTO (`groundstation run --onboard`: lines as waypoints, arcs as chords within {chord:g} m, as
`groundstation export` writes them). Same vehicles, starts, bring-up, nominal speeds, tracker and metrics.
Each cell: ground station / onboard, metres. Wall time {w1:.0f} s and {w2:.0f} s.""".split()
)
TABLE_HEAD = """| vehicle | class | RMS e lines | max e lines | RMS e arcs | max e arcs | segments done |
|---|---|---|---|---|---|---|"""
SHOWS = """
What it shows:

- On board each vehicle follows its path at its own nominal speed and nothing else: AUTO does not know
  where the other vehicles are, so they complete each segment apart by the difference of their lane
  lengths over the speed: 75 s after the first arc (inner and outer lanes 6 m apart: pi x 6 m at
  0.25 m/s), back under a second after the second arc, which turns the other way; the ground station's
  coordination (the schedule's speed profile and PI consensus, docs/coordination.md) keeps it at a frame
  or two. Coordination is not possible onboard.
- The cross-track errors on board are one to two orders of magnitude above the ground station's: the
  arcs are flown as chords (each up to the chord error off the arc), the autopilot turns at each
  waypoint once within WP_RADIUS or past it instead of following the curvature (the ground station's
  guidance has curvature feed-forward), and the boat's L1 track control and the copter's waypoint
  reference lag each corner. They stay a fraction of a metre: the exported files fly the same lawnmower
  on an ArduPilot vehicle.
- With the demo's 740 s (issue 10's schedule) every vehicle counts its last segment done on board too,
  the boats 33 s after the quadcopters; in the earlier 660 s version the boats' last segment did not
  count (AUTO reaches its last waypoint within WP_RADIUS, 1 m, and holds there, NAV_LOITER_UNLIM, a few
  centimetres short of the path's end, which the tracker, gamma >= 1, does not count; the ground
  station's hold command drives to the end point itself). Why they now reach it was not investigated.
"""


def run(mission: Path, out: Path, onboard: bool) -> tuple[dict, float]:
    cmd = [
        sys.executable,
        "-m",
        "groundstation.cli",
        "run",
        str(mission),
        "--lockstep",
        "--port-base",
        "auto",
        "--out",
        str(out),
        "--quiet",
        "--no-record",
    ]
    if onboard:
        cmd.append("--onboard")
    t0 = time.monotonic()
    subprocess.run(cmd, check=True, cwd=REPO, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text()), time.monotonic() - t0


def section(mission: Path, gs: dict, ob: dict, walls: tuple[float, float]) -> str:
    rows = []
    for vid, g in gs["vehicles"].items():
        o = ob["vehicles"][vid]
        rows.append(
            f"| {vid} | {g['class']} | {g['rms_cross_track_line_m']:.3f} / {o['rms_cross_track_line_m']:.3f} "
            f"| {g['max_cross_track_line_m']:.3f} / {o['max_cross_track_line_m']:.3f} "
            f"| {g['rms_cross_track_arc_m']:.3f} / {o['rms_cross_track_arc_m']:.3f} "
            f"| {g['max_cross_track_arc_m']:.3f} / {o['max_cross_track_arc_m']:.3f} "
            f"| {g['completed_segments']} / {o['completed_segments']} |"
        )
    spread_g = ", ".join(f"{s:.1f}" for s in gs["completion_spread_s"])
    spread_o = ", ".join(f"{s:.1f}" for s in ob["completion_spread_s"])
    intro = INTRO.format(
        mission=mission.relative_to(REPO), chord=DEFAULT_CHORD_ERROR_M, w1=walls[0], w2=walls[1]
    )
    spreads = f"Segment completion spread (last minus first vehicle), s: ground station {spread_g}; "
    spreads += f"onboard {spread_o}."
    lines = [
        BEGIN,
        "## Ground-station path following beside onboard AUTO",
        "",
        intro,
        "",
        TABLE_HEAD,
        *rows,
        "",
    ]
    lines += [spreads, "", SHOWS.strip(), END]
    return "\n".join(lines) + "\n"


def write(text: str, path: Path = RESULTS) -> None:
    doc = path.read_text()
    if BEGIN in doc:
        head, rest = doc.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        doc = head + text + ("\n" + tail if tail else "")
    else:
        doc = doc.rstrip("\n") + "\n\n" + text
    path.write_text(doc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path, default=DEMO)
    ap.add_argument("--write", action="store_true", help=f"update {RESULTS.relative_to(REPO)}")
    args = ap.parse_args(argv)
    mission = args.mission.resolve()
    with tempfile.TemporaryDirectory(prefix="onboard-compare-") as tmp:
        gs, w1 = run(mission, Path(tmp) / "gs", onboard=False)
        ob, w2 = run(mission, Path(tmp) / "onboard", onboard=True)
    text = section(mission, gs, ob, (w1, w2))
    print(text)
    if args.write:
        write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
