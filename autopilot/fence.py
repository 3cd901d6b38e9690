"""The geofence: ArduPilot's AC_Fence and AC_PolyFence_loader over the fence list the mission
service stores (autopilot/mission/store.py), in the EKF origin's NED frame.

Fence types (FENCE_TYPE bits): 0 maximum altitude above home (FENCE_ALT_MAX, Copter), 1 a circle of
FENCE_RADIUS around home, 2 the fence list's inclusion and exclusion polygons and circles. A type
counts only once configured (``present``: polygons only with a fence list). FENCE_ENABLE switches
checking on (MAV_CMD_DO_FENCE_ENABLE too, not persisted). A breach is new when a fence is crossed,
or when its backup fence, 20 m further out (altitude and circle), is: that is when the vehicle acts
(docs/reference/ardupilot.md §11). Leaving the breached area clears the breach. SYS_STATUS reports
GEOFENCE present (a type configured), enabled (FENCE_ENABLE and an action other than report-only)
and healthy (no breach), as AC_Fence's ``sys_status_*`` do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.geodetic import Home, geodetic_to_ned
from autopilot.mission.items import FENCE, MissionItem
from autopilot.parameters import ParameterTable

ALT_MAX, CIRCLE, POLYGON = 1, 2, 4  # AC_FENCE_TYPE_ALT_MAX, _CIRCLE, _POLYGON
BACKUP_DISTANCE_M = 20.0  # AC_FENCE_ALT_MAX_BACKUP_DISTANCE, AC_FENCE_CIRCLE_RADIUS_BACKUP_DISTANCE
GIVE_UP_DISTANCE_M = 100.0  # AC_FENCE_GIVE_UP_DISTANCE: farther outside, the vehicle just lands / holds
_C = mavlink
_INCL, _EXCL = _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
_CINCL, _CEXCL = _C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, _C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
NAMES = {ALT_MAX: "Max Alt", CIRCLE: "Circle", POLYGON: "Polygon"}  # AC_Fence::get_fence_names

Point = tuple[float, float]


def inside_polygon(p: Point, poly: Sequence[Point]) -> bool:
    """Even-odd ray crossing (the geometry of ArduPilot's Polygon_outside, negated)."""
    x, y = p
    inside = False
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


def distance_to_polygon(p: Point, poly: Sequence[Point]) -> float:
    """Distance from ``p`` to the polygon's nearest edge [m]."""
    best = math.inf
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i - 1], poly[i]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
        best = min(best, math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy)))
    return best


class FenceShapes:
    """The fence list as NE polygons and circles (AC_PolyFence_loader's loaded boundaries)."""

    def __init__(self, items: Sequence[MissionItem], origin: Home) -> None:
        self.inclusions: list[list[Point]] = []
        self.exclusions: list[list[Point]] = []
        self.incl_circles: list[tuple[Point, float]] = []
        self.excl_circles: list[tuple[Point, float]] = []
        i = 0
        while i < len(items):
            item = items[i]
            ne = geodetic_to_ned(origin, item.lat_deg, item.lon_deg, origin.alt_m)[:2]
            if item.command in (_INCL, _EXCL):
                count = max(1, int(item.param1))
                vertices = [geodetic_to_ned(origin, v.lat_deg, v.lon_deg, origin.alt_m)[:2]
                            for v in items[i:i + count] if v.command == item.command]
                if len(vertices) >= 3:
                    (self.inclusions if item.command == _INCL else self.exclusions).append(vertices)
                i += count
                continue
            if item.command == _CINCL:
                self.incl_circles.append((ne, item.param1))
            elif item.command == _CEXCL:
                self.excl_circles.append((ne, item.param1))
            i += 1

    @property
    def count(self) -> int:
        return len(self.inclusions) + len(self.exclusions) + len(self.incl_circles) + len(self.excl_circles)

    def breach_distance(self, p: Point) -> float:
        """How far outside the allowed area ``p`` is [m]; <= 0 inside (AC_PolyFence_loader::breached)."""
        worst = -math.inf
        for poly in self.inclusions:
            d = distance_to_polygon(p, poly)
            worst = max(worst, -d if inside_polygon(p, poly) else d)
        for poly in self.exclusions:
            d = distance_to_polygon(p, poly)
            worst = max(worst, d if inside_polygon(p, poly) else -d)
        for (c, r) in self.incl_circles:
            worst = max(worst, math.hypot(p[0] - c[0], p[1] - c[1]) - r)
        for (c, r) in self.excl_circles:
            worst = max(worst, r - math.hypot(p[0] - c[0], p[1] - c[1]))
        return worst


