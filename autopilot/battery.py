"""The battery: a 4S lithium-polymer pack (open-circuit voltage by state of charge, internal
resistance that sags the voltage under load) and ArduPilot's battery monitor and its failsafes.

The firmware integrates the current it draws into the capacity used, as AP_BattMonitor does with a
current sensor; the pack's state of charge is what is left of BATT_CAPACITY. The failsafe follows
``AP_BattMonitor_Backend::update_failsafes`` and ``AP_BattMonitor::check_failsafes``
(docs/reference/ardupilot.md §11): a voltage below BATT_CRT_VOLT / BATT_LOW_VOLT for longer than
BATT_LOW_TIMER, or less than BATT_CRT_MAH / BATT_LOW_MAH left, raises the level (never lowers it),
checked at 10 Hz while armed; BATT_FS_VOLTSRC = 1 judges the sag-compensated (resting) voltage.
Each new level is announced ("Battery 1 is low 13.02V used 4012 mAh") and hands the family its
action (BATT_FS_LOW_ACT / BATT_FS_CRT_ACT), once per level.
"""

from __future__ import annotations

from enum import IntEnum

from autopilot.parameters import ParameterTable

CELLS = 4
# Resting cell voltage [V] against state of charge [0..1]: a typical LiPo discharge curve (steep at
# both ends, flat in the middle); the simulated pack's "chemistry", not an ArduPilot figure.
_OCV = ((0.0, 3.30), (0.05, 3.50), (0.10, 3.60), (0.20, 3.70), (0.40, 3.77), (0.60, 3.85),
        (0.80, 3.98), (0.95, 4.12), (1.00, 4.20))
RESISTANCE_OHM = 0.04  # pack internal resistance: 0.5 V of sag at a hover current of ~12.5 A
CHECK_PERIOD_S = 0.1  # battery.read() runs at 10 Hz (Copter update_batt_compass, Rover's scheduler)


class BattFailsafe(IntEnum):
    """AP_BattMonitor::Failsafe."""

    NONE = 0
    LOW = 1
    CRITICAL = 2


def cell_ocv(soc: float) -> float:
    soc = min(1.0, max(0.0, soc))
    for (s0, v0), (s1, v1) in zip(_OCV, _OCV[1:], strict=False):
        if soc <= s1:
            return v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
    return _OCV[-1][1]


class Battery:
    """Consumed capacity, voltage under load and the failsafe level of one pack."""

    def __init__(self, params: ParameterTable) -> None:
        self.params = params
        self.consumed_mah = 0.0
        self.current_a = 0.0
        self.failsafe = BattFailsafe.NONE
        self._low_since_s: float | None = None
        self._critical_since_s: float | None = None
        self._next_check_s = 0.0

    def draw(self, current_a: float, dt_s: float) -> None:
        self.current_a = current_a
        self.consumed_mah += current_a * dt_s / 3.6

    @property
    def remaining_mah(self) -> float:
        return self.params.get("BATT_CAPACITY") - self.consumed_mah

    @property
    def soc(self) -> float:
        return max(0.0, self.remaining_mah / self.params.get("BATT_CAPACITY"))

    @property
    def resting_voltage(self) -> float:
        """What the pack would read at rest (AP_BattMonitor's voltage_resting_estimate; known
        exactly here, ArduPilot estimates the resistance)."""
        return CELLS * cell_ocv(self.soc)

    @property
    def voltage(self) -> float:
        return max(0.0, self.resting_voltage - self.current_a * RESISTANCE_OHM)

    @property
    def remaining_pct(self) -> int:
        return int(round(100 * self.soc))

    def due(self, now_s: float) -> bool:
        """True at most every CHECK_PERIOD_S of sim time (the battery monitor's read rate)."""
        if now_s + 1e-9 < self._next_check_s:
            return False
        self._next_check_s = now_s + CHECK_PERIOD_S
        return True

    def update_failsafe(self, now_s: float) -> BattFailsafe:
        """The level the monitor reports now (update_failsafes), voltages timed by BATT_LOW_TIMER."""
        g = self.params.get
        v = self.resting_voltage if g("BATT_FS_VOLTSRC") == 1 else self.voltage
        timer = g("BATT_LOW_TIMER")
        crt_v, low_v = g("BATT_CRT_VOLT"), g("BATT_LOW_VOLT")
        if v > 0 and crt_v > 0 and v < crt_v:
            if self._critical_since_s is None:
                self._critical_since_s = now_s
            elif timer > 0 and now_s - self._critical_since_s > timer:
                return BattFailsafe.CRITICAL
        else:
            self._critical_since_s = None
        crt_mah, low_mah = g("BATT_CRT_MAH"), g("BATT_LOW_MAH")
        if crt_mah > 0 and self.remaining_mah < crt_mah:
            return BattFailsafe.CRITICAL
        if v > 0 and low_v > 0 and v < low_v:
            if self._low_since_s is None:
                self._low_since_s = now_s
            elif timer > 0 and now_s - self._low_since_s > timer:
                return BattFailsafe.LOW
        else:
            self._low_since_s = None
        if low_mah > 0 and self.remaining_mah < low_mah:
            return BattFailsafe.LOW
        return BattFailsafe.NONE

    def check(self, now_s: float) -> tuple[BattFailsafe, str] | None:
        """check_failsafes: a level above the one reached so far, with its announcement."""
        level = self.update_failsafe(now_s)
        if level <= self.failsafe:
            return None
        self.failsafe = level
        name = "low" if level == BattFailsafe.LOW else "critical"
        return level, f"Battery 1 is {name} {self.voltage:.2f}V used {self.consumed_mah:.0f} mAh"
