"""The model §20 "realistic" systems and their parameter sets, for `orchestrator.project.files`.

Fig. 3 with the allocation moved into the controller (ControlAllocator, nominal coefficients), the rotors'
dynamics (MotorDynamics) between it and the plant (input_mode 1: driven by rotor speeds), sensors
(SensorModel) between the plant and the controllers, and the reference with smoothness 4. Each variant
changes one thing: motors only, sensors only, the attitude estimator, wind, coefficient mismatch, a
centre-of-gravity offset, and the attitude controller (super-twisting, bandwidth-matched PID), also in the wind
(the study compares the three controllers on the same gusts), and the LQG and INDI baselines (model §21, §22).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .writers import ComponentSpec, parameter_set, system_structure
from .wiring import FIG3_CONNECTIONS, WIND_CONNECTIONS

if TYPE_CHECKING:
    from fmus.blocks import BlockClass

Connection = tuple[str, str, str, str]

STATE = ("x", "y", "z", "vx", "vy", "vz")
ATTITUDE = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")

#: controller side of Fig. 3 (reference and the two loops' coupling), without the plant's measurements
_CONTROLLERS: tuple[Connection, ...] = tuple(
    c for c in FIG3_CONNECTIONS if c[0] != "Plant" and c[2] != "Plant")
#: the measurements straight from the plant (no sensors)
_IDEAL_MEASUREMENTS: tuple[Connection, ...] = tuple(c for c in FIG3_CONNECTIONS if c[0] == "Plant" and c[3] != "Omega_d")
#: the torques and thrust straight into the plant (no allocation, no motors: input_mode 0)
_IDEAL_ACTUATION: tuple[Connection, ...] = tuple(c for c in FIG3_CONNECTIONS if c[2] == "Plant")
OMEGA_D: Connection = ("Plant", "Omega_d", "AttitudeController", "Omega_d")

ACTUATION: tuple[Connection, ...] = (
    ("PositionController", "u1", "Allocator", "u1"),
    *(("AttitudeController", n, "Allocator", n) for n in ("u2", "u3", "u4")),
    *(("Allocator", f"Omega{i}_cmd", "Motors", f"Omega{i}_cmd") for i in range(1, 5)),
    *(("Motors", f"Omega{i}", "Plant", f"Omega{i}_in") for i in range(1, 5)),
)
SENSING: tuple[Connection, ...] = (
    *(("Plant", n, "Sensors", f"{n}_true") for n in STATE + ("phi", "theta", "psi", "p", "q", "r")),
    *(("Sensors", n, "PositionController", n) for n in STATE),
    *(("Sensors", n, "AttitudeController", n) for n in ATTITUDE),
)
ESTIMATION: tuple[Connection, ...] = (
    *(("Plant", n, "Sensors", f"{n}_true") for n in STATE + ("phi", "theta", "psi", "p", "q", "r")),
    *(("Sensors", n, "PositionController", n) for n in STATE),
    *(("Sensors", n, "Estimator", f"{n}_meas") for n in ATTITUDE),
    *(("Estimator", n, "AttitudeController", n) for n in ATTITUDE),
)

#: coefficient mismatch: what the controller believes against the plant's b = 3.13e-5, d = 7.5e-7, l = 0.23
MISMATCH = {"b": 3.13e-5 * 1.05, "d": 7.5e-7 * 0.9, "l": 0.23 * 1.02}
#: centre-of-gravity offset [m]: 3 mm to the left, 2.5x the roll torque Ix lambda1 the ISMC's switching rejects
CG_OFFSET = {"cg_y": 0.003}


def _inputs_of(connections, component: str) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for _, _, ee, ec in connections:
        if ee == component:
            seen.setdefault(ec, None)
    return tuple(seen)


def _unique(connections) -> tuple[Connection, ...]:
    return tuple(dict.fromkeys(connections))


#: the rotor-speed measurements INDI reads (model §22): Plant -> Sensors -> AttitudeController
ROTOR_SENSING: tuple[Connection, ...] = (
    *(("Plant", f"Omega{i}", "Sensors", f"Omega{i}_true") for i in range(1, 5)),
    *(("Sensors", f"Omega{i}", "AttitudeController", f"Omega{i}") for i in range(1, 5)),
)


def _starts(block: type[BlockClass]) -> dict[str, Any]:  # a float, int, bool or str by the variable's type
    return {v.name: v.start for v in block.VARIABLES}


def baseline_parameter_sets() -> dict[str, bytes]:
    """The parameter sets of the LQG and INDI baselines (model §21, §22) in the realistic loop: the LQG designed by
    `quadcosim design lqg` for the realistic blocks' defaults, INDI synchronised with the rotor-speed sensors."""
    from fmus.attitude.lqg_attitude_controller import design_description, design_for, parameter_values
    from fmus.blocks import block_class
    from fmus.core.realistic_loop import REALISTIC_OMEGA_F
    from fmus.core.sensors import REALISTIC_ROTOR_SENSORS

    sensors = block_class("SensorModel")
    sensor_values = _starts(sensors)
    design = design_for(_starts(block_class("QuadrotorPlant")), _starts(block_class("MotorDynamics")), sensor_values,
                        float(_starts(block_class("LqgAttitudeController"))["Tc"]))
    sigma, walk, delay, period = REALISTIC_ROTOR_SENSORS["rotor"]
    rotor = {"sigma_rotor": sigma, "bias_walk_rotor": walk, "delay_rotor": delay, "sample_period_rotor": period}
    sync = delay - float(sensor_values["delay_gyro"])
    return {
        "parameters/Lqg.ssv": parameter_set("AttitudeController", block_class("LqgAttitudeController").VARIABLES,
                                            parameter_values(design), description=design_description(design)),
        "parameters/Indi.ssv": parameter_set(
            "AttitudeController", block_class("IndiAttitudeController").VARIABLES,
            {"sync": sync, "omega_f": REALISTIC_OMEGA_F},
            description=f"model §22: outer law 10 rad/s, critically damped; the acceleration delayed by {sync:g} s, "
                        "as the rotor speeds lag the gyro; "
                        f"omega_f = {REALISTIC_OMEGA_F:g} rad/s as the other controllers'"),
        "parameters/Sensors-rotor.ssv": parameter_set(
            "Sensors", sensors.VARIABLES, rotor,
            description="model §15 realistic set, and the rotor speeds as an ESC reports them (model §22)"),
    }


