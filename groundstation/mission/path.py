"""Path geometry in the horizontal NED plane: lines, arcs, paths made of them, and a tracker.

Frame: north = x, east = y (metres from the mission's home point); heading from North toward East,
``atan2(dE, dN)``, radians. Seen from above on a map (north up, east right), heading grows clockwise.

Sign conventions (the whole ground station uses these):

- Cross-track error ``e`` > 0 when the vehicle is to the RIGHT (starboard) of the direction of travel,
  e < 0 to the left. This is the report's eq. 67-68 (rotate by -psi_path, e = Y'), whose Y' axis is
  +90 deg of heading from the path, i.e. starboard; "when e is positive the yaw should be decreased".
- Arc ``direction``: +1 = clockwise seen from above (heading increases, a starboard turn), -1 =
  counter-clockwise (heading decreases, a port turn). Signed curvature = direction / radius, so
  curvature = d(heading)/d(arc length) for every segment.
- The report's (X, Y) map to (north, east) directly. Its figures are drawn x-right / y-up with angles from
  +X toward +Y, a mirror image of a map view, so the report's "CW" arcs (eq. 66: psi = theta - 90 deg,
  theta decreasing) are counter-clockwise here (direction -1, port turns) and its "CCW" arcs are
  clockwise (+1). The geometry (points, headings, lengths) is the same; only the name flips.

Progress ``gamma`` (report eq. 71-72) is by projection: theta / theta_total on arcs and the along-track
distance d / d_total on lines, not the distance from the start. ``gamma_raw`` is unclamped (< 0 before
the start, > 1 past the end); ``gamma`` is clamped to [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from groundstation.angles import TWO_PI, wrap_pi

Point = tuple[float, float]


class PathError(ValueError):
    """A path is malformed: the message names the segment and the fix."""


@dataclass(frozen=True, slots=True)
class Projection:
    """A point projected onto one segment."""

    gamma: float  # progress along the segment, clamped to [0, 1]
    gamma_raw: float  # unclamped progress (< 0 before the start, > 1 past the end)
    cross_track_error_m: float  # signed: > 0 right/starboard of the direction of travel
    path_heading_rad: float  # tangent heading at the projected point, [-pi, pi)
    curvature_1pm: float  # signed: > 0 for clockwise (starboard) turns
    nearest_north_m: float  # nearest point of the segment itself (clamped to its ends)
    nearest_east_m: float
    distance_m: float  # distance from the point to the nearest point of the segment


@dataclass(frozen=True, slots=True)
class Line:
    """Straight segment from ``start`` to ``end`` (north_m, east_m), any orientation."""

    start: Point
    end: Point

    def __post_init__(self) -> None:
        if math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]) <= 1e-9:
            raise PathError(f"line from {self.start} to {self.end} has zero length; give two distinct points")

    @property
    def length_m(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def heading_rad(self) -> float:  # eq. 64
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def start_heading_rad(self) -> float:
        return self.heading_rad

    @property
    def end_heading_rad(self) -> float:
        return self.heading_rad

    @property
    def curvature_1pm(self) -> float:
        return 0.0

    def point_at(self, gamma: float) -> Point:
        return (
            self.start[0] + gamma * (self.end[0] - self.start[0]),
            self.start[1] + gamma * (self.end[1] - self.start[1]),
        )

    def heading_at(self, gamma: float) -> float:
        return self.heading_rad

    def gamma_rate(
        self, path_heading_rad: float, cross_track_error_m: float, vn_mps: float, ve_mps: float
    ) -> float:
        """d(gamma)/dt [1/s] of a vehicle moving at (vn, ve): its along-track speed / the length (eq. 72)."""
        return (vn_mps * math.cos(path_heading_rad) + ve_mps * math.sin(path_heading_rad)) / self.length_m

    def project(self, north_m: float, east_m: float) -> Projection:
        dn_path = self.end[0] - self.start[0]
        de_path = self.end[1] - self.start[1]
        length = math.hypot(dn_path, de_path)
        tn, te = dn_path / length, de_path / length
        dn, de = north_m - self.start[0], east_m - self.start[1]
        along = dn * tn + de * te  # eq. 72: d is the projection on the line
        e = -dn * te + de * tn  # starboard normal of heading psi is (-sin psi, cos psi)
        gamma_raw = along / length
        gamma = min(1.0, max(0.0, gamma_raw))
        pn, pe = self.start[0] + gamma * dn_path, self.start[1] + gamma * de_path
        return Projection(
            gamma, gamma_raw, e, math.atan2(te, tn), 0.0, pn, pe, math.hypot(north_m - pn, east_m - pe)
        )


@dataclass(frozen=True, slots=True)
class Arc:
    """Circular segment: centre (north_m, east_m), radius, start angle and signed sweep.

    Angles of points about the centre are measured like headings, ``atan2(dE, dN)``. ``sweep_rad`` > 0 runs
    clockwise seen from above (direction +1), < 0 counter-clockwise; 0 < |sweep| < 2 pi (build a full circle
    from two arcs, so that "past the end" is never ambiguous).
    """

    centre: Point
    radius_m: float
    start_angle_rad: float
    sweep_rad: float
    # The end points as given to from_endpoints, so joints stay exact (cos/sin would move them ~1e-15 m).
    start_exact: Point | None = field(default=None, repr=False, compare=False)
    end_exact: Point | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.radius_m > 0.0:
            raise PathError(f"arc radius {self.radius_m} m must be > 0")
        if not 1e-9 < abs(self.sweep_rad) < TWO_PI - 1e-9:
            raise PathError(
                f"arc sweep {math.degrees(self.sweep_rad):.3f} deg must be non-zero and below 360 deg; "
                "split a full circle into two arcs"
            )

    @classmethod
    def from_endpoints(
        cls, start: Point, end: Point, direction: int, centre: Point | None = None, tol_m: float = 1e-6
    ) -> Arc:
        """Arc from ``start`` to ``end`` turning ``direction`` (+1 clockwise, -1 counter-clockwise seen from
        above). Without ``centre`` it is the report's half circle about the midpoint (eq. 65)."""
        if direction not in (1, -1):
            raise PathError(f"arc direction {direction!r} must be +1 (clockwise) or -1 (counter-clockwise)")
        if centre is None:
            centre = ((start[0] + end[0]) / 2.0, (start[1] + end[1]) / 2.0)
            radius = math.hypot(end[0] - start[0], end[1] - start[1]) / 2.0
            if radius <= 1e-9:
                raise PathError(f"arc from {start} to {end} has zero length; give two distinct points")
            theta0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
            return cls(centre, radius, theta0, direction * math.pi, start, end)
        radius = math.hypot(start[0] - centre[0], start[1] - centre[1])
        radius_end = math.hypot(end[0] - centre[0], end[1] - centre[1])
        if abs(radius - radius_end) > max(tol_m, 1e-9 * radius):
            raise PathError(
                f"arc centre {centre} is {radius:.6g} m from the start {start} but {radius_end:.6g} m "
                "from the "
                f"end {end}; move the centre so both distances are equal, or omit it for a half circle"
            )
        theta0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
        theta1 = math.atan2(end[1] - centre[1], end[0] - centre[0])
        sweep = (direction * (theta1 - theta0)) % TWO_PI
        if sweep <= 1e-9:
            raise PathError(
                f"arc from {start} to {end} about {centre} closes on itself; split it into two arcs"
            )
        return cls(centre, radius, theta0, direction * sweep, start, end)

    @property
    def direction(self) -> int:
        return 1 if self.sweep_rad > 0.0 else -1

    @property
    def diameter_m(self) -> float:
        return 2.0 * self.radius_m

    @property
    def length_m(self) -> float:
        return self.radius_m * abs(self.sweep_rad)

    @property
    def curvature_1pm(self) -> float:
        return self.direction / self.radius_m

    def point_at(self, gamma: float) -> Point:
        a = self.start_angle_rad + gamma * self.sweep_rad
        return (self.centre[0] + self.radius_m * math.cos(a), self.centre[1] + self.radius_m * math.sin(a))

    def heading_at(self, gamma: float) -> float:
        # eq. 66 in this frame: tangent = radial angle + 90 deg when turning clockwise, - 90 deg otherwise.
        return wrap_pi(self.start_angle_rad + gamma * self.sweep_rad + self.direction * math.pi / 2.0)

    def gamma_rate(
        self, path_heading_rad: float, cross_track_error_m: float, vn_mps: float, ve_mps: float
    ) -> float:
        """d(gamma)/dt [1/s] of a vehicle ``cross_track_error_m`` off the arc moving at (vn, ve): its angular
        rate about the centre over the sweep (eq. 71), the tangential speed (along ``path_heading_rad``,
        the tangent at its projection) over its own radius rho = R - direction e."""
        rho = max(self.radius_m - self.direction * cross_track_error_m, 0.1 * self.radius_m)
        along = vn_mps * math.cos(path_heading_rad) + ve_mps * math.sin(path_heading_rad)
        return along / (rho * abs(self.sweep_rad))

    @property
    def start(self) -> Point:
        return self.start_exact if self.start_exact is not None else self.point_at(0.0)

    @property
    def end(self) -> Point:
        return self.end_exact if self.end_exact is not None else self.point_at(1.0)

    @property
    def start_heading_rad(self) -> float:
        return self.heading_at(0.0)

    @property
    def end_heading_rad(self) -> float:
        return self.heading_at(1.0)

    def project(self, north_m: float, east_m: float) -> Projection:
        dn, de = north_m - self.centre[0], east_m - self.centre[1]
        rho = math.hypot(dn, de)
        s = self.direction
        total = abs(self.sweep_rad)
        # Angular progress in the direction of travel, in [0, 2 pi); the gap beyond the sweep is split at its
        # middle into "past the end" and "before the start", so a vehicle that overshoots reads gamma > 1.
        phi = math.atan2(de, dn) if rho > 1e-12 else self.start_angle_rad
        alpha = (s * (phi - self.start_angle_rad)) % TWO_PI
        if alpha > total + 0.5 * (TWO_PI - total):
            alpha -= TWO_PI
        gamma_raw = alpha / total  # eq. 71: theta / theta_total
        gamma = min(1.0, max(0.0, gamma_raw))
        # Centre on the starboard side for clockwise turns: outside the circle is then to port (e < 0).
        e = -s * (rho - self.radius_m)
        a_near = self.start_angle_rad + gamma * self.sweep_rad
        pn = self.centre[0] + self.radius_m * math.cos(a_near)
        pe = self.centre[1] + self.radius_m * math.sin(a_near)
        a_proj = self.start_angle_rad + s * alpha if 0.0 <= gamma_raw <= 1.0 else a_near
        return Projection(
            gamma,
            gamma_raw,
            e,
            wrap_pi(a_proj + s * math.pi / 2.0),
            s / self.radius_m,
            pn,
            pe,
            math.hypot(north_m - pn, east_m - pe),
        )


