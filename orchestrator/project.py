"""This project's knowledge, in one place: the default system, the flight limits, the sample-period
convention of our discrete blocks, and the paper's Fig. 3 wiring from which ssp/ is generated.

The generic layers (orchestrator.ssp, orchestrator.engine, orchestrator.adapters) know nothing of this;
the API, the studies and the CLI pass these defaults to them.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from fmus.blocks import block_class
from fmus.core.switching import code_of

from .engine.settings import RunSettings
from .ssp.writer import ComponentSpec, parameter_set, system_structure

#: the folder of the repository (a checkout) this package lives in
CHECKOUT = Path(__file__).resolve().parents[1]
DEFAULT_SSD = Path("ssp") / "SystemStructure.ssd"

#: Flight limits checked on any component output of these names (a diverging flight stops the run).
DEFAULT_LIMITS: dict[str, tuple[float, float]] = {
    "*.phi": (-math.pi / 2, math.pi / 2),
    "*.theta": (-math.pi / 2, math.pi / 2),
    "*.x": (-1e3, 1e3),
    "*.y": (-1e3, 1e3),
    "*.z": (-1e3, 1e3),
}

#: where `quadcosim build` writes each FMI version's FMUs (under its --out-dir, build/ by default)
FMU_FOLDERS = {2: "fmus", 3: "fmus3"}

#: the whole default loop as one FMU (`quadcosim build --container`), FMI 2.0 and FMI 3.0
CONTAINER_FMU = "QuadrotorClosedLoop.fmu"
CONTAINER_FMU3 = "QuadrotorClosedLoop3.fmu"
#: Fig. 3 on the FMI 3.0 FMUs (ssp/, beside the default system)
FMI3_SYSTEM = "SystemStructure-fmi3.ssd"
#: that system packed with the FMI 3.0 FMUs by `quadcosim build` (under its --out-dir)
FMI3_ARCHIVE = "quadrotor-fmi3.ssp"

#: our sampled blocks' sample period: a Real parameter `Tc` in seconds (the step must divide it)
SAMPLE_PERIOD_PARAMETER = "Tc"


def named_value(variable: str, value: object) -> object:
    """The value of a variable that our blocks let users give by name: `switching` ('sat' -> its code).

    Raises: ValueError for an unknown name."""
    if variable == "switching" and isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return code_of(value)  # a name (or an unknown one: the error lists the choices)
    return value


def project_root() -> Path:
    """The folder holding ssp/: the current folder when it has one, else the source checkout."""
    cwd = Path.cwd()
    if (cwd / DEFAULT_SSD).exists():
        return cwd
    if (CHECKOUT / DEFAULT_SSD).exists():
        return CHECKOUT
    return cwd


def default_system() -> Path:
    """The default system, ssp/SystemStructure.ssd (the paper's Fig. 3)."""
    return project_root() / DEFAULT_SSD


def run_settings(*, limits: dict[str, tuple[float, float]] | None = None, **settings) -> RunSettings:
    """RunSettings with this project's defaults: DEFAULT_LIMITS when `limits` is None ({} = none), and the
    `Tc` sample-period convention. Other keywords are RunSettings' own."""
    return RunSettings(limits=DEFAULT_LIMITS if limits is None else limits,
                       sample_period_parameter=SAMPLE_PERIOD_PARAMETER, **settings)


# ---- the files of ssp/ ------------------------------------------------------------------------------
FIG3_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    *(("Reference", f"{a}_d", "PositionController", f"{a}_d") for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")),
    ("Reference", "psi_d", "PositionController", "psi_d"),
    *(("Reference", n, "AttitudeController", n) for n in ("psi_d", "psi_d_dot", "psi_d_ddot")),
    *(("Plant", n, "PositionController", n) for n in ("x", "y", "z", "vx", "vy", "vz")),
    *(("Plant", n, "AttitudeController", n) for n in ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "Omega_d")),
    ("PositionController", "phi_d", "AttitudeController", "phi_d"),
    ("PositionController", "theta_d", "AttitudeController", "theta_d"),
    ("PositionController", "u1", "Plant", "u1"),
    *(("AttitudeController", n, "Plant", n) for n in ("u2", "u3", "u4")),
)

#: the Wind component drives the plant's disturbance inputs (force in the earth frame, torque in the body frame)
WIND_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = tuple(
    ("Wind", n, "Plant", n) for n in ("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z"))


