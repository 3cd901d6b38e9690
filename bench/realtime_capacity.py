"""How many SITL vehicles hold real time on this machine (issue 6, target 2); on demand, not a test.

    .venv/bin/python -m bench.realtime_capacity [--max 64] [--seconds 20] [--n N ...] [--minimal-streams]
        [--per-process K[,K...]] [--kernels compiled,python]

One probe with N vehicles: N ``python -m sitl`` processes in real time (speed-up 1; ASVs and quads
alternating, default 10 ms physics step, default stream rates on their TCP link), each with ``--stats``;
plus one ground-station-like client process holding a MAVLink link to every vehicle (GUIDED, armed,
flying classes taken off to 5 m, then a 10 Hz velocity + yaw setpoint to each) and one Zenoh agent per vehicle
publishing a 10 Hz coordination state. After ``--seconds`` of flight every SITL is stopped by PID
(SIGTERM) and writes its timing statistics.

A physics step is LATE when it starts more than one physics step (10 ms of wall time) after the wall
time it fell due at (sitl/clock.py DeadlineStats). N vehicles HOLD real time when every vehicle has
under 1 % late steps and no clock rebase (sitl/runner.py: more than 0.25 s behind) during the flight
window (whole seconds of its sim time between the client's first and last setpoint; start-up of the
other processes is left out), and the client kept its 10 Hz period (under 1 % of its periods started
more than one period late). Without ``--n`` the bench bisects N in
1..--max; with ``--n`` it measures those N only. ``--per-process 1,8`` hosts K vehicles per SITL
process (``python -m sitl --fleet FILE``, sitl/host.py) and, given several K, probes every N once per K
back to back, so the layouts are compared under the same load (the bisection uses the first K).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from groundstation.profiles import vehicle_profile
from groundstation.vehicles.fleet import free_port

REPO = Path(__file__).resolve().parent.parent
LATE_LIMIT = 0.01
MISSION = "bench-realtime"


def _kinds(n: int) -> list[str]:
    return ["asv" if i % 2 == 0 else "quad" for i in range(n)]


# ----------------------------------------------------------------------------- client process
def _client(ports: list[int], kinds: list[str], seconds: float, out: Path, minimal: bool) -> int:
    from groundstation.coordination.bus import BusConfig, CoordinationBus
    from groundstation.coordination.state import CoordState
    from groundstation.vehicles.link import VehicleLink, ground_station_streams

    links = [VehicleLink(f"tcp:127.0.0.1:{p}") for p in ports]
    for link in links:
        link.wait_heartbeat(30.0)
        if minimal:
            link.use_streams(ground_station_streams(0.1))
    # Pre-arm checks pass after ~2 s of (real) time; retry once a second.
    pending = set(range(len(links)))
    deadline = time.monotonic() + 60.0
    while pending and time.monotonic() < deadline:
        for i in sorted(pending):
            try:
                if links[i].mode_name() != "GUIDED":
                    links[i].set_mode("GUIDED")
                links[i].arm()
                if vehicle_profile(kinds[i]).flies:
                    links[i].takeoff(5.0)
                pending.discard(i)
            except Exception:  # noqa: BLE001 - not ready yet: retry
                links[i].pump()
        if pending:
            time.sleep(1.0)
    if pending:
        print(f"client: vehicles {sorted(pending)} did not arm", file=sys.stderr)
        return 3
    ids = [f"v{i}" for i in range(len(links))]
    period = 0.1
    late_periods = 0
    worst_late = 0.0
    periods = 0
    with CoordinationBus(BusConfig(MISSION), agents=()) as bus:
        agents = [bus.agent(vid, [ids[(i + 1) % len(ids)]]) for i, vid in enumerate(ids)]
        for link in links:
            link.pump()
        window_start_ms = [link.telemetry.time_boot_ms for link in links]
        t0 = time.monotonic()
        k = 0
        while True:
            due = t0 + k * period
            now = time.monotonic()
            if now - due > period:
                late_periods += 1
            worst_late = max(worst_late, now - due)
            periods += 1
            for i, link in enumerate(links):
                link.pump()
                heading = 0.5 * i + 0.02 * k
                speed = 1.0 if vehicle_profile(kinds[i]).flies else 0.3
                link.send_velocity_yaw(speed * math.cos(heading), speed * math.sin(heading), 0.0, heading)
                agents[i].publish(CoordState(ids[i], 0, 0.001 * k, 0.01, k * period, k))
            for agent in agents:
                agent.neighbour_states()
            k += 1
            if k * period >= seconds:
                break
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    for link in links:
        link.pump()
    window_end_ms = [link.telemetry.time_boot_ms for link in links]
    out.write_text(json.dumps({
        "periods": periods, "late_periods": late_periods, "worst_late_s": worst_late,
        "window_ms": list(zip(window_start_ms, window_end_ms, strict=True)),
    }))
    for link in links:
        link.close()
    return 0


# ----------------------------------------------------------------------------- one probe
def probe(n: int, seconds: float, minimal: bool, work: Path, per_process: int = 1,
          kernels: str = "compiled") -> dict:
    work.mkdir(parents=True, exist_ok=True)
    kinds = _kinds(n)
    procs: list[subprocess.Popen] = []
    ports = []
    client = None
    load0 = os.getloadavg()[0]
    try:
        ports = [0] * n
        groups = list(range(0, n, per_process))

        def start(g: int) -> subprocess.Popen:
            """The SITL process of the group starting at vehicle g, on ports free right now."""
            for i in range(g, min(n, g + per_process)):
                ports[i] = free_port()
            if per_process == 1:
                i, kind, port = g, kinds[g], ports[g]
                argv = [sys.executable, "-m", "sitl", "--vehicle", kind, "--state-dir", "",
                        "--instance", str(i % 250),
                        "--sysid", str(i + 1), "--tcp-port", str(port), "--no-udp",
                        "--stats", str(work / f"stats-{i}.json"), "--kernels", kernels]
            else:
                fleet = work / f"fleet-{g}.toml"
                fleet.write_text("".join(
                    f'[[vehicle]]\nvehicle = "{kinds[i]}"\ninstance = {i % 250}\nsysid = {i + 1}\n'
                    f"tcp_port = {ports[i]}\n"
                    for i in range(g, min(n, g + per_process))
                ))
                argv = [sys.executable, "-m", "sitl", "--fleet", str(fleet), "--state-dir", "", "--no-udp",
                        "--stats", str(work / f"group-{g}.json"), "--kernels", kernels]
            return subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL,
                                    stderr=open(work / f"sitl-{g}.log", "wb"),  # noqa: SIM115
                                    stdin=subprocess.DEVNULL)

        procs += [start(g) for g in groups]
        # A port free when chosen can be taken before the SITL binds it (other processes' outgoing
        # connections draw from the same range on a busy machine): a SITL that exits then is started
        # again on new ports, up to 3 times.
        def up(gi: int, g: int) -> bool:
            """Wait for the group's ports; False if its process exited first."""
            for i in range(g, min(n, g + per_process)):
                deadline = time.monotonic() + 60.0
                while True:
                    try:
                        with socket.create_connection(("127.0.0.1", ports[i]), timeout=0.5):
                            break
                    except OSError:
                        if procs[gi].poll() is not None:
                            return False
                        if time.monotonic() > deadline:
                            raise SystemExit(f"SITL on port {ports[i]} never came up") from None
                        time.sleep(0.05)
            return True

        for gi, g in enumerate(groups):
            for _ in range(3):
                if up(gi, g):
                    break
                procs[gi] = start(g)
            else:
                if not up(gi, g):
                    raise SystemExit(f"the SITL of vehicles {g}.. exited 4 times at start-up (sitl-{g}.log)")
        client_out = work / "client.json"
        argv = [sys.executable, "-m", "bench.realtime_capacity", "--client", json.dumps([ports, kinds]),
                "--seconds", str(seconds), "--client-out", str(client_out)]
        if minimal:
            argv.append("--minimal-streams")
        client = subprocess.Popen(argv, cwd=REPO, stdin=subprocess.DEVNULL)
        try:
            client.wait(timeout=seconds + 120.0 + 2.0 * n)
        except subprocess.TimeoutExpired:
            pass  # the client fell behind (an overloaded machine): no client figures, the probe fails
        client_stats = json.loads(client_out.read_text()) if client_out.exists() else None
    finally:
        if client is not None and client.poll() is None:
            os.kill(client.pid, signal.SIGTERM)
            client.wait(timeout=10)
        for p in procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
    stats: list[dict | None] = []
    for g in range(0, n, per_process):
        if per_process == 1:
            f = work / f"stats-{g}.json"
            stats.append(dict(json.loads(f.read_text()), process=g) if f.exists() else None)
            continue
        f = work / f"group-{g}.json"
        hosted = json.loads(f.read_text())["vehicles"] if f.exists() else []
        group = min(n, g + per_process) - g
        stats += [dict(v, process=g) for v in hosted] + [None] * (group - len(hosted))
    return {"n": n, "per_process": per_process, "kernels": kernels, "vehicles": stats, "client": client_stats,
            "load_before": load0, "load_after": os.getloadavg()[0]}


