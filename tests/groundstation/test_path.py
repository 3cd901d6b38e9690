"""Path geometry: projections, signs, gamma by projection, tracker switching, builders.

Includes the cases that broke the report's Matlab code (docs/reference/report-code.md §5): lines of
non-unit slope, lines parallel to an axis, arcs not centred on Y = 0, gamma by distance instead of
projection, overshoot at a segment end, arcs of both directions.
"""

from __future__ import annotations

import math

import pytest

from groundstation.angles import wrap_pi
from groundstation.mission.builders import lawnmower, multi_lawnmower, racetrack
from groundstation.mission.path import Arc, Line, Path, PathError, PathTracker

TOL = 1e-9


def brute_nearest(seg, north, east, samples=20001):
    """Nearest point by dense sampling: the independent reference for the closed-form projection."""
    best = None
    for k in range(samples):
        p = seg.point_at(k / (samples - 1))
        d = math.hypot(north - p[0], east - p[1])
        if best is None or d < best[0]:
            best = (d, p, k / (samples - 1))
    return best


def side_of(seg, gamma, north, east):
    """+1 if the point is to starboard of the direction of travel at ``gamma``, -1 to port."""
    p = seg.point_at(gamma)
    h = seg.heading_at(gamma)
    # starboard normal of heading h is (-sin h, cos h)
    return math.copysign(1.0, -(north - p[0]) * math.sin(h) + (east - p[1]) * math.cos(h))


@pytest.mark.parametrize(
    "start,end",
    [
        ((0.0, 0.0), (10.0, 3.0)),  # slope 0.3: the code's nearest-point formula is exact only for slope 1
        ((2.0, -1.0), (-4.0, 7.0)),  # negative slope, heading into the south-east quadrant
        ((0.0, 0.0), (0.0, 25.0)),  # along +east (the report's "vertical" +Y line)
        ((25.0, 25.0), (25.0, 0.0)),  # along -east
        ((0.0, 0.0), (30.0, 0.0)),  # along +north
        ((5.0, 1.0), (-20.0, 1.0)),  # along -north
    ],
)
def test_line_projection_matches_brute_force_and_sign(start, end):
    line = Line(start, end)
    for north, east in [(3.0, 2.0), (-1.0, 6.0), (7.5, -4.0), (1.0, 1.0)]:
        proj = line.project(north, east)
        d, p, g = brute_nearest(line, north, east)
        assert math.hypot(proj.nearest_north_m - p[0], proj.nearest_east_m - p[1]) < 2e-3
        assert proj.distance_m == pytest.approx(d, abs=1e-6)
        if 0.0 < proj.gamma_raw < 1.0:
            assert abs(proj.cross_track_error_m) == pytest.approx(d, abs=1e-6)
            if d > 1e-6:
                assert math.copysign(1.0, proj.cross_track_error_m) == side_of(line, g, north, east)
        assert proj.path_heading_rad == pytest.approx(math.atan2(end[1] - start[1], end[0] - start[0]))
        assert proj.curvature_1pm == 0.0


def test_line_sign_convention_starboard_positive():
    heading_north = Line((0.0, 0.0), (10.0, 0.0))
    assert heading_north.project(5.0, 1.0).cross_track_error_m == pytest.approx(1.0)  # east = starboard
    assert heading_north.project(5.0, -1.0).cross_track_error_m == pytest.approx(-1.0)
    heading_east = Line((0.0, 0.0), (0.0, 10.0))
    assert heading_east.project(-2.0, 5.0).cross_track_error_m == pytest.approx(2.0)  # south = starboard


def test_line_gamma_is_projection_not_distance_from_start():
    line = Line((0.0, 0.0), (0.0, 10.0))
    proj = line.project(3.0, 5.0)
    assert proj.gamma == pytest.approx(0.5, abs=TOL)  # eq. 72 by projection
    assert math.hypot(3.0, 5.0) / 10.0 == pytest.approx(0.583, abs=1e-3)  # what the report's code gave
    before = line.project(1.0, -2.0)
    assert before.gamma_raw == pytest.approx(-0.2) and before.gamma == 0.0
    past = line.project(0.0, 12.0)
    assert past.gamma_raw == pytest.approx(1.2) and past.gamma == 1.0


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("centre", [(0.0, 0.0), (12.5, 25.0), (-40.0, 7.0)])
def test_arc_projection_both_directions_any_centre(direction, centre):
    r = 6.0
    start = (centre[0] - r, centre[1])
    end = (centre[0] + r, centre[1])
    arc = Arc.from_endpoints(start, end, direction)
    assert arc.centre == pytest.approx(centre)
    assert arc.curvature_1pm == pytest.approx(direction / r)
    assert arc.length_m == pytest.approx(math.pi * r)
    # The report's eq. 66 in NED: tangent = radial angle + direction * 90 deg.
    assert wrap_pi(arc.start_heading_rad - (math.pi + direction * math.pi / 2)) == pytest.approx(0.0, abs=TOL)
    for gamma in (0.1, 0.25, 0.5, 0.8):
        a = arc.start_angle_rad + gamma * arc.sweep_rad
        for dr in (1.5, -1.5):  # outside and inside the circle
            north = centre[0] + (r + dr) * math.cos(a)
            east = centre[1] + (r + dr) * math.sin(a)
            proj = arc.project(north, east)
            assert proj.gamma == pytest.approx(gamma, abs=1e-9)  # eq. 71: theta / theta_total
            assert abs(proj.cross_track_error_m) == pytest.approx(1.5, abs=1e-9)
            assert math.copysign(1.0, proj.cross_track_error_m) == side_of(arc, gamma, north, east)
            assert proj.path_heading_rad == pytest.approx(arc.heading_at(gamma), abs=1e-9)
            d, _p, _g = brute_nearest(arc, north, east)
            assert proj.distance_m == pytest.approx(d, abs=1e-5)


