"""The cost of process isolation (issue 26): the time an isolated FMU adds per FMU and communication step.

    .venv/bin/python benchmarks/isolation_cost.py            # about 5 min
    .venv/bin/python benchmarks/isolation_cost.py --quick    # a smoke test: that it works, not the speed

For each system -- the default loop (4 pythonfmu FMUs, ssp/SystemStructure.ssd) and 3 C FMUs with Real outputs
(Reference FMUs the tests build into build/reference-fmus/; skipped when they are not there) -- it runs the same
steps in process and with every FMU isolated, in interleaved rounds on kept instances (the C step loop, the
ordered algorithm), and keeps the best round of each. Per communication step it prints the wall time, the CPU
time of the master and of the FMUs' processes, and the round trips to the children (the FMI calls minus the
getReals the prefetch answers); the extra per FMU-step is (isolated - in process) / the number of FMUs.

It also times the floor: a C program in which two processes hand a number to each other with a futex wake-up
each way and nothing else (one round trip), the price this machine's kernel asks for what every forwarded
call needs, so that the per-call cost can be read against it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.engine.isolation import prefetch_rules  # noqa: E402
from orchestrator.engine.settings import RunSettings  # noqa: E402
from orchestrator.engine.simulation import Simulation  # noqa: E402
from orchestrator.engine.system import load_system  # noqa: E402

SSD = REPO / "ssp" / "SystemStructure.ssd"
REFERENCE = REPO / "build" / "reference-fmus" / "fmi2" / "fmus"

FLOOR_C = r"""
#define _GNU_SOURCE
#include <linux/futex.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
static long futex(_Atomic int *a, int op, int v) { return syscall(SYS_futex, a, op, v, NULL, NULL, 0); }
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char **argv) {
    long n = atol(argv[1]), i;
    _Atomic int *w = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    double t0;
    struct rusage a, b;
    pid_t pid = fork();
    if (pid == 0) {
        for (i = 1; i <= n; i++) {
            while (atomic_load(&w[0]) != i) futex(&w[0], FUTEX_WAIT, i - 1);
            atomic_store(&w[1], i);
            futex(&w[1], FUTEX_WAKE, 1);
        }
        _exit(0);
    }
    t0 = now();
    for (i = 1; i <= n; i++) {
        atomic_store(&w[0], i);
        futex(&w[0], FUTEX_WAKE, 1);
        while (atomic_load(&w[1]) != i) futex(&w[1], FUTEX_WAIT, i - 1);
    }
    t0 = now() - t0;
    waitpid(pid, NULL, 0);
    getrusage(RUSAGE_SELF, &a);
    getrusage(RUSAGE_CHILDREN, &b);
    printf("%.6g %.6g\n", t0 / n * 1e6, ((a.ru_utime.tv_sec + a.ru_stime.tv_sec + b.ru_utime.tv_sec + b.ru_stime.tv_sec)
           + 1e-6 * (a.ru_utime.tv_usec + a.ru_stime.tv_usec + b.ru_utime.tv_usec + b.ru_stime.tv_usec)) / n * 1e6);
    return 0;
}
"""


def floor(round_trips: int) -> dict[str, float]:
    """Microseconds per round trip of a bare futex ping-pong between two processes (wall, CPU of both)."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    with tempfile.TemporaryDirectory() as folder:
        source, program = Path(folder) / "floor.c", Path(folder) / "floor"
        source.write_text(FLOOR_C)
        subprocess.run([compiler, "-O2", "-o", str(program), str(source)], check=True, capture_output=True)
        best = [float("inf"), float("inf")]
        for _ in range(3):
            wall, cpu = map(float, subprocess.run([str(program), str(round_trips)], check=True, capture_output=True,
                                                  text=True).stdout.split())
            best = [min(best[0], wall), min(best[1], cpu)]
    return {"wall_us": best[0], "cpu_us": best[1]}


def reference_system(folder: Path) -> Path | None:
    """Three C FMUs with Real outputs (VanDerPol, Dahlquist, BouncingBall), as an .ssd (None without them)."""
    if not REFERENCE.is_dir():
        return None
    from tests.helpers import system_of

    fmus = {p.stem: p for p in REFERENCE.glob("*.fmu")}
    return system_of(folder / "reference.ssd", {name: fmus[name] for name in ("VanDerPol", "Dahlquist", "BouncingBall")},
                     stop_time=1.0, step=1e-3)


