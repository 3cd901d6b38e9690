"""`groundstation` command line: run a mission, run one agent, render a report, sweep a grid."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _clock_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--speedup", type=float, metavar="K", help="run at K x real time")
    g.add_argument("--lockstep", action="store_true", help="deterministic, as fast as the CPU allows")
    g.add_argument("--realtime", action="store_true", help="run at real time")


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
    run.add_argument("--seed", type=int, help="network model seed (overrides the mission's)")
    run.add_argument("--out", type=Path, default=None, help="results directory (default runs/<mission>)")
    run.add_argument("--duration", type=float, metavar="S", help="override the mission duration [s]")
    run.add_argument(
        "--viewer",
        default=None,
        help="'spawn' (native viewer), 'web' (serve on 127.0.0.1) or a rerun+http:// URL",
    )
    run.add_argument(
        "--port-base",
        default="5760",
        help="TCP port of instance 0 (instance i uses base+10i), or 'auto' for free ports",
    )
    run.add_argument(
        "--kill",
        action="append",
        default=[],
        metavar="ID@T",
        help="test hook: kill vehicle ID's SITL at sim time T s (repeatable)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument("--no-record", action="store_true", help="no Rerun recording (batch runs)")

    agent = sub.add_parser("agent", help="run one vehicle's agent alone (as on a companion computer)")
    agent.add_argument("mission", type=Path)
    agent.add_argument("--vehicle", required=True, help="vehicle id from the mission file")
    agent.add_argument("--connect", help="MAVLink connection string (default: the mission's)")
    _clock_args(agent)
    agent.add_argument("--seed", type=int)
    agent.add_argument("--out", type=Path, default=None)
    agent.add_argument("--duration", type=float, metavar="S")
    agent.add_argument("--quiet", action="store_true")
    agent.add_argument(
        "--port-base",
        default="auto",
        help="TCP port of instance 0 for a launched SITL (base+10i), or 'auto' (default)",
    )
    agent.add_argument(
        "--bus-listen",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7451 (repeatable)",
    )
    agent.add_argument(
        "--bus-connect",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint of another agent or a router (repeatable)",
    )

    report = sub.add_parser("report", help="write PNG figures and a markdown summary for a run directory")
    report.add_argument("run_dir", type=Path)

    sweep = sub.add_parser("sweep", help="run a grid of missions and tabulate the results")
    sweep.add_argument("spec", type=Path)
    sweep.add_argument("--out", type=Path, default=None)
    sweep.add_argument("--jobs", type=int, default=None)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            from groundstation.run.mission_run import run_from_args

            return run_from_args(args)
        if args.command == "agent":
            from groundstation.run.mission_run import agent_from_args

            return agent_from_args(args)
        if args.command == "report":
            from groundstation.outputs.report import main as report_main

            return report_main([str(args.run_dir)])
        if args.command == "sweep":
            from groundstation.outputs.sweep import sweep_from_args

            return sweep_from_args(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
