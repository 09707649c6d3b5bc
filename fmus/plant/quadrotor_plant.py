"""QuadrotorPlant FMU: eq. (8) (or the rigid-body option), the clamped rotor mixer, RK4 sub-stepping."""

from __future__ import annotations

import math
from typing import NamedTuple

from ..core import mixer
from ..core.parameters import QuadrotorParameters
from ..core.plant import Forcing, PlantModel, advance, body_rates, euler_rates, initial_state, plant_model
from ..fmi.slave import Block, BlockError, DefaultExperiment, plain, rebuild
from ..fmi.variables import integer_parameter, input, output, parameter

_P = QuadrotorParameters()
_STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi")
_ROTOR_NAMES = ("u1_realised", "u2_realised", "u3_realised", "u4_realised",
                "Omega1", "Omega2", "Omega3", "Omega4", "Omega_d")
_STATE_TEMPLATE = initial_state()  # the shape of a saved state: 12 floats
_ROTOR_TEMPLATE = mixer.RotorCommand(*(0.0,) * len(mixer.RotorCommand._fields))
_OUTPUT_NAMES = _STATE_NAMES + ("phi_dot", "theta_dot", "psi_dot", "p", "q", "r") + _ROTOR_NAMES


class PlantConfig(NamedTuple):
    physical: QuadrotorParameters
    model: PlantModel
    internal_step: float
    input_mode: int  # 0: u1..u4 commanded (mixed here); 1: rotor speeds Omega1_in..Omega4_in
    cg: tuple[float, float]  # m, centre-of-gravity offset (x, y) in the body frame