def cpu_seconds(sim: Simulation) -> float:
    """CPU time of this process and of the FMUs' processes so far."""
    own = psutil.Process().cpu_times()
    total = own.user + own.system
    for inst in sim.instances.values():
        if inst.child_pid:
            t = psutil.Process(inst.child_pid).cpu_times()
            total += t.user + t.system
    return total


def measure(ssd: Path, steps: int, rounds: int) -> dict:
    """Best round of each variant: wall and CPU microseconds per step, and what a step calls."""
    sims = {}
    try:
        for isolate in (False, True):
            system = load_system(ssd)
            sim = Simulation(system, RunSettings(stop_time=steps * 1e-3, isolate=isolate, limits={}))
            sim.instantiate()
            sims[isolate] = (system, sim)
        best = {isolate: [float("inf"), float("inf")] for isolate in sims}
        for _ in range(rounds):
            for isolate, (_system, sim) in sims.items():
                c0, w0 = cpu_seconds(sim), time.perf_counter()
                sim.run(keep=False)
                w1, c1 = time.perf_counter(), cpu_seconds(sim)
                best[isolate] = [min(best[isolate][0], (w1 - w0) / steps * 1e6),
                                 min(best[isolate][1], (c1 - c0) / steps * 1e6)]
        sim = sims[True][1]
        instances = list(sim.instances.values())
        calls = len(instances) + len(sim.plan.calls)
        prefetched = len(prefetch_rules(instances, sim.plan.calls))
        native = sim._native_loop(False) is not None
    finally:
        for system, sim in sims.values():
            sim.close()
            system.close()
    n = len(instances)
    return {"fmus": n, "steps": steps, "native_loop": native, "calls_per_step": calls,
            "round_trips_per_step": calls - prefetched,
            "in_process_us": {"wall": best[False][0], "cpu": best[False][1]},
            "isolated_us": {"wall": best[True][0], "cpu": best[True][1]},
            "extra_per_fmu_step_us": {"wall": (best[True][0] - best[False][0]) / n,
                                      "cpu": (best[True][1] - best[False][1]) / n}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short runs: a smoke test")
    parser.add_argument("--json", metavar="FILE", help="also write the figures to FILE")
    args = parser.parse_args()
    steps, rounds = (200, 2) if args.quick else (2000, 7)
    figures: dict = {"load_average": psutil.getloadavg()[0], "cores": psutil.cpu_count()}
    with tempfile.TemporaryDirectory() as folder:
        systems = {"default loop (4 pythonfmu FMUs)": SSD,
                   "Reference FMUs (3 C FMUs)": reference_system(Path(folder))}
        figures["systems"] = {}
        for label, ssd in systems.items():
            if ssd is None:
                print(f"{label}: skipped (build/reference-fmus/ is made by the tests' reference_fmus fixture)")
                continue
            m = measure(ssd, steps, rounds)
            figures["systems"][label] = m
            print(f"{label}: {m['calls_per_step']} FMI calls per step, {m['round_trips_per_step']} round trips to "
                  f"the children (the prefetch answers the rest); C step loop: {m['native_loop']}")
            for variant in ("in_process_us", "isolated_us"):
                print(f"  {variant[:-3].replace('_', ' '):>11}: {m[variant]['wall']:8.1f} us wall, "
                      f"{m[variant]['cpu']:8.1f} us CPU per step")
            extra = m["extra_per_fmu_step_us"]
            print(f"  extra per FMU-step: {extra['wall']:.1f} us wall, {extra['cpu']:.1f} us CPU")
    figures["floor_round_trip_us"] = floor(2000 if args.quick else 50000)
    f = figures["floor_round_trip_us"]
    print(f"floor: one futex round trip between two bare processes, {f['wall_us']:.1f} us wall, "
          f"{f['cpu_us']:.1f} us CPU (load average {figures['load_average']:.1f} on {figures['cores']} cores)")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
