"""The cost of co-simulation per communication step in executed instructions (valgrind's callgrind), which,
unlike seconds, is the same on a quiet and on a loaded machine.

    .venv/bin/python benchmarks/instruction_ratio.py            # the default loop and the realistic one, ~10 min

Each measurement is made twice in the same run: with the compiled laws (the FMUs' compiled modules and, for the
direct loop, the same modules from the user cache) and with their .py (QUADCOSIM_COMPILED=0), i.e. after and
before fmus/fmi/law_compiler.py; `--laws compiled` or `--laws pure` makes only one of them.

For each loop, three programs each run twice (a short and a long run; the difference over the extra steps
removes start-up and imports): our master (ordered, no recording, the flight limits checked), the FMI-free
direct loop over the same functions (fmus/core/closed_loop.py, realistic_loop.py), and the floor of the
FMI calls: the master's C step loop making the same getReal/setReal/doStep calls per step into the same FMUs
whose Python methods do nothing, through the launcher's lean call path (and, printed beside it, through
pythonfmu's). It prints instructions per step and the ratio master / (direct + floor), which issue 15 bounds
at 1.3. Needs `quadcosim build` and valgrind.

    .venv/bin/python benchmarks/instruction_ratio.py --cache    # also simulated cache misses, ~6 min

With `--cache` the runs are made under cachegrind with its cache and branch simulation (32 KB L1 caches as
on this machine) and each program's instruction-cache misses, data-cache misses and branch mispredictions
per step are printed beside the instructions: the master executes few more instructions than the direct
loop plus the floor, but misses the instruction cache more often (its step runs through the code of four to
seven blocks and the FMI layers), which is where wall-clock time goes that an instruction count does not
show.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# In every program the objects made before the measured part are moved out of the collector's reach (gc.freeze):
# otherwise a full collection over the start-up heap (fmpy, numpy, lxml, the FMUs' modules) that falls into the
# long run but not into the short one adds tens of thousands of instructions per step, in one run and not the next.

MASTER = """
import gc
import sys
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.project import run_settings
with load_system({ssd!r}) as system:
    sim = Simulation(system, run_settings(stop_time={steps} * 1e-3))
    sim.instantiate()
    gc.collect()
    gc.freeze()  # see the note above
    sim.run(keep=False)
    sim.close()
"""

DIRECT = """
import gc
from fmus.core.{module} import {config}, run
gc.collect()
gc.freeze()  # see the note above
sum(1 for _ in run({config}(), {steps} * 1e-3))
"""

FLOOR = """
import gc
import sys
import numpy as np
sys.path.insert(0, "benchmarks")
from benchmark_cosim import do_nothing_blocks
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.project import run_settings
with load_system({ssd!r}) as system:
    sim = Simulation(system, run_settings(stop_time=10.0))
    sim.instantiate()
    loop = sim._native_loop(False)  # the master's C loop: the calls of a step, as the master makes them
    rows = np.empty(({steps}, 1 + len(sim.layout)))
    with do_nothing_blocks(sim, lean={lean}):  # every block's get_real/set_real/do_step does nothing
        gc.collect()
        gc.freeze()  # see the note above
        assert loop.run(rows, 0, 0, {steps}, 0.0, 1e-3).where == 0
    sim.close()
