"""The cost of co-simulation per communication step in executed instructions (valgrind's callgrind), which,
unlike seconds, is the same on a quiet and on a loaded machine.

    .venv/bin/python benchmarks/instruction_ratio.py            # the default loop and the realistic one, ~5 min

For each loop, three programs each run twice (a short and a long run; the difference over the extra steps
removes start-up and imports): our master (ordered, no recording, the flight limits checked), the FMI-free
direct loop over the same functions (fmus/core/closed_loop.py, realistic_loop.py), and the floor of the
FMI calls, the same getReal/setReal/doStep calls per step into the same FMUs whose Python methods do
nothing. It prints instructions per step and the ratio master / (direct + floor), which issue 15 bounds
at 1.3. Needs `quadcosim build` and valgrind.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

MASTER = """
import sys
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.project import run_settings
with load_system({ssd!r}) as system:
    sim = Simulation(system, run_settings(stop_time={steps} * 1e-3))
    sim.instantiate()
    sim.run(keep=False)
    sim.close()
"""

DIRECT = """
from fmus.core.{module} import {config}, run
sum(1 for _ in run({config}(), {steps} * 1e-3))
"""

FLOOR = """
import gc
from pythonfmu import Fmi2Slave
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.project import run_settings
with load_system({ssd!r}) as system:
    sim = Simulation(system, run_settings(stop_time=10.0))
    sim.instantiate()
    sim.initialize()
    zeros = [0.0] * 64
    for o in gc.get_objects():  # every block's Python object does nothing now
        if isinstance(o, Fmi2Slave):
            o.get_real = lambda vrs: zeros[:len(vrs)]
            o.set_real = lambda vrs, values: None
            o.do_step = lambda t, h: True
    plan = [(p.fn, p.instance.c, p.vrs, p.count, p.buf) for p in sim.plan]
    steps = [(i.do_step_fn, i.c) for i in sim.instances.values()]
    for _ in range({steps}):
        for fn, c, vrs, n, buf in plan:
            fn(c, vrs, n, buf)
        for fn, c in steps:
            fn(c, 0.0, 1e-3, 1)
    sim.close()
"""

LOOPS = {"default": ("SystemStructure.ssd", "closed_loop", "LoopConfig"),
         "realistic": ("Realistic.ssd", "realistic_loop", "RealisticConfig")}


def instructions(code: str, work: Path) -> int:
    out = work / "callgrind.out"
    done = subprocess.run([shutil.which("valgrind"), "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
                           "-c", code], cwd=REPO, capture_output=True, text=True, timeout=3600)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or not found:
        sys.exit(f"callgrind failed: {done.stderr[-2000:]}")
    return int(found.group(1))


def per_step(template: str, short: int, long: int, work: Path, **fields) -> float:
    a = instructions(template.format(steps=short, **fields), work)
    b = instructions(template.format(steps=long, **fields), work)
    return (b - a) / (long - short)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", nargs="+", default=list(LOOPS), choices=list(LOOPS))
    parser.add_argument("--steps", type=int, nargs=2, default=(100, 600), metavar=("SHORT", "LONG"))
    args = parser.parse_args()
    if not shutil.which("valgrind"):
        sys.exit("valgrind is needed (Debian package valgrind)")
    short, long = args.steps
    with tempfile.TemporaryDirectory(prefix="quadcosim-instructions-") as tmp:
        for name in args.loops:
            ssd, module, config = LOOPS[name]
            ssd = str(REPO / "ssp" / ssd)
            master = per_step(MASTER, short, long, Path(tmp), ssd=ssd)
            direct = per_step(DIRECT, short, long, Path(tmp), module=module, config=config)
            floor = per_step(FLOOR, short, long, Path(tmp), ssd=ssd)
            print(f"{name:9s} loop, instructions per 1 ms step: master {master / 1e3:8.1f} k, direct loop "
                  f"{direct / 1e3:8.1f} k, FMI call floor {floor / 1e3:6.1f} k; master / (direct + floor) = "
                  f"{master / (direct + floor):.3f} (bound 1.3); master / direct = {master / direct:.3f}")


if __name__ == "__main__":
    main()
