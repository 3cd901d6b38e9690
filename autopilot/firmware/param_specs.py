"""The parameters every family has, in ArduPilot's names, units and storage types.

Families pass what differs (defaults, which flight-mode parameters they use); the values are wire
values as ArduPilot documents them (docs/reference/ardupilot.md §10 gives the source of each). SI
values reach the code through ``ParameterTable.get`` (``scale``: wire units per SI unit).
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.parameters import CM, INT8, INT16, INT32, REAL32, ParamSpec

INT32_MAX = 2**31 - 1
RC_CHANNELS = 16  # RCn_* parameters (ArduPilot's NUM_RC_CHANNELS); RC_CHANNELS carries 18 values
SR_LINKS = 4  # SR0_ .. SR3_: TCP clients, then the UDP links in order
# Stream rates per group, Hz (SRn_; autopilot.mavlink.streams.STREAM_GROUPS lists the messages).
SR_DEFAULTS = {"RAW_SENS": 1, "EXT_STAT": 2, "RC_CHAN": 2, "POSITION": 10, "EXTRA1": 10, "EXTRA2": 4,
               "EXTRA3": 1}


@dataclass(frozen=True)
class FamilyDefaults:
    """What ArduPilot's Rover and Copter give different defaults or names."""

    mode_channel_param: str  # "MODE_CH" (Rover) or "FLTMODE_CH" (Copter)
    mode_channel: int  # 8 (Rover) or 5 (Copter)
    mode_param_prefix: str  # "MODE" (Rover: MODE1..6) or "FLTMODE" (Copter: FLTMODE1..6)
    boot_mode: int  # FLTMODEn / MODEn default: MANUAL (Rover) or STABILIZE (Copter)
    dead_zones: dict[int, int]  # RCn_DZ defaults of the mapped channels (set_default_dead_zone)
    fs_thr_value: int  # FS_THR_VALUE: 910 (Rover) or 975 (Copter)
    batt_low_volt: float  # BATT_LOW_VOLT: 0 (Rover) or 10.5 (Copter)
    batt_action_max: int  # BATT_FS_*_ACT values: 0..5 (Rover) or 0..7 (Copter)
    frame_class: int  # FRAME_CLASS: 2 boat (Rover) or 1 quad (Copter)
    fence_type: int  # FENCE_TYPE: 6 circle + polygon (Rover) or 7 + max altitude (Copter)


