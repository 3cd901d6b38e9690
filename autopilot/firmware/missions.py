"""The firmware's side of missions: the stored lists, the protocol serving them, the executor AUTO
drives, and what MISSION_CURRENT / MISSION_ITEM_REACHED report.

``MissionSupport`` is the ``MissionHost`` the protocol asks (home as item 0, the current command,
whether the mission may be cleared, guided go-to items) and holds the one ``MissionExecutor`` of the
vehicle, as ArduPilot's vehicle owns one AP_Mission that AUTO runs and every GCS link reads.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.executor import MissionExecutor, MissionState
from autopilot.mission.items import MISSION, MissionItem, item_ned
from autopilot.mission.protocol import MissionProtocol
from autopilot.mission.store import MissionStore
from autopilot.storage import VehicleStore

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

_MISSION_STATE = {
    MissionState.STOPPED: mavlink.MISSION_STATE_NOT_STARTED,
    MissionState.RUNNING: mavlink.MISSION_STATE_ACTIVE,
    MissionState.COMPLETE: mavlink.MISSION_STATE_COMPLETE,
}


class MissionSupport:
    def __init__(self, fw: Firmware, store: VehicleStore) -> None:
        self.fw = fw
        self.reached: list[int] = []  # seqs for MISSION_ITEM_REACHED, drained by the endpoint
        self.attach(store)

    def attach(self, store: VehicleStore) -> None:
        """Serve the lists kept in ``store`` (the SITL gives the vehicle's state file after building)."""
        self.store = MissionStore(store)
        self.protocol = MissionProtocol(self.store, self)
        self.executor = MissionExecutor(lambda: self.store.items(MISSION))

    @property
    def present(self) -> bool:
        return self.store.mission_present

    def mission_current(self) -> tuple[int, int, int, int]:
        """MISSION_CURRENT's (seq, total, mission_state, mission_mode), as GCS_MAVLINK::send_mission_current:
        total leaves out home, mission_mode is 1 in a mode that flies the mission (AUTO)."""
        count = self.store.count(MISSION)
        if not self.present:
            state = mavlink.MISSION_STATE_NO_MISSION
        else:
            state = _MISSION_STATE[self.executor.state]
        in_auto = int(self.fw.mode == self.fw.auto_mode)
        return self.executor.current_nav_index, max(count - 1, 0), state, in_auto

    def item_reached(self, seq: int) -> None:
        self.reached.append(seq)

    # ---------------------------------------------------------------- MissionHost
    def home_item(self) -> MissionItem:
        """Home as item 0. ArduPilot sends it in MAV_FRAME_GLOBAL at its altitude above sea level; this
        is the same point as 0 m above home in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, the only frame
        MAVSDK's Mission plugin downloads (on ArduPilot its download fails: mavlink/MAVSDK#2735)."""
        h = self.fw.home_point
        return MissionItem(
            0,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            x=int(round(h.lat_deg * 1e7)),
            y=int(round(h.lon_deg * 1e7)),
            z=0.0,
        )

    def current_nav_index(self) -> int:
        return self.executor.current_nav_index

    def mission_clearable(self) -> bool:
        return self.executor.state != MissionState.RUNNING

    def set_current(self, seq: int) -> bool:
        return self.executor.set_current(seq, self.fw.auto_runner())

    def guided_request(self, item: MissionItem) -> bool:
        """current = 2: a go-to for GUIDED only (GCS_MAVLINK_Rover/Copter::handle_guided_request)."""
        if not item.has_location or not self.fw.flight_mode.in_guided_mode:
            return False
        return self.fw.guided_goto(*self.position_of(item))

    def change_alt_request(self, item: MissionItem) -> None:
        if item.has_location and self.fw.flight_mode.in_guided_mode:
            self.fw.guided_change_alt(self.position_of(item)[2])

    def mission_changed(self, mission_type: int) -> None:
        if mission_type == MISSION:
            self.fw.flight_mode.mission_changed()

    # ---------------------------------------------------------------- positions
    def position_of(self, item: MissionItem) -> tuple[float, float, float]:
        """The item's NED position; zero latitude/longitude or altitude mean the vehicle's own."""
        return item_ned(item, self.fw.home, self.fw.home_point.alt_m, self.fw.here3())
