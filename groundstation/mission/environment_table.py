"""The ``[environment]`` table (docs/missions.md, "Environment"): a preset, parameter overrides for every
vehicle, and ``[[environment.faults]]``; and the ``params`` of a ``[vehicles.environment]`` table."""

from __future__ import annotations

import types
from collections.abc import Mapping

from groundstation.mission.presets import param_problem, preset_names
from groundstation.mission.schema import FAULT_KINDS, FaultSpec, MissionEnvironment, VehicleSpec
from groundstation.mission.table import Table
from groundstation.profiles import vehicle_profile


def read_params(t: Table, key: str = "params") -> Mapping[str, float]:
    """``params = { NAME = value, ... }``: SITL parameters by their names (checked by the SITL)."""
    raw = t.get(key, {}, "{ SIM_WIND_SPD = 5.0 }")
    if not isinstance(raw, dict):
        raise t.error(key, f"expected a table of parameters, got {raw!r}; "
                      f"write {key} = {{ SIM_WIND_SPD = 5.0 }}")
    out: dict[str, float] = {}
    for name, value in raw.items():
        problem = param_problem(name, value)
        if problem:
            raise t.error(f"{key}.{name}", problem)
        out[name] = float(value)
    return types.MappingProxyType(out)


def _read_fault(t: Table, vehicles: Mapping[str, VehicleSpec], duration_s: float) -> FaultSpec:
    at_s = t.number("at_s", example="60.0", min_value=0.0, max_value=duration_s)
    vid = t.string("vehicle", example='"asv1"')
    if vid not in vehicles:
        known = ", ".join(vehicles)
        raise t.error("vehicle", f"{vid!r} is not a vehicle of this mission; use one of {known}")
    kind = t.string("kind", choices=FAULT_KINDS)
    duration = t.number("duration_s", None, example="20.0", above=0.0, max_value=duration_s)
    profile = vehicle_profile(vehicles[vid].vehicle_class)
    if kind == "gnss_outage":
        if duration is None:
            raise t.error("duration_s", "missing; a gnss_outage needs its length, add `duration_s = 20.0`")
        t.finish()
        return FaultSpec(at_s, vid, kind, duration)
    noun = kind.split("_")[0]  # "thruster" | "rotor"
    if profile.actuator_noun != noun:
        has = f"{profile.actuator_noun}s" if profile.actuator_noun else "no degradable actuators"
        raise t.error("kind", f"{kind!r}: vehicle {vid!r} ({profile.noun}) has {has}; use "
                      f"{profile.actuator_noun}_degraded or gnss_outage")
    factor = t.number("factor", example="0.5", min_value=0.0, max_value=1.0)
    if noun == "thruster":
        names = (*profile.actuators, "both")
        which = t.string("thruster", "both", choices=names)
        mask = (1 << len(profile.actuators)) - 1 if which == "both" else 1 << profile.actuators.index(which)
    else:
        motor = t.integer("motor", example="1", min_value=1, max_value=len(profile.actuators))
        mask = 1 << (motor - 1)
    t.finish()
    return FaultSpec(at_s, vid, kind, duration, factor, mask)


def _overlap(a: FaultSpec, b: FaultSpec) -> bool:
    a_end = a.at_s + a.duration_s if a.duration_s is not None else float("inf")
    b_end = b.at_s + b.duration_s if b.duration_s is not None else float("inf")
    return a.at_s < b_end and b.at_s < a_end


def read_environment(
    t: Table | None, vehicles: tuple[VehicleSpec, ...], duration_s: float
) -> MissionEnvironment:
    if t is None:
        return MissionEnvironment()
    preset = t.string("preset", "ideal", choices=preset_names())
    params = read_params(t)
    by_id = {v.id: v for v in vehicles}
    faults: list[FaultSpec] = []
    for ft in t.tables("faults"):
        fault = _read_fault(ft, by_id, duration_s)
        for other in faults:
            # One SIM_ENGINE_MUL per vehicle: two actuator faults at once cannot have two factors.
            if (other.vehicle == fault.vehicle and _overlap(other, fault)
                    and (other.kind == "gnss_outage") == (fault.kind == "gnss_outage")):
                raise ft.error("at_s", f"{fault.at_s:g} s: overlaps the {other.kind} of {other.vehicle!r} at "
                               f"{other.at_s:g} s; one {fault.kind.replace('_', ' ')} at a time per vehicle, "
                               "move it or give the earlier one a duration_s")
        faults.append(fault)
    t.finish()
    return MissionEnvironment(preset, params, tuple(faults))
