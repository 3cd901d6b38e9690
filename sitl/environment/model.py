"""The per-step driver of the disturbances: what one vehicle feels at each physics step.

Built from the constant environment of the command line (``--current`` / ``--wind``) and configured
from the SIM_* parameters (``params.EnvironmentSettings``). Until some disturbance is switched on it
is inactive and the runner never touches the vehicle, so the physics is bit-identical to a SITL without
it. Each field draws from its own generator, seeded from (SIM_ENV_SEED, the vehicle's system id, the
field), so vehicles differ, runs repeat, and switching the waves on does not change the wind.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.geodetic import Home, geodetic_to_ned
from autopilot.nav import NavState
from sitl.environment.constant import Current, Environment, Wind
from sitl.environment.current import CurrentField
from sitl.environment.params import EnvironmentSettings
from sitl.environment.waves import WaveField
from sitl.environment.wind import WindField

_WIND, _CURRENT, _WAVES, _GUSTS = 1, 2, 3, 4  # generator streams


# The common reference point: the south-west corner of the 0.1 deg cell the home is in (a run's vehicles
# are metres apart, so they share it unless the mission sits on a cell's edge: then the sea's phases differ
# between them, its statistics not).
REFERENCE_CELL_DEG = 0.1


def shared_origin_ne_m(home: Home) -> tuple[float, float]:
    """``home``'s (north, east) offset [m] from the reference point every SITL near it shares."""
    ref = Home(math.floor(home.lat_deg / REFERENCE_CELL_DEG) * REFERENCE_CELL_DEG,
               math.floor(home.lon_deg / REFERENCE_CELL_DEG) * REFERENCE_CELL_DEG, home.alt_m)
    n, e, _ = geodetic_to_ned(ref, home.lat_deg, home.lon_deg, home.alt_m)
    return n, e


def _wave_key(s: EnvironmentSettings) -> tuple[float, ...]:
    return (s.wave_mode, s.wave_length_m, s.wave_amp_m, s.wave_from_rad, s.wave_speed_mps, s.sea_state)


class Disturbances:
    def __init__(self, base: Environment, dt_s: float, body_length_m: float = 0.0,
                 origin_ne_m: tuple[float, float] = (0.0, 0.0)) -> None:
        self.base = base
        self.body_length_m = body_length_m  # what the waves' orbital velocity is averaged over
        self.dt_s = dt_s
        self.origin_ne_m = origin_ne_m  # the vehicle's NED origin in the frame all vehicles share [m]
        self.settings = EnvironmentSettings()
        self.wind: WindField | None = None
        self.current: CurrentField | None = None
        self.waves: WaveField | None = None

    def _rng(self, stream: int) -> np.random.Generator:
        return np.random.default_rng([self.settings.seed, stream])

    def configure(self, settings: EnvironmentSettings) -> None:
        """New parameter values; a field is built the first time it is switched on and then keeps its
        state (a change of SIM_ENV_SEED starts every field afresh)."""
        if settings.seed != self.settings.seed:
            self.wind = self.current = self.waves = None
        wave_change = _wave_key(settings) != _wave_key(self.settings)
        self.settings = settings
        if self.wind is not None:
            self.wind.configure(settings)
        elif settings.wind_active:
            self.wind = WindField(settings, self.dt_s, self._rng(_WIND), self._rng(_GUSTS))
        if self.current is not None:
            self.current.configure(settings)
        elif settings.current_active:
            self.current = CurrentField(settings, self.dt_s, self._rng(_CURRENT))
        if self.waves is not None:
            if wave_change:
                self.waves.configure(settings)
        elif settings.waves_active:
            self.waves = WaveField(settings, self._rng(_WAVES), self.body_length_m)

    @property
    def active(self) -> bool:
        return self.wind is not None or self.current is not None or self.waves is not None

    def sample(self, t_s: float, nav: NavState) -> Environment:
        """What the vehicle at ``nav`` feels over the step starting at ``t_s``."""
        base = self.base
        current, wind = base.current, base.wind
        if self.current is not None or self.waves is not None:
            cn, ce = self.current.step() if self.current is not None else (0.0, 0.0)
            if self.waves is not None:  # the orbital velocity carries the hull as a current does (W3)
                n0, e0 = self.origin_ne_m
                wn, we = self.waves.velocity_ne_mps(t_s, nav.north_m + n0, nav.east_m + e0)
                cn, ce = cn + wn, ce + we
                if self.settings.wave_drift:  # and the drift's heave half (W4)
                    dn, de = self.waves.drift_ne_mps
                    cn, ce = cn + dn, ce + de
            current = Current(base.current.north_mps + cn, base.current.east_mps + ce)
        if self.wind is not None:
            wn, we, wd = self.wind.step(-nav.down_m)
            wind = Wind(base.wind.north_mps + wn, base.wind.east_mps + we, base.wind.down_mps + wd)
        return Environment(current, wind)
