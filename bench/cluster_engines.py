"""Dask distributed against Ray for `groundstation sweep --cluster` (docs/scaling.md): start-up of a local
head/scheduler with 2 workers, processes it starts, and the per-task overhead of trivial tasks.

    .venv/bin/python -m bench.cluster_engines            # Dask (a coopsim dependency); Ray if importable
    /path/to/ray-venv/bin/python bench/cluster_engines.py --only ray

Needs nothing of coopsim, so it runs in a separate virtualenv that has Ray.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

TASKS = 200


def _noop(x: int) -> int:
    return x


def _descendants() -> int:
    import psutil

    return len(psutil.Process().children(recursive=True))


def bench_dask() -> dict[str, float]:
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    client.wait_for_workers(2)
    start_s = time.perf_counter() - t0
    procs = _descendants()
    client.submit(_noop, -1, pure=False).result()  # warm
    lat = []
    for k in range(50):
        t = time.perf_counter()
        client.submit(_noop, k, pure=False).result()
        lat.append(time.perf_counter() - t)
    t = time.perf_counter()
    client.gather(client.map(_noop, range(TASKS), pure=False))
    batch_s = time.perf_counter() - t
    client.close()
    cluster.close()
    return {"start_s": start_s, "processes": procs, "task_rtt_ms": 1e3 * statistics.median(lat),
            "per_task_ms_batch": 1e3 * batch_s / TASKS}  # fmt: skip


def bench_ray() -> dict[str, float]:
    import ray

    t0 = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    noop = ray.remote(_noop)
    ray.get(noop.remote(-1))  # the first task starts a worker process
    start_s = time.perf_counter() - t0
    procs = _descendants()
    lat = []
    for k in range(50):
        t = time.perf_counter()
        ray.get(noop.remote(k))
        lat.append(time.perf_counter() - t)
    t = time.perf_counter()
    ray.get([noop.remote(k) for k in range(TASKS)])
    batch_s = time.perf_counter() - t
    ray.shutdown()
    return {"start_s": start_s, "processes": procs, "task_rtt_ms": 1e3 * statistics.median(lat),
            "per_task_ms_batch": 1e3 * batch_s / TASKS}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("dask", "ray"))
    args = ap.parse_args()
    rows = {}
    for name, fn in (("dask", bench_dask), ("ray", bench_ray)):
        if args.only and name != args.only:
            continue
        try:
            rows[name] = fn()
        except ImportError:
            print(f"{name}: not installed here", file=sys.stderr)
    print(f"{'engine':8} {'start-up s':>11} {'processes':>10} {'task RTT ms':>12} {'ms/task (batch)':>16}")
    for name, r in rows.items():
        print(f"{name:8} {r['start_s']:11.2f} {r['processes']:10d} {r['task_rtt_ms']:12.2f} "
              f"{r['per_task_ms_batch']:16.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
