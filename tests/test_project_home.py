"""Where the systems and the FMUs are (orchestrator.project): a checkout's ssp/ and build/, or a home folder
holding a copy of the packaged systems next to the FMUs built there; systems and sweeps by name; `quadcosim
init`; the version defined once. The installed wheel itself is checked in test_packaging.py."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import fmus
from orchestrator import project, simulate
from orchestrator.errors import InputError
from orchestrator.ssp.model import NS

from .conftest import FMU_NAMES, REPO
from .helpers import Sandbox

SHIPPED = sorted(p.relative_to(REPO / "ssp").as_posix() for p in (REPO / "ssp").rglob("*")
                 if p.suffix in (".ssd", ".ssv", ".toml"))


def _sources(ssd: Path) -> dict[str, str]:
    root = etree.parse(str(ssd)).getroot()
    return {c.get("name"): c.get("source") for c in root.iter(f"{{{NS['ssd']}}}Component")}


def test_a_checkout_is_its_own_home_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert project.project_home() == project.CHECKOUT == REPO
    assert project.default_system() == REPO / "ssp" / "SystemStructure.ssd"
    assert project.fmu_folder() == REPO / "build" / "fmus"
    assert [rel for rel, _ in project._packaged_items(project.packaged_files())] == SHIPPED
    other = tmp_path / "clone"  # a folder holding ssp/SystemStructure.ssd is a checkout too
    (other / "ssp").mkdir(parents=True)
    (other / "ssp" / "SystemStructure.ssd").write_bytes((REPO / "ssp" / "SystemStructure.ssd").read_bytes())
    monkeypatch.chdir(other)
    assert project.project_home() == other and project.default_system() == other / "ssp" / "SystemStructure.ssd"


def test_a_named_home_holds_a_copy_of_the_packaged_systems_kept_up_to_date(tmp_path, monkeypatch):
    home = tmp_path / "home"
    monkeypatch.setenv(project.HOME_VARIABLE, str(home))
    ssd = project.default_system()
    assert ssd == home / "ssp" / "SystemStructure.ssd" and project.fmu_folder() == home / "build" / "fmus"
    for rel in SHIPPED:
        assert (home / "ssp" / rel).read_bytes() == (REPO / "ssp" / rel).read_bytes(), rel
    for name, source in _sources(ssd).items():  # every engine resolves the same relative sources to home/build/fmus
        assert (ssd.parent / source).resolve().parent == project.fmu_folder(), (name, source)
    plant = home / "ssp" / "parameters" / "Plant.ssv"
    plant.write_text("edited")  # a stale or edited copy is replaced; a file of the user's own is left alone
    (home / "ssp" / "mine.ssd").write_text("mine")
    project.systems_folder()
    assert plant.read_bytes() == (REPO / "ssp" / "parameters" / "Plant.ssv").read_bytes()
    assert (home / "ssp" / "mine.ssd").read_text() == "mine"
    assert not list(home.rglob("*.part"))


def test_a_home_pointing_at_the_checkout_is_not_rewritten(tmp_path, monkeypatch):
    monkeypatch.setenv(project.HOME_VARIABLE, str(REPO))
    assert project._home() == (REPO, False)
    assert project.default_system() == REPO / "ssp" / "SystemStructure.ssd"


def test_a_run_without_built_fmus_names_the_command_that_builds_them(tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", "--stop-time", "0.1", "--quiet", env={project.HOME_VARIABLE: str(box.out / "home")})
    assert done.code == 2 and "FMU not found (run `quadcosim build`" in done.err, done.text[-2000:]
    assert str(box.out / "home" / "build" / "fmus" / "QuadrotorPlant.fmu") in done.err.replace("ssp/../", "")
    assert "Traceback" not in done.text and done.leftovers == []


def test_build_into_a_named_home_then_fly_there_as_in_the_checkout(built, tmp_path):
    """The FMUs built into a home are the checkout's byte for byte, and the home's default system flies the
    same numbers as the checkout's."""
    box = Sandbox(tmp_path)
    env = {project.HOME_VARIABLE: str(box.out / "home")}
    done = box.run("build", env=env)
    assert done.code == 0, done.text[-2000:]
    fmus_dir = box.out / "home" / "build" / "fmus"
    for name in FMU_NAMES:
        assert (fmus_dir / f"{name}.fmu").read_bytes() == (built / "fmus" / f"{name}.fmu").read_bytes(), name
    assert (box.out / "home" / "build" / "quadrotor.ssp").read_bytes() == (built / "quadrotor.ssp").read_bytes()
    home_run = box.run("run", "--stop-time", "0.5", "--quiet", "--no-plots", "--out", "out/home-run", env=env)
    repo_run = box.run("run", "--stop-time", "0.5", "--quiet", "--no-plots", "--out", "out/repo-run")
    assert home_run.code == 0 and repo_run.code == 0, home_run.text[-2000:] + repo_run.text[-2000:]
    assert str(box.out / "home" / "ssp" / "SystemStructure.ssd") in home_run.out
    csv = (box.out / "home-run" / "results.csv").read_text()
    assert csv == (box.out / "repo-run" / "results.csv").read_text() and len(csv.splitlines()) == 502
    for done in (home_run, repo_run):
        assert done.leftovers == [] and all(p.startswith("cwd/out/") for p in done.written)


