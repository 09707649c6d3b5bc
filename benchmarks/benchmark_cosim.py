"""Speed and memory of the co-simulation, measured in one run and printed as ratios.

    .venv/bin/python benchmarks/benchmark_cosim.py            # the default loop: 30 s, 1 ms step
    .venv/bin/python benchmarks/benchmark_cosim.py --quick    # 2 s runs: checks that it works, not the speed

Measures, on the default closed loop (ssp/SystemStructure.ssd, needs `quadcosim build`):
  * the plant's RK4 kernel: generic (rk4_step over derivatives) vs the unrolled hot path;
  * our master vs a direct loop over the same plain functions without FMI (the cost of co-simulation);
  * our master vs libcosim and vs fmpy's SSP runner on the same .ssp and step;
  * a per-step breakdown in microseconds: our orchestration, each FMU's get/set and doStep, recording,
    and the floor of the FMI calls (into pythonfmu FMUs whose Python methods do nothing);
  * peak memory (RSS) and wall time for 10, 30 and 120 s of simulated time, each in a fresh process;
  * the same ratio and breakdown for the realistic loop (ssp/Realistic.ssd, model §20) against its FMI-free
    loop (fmus/core/realistic_loop.py).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmus.core.closed_loop import LoopConfig, run  # noqa: E402
from fmus.core.parameters import QuadrotorParameters  # noqa: E402
from fmus.core.plant import Forcing, _advance_paper, initial_state, plant_model, rk4_step  # noqa: E402
from fmus.core import realistic_loop  # noqa: E402
from orchestrator.engine.settings import RunSettings  # noqa: E402
from orchestrator.engine.simulation import Simulation  # noqa: E402
from orchestrator.engine.system import load_system as load  # noqa: E402

SSD = REPO / "ssp" / "SystemStructure.ssd"
REALISTIC = REPO / "ssp" / "Realistic.ssd"
SSD3 = REPO / "ssp" / "SystemStructure-fmi3.ssd"  # the same loop on the FMI 3.0 FMUs (build/fmus3/)
SSP = REPO / "build" / "quadrotor.ssp"


def timed(fn, repeat: int = 1) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def kernel() -> tuple[float, float]:
    """Microseconds per 1 ms plant step (10 RK4 sub-steps of 0.1 ms), generic and unrolled."""
    c = plant_model(QuadrotorParameters())
    f = Forcing(6.6, 2e-4, -1e-4, 3e-4, 1.5)
    x0 = initial_state(phi=0.1, theta=0.05, psi=0.2, phi_dot=0.3, psi_dot=-0.4, vx=1.0)
    n = 3000

    def generic():
        for _ in range(n):
            x = x0
            for _ in range(10):
                x = rk4_step(x, 1e-4, f, c)

    def unrolled():
        for _ in range(n):
            _advance_paper(x0, 10, 1e-4, f, c)

    return timed(generic, 3) / n * 1e6, timed(unrolled, 3) / n * 1e6


def direct(stop: float) -> float:
    return timed(lambda: sum(1 for _ in run(LoopConfig(), stop)))


def direct_realistic(stop: float) -> float:
    return timed(lambda: sum(1 for _ in realistic_loop.run(realistic_loop.RealisticConfig(), stop)))


def ours(stop: float, csv: Path | None, algorithm: str = "ordered", ssd: Path = SSD) -> float:
    with load(ssd) as bound:
        sim = Simulation(bound, RunSettings(stop_time=stop, algorithm=algorithm))
        sim.instantiate()
        try:
            return timed(lambda: sim.run(output=csv))
        finally:
            sim.close()


def engine(name: str, stop: float, csv: Path) -> float:
    import orchestrator

    return timed(lambda: orchestrator.simulate(SSP, engine=name, output=csv, stop_time=stop, step=1e-3))


def breakdown(stop: float, ssd: Path = SSD) -> dict[str, float]:
    """Microseconds per communication step, from one instrumented run of the real plan."""
    clock = time.perf_counter_ns
    with load(ssd) as bound:
        sim = Simulation(bound, RunSettings(stop_time=stop))
        sim.instantiate()
        sim.initialize()
        calls = sim.plan.calls
        fmi = {f"{c.stage.component} {'get' if c.kind & 1 else 'set'}": 0 for c in calls}
        steps = {name: 0 for name in sim.instances}
        values = sim.plan.reals_np
        block = np.empty((256, 1 + len(sim.layout)))
        n_steps = int(round(stop / 1e-3))
        record = loop_total = 0
        t = 0.0
        for k in range(n_steps):
            start = clock()
            for name, inst in sim.instances.items():
                c0 = clock()
                inst.do_step_fn(inst.c, t, 1e-3, 1)
                steps[name] += clock() - c0
            t = (k + 1) * 1e-3
            for kind, inst, fn, vrs, n, buf, view, sources, _conversion, _first, stage in calls:
                c0 = clock()
                if kind == 0:
                    values.take(sources, out=view)
                fn(inst.c, vrs, n, buf)
                fmi[f"{stage.component} {'get' if kind == 1 else 'set'}"] += clock() - c0
            c0 = clock()
            block[k % 256, 0] = t
            block[k % 256, 1:] = values
            record += clock() - c0
            loop_total += clock() - start
        floor = call_floor(sim, bound)
        gets = [c.count for c in calls if c.kind & 1]
        sets = [c.count for c in calls if not c.kind & 1]
        floor_step = (len(sim.instances) * floor["doStep"] + sum(floor["getReal"][0] + floor["getReal"][1] * n for n in gets)
                      + sum(floor["setReal"][0] + floor["setReal"][1] * n for n in sets))
        n_calls = len(calls) + len(sim.instances)
        values = sum(gets) + sum(sets)
        sim.close()
    per = 1e3 * n_steps
    result = {f"{k} (FMI call, incl. the FMU's work)": v / per for k, v in fmi.items()}
    result.update({f"{k} doStep": v / per for k, v in steps.items()})
    result["recording (row into block)"] = record / per
    inside = sum(fmi.values()) + sum(steps.values()) + record
    result["orchestration (loop minus FMI calls and recording)"] = (loop_total - inside) / per
    result["FMI calls per step"] = n_calls
    result["values through FMI per step"] = values
    for what in ("getReal", "setReal"):
        result[f"floor: {what} (do-nothing callee), per call"] = floor[what][0]
        result[f"floor: {what} (do-nothing callee), per value"] = floor[what][1]
    result["floor: doStep (do-nothing callee), per call"] = floor["doStep"]
    result["floor per step: these calls, with callees that do nothing"] = floor_step
    result["total per step"] = loop_total / per
    return result


def call_floor(sim: Simulation, bound) -> dict:
    """What one FMI call into a pythonfmu FMU costs when the Python method behind it does nothing.

    The blocks get do-nothing get_real/set_real/do_step for the measurement (`do_nothing_blocks`), so what
    remains is ctypes, the launcher's lean call path and one Python call, as the Python step loop makes them.
    Returns (per call, per value) for getReal and setReal, and the cost of doStep.
    """
    import ctypes

    inst = sim.instances["Plant"]
    refs = [v.vr for v in bound.models["Plant"].variables.values() if v.causality == "output"][:24]
    clock = time.perf_counter_ns

    def best(call) -> float:
        call()
        fastest = float("inf")
        for _ in range(7):
            c0 = clock()
            for _ in range(4000):
                call()
            fastest = min(fastest, (clock() - c0) / 4000 / 1e3)
        return fastest

    def line(fn) -> tuple[float, float]:  # (per call, per further value) from calls with 1 and 24 values
        cost = []
        for n in (1, len(refs)):
            vr, buf = (ctypes.c_uint * n)(*refs[:n]), (ctypes.c_double * n)()
            vr_at, buf_at = ctypes.addressof(vr), ctypes.addressof(buf)
            cost.append(best(lambda vr_at=vr_at, n=n, buf_at=buf_at: fn(inst.c, vr_at, n, buf_at)))
        per_value = (cost[1] - cost[0]) / (len(refs) - 1)
        return cost[0] - per_value, per_value

    with do_nothing_blocks(sim, lean=True):
        floor = {"getReal": line(inst.get_real_fn), "setReal": line(inst.set_real_fn),
                 "doStep": best(lambda: inst.do_step_fn(inst.c, 0.0, 1e-3, 1))}
    return floor


def wrapper_bookkeeping(ssd: Path, stop: float = 5.0) -> dict[str, dict[str, float]]:
    """Per block, microseconds per step in its Python entry points (get_real, set_real, do_step, called straight
    from Python with the values of a real run, no FMI) and, of that, in its laws (compute_outputs and advance):
    the difference is the wrapper's bookkeeping. Each timed call adds about 0.1 us of timing."""
    import gc

    from pythonfmu import Fmi2Slave

    clock = time.perf_counter_ns
    with load(ssd) as bound:
        sim = Simulation(bound, RunSettings(stop_time=stop))
        sim.instantiate()
        sim.initialize()
        names = {inst.name for inst in sim.instances.values()}
        slaves = {o.instance_name: o for o in gc.get_objects() if isinstance(o, Fmi2Slave)
                  and getattr(o, "instance_name", None) in names and o.__dict__.get("_initialized")}
        values = [0.0] * len(sim.layout)
        plan = []
        for call in sim.plan.calls:
            refs = tuple((ctypes.c_uint * call.count).from_address(call.vrs))
            plan.append((call.kind, slaves[call.instance.name], refs,
                         call.first if call.kind & 1 else list(call.sources), call.count))
        entry = {name: 0 for name in slaves}
        law = {name: 0 for name in slaves}
        for name, slave in slaves.items():  # time the laws inside the entry points
            for method in ("compute_outputs", "advance"):
                def timed_law(*args, fn=getattr(slave, method), name=name):
                    c0 = clock()
                    try:
                        return fn(*args)
                    finally:
                        law[name] += clock() - c0
                setattr(slave, method, timed_law)
        n_steps = int(round(stop / 1e-3))
        t = 0.0
        for k in range(n_steps):
            for name in names:
                c0 = clock()
                slaves[name].do_step(t, 1e-3)
                entry[name] += clock() - c0
            t = (k + 1) * 1e-3
            for kind, slave, refs, where, n in plan:
                if kind == 1:
                    c0 = clock()
                    got = slave.get_real(refs)
                    entry[slave.instance_name] += clock() - c0
                    values[where:where + n] = got
                else:
                    given = [values[i] for i in where]
                    c0 = clock()
                    slave.set_real(refs, given)
                    entry[slave.instance_name] += clock() - c0
        for slave in slaves.values():
            for method in ("compute_outputs", "advance"):
                del slave.__dict__[method]
        sim.close()
    per = n_steps * 1e3
    return {name: {"entry points": entry[name] / per, "laws": law[name] / per,
                   "bookkeeping": (entry[name] - law[name]) / per} for name in slaves}


