"""``python -m sitl`` / ``coopsim-sitl``: start one simulated vehicle speaking MAVLink 2.

Example: ``python -m sitl --vehicle asv --speedup 10`` then ``mavproxy.py --master tcp:127.0.0.1:5760``.
See docs/sitl.md and docs/lockstep.md.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from autopilot.geodetic import DEFAULT_HOME, Home
from autopilot.mavlink.signing import signing_key_from_text
from autopilot.storage import StorageError
from sitl.vehicles import SIM_PROFILES

SIGNING_ENV = "COOPSIM_SIGNING_KEY"
# A directory: each SITL process profiles itself (cProfile) and writes <dir>/sitl-<sysid>-<pid>.prof
# when it stops (bench/mission_wall_time.py --profile).
PROFILE_ENV = "COOPSIM_PROFILE"
# A directory: each SITL process writes its --stats JSON to <dir>/stats-<sysid>-<pid>.json on exit,
# for launchers (the ground station) that do not pass --stats themselves.
STATS_ENV = "COOPSIM_STATS"


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{what}: expected {n} comma-separated numbers, got {text!r}"
        ) from None
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return values


def _out(text: str) -> tuple[str, int]:
    body = text
    for prefix in ("udpout:", "udp:"):
        if body.startswith(prefix):
            body = body[len(prefix) :]
            break
    host, sep, port = body.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"--out {text!r}: expected udp:HOST:PORT, e.g. udp:127.0.0.1:14550")
    return host, int(port)


def _home(text: str) -> Home:
    try:
        return Home.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="coopsim-sitl", description="Run one simulated vehicle (MAVLink 2 SITL)."
    )
    p.add_argument("--vehicle", required=True, choices=tuple(SIM_PROFILES))
    p.add_argument(
        "--params",
        metavar="NAME",
        help="parameter set (asv: medusa, medusa-cole2018; quad: "
        "quad-cole2018), used for both the physics and the controller gains",
    )
    p.add_argument(
        "--instance",
        "-I",
        type=int,
        default=0,
        metavar="I",
        help="instance i: ports +10 i, system id i+1 (default 0)",
    )
    p.add_argument(
        "--home",
        type=_home,
        default=DEFAULT_HOME,
        metavar="LAT,LON,ALT,HDG",
        help="home (origin of the NED frame) in degrees, metres AMSL and heading degrees",
    )
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--speedup", type=float, default=1.0, metavar="K", help="sim time = K x wall time")
    clock.add_argument(
        "--lockstep",
        action="store_true",
        help="advance one frame per SET_POSITION_TARGET_* received (docs/lockstep.md)",
    )
    p.add_argument("--frame-ms", type=float, default=100.0, help="lockstep frame length, ms (default 100)")
    p.add_argument("--physics-ms", type=float, default=10.0, help="physics step, ms (default 10)")
    p.add_argument(
        "--out",
        action="append",
        type=_out,
        metavar="udp:HOST:PORT",
        help="UDP link to HOST:PORT (repeatable; replaces the defaults 14550+10i and 14540+10i)",
    )
    p.add_argument("--no-udp", action="store_true", help="no UDP links at all")
    p.add_argument("--tcp-port", type=int, help="TCP server port (default 5760+10i; 0 = any free port)")
    p.add_argument("--no-tcp", action="store_true", help="no TCP server")
    p.add_argument("--tcp-host", default="127.0.0.1", help="TCP server address (default 127.0.0.1)")
    p.add_argument("--sysid", type=int, help="MAVLink system id (default instance+1)")
    p.add_argument("--tlog", metavar="FILE", help="write a telemetry log (both directions) to FILE")
    p.add_argument(
        "--state-dir",
        metavar="DIR",
        help="where the vehicle keeps what survives a restart (ArduPilot SITL's eeprom.bin), one file per "
        "system id (default $XDG_STATE_HOME/coopsim or ~/.local/state/coopsim; '' = memory only)",
    )
    p.add_argument(
        "--wipe", "-w", action="store_true", help="start with an empty state (ArduPilot SITL's -w)"
    )
    p.add_argument(
        "--stats",
        metavar="FILE",
        help="on exit (SIGTERM/SIGINT), write timing statistics as JSON to FILE: frames, late frames, "
        "worst lateness (docs/performance.md)",
    )
    p.add_argument(
        "--signing-key-file",
        metavar="FILE",
        help=f"MAVLink 2 signing key: 64 hex digits or a passphrase (SHA-256); or env {SIGNING_ENV}",
    )
    p.add_argument(
        "--current",
        type=lambda t: _floats(t, 2, "--current"),
        default=(0.0, 0.0),
        metavar="N,E",
        help="ASV: ocean current, m/s north and east",
    )
    p.add_argument(
        "--wind",
        type=lambda t: _floats(t, 3, "--wind"),
        default=(0.0, 0.0, 0.0),
        metavar="N,E,D",
        help="quad: wind, m/s north, east and down",
    )
    return p


def _signing_key(args: argparse.Namespace, parser: argparse.ArgumentParser) -> bytes | None:
    text = None
    if args.signing_key_file:
        try:
            with open(args.signing_key_file, encoding="utf-8") as f:
                text = f.read()
        except OSError as exc:
            parser.error(f"--signing-key-file: cannot read {args.signing_key_file}: {exc.strerror}")
    elif os.environ.get(SIGNING_ENV):
        text = os.environ[SIGNING_ENV]
    if text is None:
        return None
    try:
        return signing_key_from_text(text)
    except ValueError as exc:
        parser.error(f"signing key: {exc}")
    return None


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from sitl.runner import SitlConfig, SitlRunner

    udp_out = () if args.no_udp else (tuple(args.out) if args.out else None)
    tcp_port = -1 if args.no_tcp else args.tcp_port
    if tcp_port is not None and tcp_port > 65535:
        parser.error(f"--tcp-port {tcp_port}: must be in 0..65535")
    try:
        config = SitlConfig(
            vehicle=args.vehicle,
            params=args.params,
            instance=args.instance,
            home=args.home,
            speedup=args.speedup,
            lockstep=args.lockstep,
            frame_s=args.frame_ms / 1000.0,
            physics_dt_s=args.physics_ms / 1000.0,
            tcp_host=args.tcp_host,
            tcp_port=tcp_port,
            sysid=args.sysid,
            udp_out=udp_out,
            tlog_path=args.tlog,
            signing_key=_signing_key(args, parser),
            current_ne_mps=args.current,
            wind_ned_mps=args.wind,
            state_dir=args.state_dir,
            wipe=args.wipe,
        )
        runner = SitlRunner(config)
        runner.open()
    except (ValueError, OSError, StorageError) as exc:
        print(f"coopsim-sitl: error: {exc}", file=sys.stderr)
        return 2

    def _stop(signum: int, frame: object) -> None:
        runner.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(runner.ready_line(), flush=True)
    profile_dir = os.environ.get(PROFILE_ENV)
    if profile_dir:
        _run_profiled(runner, profile_dir)
    else:
        runner.run()
    if args.stats:
        runner.write_stats(args.stats)
    stats_dir = os.environ.get(STATS_ENV)
    if stats_dir:
        os.makedirs(stats_dir, exist_ok=True)
        runner.write_stats(os.path.join(stats_dir, f"stats-{config.resolved_sysid}-{os.getpid()}.json"))
    print("stopped", flush=True)
    return 0


def _run_profiled(runner: object, profile_dir: str) -> None:
    import cProfile

    profiler = cProfile.Profile()
    try:
        profiler.runcall(runner.run)  # type: ignore[attr-defined]
    finally:
        os.makedirs(profile_dir, exist_ok=True)
        sysid = runner.config.resolved_sysid  # type: ignore[attr-defined]
        profiler.dump_stats(os.path.join(profile_dir, f"sitl-{sysid}-{os.getpid()}.prof"))


if __name__ == "__main__":
    sys.exit(main())