def _inputs_of(connections, component: str) -> tuple[str, ...]:
    return tuple(ec for _, _, ee, ec in connections if ee == component)


def project_files() -> dict[str, bytes]:
    """ssp/ path -> content of the default system, its parameter sets and its variants."""
    plant, ismc, pd, ref, pid, wind = (block_class(n) for n in ("QuadrotorPlant", "IsmcAttitudeController",
                                                                "PdPositionController", "ReferenceTrajectory",
                                                                "PidAttitudeController", "WindDisturbance"))
    files = {
        "parameters/Plant.ssv": parameter_set("Plant", plant.VARIABLES, description="Table 1 (SPEC §2)"),
        "parameters/AttitudeController.ssv": parameter_set("AttitudeController", ismc.VARIABLES,
                                                           description="Table 2 (SPEC §2, §7, §8)"),
        "parameters/PositionController.ssv": parameter_set("PositionController", pd.VARIABLES,
                                                           description="Table 3 (SPEC §2, §8)"),
        "parameters/Reference.ssv": parameter_set("Reference", ref.VARIABLES, description="SPEC §10 helix"),
        "parameters/PidAttitudeController.ssv": parameter_set(
            "AttitudeController", pid.VARIABLES, description="computed-torque PID, swapped in for the ISMC"),
        "parameters/Wind.ssv": parameter_set(
            "Wind", wind.VARIABLES, description="a moderate gusty wind in +x: 0.5 N mean, 0.25 N RMS gusts in x and y"),
    }

    def spec(name, block, fmu, ssv, connections, fmi_version=2):
        return ComponentSpec(name, block, f"../build/{FMU_FOLDERS[fmi_version]}/{fmu}.fmu", f"parameters/{ssv}.ssv",
                             _inputs_of(connections, name))

    def fig3(attitude_block, attitude_fmu, attitude_ssv, connections=FIG3_CONNECTIONS, fmi_version=2):
        comps = [spec("Reference", ref, "ReferenceTrajectory", "Reference", connections, fmi_version),
                 spec("PositionController", pd, "PdPositionController", "PositionController", connections,
                      fmi_version),
                 spec("AttitudeController", attitude_block, attitude_fmu, attitude_ssv, connections, fmi_version),
                 spec("Plant", plant, "QuadrotorPlant", "Plant", connections, fmi_version)]
        return comps

    files["SystemStructure.ssd"] = system_structure(
        "QuadrotorIsmcLoop", "Fig. 3: reference, PD position loop with inversion, ISMC attitude loop, quadrotor",
        fig3(ismc, "IsmcAttitudeController", "AttitudeController"), FIG3_CONNECTIONS, 30.0, 1e-3)
    files["SystemStructure-fmi3.ssd"] = system_structure(
        "QuadrotorIsmcLoopFmi3", "Fig. 3 on the FMI 3.0 FMUs of the same blocks (build/fmus3/)",
        fig3(ismc, "IsmcAttitudeController", "AttitudeController", fmi_version=3), FIG3_CONNECTIONS, 30.0, 1e-3)
    no_omega = tuple(c for c in FIG3_CONNECTIONS if c[3] != "Omega_d")  # the PID has no gyroscopic input
    with_wind = FIG3_CONNECTIONS + WIND_CONNECTIONS
    files["Wind.ssd"] = system_structure(
        "QuadrotorIsmcLoopInWind", "Fig. 3 with a wind/disturbance block driving the plant's disturbance inputs",
        [*fig3(ismc, "IsmcAttitudeController", "AttitudeController", with_wind),
         spec("Wind", wind, "WindDisturbance", "Wind", with_wind)], with_wind, 30.0, 1e-3)
    files["PidAttitude.ssd"] = system_structure(
        "QuadrotorPidLoop", "Fig. 3 with the ISMC swapped for a computed-torque PID attitude controller",
        fig3(pid, "PidAttitudeController", "PidAttitudeController", no_omega), no_omega, 30.0, 1e-3)
    return files


def write_project_files(ssp_dir: Path) -> list[Path]:
    """Write project_files() into `ssp_dir` (the repository's ssp/); returns the paths written."""
    written = []
    for rel, data in project_files().items():
        path = Path(ssp_dir) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        written.append(path)
    return written


if __name__ == "__main__":  # python -m orchestrator.project [ssp_dir]: regenerate ssp/
    for p in write_project_files(Path(sys.argv[1] if len(sys.argv) > 1 else "ssp")):
        print(p)  # noqa: T201 (a maintainer's script)