"""

LOOPS = {"default": ("SystemStructure.ssd", "closed_loop", "LoopConfig"),
         "realistic": ("Realistic.ssd", "realistic_loop", "RealisticConfig")}


#: cachegrind's summary lines (stderr) -> the counts printed with --cache
CACHE_EVENTS = {"instructions": r"I\s+refs:\s+([\d,]+)", "I1 misses": r"I1\s+misses:\s+([\d,]+)",
                "D1 misses": r"D1\s+misses:\s+([\d,]+)", "mispredictions": r"Mispred\w*:\s+([\d,]+)"}


def counts(code: str, work: Path, cache: bool, compiled: bool = True) -> dict[str, int]:
    """Events of one run of `code`: instructions (callgrind), or with `cache` every CACHE_EVENTS count
    (cachegrind with cache and branch simulation)."""
    if cache:
        tool = ["--tool=cachegrind", "--cache-sim=yes", "--branch-sim=yes", f"--cachegrind-out-file={work / 'cg.out'}"]
    else:
        tool = ["--tool=callgrind", f"--callgrind-out-file={work / 'callgrind.out'}"]
    # a fixed hash seed: the same dict layouts in every run, so that the short and the long run differ by steps only
    done = subprocess.run([shutil.which("valgrind"), *tool, sys.executable, "-c", code], cwd=REPO,
                          capture_output=True, text=True, timeout=3600,
                          env={**os.environ, "PYTHONHASHSEED": "0", "QUADCOSIM_COMPILED": "1" if compiled else "0"})
    patterns = CACHE_EVENTS if cache else {"instructions": r"Collected : (\d+)"}
    found = {name: re.search(pattern, done.stderr) for name, pattern in patterns.items()}
    if done.returncode != 0 or not all(found.values()):
        sys.exit(f"valgrind failed: {done.stderr[-2000:]}")
    return {name: int(m.group(1).replace(",", "")) for name, m in found.items()}


def per_step(template: str, short: int, long: int, work: Path, cache: bool = False, compiled: bool = True,
             **fields) -> dict[str, float]:
    a = counts(template.format(steps=short, **fields), work, cache, compiled)
    b = counts(template.format(steps=long, **fields), work, cache, compiled)
    return {name: (b[name] - a[name]) / (long - short) for name in a}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", nargs="+", default=list(LOOPS), choices=list(LOOPS))
    parser.add_argument("--steps", type=int, nargs=2, default=(100, 600), metavar=("SHORT", "LONG"))
    parser.add_argument("--cache", action="store_true", help="also simulated cache misses and mispredictions")
    parser.add_argument("--laws", nargs="+", default=["pure", "compiled"], choices=["pure", "compiled"],
                        help="the laws' .py (QUADCOSIM_COMPILED=0), their compiled modules, or both (default)")
    args = parser.parse_args()
    if not shutil.which("valgrind"):
        sys.exit("valgrind is needed (Debian package valgrind)")
    short, long = args.steps
    with tempfile.TemporaryDirectory(prefix="quadcosim-instructions-") as tmp:
        for name in args.loops:
            ssd, module, config = LOOPS[name]
            ssd = str(REPO / "ssp" / ssd)
            for laws in args.laws:
                compiled = laws == "compiled"
                runs = {"master": per_step(MASTER, short, long, Path(tmp), args.cache, compiled, ssd=ssd),
                        "direct": per_step(DIRECT, short, long, Path(tmp), args.cache, compiled, module=module,
                                           config=config),
                        "floor": per_step(FLOOR, short, long, Path(tmp), args.cache, compiled, ssd=ssd, lean=True),
                        "pythonfmu floor": per_step(FLOOR, short, long, Path(tmp), args.cache, compiled, ssd=ssd,
                                                    lean=False)}
                master, direct, floor = (runs[k]["instructions"] for k in ("master", "direct", "floor"))
                pythonfmu = runs["pythonfmu floor"]["instructions"]
                print(f"{name:9s} loop, {laws:8s} laws, instructions per 1 ms step: master {master / 1e3:8.1f} k, "
                      f"direct loop {direct / 1e3:8.1f} k, FMI call floor {floor / 1e3:6.1f} k (lean path; "
                      f"pythonfmu's {pythonfmu / 1e3:6.1f} k); master / (direct + floor) = "
                      f"{master / (direct + floor):.3f} (bound 1.3), with pythonfmu's floor "
                      f"{master / (direct + pythonfmu):.3f}; master / direct = {master / direct:.3f}", flush=True)
                if args.cache:
                    for event in list(CACHE_EVENTS)[1:]:
                        m, d, f = (runs[k][event] for k in ("master", "direct", "floor"))
                        print(f"          {event} per step: master {m / 1e3:7.2f} k, direct loop {d / 1e3:7.2f} k, "
                              f"floor {f / 1e3:6.2f} k; master / (direct + floor) = {m / (d + f):.2f}")


if __name__ == "__main__":
    main()