def timing_overhead(n: int = 20000) -> float:
    """What `wrapper_bookkeeping`'s timing adds to one block's bookkeeping per step: the same pattern (a timed
    do_step calling a wrapped advance, a timed set_real, a timed get_real calling a wrapped compute_outputs) over a
    block whose methods do nothing, in microseconds."""
    clock = time.perf_counter_ns

    class Idle:
        def do_step(self, t, h):
            self.advance(t, h)
            return True

        def set_real(self, vrs, values):
            return None

        def get_real(self, vrs):
            self.compute_outputs()
            return []

        def compute_outputs(self):
            return None

        def advance(self, t, h):
            return None

    def pattern(block, timing: bool) -> float:
        law = [0]
        if timing:
            for method in ("compute_outputs", "advance"):
                def timed_law(*args, fn=getattr(block, method)):
                    c0 = clock()
                    try:
                        return fn(*args)
                    finally:
                        law[0] += clock() - c0
                setattr(block, method, timed_law)
        entry = 0
        start = clock()
        for _ in range(n):
            if timing:
                c0 = clock()
                block.do_step(0.0, 1e-3)
                entry += clock() - c0
                c0 = clock()
                block.set_real((), [])
                entry += clock() - c0
                c0 = clock()
                block.get_real(())
                entry += clock() - c0
            else:
                block.do_step(0.0, 1e-3)
                block.set_real((), [])
                block.get_real(())
        return (entry - law[0]) if timing else (clock() - start)

    timed_bookkeeping = min(pattern(Idle(), True) for _ in range(3))
    plain_calls = min(pattern(Idle(), False) for _ in range(3))
    return (timed_bookkeeping - plain_calls) / n / 1e3


