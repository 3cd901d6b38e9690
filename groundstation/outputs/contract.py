"""The run-output contract: what a run leaves in its output directory. The writers (the results writer,
the recorder, the SITL launcher) and the readers (the report, the sweep, tests) all import it from here.

- ``timeseries.csv``: header :data:`TIMESERIES_FIELDS`, one row per vehicle per guidance period, in
  frame order; floats with 6 decimals (``t_s`` rounded to the microsecond first), ``segment`` an
  integer, ``vclass`` the vehicle class;
- ``events.csv``: header :data:`EVENTS_FIELDS`; ``t_s`` with 3 decimals, ``vehicle`` empty for a
  run-wide event;
- ``summary.json``: a :class:`Summary`, keys sorted, strict JSON: a figure with nothing to measure (no arc
  to spread over, a vehicle never on a line) is ``null``, never NaN;
- ``separation.csv``: header :data:`SEPARATION_FIELDS`, one row per pair that can collide per frame
  (groundstation.safety.pairs: a surface / flying pair only while the flying one is low), the TRUE
  separation from both vehicles' telemetry, 6 decimals; pairs named ``a-b`` in mission order;
- ``truth.csv``: header :data:`TRUTH_FIELDS`, only when a vehicle navigates on an estimate (its SITL's
  AHRS_EKF_TYPE 3): one row per such vehicle per guidance period, the simulator's TRUE state (SIM_STATE,
  groundstation.vehicles.truth) in the mission's NED frame, the true cross-track error, gamma and theta on
  the segment its agent follows, and the estimate's error (timeseries.csv's estimate minus the truth);
  6 decimals. Without it timeseries.csv's position is the truth (AHRS_EKF_TYPE 10);
- ``paths.json``: ``{id: [[north_m, east_m, down_m], ...]}``, the planned path polyline per vehicle;
- ``runinfo.json``: ``{"wall_time_s": ..., "sim_time_s": ...}``;
- ``run.rrd``: the Rerun recording (:mod:`groundstation.outputs.recorder`);
- ``logs/sitl-<id>.log``: each launched SITL's output;
- ``sitl-<id>.parm``: the parameters a launched SITL booted with (``--defaults``: the mission's
  [environment] preset and overrides); none when there are none (the ``ideal`` preset).
"""

from __future__ import annotations

from typing import Any, NotRequired, TypedDict

TIMESERIES_CSV = "timeseries.csv"
EVENTS_CSV = "events.csv"
SUMMARY_JSON = "summary.json"
PATHS_JSON = "paths.json"
SEPARATION_CSV = "separation.csv"
TRUTH_CSV = "truth.csv"
RUNINFO_JSON = "runinfo.json"
RECORDING_RRD = "run.rrd"
LOGS_DIR = "logs"
SITL_PARM = "sitl-{vehicle}.parm"

TIMESERIES_FIELDS: tuple[str, ...] = (
    "t_s",
    "vehicle",
    "vclass",
    "north_m",
    "east_m",
    "down_m",
    "yaw_rad",
    "roll_rad",
    "pitch_rad",
    "segment",
    "gamma",
    "cross_track_m",
    "eps",
    "v_corr_mps",
    "speed_ref_mps",
    "speed_mps",
    "heading_ref_rad",
    # Coordination, truth beside belief (groundstation.outputs.metrics): the vehicle's progress on the
    # schedule from its own telemetry, the eps its agent believed (in seconds), the true eps against its
    # neighbours' true progress now, the fleet's true spread, the feed-forward speed, and the law's
    # integrator state z (PI consensus; its common mode is harmless, docs/coordination.md).
    "theta_s",
    "eps_belief_s",
    "eps_true_s",
    "spread_true_s",
    "feed_forward_mps",
    "integral_z_s2",
    # Safety (groundstation.safety.filter): how far the filter moved the velocity from guidance's.
    "safety_dev_mps",
)
EVENTS_FIELDS: tuple[str, ...] = ("t_s", "vehicle", "kind", "text")
SEPARATION_FIELDS: tuple[str, ...] = ("t_s", "pair", "separation_m")
TRUTH_FIELDS: tuple[str, ...] = (
    "t_s",
    "vehicle",
    "north_m",
    "east_m",
    "down_m",
    "vn_mps",
    "ve_mps",
    "vd_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "cross_track_m",
    "gamma",
    "theta_s",
    # The estimate (what the vehicle reported, timeseries.csv) minus the truth.
    "error_north_m",
    "error_east_m",
    "error_down_m",
    "error_yaw_rad",
    "error_horizontal_m",
)

