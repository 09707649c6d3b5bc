"""The one way studies run many cases: an executor takes the packed system, the cases and the shared
settings, and calls `on_result(row)` in this process as each case finishes (in completion order).

* ``serial``: one case after the other in this process, on the same kept instances.
* ``processes``: a pool of fresh interpreters (spawn: no fork of a process with FMUs loaded) on this
  machine, each running one case at a time; the system travels once per worker; their folders live in one
  pool folder that this process removes, even if a worker is killed. A worker that dies (an FMU in its
  process crashed it) is replaced, and only the case it was running is recorded, as crashed.
* ``dask``: a new LocalCluster (processes with one thread each: the FMUs run Python under the GIL) or an
  existing cluster (`scheduler`), which is left as it was found. The system is scattered to every worker
  once. A case whose worker dies is recorded as crashed (a local cluster does not run it again; an existing
  one retries it as its `allowed-failures` says). Dask is imported only here, and only when used (the
  `sweep` extra).

With isolated FMUs (the settings' `isolate`) no worker dies: the case's FMU process crashes or hangs alone and
the case is recorded as crashed or timed out by the worker itself, naming the component (session.py).
"""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import CancelledError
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
def _pool_worker(connection, archive: SystemArchive, parent: str) -> None:
    """A pool worker: run the cases it is sent, one at a time, until it is sent None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle: it stops the workers
    try:
        while True:
            job = connection.recv()
            if job is None:
                break
            case, settings = job
            connection.send(run_case(archive, case, settings, Path(parent)))
    except (EOFError, OSError):  # the main process is gone
        pass
    finally:
        close_sessions()


def _ended(exitcode: int | None) -> str:
    """How a worker process ended: 'was ended by signal 11 (SIGSEGV)', 'exited with status 3'."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown signal"
        return f"was ended by signal {-exitcode} ({name})"
    return f"exited with status {exitcode}"


def crashed_row(case: dict, how: str) -> dict[str, Any]:
    """The row of a case whose worker process died while it ran (its FMUs were in that process)."""
    message = (f"the worker process running this case {how}: an FMU in it crashed (isolate its FMUs, e.g. "
               "isolate = true in the sweep file, to name the component and keep the worker)")
    return {"case": case["index"], "case_id": case["id"], "status": "crashed", "message": message,
            "reason": message, "wall_s": float("nan")}


class _Pool:
    """`size` spawned worker processes, each given one case at a time (so that a worker that dies is known to
    have died running that case), replaced when one dies."""

    def __init__(self, size: int, archive: SystemArchive, parent: Path) -> None:
        self.context = multiprocessing.get_context("spawn")
        self.archive, self.parent = archive, str(parent)
        self.workers: list[list] = []  # [process, connection, case or None]
        for _ in range(size):
            self.workers.append(self._start())

    def _start(self) -> list:
        mine, theirs = self.context.Pipe()
        process = self.context.Process(target=_pool_worker, args=(theirs, self.archive, self.parent), daemon=True)
        process.start()
        theirs.close()
        return [process, mine, None]

    def run(self, cases: Sequence[dict], settings: dict, on_result: OnResult) -> None:
        from multiprocessing.connection import wait

        todo = list(reversed(cases))

        def give(worker: list) -> None:
            if todo:
                worker[2] = todo.pop()
                worker[1].send((worker[2], settings))
            else:
                worker[2] = None

        for worker in self.workers:
            give(worker)
        while any(w[2] is not None for w in self.workers):
            busy = [w for w in self.workers if w[2] is not None]
            ready = wait([w[1] for w in busy] + [w[0].sentinel for w in busy])
            for i, worker in enumerate(self.workers):
                process, connection, case = worker
                if case is None or (connection not in ready and process.sentinel not in ready):
                    continue
                row = None
                try:
                    if connection.poll():
                        row = connection.recv()
                except (EOFError, OSError):
                    row = None
                if row is not None:
                    on_result(row)
                    give(worker)
                elif not process.is_alive():
                    process.join()
                    log.warning("warning: a worker process %s while running case %s; starting another",
                                _ended(process.exitcode), case["index"])
                    connection.close()
                    on_result(crashed_row(case, _ended(process.exitcode)))
                    self.workers[i] = self._start()
                    give(self.workers[i])

    def close(self) -> None:
        for _process, connection, _case in self.workers:
            try:
                connection.send(None)
            except (OSError, ValueError):
                pass
        for process, connection, _case in self.workers:
            process.join(timeout=60)
            if process.is_alive():
                process.terminate()
                process.join(timeout=10)
            connection.close()

    def stop(self) -> None:
        """End the runs in progress now (an interrupt should not wait for them)."""
        for process, _connection, _case in self.workers:
            process.terminate()
        for process, connection, _case in self.workers:
            process.join(timeout=10)
            connection.close()


