"""``python -m sitl`` / ``coopsim-sitl``: start one simulated vehicle speaking MAVLink 2.

Example: ``python -m sitl --vehicle asv --speedup 10`` then ``mavproxy.py --master tcp:127.0.0.1:5760``.
See docs/sitl.md and docs/lockstep.md.

The launcher's contract: the first line on stdout is ``ready ... pid=<pid> ...`` once the vehicle
serves; a SITL that cannot start prints exactly one line ``coopsim-sitl: error: <what, the value,
the fix>`` on stderr and exits 2, never a traceback. It exits 0 after SIGTERM/SIGINT, the end of its
``--lifeline-fd`` or ``--idle-exit-s`` of silence (printing ``stopping: <why>`` then ``stopped``),
and 1 if something fails while it runs (one ``coopsim-sitl: error:`` line as well).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from autopilot.geodetic import DEFAULT_HOME, Home
from autopilot.mavlink.endpoint import EndpointError
from autopilot.mavlink.signing import signing_key_from_text
from autopilot.storage import StorageError
from sitl.kernels import DEFAULT_KERNELS, SITL_KERNELS
from sitl.vehicles import SIM_PROFILES

if TYPE_CHECKING:
    from sitl.host import SitlHost
    from sitl.runner import SitlRunner

PROG = "coopsim-sitl"
EXIT_STARTUP = 2  # could not start: one error line on stderr
EXIT_RUNTIME = 1  # failed while running (after the ready line)

SIGNING_ENV = "COOPSIM_SIGNING_KEY"
# A directory: each SITL process profiles itself (cProfile) and writes <dir>/sitl-<sysid>-<pid>.prof
# when it stops (bench/mission_wall_time.py --profile).
PROFILE_ENV = "COOPSIM_PROFILE"
# A directory: each SITL process writes its --stats JSON to <dir>/stats-<sysid>-<pid>.json on exit,
# for launchers (the ground station) that do not pass --stats themselves.
STATS_ENV = "COOPSIM_STATS"


class StartupError(Exception):
    """A start-up problem; its text is the whole error line after ``coopsim-sitl: error:``."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad flag is one line (no usage block) so a launcher can show it as it is."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise StartupError(f"{message} (see {PROG} --help)")


def _say(text: str, stream: object = None) -> None:
    """Print a line; if whoever reads our output has gone (the launcher died), carry on silently."""
    out = stream or sys.stdout
    try:
        print(text, file=out, flush=True)  # type: ignore[arg-type]
    except (OSError, ValueError):
        _silence(out)


def _silence(stream: object) -> None:
    # Point the dead stream at /dev/null so that the interpreter's flush at exit does not fail too.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())  # type: ignore[attr-defined]
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _error(text: str) -> None:
    _say(f"{PROG}: error: {text}", sys.stderr)


