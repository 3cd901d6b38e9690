"""Path builders: the report's lawnmower (eq. 69), racetrack (eq. 70) and n parallel lawnmowers with
concentric arcs, as :class:`groundstation.mission.path.Path` objects."""

from __future__ import annotations

import math

from groundstation.mission.path import Arc, Line, Path, PathError, Point, Segment


def _turn_sign(first_turn: str) -> int:
    if first_turn == "ccw":
        return -1
    if first_turn == "cw":
        return 1
    raise PathError(f"first_turn = {first_turn!r}: use 'ccw' (port, the report's layout) or 'cw' (starboard)")


def _snap(north_m: float, east_m: float) -> Point:
    # cos(pi/2) is 6e-17, not 0: round builder waypoints to the nanometre so they read as the report's.
    return (round(north_m, 9) + 0.0, round(east_m, 9) + 0.0)


def _lawnmower_segments(
    swath_m: float,
    arc_diameters_m: tuple[float, float],
    segments: int,
    start: Point,
    heading_rad: float,
    first_turn: str,
    repeat_same_turn: bool,
) -> list[Segment]:
    if not swath_m > 0.0:
        raise PathError(f"swath_m = {swath_m} must be > 0")
    if not all(d > 0.0 for d in arc_diameters_m):
        raise PathError(f"arc diameters {arc_diameters_m} m must be > 0")
    if segments < 1:
        raise PathError(f"segments = {segments} must be >= 1")
    s = _turn_sign(first_turn)
    hn, he = math.cos(heading_rad), math.sin(heading_rad)
    # Step direction between lines: +90 deg of heading toward the first turn (port for 'ccw').
    sn, se = math.cos(heading_rad + s * math.pi / 2.0), math.sin(heading_rad + s * math.pi / 2.0)
    out: list[Segment] = []
    n, e = start
    up = True
    arc_count = 0
    for k in range(segments):
        if k % 2 == 0:  # line along +heading or -heading
            sign = 1.0 if up else -1.0
            end = _snap(n + sign * swath_m * hn, e + sign * swath_m * he)
            out.append(Line((n, e), end))
            n, e = end
        else:
            d = arc_diameters_m[arc_count % 2]
            direction = s if (repeat_same_turn or arc_count % 2 == 0) else -s
            end = _snap(n + d * sn, e + d * se)
            if repeat_same_turn and arc_count % 2 == 1:
                end = _snap(n - d * sn, e - d * se)  # racetrack: the second arc comes back
            out.append(Arc.from_endpoints((n, e), end, direction))
            n, e = end
            arc_count += 1
            up = not up
    return out


def lawnmower(
    swath_m: float,
    arc_diameter_m: float,
    segments: int,
    start: Point = (0.0, 0.0),
    heading_rad: float = math.pi / 2.0,
    first_turn: str = "ccw",
) -> Path:
    """Report eq. 69: lines of ``swath_m`` alternately along +heading and -heading, joined by half circles of
    ``arc_diameter_m`` that step sideways; ``segments`` counts lines and arcs (line, arc, line, arc, ...).

    Defaults are the report's layout mapped to NED: start at home, lines along +/- east, arcs stepping north
    (+X), so the first (top) arc turns to port (the report's "CW", our 'ccw') and the next to starboard.
    """
    return Path(
        _lawnmower_segments(
            swath_m, (arc_diameter_m, arc_diameter_m), segments, start, heading_rad, first_turn, False
        )
    )


def multi_lawnmower(
    n: int,
    swath_m: float,
    min_arc_diameter_m: float,
    lateral_offset_m: float,
    segments: int,
    start: Point = (0.0, 0.0),
    heading_rad: float = math.pi / 2.0,
    first_turn: str = "ccw",
) -> list[Path]:
    """n parallel lawnmowers with concentric arcs (docs/reference/report-code.md §5,
    waypointsMultiLawnmower).

    Vehicle j = 1..n starts ``(j-1) * lateral_offset_m`` from ``start`` in the step direction. Its first-turn
    (the report's CW, top) arcs have diameter d_min + (n - j) 2 l_off and its second-turn (CCW, bottom) arcs
    d_min + (j - 1) 2 l_off, so every arc of one turn shares a centre and the order of the vehicles flips on
    each arc. Returns the paths in vehicle order.
    """
    if n < 1:
        raise PathError(f"n = {n} vehicles must be >= 1")
    if lateral_offset_m < 0.0:
        raise PathError(f"lateral_offset_m = {lateral_offset_m} must be >= 0")
    s = _turn_sign(first_turn)
    sn, se = math.cos(heading_rad + s * math.pi / 2.0), math.sin(heading_rad + s * math.pi / 2.0)
    paths = []
    for j in range(1, n + 1):
        off = (j - 1) * lateral_offset_m
        d_top = min_arc_diameter_m + (n - j) * 2.0 * lateral_offset_m
        d_bottom = min_arc_diameter_m + (j - 1) * 2.0 * lateral_offset_m
        start_j = (start[0] + off * sn, start[1] + off * se)
        paths.append(
            Path(
                _lawnmower_segments(
                    swath_m, (d_top, d_bottom), segments, start_j, heading_rad, first_turn, False
                )
            )
        )
    return paths


def racetrack(
    swath_m: float,
    arc_diameter_m: float,
    segments: int = 4,
    start: Point = (0.0, 0.0),
    heading_rad: float = math.pi / 2.0,
    first_turn: str = "ccw",
) -> Path:
    """Report eq. 70: line, half circle, line back, half circle back to the start, repeated; ``segments``
    counts lines and arcs (4 = one lap). Both arcs turn the same way, so the loop closes on itself."""
    return Path(
        _lawnmower_segments(
            swath_m, (arc_diameter_m, arc_diameter_m), segments, start, heading_rad, first_turn, True
        )
    )
