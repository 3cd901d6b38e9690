"""The copter's moving reference: the point the position controller tracks, shaped so every
flight (takeoff, guided targets, RTL, LAND) has bounded speed and acceleration.

The reference moves toward a goal with a trapezoidal speed profile per axis group: horizontal
speed up to a limit, vertical up or down at theirs, both accelerating and braking at WPNAV_ACCEL so
it arrives at rest. Velocity targets are slewed at WPNAV_ACCEL too (as ArduPilot's guided velocity
shaping), kept in ``velocity`` while they last. The state is shared by every mode, as ArduPilot's
position controller is: a mode change keeps what the next mode starts from.
"""

from __future__ import annotations

import math

from autopilot.nav import NavState


class MovingReference:
    """Reference point (n, e, d) [m], its goal, its speeds [m/s] and the yaw reference [rad]."""

    def __init__(self) -> None:
        self.point: list[float] = [0.0, 0.0, 0.0]  # the moving reference point (n, e, d)
        self.goal: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where the reference is heading
        self.speed_h_mps = 0.0
        self.speed_v_mps = 0.0
        self.yaw_rad = 0.0
        self.velocity: tuple[float, float] | None = None  # slewed velocity command (velocity targets)

    def hold(self, nav: NavState | None) -> None:
        """Stop the reference on the vehicle, at rest, facing where the vehicle faces."""
        n = nav
        if n is None:
            return
        self.point = [n.north_m, n.east_m, n.down_m]
        self.goal = (n.north_m, n.east_m, n.down_m)
        self.speed_h_mps = self.speed_v_mps = 0.0
        self.yaw_rad = n.yaw_rad

    def hold_keep_yaw(self, nav: NavState) -> None:
        """Put the reference on the vehicle with its current ground speed; keep the yaw reference."""
        self.point = [nav.north_m, nav.east_m, nav.down_m]
        self.goal = (nav.north_m, nav.east_m, nav.down_m)
        self.speed_h_mps = nav.ground_speed_mps
        self.speed_v_mps = 0.0

    def move(
        self,
        dt_s: float,
        accel: float,
        speed_h: float,
        speed_up: float,
        speed_dn: float,
        end_speed: float = 0.0,
    ) -> None:
        """Move the reference toward the goal: trapezoidal speed profile per axis group. With
        ``end_speed`` > 0 it arrives at that horizontal speed instead of at rest (a waypoint flown
        through, as AC_WPNav's "fast waypoint")."""
        r, g = self.point, self.goal
        dn, de, dd = g[0] - r[0], g[1] - r[1], g[2] - r[2]
        dist_h = math.hypot(dn, de)
        want = min(speed_h, math.sqrt(end_speed * end_speed + 2.0 * accel * dist_h))
        self.speed_h_mps = min(want, self.speed_h_mps + accel * dt_s)
        step = min(dist_h, self.speed_h_mps * dt_s)
        if dist_h > 1e-9:
            r[0] += dn / dist_h * step
            r[1] += de / dist_h * step
        vmax = speed_dn if dd > 0 else speed_up
        want_v = min(vmax, math.sqrt(2.0 * accel * abs(dd)))
        self.speed_v_mps = min(want_v, self.speed_v_mps + accel * dt_s)
        step_v = min(abs(dd), self.speed_v_mps * dt_s)
        r[2] += math.copysign(step_v, dd)

    def reached(self) -> bool:
        r, g = self.point, self.goal
        return abs(r[0] - g[0]) + abs(r[1] - g[1]) + abs(r[2] - g[2]) < 1e-6

    def brake_to_stop(self, nav: NavState | None, accel: float) -> None:
        """Stop from the current speed instead of on the spot: the reference decelerates at
        ``accel`` to where the vehicle can stop, and holds there."""
        n = nav
        if n is not None:
            v = n.ground_speed_mps
            if v > 1e-3:
                s = v * v / (2.0 * accel)
                self.goal = (n.north_m + n.vn_mps / v * s, n.east_m + n.ve_mps / v * s, n.down_m)
                self.speed_h_mps = v