def common_specs(sysid: int, family: FamilyDefaults) -> list[ParamSpec]:
    p = ParamSpec
    specs = [
        p("SYSID_THISMAV", sysid, 1, 255, ptype=INT16, description="this vehicle's MAVLink system id"),
        p("SYSID_MYGCS", 255, 1, 255, ptype=INT16,
          description="the ground station whose heartbeats, RC overrides and MANUAL_CONTROL count"),
        p("FRAME_CLASS", family.frame_class, family.frame_class, family.frame_class, ptype=INT8,
          description="airframe class (this SITL has one)"),
        p("FRAME_TYPE", 0, 0, 0, ptype=INT8, description="0: the quad is a plus (front/right/rear/left)"),
        p("GUID_TIMEOUT", 3.0, 0.1, 5.0, unit="s", description="without a velocity setpoint, stop"),
        p("ARMING_CHECK", 1, 0, INT32_MAX, ptype=INT32, description="0 skips pre-arm checks, else all run"),
        # RC input (RC_Channel, RC_Channels, RCMapper).
        p("RC_OVERRIDE_TIME", 3.0, -1.0, 120.0, unit="s",
          description="RC override timeout (0 disables overrides, -1 never times out)"),
        p("RCMAP_ROLL", 1, 1, RC_CHANNELS, ptype=INT8, description="roll (Rover: steering) channel"),
        p("RCMAP_PITCH", 2, 1, RC_CHANNELS, ptype=INT8, description="pitch channel"),
        p("RCMAP_THROTTLE", 3, 1, RC_CHANNELS, ptype=INT8, description="throttle channel"),
        p("RCMAP_YAW", 4, 1, RC_CHANNELS, ptype=INT8, description="yaw channel"),
        p(family.mode_channel_param, family.mode_channel, 0, RC_CHANNELS, ptype=INT8,
          description="flight mode switch channel (0 = none)"),
    ]
    for i in range(1, 7):
        specs.append(p(f"{family.mode_param_prefix}{i}", family.boot_mode, 0, 127, ptype=INT8,
                       description=f"mode for switch position {i}"))
    for n in range(1, RC_CHANNELS + 1):
        specs += [
            p(f"RC{n}_MIN", 1100, 800, 2200, ptype=INT16, unit="PWM", description=f"RC{n} minimum PWM"),
            p(f"RC{n}_TRIM", 1500, 800, 2200, ptype=INT16, unit="PWM", description=f"RC{n} trim PWM"),
            p(f"RC{n}_MAX", 1900, 800, 2200, ptype=INT16, unit="PWM", description=f"RC{n} maximum PWM"),
            p(f"RC{n}_REVERSED", 0, 0, 1, ptype=INT8, description=f"RC{n} reversed"),
            p(f"RC{n}_DZ", family.dead_zones.get(n, 0), 0, 200, ptype=INT16, unit="PWM",
              description=f"RC{n} dead zone"),
        ]
    specs += [
        # Failsafes (Rover/failsafe.cpp, ArduCopter/events.cpp).
        p("FS_THR_ENABLE", 1, 0, 7, ptype=INT8, description="RC (throttle) failsafe: 0 off"),
        p("FS_THR_VALUE", family.fs_thr_value, 910, 1100, ptype=INT16, unit="PWM",
          description="throttle PWM below which the RC failsafe triggers"),
        p("FS_GCS_ENABLE", 0, 0, 7, ptype=INT8, description="GCS failsafe: 0 off"),
        p("FS_GCS_TIMEOUT", 5.0, 2.0, 120.0, unit="s", description="GCS heartbeats missing this long"),
        p("FS_OPTIONS", 0, 0, INT32_MAX, ptype=INT32, description="failsafe options bitmask"),
        # Battery monitor (AP_BattMonitor_Params).
        p("BATT_CAPACITY", 5000, 100, 100_000, ptype=INT32, unit="mAh", description="battery capacity"),
        p("BATT_LOW_VOLT", family.batt_low_volt, 0.0, 100.0, unit="V", description="low battery voltage"),
        p("BATT_CRT_VOLT", 0.0, 0.0, 100.0, unit="V", description="critical battery voltage"),
        p("BATT_LOW_MAH", 0.0, 0.0, 100_000.0, unit="mAh", description="low battery capacity left"),
        p("BATT_CRT_MAH", 0.0, 0.0, 100_000.0, unit="mAh", description="critical battery capacity left"),
        p("BATT_LOW_TIMER", 10, 0, 120, ptype=INT8, unit="s", description="s below a voltage before acting"),
        p("BATT_FS_VOLTSRC", 0, 0, 1, ptype=INT8, description="0 raw voltage, 1 sag-compensated"),
        p("BATT_FS_LOW_ACT", 0, 0, family.batt_action_max, ptype=INT8, description="low battery action"),
        p("BATT_FS_CRT_ACT", 0, 0, family.batt_action_max, ptype=INT8, description="critical battery action"),
        # Geofence (AC_Fence).
        p("FENCE_ENABLE", 0, 0, 1, ptype=INT8, description="geofence on"),
        p("FENCE_TYPE", family.fence_type, 0, 15, ptype=INT8,
          description="bit 0 max altitude, 1 circle around home, 2 polygons and circles of the fence list"),
        p("FENCE_ACTION", 1, 0, 6, ptype=INT8, description="breach action (0 report only)"),
        p("FENCE_RADIUS", 300.0, 30.0, 10_000.0, unit="m", description="circle fence radius around home"),
        p("FENCE_MARGIN", 2.0, 1.0, 10.0, unit="m", description="distance to keep from the fence"),
    ]
    for link in range(SR_LINKS):
        for group, hz in SR_DEFAULTS.items():
            specs.append(p(f"SR{link}_{group}", hz, 0, 50, ptype=INT16, unit="Hz",
                           description=f"link {link} {group} stream rate"))
    return specs


def speed_cm(name: str, default_cm: float, lo: float, hi: float, text: str) -> ParamSpec:
    """A speed or acceleration ArduCopter keeps in cm/s (cm/s/s), the firmware reads in m/s."""
    unit = "cm/s/s" if "ACC" in name else "cm/s"
    return ParamSpec(name, default_cm, lo, hi, ptype=REAL32, unit=unit, scale=CM, description=text)