def realistic_parameter_sets() -> dict[str, bytes]:
    """ssp/parameters/*.ssv of the realistic blocks and variants."""
    from fmus.blocks import block_class
    from fmus.core.parameters import AxisIsmcGains
    from fmus.core.pid_attitude import matched_gains
    from fmus.core.realistic_loop import REALISTIC_OMEGA_F

    plant, ref, alloc, motors, sensors, est, sta, pid = (block_class(n) for n in (
        "QuadrotorPlant", "ReferenceTrajectory", "ControlAllocator", "MotorDynamics", "SensorModel",
        "AttitudeEstimator", "SuperTwistingAttitudeController", "PidAttitudeController"))
    ismc = {v.name: v.start for v in block_class("IsmcAttitudeController").VARIABLES}
    matched = {}
    for axis in ("phi", "theta", "psi"):
        g = matched_gains(AxisIsmcGains(*(ismc[f"{k}_{axis}"] for k in ("k1", "k2", "lambda1", "lambda2"))),
                          ismc["switching"], ismc["width"])
        matched.update({f"kP_{axis}": g.kP, f"kD_{axis}": g.kD, f"kI_{axis}": g.kI})
    matched["drift_ff"] = True
    sensed = {"omega_f": REALISTIC_OMEGA_F}  # the desired-angle filter where the position loop's samples are sensed
    why = f"; omega_f = {REALISTIC_OMEGA_F:g} rad/s against the sensed outer loop's staircase (model §8)"
    return {
        "parameters/AttitudeController-realistic.ssv": parameter_set(
            "AttitudeController", block_class("IsmcAttitudeController").VARIABLES, sensed,
            description="Table 2 (model §2, §7, §8)" + why),
        "parameters/Plant-realistic.ssv": parameter_set(
            "Plant", plant.VARIABLES, {"input_mode": 1}, "Table 1, driven by the rotor speeds of the motors (model §14)"),
        "parameters/Plant-cg-offset.ssv": parameter_set(
            "Plant", plant.VARIABLES, {"input_mode": 1, **CG_OFFSET},
            "driven by the motors, with the centre of gravity 3 mm left of the rotor centre"),
        "parameters/Reference-smooth.ssv": parameter_set(
            "Reference", ref.VARIABLES, {"smoothness": 4}, "model §17: the helix continuous up to the snap"),
        "parameters/Allocator.ssv": parameter_set(
            "Allocator", alloc.VARIABLES, description="model §14: nominal coefficients equal to the plant's"),
        "parameters/Allocator-mismatch.ssv": parameter_set(
            "Allocator", alloc.VARIABLES, MISMATCH,
            description="nominal b 5 % high, d 10 % low, l 2 % long: the plant gets less thrust than allocated"),
        "parameters/Motors.ssv": parameter_set("Motors", motors.VARIABLES, description="model §14: tau_m = 20 ms"),
        "parameters/Sensors.ssv": parameter_set("Sensors", sensors.VARIABLES, description="model §15 realistic set"),
        "parameters/Estimator.ssv": parameter_set("Estimator", est.VARIABLES, description="model §15: tau_c = 0.1 s"),
        "parameters/StaAttitudeController.ssv": parameter_set(
            "AttitudeController", sta.VARIABLES, sensed, description="model §16 super-twisting, Table 2 surfaces" + why),
        "parameters/PidAttitudeController-matched.ssv": parameter_set(
            "AttitudeController", pid.VARIABLES, matched,
            description="model §16: the ISMC's linear law inside its layer (sat, w = 0.01): kD = k1 + lambda, "
                        "kP = k2 + lambda k1, kI = lambda k2, lambda = lambda2 + lambda1/w, drifts cancelled"),
        "parameters/PidAttitudeController-matched-realistic.ssv": parameter_set(
            "AttitudeController", pid.VARIABLES, {**matched, **sensed},
            description="model §16: the ISMC's linear law inside its layer (sat, w = 0.01), drifts cancelled" + why),
    }