Segment = Line | Arc


class Path:
    """Consecutive segments; the end of each must be the start of the next within ``tol_m``.

    ``heading_tol_rad`` (None = not checked) also asks for heading continuity at every joint.
    """

    def __init__(
        self, segments: Sequence[Segment], tol_m: float = 1e-6, heading_tol_rad: float | None = None
    ) -> None:
        if not segments:
            raise PathError("a path needs at least one segment")
        self.segments: tuple[Segment, ...] = tuple(segments)
        for k in range(1, len(self.segments)):
            a, b = self.segments[k - 1], self.segments[k]
            gap = math.hypot(b.start[0] - a.end[0], b.start[1] - a.end[1])
            if gap > tol_m:
                raise PathError(
                    f"segment {k} starts at ({b.start[0]:.6g}, {b.start[1]:.6g}) but segment {k - 1} ends at "
                    f"({a.end[0]:.6g}, {a.end[1]:.6g}), {gap:.6g} m apart (tolerance {tol_m} m); "
                    "make each segment start where the previous one ends"
                )
            if heading_tol_rad is not None:
                turn = abs(wrap_pi(b.start_heading_rad - a.end_heading_rad))
                if turn > heading_tol_rad:
                    raise PathError(
                        f"segment {k} starts with heading {math.degrees(b.start_heading_rad):.3f} deg but "
                        f"segment {k - 1} ends with {math.degrees(a.end_heading_rad):.3f} deg; "
                        "join tangentially or relax heading_tol_rad"
                    )
        lengths = [s.length_m for s in self.segments]
        self.length_m: float = math.fsum(lengths)
        cum = [0.0]
        for length in lengths:
            cum.append(cum[-1] + length)
        self.cumulative_m: tuple[float, ...] = tuple(cum)

    def __len__(self) -> int:
        return len(self.segments)

    def __getitem__(self, index: int) -> Segment:
        return self.segments[index]

    @property
    def start(self) -> Point:
        return self.segments[0].start

    @property
    def end(self) -> Point:
        return self.segments[-1].end

    @property
    def start_heading_rad(self) -> float:
        return self.segments[0].start_heading_rad

    def progress_table(self, by: str = "length") -> tuple[float, ...]:
        """Whole-path progress at each segment boundary, 0 to 1, by arc ``length`` or segment ``count``."""
        n = len(self.segments)
        if by == "count":
            return tuple(k / n for k in range(n + 1))
        if by == "length":
            return tuple(c / self.length_m for c in self.cumulative_m)
        raise PathError(f"progress by {by!r}: use 'length' or 'count'")

    def gamma_total(self, segment_index: int, gamma: float, by: str = "length") -> float:
        """One progress over the whole path: (index + gamma) / n for ``count``, else by arc length."""
        table = self.progress_table(by)
        k = min(max(segment_index, 0), len(self.segments) - 1)
        return table[k] + gamma * (table[k + 1] - table[k])