def _int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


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
    p = _Parser(prog=PROG, description="Run simulated vehicles (MAVLink 2 SITL), one or several per process.")
    p.add_argument(
        "--vehicle", choices=tuple(SIM_PROFILES), help="the vehicle class (required without --fleet)"
    )
    many = p.add_mutually_exclusive_group()
    many.add_argument(
        "--count",
        type=_int,
        default=None,
        metavar="N",
        help="host N vehicles of this class in one process, instances i..i+N-1, each with its own MAVLink "
        "endpoint, ports, sysid, tlog and state file (docs/sitl.md, 'Many vehicles in one process')",
    )
    many.add_argument(
        "--fleet",
        metavar="FILE",
        help="host the vehicles a TOML file lists ([[vehicle]] tables: vehicle, params, instance, home, "
        "tcp_port, sysid, out, tlog, current, wind); every other flag applies to all of them",
    )
    p.add_argument(
        "--params",
        metavar="NAME",
        help="parameter set (asv: medusa, medusa-cole2018; quad: quad, "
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
    clock.add_argument("--speedup", type=_finite, default=1.0, metavar="K", help="sim time = K x wall time")
    clock.add_argument(
        "--lockstep",
        action="store_true",
        help="advance one frame per SET_POSITION_TARGET_* received (docs/lockstep.md)",
    )
    p.add_argument("--frame-ms", type=_finite, default=100.0, help="lockstep frame length, ms (default 100)")
    p.add_argument("--physics-ms", type=_finite, default=10.0, help="physics step, ms (default 10)")
    p.add_argument(
        "--out",
        action="append",
        type=_out,
        metavar="udp:HOST:PORT",
        help="UDP link to HOST:PORT (repeatable; replaces the defaults 14550+10i and 14551+10i)",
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
        "--lifeline-fd",
        type=_int,
        metavar="N",
        help="stop (exit 0) within a second once file descriptor N, the read end of a pipe only the "
        "launcher writes to, reads end-of-file: the launcher has died, however it died",
    )
    p.add_argument(
        "--idle-exit-s",
        type=_finite,
        default=0.0,
        metavar="S",
        help="stop (exit 0) after S wall seconds without a MAVLink message from any client "
        "(default 0 = never; a launcher running lockstep passes e.g. 30)",
    )
    p.add_argument(
        "--defaults",
        action="append",
        default=[],
        metavar="FILE[,FILE]",
        help="parameter defaults file(s) applied at boot, one 'NAME VALUE' per line (ArduPilot SITL's "
        "--defaults; repeatable, later files win; a saved value still overrides a default)",
    )
    p.add_argument(
        "--param-schedule",
        metavar="FILE",
        help="timed parameter changes, one 'T_S NAME VALUE' per line: NAME is set to VALUE at sim time "
        "T_S s (faults, gusts, GNSS outages; docs/sitl.md)",
    )
    p.add_argument(
        "--kernels",
        choices=SITL_KERNELS,
        default=DEFAULT_KERNELS,
        help="'python': the reference models and inner loops; 'compiled': the same arithmetic compiled by "
        "numba (cached on disk; the same numbers); 'auto' (default): compiled for the classes whose inner "
        "loops are compiled (quad), python for the others",
    )
    p.add_argument(
        "--wind",
        type=lambda t: _floats(t, 3, "--wind"),
        default=(0.0, 0.0, 0.0),
        metavar="N,E,D",
        help="quad: wind, m/s north, east and down",
    )
    return p


def _signing_key(args: argparse.Namespace) -> bytes | None:
    text = None
    where = f"--signing-key-file {args.signing_key_file}"
    if args.signing_key_file:
        try:
            with open(args.signing_key_file, encoding="utf-8") as f:
                text = f.read()
        except (OSError, UnicodeDecodeError) as exc:
            reason = getattr(exc, "strerror", None) or "not text"
            raise StartupError(f"{where}: cannot read it ({reason}); give a readable text file") from None
    elif os.environ.get(SIGNING_ENV):
        text = os.environ[SIGNING_ENV]
        where = SIGNING_ENV
    if text is None:
        return None
    try:
        return signing_key_from_text(text)
    except ValueError as exc:
        raise StartupError(f"{where}: {exc}") from None


def _check_output(flag: str, path: str | None) -> None:
    """A file the SITL writes when it stops must be writable now, not fail after the run."""
    if not path:
        return
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory) or not os.access(directory, os.W_OK | os.X_OK):
        raise StartupError(f"{flag} {path}: directory {directory} does not exist or is not writable")
    if os.path.isdir(path):
        raise StartupError(f"{flag} {path}: is a directory; give a file name")


def main(argv: Sequence[str] | None = None) -> int:
    try:
        runner, args = _start(argv)
    except StartupError as exc:
        _error(str(exc))
        return EXIT_STARTUP
    except (ValueError, OSError, StorageError, EndpointError) as exc:
        _error(str(exc))
        return EXIT_STARTUP
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 - never a traceback: one line, and where to look
        _error(f"cannot start: {exc!r} (an internal error; please report it with the command line)")
        return EXIT_STARTUP
    try:
        return _serve(runner, args)
    except Exception as exc:  # noqa: BLE001 - the vehicle has run: say what stopped it in one line
        _error(f"stopped by an internal error at sim time {runner.sim_time_s:.2f} s: {exc!r}")
        return EXIT_RUNTIME


