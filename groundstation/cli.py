"""`groundstation` command line: run a mission, run one agent, export the paths as vehicle missions,
render a report, sweep a grid, run a bus router."""

# The docstring is the parser's description (--help). Each command imports what it needs when it runs,
# so a report does not load Zenoh or pymavlink.

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.flags import (
    chord_error_arg,
    duration_arg,
    environment_arg,
    jobs_arg,
    kill_arg,
    port_base_arg,
    seed_arg,
    speedup_arg,
    vehicles_per_sitl_arg,
    viewer_arg,
)

if TYPE_CHECKING:
    from groundstation.mission import Mission
    from groundstation.outputs.contract import Summary
    from groundstation.run.options import RunOptions


def _clock_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--speedup", type=speedup_arg, metavar="K", help="run at K x real time")
    g.add_argument("--lockstep", action="store_true", help="deterministic, as fast as the CPU allows")
    g.add_argument("--realtime", action="store_true", help="run at real time")


def _security_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bus-credentials",
        type=Path,
        metavar="FILE",
        help="file with one line 'user:password' (the user is the vehicle id) for Zenoh authentication",
    )
    p.add_argument("--bus-tls-ca", type=Path, metavar="FILE", help="CA certificate (PEM) for tls/ endpoints")
    p.add_argument("--bus-tls-cert", type=Path, metavar="FILE", help="this process's certificate (PEM)")
    p.add_argument("--bus-tls-key", type=Path, metavar="FILE", help="this process's private key (PEM)")


def _bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bus-listen",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7451 (repeatable)",
    )
    p.add_argument(
        "--bus-connect",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint of another agent or a router (repeatable)",
    )
    p.add_argument(
        "--bus-mode",
        choices=("peer", "client"),
        default=None,
        help="Zenoh session mode (default peer; client: through the --bus-connect router)",
    )
    _security_args(p)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="groundstation", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly/sail a mission file")
    run.add_argument("mission", type=Path)
    run.add_argument(
        "--attach",
        action="store_true",
        help="connect to running vehicles (the mission's connection strings) instead of launching SITLs",
    )
    _clock_args(run)
    run.add_argument("--seed", type=seed_arg, help="network model seed (overrides the mission's)")
    run.add_argument("--out", type=Path, default=None, help="results directory (default runs/<mission>)")
    run.add_argument("--duration", type=duration_arg, metavar="S", help="override the mission duration [s]")
    run.add_argument(
        "--environment",
        type=environment_arg,
        metavar="PRESET",
        help="[environment] preset overriding the mission's: ideal, calm, moderate, rough "
        "(docs/environment.md)",
    )
    run.add_argument(
        "--viewer",
        type=viewer_arg,
        default=None,
        help="'spawn' (native viewer), 'web' (serve on 127.0.0.1) or a rerun+http:// URL",
    )
    run.add_argument(
        "--port-base",
        type=port_base_arg,
        default=5760,
        help="TCP port of instance 0 (instance i uses base+10i), or 'auto' for free ports",
    )
    run.add_argument(
        "--kill",
        type=kill_arg,
        action="append",
        default=[],
        metavar="ID@T",
        help="test hook: kill vehicle ID's SITL at sim time T s (repeatable)",
    )
    run.add_argument(
        "--vehicles-per-sitl",
        type=vehicles_per_sitl_arg,
        default=None,
        metavar="N",
        help="launch N vehicles per SITL process (1 = one process each; default: the mission's "
        "vehicles_per_sitl, else 1); results are the same whichever N",
    )
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument("--no-record", action="store_true", help="no Rerun recording (batch runs)")
    run.add_argument(
        "--onboard",
        action="store_true",
        help="upload each path as a mission and let the vehicles fly it in AUTO (no coordination)",
    )
    _bus_args(run)

    agent = sub.add_parser("agent", help="run one vehicle's agent alone (as on a companion computer)")
    agent.add_argument("mission", type=Path)
    agent.add_argument("--vehicle", required=True, help="vehicle id from the mission file")
    agent.add_argument("--connect", help="MAVLink connection string (default: the mission's)")
    _clock_args(agent)
    agent.add_argument("--seed", type=seed_arg)
    agent.add_argument("--out", type=Path, default=None)
    agent.add_argument("--duration", type=duration_arg, metavar="S")
    agent.add_argument("--environment", type=environment_arg, metavar="PRESET")
    agent.add_argument("--quiet", action="store_true")
    agent.add_argument("--no-record", action="store_true", help="no Rerun recording")
    agent.add_argument(
        "--port-base",
        type=port_base_arg,
        default=None,
        help="TCP port of instance 0 for a launched SITL (base+10i), or 'auto' (default)",
    )
    _bus_args(agent)

    export = sub.add_parser(
        "export", help="write each vehicle's path as a QGroundControl / ArduPilot mission"
    )
    export.add_argument("mission", type=Path)
    export.add_argument("--format", choices=("plan", "waypoints", "both"), default="both")
    export.add_argument("--out", type=Path, required=True, help="directory for the files")
    export.add_argument(
        "--chord-error",
        type=chord_error_arg,
        default=0.1,
        metavar="M",
        help="largest distance of a chord from its arc [m]",
    )

    report = sub.add_parser("report", help="write PNG figures and a markdown summary for a run directory")
    report.add_argument("run_dir", type=Path)

    router = sub.add_parser("router", help="run a Zenoh router for the coordination bus across hosts")
    router.add_argument(
        "--listen", action="append", required=True, metavar="ENDPOINT", help="e.g. tcp/0.0.0.0:7447"
    )
    router.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT", help="another router (repeatable)"
    )
    router.add_argument(
        "--mission", type=Path, help="guard this mission's keys: only each vehicle's identity puts on them"
    )
    router.add_argument(
        "--users", type=Path, metavar="FILE", help="Zenoh dictionary file: one 'user:password' per identity"
    )
    router.add_argument(
        "--acl-by",
        choices=("user", "cert", "user+cert"),
        default="user",
        help="identities are user names (--users), certificate common names (mutual TLS) or either; "
        "routers linked to each other need cert",
    )
    _security_args(router)

    sweep = sub.add_parser("sweep", help="run a grid of missions and tabulate the results")
    sweep.add_argument("spec", type=Path)
    sweep.add_argument("--out", type=Path, default=None)
    sweep.add_argument("--jobs", type=jobs_arg, default=None)
    sweep.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on the Dask distributed scheduler at ADDRESS (tcp://HOST:PORT) instead of local processes",
    )
    return parser


