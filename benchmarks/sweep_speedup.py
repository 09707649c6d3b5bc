"""Speed-up of `quadcosim sweep` on a local Dask cluster of 2 workers against the same cases run serially.

    .venv/bin/python benchmarks/sweep_speedup.py [--cases 8] [--stop-time 5] [--workers 2]

Both runs are measured here, one after the other, on the same cases (the Wind.ssd loop with every
switching function and a few wind seeds) and must give identical metrics. The Dask figure includes
starting the cluster (printed separately): that is what a user waits for. A case that takes longer on
a worker than in the serial run means the cores are shared with other work; the load average at the
start is printed with the ratio.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=12, help="number of cases (default 12)")
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per case (default 10)")
    parser.add_argument("--workers", type=int, default=2, help="workers of the local cluster (default 2)")
    args = parser.parse_args()

    from orchestrator.api import run_sweep
    from orchestrator.studies.executors import connect

    seeds = list(range(1, args.cases + 1))
    switching = ["sign", "sat", "quasi", "tanh", "erf"]
    with tempfile.TemporaryDirectory(prefix="quadcosim-bench-") as tmp:
        spec = Path(tmp) / "bench.toml"
        spec.write_text(
            f'system = "{REPO / "ssp" / "Wind.ssd"}"\nstop_time = {args.stop_time}\n'
            'metrics = ["rmse_position_m", "rmse_attitude_rad", "u2_tv_rate"]\n'
            '[set]\n"Plant.internal_step" = 1e-3\n'
            '[grid.run]\n' + "".join(
                f'c{i} = {{ "Wind.seed" = {s}, "AttitudeController.switching" = "{switching[i % 5]}" }}\n'
                for i, s in enumerate(seeds)))
        quiet = {"progress": False, "report": False, "log": lambda message: None}
        load = os.getloadavg()[0]

        t0 = time.perf_counter()
        serial = run_sweep(spec, Path(tmp) / "serial", serial=True, **quiet)
        t_serial = time.perf_counter() - t0

        t0 = time.perf_counter()
        client, cluster = connect(None, args.workers)
        client.close()
        cluster.close()
        t_start = time.perf_counter() - t0

        t0 = time.perf_counter()
        dask = run_sweep(spec, Path(tmp) / "dask", workers=args.workers, **quiet)
        t_dask = time.perf_counter() - t0

        strip = lambda rows: sorted((r["case_id"], tuple((k, v) for k, v in r.items() if k != "wall_s")) for r in rows)  # noqa: E731
        identical = strip(serial.rows) == strip(dask.rows)
        per_case = [sum(float(r["wall_s"]) for r in o.rows) / len(o.rows) for o in (serial, dask)]
        failed = serial.failed + dask.failed

    print(f"{args.cases} cases of {args.stop_time:g} s (Wind.ssd, ISMC), {os.cpu_count()} cores, "
          f"load average {load:.2f} at the start")
    print(f"serial, one process:             {t_serial:7.2f} s  ({per_case[0]:.2f} s per case)")
    print(f"Dask, local cluster of {args.workers} workers: {t_dask:7.2f} s  ({per_case[1]:.2f} s per case on a worker; "
          f"~{t_start:.2f} s of the total is starting and stopping the cluster)")
    print(f"speed-up: {t_serial / t_dask:.2f}x including the cluster start-up, "
          f"{t_serial / max(t_dask - t_start, 1e-9):.2f}x without it")
    print(f"metrics identical: {identical}; failed cases: {failed}")
    if not identical or failed:
        sys.exit(1)


if __name__ == "__main__":  # the workers are spawned processes that import this file
    main()
