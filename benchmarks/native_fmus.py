"""The master's own cost on native (C) FMUs, every FMI type recorded, measured in one run and printed as tables.

    .venv/bin/python benchmarks/native_fmus.py                       # 100 000 steps, 9 interleaved rounds
    .venv/bin/python benchmarks/native_fmus.py --quick               # a smoke test: it works, not the speed
    .venv/bin/python benchmarks/native_fmus.py --before /path/main   # first the same tables for another checkout

The systems are the Modelica Reference FMUs (FMI 2.0, built from the source that $QUADCOSIM_REFERENCE_FMUS names, by tests/conftest.py's
builder, cached in build/reference-fmus):
  * four: VanDerPol, Dahlquist and Stair into Feedthrough (Real, Integer, Enumeration, Boolean and String
    outputs), 8 s at 80 us (100 000 steps; Stair ends the simulation at 9 s);
  * two: VanDerPol into Feedthrough, 20 s at 1 ms (20 000 steps).

Measures, each variant one Simulation instantiated once and run in interleaved rounds (each run resets it; the
best run counts: a slow moment of the shared machine hits every variant alike):
  1. through the engine's Simulation, rows kept in memory: the C step loop recording the Real outputs only, the C
     loop recording every output, the Python loop recording every output; and the direct loop: the same FMI
     calls per step (every doStep, every output got, the inputs set straight from the outputs' buffers) in
     hand-written C, with no master, no rows. The master's cost per FMU-step is (C loop, every output - direct
     loop) / (steps x FMUs); issue 25 asks <= 1 us, and every output at most 1.2 x the Real outputs only.
  2. libcosim and fmpy's SSP runner against ours, whole simulate() calls on the part of `four` each runs
     (libcosim: Dahlquist and Stair into Feedthrough, Real and Integer connectors; fmpy: VanDerPol and Dahlquist
     into Feedthrough, Real ones): per step from a long run minus a short one (loading excluded).
  3. the command line around a run: `quadcosim run four.ssd --no-plots --quiet` in a fresh process, and in
     process the parts: loading, the run, the run writing results.csv, reading it back, the metrics.
  4. with --instructions (valgrind's callgrind, about 20 min): instructions per step of `four` (a 12 000-step run
     minus a 2 000-step one) through the master and through the direct loop, recording the Real outputs or every
     output: the same figures as part 1 in a measure that a loaded machine does not change.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="10 000 steps, 1 round (a smoke test)")
    parser.add_argument("--rounds", type=int, default=9, help="interleaved runs of each C-speed variant")
    parser.add_argument("--json", metavar="FILE", help="also write the figures to FILE")
    parser.add_argument("--repo", type=Path, default=REPO, help="the checkout whose orchestrator is measured")
    parser.add_argument("--before", type=Path, metavar="CHECKOUT",
                        help="first measure CHECKOUT's orchestrator the same way (parts 1 and 3), then this one")
    parser.add_argument("--no-engines", action="store_true", help="leave out part 2 (libcosim and fmpy)")
    parser.add_argument("--instructions", action="store_true",
                        help="also part 4: executed instructions per step (valgrind), the same on a loaded machine")
    parser.add_argument("--systems", type=Path, help=argparse.SUPPRESS)  # --before's child: the .ssd files made
    return parser.parse_args()


ARGS = parse() if __name__ == "__main__" else None
sys.path.insert(0, str(ARGS.repo if ARGS else REPO))  # tests/ (for the systems) only where it is this checkout

from orchestrator.engine.settings import RunSettings  # noqa: E402
from orchestrator.engine.simulation import Simulation  # noqa: E402
from orchestrator.engine.system import load_system  # noqa: E402

DIRECT_LOOP = r"""
/* The same FMI calls as a master makes per step, hand-wired: no plan, no rows, no checks but the status. */
#include <stddef.h>
typedef int (*do_step)(void *, double, double, int);
typedef int (*call)(void *, const unsigned *, size_t, void *);  /* fmi2Get/Set<Type> */

