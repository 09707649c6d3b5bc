"""Agreement (and wall time) of the other engines with ours on the default system, measured in one run.

    .venv/bin/python benchmarks/interop_agreement.py [STOP_TIME]     (default 10 s; the docs quote 10 and 30)

Prints, for each comparison, the largest absolute difference over every recorded output and over the
position (x, y, z), and each engine's wall time relative to ours (a Jacobi run writing results.csv, as `quadcosim run` does).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmpy import simulate_fmu  # noqa: E402

import orchestrator  # noqa: E402
from orchestrator.engine.recorder import read_results  # noqa: E402
from tests.helpers import simulate, simulate_zero_start  # noqa: E402

SSP = REPO / "build" / "quadrotor.ssp"
CONTAINER = REPO / "build" / "QuadrotorClosedLoop.fmu"


def timed(fn):
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def diff(a: dict, b: dict) -> tuple[float, float, str]:
    """(max |a - b| over all common outputs, over x/y/z, worst column), at a's times (b on a 1 ms grid)."""
    k = np.rint((a["time"] - b["time"][0]) / 1e-3).astype(int)
    assert np.allclose(b["time"][k], a["time"], rtol=0, atol=1e-9)
    names = [n for n in a if n != "time" and n in b]
    worst = max(names, key=lambda n: np.max(np.abs(a[n] - b[n][k])))
    every = float(np.max(np.abs(a[worst] - b[worst][k])))
    position = max(float(np.max(np.abs(a[f"Plant.{q}"] - b[f"Plant.{q}"][k]))) for q in "xyz")
    return every, position, worst


def main(stop: float) -> None:
    if not CONTAINER.exists():
        sys.exit("run `quadcosim build --container` first")
    ordered = simulate(SSP, stop_time=stop)
    jacobi = simulate(SSP, stop_time=stop, algorithm="jacobi")
    zero = simulate_zero_start(SSP, stop_time=stop)
    with tempfile.TemporaryDirectory() as tmp:
        _, t_jacobi = timed(lambda: orchestrator.simulate(SSP, stop_time=stop, algorithm="jacobi", output=Path(tmp) / "j.csv"))
        _, t_lc = timed(lambda: orchestrator.simulate(SSP, engine="libcosim", output=Path(tmp) / "lc.csv", stop_time=stop))
        libcosim = read_results(Path(tmp) / "lc.csv")
        _, t_fs = timed(lambda: orchestrator.simulate(SSP, engine="fmpy-ssp", output=Path(tmp) / "fs.csv", stop_time=stop))
        fmpy_ssp = read_results(Path(tmp) / "fs.csv")
    result, t_ct = timed(lambda: simulate_fmu(str(CONTAINER), stop_time=stop, output_interval=1e-3))
    container = {name: result[name] for name in result.dtype.names}

    print(f"default system, {stop:g} s at 1 ms; max |difference| over every output / over x, y, z [m]")
    rows = [
        ("ours jacobi vs ours ordered (one-step delay)", diff(jacobi, ordered)),
        ("libcosim vs ours jacobi", diff(libcosim, jacobi)),
        ("libcosim vs ours ordered", diff(libcosim, ordered)),
        ("container (fmpy simulate) vs ours jacobi", diff(container, jacobi)),
        ("container vs ours ordered", diff(container, ordered)),
        ("fmpy-ssp vs ours jacobi with fmpy's zero start", diff(fmpy_ssp, zero)),
        ("fmpy-ssp vs ours jacobi", diff(fmpy_ssp, jacobi)),
        ("fmpy-ssp vs ours ordered", diff(fmpy_ssp, ordered)),
    ]
    for label, (every, position, worst) in rows:
        print(f"  {label:<52} {every:10.3g} ({worst:<24}) {position:10.3g}")
    print(f"wall time relative to ours (jacobi, writing results.csv: {t_jacobi:.2f} s); the container's "
          "run writes no file")
    for label, t in (("libcosim", t_lc), ("fmpy-ssp", t_fs), ("container in fmpy", t_ct)):
        print(f"  {label:<20} {t / t_jacobi:5.2f}x ({t:.2f} s)")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