def _start(argv: Sequence[str] | None) -> tuple[SitlRunner | SitlHost, argparse.Namespace]:
    """Parse, check and open everything; raises StartupError (or the checks' own errors)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from sitl.runner import SitlConfig, SitlRunner

    if args.fleet and args.vehicle:
        raise StartupError(
            "--vehicle with --fleet: the fleet file names each vehicle's class; drop --vehicle"
        )
    if not args.fleet and not args.vehicle:
        raise StartupError(
            f"the following arguments are required: --vehicle (or --fleet FILE) (see {PROG} --help)"
        )
    if args.fleet:
        args.vehicle = next(iter(SIM_PROFILES))  # each [[vehicle]] table sets its own

    udp_out = () if args.no_udp else (tuple(args.out) if args.out else None)
    tcp_port = -1 if args.no_tcp else args.tcp_port
    if tcp_port is not None and not args.no_tcp and not 0 <= tcp_port <= 65535:
        raise StartupError(f"--tcp-port {tcp_port}: must be in 0..65535 (0 = any free port)")
    _check_output("--stats", args.stats)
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
        signing_key=_signing_key(args),
        current_ne_mps=args.current,
        wind_ned_mps=args.wind,
        state_dir=args.state_dir,
        wipe=args.wipe,
        lifeline_fd=args.lifeline_fd,
        idle_exit_s=args.idle_exit_s,
        defaults_files=tuple(path for arg in args.defaults for path in arg.split(",") if path),
        param_schedule=args.param_schedule,
        kernels=args.kernels,
    )
    if args.count is None and not args.fleet:
        runner: SitlRunner | SitlHost = SitlRunner(config)
    else:
        from sitl.host import SitlHost, count_configs, fleet_configs

        if args.fleet:
            configs = fleet_configs(config, args.fleet)
        else:
            configs = count_configs(config, args.count, explicit_out=bool(args.out))
        runner = SitlHost(configs)
    for one in getattr(runner, "runners", [runner]):  # a SitlHost warns for each hosted vehicle
        for warning in one.warnings:
            _say(f"{PROG}: warning: {warning}", sys.stderr)
    runner.open()
    return runner, args


def _serve(runner: SitlRunner | SitlHost, args: argparse.Namespace) -> int:
    def _stop(signum: int, frame: object) -> None:
        runner.stop(signal.Signals(signum).name)

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    hosted = getattr(runner, "runners", None)  # a SitlHost: one ready line per vehicle, in order
    for line in runner.ready_lines() if hosted is not None else [runner.ready_line()]:  # type: ignore[union-attr]
        _say(line)
    profile_dir = os.environ.get(PROFILE_ENV)
    if profile_dir:
        _run_profiled(runner, profile_dir)
    else:
        runner.run()
    _say(f"stopping: {runner.stop_reason}")
    status = 0
    outputs = [args.stats] if args.stats else []
    stats_dir = os.environ.get(STATS_ENV)
    writers = [(path, runner) for path in outputs]
    if stats_dir:
        for one in hosted if hosted is not None else [runner]:
            name = f"stats-{one.config.resolved_sysid}-{os.getpid()}.json"
            writers.append((os.path.join(stats_dir, name), one))
    for path, source in writers:
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            source.write_stats(path)
        except OSError as exc:
            _error(f"cannot write the statistics to {path}: {exc.strerror or exc}")
            status = EXIT_RUNTIME
    _say("stopped")
    return status


def _run_profiled(runner: object, profile_dir: str) -> None:
    import cProfile

    profiler = cProfile.Profile()
    try:
        profiler.runcall(runner.run)  # type: ignore[attr-defined]
    finally:
        os.makedirs(profile_dir, exist_ok=True)
        sysid = runner.config.resolved_sysid  # type: ignore[attr-defined]
        profiler.dump_stats(os.path.join(profile_dir, f"sitl-{sysid}-{os.getpid()}.prof"))


def entry() -> None:
    """The process's entry point (``python -m sitl`` and ``coopsim-sitl``): run, then leave at once.

    By the time main() returns, the sockets, the tlog, the statistics and the state file are closed and
    the last line is printed; the interpreter's own teardown (unloading numpy, pymavlink ...) then took
    another 0.2-0.7 s on a loaded machine, which a launcher waiting for its vehicles to go (the lifeline's
    one second) should not have to wait for."""
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    entry()
