"""The one way studies run many cases: an executor takes the packed system, the cases and the shared
settings, and calls `on_result(row)` in this process as each case finishes (in completion order).

* ``serial``: one case after the other in this process, on the same kept instances.
* ``processes``: a pool of fresh interpreters (spawn: no fork of a process with FMUs loaded) on this
  machine; the system travels once per worker; their folders live in one pool folder that this process
  removes, even if a worker is killed.
* ``dask``: a new LocalCluster (processes with one thread each: the FMUs run Python under the GIL) or an
  existing cluster (`scheduler`), which is left as it was found. The system is scattered to every worker
  once. Dask is imported only here, and only when used (the `sweep` extra).
"""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import os
import signal
import uuid
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import InputError
from ..workfolder import WorkFolder
from .session import SystemArchive, close_sessions, run_case

log = logging.getLogger(__name__)

EXECUTORS = ("serial", "processes", "dask")
OnResult = Callable[[dict[str, Any]], None]


def cores() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def execute(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: OnResult, *,
            executor: str = "serial", workers: int | None = None, scheduler: str | None = None) -> None:
    """Run every case with `executor`, calling on_result(row) as each one finishes.

    Parameters: `workers` the size of a process pool or local cluster (default: the cores); `scheduler`
    the address of an existing Dask cluster (executor 'dask').
    Raises: InputError for an unknown executor or an unreachable scheduler; KeyboardInterrupt stops the
    cases in progress (their rows are lost, the finished ones were handed over).
    """
    if executor not in EXECUTORS:
        raise InputError(f"unknown executor {executor!r}: use one of {', '.join(EXECUTORS)}")
    if not cases:
        return
    if executor == "serial":
        try:
            for case in cases:
                on_result(run_case(archive, case, settings))
        finally:
            close_sessions()
    elif executor == "processes":
        _execute_processes(archive, cases, settings, on_result, workers or cores())
    else:
        _execute_dask(archive, cases, settings, on_result, scheduler=scheduler, workers=workers)


# ---- processes -----------------------------------------------------------------------------------
_ARCHIVE: SystemArchive | None = None  # a pool worker's system, set once by its initializer
_PARENT: Path | None = None


def _pool_worker(archive: SystemArchive, parent: str) -> None:
    global _ARCHIVE, _PARENT
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle: it stops the workers
    _ARCHIVE, _PARENT = archive, Path(parent)


def _pool_case(case: dict, settings: dict) -> dict[str, Any]:
    return run_case(_ARCHIVE, case, settings, _PARENT)  # type: ignore[arg-type]


def _execute_processes(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: OnResult,
                       workers: int) -> None:
    with WorkFolder("pool") as folder:
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(workers, len(cases)), mp_context=multiprocessing.get_context("spawn"),
            initializer=_pool_worker, initargs=(archive, str(folder.path)))
        try:
            futures = [pool.submit(_pool_case, case, settings) for case in cases]
            for future in concurrent.futures.as_completed(futures):
                on_result(future.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End the runs in progress now (an interrupt should not wait for them)."""
    if hasattr(pool, "terminate_workers"):  # Python 3.14
        pool.terminate_workers()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(timeout=10)


# ---- Dask ----------------------------------------------------------------------------------------
def connect(scheduler: str | None, workers: int | None, local_directory: Path | None = None):
    """(client, cluster): a client of the cluster at `scheduler`, else of a new LocalCluster (returned too)."""
    try:
        from distributed import Client, LocalCluster
    except ModuleNotFoundError:
        raise InputError("running on Dask needs the 'sweep' extra: pip install 'quadcosim[sweep]' "
                         "(or use the serial or processes executor)") from None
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
    import dask

    # the scheduler's and nannies' scratch space (their lock files) too, not only the workers', in our folder
    scratch = {} if local_directory is None else {"temporary-directory": str(local_directory)}
    with dask.config.set(scratch):
        # no dashboard, and the scheduler's HTTP endpoints on a free port (8787 may be taken by another cluster)
        cluster = LocalCluster(n_workers=workers or cores(), threads_per_worker=1, processes=True,
                               dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                               silence_logs=logging.ERROR,
                               local_directory=None if local_directory is None else str(local_directory))
    return Client(cluster), cluster


def _execute_dask(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: OnResult, *,
                  scheduler: str | None, workers: int | None) -> None:
    from distributed import as_completed
    from distributed.diagnostics.plugin import WorkerPlugin

    class CloseSessions(WorkerPlugin):
        """On teardown (the worker closing, or the plugin being removed) close the worker's loaded systems."""

        name = "quadcosim-sessions"

        def teardown(self, worker) -> None:
            close_sessions()

    with WorkFolder("dask") as folder:  # the local cluster's scratch space, removed with it
        client, cluster = connect(scheduler, workers, None if scheduler else folder.path)
        plugin = CloseSessions()
        try:
            n = len(client.scheduler_info().get("workers", {}))
            where = f"the Dask cluster at {scheduler}" if scheduler else "a local Dask cluster"
            log.info("sweep: %d cases on %s with %d worker%s", len(cases), where, n, "s" if n != 1 else "")
            client.register_plugin(plugin, name=plugin.name)
            shared = client.scatter(archive, broadcast=True, hash=False)  # the system travels once per worker
            token = uuid.uuid4().hex[:8]  # keys unique to this study on a shared cluster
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