def realistic_files() -> dict[str, bytes]:
    """ssp/ path -> content of Realistic.ssd, its variants and their parameter sets (model §20)."""
    from fmus.blocks import block_class

    blocks = {n: block_class(n) for n in (
        "QuadrotorPlant", "IsmcAttitudeController", "PdPositionController", "ReferenceTrajectory",
        "PidAttitudeController", "WindDisturbance", "SuperTwistingAttitudeController", "ControlAllocator",
        "MotorDynamics", "SensorModel", "AttitudeEstimator", "LqgAttitudeController", "IndiAttitudeController",
        "LoopInjection")}
    files = realistic_parameter_sets()
    files.update(baseline_parameter_sets())

    attitude = {"ismc": ("IsmcAttitudeController", "AttitudeController"),
                "sta": ("SuperTwistingAttitudeController", "StaAttitudeController"),
                "pid": ("PidAttitudeController", "PidAttitudeController-matched"),
                "lqg": ("LqgAttitudeController", "Lqg"),
                "indi": ("IndiAttitudeController", "Indi")}

    def system(name: str, description: str, *, motors: bool = True, sensors: bool = True, estimator: bool = False,
               wind: bool = False, controller: str = "ismc", plant_ssv: str | None = None,
               allocator_ssv: str = "Allocator", reference_ssv: str = "Reference-smooth",
               sensors_ssv: str = "Sensors", injection: bool = False) -> bytes:
        fmu, ssv = attitude[controller]
        connections = list(_CONTROLLERS)
        connections += list(ESTIMATION if estimator else SENSING if sensors else _IDEAL_MEASUREMENTS)
        if "Omega_d" in {v.name for v in blocks[fmu].VARIABLES}:  # the LQG and INDI have no gyroscopic input
            connections.append(OMEGA_D)
        if controller == "indi":
            connections += list(ROTOR_SENSING)
        connections += list(ACTUATION if motors else _IDEAL_ACTUATION)
        if injection:  # the LoopInjection block between the controller's torques and the allocator (model §18)
            torques = {("AttitudeController", n, "Allocator", n) for n in ("u2", "u3", "u4")}
            connections = [c for c in connections if c not in torques]
            connections += [("AttitudeController", n, "Injection", f"{n}_c") for n in ("u2", "u3", "u4")]
            connections += [("Injection", n, "Allocator", n) for n in ("u2", "u3", "u4")]
        if wind:
            connections += list(WIND_CONNECTIONS)
        connections = list(_unique(connections))
        if (sensors or estimator) and controller in ("ismc", "pid"):  # the STA, LQG and INDI sets are the realistic world's own
            ssv += "-realistic"
        plant_ssv = plant_ssv or ("Plant-realistic" if motors else "Plant")
        comps: list[tuple[str, str, str | None]] = [("Reference", "ReferenceTrajectory", reference_ssv),
                 ("PositionController", "PdPositionController", "PositionController"),
                 ("AttitudeController", fmu, ssv)]
        if motors:
            comps += [("Allocator", "ControlAllocator", allocator_ssv), ("Motors", "MotorDynamics", "Motors")]
        comps.append(("Plant", "QuadrotorPlant", plant_ssv))
        if sensors or estimator:
            comps.append(("Sensors", "SensorModel", sensors_ssv))
        if estimator:
            comps.append(("Estimator", "AttitudeEstimator", "Estimator"))
        if wind:
            comps.append(("Wind", "WindDisturbance", "Wind"))
        if injection:
            comps.append(("Injection", "LoopInjection", None))
        specs = [ComponentSpec(c, blocks[b], f"../build/fmus/{b}.fmu", None if s is None else f"parameters/{s}.ssv",
                               _inputs_of(connections, c)) for c, b, s in comps]
        return system_structure(name, description, specs, connections, 30.0, 1e-3)

    files["Realistic.ssd"] = system(
        "QuadrotorRealistic", "model §20: Fig. 3 with allocation in the controller, motor dynamics (20 ms), sensors "
        "(model §15) and the smoothness-4 helix")
    files["RealisticMotors.ssd"] = system(
        "QuadrotorRealisticMotors", "model §20 variant: allocation and motor dynamics only, exact measurements",
        sensors=False)
    files["RealisticSensors.ssd"] = system(
        "QuadrotorRealisticSensors", "model §20 variant: sensors only, the plant mixes the commanded u (Part I)",
        motors=False)
    files["RealisticEstimator.ssd"] = system(
        "QuadrotorRealisticEstimator", "model §20 variant: the attitude estimator between the sensors and the "
        "attitude controller", estimator=True)
    files["RealisticWind.ssd"] = system(
        "QuadrotorRealisticWind", "model §20 variant: in the gusty wind of Wind.ssd", wind=True)
    files["RealisticMismatch.ssd"] = system(
        "QuadrotorRealisticMismatch", "model §20 variant: the allocator's nominal b, d, l differ from the plant's",
        allocator_ssv="Allocator-mismatch")
    files["RealisticCgOffset.ssd"] = system(
        "QuadrotorRealisticCgOffset", "model §20 variant: the centre of gravity 3 mm left of the rotor centre",
        plant_ssv="Plant-cg-offset")
    files["RealisticSta.ssd"] = system(
        "QuadrotorRealisticSta", "model §20 with the super-twisting attitude controller (model §16)", controller="sta")
    files["RealisticPidMatched.ssd"] = system(
        "QuadrotorRealisticPidMatched", "model §20 with the bandwidth-matched PID attitude controller (model §16)",
        controller="pid")
    files["RealisticWindSta.ssd"] = system(
        "QuadrotorRealisticWindSta", "model §20 in the gusty wind of Wind.ssd, with the super-twisting attitude "
        "controller", wind=True, controller="sta")
    files["RealisticWindPidMatched.ssd"] = system(
        "QuadrotorRealisticWindPidMatched", "model §20 in the gusty wind of Wind.ssd, with the bandwidth-matched PID "
        "attitude controller", wind=True, controller="pid")
    files["RealisticLqg.ssd"] = system(
        "QuadrotorRealisticLqg", "model §20 with the LQG attitude controller (model §21), designed for this system by "
        "quadcosim design lqg", controller="lqg")
    files["RealisticIndi.ssd"] = system(
        "QuadrotorRealisticIndi", "model §20 with the INDI attitude controller (model §22), which reads the rotor "
        "speeds through the sensors (1 rad/s of noise, 1 ms late)", controller="indi", sensors_ssv="Sensors-rotor")
    # the wind variants of the LQG and the INDI: with the three above, the five controllers `quadcosim evaluate`
    # flies beside a candidate, every scenario (calm or gusty) on one system each
    files["RealisticWindLqg.ssd"] = system(
        "QuadrotorRealisticWindLqg", "model §20 in the gusty wind of Wind.ssd, with the LQG attitude controller "
        "(model §21)", wind=True, controller="lqg")
    files["RealisticWindIndi.ssd"] = system(
        "QuadrotorRealisticWindIndi", "model §20 in the gusty wind of Wind.ssd, with the INDI attitude controller "
        "(model §22)", wind=True, controller="indi", sensors_ssv="Sensors-rotor")
    files["RealisticInjection.ssd"] = system(
        "QuadrotorRealisticInjection", "model §18: the loop with the motor block (exact measurements) and the "
        "LoopInjection block between the attitude controller and the allocator, for the loop gain measured by "
        "injection (its axis = 0 passes the torques through)", sensors=False, injection=True)
    files["PidMatched.ssd"] = system(
        "QuadrotorPidMatchedLoop", "Fig. 3 with the bandwidth-matched PID (model §16): the ISMC's linear law inside "
        "its boundary layer", motors=False, sensors=False, controller="pid", reference_ssv="Reference")
    return files
