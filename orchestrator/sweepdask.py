"""The Dask side of `quadcosim sweep` (imported only when a sweep runs on Dask).

The cases go to a new LocalCluster (processes with one thread each: the FMUs run Python under the
GIL) or to an existing cluster, which is left as it was found. The packed system is scattered to
every worker once; each task gets a case dict and returns a row of metrics (orchestrator.sweep.run_case).
"""

from __future__ import annotations

import logging
import os
import uuid
from typing import Callable, Sequence

from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin

from .errors import InputError
from .sweep import SystemArchive, close_sessions, run_case


class CloseSessions(WorkerPlugin):
    """On teardown (the worker closing, or the plugin being removed) close the worker's loaded systems."""

    name = "quadcosim-sessions"

    def teardown(self, worker) -> None:
        close_sessions()


def local_cluster(workers: int) -> LocalCluster:
    # no dashboard, and the scheduler's HTTP endpoints on a free port (8787 may be taken by another cluster)
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR)


def connect(scheduler: str | None, workers: int | None) -> tuple[Client, LocalCluster | None]:
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as error:
            raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({error})") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except (OSError, TimeoutError) as error:
            client.close()
            raise InputError(f"--scheduler {scheduler}: the cluster has no workers ({error})") from None
        return client, None
    cluster = local_cluster(workers or os.cpu_count() or 1)
    return Client(cluster), cluster


def execute_dask(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: Callable[[dict], None], *,
                 scheduler: str | None = None, workers: int | None = None, log: Callable[[str], None] = print) -> None:
    """Run `cases`, calling on_result(row) in this process as each one finishes (in completion order)."""
    client, cluster = connect(scheduler, workers)
    plugin = CloseSessions()
    try:
        n = len(client.scheduler_info().get("workers", {}))
        where = f"the Dask cluster at {scheduler}" if scheduler else "a local Dask cluster"
        log(f"sweep: {len(cases)} cases on {where} with {n} worker{'s' if n != 1 else ''}")
        client.register_plugin(plugin, name=plugin.name)
        shared = client.scatter(archive, broadcast=True, hash=False)  # the system travels once per worker
        token = uuid.uuid4().hex[:8]  # keys unique to this sweep on a shared cluster
        futures = {client.submit(run_case, shared, case, settings, key=f"quadcosim-{token}-{case['id']}",
                                 pure=False, retries=0): case for case in cases}
        for future in as_completed(futures):
            case = futures[future]
            try:
                row = future.result()
            except Exception as error:  # the worker died (e.g. an FMU crashed its process)
                row = {"case": case["index"], "case_id": case["id"], "status": "failed",
                       "message": f"the worker running this case failed: {type(error).__name__}: {error}",
                       "wall_s": float("nan")}
            future.release()
            on_result(row)
    finally:
        if scheduler:  # leave an existing cluster as it was: removing the plugin closes our sessions there
            try:
                client.unregister_worker_plugin(plugin.name)
            except Exception:  # the cluster may be gone; nothing left to clean then
                pass
        client.close()
        if cluster is not None:
            cluster.close()
