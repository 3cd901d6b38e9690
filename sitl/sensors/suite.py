"""The sensor suite one simulated vehicle carries: samples every sensor from the truth each step.

Its parameters live in the firmware's table (``attach`` adds ``SENSOR_SPECS`` and watches them), so
PARAM_SET changes a sensor at once. All noise comes from one ``Normals`` stream seeded with
SIM_SENS_SEED and the SITL instance: the same mission and seed give the same readings in lockstep.
The suite is only sampled while the firmware runs its EKF (AHRS_EKF_TYPE 3): with the truth (10) it
draws nothing, so a run without sensors stays bit-identical to one without this package.
"""

from __future__ import annotations

from autopilot.estimation.samples import SensorFrame
from autopilot.nav import NavState
from autopilot.parameters import ParameterTable
from sitl.sensors.baro import Barometer
from sitl.sensors.compass import Compass
from sitl.sensors.gnss import Gnss
from sitl.sensors.imu import Imu
from sitl.sensors.noise import Normals
from sitl.sensors.params import (
    SENSOR_PREFIXES,
    SENSOR_SPECS,
    BaroParams,
    GnssParams,
    ImuParams,
    MagParams,
)

COMMON_STREAM = 1_000_000  # in place of the instance (0..250) for what every vehicle of a run shares
COMPASS_PERIOD_S = 0.01  # every physics step at the default 100 Hz (ArduPilot SITL's compass runs at 100 Hz)


class SensorSuite:
    def __init__(self, *, instance: int = 0, has_baro: bool = False, home_lat_deg: float = 0.0,
                 seed: int = 0) -> None:
        self.instance = instance
        self.has_baro = has_baro
        self.home_lat_deg = home_lat_deg
        self._table: ParameterTable | None = None
        self._seed = seed
        self._build(GnssParams(), ImuParams(), MagParams(), BaroParams())

    def _build(self, gnss: GnssParams, imu: ImuParams, mag: MagParams, baro: BaroParams) -> None:
        self.normals = Normals(self._seed, self.instance)
        # The stream every receiver of the run shares (seeded without the instance): the common GNSS bias.
        self.gnss = Gnss(gnss, self.normals, Normals(self._seed, COMMON_STREAM))
        self.imu = Imu(imu, self.normals)
        self.compass = Compass(mag, self.normals)
        self.baro = Barometer(baro, self.normals)

    @staticmethod
    def add_specs(table: ParameterTable) -> None:
        """The SIM_ sensor parameters in ``table`` (a firmware's), once."""
        for spec in SENSOR_SPECS:
            if spec.name not in table:
                table.add(spec)

    def attach(self, table: ParameterTable) -> None:
        """Read the parameters from ``table`` now and whenever one of them changes. A new firmware
        (a reboot) attaches again; the sensors' state (bias walks, pending solutions) carries on."""
        self.add_specs(table)
        self._table = table
        seed = int(table.get("SIM_SENS_SEED"))
        if seed != self._seed:
            self._seed = seed
            self._build(GnssParams(), ImuParams(), MagParams(), BaroParams())
        self._read()
        for prefix in SENSOR_PREFIXES:
            table.watch(prefix, self._changed)

    def _changed(self, name: str, value: float) -> None:
        if name == "SIM_SENS_SEED" and int(value) != self._seed:
            self._seed = int(value)
            self._build(GnssParams(), ImuParams(), MagParams(), BaroParams())
        self._read()

    def _read(self) -> None:
        t = self._table
        if t is None:
            return
        self.gnss.params = GnssParams.from_table(t, self.home_lat_deg)
        self.imu.params = ImuParams.from_table(t)
        self.compass.params = MagParams.from_table(t)
        self.baro.params = BaroParams.from_table(t)

    def sample(self, truth: NavState, dt_s: float) -> SensorFrame:
        imu = self.imu.sample(truth, dt_s)
        gnss = self.gnss.sample(truth)
        mag = self.compass.sample(truth)
        baro = self.baro.sample(truth) if self.has_baro else None
        return SensorFrame(truth.time_s, imu, gnss, mag, baro)