@contextlib.contextmanager
def do_nothing_blocks(sim: Simulation, lean: bool):
    """Every block's get_real/set_real/do_step does nothing while inside (the instances are reset into that, with
    the launcher's lean call path or, `lean` False, pythonfmu's); restored and reset again on the way out."""
    import gc

    from pythonfmu import Fmi2Slave

    names = {inst.name for inst in sim.instances.values()}
    slaves = [o for o in gc.get_objects() if isinstance(o, Fmi2Slave) and getattr(o, "instance_name", None) in names]
    bases = {next(c for c in type(o).__mro__ if c.__name__ == "Block") for o in slaves}
    zeros = [0.0] * 256
    saved = [(b, {m: b.__dict__[m] for m in ("get_real", "set_real", "do_step")}) for b in bases]
    try:
        for b in bases:
            b.get_real = lambda self, vrs: zeros[:len(vrs)]
            b.set_real = lambda self, vrs, values: None
            b.do_step = lambda self, t, h: True
        with lean_calls(lean):
            sim.reset()  # pythonfmu makes new Python objects: they take the methods above
        yield
    finally:
        for b, methods in saved:
            for name, fn in methods.items():
                setattr(b, name, fn)
        sim.reset()


def floor_from_c(ssd: Path, lean: bool, n: int = 5000) -> float:
    """Microseconds per communication step of exactly the FMI calls the master's C loop makes per step
    (engine/stepper.c: every doStep, every setReal with its gather, every getReal), into the same FMUs whose
    Python methods do nothing: what any master pays for these calls, through the launcher's lean path or
    (`lean` False) through pythonfmu's. Best of 5."""
    with load(ssd) as bound:
        sim = Simulation(bound, RunSettings(stop_time=1.0))
        sim.instantiate()
        try:
            loop = sim._native_loop(False)
            if loop is None:
                raise SystemExit("the C step loop is not available (no C compiler?)")
            rows = np.empty((n, 1 + len(sim.layout)))
            with do_nothing_blocks(sim, lean):
                loop.run(rows, 0, 0, 200, 0.0, 1e-3)  # warm
                best = float("inf")
                for _ in range(5):
                    c0 = time.perf_counter()
                    outcome = loop.run(rows, 0, 0, n, 0.0, 1e-3)
                    best = min(best, time.perf_counter() - c0)
                    assert outcome.where == 0, "a do-nothing call failed"
        finally:
            sim.close()
    return best / n * 1e6