class Fence:
    """Breach state of AC_Fence for one vehicle. ``check`` returns the types newly breached."""

    def __init__(self, params: ParameterTable, *, has_alt_max: bool) -> None:
        self.params = params
        self.has_alt_max = has_alt_max
        self.enabled_override: bool | None = None  # DO_FENCE_ENABLE (not persisted)
        self.breaches = 0
        self.breach_count = 0
        self.breach_time_s = 0.0
        self.breach_distance_m = 0.0
        self._alt_backup = 0.0
        self._circle_backup = 0.0
        self._shapes: FenceShapes | None = None
        self._shapes_key: tuple[int, Home] | None = None
        params.watch("FENCE_ENABLE", lambda name, value: setattr(self, "enabled_override", None))

    def shapes(self, store: object, origin: Home) -> FenceShapes:
        """The polygon loader, rebuilt when the fence list changes (``MissionStore.changes``)."""
        key = (store.changes[FENCE], origin)  # type: ignore[attr-defined]
        if self._shapes is None or key != self._shapes_key:
            self._shapes = FenceShapes(store.items(FENCE), origin)  # type: ignore[attr-defined]
            self._shapes_key = key
        return self._shapes

    @property
    def enabled(self) -> bool:
        if self.enabled_override is not None:
            return self.enabled_override
        return self.params.get("FENCE_ENABLE") == 1

    def present(self, shapes: FenceShapes) -> int:
        """AC_Fence::present: the configured types that can be checked."""
        mask = CIRCLE | (ALT_MAX if self.has_alt_max else 0)
        if shapes.count:
            mask |= POLYGON
        return int(self.params.get("FENCE_TYPE")) & mask

    def sys_status(self, shapes: FenceShapes) -> tuple[bool, bool, bool]:
        """(present, enabled, healthy) of the GEOFENCE bit (AC_Fence::sys_status_*)."""
        present = bool(self.present(shapes))
        enabled = present and self.enabled and self.params.get("FENCE_ACTION") != 0
        return present, enabled, not (present and self.breaches)

    def check(self, north_m: float, east_m: float, alt_m: float, home_ne: Point, shapes: FenceShapes,
              now_s: float) -> int:
        """AC_Fence::check: the types breached anew (crossed, or their backup fence crossed)."""
        if not self.enabled:
            self.breaches = 0
            return 0
        types = self.present(shapes)
        new = 0
        g = self.params.get
        if types & ALT_MAX:
            over = alt_m - g("FENCE_ALT_MAX")
            new |= self._crossed(ALT_MAX, over >= 0, alt_m >= self._alt_backup > 0, over, now_s)
            if new & ALT_MAX:
                self._alt_backup = alt_m + BACKUP_DISTANCE_M
            elif over < 0:
                self._alt_backup = 0.0
        else:
            self.breaches &= ~ALT_MAX
        if types & CIRCLE:
            dist = math.hypot(north_m - home_ne[0], east_m - home_ne[1])
            over = dist - g("FENCE_RADIUS")
            new |= self._crossed(CIRCLE, over >= 0, dist >= self._circle_backup > 0, over, now_s)
            if new & CIRCLE:
                self._circle_backup = dist + BACKUP_DISTANCE_M
            elif over < 0:
                self._circle_backup = 0.0
        else:
            self.breaches &= ~CIRCLE
        if types & POLYGON:
            over = shapes.breach_distance((north_m, east_m))
            new |= self._crossed(POLYGON, over > 0, False, over, now_s)
        else:
            self.breaches &= ~POLYGON
        return new

    def _crossed(self, kind: int, outside: bool, backup: bool, distance_m: float, now_s: float) -> int:
        if not outside:
            self.breaches &= ~kind
            return 0
        if self.breaches & kind and not backup:
            return 0
        if not self.breaches:
            self.breach_time_s = now_s
        self.breaches |= kind
        self.breach_count = min(self.breach_count + 1, 65500)
        self.breach_distance_m = distance_m
        return kind

    def names(self, kinds: int) -> str:
        """"Circle and Polygon fences", as AC_Fence::get_fence_names words them."""
        names = [NAMES[k] for k in (ALT_MAX, CIRCLE, POLYGON) if kinds & k]
        if not names:
            return ""
        text = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        return text + (" fences" if len(names) > 1 else " fence")

    def breach_type(self) -> int:
        """FENCE_STATUS.breach_type: the boundary before the altitude (Copter's fence_send_mavlink_status)."""
        if self.breaches & (CIRCLE | POLYGON):
            return mavlink.FENCE_BREACH_BOUNDARY
        if self.breaches & ALT_MAX:
            return mavlink.FENCE_BREACH_MAXALT
        return mavlink.FENCE_BREACH_NONE
