"""The files of ssp/: the default system (Fig. 3), its variants and parameter sets, made from the blocks'
declarations. ssp/ holds what this writes (`python -m orchestrator.project` rewrites it; a test keeps it so)
and is plain data from then on: edit the files, or copy one to make a variant."""

from __future__ import annotations

from pathlib import Path

from fmus.blocks import block_class

from .writers import ComponentSpec, parameter_set, system_structure
from . import FMU_FOLDERS
from .realistic import realistic_files
from .wiring import FIG3_CONNECTIONS, WIND_CONNECTIONS


def _inputs_of(connections, component: str) -> tuple[str, ...]:
    return tuple(ec for _, _, ee, ec in connections if ee == component)


def project_files() -> dict[str, bytes]:
    """ssp/ path -> content of the default system, its parameter sets and its variants."""
    plant, ismc, pd, ref, pid, wind = (block_class(n) for n in ("QuadrotorPlant", "IsmcAttitudeController",
                                                                "PdPositionController", "ReferenceTrajectory",
                                                                "PidAttitudeController", "WindDisturbance"))
    files = {
        "parameters/Plant.ssv": parameter_set("Plant", plant.VARIABLES, description="Table 1 (model §2)"),
        "parameters/AttitudeController.ssv": parameter_set("AttitudeController", ismc.VARIABLES,
                                                           description="Table 2 (model §2, §7, §8)"),
        "parameters/PositionController.ssv": parameter_set("PositionController", pd.VARIABLES,
                                                           description="Table 3 (model §2, §8)"),
        "parameters/Reference.ssv": parameter_set("Reference", ref.VARIABLES, description="model §10 helix"),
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
    files.update(realistic_files())  # model §20: Realistic.ssd, its variants and parameter sets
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
