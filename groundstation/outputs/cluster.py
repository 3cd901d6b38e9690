"""`groundstation sweep SPEC --cluster ADDRESS`: the sweep's runs on a Dask distributed cluster.

Dask distributed (not Ray, nor a home-made pool), chosen by measurement and by what its users run
(docs/scaling.md): it is pip-light, and its ``dask scheduler`` / ``dask worker ADDRESS`` commands (or a
``LocalCluster``, or a site's dask-jobqueue / Kubernetes operator) are what Python scientific users
already start. The client sends each grid point as one task; a task is one whole run on one worker: its
SITLs, its bus session and its ground station all on that worker's loopback on free ports, exactly as a
local sweep runs them, so lockstep gives the same numbers wherever it lands. Summaries come back to the
client, which writes the same results.csv / results.md as a local sweep. Each run's own directory is
written on the worker that ran it, under the same path (on one machine, or with a shared file system,
that is where a local sweep puts it).

Failures: a worker that dies mid-run (killed, out of memory, its host gone) is noticed by the scheduler
and the run starts again on another worker (Dask's ``allowed-failures``); a run that raises is retried
``RETRIES`` times; one that still fails is a row with its error, and the rest of the grid goes on.
"""

from __future__ import annotations

import sys
import time
from typing import Any

RETRIES = 2  # a run that raises is tried again this many times (a dead worker's run is always re-run)
CONNECT_TIMEOUT_S = 10.0


class ClusterError(RuntimeError):
    """The cluster cannot be used; the message names the address and the fix."""


def _client(address: str):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a dependency of the package
        raise ClusterError(
            "--cluster needs Dask distributed: pip install 'distributed' (it is a dependency of coopsim)"
        ) from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ClusterError(
            f"--cluster {address}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:.0f} s ({reason}); "
            f"start one there (dask scheduler --host HOST --port PORT, then dask worker {address} on each "
            "host) or check the address (tcp://HOST:PORT)"
        ) from None


def run_on_cluster(
    work: list[tuple[str, dict, str, bool]], address: str, name: str, *, progress: bool = True
) -> list[dict[str, Any]]:
    """Run the sweep's work items on the cluster at ``address``; summaries in the order of ``work``."""
    from distributed import as_completed

    from groundstation.outputs.sweep import _progress, _run_point

    client = _client(address)
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
        if n_workers == 0:
            print(f"  cluster {address}: no worker yet; the runs wait for one", file=sys.stderr)
        futures = {
            client.submit(_run_point, w, key=f"coopsim-{name}-run{k:03d}", pure=False, retries=RETRIES): k
            for k, w in enumerate(work)
        }
        summaries: list[dict[str, Any]] = [{}] * len(work)
        t0 = time.monotonic()
        for done, fut in enumerate(as_completed(futures), start=1):
            k = futures[fut]
            try:
                summaries[k] = fut.result()
            except Exception as exc:  # noqa: BLE001 - a run that failed every try is a row, not a crash
                summaries[k] = {"error": f"failed on the cluster after {RETRIES + 1} tries: {exc}"}
            if progress:
                _progress(done, len(work), time.monotonic() - t0)
        if progress:
            print(file=sys.stderr)
        return summaries
    finally:
        client.close()
