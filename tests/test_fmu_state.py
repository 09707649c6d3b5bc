"""FMU state of every block, FMI 2.0 and FMI 3.0, through fmpy's getFMUstate/setFMUstate/serializeFMUstate/
deSerializeFMUstate (FMI 3.0: getFMUState/... /deserializeFMUState).

Each block is driven with inputs that vary at every step, with steps of Tc/4 (the controllers are
between samples when the state is taken, the plant sub-steps, the wind's gusts cross several samples):
a state taken at t1 and set again replays t1..t2 bit for bit; serialized and deserialized into a fresh
instance it does the same; a state of another FMU, or a corrupted one, is refused with a message and
leaves the instance as it was.
"""

from __future__ import annotations

import ctypes
import math

import pytest
from fmpy.fmi1 import FMICallException

from orchestrator.engine.fmu import FmuInstance, FmuModel

from .conftest import FMU_NAMES
from .helpers import initialize_alone

H = 2.5e-4  # a quarter of the controllers' Tc
T1_STEPS, T2_STEPS = 201, 800  # t1 = 50.25 ms (between samples), t2 = 0.2 s (wind gusts every 50 ms)


class StateCalls:
    """fmpy's state functions of an FMI 2.0 or FMI 3.0 instance under the FMI 2.0 names."""

    def __init__(self, fmu, version: int) -> None:
        three = version == 3
        self.getFMUstate = fmu.getFMUState if three else fmu.getFMUstate
        self.setFMUstate = fmu.setFMUState if three else fmu.setFMUstate
        self.freeFMUstate = fmu.freeFMUState if three else fmu.freeFMUstate
        self.serializeFMUstate = fmu.serializeFMUState if three else fmu.serializeFMUstate
        self.deSerializeFMUstate = fmu.deserializeFMUState if three else fmu.deSerializeFMUstate


class Driven:
    """One initialized instance of a block with its Real (FMI 3.0: Float64) inputs and outputs."""

    def __init__(self, model: FmuModel, name: str) -> None:
        self.model = model
        self.inst = FmuInstance(model, name)
        initialize_alone(self.inst, 1.0)
        real = [v for v in model.variables.values() if v.type == "Real"]
        self.inputs = [v.vr for v in real if v.causality == "input"]
        self.outputs = [v.vr for v in real if v.causality == "output"]
        self.fmu = StateCalls(self.inst.fmu, model.fmi_version)
        self._out_vrs = (ctypes.c_uint * len(self.outputs))(*self.outputs)
        self._in_vrs = (ctypes.c_uint * len(self.inputs))(*self.inputs)

    def read(self) -> list[float]:
        values = (ctypes.c_double * len(self.outputs))()
        self.inst.check(self.inst.get_real_fn(self.inst.c, self._out_vrs, len(self.outputs), values), "getReal")
        return list(values)

    def step(self, k: int) -> list[float]:
        """Inputs of step k (small, different per input and step), doStep, the outputs after it."""
        if self.inputs:
            values = (ctypes.c_double * len(self.inputs))(*[0.02 * math.sin(0.37 * k + i)
                                                            for i in range(len(self.inputs))])
            self.inst.check(self.inst.set_real_fn(self.inst.c, self._in_vrs, len(self.inputs), values), "setReal")
        self.inst.check(self.inst.do_step_fn(self.inst.c, k * H, H, 1), "doStep", k * H)
        return self.read()

    def run(self, first: int, last: int) -> list[list[float]]:
        return [self.step(k) for k in range(first, last)]

    def messages(self) -> str:
        return " | ".join(text for _, text in self.inst.messages)

    def close(self) -> None:
        self.inst.terminate()
        self.inst.free()


