"""The block kit (fmus.kit, `quadcosim block new|build`, docs/own-block.md): a user's block file and its own
modules become FMI 2.0 and 3.0 FMUs like ours, the templates build and run with our interfaces, and a mistake is
named by file and line at build time."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.blocks import block_class
from fmus.core.parameters import QuadrotorParameters
from fmus.user_blocks import INTERFACES, build_user_block
from orchestrator.cli import main

KP, KD, KI = 81.0, 18.0, 50.0  # 1/s2, 1/s, 1/s3: the test block's gains, in its own module

USER_FILES = {
    "roll_pd.py": '''"""A roll PD block whose gains and law live in the user's own modules."""
from fmus.kit import SampledBlock, input, output, parameter
from fmus.core.parameters import QuadrotorParameters
import roll_law
from gains import KD, KI, KP

_P = QuadrotorParameters()


class RollPd(SampledBlock):
    """Roll PID: u2 = Ix (kP e + kI int(e) - kD phi_dot), e = phi_d - phi; the integral is its state."""

    OUTPUT_NAMES = ("u2",)
    VARIABLES = (
        parameter("kP", KP, "1/s2", "proportional gain"),
        parameter("kD", KD, "1/s", "derivative gain"),
        parameter("kI", KI, "1/s3", "integral gain"),
        parameter("Tc", 1e-3, "s", "sample period"),
        input("phi", 0.02, "rad", "measured roll angle"),
        input("phi_dot", -0.1, "rad/s", "measured roll rate"),
        input("phi_d", 0.1, "rad", "desired roll angle"),
        output("u2", "N.m", "commanded roll torque", ("phi", "phi_dot", "phi_d"), "discrete"),
    )

    def initial_state(self):
        return 0.0

    def sample(self, integral):
        error = self.phi_d - self.phi
        u2 = roll_law.torque(_P.Ix, self.kP, self.kD, error, self.phi_dot) + _P.Ix * self.kI * integral
        return (u2,), integral + self.Tc * error
''',
    "roll_law.py": '''def torque(inertia, kp, kd, error, rate):
    return inertia * (kp * error - kd * rate)
