"""A vehicle class added from outside the packages (tests/toy_vehicle.py), run through the
firmware's arming, mode and guided-setpoint path and the SITL runner's step loop.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from sitl.environment import Current, Environment
from sitl.runner import SitlConfig, SitlRunner
from sitl.vehicles import make_vehicle
from tests.autopilot import firmware_helpers as fh
from tests.toy_vehicle import SIM_TOY, SPEED_MAX_MPS, ToyFirmware, ToyMode, ToyPointMass, registered


@pytest.fixture
def toy() -> Iterator[None]:
    with registered():
        yield


# ---------------------------------------------------------------------- the tests
def test_toy_flies_guided_velocity_and_position_targets_through_the_firmware(toy):
    sim = make_vehicle("toy", physics_dt_s=fh.DT_S)
    fw = make_firmware("toy")
    assert isinstance(fw, ToyFirmware) and fw.mode is ToyMode.HOLD
    d = fh.Driver("toy", fw)

    def fly(n: int) -> None:
        for _ in range(n):
            sim.step(fw.update(sim.nav(), fh.DT_S))
        fw.observe(sim.nav())

    fly(100)
    assert fw.set_mode(ToyMode.GUIDED) == fh.FAILED  # no position estimate yet (EKF at 2 s)
    assert fw.arm() == fh.FAILED
    fly(100)
    assert fw.set_mode(ToyMode.GUIDED) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    assert fw.base_mode() & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    assert d.setpoint(fh.MASK_VELOCITY, vel=(0.5, 0.2, 0.0))
    fly(200)
    # 2 s is ten lag time constants: the velocity is within e^-10 (5e-5) of the command.
    assert abs(sim.vn_mps - 0.5) < 0.5 * 5e-5 and abs(sim.ve_mps - 0.2) < 0.2 * 5e-5
    fly(300)  # no new target for GUID_TIMEOUT: the toy's GUIDED drops it and rests
    assert fw.target is None and "Toy: target timed out" in d.texts()
    assert d.setpoint(fh.MASK_POSITION, pos=(5.0, -3.0, 0.0))
    fly(3000)
    # 30 s of a proportional law at 0.5 /s (time constant 2 s, lag 0.2 s): within a millimetre.
    assert math.hypot(sim.north_m - 5.0, sim.east_m + 3.0) < 1e-3
    assert fw.disarm() == fh.ACCEPTED and d.texts()[-1] == "Toy disarmed"


def test_toy_runs_in_the_sitl_runner_and_feels_its_environment(toy):
    runner = SitlRunner(SitlConfig("toy", lockstep=True, tcp_port=-1, udp_out=(), current_ne_mps=(0.1, 0.0)))
    assert runner.ready_line().startswith("ready vehicle=toy params=default ")
    sim, fw = runner.vehicle, runner.firmware
    assert isinstance(sim, ToyPointMass) and isinstance(fw, ToyFirmware)
    for _ in range(20):  # 2 s of 100 ms frames, in HOLD: the current alone moves it
        runner.frame()
    assert sim.north_m == pytest.approx(0.1 * 2.0, abs=1e-12)  # 200 steps of 0.1 m/s x 10 ms
    assert fw.set_mode(fw.guided_mode) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    assert fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, fh.MASK_VELOCITY, (0, 0, 0), (1.0, 0.0, 0.0), 0, 0)
    for _ in range(20):
        runner.frame()
    assert sim.vn_mps == pytest.approx(1.0, abs=1e-4)  # ten lag time constants (e^-10)
    # The endpoint reports the toy's outputs through its profile's scaling: 1000 + 1000 v / 2 us.
    mav = mavlink.MAVLink(None)
    servo = runner.endpoint.messages.build("SERVO_OUTPUT_RAW", mav, runner.sim_time_s)
    assert servo.servo1_raw == round(1000 + 1000 * sim.vn_mps / SPEED_MAX_MPS)
    hud = runner.endpoint.messages.build("VFR_HUD", mav, runner.sim_time_s)
    assert hud.throttle == round(100 * (sim.vn_mps + sim.ve_mps) / (2 * SPEED_MAX_MPS))
    assert runner.steps == 400 and runner.stats()["step_errors"] == 0


def test_toy_speaks_mavlink_on_a_real_endpoint(toy):
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    runner = SitlRunner(SitlConfig("toy", lockstep=True, tcp_port=0, udp_out=()))  # port 0: the OS picks
    runner.open()
    try:
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{runner.endpoint.tcp_port}", source_system=255)
        try:
            runner.endpoint.poll(0.5)  # accepts the client, which sees every stream at once

            def wait(mtype: str, cond=lambda m: True):
                for _ in range(200):
                    runner.endpoint.poll(0.01)
                    msg = conn.recv_match(type=mtype, blocking=True, timeout=0.05)
                    if msg is not None and cond(msg):
                        return msg
                raise AssertionError(f"no {mtype}")

            hb = wait("HEARTBEAT")
            assert (hb.type, hb.custom_mode) == (mavlink.MAV_TYPE_GENERIC, ToyMode.HOLD)
            for _ in range(25):
                runner.frame()  # 2.5 s: the EKF is up
            conn.mav.command_long_send(
                1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                ToyMode.GUIDED, 0, 0, 0, 0, 0,
            )
            ack = wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED and runner.firmware.mode is ToyMode.GUIDED
        finally:
            conn.close()
    finally:
        runner.endpoint.close()


def test_the_cli_offers_every_registered_class(toy):
    from sitl.__main__ import build_parser

    assert build_parser().parse_args(["--vehicle", "toy"]).vehicle == "toy"


def test_environment_hook_gives_the_toy_the_current_only():
    env = Environment(current=Current(0.3, -0.1))
    assert SIM_TOY.environment(env) == {"current": Current(0.3, -0.1)}
    assert SIM_TOY.idle_actuators() == [0.0, 0.0]