class QuadrotorPlant(Block):
    """Quadrotor rigid body and rotors (model §4-§5): commanded u -> clamped rotor speeds -> eq. (8), RK4.

    input_mode 0 (default, model Part I): the commanded u1..u4 are mixed with the true b, d, l and the
    rotor speeds clamped. input_mode 1 (model §14): the rotor speeds Omega1_in..Omega4_in (from the
    motors) are held over the communication step and give u and Omega_d through eq. (9) with the true
    coefficients. A centre-of-gravity offset (cg_x, cg_y) adds the thrust's moment about the CG.
    Outputs depend only on the state: the 12 states, the body rates, and the rotor speeds and
    realised inputs held over the last communication step (the hover values before the first step).
    Needs a host process with Python 3 and pythonfmu's runtime (bundled); no other package.
    """

    FEEDTHROUGH = False
    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 10.0, 1e-2)
    VARIABLES = (
        # physical parameters (Table 1)
        parameter("m", _P.m, "kg", "mass"),
        parameter("Ix", _P.Ix, "kg.m2", "moment of inertia about the body x axis"),
        parameter("Iy", _P.Iy, "kg.m2", "moment of inertia about the body y axis"),
        parameter("Iz", _P.Iz, "kg.m2", "moment of inertia about the body z axis"),
        parameter("b", _P.b, "N.s2", "rotor thrust coefficient: thrust = b Omega^2"),
        parameter("d", _P.d, "N.m.s2", "rotor drag coefficient: drag torque = d Omega^2"),
        parameter("Jr", _P.Jr, "kg.m2", "rotor moment of inertia (gyroscopic effect)"),
        parameter("l", _P.l, "m", "arm length, centre to rotor axis"),
        parameter("g", _P.g, "m/s2", "gravitational acceleration"),
        parameter("Omega_max", _P.Omega_max, "rad/s", "rotor speed limit: Omega_i^2 is clamped to [0, Omega_max^2]"),
        integer_parameter("dynamics", 0, "0 = eq. (8) with Euler-rate states (paper), 1 = rigid body with body-rate states", 0, 1),
        integer_parameter("gyro", 0, "sign of the pitch gyroscopic term: 0 = -a4 phi' Omega_d (corrected), 1 = +a4 (as printed)", 0, 1),
        parameter("internal_step", 1e-4, "s", "maximum RK4 step; each communication step is split into equal sub-steps"),
        integer_parameter("input_mode", 0, "0 = commanded u1..u4, mixed here (model Part I); 1 = rotor speeds "
                          "Omega1_in..Omega4_in from the motors (model §14), u1..u4 unused", 0, 1),
        parameter("cg_x", 0.0, "m", "centre-of-gravity offset forward of the rotor centre (body x): the thrust "
                  "then pitches the body by +cg_x u1"),
        parameter("cg_y", 0.0, "m", "centre-of-gravity offset to the left of the rotor centre (body y): the thrust "
                  "then rolls the body by -cg_y u1"),
        # initial state
        parameter("x0", 0.0, "m", "initial x position (earth frame)"),
        parameter("y0", 0.0, "m", "initial y position (earth frame)"),
        parameter("z0", 0.0, "m", "initial z position (earth frame, up)"),
        parameter("vx0", 0.0, "m/s", "initial x velocity"),
        parameter("vy0", 0.0, "m/s", "initial y velocity"),
        parameter("vz0", 0.0, "m/s", "initial z velocity"),
        parameter("phi0", 0.0, "rad", "initial roll angle"),
        parameter("theta0", 0.0, "rad", "initial pitch angle"),
        parameter("psi0", 0.0, "rad", "initial yaw angle"),
        parameter("phi_dot0", 0.0, "rad/s", "initial roll rate (Euler-angle rate)"),
        parameter("theta_dot0", 0.0, "rad/s", "initial pitch rate (Euler-angle rate)"),
        parameter("psi_dot0", 0.0, "rad/s", "initial yaw rate (Euler-angle rate)"),
        # commanded inputs and disturbances
        input("u1", _P.m * _P.g, "N", "commanded total thrust (start value = hover thrust m g)"),
        input("u2", 0.0, "N.m", "commanded roll torque"),
        input("u3", 0.0, "N.m", "commanded pitch torque"),
        input("u4", 0.0, "N.m", "commanded yaw torque"),
        input("Fx", 0.0, "N", "disturbance force along the earth x axis (e.g. wind)"),
        input("Fy", 0.0, "N", "disturbance force along the earth y axis"),
        input("Fz", 0.0, "N", "disturbance force along the earth z axis"),
        input("tau_x", 0.0, "N.m", "disturbance torque about the body x axis"),
        input("tau_y", 0.0, "N.m", "disturbance torque about the body y axis"),
        input("tau_z", 0.0, "N.m", "disturbance torque about the body z axis"),
        *(input(f"Omega{i}_in", _P.hover_rotor_speed_rad_s, "rad/s",
                f"speed of rotor {i} from the motors, held over the step (input_mode 1; start: hover)")
          for i in range(1, 5)),
        # outputs: state, rates, rotors
        output("x", "m", "position x (earth frame)"),
        output("y", "m", "position y (earth frame)"),
        output("z", "m", "position z (earth frame, up)"),
        output("vx", "m/s", "velocity x (earth frame)"),
        output("vy", "m/s", "velocity y (earth frame)"),
        output("vz", "m/s", "velocity z (earth frame)"),
        output("phi", "rad", "roll angle (ZYX Euler)"),
        output("theta", "rad", "pitch angle (ZYX Euler)"),
        output("psi", "rad", "yaw angle (ZYX Euler)"),
        output("phi_dot", "rad/s", "roll Euler-angle rate"),
        output("theta_dot", "rad/s", "pitch Euler-angle rate"),
        output("psi_dot", "rad/s", "yaw Euler-angle rate"),
        output("p", "rad/s", "body roll rate"),
        output("q", "rad/s", "body pitch rate"),
        output("r", "rad/s", "body yaw rate"),
        output("u1_realised", "N", "thrust delivered by the clamped rotors over the last step", variability="discrete"),
        output("u2_realised", "N.m", "roll torque delivered over the last step", variability="discrete"),
        output("u3_realised", "N.m", "pitch torque delivered over the last step", variability="discrete"),
        output("u4_realised", "N.m", "yaw torque delivered over the last step", variability="discrete"),
        output("Omega1", "rad/s", "speed of rotor 1 (front, CCW) over the last step", variability="discrete"),
        output("Omega2", "rad/s", "speed of rotor 2 (right, CW) over the last step", variability="discrete"),
        output("Omega3", "rad/s", "speed of rotor 3 (rear, CCW) over the last step", variability="discrete"),
        output("Omega4", "rad/s", "speed of rotor 4 (left, CW) over the last step", variability="discrete"),
        output("Omega_d", "rad/s", "gyroscopic rotor-speed sum -O1 + O2 - O3 + O4 over the last step", variability="discrete"),
    )
    # ---- generated by `python -m fmus.fmi.annotations` from VARIABLES: do not edit ----
    m: float
    Ix: float
    Iy: float
    Iz: float
    b: float
    d: float
    Jr: float
    l: float
    g: float
    Omega_max: float
    dynamics: int
    gyro: int
    internal_step: float
    input_mode: int
    cg_x: float
    cg_y: float
    x0: float
    y0: float
    z0: float
    vx0: float
    vy0: float
    vz0: float
    phi0: float
    theta0: float
    psi0: float
    phi_dot0: float
    theta_dot0: float
    psi_dot0: float
    u1: float
    u2: float
    u3: float
    u4: float
    Fx: float
    Fy: float
    Fz: float
    tau_x: float
    tau_y: float
    tau_z: float
    Omega1_in: float
    Omega2_in: float
    Omega3_in: float
    Omega4_in: float
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    phi: float
    theta: float
    psi: float
    phi_dot: float
    theta_dot: float
    psi_dot: float
    p: float
    q: float
    r: float
    u1_realised: float
    u2_realised: float
    u3_realised: float
    u4_realised: float
    Omega1: float
    Omega2: float
    Omega3: float
    Omega4: float
    Omega_d: float
    # ---- end of the generated annotations ----

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._state = None  # plant state, created from the initial-state parameters
        self._rotor = None  # rotor command held over the last step

    def configure(self) -> PlantConfig:
        physical = QuadrotorParameters(m=self.m, Ix=self.Ix, Iy=self.Iy, Iz=self.Iz, b=self.b, d=self.d,
                                       Jr=self.Jr, l=self.l, g=self.g, Omega_max=self.Omega_max)
        for name in ("m", "Ix", "Iy", "Iz", "b", "d", "l", "internal_step"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        if not self.Omega_max > 0.0:
            raise ValueError(f"Omega_max must be > 0 (got {self.Omega_max!r})")
        if self.gyro not in (0, 1):
            raise ValueError(f"gyro must be 0 or 1 (got {self.gyro!r})")
        if self.input_mode not in (0, 1):
            raise ValueError(f"input_mode must be 0 (u1..u4) or 1 (rotor speeds) (got {self.input_mode!r})")
        config = PlantConfig(physical, plant_model(physical, self.dynamics, self.gyro), self.internal_step,
                             self.input_mode, (self.cg_x, self.cg_y))
        if not self._initialized:  # the initial state follows the parameters until initialization ends
            self._state = initial_state(self.x0, self.y0, self.z0, self.vx0, self.vy0, self.vz0,
                                        self.phi0, self.theta0, self.psi0,
                                        self.phi_dot0, self.theta_dot0, self.psi_dot0, dynamics=self.dynamics)
            p = physical
            self._rotor = mixer.realise(p.m * p.g, 0.0, 0.0, 0.0, p.b, p.d, p.l, p.Omega_max)
        return config

    def state_values(self) -> dict:
        return {"state": plain(self._state), "rotor": plain(self._rotor)}

    def restore_values(self, values: dict) -> None:
        state, rotor = values["state"], values["rotor"]
        self._state = None if state is None else rebuild(_STATE_TEMPLATE, state, "state")
        self._rotor = None if rotor is None else rebuild(_ROTOR_TEMPLATE, rotor, "rotor")

    def compute_outputs(self) -> None:
        c = self._config.model
        x = self._state
        self.write(_OUTPUT_NAMES, x[:9] + euler_rates(x, c) + body_rates(x, c) + self._rotor)

    def advance(self, current_time: float, step_size: float) -> None:
        physical, model, internal_step, input_mode, (cg_x, cg_y) = self._config
        p = physical
        if input_mode == 1:
            rotor = mixer.from_speeds(self.Omega1_in, self.Omega2_in, self.Omega3_in, self.Omega4_in,
                                      p.b, p.d, p.l, p.Omega_max)
        else:
            rotor = mixer.realise(self.u1, self.u2, self.u3, self.u4, p.b, p.d, p.l, p.Omega_max)
        tau_x, tau_y = self.tau_x, self.tau_y
        if cg_x or cg_y:  # the thrust acts at the rotor centre, -cg from the CG: moment (-cg) x (u1 e3)
            tau_x, tau_y = tau_x - cg_y * rotor.u1, tau_y + cg_x * rotor.u1
        forcing = Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d,
                          self.Fx, self.Fy, self.Fz, tau_x, tau_y, self.tau_z)
        x = advance(self._state, step_size, forcing, model, internal_step)
        # a NaN or an infinity anywhere makes the sum non-finite: one C-level check in the usual case
        if not math.isfinite(sum(x)) and not all(map(math.isfinite, x)):
            names = _STATE_NAMES + ("w1", "w2", "w3")
            bad = next(n for n, v in zip(names, x) if not math.isfinite(v))
            raise BlockError(f"the state diverged: {bad} is not finite at t = {current_time + step_size:.6g} s")
        self._state, self._rotor = x, rotor