@contextlib.contextmanager
def lean_calls(lean: bool):
    """QUADCOSIM_LEAN_CALLS for the launcher while inside (it reads it when it creates or resets a block)."""
    previous = os.environ.get("QUADCOSIM_LEAN_CALLS")
    os.environ["QUADCOSIM_LEAN_CALLS"] = "1" if lean else "0"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("QUADCOSIM_LEAN_CALLS", None)
        else:
            os.environ["QUADCOSIM_LEAN_CALLS"] = previous


def cost_of_cosimulation(name: str, ssd: Path, direct_fn, stop: float, rounds: int) -> dict:
    """The cost of co-simulation for one loop: per communication step, our co-simulation against 1.3 x (the FMI-free direct
    loop + the floor of the calls the step makes). Each variant is one Simulation, instantiated once and run `rounds`
    times (each run resets it), interleaved with the direct loop; the best of each counts (a slow moment of the
    machine hits every variant alike, and the best is the least disturbed)."""
    variants = {"quadcosim (C step loop, lean calls)": (True, True), "quadcosim, Python step loop": (False, True),
                "quadcosim, calls through pythonfmu": (True, False)}
    direct_name = "direct loop, same functions, no FMI"
    best = {direct_name: float("inf"), **{k: float("inf") for k in variants}}
    with contextlib.ExitStack() as stack:
        sims = {}
        for k, (native, lean) in variants.items():
            with lean_calls(lean):
                bound = stack.enter_context(load(ssd))
                sim = Simulation(bound, RunSettings(stop_time=stop))
                sim.native_loop = native
                sim.instantiate()
                stack.callback(sim.close)
                sims[k] = (sim, lean)
        for _ in range(rounds):
            best[direct_name] = min(best[direct_name], direct_fn(stop))
            for k, (sim, lean) in sims.items():
                with lean_calls(lean):
                    best[k] = min(best[k], timed(sim.run))
    steps = stop / 1e-3
    us = {k: v / steps * 1e6 for k, v in best.items()}
    floors = {"lean": floor_from_c(ssd, True), "pythonfmu": floor_from_c(ssd, False)}
    direct_us, ours_us = us[direct_name], us["quadcosim (C step loop, lean calls)"]
    print(f"\n{name} loop ({ssd.name}), {stop:g} s at 1 ms, best of {rounds} interleaved runs, us per step:")
    for k, v in us.items():
        print(f"  {k:42s} {v:8.1f}   {v / direct_us:5.2f}x the direct loop")
    print(f"  floor of the step's FMI calls from C, do-nothing blocks: {floors['pythonfmu']:.1f} us through pythonfmu, "
          f"{floors['lean']:.1f} us through the lean path")
    result = {"us_per_step": us, "floor_us": floors}
    for which, floor in floors.items():
        bound = 1.3 * (direct_us + floor)
        ratio = ours_us / (direct_us + floor)
        print(f"  ours / (direct + {which} floor) = {ours_us:.1f} / {direct_us + floor:.1f} = {ratio:.3f}  "
              f"(bound 1.3: {bound:.1f} us/step, {'met' if ratio <= 1.3 else 'NOT met'})")
        result[f"ratio_{which}_floor"] = ratio
    return result