long direct_loop(int n_fmus, void **steps, void **instances, int n_calls, void **fns, void **call_instances,
                 const unsigned **vrs, const size_t *counts, void **bufs, long n, double t0, double h) {
    for (long k = 0; k < n; k++) {
        double t = t0 + (double)k * h;
        for (int i = 0; i < n_fmus; i++)
            if (((do_step)steps[i])(instances[i], t, h, 1) > 1) return k;
        for (int j = 0; j < n_calls; j++)
            if (((call)fns[j])(call_instances[j], vrs[j], counts[j], bufs[j]) > 1) return k;
    }
    return n;
}
"""


def reference_fmus() -> dict[str, Path]:
    from tests.conftest import _build_reference_fmus

    return {p.stem: p for p in _build_reference_fmus(2).glob("*.fmu")}


def systems(folder: Path, quick: bool, made: bool = False) -> dict[str, tuple[Path, int]]:
    """name -> (.ssd, steps): written into `folder`, or (`made`) found there."""
    steps4, steps2 = (10_000, 5_000) if quick else (100_000, 20_000)
    if made:
        return {"four": (folder / "four.ssd", steps4), "two": (folder / "two.ssd", steps2)}
    from tests.helpers import system_of

    fmus = reference_fmus()
    four = system_of(folder / "four.ssd", {"V": fmus["VanDerPol"], "D": fmus["Dahlquist"], "S": fmus["Stair"],
                                           "F": fmus["Feedthrough"]},
                     [("V.x0", "F.Float64_continuous_input"), ("D.x", "F.Float64_discrete_input"),
                      ("S.counter", "F.Int32_input")],
                     {"F.String_input": "a text", "F.Boolean_input": True, "F.Enumeration_input": 2},
                     stop_time=steps4 * 8e-5, step=8e-5)
    two = system_of(folder / "two.ssd", {"V": fmus["VanDerPol"], "F": fmus["Feedthrough"]},
                    [("V.x0", "F.Float64_continuous_input")], stop_time=steps2 * 1e-3, step=1e-3)
    return {"four": (four, steps4), "two": (two, steps2)}


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


# ---- 1. the master against the direct loop ---------------------------------------------------------------
class DirectLoop:
    """The direct loop over one Simulation's initialized instances (FMI 2.0): its calls built from the model
    descriptions, not from the master's plan."""

    def __init__(self, sim: Simulation, library, only_reals: bool = False) -> None:
        """`only_reals`: get the Real outputs and those that feed an input, not the others."""
        self.sim, self.fn = sim, library.direct_loop
        system = sim.system
        self.keep: list = []
        got: dict[str, tuple[object, int]] = {}  # output -> (buffer, index)
        calls = []  # (instance, function, vrs, count, buffer)
        kinds = {"Real": ("Real", ctypes.c_double), "Integer": ("Integer", ctypes.c_int),
                 "Enumeration": ("Integer", ctypes.c_int), "Boolean": ("Boolean", ctypes.c_int),
                 "String": ("String", ctypes.c_char_p)}
        for name, inst in sim.instances.items():  # components in the .ssd's order: sources before Feedthrough
            model = system.models[name]
            for c in system.structure.connections:  # an input set from its source's buffer, one value each
                if c.end_element != name:
                    continue
                var = model.variables[c.end_connector]
                buf, index = got[c.start]
                vr = (ctypes.c_uint * 1)(var.vr)
                ctype = kinds[var.type][1]
                self.keep.append(vr)
                calls.append((inst, f"fmi2Set{kinds[var.type][0]}", vr, 1,
                              ctypes.addressof(buf) + index * ctypes.sizeof(ctype)))
            feeding = {c.start_connector for c in system.structure.connections if c.start_element == name}
            outputs = [v for v in model.variables.values() if v.causality == "output"
                       and (not only_reals or v.type == "Real" or v.name in feeding)]
            for fmi_type in ("Real", "Integer", "Boolean", "String"):
                mine = [v for v in outputs if kinds[v.type][0] == fmi_type]
                if not mine:
                    continue
                vr = (ctypes.c_uint * len(mine))(*[v.vr for v in mine])
                buf = (kinds[mine[0].type][1] * len(mine))()
                self.keep += [vr, buf]
                got.update({f"{name}.{v.name}": (buf, i) for i, v in enumerate(mine)})
                calls.append((inst, f"fmi2Get{fmi_type}", vr, len(mine), ctypes.addressof(buf)))
        self.got = got
        insts = list(sim.instances.values())
        void = ctypes.c_void_p
        self.args = [len(insts), (void * len(insts))(*[i.function_address("fmi2DoStep") for i in insts]),
                     (void * len(insts))(*[i.c for i in insts]), len(calls),
                     (void * len(calls))(*[i.function_address(f) for i, f, _, _, _ in calls]),
                     (void * len(calls))(*[i.c for i, _, _, _, _ in calls]),
                     (void * len(calls))(*[ctypes.addressof(v) for _, _, v, _, _ in calls]),
                     (ctypes.c_size_t * len(calls))(*[n for _, _, _, n, _ in calls]),
                     (void * len(calls))(*[b for _, _, _, _, b in calls])]
        self.n_calls = len(calls)

    def run(self, steps: int) -> None:
        """`steps` steps from the initialized instances."""
        done = self.fn(*self.args, steps, self.sim.start_time, self.sim.step)
        assert done == steps, f"an FMI call failed in the direct loop at step {done}"

    def value(self, name: str):
        buf, i = self.got[name]
        return buf[i]


