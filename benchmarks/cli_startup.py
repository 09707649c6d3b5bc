"""What `quadcosim` costs before a verb does its work: wall time, CPU time and peak memory of start-up.

    .venv/bin/python benchmarks/cli_startup.py [--runs 7]

Measures, each run in a fresh process, `quadcosim --help`, `quadcosim validate --help`, `quadcosim run --help`,
and the imports that `quadcosim validate` needs before it reads a file (its verb module and the API). The
minimum over the runs is the figure (the others are the machine's noise); the CPU time is less sensitive to
other load than the wall time. Each verb imports only what it runs (orchestrator.cli.verbs).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
QUADCOSIM = str(Path(sys.executable).with_name("quadcosim"))
CASES = {
    "quadcosim --help": [QUADCOSIM, "--help"],
    "quadcosim validate --help": [QUADCOSIM, "validate", "--help"],
    "quadcosim run --help": [QUADCOSIM, "run", "--help"],
    "validate's imports": [sys.executable, "-c", "import orchestrator.cli.run, orchestrator.api"],
    "python alone": [sys.executable, "-c", "pass"],
}


def measure(argv: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s, peak memory MB) of one run of argv in a fresh process (its own rusage, from wait4)."""
    t0 = time.perf_counter()
    child = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - t0
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {child.stderr.read().decode()[-500:]}")
    child.stderr.close()
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024  # ru_maxrss in KB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs of each command (default 7)")
    args = parser.parse_args()
    print(f"{'command':28s} {'wall min':>9s} {'wall median':>12s} {'CPU min':>8s} {'peak MB':>8s}")
    for name, argv in CASES.items():
        measure(argv)  # warm the file cache
        runs = [measure(argv) for _ in range(args.runs)]
        walls = [r[0] for r in runs]
        print(f"{name:28s} {min(walls):8.3f}s {statistics.median(walls):11.3f}s {min(r[1] for r in runs):7.3f}s "
              f"{max(r[2] for r in runs):7.1f}")


if __name__ == "__main__":
    main()
