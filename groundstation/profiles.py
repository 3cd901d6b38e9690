"""Vehicle profiles: what the ground station knows about a vehicle class, declared once per class.

A mission's ``class = "..."`` picks a profile; everything in the ground station that differs between
classes is read from it, and nothing else compares class names:

- the mission reader: the default parameter set, the minimum turn diameter (report section 5.3), the
  default guidance law and gains, whether ``altitude_m`` is required (flying) or refused (surface);
- the run: the top speed guidance may ask for, take-off at bring-up (flying) or a position hold while
  the others take off (surface), landing at the end when the mission asks for it;
- the agent: the speed-reference rate limit, altitude hold and the latched yaw;
- coordination: the speed loop's lag (the stability bound, the feed-forward's lead at segment switches);
- the launcher: which part of the SITL's environment (``--current``, ``--wind``) the class feels;
- the outputs: the hull marker in the recording, the altitude panel and the 3D figure (flying);
- safety (groundstation.safety): the collision radius (from the hull), the default separation margin,
  and the limits the safety filter respects (acceleration, turn rate, whether it can back up).

The class name is also the SITL's ``--vehicle`` and the key of the other layers' own profiles (the
simulation's and the firmware's); the ground station reaches a vehicle only through MAVLink, so this is
the only place it knows what a class is. A new class: ``register_profile(VehicleProfile(...))`` before
its missions are read (tests/groundstation/test_toy_vehicle_class.py registers one in-process).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from groundstation.guidance import GUIDANCE_LAWS, Cole2018Gains


@dataclass(frozen=True)
class Flight:
    """How a class that flies is brought up, held and finished.

    Bring-up: armed, then MAV_CMD_NAV_TAKEOFF to the vehicle's ``altitude_m``; path following starts once
    every flying vehicle is within ``takeoff_tolerance_m`` of its altitude. While following, the climb-rate
    command is ``altitude_gain_1ps`` x the altitude error, limited to ``altitude_rate_limit_mps``. At the
    end it lands when the mission's ``end_behaviour`` is "land".
    """

    takeoff_tolerance_m: float = 0.3
    default_altitude_m: float = 10.0  # take-off height of a vehicle built without altitude_m
    altitude_gain_1ps: float = 0.8
    altitude_rate_limit_mps: float = 1.0


@dataclass(frozen=True)
class VehicleProfile:
    name: str  # the mission's class and the SITL's --vehicle
    noun: str  # what messages and figure titles call one ("ASV", "quadcopter")
    noun_plural: str
    max_speed_mps: float  # top speed the guidance may ask for
    min_turn_diameter_m: float  # smallest arc diameter a mission may give (unless allow_small_arcs)
    guidance_law: str  # a name in groundstation.guidance.GUIDANCE_LAWS
    guidance_gains: Any  # that law's gains dataclass
    params: str  # default parameter set (the SITL's params/<name>.toml)
    flight: Flight | None  # None: a surface vehicle (no altitude; holds position while others take off)
    # True: the vehicle keeps the yaw it has when path following starts and steers by the direction of
    # its velocity setpoint (eq. 59); False: the heading reference is its yaw reference.
    latches_yaw: bool
    # How fast the speed reference may change, up or down (inf: no limit): symmetric, so a chattering
    # correction cannot drag the reference down faster than the vehicle can follow.
    speed_ramp_mps2: float
    hull_half_sizes_m: tuple[float, float, float]  # recording marker (forward, left, up)
    # The speed loop from reference to speed over ground, as first order + dead time (fitted to the SITL's
    # step response, docs/coordination.md): the coordination loop's lag, and (their sum, the step
    # response's area) how early the feed-forward speed changes before a segment switch.
    speed_time_constant_s: float = 0.0
    speed_dead_time_s: float = 0.0
    # The SITL environment options the class feels: "current" (--current N,E) and/or "wind" (--wind N,E,D).
    environment: tuple[str, ...] = ()
    # The flight mode an interrupted run (SIGINT/SIGTERM) leaves the vehicle in: it must hold the vehicle
    # where it is with nobody sending setpoints (ArduPilot's LOITER does on Rover and Copter; a boat in
    # HOLD would drift with the current).
    safe_mode: str = "LOITER"
    # What a degraded-actuator fault calls one ("thruster", "rotor") and the actuators in the SITL's
    # SIM_ENGINE_FAIL bit order (mission [[environment.faults]], docs/environment.md).
    actuator_noun: str = ""
    actuators: tuple[str, ...] = ()
    # Safety (groundstation.safety). The default minimum separation of a pair is the sum of the two
    # collision radii plus the larger of the two margins; the filter's limits: the largest acceleration
    # a neighbour's constant-velocity prediction can be off by (its uncertainty grows as a t^2 / 2), the
    # turn rate it may ask for (inf: any direction at once) and whether the class can move backwards.
    separation_margin_m: float = 0.5
    max_accel_mps2: float = 1.0
    max_turn_rate_radps: float = math.inf
    reverses: bool = True

    def __post_init__(self) -> None:
        if self.guidance_law not in GUIDANCE_LAWS:
            raise ValueError(
                f"profile {self.name!r}: guidance_law {self.guidance_law!r} is not one of "
                f"{', '.join(GUIDANCE_LAWS)}"
            )
        gains_cls = GUIDANCE_LAWS[self.guidance_law][0]
        if type(self.guidance_gains) is not gains_cls:
            raise ValueError(
                f"profile {self.name!r}: guidance_gains must be {gains_cls.__name__} for law "
                f"{self.guidance_law!r}, got {type(self.guidance_gains).__name__}"
            )
        for name in ("max_speed_mps", "min_turn_diameter_m", "speed_ramp_mps2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"profile {self.name!r}: {name} = {getattr(self, name)!r} must be > 0")
        for name in ("separation_margin_m", "max_accel_mps2", "max_turn_rate_radps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"profile {self.name!r}: {name} = {getattr(self, name)!r} must be > 0")
        for name in ("speed_time_constant_s", "speed_dead_time_s"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"profile {self.name!r}: {name} = {value!r} must be a finite number >= 0")
        unknown = set(self.environment) - {"current", "wind"}
        if unknown:
            raise ValueError(f"profile {self.name!r}: environment {sorted(unknown)}: use 'current', 'wind'")

    @property
    def speed_lag_s(self) -> float:
        """The speed loop's lag to a step (its time constant + dead time: the step response's area)."""
        return self.speed_time_constant_s + self.speed_dead_time_s

    @property
    def collision_radius_m(self) -> float:
        """The radius of the circle about the vehicle's centre that holds its hull (or rotors), seen from
        above: two vehicles closer than the sum of their radii touch."""
        forward, left, _up = self.hull_half_sizes_m
        return math.hypot(forward, left)

    @property
    def flies(self) -> bool:
        return self.flight is not None


# The physics step the launcher asks every SITL for (--physics-ms): a guidance period is a whole number
# of them, so that a lockstep frame advances whole steps.
SITL_PHYSICS_STEP_MS = 10

_PROFILES: dict[str, VehicleProfile] = {}
# The registered class names, in registration order (a live view: a class registered later is in it).
VEHICLE_CLASSES = _PROFILES.keys()


def register_profile(profile: VehicleProfile) -> VehicleProfile:
    """Add a class; its name must be new."""
    if profile.name in _PROFILES:
        raise ValueError(f"vehicle class {profile.name!r} is already registered")
    _PROFILES[profile.name] = profile
    return profile


def unregister_profile(vehicle_class: str) -> None:
    """Remove a class (a test's or a plug-in's); the shipped classes are meant to stay."""
    del _PROFILES[vehicle_class]


def vehicle_profile(vehicle_class: str) -> VehicleProfile:
    try:
        return _PROFILES[vehicle_class]
    except KeyError:
        raise ValueError(
            f"vehicle class {vehicle_class!r} is unknown; use one of {', '.join(VEHICLE_CLASSES)}"
        ) from None


def nouns(vehicle_classes: Any, *, plural: bool = False) -> str:
    """The classes' nouns, first appearance first, joined for a title ("quadcopter", "ASV / quadcopter")."""
    seen = dict.fromkeys(vehicle_classes)
    attr = "noun_plural" if plural else "noun"
    return " / ".join(getattr(_PROFILES[c], attr) for c in seen)