def _window(s: dict, start_ms: int, end_ms: int) -> tuple[int, int, int]:
    """(steps, late steps, rebases) of one vehicle in the flight window [start, end) of its sim time."""
    first, last = math.ceil(start_ms / 1000.0), math.floor(end_ms / 1000.0)  # whole seconds inside
    steps = max(0, last - first) * round(1.0 / s["physics_dt_s"])
    late = sum(v for k, v in s["late_per_sim_s"].items() if first <= int(k) < last)
    rebases = sum(1 for t in s["rebase_at_sim_s"] if first <= t < last)
    return steps, late, rebases


def verdict(result: dict) -> tuple[bool, str]:
    stats = [s for s in result["vehicles"] if s is not None]
    c = result["client"]
    if len(stats) < result["n"] or c is None:
        client = "ok" if c else "failed"
        return False, f"N={result['n']}: only {len(stats)}/{result['n']} stats files, client {client}"
    windows = [_window(s, a, b) for s, (a, b) in zip(stats, c["window_ms"], strict=True)]
    fractions = [late / steps if steps else 1.0 for steps, late, _ in windows]
    rebases = sum(r for _, _, r in windows)
    whole = [s["late_fraction"] for s in stats]
    worst = max(s["worst_lateness_s"] for s in stats)
    client_late = c["late_periods"] / max(1, c["periods"])
    sim_s = sum(steps for steps, _, _ in windows) / len(windows) / 100.0
    ok = max(fractions) < LATE_LIMIT and rebases == 0 and client_late < LATE_LIMIT
    per_process_cpu = {s["process"]: s["cpu_s"] for s in stats}  # hosted vehicles share their process's
    cpu = sum(per_process_cpu.values()) / max(1e-9, max(s["run_wall_s"] for s in stats))
    text = (
        f"N={result['n']:3d} ({result['per_process']:2d}/process, {len(per_process_cpu):2d} SITL processes, "
        f"kernels {result['kernels']}): "
        f"flight window {sim_s:4.1f} s sim: late steps per vehicle max "
        f"{100 * max(fractions):6.2f} % mean {100 * sum(fractions) / len(fractions):6.2f} %, "
        f"rebases {rebases}; "
        f"whole run (incl. start-up) max {100 * max(whole):6.2f} %, worst lateness {1000 * worst:7.1f} ms; "
        f"SITL CPU {cpu:4.2f} cores; client late periods {100 * client_late:5.2f} % "
        f"(worst {1000 * c['worst_late_s']:.0f} ms); load {result['load_before']:.1f}->"
        f"{result['load_after']:.1f}  -> {'HOLDS' if ok else 'FAILS'}"
    )
    return ok, text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=20.0, help="flight time per probe, wall seconds")
    ap.add_argument("--n", type=int, action="append", help="measure these N only (repeatable)")
    ap.add_argument("--minimal-streams", action="store_true",
                    help="the client asks for the ground station's streams only (not the default rates)")
    ap.add_argument("--keep", type=Path, default=None)
    ap.add_argument("--per-process", default="1", metavar="K[,K...]",
                    help="vehicles per SITL process (several: each N is probed once per K, back to back)")
    ap.add_argument("--kernels", default="compiled", metavar="K[,K...]",
                    help="sitl --kernels (several: each N and layout probed once per kernel set)")
    ap.add_argument("--client", help=argparse.SUPPRESS)
    ap.add_argument("--client-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.client:
        ports, kinds = json.loads(args.client)
        return _client(ports, kinds, args.seconds, args.client_out, args.minimal_streams)

    base = args.keep or Path(tempfile.mkdtemp(prefix="coopsim-rt-"))
    print(f"{os.cpu_count()} cores; {args.seconds:g} s of flight per probe; late = step starts > 1 physics "
          f"step after due; holds = every vehicle < {100 * LATE_LIMIT:g} % late", flush=True)

    layouts = [int(k) for k in args.per_process.split(",")]

    def run(n: int) -> bool:
        oks = []
        for k in layouts:
            for kernels in args.kernels.split(","):
                work = base / f"n{n}-k{k}-{kernels}-{time.time_ns()}"
                ok, text = verdict(probe(n, args.seconds, args.minimal_streams, work, per_process=k,
                                         kernels=kernels))
                print(text, flush=True)
                oks.append(ok)
        return oks[0]

    if args.n:
        for n in args.n:
            run(n)
        return 0
    lo, hi = 0, args.max + 1  # lo holds (0 trivially), hi fails
    if run(args.max):
        print(f"largest N holding real time: >= {args.max} (the bisection's limit)")
        return 0
    hi = args.max
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if run(mid):
            lo = mid
        else:
            hi = mid
    print(f"largest N holding real time: {lo}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
