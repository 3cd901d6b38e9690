"""Mission sequencing (autopilot.mission.executor) against a scripted runner: no vehicle, no time.

The runner records every start and completes a command when the test says so, so each assertion is
about the order AP_Mission runs commands in (docs/reference/ardupilot.md §8.3).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.executor import MissionExecutor, MissionState
from autopilot.mission.items import MissionItem

C = mavlink
WP, DELAY = C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_CONDITION_DELAY


def item(seq: int, command: int = WP, p1: float = 0.0, p2: float = 0.0) -> MissionItem:
    return MissionItem(seq, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command, param1=p1, param2=p2, x=1, y=1, z=5.0)


class Runner:
    def __init__(self, cannot: frozenset[int] = frozenset()) -> None:
        self.started: list[int] = []
        self.done: set[int] = set()  # seqs that verify as complete
        self.cannot = cannot  # commands that fail to start
        self.completed = 0

    def start_command(self, it: MissionItem) -> bool:
        self.started.append(it.seq)
        return it.command not in self.cannot

    def verify_command(self, it: MissionItem) -> bool:
        return it.seq in self.done

    def mission_complete(self) -> None:
        self.completed += 1


def run(items: list[MissionItem], finish_all: bool = True, steps: int = 50) -> tuple[MissionExecutor, Runner]:
    ex = MissionExecutor(lambda: items)
    r = Runner()
    ex.start(r)
    for _ in range(steps):
        if finish_all and ex.nav is not None:
            r.done.add(ex.nav.seq)
        if ex.do is not None:
            r.done.add(ex.do.seq)
        ex.update(r)
        if ex.state == MissionState.COMPLETE:
            break
    return ex, r


def test_nav_commands_run_in_order_from_item_1_and_the_mission_completes_once():
    items = [item(0), item(1), item(2), item(3)]
    ex, r = run(items)
    assert r.started == [1, 2, 3] and r.completed == 1 and ex.state == MissionState.COMPLETE
    assert ex.current_nav_index == 3


def test_do_commands_after_a_nav_command_run_one_by_one_once_it_completes():
    items = [item(0), item(1), item(2, DELAY, 5), item(3, C.MAV_CMD_DO_CHANGE_SPEED, 1, 2), item(4)]
    ex = MissionExecutor(lambda: items)
    r = Runner()
    ex.start(r)
    ex.update(r)
    assert r.started == [1] and ex.nav.seq == 1  # nothing runs ahead of the NAV command
    r.done.add(1)
    ex.update(r)  # WP 1 done: the first DO command on the way starts, then WP 4
    assert r.started == [1, 2, 4] and ex.do.seq == 2
    ex.update(r)
    assert r.started == [1, 2, 4]  # the condition holds the next DO command back
    r.done.add(2)
    ex.update(r)
    ex.update(r)
    assert r.started == [1, 2, 4, 3] and ex.nav.seq == 4


def test_do_jump_repeats_its_target_param2_times_then_goes_on():
    items = [item(0), item(1), item(2), item(3, C.MAV_CMD_DO_JUMP, 1, 2), item(4)]
    ex, r = run(items)
    assert r.started == [1, 2, 1, 2, 1, 2, 4] and r.completed == 1
    assert ex.jump_counts == {3: 2}
    assert ex.notes == ["Mission: 3 Jump 1/2", "Mission: 3 Jump 2/2"]


def test_a_jump_for_ever_keeps_looping_and_an_invalid_jump_ends_the_mission():
    forever = [item(0), item(1), item(2, C.MAV_CMD_DO_JUMP, 1, -1), item(3)]
    ex, r = run(forever, steps=20)
    assert r.completed == 0 and r.started[:6] == [1, 1, 1, 1, 1, 1]
    invalid = [item(0), item(1), item(2, C.MAV_CMD_DO_JUMP, 9, 3), item(3)]
    _, r = run(invalid)
    assert r.started == [1] and r.completed == 1  # AP_Mission::get_next_cmd gives up at a bad target


def test_a_nav_command_the_vehicle_cannot_run_is_passed_over():
    items = [item(0), item(1, C.MAV_CMD_NAV_TAKEOFF), item(2)]
    ex = MissionExecutor(lambda: items)
    r = Runner(cannot=frozenset({C.MAV_CMD_NAV_TAKEOFF}))
    ex.start(r)
    assert r.started == [1, 2] and ex.nav.seq == 2


def test_stop_keeps_the_command_for_resume_and_set_current_moves_while_stopped():
    items = [item(0), item(1), item(2), item(3)]
    ex = MissionExecutor(lambda: items)
    r = Runner()
    ex.start(r)
    r.done.add(1)
    ex.update(r)
    ex.stop()
    assert ex.state == MissionState.STOPPED and ex.nav.seq == 2
    ex.resume(r)
    assert ex.state == MissionState.RUNNING and r.started[-1] == 2  # the command restarts
    ex.stop()
    assert ex.set_current(3, r) and ex.state == MissionState.STOPPED and ex.nav.seq == 3
    ex.resume(r)
    assert r.started[-1] == 3
    assert not ex.set_current(7, r)  # no such item


def test_set_current_0_restarts_from_1_and_a_completed_mission_resumes_from_the_start():
    items = [item(0), item(1), item(2)]
    ex, r = run(items)
    assert ex.state == MissionState.COMPLETE
    ex.resume(r)
    assert r.started[-1] == 1 and ex.state == MissionState.RUNNING
    assert ex.set_current(0, r) and ex.nav.seq == 1


def test_starts_with_takeoff_looks_past_nav_delays():
    takeoff = [item(0), item(1, C.MAV_CMD_NAV_DELAY, 3), item(2, C.MAV_CMD_NAV_TAKEOFF), item(3)]
    assert MissionExecutor(lambda: takeoff).starts_with_takeoff(restart=True)
    plain = [item(0), item(1), item(2, C.MAV_CMD_NAV_TAKEOFF)]
    assert not MissionExecutor(lambda: plain).starts_with_takeoff(restart=True)
    assert not MissionExecutor(lambda: [item(0)]).starts_with_takeoff(restart=True)
