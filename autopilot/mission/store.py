"""The vehicle's mission, fence and rally lists, each with a capacity, kept in its state file.

As in ArduPilot's AP_Mission, item 0 of the mission is the slot of home: it is stored (a ground
station uploads something there) but read back as the current home (``MissionStore`` keeps the
slot; the protocol fills in home when a client downloads it). A mission is "present" with more than
that one item (``AP_Mission::present``). Each list is one section of the vehicle's state file
(``autopilot.storage.VehicleStore``: ``mission``, ``fence``, ``rally``), written whenever the list
changes, so it survives a restart of the SITL as ArduPilot's missions survive a reboot (eeprom.bin).
"""

from __future__ import annotations

from collections.abc import Sequence

from autopilot.mission.items import FENCE, MISSION, RALLY, TYPE_NAMES, MissionItem
from autopilot.storage import StorageError, VehicleStore

# Items each list holds. ArduPilot's limits come from the board's storage (AP_Mission::num_commands_max,
# AC_PolyFence_loader::max_items, AP_Rally::get_rally_max) and so differ by board; these are ours
# (docs/sitl.md, "Missions").
CAPACITY = {MISSION: 700, FENCE: 100, RALLY: 20}


class MissionStore:
    """Three lists of ``MissionItem`` (seq = position), persisted in ``store``."""

    def __init__(self, store: VehicleStore) -> None:
        self._store = store
        self._lists: dict[int, tuple[MissionItem, ...]] = {}
        self.changes = {MISSION: 0, FENCE: 0, RALLY: 0}  # bumped on every change (AUTO watches it)
        for mtype, name in TYPE_NAMES.items():
            self._lists[mtype] = self._load(mtype, name)

    def _load(self, mtype: int, name: str) -> tuple[MissionItem, ...]:
        raw = self._store.get(name)
        if raw is None:
            return ()
        try:
            return tuple(MissionItem.from_dict(i, d, mtype) for i, d in enumerate(raw["items"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise StorageError(
                f"{self._store.path}: the {name} section is not a list of mission items ({exc!r}); "
                "start with --wipe to replace it"
            ) from None

    def items(self, mtype: int) -> tuple[MissionItem, ...]:
        return self._lists[mtype]

    def count(self, mtype: int) -> int:
        return len(self._lists[mtype])

    @staticmethod
    def capacity(mtype: int) -> int:
        return CAPACITY[mtype]

    def replace(self, mtype: int, items: Sequence[MissionItem]) -> None:
        """The whole list becomes ``items`` (renumbered from 0) and is written to the state file."""
        new = tuple(item.renumbered(i) for i, item in enumerate(items))
        self._store.put(
            TYPE_NAMES[mtype], {"items": [item.to_dict() for item in new]}
        )  # may raise: kept as was
        self._lists[mtype] = new
        self.changes[mtype] += 1

    def clear(self, mtype: int) -> None:
        self.replace(mtype, ())

    @property
    def mission_present(self) -> bool:
        """More than the home slot (ArduPilot's ``AP_Mission::present``)."""
        return self.count(MISSION) > 1