def compile_direct_loop(work: Path):
    source, library = work / "direct.c", work / "direct.so"
    source.write_text(DIRECT_LOOP)
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return load_direct_loop(library)


def load_direct_loop(library: Path):
    lib = ctypes.CDLL(str(library))
    lib.direct_loop.restype = ctypes.c_long
    lib.direct_loop.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                                ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long,
                                ctypes.c_double, ctypes.c_double]
    return lib


def master_cost(name: str, ssd: Path, steps: int, rounds: int, library) -> dict:
    """Part 1 for one system: best wall time of each variant, us per step and per FMU-step."""
    with load_system(ssd) as system:
        reals = [o for o in system.output_names() if system.variable(*o.split(".", 1)).type == "Real"]
        variants = {"C loop, Real outputs recorded": (True, reals), "C loop, every output recorded": (True, None),
                    "Python loop, every output recorded": (False, None)}
        sims = {}
        for label, (native, record) in variants.items():
            sim = Simulation(system, RunSettings(record=record, limits={}))
            sim.native_loop = native
            sim.instantiate()
            sim.run()  # warm: the first run of a process imports and compiles what the later ones reuse
            sims[label] = sim
        direct_sim = Simulation(system, RunSettings(limits={}))
        direct_sim.native_loop = False
        direct_sim.instantiate()
        try:
            directs = {"direct loop, every output (same FMI calls, hand-written C)": DirectLoop(direct_sim, library),
                       "direct loop, Real outputs": DirectLoop(direct_sim, library, only_reals=True)}
            best = {label: float("inf") for label in [*variants, *directs]}
            last_rows = {}
            for r in range(rounds):
                for label, sim in sims.items():
                    if label.startswith("Python") and r >= max(1, rounds // 4):  # slow: fewer rounds
                        continue
                    t0 = time.perf_counter()
                    result = sim.run()
                    best[label] = min(best[label], time.perf_counter() - t0)
                    last_rows[label] = result.values[-1]
                    assert result.status == "ok" and result.rows == steps + 1, (label, result.status, result.rows)
                for label, direct in directs.items():
                    direct_sim.reset()
                    direct_sim.initialize()
                    best[label] = min(best[label], timed(lambda d=direct: d.run(steps)))
                    final = last_rows["C loop, every output recorded"]  # the direct loop computed the same
                    for column in {"F.Float64_continuous_output", "F.Int32_output"} & set(direct.got):
                        assert direct.value(column) == final[column], (column, direct.value(column), final[column])
            c_loop_used = sims["C loop, every output recorded"]._native.get(False) is not None
        finally:
            for sim in [*sims.values(), direct_sim]:
                sim.close()
    n_fmus = len(system.components)
    us = {label: seconds / steps * 1e6 for label, seconds in best.items()}
    every, real_only = us["C loop, every output recorded"], us["C loop, Real outputs recorded"]
    direct_us = us["direct loop, every output (same FMI calls, hand-written C)"]
    direct_reals = us["direct loop, Real outputs"]
    out = {"steps": steps, "fmus": n_fmus, "us_per_step": us, "c_loop_used_with_every_output": c_loop_used,
           "every_over_real_only": every / real_only, "master_us_per_fmu_step": (every - direct_us) / n_fmus,
           "master_us_per_fmu_step_real_only": (real_only - direct_reals) / n_fmus,
           "python_over_c": us["Python loop, every output recorded"] / every}
    print(f"\n{name}: {n_fmus} Reference FMUs, {steps} steps, best of {rounds} interleaved runs, us per step:")
    for label, value in us.items():
        print(f"  {label:60s} {value:9.3f}")
    print(f"  every output / Real outputs only                             {out['every_over_real_only']:9.3f}   (issue 25: <= 1.2)")
    print(f"  master per FMU-step (C loop, every output - direct)          {out['master_us_per_fmu_step']:9.3f}   "
          "(issue 25: <= 1 us)")
    print(f"  master per FMU-step (C loop, Real outputs - direct)          {out['master_us_per_fmu_step_real_only']:9.3f}")
    print(f"  Python loop / C loop, every output                           {out['python_over_c']:9.1f}x"
          f"{'' if c_loop_used else '   (the C loop did not run with every output recorded)'}")
    return out


# ---- 2. libcosim and fmpy ------------------------------------------------------------------------------
ENGINE_CODE = """
import json, sys, time
sys.path.insert(0, {repo!r})
import orchestrator
path, engine, record, long_stop, short_stop = {args!r}
out = {{}}
for stop in (short_stop, short_stop, long_stop, long_stop):  # the first run warms the process
    t0 = time.perf_counter()
    r = orchestrator.simulate(path, engine=engine, record=record, stop_time=stop, algorithm="jacobi", limits={{}})
    assert r.status == "ok", r.error
    out[stop] = min(out.get(stop, 1e9), time.perf_counter() - t0)
print("ENGINE", json.dumps([out[short_stop], out[long_stop]]))
"""


def engine_system(folder: Path, engine: str, steps: int) -> tuple[Path, list[str]]:
    """The part of `four` an engine runs: libcosim, Real and Integer connectors (no VanDerPol: its SSP parser
    loses V.x0 next to Feedthrough); fmpy's runner, Real ones (no Stair: it has no Real output)."""
    from lxml import etree

    from tests.helpers import system_of

    fmus = reference_fmus()
    if engine == "libcosim":
        comps = {"D": fmus["Dahlquist"], "S": fmus["Stair"], "F": fmus["Feedthrough"]}
        conns, types = [("D.x", "F.Float64_discrete_input"), ("S.counter", "F.Int32_input")], ("Real", "Integer")
    else:
        comps = {"V": fmus["VanDerPol"], "D": fmus["Dahlquist"], "F": fmus["Feedthrough"]}
        conns, types = [("V.x0", "F.Float64_continuous_input"), ("D.x", "F.Float64_discrete_input")], ("Real",)
    path = system_of(folder / f"{engine}.ssd", comps, conns, stop_time=steps * 8e-5, step=8e-5,
                     enumerations_as="Integer")
    tree = etree.parse(str(path))
    for c in list(tree.iter("{*}Connector")):  # the connectors of other types, and Enumerations
        if not c[0].tag.endswith(types) or c.get("name").startswith("Enumeration"):
            c.getparent().remove(c)
    tree.write(str(path))
    with load_system(path) as system:
        record = [o for o in system.output_names() if system.variable(*o.split(".", 1)).type in types
                  and not o.startswith("F.Enumeration")]
    return path, record


def engines(folder: Path, steps: int, repo: Path, rounds: int) -> dict:
    """Part 2: libcosim's and fmpy's SSP runner's us per step (a long run minus a short one, each engine in a fresh
    process: libcosim's parser may abort it) against ours on the same .ssd and outputs (the best of `rounds`
    runs of one Simulation, in this process: ours steps too fast for the difference of two whole runs)."""
    out = {}
    short = max(steps // 20, 100)
    print(f"\nother engines on the Reference FMUs, jacobi, {steps} steps at 80 us, us per step (theirs: a {steps}-step "
          f"run minus a {short}-step one; ours: the run of a loaded Simulation):")
    for engine in ("libcosim", "fmpy-ssp"):
        path, record = engine_system(folder, engine, steps)
        code = ENGINE_CODE.format(repo=str(repo), args=(str(path), engine, record, steps * 8e-5, short * 8e-5))
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=repo)
        line = [ln for ln in done.stdout.splitlines() if ln.startswith("ENGINE")]
        if not line:
            raise SystemExit(f"{engine} on {path.name} failed: {done.stderr[-1500:]}")
        t_short, t_long = json.loads(line[0].split(" ", 1)[1])
        theirs = (t_long - t_short) / (steps - short) * 1e6
        with load_system(path) as system:
            with Simulation(system, RunSettings(algorithm="jacobi", record=record, limits={})) as sim:
                sim.run()  # warm
                ours = min(timed(sim.run) for _ in range(max(rounds, 3))) / steps * 1e6
        print(f"  {engine:9s} ({', '.join(sorted(system.components))}; {len(record)} outputs): {theirs:8.2f}   "
              f"quadcosim {ours:6.3f}   quadcosim is {theirs / ours:6.1f}x faster   (their whole {steps}-step run "
              f"{t_long:.2f} s)")
        out[engine] = {"us_per_step": theirs, "ours_us_per_step": ours, "ours_faster": theirs / ours,
                       "their_wall_s": t_long, "record": record}
    return out


# ---- 3. the command line around a run ----------------------------------------------------------------------
def command_line(ssd: Path, steps: int, repo: Path, work: Path) -> dict:
    """Part 3: the CLI's wall time in a fresh process, and its parts in this one."""
    from orchestrator.engine.recorder import read_results
    from orchestrator.studies.metrics import flight_columns, metrics_of

    out_dir = work / "cli"
    code = ("import sys, time\n"
            f"sys.path.insert(0, {str(repo)!r})\n"
            "t0 = time.perf_counter()\n"
            "from orchestrator.cli import main\n"
            "t1 = time.perf_counter()\n"
            f"rc = main(['run', {str(ssd)!r}, '--out', {str(out_dir)!r}, '--no-plots', '--quiet'])\n"
            "print('CLI', rc, t1 - t0, time.perf_counter() - t1)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=work)
    line = [ln for ln in done.stdout.splitlines() if ln.startswith("CLI")]
    if not line:
        raise SystemExit(f"the command line failed: {done.stderr[-1500:]}")
    _, rc, imports, cli = line[0].split()
    parts = {"imports (fresh process)": float(imports), "quadcosim run, after the imports": float(cli)}
    csv = work / "results.csv"
    with load_system(ssd) as system:
        sim = Simulation(system, RunSettings(limits={}))
        parts["loading (in process)"] = 0.0
        with sim:
            sim.run()  # warm
            parts["the run, rows in memory"] = timed(lambda: sim.run())
            parts["the run, writing results.csv"] = timed(lambda: sim.run(output=csv, keep=False))
            columns = list(sim.recorded)
    t0 = time.perf_counter()
    load_system(ssd).close()
    parts["loading (in process)"] = time.perf_counter() - t0
    results = {}
    parts["reading results.csv back"] = timed(lambda: results.update(read_results(csv, flight_columns(columns))))
    parts["metrics"] = timed(lambda: metrics_of(results, 1.0))
    print(f"\nthe command line, {steps} rows (`quadcosim run four.ssd --no-plots --quiet`), seconds:")
    for label, value in parts.items():
        print(f"  {label:40s} {value:7.3f}")
    return {"seconds": parts, "rows": steps + 1, "exit_code": int(rc)}


INSTRUCTIONS_PROGRAM = """
import gc, sys
from pathlib import Path
sys.path.insert(0, {repo!r})
sys.path.insert(0, {benchmarks!r})
from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
import native_fmus
with load_system({ssd!r}) as s:
    reals = [o for o in s.output_names() if s.variable(*o.split(".", 1)).type == "Real"]
    sim = Simulation(s, RunSettings(stop_time={steps} * 8e-5, limits={{}}, record=reals if {reals} else None))
    sim.native_loop = not {direct}
    sim.instantiate()
    if {direct}:
        sim.initialize()
        loop = native_fmus.DirectLoop(sim, native_fmus.load_direct_loop(Path({library!r})), only_reals={reals})
    gc.collect()
    gc.freeze()  # a collection over the start-up heap must not fall into one run and not the other
    loop.run({steps}) if {direct} else sim.run()
    sim.close()
"""


def instructions(ssd: Path, repo: Path, work: Path, library: Path) -> dict:
    """Part 4: instructions per step of the master's run and of the direct loop, for each recording."""
    import re

    def count(code: str) -> int:
        done = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
                               "-c", code], check=True, capture_output=True, text=True, cwd=work)
        return int(re.search(r"Collected : (\d+)", done.stderr).group(1))

    short, long = 2_000, 12_000
    out: dict = {}
    print(f"\ninstructions per step (callgrind, `four`, a {long}-step run minus a {short}-step one):")
    for label, reals in (("Real outputs recorded", True), ("every output recorded", False)):
        row = {}
        for who, direct in (("master", False), ("direct loop", True)):
            counts = [count(INSTRUCTIONS_PROGRAM.format(repo=str(repo), benchmarks=str(REPO / "benchmarks"),
                                                        ssd=str(ssd), steps=n, reals=reals, direct=direct,
                                                        library=str(library))) for n in (short, long)]
            row[who] = (counts[1] - counts[0]) / (long - short)
        row["master per FMU-step"] = (row["master"] - row["direct loop"]) / 4
        out[label] = row
        print(f"  {label:24s} master run {row['master']:9.0f}, direct loop {row['direct loop']:6.0f}, "
              f"the master's own per FMU-step {row['master per FMU-step']:7.0f}")
    every, reals_only = out["every output recorded"], out["Real outputs recorded"]
    print(f"  every output / Real outputs: {every['master'] / reals_only['master']:.2f} for the run, "
          f"{every['direct loop'] / reals_only['direct loop']:.2f} for the direct loop (the FMUs' own calls)")
    return out


def main() -> int:
    args = ARGS
    figures: dict = {"repo": str(args.repo)}
    rounds = 1 if args.quick else args.rounds
    work = Path(tempfile.mkdtemp(prefix="qc-native-bench-"))
    try:
        found = systems(args.systems or work, args.quick, made=args.systems is not None)
        if args.before is not None:
            print(f"==== before: {args.before}")
            cmd = [sys.executable, __file__, "--repo", str(args.before), "--no-engines", "--json",
                   str(work / "before.json"), "--rounds", str(args.rounds), "--systems", str(work)]
            cmd += ["--instructions"] if args.instructions else []
            subprocess.run(cmd + (["--quick"] if args.quick else []), check=True)
            figures["before"] = json.loads((work / "before.json").read_text())
            print(f"\n==== after: {args.repo}")
        library = compile_direct_loop(work)
        figures["master"] = {name: master_cost(name, ssd, steps, rounds, library) for name, (ssd, steps) in found.items()}
        if not args.no_engines:
            figures["engines"] = engines(work, found["four"][1], args.repo, rounds)
        figures["command_line"] = command_line(*found["four"], args.repo, work)
        if args.instructions:
            figures["instructions"] = instructions(found["four"][0], args.repo, work, work / "direct.so")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