def test_top_arc_of_lawnmower_has_both_signs():
    # The report's code took e >= 0 on every arc not centred on Y = 0 (the lawnmower's top arcs).
    path = lawnmower(25.0, 25.0, 5)
    top = path[1]
    assert isinstance(top, Arc) and top.centre == pytest.approx((12.5, 25.0))
    outside = top.project(12.5, 25.0 + 12.5 + 1.0)  # 1 m beyond the arc's apex (east)
    inside = top.project(12.5, 25.0 + 12.5 - 1.0)
    # The top arc turns to port (ccw), so its centre is to port: outside = starboard.
    assert outside.cross_track_error_m == pytest.approx(1.0)
    assert inside.cross_track_error_m == pytest.approx(-1.0)
    assert outside.gamma == pytest.approx(0.5)


def test_arc_overshoot_reads_gamma_above_one_and_before_start_below_zero():
    arc = Arc.from_endpoints((0.0, 25.0), (25.0, 25.0), -1)
    past = arc.project(27.0, 23.0)  # beyond the end, heading west
    assert past.gamma_raw > 1.0 and past.gamma == 1.0
    before = arc.project(-2.0, 23.0)  # short of the start, still on the line below it
    assert before.gamma_raw < 0.0 and before.gamma == 0.0


def test_arc_with_explicit_centre_and_sweep_below_half_circle():
    arc = Arc.from_endpoints((10.0, 0.0), (0.0, 10.0), 1, centre=(0.0, 0.0))  # quarter circle, clockwise
    assert arc.sweep_rad == pytest.approx(math.pi / 2)
    assert arc.length_m == pytest.approx(5.0 * math.pi)
    mid = arc.project(10.0 * math.cos(math.pi / 4), 10.0 * math.sin(math.pi / 4))
    assert mid.gamma == pytest.approx(0.5)
    with pytest.raises(PathError, match="move the centre"):
        Arc.from_endpoints((10.0, 0.0), (0.0, 12.0), 1, centre=(0.0, 0.0))


def test_path_continuity_and_heading_checks():
    with pytest.raises(PathError, match=r"segment 1 starts at \(0, 11\).*segment 0 ends at \(0, 10\)"):
        Path([Line((0.0, 0.0), (0.0, 10.0)), Line((0.0, 11.0), (5.0, 11.0))])
    corner = [Line((0.0, 0.0), (0.0, 10.0)), Line((0.0, 10.0), (10.0, 10.0))]
    Path(corner)  # position-continuous is enough by default
    with pytest.raises(PathError, match="segment 1 starts with heading 0.000 deg"):
        Path(corner, heading_tol_rad=math.radians(1.0))
    Path(lawnmower(20.0, 20.0, 9).segments, heading_tol_rad=1e-9)  # the builder joins tangentially


def test_lawnmower_waypoints_match_eq69_in_ned():
    L, d = 25.0, 25.0
    path = lawnmower(L, d, 5)
    # eq. 69 waypoints (x, y) -> (north, east): (0,0) (0,L) (d,L) (d,0) (2d,0), then (2d, L).
    joints = [path[0].start] + [s.end for s in path.segments]
    assert joints == [(0.0, 0.0), (0.0, L), (d, L), (d, 0.0), (2 * d, 0.0), (2 * d, L)]
    assert [type(s).__name__ for s in path.segments] == ["Line", "Arc", "Line", "Arc", "Line"]
    assert [s.direction for s in path.segments if isinstance(s, Arc)] == [-1, 1]
    assert path.length_m == pytest.approx(3 * L + math.pi * d)
    assert math.degrees(path.start_heading_rad) == pytest.approx(90.0)