@pytest.fixture(params=[2, 3], ids=["FMI 2.0", "FMI 3.0"])
def models(request, fmu_paths, fmu3_paths, tmp_path):
    paths = fmu_paths if request.param == 2 else fmu3_paths
    return lambda name: FmuModel.load(paths[name], tmp_path / name)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_a_state_set_again_replays_the_run_bit_for_bit(models, name):
    model = models(name)
    a, fresh = Driven(model, "a"), Driven(model, "fresh")
    try:
        a.run(0, T1_STEPS)
        at_t1 = a.read()
        state = a.fmu.getFMUstate()
        reference = a.run(T1_STEPS, T2_STEPS)
        assert a.read() != at_t1  # the run went on

        a.fmu.setFMUstate(state)
        assert a.read() == at_t1  # outputs, inputs and lazy-output flags came back without a step
        assert a.run(T1_STEPS, T2_STEPS) == reference
        a.fmu.setFMUstate(state)  # a state can be set more than once
        assert a.run(T1_STEPS, T2_STEPS) == reference
        a.fmu.freeFMUstate(state)

        # the state is what matters: an instance without it starts elsewhere
        assert fresh.read() != at_t1
    finally:
        a.close()
        fresh.close()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_a_serialized_state_continues_bit_for_bit_in_a_fresh_instance(models, name):
    model = models(name)
    a = Driven(model, "a")
    try:
        a.run(0, T1_STEPS)
        at_t1 = a.read()
        state = a.fmu.getFMUstate()
        data = a.fmu.serializeFMUstate(state)
        assert a.fmu.serializeFMUstate(state) == data  # deterministic
        a.fmu.freeFMUstate(state)
        reference = a.run(T1_STEPS, T2_STEPS)
    finally:
        a.close()
    assert data.startswith(f"quadcosim-fmu-state 1 {model.md.guid}\n".encode())

    b = Driven(model, "b")  # a new instance, initialized as any would be
    try:
        restored = b.fmu.deSerializeFMUstate(data)
        b.fmu.setFMUstate(restored)
        assert b.read() == at_t1
        assert b.fmu.serializeFMUstate(restored) == data  # the round trip is exact
        b.fmu.freeFMUstate(restored)
        assert b.run(T1_STEPS, T2_STEPS) == reference
    finally:
        b.close()


def test_the_wind_state_holds_its_random_generator(models):
    """Two states of the gusty wind taken at different times give different continuations; each its own."""
    model = models("WindDisturbance")
    a = Driven(model, "wind")
    try:
        a.run(0, 100)
        early = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        a.run(100, 500)  # past several gust samples: the generator moved on
        late_state = a.fmu.getFMUstate()
        tail = a.run(500, 700)
        restored = a.fmu.deSerializeFMUstate(early)
        a.fmu.setFMUstate(restored)
        replay = a.run(100, 700)
        assert replay[400:] == tail
        a.fmu.setFMUstate(late_state)
        assert a.run(500, 700) == tail
        fx = model.variables["Fx"].vr
        assert len({row[a.outputs.index(fx)] for row in tail}) > 100  # the gust moves at every step
    finally:
        a.close()


def test_a_state_of_another_fmu_is_refused_with_its_guid(models):
    plant, ismc = models("QuadrotorPlant"), models("IsmcAttitudeController")
    p, c = Driven(plant, "plant"), Driven(ismc, "ismc")
    try:
        p.run(0, 10)
        c.run(0, 10)
        before = c.read()
        plant_state = p.fmu.getFMUstate()
        serialized = p.fmu.serializeFMUstate(plant_state)

        with pytest.raises(FMICallException, match="status 3"):
            c.fmu.deSerializeFMUstate(serialized)
        assert "saved by another FMU" in c.messages()
        assert plant.md.guid in c.messages() and ismc.md.guid in c.messages()

        with pytest.raises(FMICallException, match="status 3"):  # the in-memory state, handed across
            c.fmu.setFMUstate(plant_state)
        assert "belongs to another FMU" in c.messages()

        assert c.read() == before  # untouched, and it goes on
        c.run(10, 20)
        p.fmu.freeFMUstate(plant_state)
    finally:
        p.close()
        c.close()


def test_a_corrupted_state_is_refused_and_leaves_the_instance_as_it_was(models):
    model = models("PdPositionController")
    a, twin = Driven(model, "a"), Driven(model, "twin")
    try:
        a.run(0, T1_STEPS)
        twin.run(0, T1_STEPS)
        good = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        header, payload = good.split(b"\n", 1)

        for bad, why in [(b"not a state at all", "not a serialized state of a quadcosim FMU"),
                         (header + b"\n" + payload[:-20], "not valid JSON"),
                         (header + b"\n" + payload.replace(b'"model":"PdPositionController"',
                                                           b'"model":"QuadrotorPlant"'), "a state of 'QuadrotorPlant'"),
                         (header + b"\n" + payload.replace(b'"kP_x":2.0', b'"kP_x":"two"'), "kP_x: expected a Real"),
                         (header + b"\n" + payload.replace(b'"sample":', b'"sample":-0.5,"x":'), "sample")]:
            with pytest.raises(FMICallException, match="status 3"):
                restored = a.fmu.deSerializeFMUstate(bad)  # the header is checked here, the payload when set
                a.fmu.setFMUstate(restored)
            assert why in a.messages(), (why, a.messages())
        # after every refusal it is the instance it was: it runs on exactly as its twin
        assert a.run(T1_STEPS, T2_STEPS) == twin.run(T1_STEPS, T2_STEPS)
    finally:
        a.close()
        twin.close()