@dataclass(frozen=True, slots=True)
class TrackState:
    """What the tracker reports to guidance and coordination after one update."""

    segment_index: int
    gamma: float  # [0, 1] on the current segment
    gamma_raw: float
    cross_track_error_m: float  # > 0 right/starboard of the direction of travel
    path_heading_rad: float
    curvature_1pm: float  # > 0 clockwise (starboard) turn
    nearest_north_m: float
    nearest_east_m: float
    switched: bool  # the segment changed in this update
    finished: bool  # gamma reached 1 on the last segment


class PathTracker:
    """Follows one vehicle along a :class:`Path`, switching segments.

    Switching rules, checked once per :meth:`update` (so at most one switch per update: a segment is never
    skipped, however far the vehicle overshoots; the next update carries on from the new segment):

    1. ``gamma_raw >= 1`` on the current segment (report: switch at gamma >= 1; overshoot counts).
    2. Stuck short: the vehicle is already on the next segment, i.e. its projection there has
       0 < gamma_raw < 1 and it is nearer to the next segment than to the current one. This lets a vehicle
       that cut a corner, or circles inside a tight arc, move on instead of stalling at gamma < 1.
    3. Optional acceptance distance: the along-track distance left on the segment is at most
       ``accept_m`` (default 0, off). On the last segment this is the only way besides rule 1 to finish.

    On the last segment the tracker finishes (``finished``), keeps the last segment and reports gamma = 1.
    """

    def __init__(self, path: Path, accept_m: float = 0.0) -> None:
        if accept_m < 0.0:
            raise PathError(f"accept_m = {accept_m} must be >= 0 (0 turns the acceptance distance off)")
        self.path = path
        self.accept_m = accept_m
        self.segment_index = 0
        self.finished = False

    def reset(self) -> None:
        self.segment_index = 0
        self.finished = False

    def _done(self, seg: Segment, proj: Projection) -> bool:
        if proj.gamma_raw >= 1.0:
            return True
        return self.accept_m > 0.0 and (1.0 - proj.gamma_raw) * seg.length_m <= self.accept_m

    def update(self, north_m: float, east_m: float) -> TrackState:
        segments = self.path.segments
        k = self.segment_index
        seg = segments[k]
        proj = seg.project(north_m, east_m)
        switched = False
        if not self.finished:
            last = k == len(segments) - 1
            if last:
                if self._done(seg, proj):
                    self.finished = True
            else:
                nxt = segments[k + 1]
                nproj = nxt.project(north_m, east_m)
                ahead = 0.0 < nproj.gamma_raw < 1.0 and nproj.distance_m < proj.distance_m
                if self._done(seg, proj) or ahead:
                    self.segment_index = k = k + 1
                    seg, proj, switched = nxt, nproj, True
        gamma = 1.0 if self.finished else proj.gamma
        return TrackState(
            k,
            gamma,
            proj.gamma_raw,
            proj.cross_track_error_m,
            proj.path_heading_rad,
            proj.curvature_1pm,
            proj.nearest_north_m,
            proj.nearest_east_m,
            switched,
            self.finished,
        )