SUMMARY_SCHEMA = 2


class LinkSummary(TypedDict):
    sent: int
    delivered: int
    dropped: int


class Truth(TypedDict):
    """The coordination's true figures (groundstation.outputs.metrics.coordination_truth)."""

    converged_threshold_s: float
    converged_hold_s: float
    capture_threshold_m: float
    time_to_capture_s: float | None
    time_to_converge_s: float | None
    spread_after_convergence_max_s: float | None
    spread_after_convergence_rms_s: float | None
    spread_max_s: float | None
    max_abs_v_corr_after_convergence_mps: float | None
    max_abs_v_corr_after_convergence_pct: float | None  # of that vehicle's nominal speed
    max_abs_v_corr_after_convergence_vehicle: str | None
    vehicles: list[str]  # the vehicles it covers: all, or in agent mode the process's own
    # agent mode only: sim seconds during which a remote neighbour was off the bus (docs/bus.md "Routers")
    neighbour_off_bus_s: NotRequired[float]


class Messages(TypedDict):
    """Coordination traffic per second of sim time: states sent (all vehicles), deliveries (all links)."""

    sent_per_s: float
    delivered_per_s: float
    sent_per_vehicle_per_s: float
    broadcast: str  # "periodic" | "event"


class PairSeparation(TypedDict):
    classes: str  # the class pair, "asv-quad"
    min_separation_m: float | None  # the smallest TRUE separation (None: never in scope)
    at_s: float | None
    required_m: float  # the mission's minimum for the class pair
    collision_m: float  # the collision distance (the two hulls' radii)
    collisions: int  # times the pair came closer than collision_m (collision events)
    violations: int  # times it came closer than required_m (separation events)


class Separation(TypedDict):
    """The TRUE separations of the run (groundstation.safety.monitor), overall and per pair."""

    enabled: bool  # the mission's [safety] enabled
    min_separation_m: float | None
    pair: str | None
    at_s: float | None
    collisions: int
    violations: int
    pairs: dict[str, PairSeparation]


class Summary(TypedDict):
    """summary.json (schema 2). ``vehicles``: per vehicle id, the fields of
    :class:`groundstation.outputs.metrics.VehicleMetrics` and ``class``; ``links``: per directed link
    ``"sender->receiver"`` of the coordination bus; ``completion``: per segment, the spread and the
    vehicles that did not finish it. Readers rely on ``mission`` and ``vehicles``."""

    schema: int  # SUMMARY_SCHEMA
    mission: str
    seed: int
    clock: str  # "lockstep" | "speedup" | "realtime"
    duration_s: float
    interrupted: bool  # stopped early by SIGINT/SIGTERM: the files hold the part that ran
    interrupted_by: str | None  # "SIGINT" | "SIGTERM" | None
    sim_time_reached_s: float  # duration_s unless interrupted
    coordination_law: str
    loss: dict[str, Any]  # the mission's [network.loss] table
    vehicles: dict[str, dict[str, Any]]
    progress: str  # "schedule" | "segment"
    feed_forward: bool
    completion_spread_s: list[float | None]  # per segment: last minus first vehicle to complete it
    completion: list[dict[str, Any]]  # per segment: kind, spread_s, completed, not_finished
    all_segments_completed: bool
    max_arc_completion_spread_s: float | None
    max_line_completion_spread_s: float | None
    truth: Truth
    messages: Messages
    lost: dict[str, float]  # vehicle id -> sim time it was lost at
    rejected_states: list[dict[str, Any]]  # per sender and reason: sender, reason, count (the bus refused)
    unknown_vehicles: list[str]  # liveliness tokens on the mission's keys of ids the mission does not have
    links: dict[str, LinkSummary]
    # agent mode only: each time a remote neighbour left the bus, {vehicle, left_s, back_s (None: not back)}
    bus_outages: NotRequired[list[dict[str, Any]]]
    min_separation_m: float | None  # the smallest true separation of any pair (separation.min_...)
    separation: Separation