def _execute_processes(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: OnResult,
                       workers: int) -> None:
    with WorkFolder("pool") as folder:
        pool = _Pool(min(workers, len(cases)), archive, folder.path)
        try:
            pool.run(cases, settings, on_result)
        except BaseException:
            pool.stop()
            raise
        pool.close()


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

    # the scheduler's and nannies' scratch space (their lock files) too, not only the workers', in our folder;
    # a case whose worker dies (an FMU crashed it) is not run again on the next worker
    scratch = {} if local_directory is None else {"temporary-directory": str(local_directory)}
    with dask.config.set({**scratch, "distributed.scheduler.allowed-failures": 0}):
        # no dashboard, and the scheduler's HTTP endpoints on a free port (8787 may be taken by another cluster)
        cluster = LocalCluster(n_workers=workers or cores(), threads_per_worker=1, processes=True,
                               dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                               silence_logs=logging.ERROR,
                               local_directory=None if local_directory is None else str(local_directory))
    return Client(cluster), cluster


def _scatter_again(client, archive: SystemArchive, shared: list, lost) -> bool:
    """A new copy of the system on the cluster in place of `lost` (unless that was done already), once a worker
    is up: to one worker (the cases that need it fetch it from there). False if the cluster cannot take it."""
    if lost is not shared[0]:
        return True
    try:
        client.wait_for_workers(1, timeout=30)
        shared[0] = client.scatter(archive, hash=False)
    except (OSError, TimeoutError, ValueError) as error:
        log.warning("warning: cannot send the system to the cluster again: %s", error)
        return False
    return True


def _execute_dask(archive: SystemArchive, cases: Sequence[dict], settings: dict, on_result: OnResult, *,
                  scheduler: str | None, workers: int | None) -> None:
    from distributed import KilledWorker, as_completed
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
            shared = [client.scatter(archive, broadcast=True, hash=False)]  # the system travels once per worker
            token = uuid.uuid4().hex[:8]  # keys unique to this study on a shared cluster

            def submit(case: dict, attempt: int):
                key = f"quadcosim-{token}-{case['id']}" + (f"-{attempt}" if attempt else "")
                return client.submit(run_case, shared[0], case, settings, key=key, pure=False, retries=0)

            futures = {submit(case, 0): (case, 0, shared[0]) for case in cases}
            running = as_completed(list(futures))
            for future in running:
                case, attempt, scattered = futures.pop(future)
                try:
                    row = future.result()
                except KilledWorker:  # the worker died running it (an FMU crashed its process)
                    row = crashed_row(case, "died (Dask's KilledWorker)")
                except CancelledError as error:
                    # workers that died took the last copies of the scattered system with them, and the cases
                    # waiting for it were forgotten: they never ran, so they are sent again with a new copy
                    future.release()
                    if attempt < 3 and _scatter_again(client, archive, shared, scattered):
                        again = submit(case, attempt + 1)
                        futures[again] = (case, attempt + 1, shared[0])
                        running.add(again)
                        continue
                    row = {"case": case["index"], "case_id": case["id"], "status": "failed",
                           "message": f"the cluster dropped this case {attempt + 1} times ({error})",
                           "wall_s": float("nan")}
                except Exception as error:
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