def print_summary(summary: Summary, out_dir: Path, *, recorded: bool = True) -> None:
    cols = [
        ("vehicle", "{}"),
        ("class", "{}"),
        ("rms e line", "{:.3f}"),
        ("max e line", "{:.3f}"),
        ("rms e arc", "{:.3f}"),
        ("max e arc", "{:.3f}"),
        ("segments", "{}"),
        ("max|v_corr|", "{:.4f}"),
        ("sent", "{}"),
        ("dropped", "{}"),
        ("lost at", "{}"),
    ]
    print(
        f"\nMission {summary['mission']} ({summary['clock']}, seed {summary['seed']}, "
        f"coordination {summary['coordination_law']})"
    )
    print("  " + "  ".join(f"{name:>11}" for name, _ in cols))
    for vid, m in summary["vehicles"].items():
        values = [
            vid,
            m["class"],
            m["rms_cross_track_line_m"],
            m["max_cross_track_line_m"],
            m["rms_cross_track_arc_m"],
            m["max_cross_track_arc_m"],
            m["completed_segments"],
            m["max_abs_v_corr_mps"],
            m["messages_sent"],
            m["messages_dropped"],
            "-" if m["lost_at_s"] is None else f"{m['lost_at_s']:.1f} s",
        ]
        cells = []
        for (_name, fmt), value in zip(cols, values, strict=True):
            try:
                cells.append(f"{fmt.format(value):>11}")
            except (TypeError, ValueError):
                cells.append(f"{value!s:>11}")
        print("  " + "  ".join(cells))
    spreads = summary["completion_spread_s"]
    if spreads:
        print(
            "  segment completion spread [s]: " + ", ".join("-" if s is None else f"{s:.2f}" for s in spreads)
        )
        arc = summary["max_arc_completion_spread_s"]
        if arc is not None:
            print(f"  max arc completion spread: {arc:.3f} s")
    for row in summary.get("completion", []):
        if row["not_finished"]:
            print(f"  segment {row['segment']}: not finished by {', '.join(row['not_finished'])}")
    truth = summary.get("truth")
    if truth:

        def fmt(x, unit):
            return "-" if x is None else f"{x:.3f} {unit}"

        after = fmt(truth["spread_after_convergence_max_s"], "s")
        print(
            f"  truth: converged at {fmt(truth['time_to_converge_s'], 's')} (spread <= "
            f"{truth['converged_threshold_s']:g} s), spread after: max {after}"
            f", RMS {fmt(truth['spread_after_convergence_rms_s'], 's')}; max |v_corr| after "
            f"{fmt(truth['max_abs_v_corr_after_convergence_mps'], 'm/s')} "
            f"({fmt(truth['max_abs_v_corr_after_convergence_pct'], '%')} of U)"
        )
        msgs = summary["messages"]
        print(
            f"  messages: {msgs['sent_per_s']:.1f} sent/s, {msgs['delivered_per_s']:.1f} delivered/s "
            f"({msgs['broadcast']})"
        )
    if summary["lost"]:
        for vid, t in summary["lost"].items():
            print(f"  LOST: {vid} at t = {t:.1f} s")
    if recorded:
        print(f"\nResults in {out_dir}/ (summary.json, timeseries.csv, events.csv, run.rrd)")
        print(f"Open the recording with:  rerun {out_dir}/run.rrd")
    else:
        print(
            f"\nResults in {out_dir}/ (summary.json, timeseries.csv, events.csv; no recording: --no-record)"
        )


