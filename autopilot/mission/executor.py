"""Mission execution: which command runs now, in the shape of ArduPilot's AP_Mission.

Pure sequencing, no flying: a ``CommandRunner`` (the vehicle's AUTO mode) starts and verifies each
command; this module decides which command comes next. As ``libraries/AP_Mission/AP_Mission.cpp``
(docs/reference/ardupilot.md §8.3):

- two commands are current at a time: a NAV command (a place to go or something to do there) and a
  DO/CONDITION command. When a NAV command completes, the search for the next one starts the first DO
  command on the way; the DO commands between the two NAV commands then run one after another while
  the vehicle flies the next one, and any still running when it completes are dropped;
- a NAV command that cannot start (the vehicle lacks it) is passed over;
- DO_JUMP jumps to its target (param1) param2 times (-1 = for ever; "Mission: N Jump i/n"), counted
  per jump from the mission's start; an exhausted jump is passed over, an invalid one ends the search
  (and so the mission), as do 64 jumps without a command;
- item 0 is home and never run; running out of commands completes the mission and calls
  ``mission_complete`` (what the vehicle then does is its own: AUTO's end-of-mission behaviour);
- ``stop`` keeps the current command for ``resume``; ``set_current`` moves to another command (and
  to 1 from 0, resetting the jump counters) whether running or not.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import IntEnum
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.items import MissionItem

NAV_LAST = mavlink.MAV_CMD_NAV_LAST  # every NAV command id is below this (AP_Mission::is_nav_cmd)
_SKIPPABLE_BEFORE_TAKEOFF = frozenset({mavlink.MAV_CMD_NAV_DELAY})
_TAKEOFF = frozenset({mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_TAKEOFF_LOCAL})
MAX_JUMPS_PER_SEARCH = 64  # AP_Mission::get_next_cmd's max_loops: a DO_JUMP loop cannot hang the search


class MissionState(IntEnum):
    """AP_Mission::mission_state."""

    STOPPED = 0
    RUNNING = 1
    COMPLETE = 2


class CommandRunner(Protocol):
    def start_command(self, item: MissionItem) -> bool:
        """Start ``item``; False when the vehicle cannot run it."""
        ...

    def verify_command(self, item: MissionItem) -> bool:
        """Has ``item`` completed?"""
        ...

    def mission_complete(self) -> None:
        """The last command completed."""
        ...


def is_nav(item: MissionItem) -> bool:
    return item.command < NAV_LAST


class MissionExecutor:
    """AP_Mission's state over the items ``items()`` returns (the stored mission, home at 0)."""

    def __init__(self, items: Callable[[], Sequence[MissionItem]]) -> None:
        self._items = items
        self.state = MissionState.STOPPED
        self.nav: MissionItem | None = None
        self.do: MissionItem | None = None
        self.nav_loaded = False
        self.do_loaded = False
        self._do_all_done = False
        self.jump_counts: dict[int, int] = {}  # DO_JUMP seq -> times jumped
        self.notes: list[str] = []  # texts for the ground station ("Mission: 3 Jump 1/2"), drained by AUTO

    @property
    def current_nav_index(self) -> int:
        """What MISSION_CURRENT reports: the current NAV command, 0 when there is none."""
        return self.nav.seq if self.nav is not None else 0

    # ---------------------------------------------------------------- control
    def reset(self) -> None:
        self.nav = self.do = None
        self.nav_loaded = self.do_loaded = self._do_all_done = False
        self.jump_counts.clear()

    def start(self, runner: CommandRunner) -> None:
        self.state = MissionState.RUNNING
        self.reset()
        if not self._advance_nav(runner):
            self._complete(runner)

    def stop(self) -> None:
        self.state = MissionState.STOPPED

    def resume(self, runner: CommandRunner) -> None:
        if self.state == MissionState.COMPLETE or self.nav is None:
            self.start(runner)
            return
        self.state = MissionState.RUNNING
        items = self._items()
        if self.nav.seq >= len(items):
            self.start(runner)  # that command is no longer in the mission
            return
        self.nav = items[self.nav.seq]
        if self.do_loaded and self.do is not None:
            self.set_current(self.do.seq, runner)
        elif self.nav_loaded:
            self.set_current(self.nav.seq, runner)

    def start_or_resume(self, runner: CommandRunner, restart: bool) -> None:
        """MIS_RESTART: 1 = from the first command, 0 = where it left off."""
        if restart:
            self.start(runner)
        else:
            self.resume(runner)

    def set_current(self, index: int, runner: CommandRunner) -> bool:
        items = self._items()
        if index >= len(items) or len(items) <= 1 or index < 0:
            return False
        self.do, self.do_loaded, self._do_all_done = None, False, False
        self.nav_loaded = False
        if index == 0 or self.state == MissionState.COMPLETE:
            self.jump_counts.clear()
            index = max(index, 1)
        if self.state != MissionState.RUNNING:
            # Point at the next NAV command from ``index`` (and the DO command before it, if any),
            # to be started by resume(); the mission is then "stopped" there.
            i = index
            while not self.nav_loaded:
                cmd = self._next_cmd(i, increment=True)
                if cmd is None:
                    self.nav = None
                    return False
                if is_nav(cmd):
                    self.nav, self.nav_loaded = cmd, True
                elif not self.do_loaded:
                    self.do, self.do_loaded = cmd, True
                i = cmd.seq + 1
            self._do_all_done = not self.do_loaded
            self.state = MissionState.STOPPED
            return True
        if not self._advance_nav(runner, index):
            self._complete(runner)
            return False
        return True

    def restart_current_nav(self, runner: CommandRunner) -> bool:
        """The stored mission changed under a running NAV command: start it again from the new list."""
        items = self._items()
        if self.nav is None or self.nav.seq >= len(items) or not is_nav(items[self.nav.seq]):
            return False
        self.nav = items[self.nav.seq]
        self.nav_loaded = runner.start_command(self.nav)
        return self.nav_loaded

    def starts_with_takeoff(self, restart: bool) -> bool:
        """Does the mission (or, resuming, what is left of it) begin with a takeoff, NAV_DELAYs aside?"""
        index = 1 if restart or self.nav is None else self.nav.seq
        for _ in range(16):
            cmd = self.next_nav(index)
            if cmd is None:
                return False
            if cmd.command in _TAKEOFF:
                return True
            if cmd.command not in _SKIPPABLE_BEFORE_TAKEOFF:
                return False
            index = cmd.seq + 1
        return False

    # ---------------------------------------------------------------- running
    def update(self, runner: CommandRunner) -> None:
        """One step: verify the current commands and start the next ones."""
        if self.state != MissionState.RUNNING or not self._items():
            return
        if not self.nav_loaded or self.nav is None:
            if not self._advance_nav(runner):
                self._complete(runner)
                return
        elif runner.verify_command(self.nav):
            self.nav_loaded = False
            if not self._advance_nav(runner):
                self._complete(runner)
                return
        if not self.do_loaded:
            self._advance_do(runner)
        elif self.do is not None and runner.verify_command(self.do):
            self.do_loaded = False

    def _complete(self, runner: CommandRunner) -> None:
        self.state = MissionState.COMPLETE
        runner.mission_complete()

    def _advance_nav(self, runner: CommandRunner, start: int | None = None) -> bool:
        if self.nav_loaded:
            return False
        if start is None:
            start = self.nav.seq + 1 if self.nav is not None else 1
        self.do, self.do_loaded, self._do_all_done = None, False, False
        index = max(start, 1)
        while not self.nav_loaded:
            cmd = self._next_cmd(index, increment=True)
            if cmd is None:
                return False
            if is_nav(cmd):
                self.nav = cmd
                self.nav_loaded = runner.start_command(cmd)
            elif not self.do_loaded:
                self.do, self.do_loaded = cmd, True
                runner.start_command(cmd)
            index = cmd.seq + 1
        # No DO command on the way to this NAV command: none runs until it completes.
        self._do_all_done = not self.do_loaded
        return True

    def _advance_do(self, runner: CommandRunner) -> None:
        if self._do_all_done or self.do is None:
            return
        cmd = self._next_cmd(self.do.seq + 1, increment=False)
        if cmd is None or is_nav(cmd):
            self._do_all_done = True
            return
        self.do, self.do_loaded = cmd, True
        runner.start_command(cmd)

    # ---------------------------------------------------------------- searching
    def _next_cmd(self, start: int, *, increment: bool) -> MissionItem | None:
        """The command at or after ``start`` with every DO_JUMP followed (AP_Mission::get_next_cmd);
        ``increment`` counts the jumps taken (only when advancing the NAV command)."""
        items = self._items()
        index = start
        first_jump: int | None = None
        for _ in range(len(items) + MAX_JUMPS_PER_SEARCH + 1):
            if not 0 <= index < len(items):
                return None
            cmd = items[index]
            if cmd.command != mavlink.MAV_CMD_DO_JUMP:
                return cmd
            target, times = int(cmd.param1), int(cmd.param2)
            if not 0 < target < len(items):
                return None
            if not increment and first_jump == index:
                return None  # this jump again without counting: it would never end
            first_jump = index if first_jump is None else first_jump
            done = self.jump_counts.get(cmd.seq, 0)
            if times < 0:
                index = target
            elif done < times:
                if increment:
                    self.jump_counts[cmd.seq] = done + 1
                    self.notes.append(f"Mission: {cmd.seq} Jump {done + 1}/{times}")
                index = target
            else:
                index += 1
        return None

    def next_nav(self, start: int) -> MissionItem | None:
        items = self._items()
        index = start
        for _ in range(len(items) + MAX_JUMPS_PER_SEARCH):  # bounded: jumps may lead back
            if index >= len(items):
                return None
            cmd = self._next_cmd(index, increment=False)
            if cmd is None:
                return None
            if is_nav(cmd):
                return cmd
            index = cmd.seq + 1
        return None
