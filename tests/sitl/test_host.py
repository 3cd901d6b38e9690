"""Many vehicles in one SITL process (sitl/host.py): how --count and --fleet become per-vehicle
configurations, and the one-line errors for bad ones. No sockets, no processes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sitl.host import FleetFileError, count_configs, fleet_configs
from sitl.runner import SitlConfig
from tests.support import REPO

BASE = SitlConfig(vehicle="asv", state_dir="")


def test_count_numbers_instances_ports_sysids_and_tlogs():
    configs = count_configs(
        SitlConfig(vehicle="quad", instance=2, tcp_port=6000, sysid=10, tlog_path="/tmp/x/run.tlog"),
        3,
        explicit_out=False,
    )
    assert [c.instance for c in configs] == [2, 3, 4]
    assert [c.resolved_tcp_port for c in configs] == [6000, 6010, 6020]  # P + 10 k, as instances are
    assert [c.resolved_sysid for c in configs] == [10, 11, 12]
    assert [c.tlog_path for c in configs] == [
        "/tmp/x/run-10.tlog",
        "/tmp/x/run-11.tlog",
        "/tmp/x/run-12.tlog",
    ]
    # The defaults follow the instance exactly as one process per vehicle would.
    d = count_configs(BASE, 2, explicit_out=False)
    assert [c.resolved_tcp_port for c in d] == [5760, 5770]
    assert [c.resolved_udp_out for c in d] == [
        (("127.0.0.1", 14550), ("127.0.0.1", 14551)),
        (("127.0.0.1", 14560), ("127.0.0.1", 14561)),
    ]
    assert [c.resolved_sysid for c in d] == [1, 2]
    # Port 0 stays "any free port" for each.
    assert [
        c.tcp_port for c in count_configs(SitlConfig(vehicle="asv", tcp_port=0), 2, explicit_out=False)
    ] == [0, 0]


@pytest.mark.parametrize(
    ("count", "instance", "out", "expected"),
    [
        (0, 0, False, "--count 0: must be in 1..251"),
        (3, 249, False, "the last instance would be 251 > 250; use at most --count 2"),
        (2, 0, True, "--out with --count 2"),
    ],
)
def test_bad_count(count, instance, out, expected):
    with pytest.raises(ValueError, match=None) as info:
        count_configs(SitlConfig(vehicle="asv", instance=instance), count, explicit_out=out)
    assert expected in str(info.value)


def _fleet(tmp_path, text: str) -> list[SitlConfig]:
    path = tmp_path / "fleet.toml"
    path.write_text(text)
    return fleet_configs(BASE, str(path))


def test_fleet_file_sets_each_vehicle_and_keeps_the_common_flags(tmp_path):
    configs = _fleet(
        tmp_path,
        """
[[vehicle]]
vehicle = "asv"
params = "medusa"
instance = 3
home = "38.7,-9.3,0,90"
out = []
current = [0.2, -0.1]
[[vehicle]]
vehicle = "quad"
instance = 4
tcp_port = 0
sysid = 42
out = ["udp:127.0.0.1:15000"]
wind = [1, 0, 0]
tlog = "/tmp/q.tlog"
""",
    )
    a, q = configs
    assert (a.vehicle, a.params, a.instance, a.resolved_sysid, a.resolved_tcp_port) == (
        "asv",
        "medusa",
        3,
        4,
        5790,
    )
    assert (a.home.lat_deg, a.home.lon_deg, a.home.heading_deg) == (38.7, -9.3, 90.0)
    assert a.resolved_udp_out == () and a.current_ne_mps == (0.2, -0.1)
    assert (q.vehicle, q.resolved_sysid, q.tcp_port, q.wind_ned_mps, q.tlog_path) == (
        "quad",
        42,
        0,
        (1.0, 0.0, 0.0),
        "/tmp/q.tlog",
    )
    assert q.resolved_udp_out == (("127.0.0.1", 15000),)
    assert a.state_dir == q.state_dir == ""  # the base's flags reach every vehicle


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[[vehicle]]\nvehicle = 'boat'\n", "vehicle[0]: --vehicle 'boat' unknown"),
        ("[[vehicle]]\nvehicle = 'asv'\nspeed = 3\n", "vehicle[0]: unknown key 'speed'"),
        ("[[vehicle]]\nparams = 'medusa'\n", "vehicle[0]: no 'vehicle' key"),
        (
            "[[vehicle]]\nvehicle = 'asv'\ninstance = '1'\n",
            "vehicle[0].instance = '1': expected a whole number",
        ),
        (
            "[[vehicle]]\nvehicle = 'asv'\ncurrent = [1]\n",
            "vehicle[0].current = [1]: expected 2 finite speeds",
        ),
        ("[[vehicle]]\nvehicle = 'asv'\nout = ['udp:x']\n", "vehicle[0].out = ['udp:x']: expected a list"),
        ("[[vehicle]]\nvehicle = 'asv'\nhome = 'north,2'\n", "vehicle[0].home:"),
        ("[[vehicle]]\nvehicle = 'asv'\n[[vehicle]]\nvehicle = 'quad'\n", "share system id 1"),
        (
            "[[vehicle]]\nvehicle = 'asv'\n[[vehicle]]\nvehicle = 'quad'\ninstance = 1\ntcp_port = 5760\n",
            "share TCP port 5760",
        ),
        ("vehicles = 1\n", "unknown top-level key 'vehicles'"),
        ("", "no [[vehicle]] tables"),
        ("[[vehicle]\n", "not valid TOML"),
    ],
)
def test_bad_fleet_files_name_the_entry_and_the_fix(tmp_path, text, expected):
    with pytest.raises(ValueError) as info:
        _fleet(tmp_path, text)
    message = str(info.value)
    assert expected in message and "--fleet" in message and "\n" not in message, message
    assert isinstance(info.value, FleetFileError | ValueError)


def test_cli_errors_are_one_line_exit_2(tmp_path):
    bad = tmp_path / "fleet.toml"
    bad.write_text("[[vehicle]]\nvehicle = 'asv'\ncolour = 'red'\n")
    for args, expected in (
        (["--fleet", str(bad)], "unknown key 'colour'"),
        (["--fleet", str(bad), "--vehicle", "asv"], "--vehicle with --fleet"),
        (["--vehicle", "asv", "--count", "2", "--fleet", str(bad)], "not allowed with argument"),
        ([], "--vehicle (or --fleet FILE)"),
    ):
        p = subprocess.run(
            [sys.executable, "-m", "sitl", *args], cwd=REPO, capture_output=True, text=True, timeout=60
        )
        assert p.returncode == 2 and p.stdout == "", (args, p.stdout, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("coopsim-sitl: error: ") and expected in lines[0], (
            lines
        )