def _security_from_args(args: argparse.Namespace, users: Path | None = None):
    """The bus's BusSecurity from the --bus-* flags (None when none is given)."""
    from groundstation.coordination.security import BusSecurity, SecurityError
    from groundstation.run.options import RunError

    names = ("bus_credentials", "bus_tls_ca", "bus_tls_cert", "bus_tls_key")
    if users is None and not any(getattr(args, n, None) for n in names):
        return None
    try:
        return BusSecurity(
            credentials=getattr(args, "bus_credentials", None),
            tls_ca=getattr(args, "bus_tls_ca", None),
            tls_cert=getattr(args, "bus_tls_cert", None),
            tls_key=getattr(args, "bus_tls_key", None),
            users=users,
        )
    except SecurityError as exc:
        raise RunError(str(exc)) from None


def router_from_args(args: argparse.Namespace) -> int:
    from groundstation.coordination.bus import BusError
    from groundstation.coordination.router import RouterConfig, serve
    from groundstation.mission import MissionError, load_mission
    from groundstation.run.options import RunError

    try:
        security = _security_from_args(args, users=args.users)
        mission = load_mission(args.mission) if args.mission is not None else None
        config = RouterConfig(
            listen=tuple(args.listen),
            connect=tuple(args.connect),
            security=security,
            mission=mission.name if mission else None,
            vehicles=tuple(mission.ids) if mission else (),
            acl_by={"user": ("usernames",), "cert": ("cert_common_names",)}.get(
                args.acl_by, ("usernames", "cert_common_names")
            ),
        )
        return serve(config)
    except (BusError, MissionError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _options_from_args(args: argparse.Namespace, mission: Mission) -> RunOptions:
    from groundstation.run.options import RunError, RunOptions

    clock = mission.clock.mode
    speedup = mission.clock.speedup
    if getattr(args, "lockstep", False):
        clock = "lockstep"
    elif getattr(args, "speedup", None):
        clock, speedup = "speedup", args.speedup
    elif getattr(args, "realtime", False):
        clock, speedup = "realtime", 1.0
    kills = dict(getattr(args, "kill", []) or [])
    port_base = getattr(args, "port_base", None)
    out_dir = args.out
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        raise RunError(f"--out {out_dir}: is a file, not a directory; give a directory for the results")
    if port_base is not None and not getattr(args, "attach", False):
        for k, v in enumerate(mission.vehicles):
            port = port_base + 10 * v.instance
            if v.connection == "launch" and port > 65535:
                raise RunError(
                    f"{mission.source}: vehicles[{k}] ({v.id}).instance {v.instance}: with --port-base "
                    f"{port_base} its TCP port would be {port} > 65535; use a lower --port-base (at most "
                    f"{65535 - 10 * v.instance}) or --port-base auto"
                )
    return RunOptions(
        bus_listen=tuple(getattr(args, "bus_listen", None) or ()),
        bus_connect=tuple(getattr(args, "bus_connect", None) or ()),
        bus_mode=getattr(args, "bus_mode", None),
        bus_security=_security_from_args(args),
        clock=clock,
        speedup=speedup,
        seed=args.seed,
        out_dir=args.out,
        attach=getattr(args, "attach", False),
        viewer=getattr(args, "viewer", None),
        port_base=port_base,
        kills=kills,
        quiet=args.quiet,
        duration_s=args.duration,
        record=not getattr(args, "no_record", False),
        vehicles_per_sitl=getattr(args, "vehicles_per_sitl", None),
    )


def _run_and_report(args: argparse.Namespace, agent: str | None = None) -> int:
    """Load, run and summarise; every expected failure is one line naming the cause, exit code 2."""
    from groundstation.coordination.bus import BusError
    from groundstation.mission import MissionError, load_mission
    from groundstation.run.mission_run import MissionRun
    from groundstation.run.options import RunError
    from groundstation.vehicles.fleet import LaunchError
    from groundstation.vehicles.link import LinkError

    try:
        mission = load_mission(args.mission)
        if getattr(args, "environment", None):
            mission = mission.with_preset(args.environment)
        opts = _options_from_args(args, mission)
        for vid in opts.kills:
            mission.vehicle(vid)
        if agent is not None:
            mission.vehicle(agent)
            opts.only = (agent,)
            if args.connect:
                opts.connect = {agent: args.connect}
            opts.out_dir = args.out or Path("runs") / f"{mission.name}-{agent}"
        if getattr(args, "onboard", False):
            from groundstation.run.onboard import OnboardRun

            run = OnboardRun(mission, opts)
        else:
            run = MissionRun(mission, opts)
        summary = run.run()
    except (MissionError, RunError, LinkError, LaunchError, BusError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_summary(summary, run.out_dir, recorded=opts.record)
    if summary["interrupted"]:
        import signal

        from groundstation.run.interrupts import exit_status

        name = summary["interrupted_by"] or "SIGINT"
        print(
            f"interrupted by {name} at t = {summary['sim_time_reached_s']:.1f} s: the results above are "
            "for the part that ran",
            file=sys.stderr,
        )
        return exit_status(signal.Signals[name])
    return 0


def run_from_args(args: argparse.Namespace) -> int:
    return _run_and_report(args)


def agent_from_args(args: argparse.Namespace) -> int:
    """One agent alone: its own vehicle link and bus session; the others run in other processes."""
    return _run_and_report(args, agent=args.vehicle)


def _command(args: argparse.Namespace) -> int:
    if args.command == "run":
        return run_from_args(args)
    if args.command == "agent":
        return agent_from_args(args)
    if args.command == "export":
        from groundstation.mission.export import export_from_args

        return export_from_args(args)
    if args.command == "report":
        from groundstation.outputs.report import main as report_main

        return report_main([str(args.run_dir)])
    if args.command == "router":
        return router_from_args(args)
    if args.command == "sweep":
        from groundstation.outputs.sweep import sweep_from_args

        return sweep_from_args(args)
    return 2


def _crash_report(exc: BaseException) -> Path | None:
    """The traceback of an unexpected error, kept in a file for the bug report (never on the terminal)."""
    try:
        fd, name = tempfile.mkstemp(prefix="groundstation-error-", suffix=".txt")
        with os.fdopen(fd, "w") as f:
            f.write(" ".join(sys.argv) + "\n\n")
            traceback.print_exception(exc, file=f)
        return Path(name)
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 1 an unexpected internal error, 2 a problem with the input or the vehicles
    (one line saying which and what to do), 128 + N stopped by signal N (130 SIGINT, 143 SIGTERM)."""
    args = build_parser().parse_args(argv)
    try:
        return _command(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file or directory the user named: unreadable, unwritable, disk full
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback reaches a user
        report = _crash_report(exc)
        kept = f"; the details are in {report}" if report else ""
        print(
            f"groundstation: internal error: {type(exc).__name__}: {exc}{kept}. This is a bug: please report "
            "it with that file",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
