"""OMSimulator (OpenModelica's SSP engine) runs our build/quadrotor.ssp as a user has it, without workarounds,
and equals our `--algorithm ordered` run (docs/interop.md). OMSimulator is built from source on a developer's
machine: the folder of its Python package is QUADCOSIM_OMSIMULATOR, or the package is importable here; our CI
cannot provide it, so the test skips there as on any machine without it."""

from __future__ import annotations

import csv
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .conftest import need

#: the folder that holds OMSimulator's Python package (<install>/lib/x86_64-linux-gnu)
OMSIMULATOR_VARIABLE = "QUADCOSIM_OMSIMULATOR"
STOP_TIME_S = 10.0

#: OMSimulator's Python API, in a process of its own (its C library is loaded there, and a fault stays there)
RUN = """
import sys
from OMSimulator import SSP
model = SSP(sys.argv[1])
instance = model.instantiate()
instance.setResultFile(sys.argv[2])
instance.setStartTime(0.0)
instance.setStopTime(float(sys.argv[3]))
instance.setFixedStepSize(1e-3)
instance.initialize()
instance.simulate()
instance.terminate()
instance.delete()
"""


def omsimulator_folder() -> Path | None:
    """The folder to put on PYTHONPATH for `import OMSimulator`, or None when there is none."""
    named = os.environ.get(OMSIMULATOR_VARIABLE)
    if named:
        return Path(named) if (Path(named) / "OMSimulator" / "__init__.py").is_file() else None
    spec = importlib.util.find_spec("OMSimulator")
    return Path(spec.origin).parent.parent if spec is not None and spec.origin else None


def _positions(result_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """(time, Plant's x, y, z) from OMSimulator's CSV: its columns are '<model>.<system>.Plant.x'; it writes
    some instants twice, and the last row of an instant is its value after the step."""
    with result_csv.open(newline="") as f:
        reader = csv.reader(f, skipinitialspace=True)
        header = next(reader)
        columns = [header.index("time")] + [next(i for i, n in enumerate(header) if n.endswith(f".Plant.{k}"))
                                            for k in "xyz"]
        rows = {}
        for row in reader:
            values = [float(row[i]) for i in columns]
            rows[values[0]] = values[1:]
    times = np.array(sorted(rows))
    return times, np.array([rows[t] for t in times])


def test_omsimulator_runs_our_ssp_and_equals_the_ordered_run(request, tmp_path):
    folder = omsimulator_folder()
    need("OMSimulator's Python API", folder is not None,
         f"build OMSimulator from source and set {OMSIMULATOR_VARIABLE} to the folder of its Python package "
         "(<install>/lib/x86_64-linux-gnu)", ci_provides=False)
    from orchestrator import api

    built = request.getfixturevalue("built")  # after the check: a skip builds nothing
    (tmp_path / "tmp").mkdir()
    env = {**os.environ, "PYTHONPATH": str(folder), "TMPDIR": str(tmp_path / "tmp")}
    result_csv = tmp_path / "omsimulator.csv"
    done = subprocess.run([sys.executable, "-c", RUN, str(built / "quadrotor.ssp"), str(result_csv),
                           str(STOP_TIME_S)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    times, oms = _positions(result_csv)

    ours = api.simulate(built / "quadrotor.ssp", stop_time=STOP_TIME_S, algorithm="ordered",
                        record=["Plant.x", "Plant.y", "Plant.z"], check=True)
    assert np.allclose(times, ours["time"], rtol=0, atol=1e-9) and len(times) == len(ours["time"])
    ordered = np.column_stack([ours[f"Plant.{k}"] for k in "xyz"])
    assert np.max(np.abs(ordered)) > 1.0  # the helix has flown away from the origin: a real comparison
    # OMSimulator's CSV keeps 12 significant digits; the jacobi run is millimetres away
    assert np.max(np.abs(oms - ordered)) < 1e-9