def test_systems_and_sweeps_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert project.system_path("PidAttitude") == REPO / "ssp" / "PidAttitude.ssd"
    assert project.sweep_path("quick") == REPO / "ssp" / "sweeps" / "quick.toml"
    assert project.system_path("ssp/Nothing.ssd") == Path("ssp/Nothing.ssd")  # a path stays a path
    (tmp_path / "quick").write_text("")  # a file of that name wins
    assert project.sweep_path("quick") == Path("quick")
    with pytest.raises(InputError, match=r'no system of that name \(did you mean "Wind"\?\).*PidAttitude, .*'
                                         r'SystemStructure, .*Wind\)'):
        project.system_path("Wnd")


def test_the_verbs_take_names(built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    done = box.main("run", "PidAttitude", "--stop-time", "0.2", "--quiet", "--no-plots", "--out", "out/pid",
                    capsys=capsys, monkeypatch=monkeypatch)
    assert done.code == 0 and done.out.startswith(f"{REPO / 'ssp' / 'PidAttitude.ssd'}: 201 rows"), done.text
    box.main("run", "Wnd", "--out", "out/x", capsys=capsys, monkeypatch=monkeypatch).refused(
        2, 'quadcosim: error: Wnd: no such file, and no system of that name (did you mean "Wind"?)')
    done = box.main("validate", "Wind", "Wnd", capsys=capsys, monkeypatch=monkeypatch)
    assert done.code == 2 and done.out.startswith("Wind: no problems found\n"), done.text
    assert "Wnd: 1 problem\n  - Wnd: no such file, and no system of that name" in done.out, done.text
    box.main("sweep", "quik", capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f'quadcosim: error: quik: no such file, and no sweep of that name (did you mean "quick"?) (the sweeps in '
           f'{REPO / "ssp" / "sweeps"}: boundary_layer, quick, robustness)')
    done = box.main("sweep", "quick", "--list", capsys=capsys, monkeypatch=monkeypatch)
    assert done.code == 0 and done.out.rstrip().endswith("6 cases"), done.text


def test_init_copies_the_systems_to_edit_and_the_copies_fly_the_same(built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    done = box.main("init", "out/mine", capsys=capsys, monkeypatch=monkeypatch)
    assert done.code == 0, done.text
    mine = box.out / "mine"
    assert sorted(p.relative_to(mine).as_posix() for p in mine.rglob("*") if p.is_file()) == SHIPPED
    assert done.leftovers == [] and all(p.startswith("cwd/out/mine/") for p in done.written)
    for ssd in mine.glob("*.ssd"):  # the components are the built FMUs, by absolute path; the rest is the copy's own
        original = _sources(REPO / "ssp" / ssd.name)
        assert _sources(ssd) == {n: str((REPO / "ssp" / s).resolve()) for n, s in original.items()}, ssd.name
        assert re.sub(r'source="[^"]*\.fmu"', "", ssd.read_text()) == re.sub(
            r'source="[^"]*\.fmu"', "", (REPO / "ssp" / ssd.name).read_text()), ssd.name
    for rel in SHIPPED:
        if not rel.endswith(".ssd"):
            assert (mine / rel).read_bytes() == (REPO / "ssp" / rel).read_bytes(), rel

    again = box.main("init", "out/mine", capsys=capsys, monkeypatch=monkeypatch)
    top = sorted(rel for rel in SHIPPED if "/" not in rel)[:3]  # the first files, in the order they are written
    again.refused(2, f"quadcosim: error: out/mine: {len(SHIPPED)} of the files to write exist already "
                     f"({', '.join(top)}, ...): choose an empty folder, or add --force to replace them")
    assert again.written == []
    assert box.main("init", "out/mine", "--force", capsys=capsys, monkeypatch=monkeypatch).code == 0

    monkeypatch.chdir(tmp_path)  # the copies fly from anywhere, with the checkout's numbers
    copy = simulate(mine / "SystemStructure.ssd", stop_time=1.0).data
    original = simulate(None, stop_time=1.0).data
    assert copy.keys() == original.keys() and all(np.array_equal(copy[k], original[k]) for k in copy)

    plant = mine / "parameters" / "Plant.ssv"  # swap a value in the copy: the plant is heavier than the PD assumes
    plant.write_text(plant.read_text().replace('<ssv:Real value="0.65" unit="kg"/>', '<ssv:Real value="0.78" unit="kg"/>'))
    heavy = simulate(mine / "SystemStructure.ssd", stop_time=1.0).data
    sag = lambda r: float(np.mean(r["Plant.z"] - r["Reference.z_d"]))  # noqa: E731
    assert sag(heavy) < sag(original) - 1e-4, (sag(heavy), sag(original))  # 20 % too little thrust: it sags
    assert (REPO / "ssp" / "parameters" / "Plant.ssv").read_text().count('value="0.65" unit="kg"') == 1


def test_the_version_is_defined_once(built, tmp_path):
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "fmus.__version__"}
    assert importlib.metadata.version("quadcosim") == fmus.__version__
    literals = [p for p in [*REPO.glob("*.py"), *REPO.glob("*/**/*.py")] if ".venv" not in p.parts
                and "build" not in p.parts and re.search(r"^__version__\s*=", p.read_text(encoding="utf-8"), re.M)]
    assert literals == [REPO / "fmus" / "__init__.py"], literals
    with zipfile.ZipFile(built / "fmus" / "QuadrotorPlant.fmu") as fmu:
        description = etree.fromstring(fmu.read("modelDescription.xml"))
    assert description.get("version") == fmus.__version__
    done = Sandbox(tmp_path).run("--version")
    assert done.code == 0 and done.out.strip() == f"quadcosim {fmus.__version__}"
