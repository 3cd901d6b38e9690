"""The mission's coordination loop: its model for the stability bound (groundstation.coordination.stability),
the gains a mission leaves out derived from it, and the load-time check that names the bound."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from groundstation.coordination import CoordinationError
from groundstation.coordination.laws import PiConsensusCoordGains
from groundstation.coordination.schedule import Schedule
from groundstation.coordination.stability import (
    LoopModel,
    check,
    gain_margin,
    include_self_factor,
    laplacian_eigenvalues,
    resolve_gains,
)
from groundstation.mission.path import Path
from groundstation.mission.schema import CoordinationSpec, MissionError, NetworkSpec, VehicleSpec


def progress_gain(
    spec: CoordinationSpec, vehicles: tuple[VehicleSpec, ...], paths: Mapping[str, Path], schedule: Schedule
) -> float:
    """How much progress rate one m/s of the law's output buys, the largest over vehicles and segments."""
    s = spec.settings
    worst = 0.0
    u_fleet = min(v.nominal_speed_mps for v in vehicles)  # the speed profile's scaling (coordinator)
    for v in vehicles:
        table = schedule[v.id]
        path = paths[v.id]
        for k, seg in enumerate(path.segments):
            u_k = table.speeds_mps[k]
            scale = u_k / u_fleet if s.feed_forward else 1.0
            if s.progress == "schedule":
                # theta' = v / u_k with v = u_k + scale x law: scale / u_k (= 1 / U_fleet with the profile).
                gain = scale / u_k
            elif s.whole_path == "count":
                gain = scale / (len(path) * seg.length_m)
            elif s.whole_path == "length":
                gain = scale / path.length_m
            else:
                gain = scale / seg.length_m
            worst = max(worst, gain)
    return worst


def loop_model(
    spec: CoordinationSpec,
    vehicles: tuple[VehicleSpec, ...],
    paths: Mapping[str, Path],
    schedule: Schedule,
    network: NetworkSpec,
    guidance_rate_hz: float,
    topologies: list[dict[str, tuple[str, ...]]],
) -> LoopModel:
    profiles = [v.profile for v in vehicles]
    return LoopModel(
        guidance_period_s=1.0 / guidance_rate_hz,
        network_delay_s=network.worst_delay_s,
        speed_time_constant_s=max(p.speed_time_constant_s for p in profiles),
        speed_dead_time_s=max(p.speed_dead_time_s for p in profiles),
        progress_gain=progress_gain(spec, vehicles, paths, schedule),
        eigenvalues=laplacian_eigenvalues(topologies),
        include_self_factor=include_self_factor(topologies) if spec.settings.include_self else 1.0,
    )


def finish_coordination(
    spec: CoordinationSpec,
    vehicles: tuple[VehicleSpec, ...],
    paths: Mapping[str, Path],
    schedule: Schedule,
    network: NetworkSpec,
    guidance_rate_hz: float,
    topologies: list[dict[str, tuple[str, ...]]],
    source: str,
) -> CoordinationSpec:
    """The coordination spec with derived gains and its gain margin; raises MissionError above the bound."""
    if spec.law == "none":
        return spec
    model = loop_model(spec, vehicles, paths, schedule, network, guidance_rate_hz, topologies)
    gains = spec.gains
    if isinstance(gains, PiConsensusCoordGains):
        gains = resolve_gains(gains, model, [v.nominal_speed_mps for v in vehicles])
    try:
        if spec.settings.check_stability:
            gm = check(spec.law, gains, model, "coordination")
        else:
            gm = gain_margin(gains.linearisation(), model)
    except CoordinationError as exc:
        raise MissionError(
            f"{source}: {exc} (or, to run a scenario as the report ran it, check_stability = false)"
        ) from None
    return dataclasses.replace(spec, gains=gains, gain_margin=gm)