def test_quad_lawnmower_segment_end_times_match_report():
    # Fig. 17/18: L 20, d 20, 0.25 m/s -> segment ends predicted 80 / 205.7 / 285.7 / 411.3 s
    # (report: transients at 80, 205, 290 and 410 s).
    path = lawnmower(20.0, 20.0, 5)
    ends_s = [c / 0.25 for c in path.cumulative_m[1:5]]
    assert ends_s == pytest.approx([80.0, 205.66, 285.66, 411.33], abs=0.01)


def test_multi_lawnmower_concentric_arcs_per_seed_code():
    n, L, d_min, l_off = 4, 20.0, 25.0, 2.0
    paths = multi_lawnmower(n, L, d_min, l_off, 5)
    top_centres, bottom_centres = set(), set()
    for j, p in enumerate(paths, start=1):
        assert p.start == pytest.approx(((j - 1) * l_off, 0.0))
        top, bottom = p[1], p[3]
        assert top.diameter_m == pytest.approx(d_min + (n - j) * 2 * l_off)
        assert bottom.diameter_m == pytest.approx(d_min + (j - 1) * 2 * l_off)
        assert top.direction == -1 and bottom.direction == 1
        top_centres.add((round(top.centre[0], 9), round(top.centre[1], 9)))
        bottom_centres.add((round(bottom.centre[0], 9), round(bottom.centre[1], 9)))
        assert p.end[0] == pytest.approx((j - 1) * l_off + 2 * d_min + (n - 1) * 2 * l_off)
    assert top_centres == {(d_min / 2 + (n - 1) * l_off, L)}
    assert len(bottom_centres) == 1
    # Vehicle 1 is outermost on top arcs and innermost on bottom arcs.
    assert paths[0][1].diameter_m > paths[-1][1].diameter_m
    assert paths[0][3].diameter_m < paths[-1][3].diameter_m


def test_racetrack_closes_on_itself():
    path = racetrack(30.0, 24.0, 8)
    assert path[3].end == pytest.approx((0.0, 0.0), abs=1e-9)
    assert path.end == pytest.approx((0.0, 0.0), abs=1e-9)
    assert all(s.direction == -1 for s in path.segments if isinstance(s, Arc))
    assert path.length_m == pytest.approx(2 * (2 * 30.0 + math.pi * 24.0))
    Path(path.segments, heading_tol_rad=1e-9)


def test_gamma_total_by_count_and_length():
    path = lawnmower(20.0, 20.0, 5)
    assert path.gamma_total(2, 0.5, by="count") == pytest.approx(2.5 / 5)
    by_len = path.gamma_total(1, 0.5, by="length")
    assert by_len == pytest.approx((20.0 + 0.5 * math.pi * 10.0) / path.length_m)
    assert path.progress_table("length")[-1] == pytest.approx(1.0)


def test_tracker_switches_on_overshoot_without_skipping():
    path = lawnmower(25.0, 25.0, 5)
    tr = PathTracker(path)
    assert tr.update(0.0, 12.0).segment_index == 0
    st = tr.update(-0.3, 28.0)  # 3 m past the end of the first line, 0.3 m to starboard
    assert st.switched and st.segment_index == 1
    assert 0.0 <= st.gamma < 0.1  # starts the arc near its beginning, not at its end
    # A wild jump onto segment 3 still walks the segments in order, one per update.
    seen = [tr.update(37.5, -5.0).segment_index for _ in range(4)]
    assert seen == [2, 3, 3, 3]


def test_tracker_stuck_short_rule_moves_on_after_cutting_a_corner():
    path = Path([Line((0.0, 0.0), (0.0, 10.0)), Line((0.0, 10.0), (10.0, 10.0))])
    tr = PathTracker(path)
    tr.update(0.0, 5.0)
    st = tr.update(3.0, 9.0)  # gamma 0.9 on the first line but 1 m from the second, 0.3 along it
    assert st.segment_index == 1 and st.gamma == pytest.approx(0.3)
    assert st.cross_track_error_m == pytest.approx(-1.0)  # heading north, 1 m west = port


def test_tracker_finishes_on_last_segment_and_acceptance_distance():
    path = Path([Line((0.0, 0.0), (0.0, 10.0))])
    plain = PathTracker(path)
    assert not plain.update(0.2, 9.9).finished  # 0.1 m short: gamma < 1, no next segment
    accepting = PathTracker(path, accept_m=0.25)
    st = accepting.update(0.2, 9.9)
    assert st.finished and st.gamma == 1.0
    done = plain.update(0.0, 10.5)
    assert done.finished and done.gamma == 1.0 and done.segment_index == 0
    assert plain.update(0.0, 3.0).finished  # finishing latches
    with pytest.raises(PathError, match="accept_m"):
        PathTracker(path, accept_m=-1.0)