''',
    "gains.py": "KP = 81.0\nKD = 18.0\nKI = 50.0\n",
    "unrelated.py": "raise RuntimeError('not imported by the block: not bundled')\n",
}


def _write(folder: Path, files: dict[str, str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def test_a_users_block_with_its_own_modules_builds_both_fmi_versions_and_computes_its_law(tmp_path):
    src = _write(tmp_path / "src", USER_FILES)
    fmu2, fmu3 = build_user_block(src / "roll_pd.py", tmp_path / "out")
    assert fmu2 == tmp_path / "out" / "fmus" / "RollPd.fmu" and fmu3 == tmp_path / "out" / "fmus3" / "RollPd.fmu"
    ix, error = QuadrotorParameters().Ix, 0.1 - 0.02
    samples = np.arange(6)  # u2 at t = k Tc: the PD part, plus the integral of k samples of the error
    expected = ix * (KP * error - KD * -0.1 + KI * samples * 1e-3 * error)
    for fmu in (fmu2, fmu3):
        assert validate_fmu(str(fmu)) == []
        names = zipfile.ZipFile(fmu).namelist()
        user = sorted(n.rsplit("/user/", 1)[1] for n in names if "/user/" in n)
        assert user == ["__init__.py", "gains.py", "roll_law.py", "roll_pd.py"]  # exactly what it imports
        assert any(n.endswith("/core/parameters.py") for n in names) and "documentation/index.html" in names
        md = read_model_description(str(fmu))
        units = {v.name: v.unit or (v.declaredType.unit if v.declaredType else None) for v in md.modelVariables}
        assert units["u2"] == "N.m" and units["kP"] == "1/s2"
        result = simulate_fmu(str(fmu), stop_time=0.005, output_interval=1e-3, output=["u2"])
        assert result["u2"] == pytest.approx(expected, rel=1e-12)  # the law of the user's modules, sampled
        result = simulate_fmu(str(fmu), stop_time=0.005, output_interval=1e-3, output=["u2"],
                              start_values={"kP": 2 * KP, "phi": 0.1})
        assert result["u2"] == pytest.approx(np.full(6, ix * KD * 0.1), rel=1e-12)  # no error, no integral


def test_a_users_block_saves_and_restores_its_state(tmp_path):
    """The integral (the block's own state) and the sampling are in the FMU state: a state taken between samples
    and set again replays the run bit for bit, FMI 2.0 and 3.0."""
    from orchestrator.engine.fmu import FmuModel

    from .test_fmu_state import T1_STEPS, T2_STEPS, Driven

    src = _write(tmp_path / "src", USER_FILES)
    for fmu in build_user_block(src / "roll_pd.py", tmp_path / "out"):
        driven = Driven(FmuModel.load(fmu, tmp_path / fmu.parent.name), "a")
        try:
            driven.run(0, T1_STEPS)
            state = driven.fmu.getFMUstate()
            first = driven.run(T1_STEPS, T2_STEPS)
            driven.fmu.setFMUstate(state)
            again = driven.run(T1_STEPS, T2_STEPS)
        finally:
            driven.close()
        assert again == first and first[0] != first[-1]  # replayed exactly, and the output did evolve


def test_the_kit_tooling_names_the_package_the_builder_renames():
    from fmus.fmi import build
    from fmus.user_blocks import PACKAGE_NAME

    assert PACKAGE_NAME == build.PACKAGE_NAME  # the tooling does not import the builder until it builds


def test_a_users_build_is_byte_reproducible(tmp_path):
    src = _write(tmp_path / "src", USER_FILES)
    first = [p.read_bytes() for p in build_user_block(src / "roll_pd.py", tmp_path / "a")]
    second = [p.read_bytes() for p in build_user_block(src / "roll_pd.py", tmp_path / "b")]
    assert first == second
    (src / "gains.py").write_text("KP = 64.0\nKD = 16.0\nKI = 50.0\n")  # a change in a bundled module makes another FMU
    third = [p.read_bytes() for p in build_user_block(src / "roll_pd.py", tmp_path / "c")]
    assert third[0] != first[0]


@pytest.mark.parametrize("interface", INTERFACES)
def test_each_interfaces_template_builds_and_runs_with_that_interface(tmp_path, capsys, interface):
    reference = block_class(INTERFACES[interface][0])
    file = tmp_path / "mine.py"
    assert main(["block", "new", "Mine", "--interface", interface, "--out", str(file)]) == 0
    assert main(["block", "build", str(file), "--out", str(tmp_path / "out")]) == 0, capsys.readouterr().err
    fmu = tmp_path / "out" / "fmus" / "Mine.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    own = {v.name: (v.causality, v.unit) for v in md.modelVariables if v.causality in ("input", "output")}
    theirs = {v.name: (v.causality, v.unit if v.type == "Real" else None) for v in reference.VARIABLES
              if v.causality in ("input", "output")}
    assert own == theirs  # the interface of docs/blocks.md: names, kinds, units
    outputs = [n for n, (c, _) in own.items() if c == "output"]
    result = simulate_fmu(str(fmu), stop_time=0.003, output_interval=1e-3, output=outputs)
    assert all((result[n] == 0.0).all() for n in outputs)  # the template's law: zeros, until you write yours


BAD = {
    "missing unit": ('        parameter("kD", KD, "1/s", "derivative gain"),\n',
                     '        parameter("kD", KD, "derivative gain"),\n',
                     "TypeError", "is the unit missing?"),
    "unknown unit": ('parameter("kD", KD, "1/s", ', 'parameter("kD", KD, "1/sec", ', "unit '1/sec'", "UNITS"),
    "unknown dependency": ('("phi", "phi_dot", "phi_d")', '("phi", "phi_dott", "phi_d")',
                           "output 'u2' depends on 'phi_dott', which is not an input of RollPd", "phi_dot"),
    "syntax error": ("    def sample(self, integral):\n", "    def sample(self, integral)\n", "syntax error", ""),
}


@pytest.mark.parametrize("case", BAD, ids=lambda c: c.replace(" ", "-"))
def test_a_mistake_in_a_users_block_is_named_by_file_and_line(tmp_path, capsys, case):
    old, new, *fragments = BAD[case]
    assert old in USER_FILES["roll_pd.py"]
    text = USER_FILES["roll_pd.py"].replace(old, new, 1)
    src = _write(tmp_path / "src", {**USER_FILES, "roll_pd.py": text})
    line = 1 + text[:text.index(new)].count("\n") + new[: len(new.rstrip())].count("\n")
    assert main(["block", "build", str(src / "roll_pd.py"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"quadcosim: error: {src / 'roll_pd.py'}:{line}: " in err, err
    for fragment in fragments:
        assert fragment in err, err
    assert not (tmp_path / "out").exists()


def test_a_mistake_in_a_users_own_module_names_that_module(tmp_path, capsys):
    src = _write(tmp_path / "src", {**USER_FILES, "roll_law.py": "def torque(inertia, kp, kd, error, rate):\n"
                                                                  "    return inertia * (kp * error - kd * rate\n"})
    assert main(["block", "build", str(src / "roll_pd.py"), "--out", str(tmp_path / "out")]) == 2
    assert f"{src / 'roll_law.py'}:2: syntax error" in capsys.readouterr().err