# Eq. 62-63 gains per class in SI radians (docs/path-following.md): the report's section 5.2 values (ASV
# K_Pe 5, K_Ie 0.2; quadcopter 10, 1) were tuned for its code's degree form and saturate the asin at
# |e| > U/K_Pe (2.5-5 cm) here. Linearised, e'' + K_Pe e' + K_Ie e = 0: K_Pe [1/s] sits below each inner
# loop's bandwidth, and the curvature feed-forward time is the inner loop's lag on an arc.

ASV = register_profile(
    VehicleProfile(
        name="asv",
        noun="ASV",
        noun_plural="ASVs",
        # The thrusters top out near 1 m/s (the report, section 4.1.3).
        max_speed_mps=1.0,
        min_turn_diameter_m=10.0,  # report section 5.3: d_arc,min = 10 m
        guidance_law="cole2018",
        guidance_gains=Cole2018Gains(k_p_e=0.5, k_i_e=0.04, curvature_ff_time_s=2.7),
        params="medusa",
        flight=None,
        latches_yaw=False,
        # The firmware filters the reference (1.5 s); the limit only keeps a chattering v_corr out of it
        # (and lets the speed profile's transitions through, groundstation.coordination.transitions).
        speed_ramp_mps2=1.0,
        hull_half_sizes_m=(0.52, 0.25, 0.12),  # MEDUSA is ~1.0 m long
        # bench/speed_step.py, medusa: t63 1.6 s, 10-90 % 1.9-2.4 s, step-response area 1.5 s
        speed_time_constant_s=0.95,
        speed_dead_time_s=0.6,
        environment=("current",),
        actuator_noun="thruster",
        actuators=("port", "starboard"),
        # Safety: 0.5 m of clear water between hulls at the minimum; the thrusters accelerate the hull at
        # most ~0.6 m/s^2 (1 m/s in the 1.6 s t63 above); no reverse (eq. 63 never asks for it, report
        # 6.1), and the hull moves along its heading: the filter gives it the velocity it can make within
        # turn rate x speed lag of its heading (0.35 rad/s x 1.55 s = 31 deg) and turns it toward the
        # rest (the differential thrusters pivot the hull; the 10 m minimum turn diameter of report 5.3
        # is a rule for paths).
        separation_margin_m=0.5,
        max_accel_mps2=0.6,
        max_turn_rate_radps=0.35,
        reverses=False,
    )
)

