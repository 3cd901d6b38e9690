"""RC input: ArduPilot's RC_Channels / RC_Channel for a vehicle whose only "receiver" is MAVLink.

The SITL vehicle has no RC receiver: channel values come from RC_CHANNELS_OVERRIDE and
MANUAL_CONTROL (GCS_Common.cpp ``handle_rc_channels_override``, ``handle_manual_control``), each
taken as ArduPilot takes it (docs/reference/ardupilot.md §10):

- RC_CHANNELS_OVERRIDE: channels 1-8, UINT16_MAX = leave alone, 0 = release; channels 9-18, 0 and
  UINT16_MAX = leave alone, UINT16_MAX-1 = release. Only from SYSID_MYGCS.
- MANUAL_CONTROL: axes in -1000..1000 mapped onto RCn_MIN..RCn_MAX of the mapped channel
  (``GCS_MAVLINK::manual_override``); INT16_MAX releases the channel. The family says which axis
  feeds which channel (``ManualAxes``).
- An override lasts RC_OVERRIDE_TIME (s; 0 disables overrides, -1 never times out). A channel
  whose override ended or was released keeps its last value (RC_Channel::update leaves radio_in as
  it was when there is no receiver); the RC failsafe (``last_frame_s``) is what notices the loss.

A channel's stick position follows RC_Channel: ``pwm_to_angle_dz_trim`` (symmetric about RCn_TRIM
with the dead zone RCn_DZ, -1..1) and ``pwm_to_range_dz`` (from RCn_MIN + DZ to RCn_MAX, 0..1),
in floating point, RCn_REVERSED honoured. The flight-mode switch is ``read_mode_switch``: six PWM
bands, a position must hold 200 ms before the mode changes. Everything here runs only once an RC
input has arrived, so a vehicle flown by a ground station alone pays nothing per step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from autopilot.parameters import ParameterTable

NUM_CHANNELS = 18  # RC_CHANNELS / RC_CHANNELS_OVERRIDE carry 18
NUM_CALIBRATED = 16  # RCn_* parameters exist for 1..16
UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF
SWITCH_DEBOUNCE_S = 0.2  # RC_Channel::debounce_completed, SWITCH_DEBOUNCE_TIME_MS
RC_MIN_LIMIT_PWM = 800  # read_mode_switch ignores pulses at or outside these
RC_MAX_LIMIT_PWM = 2200
# read_mode_switch's bands: below 1231 position 0, below 1361 position 1, ... 1750 and above 5.
_SWITCH_BANDS = (1231, 1361, 1491, 1621, 1750)


@dataclass(frozen=True, slots=True)
class ManualAxes:
    """Which channel each MANUAL_CONTROL axis drives, as (RCMAP parameter, offset, scaler, reversed)
    in GCS_MAVLINK_<vehicle>::handle_manual_control_axes; None = not used by this vehicle."""

    x: tuple[str, int, float, bool] | None
    y: tuple[str, int, float, bool] | None
    z: tuple[str, int, float, bool] | None
    r: tuple[str, int, float, bool] | None
    z_min: int = -1000  # Copter ignores the whole message when z < 0 (no negative thrust)


@dataclass(slots=True)
class _Cal:
    min: int = 1100
    trim: int = 1500
    max: int = 1900
    reversed: bool = False
    dz: int = 0


class RcInput:
    """Channel values, their age and the stick positions derived from them."""

    def __init__(
        self,
        params: ParameterTable,
        mode_channel_param: str,
        mode_param_prefix: str,
        on_mode_switch: Callable[[int], None],
    ) -> None:
        self.params = params
        self.pwm = [0] * NUM_CHANNELS  # radio_in (0 = never had a value)
        self._override_s = [-1.0] * NUM_CHANNELS  # when each override last came (-1 = none active)
        self.seen = False  # has_ever_seen_rc_input
        self.last_frame_s = -1.0  # when the last new RC frame came (RC_Channels::read_input true)
        self.frames = 0
        self._mode_channel_param = mode_channel_param
        self._mode_param_prefix = mode_param_prefix
        self._on_mode_switch = on_mode_switch
        self._switch_position = -1  # current_position (-1 = none yet)
        self._debounce_position = -1
        self._debounce_since_s = 0.0
        self.cal = [_Cal() for _ in range(NUM_CALIBRATED)]
        self._load_calibration()
        params.watch("RC", lambda name, value: self._load_calibration())

    def _load_calibration(self) -> None:
        g = self.params.get
        for n in range(1, NUM_CALIBRATED + 1):
            c = self.cal[n - 1]
            c.min, c.trim, c.max = int(g(f"RC{n}_MIN")), int(g(f"RC{n}_TRIM")), int(g(f"RC{n}_MAX"))
            c.reversed, c.dz = bool(g(f"RC{n}_REVERSED")), int(g(f"RC{n}_DZ"))

    # ---------------------------------------------------------------- input
    def _override_timeout_s(self) -> float:
        return self.params.get("RC_OVERRIDE_TIME")

    def set_override(self, channel: int, value: int, now_s: float) -> None:
        """RC_Channel::set_override for channel ``channel`` (1-based); 0 releases it."""
        if self._override_timeout_s() == 0.0:
            return  # RC_OVERRIDE_TIME = 0: overrides are disabled
        i = channel - 1
        if value == 0:
            self._override_s[i] = -1.0
        else:
            self.pwm[i] = value
            self._override_s[i] = now_s
        self._new_frame(now_s)

    def override_message(self, values: list[int], now_s: float) -> None:
        """RC_CHANNELS_OVERRIDE's 18 fields."""
        for i, v in enumerate(values[:8]):
            if v != UINT16_MAX:
                self.set_override(i + 1, v, now_s)
        for i, v in enumerate(values[8:NUM_CHANNELS], start=8):
            if v != 0 and v != UINT16_MAX:
                self.set_override(i + 1, 0 if v == UINT16_MAX - 1 else v, now_s)

    def manual_control(self, axes: ManualAxes, x: int, y: int, z: int, r: int, now_s: float) -> None:
        """MANUAL_CONTROL's axes through GCS_MAVLINK::manual_override."""
        if z < axes.z_min:
            return
        for mapping, value in ((axes.y, y), (axes.x, x), (axes.z, z), (axes.r, r)):
            if mapping is None:
                continue
            rcmap, offset, scaler, reverse = mapping
            channel = int(self.params.get(rcmap))
            pwm = 0
            if value != INT16_MAX:
                c = self.cal[channel - 1]
                v = -value if reverse else value
                pwm = int(c.min + (c.max - c.min) * (v + offset) / scaler)
                # An axis beyond +-1000 would leave the pulse range (ArduPilot's int16 wraps): keep
                # it a pulse width RC_CHANNELS can carry, 1 us .. UINT16_MAX - 2 (0 means released).
                pwm = max(1, min(UINT16_MAX - 2, pwm))
            self.set_override(channel, pwm, now_s)

    def _new_frame(self, now_s: float) -> None:
        self.seen = True
        self.last_frame_s = now_s
        self.frames += 1

    def has_active_overrides(self, now_s: float) -> bool:
        """RC_Channels::has_active_overrides: an override younger than RC_OVERRIDE_TIME."""
        timeout = self._override_timeout_s()
        if timeout == 0.0:
            return False
        return any(t >= 0.0 and (timeout < 0.0 or now_s - t < timeout) for t in self._override_s)

    # ---------------------------------------------------------------- sticks
    def channel(self, rcmap: str) -> int:
        return int(self.params.get(rcmap))

    def angle(self, channel: int) -> float:
        """pwm_to_angle_dz_trim / high_in: -1..1 about the trim (0 without a value)."""
        pwm = self.pwm[channel - 1]
        if pwm == 0 or channel > NUM_CALIBRATED:
            return 0.0
        c = self.cal[channel - 1]
        r_in = min(max(pwm, c.min), c.max)
        high, low = c.trim + c.dz, c.trim - c.dz
        sign = -1.0 if c.reversed else 1.0
        if pwm > high and c.max != high:
            return sign * (r_in - high) / (c.max - high)
        if pwm < low and low != c.min:
            return sign * (r_in - low) / (low - c.min)
        return 0.0

    def range(self, channel: int) -> float:
        """pwm_to_range_dz / high_in: 0..1 from RCn_MIN + DZ (0 without a value)."""
        pwm = self.pwm[channel - 1]
        if pwm == 0 or channel > NUM_CALIBRATED:
            return 0.0
        c = self.cal[channel - 1]
        r_in = min(max(pwm, c.min), c.max)
        if c.reversed:
            r_in = c.max - (r_in - c.min)
        low = c.min + c.dz
        if r_in > low and c.max != low:
            return (r_in - low) / (c.max - low)
        return 0.0

    def range_mid(self, channel: int) -> float:
        """get_control_mid / high_in: where the trim (the stick's middle) sits on the 0..1 range."""
        c = self.cal[channel - 1]
        low = c.min + c.dz
        mid = (c.min + c.max) // 2
        return max(0.0, (mid - low) / (c.max - low)) if c.max != low else 0.5

    # ---------------------------------------------------------------- mode switch
    def read_mode_switch(self, now_s: float) -> None:
        """RC_Channel::read_mode_switch with its 200 ms debounce."""
        channel = int(self.params.get(self._mode_channel_param))
        if channel <= 0:
            return
        pwm = self.pwm[channel - 1]
        if pwm <= RC_MIN_LIMIT_PWM or pwm >= RC_MAX_LIMIT_PWM:
            return
        position = 5
        for i, edge in enumerate(_SWITCH_BANDS):
            if pwm < edge:
                position = i
                break
        if position == self._switch_position:
            self._debounce_position = position
            return
        if self._debounce_position != position:
            self._debounce_position = position
            self._debounce_since_s = now_s
            return
        if now_s - self._debounce_since_s >= SWITCH_DEBOUNCE_S:
            self._switch_position = position
            self._on_mode_switch(int(self.params.get(f"{self._mode_param_prefix}{position + 1}")))

    def clear_overrides(self) -> None:
        """RC_Channels::clear_overrides (a failsafe takes the sticks away from the ground station)."""
        self._override_s = [-1.0] * NUM_CHANNELS

    def raw(self) -> tuple[int, list[int]]:
        """RC_CHANNELS: the channel count (the highest channel with a value) and the 18 values."""
        count = 0
        for i, v in enumerate(self.pwm):
            if v:
                count = i + 1
        return count, list(self.pwm)