def memory_series(durations: list[float]) -> list[dict]:
    """Peak RSS and wall time of `quadcosim run --no-plots` in a fresh process per duration."""
    rows = []
    for stop in durations:
        out = Path(tempfile.mkdtemp(prefix="qc-bench-"))
        # VmHWM, not getrusage's ru_maxrss: Linux carries the maxrss of the process image replaced by exec
        # over into the new one, so a child of this (large) benchmark process would report at least our size
        code = (
            "import re, sys, time\n"
            "from orchestrator.cli import main\n"
            "t0 = time.perf_counter()\n"
            f"rc = main(['run', '--stop-time', '{stop}', '--out', '{out}', '--no-plots', '--quiet'])\n"
            "wall = time.perf_counter() - t0\n"
            "hwm = re.search(r'VmHWM:\\s+(\\d+) kB', open('/proc/self/status').read()).group(1)\n"
            "print('BENCH', rc, wall, hwm)\n")
        done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
        line = [ln for ln in done.stdout.splitlines() if ln.startswith("BENCH")]
        if not line:
            raise SystemExit(f"memory run failed: {done.stderr[-1000:]}")
        _, rc, wall, rss_kb = line[0].split()
        rows.append({"stop_time_s": stop, "wall_s": float(wall), "peak_rss_MB": int(rss_kb) / 1024,
                     "csv_MB": (out / "results.csv").stat().st_size / 2**20})
        shutil.rmtree(out, ignore_errors=True)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stop-time", type=float, default=30.0)
    parser.add_argument("--quick", action="store_true", help="2 s runs and a 2/6 s memory series (a smoke test)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures to FILE")
    parser.add_argument("--rounds", type=int, default=25, help="interleaved runs of each variant in the cost measure")
    args = parser.parse_args()
    stop = 2.0 if args.quick else args.stop_time
    if not SSP.exists():
        raise SystemExit("run `quadcosim build` first")
    figures: dict[str, object] = {"stop_time_s": stop}
    tmp = Path(tempfile.mkdtemp(prefix="qc-bench-"))

    generic, unrolled = kernel()
    print(f"plant kernel, 1 ms step (10 x RK4):  generic {generic:7.1f} us   unrolled {unrolled:7.1f} us   "
          f"gain {generic / unrolled:4.2f}x")
    figures["kernel_us"] = {"generic": generic, "unrolled": unrolled}

    t_direct = direct(stop)
    t_ours = ours(stop, None)
    t_csv = ours(stop, tmp / "ours.csv")
    t_jacobi = ours(stop, None, "jacobi")
    t_fmi3 = ours(stop, None, ssd=SSD3)
    print(f"\n{stop:g} s of the default loop, 1 ms step (wall time):")
    print(f"  direct loop, same functions, no FMI   {t_direct:7.2f} s")
    print(f"  quadcosim, ordered, no recording      {t_ours:7.2f} s   {t_ours / t_direct:5.2f}x the direct loop")
    print(f"  quadcosim, ordered, results.csv       {t_csv:7.2f} s   {t_csv / t_direct:5.2f}x the direct loop")
    print(f"  quadcosim, jacobi, no recording       {t_jacobi:7.2f} s")
    print(f"  quadcosim, ordered, FMI 3.0 FMUs      {t_fmi3:7.2f} s   {t_fmi3 / t_ours:5.2f}x the FMI 2.0 run")
    figures["wall_s"] = {"direct": t_direct, "ours": t_ours, "ours_csv": t_csv, "ours_jacobi": t_jacobi,
                         "ours_fmi3": t_fmi3}

    for name in ("libcosim", "fmpy-ssp"):
        t = engine(name, stop, tmp / f"{name}.csv")
        figures["wall_s"][name] = t
        print(f"  {name:10s} on build/quadrotor.ssp     {t:7.2f} s   quadcosim (with results.csv) is "
              f"{t / t_csv:5.2f}x faster")

    print("\nper communication step (us, one instrumented run of the Python step loop, where the time goes; the C step "
          "loop makes the same calls without their ctypes part):")
    parts = breakdown(min(stop, 10.0))
    for k, v in parts.items():
        print(f"  {k:55s} {v:8.2f}")
    figures["breakdown_us"] = parts

    parts_r = breakdown(min(stop, 10.0), REALISTIC)
    print("\nthe realistic loop (ssp/Realistic.ssd: 7 FMUs), per communication step (us, one instrumented run of the "
          "Python step loop):")
    for k, v in parts_r.items():
        print(f"    {k:55s} {v:8.2f}")
    figures["realistic"] = {"breakdown_us": parts_r}

    print("\nthe blocks' Python entry points per step, called without FMI (us): total, of which laws, and the "
          "wrappers' bookkeeping")
    overhead = timing_overhead()
    figures["bookkeeping_us"] = {"timing overhead per block": overhead}
    for name, ssd in (("default", SSD), ("realistic", REALISTIC)):
        books = wrapper_bookkeeping(ssd, min(stop, 5.0))
        figures["bookkeeping_us"][name] = books
        for block, b in books.items():
            print(f"  {name:9s} {block:20s} {b['entry points']:7.2f} {b['laws']:7.2f} {b['bookkeeping']:7.2f}")
        print(f"  {name:9s} {'all blocks':20s} {sum(b['entry points'] for b in books.values()):7.2f} "
              f"{sum(b['laws'] for b in books.values()):7.2f} {sum(b['bookkeeping'] for b in books.values()):7.2f}"
              f"   (of the bookkeeping, the timing itself: {overhead:.2f} us per block, "
              f"{overhead * len(books):.2f} in all)")

    rounds = 1 if args.quick else args.rounds
    cost_stop = min(stop, 2.0)  # many short rounds: the best of each variant is less at the machine's mercy
    figures["cost"] = {"default": cost_of_cosimulation("default", SSD, direct, cost_stop, rounds),
                       "realistic": cost_of_cosimulation("realistic", REALISTIC, direct_realistic, cost_stop, rounds)}

    durations = [2.0, 6.0] if args.quick else [10.0, 30.0, 120.0]
    series = memory_series(durations)
    print("\nwall time and peak memory of `quadcosim run --no-plots` (fresh process each):")
    for r in series:
        print(f"  {r['stop_time_s']:6.0f} s simulated: {r['wall_s']:7.2f} s wall, peak RSS {r['peak_rss_MB']:7.1f} MB, "
              f"results.csv {r['csv_MB']:7.1f} MB")
    first, last = series[0], series[-1]
    print(f"  {last['stop_time_s'] / first['stop_time_s']:.0f}x the simulated time: "
          f"{last['wall_s'] / first['wall_s']:.2f}x the wall time, {last['peak_rss_MB'] / first['peak_rss_MB']:.2f}x the peak RSS")
    figures["memory"] = series
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