QUAD = register_profile(
    VehicleProfile(
        name="quad",
        noun="quadcopter",
        noun_plural="quadcopters",
        max_speed_mps=3.0,
        min_turn_diameter_m=3.0,  # report section 5.3
        guidance_law="cole2018",
        guidance_gains=Cole2018Gains(k_p_e=2.0, k_i_e=1.0, curvature_ff_time_s=0.15),
        params="quad",
        flight=Flight(),
        # Report section 4.4.4: the quadcopter flies with a fixed yaw reference (45 deg; its code used
        # 30 deg) and reaches any direction of travel through eq. 59, so all the yaw must do is stay
        # constant. It keeps the yaw it has when path following starts: commanding 45 deg from another
        # take-off yaw (the SITL starts at the path's heading) is a yaw step at the start of the first
        # segment, and with the report's rotor inertia that step throws the velocity off by ~0.7 m/s and
        # the vehicle ~1 m off the path. To fly the report's 45 deg, start it at yaw_deg = 45.
        latches_yaw=True,
        # The speed reference starts at the vehicle's speed and changes at most this fast: a step from
        # hover to 0.5 m/s overshoots the velocity loop by ~35 %, and on a 1 m arc that overshoot alone
        # carries it 0.3 m outside; decreases are limited alike (a chattering v_corr at 90 % loss
        # otherwise dragged the reference, and eq. 63's gain with it, issue 10).
        speed_ramp_mps2=0.5,
        hull_half_sizes_m=(0.25, 0.25, 0.06),  # ~0.5 m across
        # bench/speed_step.py: t63 0.2 s, 10-90 % 0.2 s, step-response area 0.1 s (overshoot)
        speed_time_constant_s=0.1,
        speed_dead_time_s=0.1,
        environment=("wind",),
        actuator_noun="rotor",
        actuators=("1", "2", "3", "4"),  # 1 front, 2 right, 3 rear, 4 left
        # Safety: 0.5 m between rotor discs at the minimum; the firmware slews a velocity target at
        # WP_ACCEL = 1.5 m/s^2 (autopilot/firmware/copter/__init__.py, as ArduPilot's guided velocity
        # shaping); a multirotor can move in any direction at once.
        separation_margin_m=0.5,
        max_accel_mps2=1.5,
        reverses=True,
    )
)
