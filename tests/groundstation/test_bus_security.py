"""Bus security without vehicles (issue 17): a router on mutual TLS whose access control names each
vehicle by its certificate's common name. Sessions with the mission's certificates exchange states; a
session without a certificate is refused; one with quad2's certificate may not put on quad1's keys or
declare its liveliness; settings that cannot work are one-line errors naming the flag."""

from __future__ import annotations

import time

import pytest

from groundstation.coordination.bus import BusConfig, BusError, CoordinationBus
from groundstation.coordination.router import Router, RouterConfig
from groundstation.coordination.security import BusSecurity, SecurityError, access_control, read_credentials
from groundstation.coordination.state import CoordState
from tests.integration.certs import make_certs
from tests.support import free_port

MISSION = "sec"
IDS = ("quad1", "quad2")


def _state(vid: str, seq: int, gamma: float = 0.1) -> CoordState:
    return CoordState(vid, 0, gamma, 0.01, 0.1 * seq, seq)


@pytest.fixture(scope="module")
def tls_router(tmp_path_factory):
    certs = make_certs(tmp_path_factory.mktemp("tls"), ["router", *IDS])
    endpoint = f"tls/127.0.0.2:{free_port()}"
    ca = certs["ca"][0]
    sec = BusSecurity(tls_ca=ca, tls_cert=certs["router"][0], tls_key=certs["router"][1])
    config = RouterConfig(
        listen=(endpoint,), security=sec, mission=MISSION, vehicles=IDS, acl_by=("cert_common_names",)
    )
    with Router(config):
        yield endpoint, certs


def _bus(endpoint, certs, who: str | None, agents=()) -> CoordinationBus:
    ca = certs["ca"][0]
    sec = (
        BusSecurity(tls_ca=ca)
        if who is None
        else BusSecurity(tls_ca=ca, tls_cert=certs[who][0], tls_key=certs[who][1])
    )
    cfg = BusConfig(
        mission=MISSION, mode="client", connect=(endpoint,), security=sec, vehicles=IDS, lease_ms=1000
    )
    return CoordinationBus(cfg, agents=agents)


def test_the_mission_s_certificates_talk_an_impostor_is_denied(tls_router):
    endpoint, certs = tls_router
    with _bus(endpoint, certs, "quad1") as b1, _bus(endpoint, certs, "quad2") as b2:
        a1, a2 = b1.agent("quad1"), b2.agent("quad2")
        assert b1.wait_alive(["quad2"], 10.0) and b2.wait_alive(["quad1"], 10.0)
        a2.publish(_state("quad2", 0))
        assert a1.wait_for(["quad2"], seq=0, timeout_s=10.0)
        # quad2's certificate, quad1's key and token: the router drops both (no error on the sender's side)
        with _bus(endpoint, certs, "quad2") as impostor:
            session = impostor._session
            token = session.liveliness().declare_token(f"coopsim/{MISSION}/quad1/alive")
            for k in range(1, 21):
                session.put(f"coopsim/{MISSION}/quad1/state", b"forged")
                a2.publish(_state("quad2", k))
            assert a1.wait_for(["quad2"], seq=20, timeout_s=10.0)  # the honest traffic after it came
            time.sleep(0.3)  # the forged puts went first on the same link; give them time anyway
            # nothing forged reached quad2: no rejected payload (it never arrived) and quad1 is the real one
            assert b2.counters().states_rejected == 0, b2.counters().recent_rejects
            assert b2.latest_states().get("quad1") is None
            token.undeclare()


def test_no_certificate_is_refused(tls_router):
    endpoint, certs = tls_router
    with pytest.raises(BusError, match="accepted this session"):
        _bus(endpoint, certs, None)


