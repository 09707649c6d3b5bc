"""The compiled laws (fmus/fmi/law_compiler.py, compiled_modules.py): the same numbers as the .py, bit for bit, in
every block, in the master's default and realistic loops over 30 s and in the FMI-free loops; the fallback to
the .py when an FMU's compiled module is missing or cannot load, said once; FMU states that pass between a
compiled FMU and its pure-Python twin; Python's exceptions on special values.

Bit for bit means equal bytes of every float of every row (which implies == and tells -0.0 from 0.0).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import random
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmus.core.ismc import IsmcOutputs
from fmus.fmi import compiled_modules
from fmus.fmi.build import build_fmu
from fmus.fmi.compiled_modules import SUFFIX

from orchestrator.engine.fmu import FmuModel

from .conftest import FMU_NAMES, REPO

pytestmark = pytest.mark.skipif(not compiled_modules.enabled(), reason="QUADCOSIM_COMPILED=0: nothing compiled")


def _compiled_entries(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as zf:
        return sorted(n for n in zf.namelist() if n.endswith(SUFFIX))


@pytest.fixture(scope="session")
def pure_fmus(built, tmp_path_factory) -> dict[tuple[int, str], Path]:
    """(FMI version, block) -> the pure-Python twin of build/fmus*/<block>.fmu (QUADCOSIM_COMPILED=0's FMU)."""
    out = tmp_path_factory.mktemp("pure")
    return {(v, name): build_fmu(name, out / f"fmi{v}", v, compiled=False) for v in (2, 3) for name in FMU_NAMES}


def _python(code: str, compiled: bool, timeout: float = 900) -> str:
    env = {**os.environ, compiled_modules.VARIABLE: "1" if compiled else "0", "PYTHONHASHSEED": "0"}
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_block_gives_the_same_numbers_compiled_and_pure(fmu_paths, pure_fmus, name):
    compiled = fmu_paths[name]
    entries = _compiled_entries(compiled)
    assert any("/core/" in e for e in entries), entries  # the laws the block calls
    assert _compiled_entries(pure_fmus[2, name]) == []
    kw = dict(stop_time=0.5, output_interval=1e-3, step_size=2.5e-4)  # between samples too
    a, b = simulate_fmu(str(compiled), **kw), simulate_fmu(str(pure_fmus[2, name]), **kw)
    assert a.dtype == b.dtype and len(a) == 501
    assert a.tobytes() == b.tobytes()
    bundle = entries[0].split("/")[1]  # resources/<bundle>/core/...
    loaded = [m for k, m in sys.modules.items() if k.startswith(bundle + ".core.")]
    assert any(str(getattr(m, "__file__", "")).endswith(SUFFIX) for m in loaded)  # the compiled twin ran


RUN_LOOPS = """
import hashlib, json, numpy as np
from orchestrator import simulate
from fmus.core import closed_loop, realistic_loop
from fmus.fmi import compiled_modules
out = {}
for name, ssd in (("default", "ssp/SystemStructure.ssd"), ("realistic", "ssp/Realistic.ssd")):
    r = simulate(ssd, stop_time=30.0)
    assert r.ok, r.status
    out[name] = [r.values.shape[0], hashlib.sha256(np.ascontiguousarray(r.values).tobytes()).hexdigest()]
for name, loop, config in (("direct default", closed_loop, closed_loop.LoopConfig()),
                           ("direct realistic", realistic_loop, realistic_loop.RealisticConfig())):
    rows = [repr(tuple(s)) for s in loop.run(config, 30.0)]  # repr: every float exactly
    out[name] = [len(rows), hashlib.sha256("".join(rows).encode()).hexdigest()]
import fmus.core.plant
out["plant module"] = fmus.core.plant.__file__.rsplit("/", 1)[-1]
print(json.dumps(out))
"""


@pytest.mark.slow
def test_the_default_and_realistic_loops_agree_bit_for_bit_over_30_s(built):
    """The master on the compiled FMUs and on the same FMUs running their .py (QUADCOSIM_COMPILED=0); the FMI-free
    loops on the compiled modules of the user cache and on the .py."""
    compiled, pure = (json.loads(_python(RUN_LOOPS, flag)) for flag in (True, False))
    assert compiled.pop("plant module") == "plant" + SUFFIX and pure.pop("plant module") == "plant.py"
    assert compiled == pure
    assert compiled["default"][0] == compiled["realistic"][0] == compiled["direct default"][0] == 30001


def _rewritten(fmu: Path, out: Path, change) -> Path:
    """A copy of `fmu` whose compiled entries are passed through change(name, data) -> (name, data) or None."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename.endswith(SUFFIX):
                changed = change(info.filename, data)
                if changed is None:
                    continue
                info.filename, data = changed[0], changed[1]
            dst.writestr(info, data)
    return out


FALLBACK = """
import json, sys
from orchestrator.engine.fmu import FmuModel, FmuInstance
from fmpy import simulate_fmu
messages = []
r = simulate_fmu(sys.argv[1], stop_time=0.5, output_interval=1e-3, step_size=2.5e-4,
                 logger=lambda *a: messages.append(a[-1].decode()), debug_logging=False)
loaded = sorted(str(getattr(m, "__file__", "")).rsplit("/", 1)[-1] for k, m in sys.modules.items()
                if k.startswith("qcfmu_") and k.endswith((".core.plant", ".core.mixer")))
print(json.dumps({"rows": r.tobytes().hex(), "loaded": loaded,
                  "notices": [m for m in messages if "compiled laws" in m]}))
"""


@pytest.mark.parametrize("how", ["removed", "unloadable", "another Python"])
def test_an_fmu_whose_compiled_modules_cannot_load_runs_the_py_with_the_same_numbers(fmu_paths, tmp_path, how):
    changes = {"removed": lambda name, data: None,
               "unloadable": lambda name, data: (name, b"\x7fELF not a library"),
               "another Python": lambda name, data: (name.replace(SUFFIX, ".cpython-399-x86_64-linux-gnu.so"), data)}
    plant = _rewritten(fmu_paths["QuadrotorPlant"], tmp_path / "QuadrotorPlant.fmu", changes[how])
    code = FALLBACK.replace("sys.argv[1]", repr(str(plant)))
    original = json.loads(_python(FALLBACK.replace("sys.argv[1]", repr(str(fmu_paths["QuadrotorPlant"]))), True))
    fallback = json.loads(_python(code, True))
    assert original["loaded"] == ["mixer" + SUFFIX, "plant" + SUFFIX] and original["notices"] == []
    assert fallback["loaded"] == ["mixer.py", "plant.py"]
    assert fallback["rows"] == original["rows"]
    if how == "removed":
        assert fallback["notices"] == []  # an FMU without compiled modules is a pure-Python FMU
    else:
        assert len(fallback["notices"]) == 1, fallback["notices"]  # once, though every compiled module gave way
        said = fallback["notices"][0]
        assert "running the .py modules instead (the same numbers, slower)" in said
        assert ("cannot load" in said) if how == "unloadable" else ("is not for this Python" in said), said


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["QuadrotorPlant", "IsmcAttitudeController", "SensorModel"])
def test_a_state_saved_by_a_compiled_fmu_restores_into_its_pure_twin_and_back(fmu_paths, fmu3_paths, pure_fmus,
                                                                             tmp_path, version, name):
    from .test_fmu_state import T1_STEPS, T2_STEPS, Driven

    compiled = (fmu_paths if version == 2 else fmu3_paths)[name]
    models = {"compiled": FmuModel.load(compiled, tmp_path / "compiled"),
              "pure": FmuModel.load(pure_fmus[version, name], tmp_path / "pure")}
    assert models["compiled"].md.guid == models["pure"].md.guid  # the same model
    for source_kind, target_kind in (("compiled", "pure"), ("pure", "compiled")):
        source, reference = Driven(models[source_kind], "source"), Driven(models[target_kind], "reference")
        for k in range(T1_STEPS):
            assert source.step(k) == reference.step(k)
        state = source.fmu.getFMUstate()
        data = source.fmu.serializeFMUstate(state)
        source.fmu.freeFMUstate(state)
        target = Driven(models[target_kind], "target")  # a fresh instance of the other twin, at t = 0
        restored = target.fmu.deSerializeFMUstate(data)
        target.fmu.setFMUstate(restored)
        target.fmu.freeFMUstate(restored)
        again = target.fmu.getFMUstate()
        assert target.fmu.serializeFMUstate(again) == data  # the same state, byte for byte
        target.fmu.freeFMUstate(again)
        for k in range(T1_STEPS, T2_STEPS):  # and it goes on as the source does, bit for bit
            expected = np.array(source.step(k))
            assert np.array(target.step(k)).tobytes() == expected.tobytes()
            assert np.array(reference.step(k)).tobytes() == expected.tobytes()
        for driven in (source, reference, target):
            driven.inst.terminate()
            driven.inst.free()


def _module(relative: str, kind: str):
    """fmus/<relative>.py as this checkout runs it (compiled, after `quadcosim build`) or as its .py."""
    if kind == "compiled":
        module = importlib.import_module("fmus." + relative.replace("/", "."))
        assert module.__file__.endswith(SUFFIX)
        return module
    spec = importlib.util.spec_from_file_location(relative.replace("/", "_") + "_as_py", REPO / "fmus" / f"{relative}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("kind", ["compiled", "py"])
def test_the_noise_draw_is_the_standard_librarys_normalvariate_bit_for_bit(built, kind):
    """The sensors' and gusts' N(0, 1) draw: 100 000 values from each of several seeds, and the generator's state
    after them, against random.Random.normalvariate(0.0, 1.0) of the running Python."""
    standard_normal = _module("core/normal", kind).standard_normal
    for seed in (1, 2024, "quadcosim-sensor/1/p/noise", "quadcosim-gust/7/Fx"):
        ours, stdlib = random.Random(seed), random.Random(seed)
        drawn = np.array([standard_normal(ours) for _ in range(100_000)])
        expected = np.array([stdlib.normalvariate(0.0, 1.0) for _ in range(100_000)])
        assert drawn.tobytes() == expected.tobytes(), seed
        assert ours.getstate() == stdlib.getstate(), seed  # the same number of draws of random()
        assert abs(drawn.mean()) < 0.02 and drawn.std() == pytest.approx(1.0, abs=0.01)

    class Scripted:
        """random() from a list, to reach the rejections and the errors (0.5 gives z = 0)."""

        def __init__(self, values):
            self.values = list(values)

        def random(self):
            return self.values.pop(0)

    for values in ([0.5, 0.25], [0.999, 0.999, 0.4, 0.7], [1e-300, 0.5, 0.45, 0.2]):  # accepted, rejected first
        ours, stdlib = Scripted(values), Scripted(values)
        assert standard_normal(ours).hex() == random.Random.normalvariate(stdlib, 0.0, 1.0).hex()
        assert ours.values == stdlib.values == []
    for draw in (standard_normal, lambda rng: random.Random.normalvariate(rng, 0.0, 1.0)):
        with pytest.raises(ZeroDivisionError, match="float division"):  # u2 = 0 (law_compiler.py: the message)
            draw(Scripted([0.3, 1.0]))
        with pytest.raises(ValueError, match="math domain error"):  # u2 < 0: log's domain
            draw(Scripted([0.3, 2.0]))


SPECIAL = """
import json, math
from fmus.core import ismc, motor, plant, position, reference, switching
inf, nan = math.inf, math.nan
cases = {
    "wrap_angle(inf)": lambda: ismc.wrap_angle(inf),
    "wrap_angle(nan)": lambda: ismc.wrap_angle(nan),
    "wrap_angle(7.5)": lambda: ismc.wrap_angle(7.5),
    "wrap_angle(-pi)": lambda: ismc.wrap_angle(-math.pi),
    "euler_rates_from_body(inf)": lambda: plant.euler_rates_from_body(inf, 0.1, 0.0, 0.0, 0.0),
    "euler_rates_from_body(nan)": lambda: plant.euler_rates_from_body(nan, 0.1, 0.2, 0.3, 0.4),
    "advance(inf)": lambda: plant.advance((0.0,) * 6 + (inf,) + (0.0,) * 5, 1e-3, plant.Forcing(6.0, 0, 0, 0, 0),
                                          plant.plant_model(__import__("fmus.core.parameters").core.parameters
                                                            .QuadrotorParameters()), 1e-4),
    "sat(1, 0)": lambda: switching.sat(1.0, 0.0),
    "tanh(inf)": lambda: switching.tanh(inf, 1.0),
    "erf(nan)": lambda: switching.erf(nan, 1.0),
    "quasi(-0.0)": lambda: switching.quasi(-0.0, 0.01),
    "sign(nan)": lambda: switching.sign(nan),
    "inversion(nan)": lambda: position.guarded_inversion(nan, 0.0, 0.0, 0.0, 0.65, 9.81, 0.6),
    "inversion(inf)": lambda: position.guarded_inversion(inf, 1.0, -20.0, 0.3, 0.65, 9.81, 0.6),
    "inversion(-0)": lambda: position.guarded_inversion(-0.0, -0.0, -9.81, -0.0, 0.65, 9.81, 0.6, False),
    "exp square integral(overflow)": lambda: motor._exponential_square_integral(1.0, 1.0, 1e-3, -1.0),
    "smoothstep4(0.3)": lambda: reference.smoothstep4(0.3),
    "helix(inf)": lambda: reference.helix(inf),
}
out = {}
for name, case in cases.items():
    try:
        value = case()
        out[name] = ["value", repr(value), [v.hex() for v in value] if isinstance(value, tuple)
                     and all(isinstance(v, float) for v in value) else None]
    except Exception as error:
        out[name] = [type(error).__name__, str(error)]
print(json.dumps(out, sort_keys=True))
"""


def test_the_compiled_laws_raise_what_python_raises_on_special_values(built):
    compiled, pure = (json.loads(_python(SPECIAL, flag)) for flag in (True, False))
    # the one difference, in a message: Cython's ZeroDivisionError says "float division" (law_compiler.py)
    assert compiled.pop("sat(1, 0)") == ["ZeroDivisionError", "float division"]
    assert pure.pop("sat(1, 0)") == ["ZeroDivisionError", "float division by zero"]
    assert compiled == pure
    assert compiled["wrap_angle(inf)"][0] == "ValueError" and compiled["euler_rates_from_body(inf)"][0] == "ValueError"
    assert compiled["exp square integral(overflow)"][0] == "OverflowError"


def test_the_checkout_uses_the_compiled_modules_of_its_current_sources(built):
    import fmus.core.ismc
    import fmus.core.plant

    assert fmus.core.ismc.__file__.endswith(SUFFIX) and fmus.core.plant.__file__.endswith(SUFFIX)
    key = compiled_modules.source_key(Path(fmus.__file__).parent)
    assert Path(fmus.core.ismc.__file__).is_relative_to(compiled_modules.cache_root() / key)
    assert "compiled laws: from" in compiled_modules.describe()


def test_without_compiled_laws_the_checkout_runs_the_py_and_says_so_once(tmp_path):
    """A machine where nothing was compiled (no compiler, no `quadcosim build`): the .py modules, one log line."""
    code = ("import logging, sys\n"
            "logging.basicConfig(level=logging.INFO, stream=sys.stdout, format='%(name)s: %(message)s')\n"
            "from fmus.core import closed_loop, plant\n"
            "from fmus.fmi import compiled_modules\n"
            "rows = sum(1 for _ in closed_loop.run(closed_loop.LoopConfig(), 0.01))\n"
            "print(plant.__file__.rsplit('/', 1)[-1], rows)\n"
            "print(compiled_modules.describe())\n")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "empty-cache")}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    said = [line for line in lines if line.startswith("fmus.fmi.compiled_modules: compiled laws:")]
    assert len(said) == 1 and "none for these sources" in said[0] and "`quadcosim build` compiles them" in said[0]
    assert "plant.py 11" in lines and lines[-1] == said[0].split(": ", 1)[1]


def test_an_fmu_runs_its_own_compiled_modules_in_a_host_whose_fmus_package_is_pure(fmu_paths, pure_fmus, tmp_path):
    """Nothing in an FMU's compiled modules reaches for this package's modules by name (a cimport would): in a
    process where `fmus` runs its .py (nothing in its cache) the ISMC FMU still runs compiled, silently, and as
    its pure twin does."""
    code = ("import json, sys\n"
            "from fmpy import simulate_fmu\n"
            "import fmus.core.ismc\n"
            "messages = []\n"
            "rows = [simulate_fmu(p, stop_time=0.5, output_interval=1e-3, logger=lambda *a: messages.append(a[-1]))"
            ".tobytes().hex() for p in sys.argv[1:]]\n"
            "loaded = sorted(str(getattr(m, '__file__', '')).rsplit('/', 1)[-1] for k, m in sys.modules.items()\n"
            "                if k.startswith('qcfmu_') and k.endswith('.core.ismc'))\n"
            "print(json.dumps({'rows': rows, 'loaded': loaded, 'host': fmus.core.ismc.__file__.rsplit('/', 1)[-1],\n"
            "                  'notices': [m.decode() for m in messages if b'compiled laws' in m]}))\n")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "empty-cache")}
    done = subprocess.run([sys.executable, "-c", code, str(fmu_paths["IsmcAttitudeController"]),
                           str(pure_fmus[2, "IsmcAttitudeController"])], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout)
    assert out["host"] == "ismc.py" and out["loaded"] == ["ismc" + SUFFIX, "ismc.py"] and out["notices"] == []
    assert out["rows"][0] == out["rows"][1]


@pytest.mark.parametrize("kind", ["compiled", "py"])
def test_the_blocks_bulk_store_does_what_a_dictionary_update_does(built, kind):
    """fmus/fmi/assign.py, the store on every block's step path (set_real, write): from a list, a tuple and a
    NamedTuple, names as a tuple or a list, the same dictionary as dict.update(zip(...)), the same value objects;
    values shorter than the names are refused."""
    assign = _module("fmi/assign", kind).assign
    names = tuple(f"v{i}" for i in range(9))
    for values in ([0.5 * i for i in range(9)], tuple(-0.0 - i for i in range(9)),
                   IsmcOutputs(*(float(i) ** 0.5 for i in range(9)))):
        for keys in (names, list(names)):
            ours, theirs = {"other": 1, "v3": None}, {"other": 1, "v3": None}
            assign(ours, keys, values)
            theirs.update(zip(keys, values))
            assert list(ours) == list(theirs) and all(ours[k] is theirs[k] for k in theirs)
    with pytest.raises(IndexError):
        assign({}, names, [1.0] * 8)