def test_bad_security_settings_are_one_line_errors(tmp_path):
    with pytest.raises(SecurityError, match="--bus-credentials .*no such credentials file"):
        BusSecurity(credentials=tmp_path / "missing")
    (tmp_path / "c").write_text("no colon here\n")
    with pytest.raises(SecurityError, match="expected one line 'user:password'"):
        read_credentials(tmp_path / "c")
    (tmp_path / "cert.pem").write_text("x")
    with pytest.raises(SecurityError, match="--bus-tls-cert and --bus-tls-key go together"):
        BusSecurity(tls_cert=tmp_path / "cert.pem")
    with pytest.raises(BusError, match="--users"):
        RouterConfig(listen=("tcp/127.0.0.1:1",), mission="m", vehicles=("a",))
    with pytest.raises(BusError, match="linked to another router needs --acl-by cert"):
        RouterConfig(
            listen=("tcp/127.0.0.1:1",), connect=("tcp/127.0.0.1:2",), mission="m", vehicles=("a",),
            security=BusSecurity(users=tmp_path / "cert.pem"),
        )  # fmt: skip
    with pytest.raises(SecurityError):
        access_control("m", ["a"], by=("emails",))


def test_the_access_control_gives_each_vehicle_its_own_keys_only():
    acl = access_control("m", ["asv1", "quad1"], by=("usernames",))
    assert acl["default_permission"] == "deny"
    own = {r["id"]: r for r in acl["rules"]}
    assert own["own-asv1"]["key_exprs"] == ["coopsim/m/asv1/**"] and own["own-asv1"]["flows"] == ["ingress"]
    policy = next(p for p in acl["policies"] if p["rules"] == ["own-asv1"])
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert [subjects[s]["usernames"] for s in policy["subjects"]] == [["asv1"]]


def test_network_bus_table_in_a_mission(tmp_path):
    """``[network.bus]``: mode, endpoints and the security files (relative to the mission, {vehicle} the
    process's vehicle); the flags override it; bad values are one-line mission errors naming the key."""
    import tomllib

    from groundstation.mission import MissionError, parse_mission
    from groundstation.run.mission_run import MissionRun
    from groundstation.run.options import RunError, RunOptions
    from tests.support import REPO

    data = tomllib.loads((REPO / "missions" / "quad2_parallel_lines.toml").read_text())
    data["network"] = {"bus": {"mode": "client", "connect": ["tcp/10.0.0.1:7447"]}}
    data["network"]["bus"]["credentials_file"] = "secrets/{vehicle}.cred"
    mission_file = tmp_path / "m.toml"
    mission_file.write_text("")  # only its directory matters: the files are relative to it
    (tmp_path / "secrets").mkdir()
    (tmp_path / "secrets" / "quad2.cred").write_text("quad2:pw\n")
    mission = parse_mission(data, source=str(mission_file))
    assert mission.network.bus.connect == ("tcp/10.0.0.1:7447",)
    run = MissionRun(mission, RunOptions(only=("quad2",), out_dir=tmp_path / "o"))
    config = run._bus_config()
    assert config.mode == "client" and config.connect == ("tcp/10.0.0.1:7447",)
    assert config.security.credentials == (tmp_path / "secrets" / "quad2.cred").resolve()
    flags = RunOptions(only=("quad2",), bus_connect=("tcp/10.0.0.2:7447",), out_dir=tmp_path / "o")
    assert MissionRun(mission, flags)._bus_config().connect == ("tcp/10.0.0.2:7447",)
    # quad1 has no credentials file: the error names the key's file
    with pytest.raises(RunError, match=r"network.bus: .*quad1.cred: no such credentials file"):
        MissionRun(mission, RunOptions(only=("quad1",), out_dir=tmp_path / "o"))._bus_config()
    for bad, match in (
        ({"mode": "client"}, "network.bus.mode.*needs connect"),
        ({"connect": "tcp/1.2.3.4:7447"}, "network.bus.connect.*list of Zenoh endpoints"),
        ({"mode": "router"}, "network.bus.mode"),
        ({"tls_cert_file": "a.pem"}, "tls_key_file go together"),
        ({"password": "x"}, "password"),
    ):
        data["network"]["bus"] = bad
        with pytest.raises(MissionError, match=match):
            parse_mission(data, source=str(mission_file))
