"""One source of constraints: the bounds and relations of cycle_runner.variables, applied by
ModelVariables.check in Python and by the C checks generated from the same list in both FMUs.

The walk sets every bounded parameter and input, one scalar at a time, just outside each of its
bounds and on it, in Python and in the C FMU: both refuse the first with the same message, and
both accept the second (or refuse it with the same relation message)."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cycle_runner.cosim import FMUInstance
from cycle_runner.fmus import build_fmu
from cycle_runner.variables import (INT_MAX, INT_MIN, ModelVariables, ScalarVariable,
                                    controller_variables, plant_variables)

CASES = {"plant": 4, "controller": 2}
MASS_MATRIX_NOT_PD = ("nominal mass matrix M0(q) is not positive definite at t = 0 "
                      "(check mass, inertia, com, motor_inertia)")


def bounded(model: ModelVariables) -> list[ScalarVariable]:
    return [s for s in model.scalars() if s.causality in ("parameter", "input")
            and s.type in ("Real", "Integer")]


def test_every_parameter_and_input_is_bounded_and_starts_inside():
    for model in (plant_variables(2), plant_variables(4), controller_variables(2), controller_variables(4)):
        scalars = bounded(model)
        assert len(scalars) > 50
        assert all(s.min is not None and s.max is not None for s in scalars), \
            [s.name for s in scalars if s.min is None or s.max is None]
        assert all(s.min < s.max for s in scalars)
        assert all(INT_MIN <= s.min and s.max <= INT_MAX for s in scalars if s.type == "Integer")
        assert model.check({}) == []          # the start values are inside and the relations hold


def test_model_description_carries_the_bounds():
    for kind, n in CASES.items():
        built = build_fmu(kind, n)
        with zipfile.ZipFile(built.path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        xml = {sv.get("name"): sv[0] for sv in root.iter("ScalarVariable")}
        for s in bounded(built.model):
            element = xml[s.name]
            if s.type == "Real":
                assert (float(element.get("min")), float(element.get("max"))) == (s.min, s.max), s.name
            else:
                assert (int(element.get("min")), int(element.get("max"))) == (s.min, s.max), s.name
        outputs = [s for s in built.model.scalars() if s.causality == "output"]
        assert all(xml[s.name].get("min") is None for s in outputs)


def _outward(s: ScalarVariable, bound: float, direction: float) -> float | int:
    if s.type == "Integer":
        return int(bound) + int(direction)
    return math.nextafter(bound, direction * math.inf)


def boundary_cases(s: ScalarVariable) -> list[tuple[str, float | int]]:
    """(kind, value): just outside each bound, and on it (for an exclusive min: just above)."""
    lo_out = s.min if s.min_exclusive else _outward(s, s.min, -1)
    lo_on = _outward(s, s.min, +1) if s.min_exclusive else (int(s.min) if s.type == "Integer" else s.min)
    hi_on = int(s.max) if s.type == "Integer" else s.max
    return [("outside", lo_out), ("on", lo_on), ("on", hi_on), ("outside", _outward(s, s.max, +1))]


def companions(model: ModelVariables, s: ScalarVariable, value) -> dict[str, object]:
    """Other values that keep the relations holding where they can, so an accepted bound is
    accepted whole (a negative moment of inertia can never be positive semi-definite)."""
    if s.base == "motor_inertia" and model.model_name == "CycleRunnerPlant":
        return {"rigid": True}
    if s.base == "inertia":
        k, j = divmod(model.vrs("inertia").index(s.vr), 6)
        row = [1e3, 1e3, 1e3, 0.0, 0.0, 0.0] if (j >= 3 or value > 0) else [0.0] * 6
        row[j] = value
        return {f"inertia[{k + 1},{c + 1}]": x for c, x in enumerate(row)}
    if s.base in ("k0", "L_min", "L_max"):
        return {"k0": value, "L_min": value, "L_max": value}
    if s.base == "mu":
        return {"beta0": min(max(0.5 / value, 1e-3), 100.0)}
    if s.base == "beta0":
        return {"mu": min(max(0.5 / value, 1e-6), 100.0)}
    return {}


class CInstance:
    """One FMU instance, reset for every case: sets values, initialises, says whether it was
    accepted and what it logged."""

    def __init__(self, kind: str, n: int):
        self.fmu = FMUInstance(build_fmu(kind, n, starts={}), f"walk-{kind}")  # the generic starts
        self.model = self.fmu.built.model
        self.by_name = {s.name: s for s in self.model.scalars()}

    def try_values(self, values: dict[str, object]) -> tuple[bool, list[str]]:
        slave, log = self.fmu.slave, self.fmu.log
        slave.reset()
        log.messages.clear()
        setters = {"Real": slave.setReal, "Integer": slave.setInteger, "Boolean": slave.setBoolean}
        try:
            for name, value in values.items():
                s = self.by_name[name]
                setters[s.type]([s.vr], [value])
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
        except FMICallException:
            return False, [text for status, _, text in log.messages if status >= 3]
        return True, []


@pytest.fixture(scope="module", params=list(CASES.items()), ids=list(CASES))
def instance(request):
    inst = CInstance(*request.param)
    yield inst
    inst.fmu.free()


def test_python_and_c_refuse_just_outside_and_accept_on_every_bound(instance):
    model = instance.model
    walked = 0
    for s in bounded(model):
        for kind, value in boundary_cases(s):
            values = {**companions(model, s, value), s.name: value}
            py = model.check(values)
            bound_msgs = [m for m in py if m.startswith(f"{s.causality} {s.name} = ")
                          and "is out of range" in m]
            in_c_int = s.type != "Integer" or INT_MIN <= value <= INT_MAX
            c_ok, c_log = instance.try_values(values) if in_c_int else (False, [])
            if kind == "outside":
                assert len(bound_msgs) == 1, (s.name, value, py)
                if in_c_int:
                    assert not c_ok, (s.name, value)
                    assert any(bound_msgs[0] in m for m in c_log), (s.name, value, bound_msgs, c_log)
            else:
                assert bound_msgs == [], (s.name, value, py)
                if s.base == "inertia" and py == [] and not c_ok:
                    # the controller's nominal M0(q) at the start, a check no bound states:
                    # a negative Izz with all joint axes along z (the default DH table)
                    assert c_log == [MASS_MATRIX_NOT_PD] and value < 0, (s.name, value, c_log)
                    continue
                assert c_ok == (py == []), (s.name, value, py, c_log)
                for m in py:                     # a relation refuses: the same words in C
                    assert any(m in line for line in c_log), (m, c_log)
            walked += 1
    assert walked >= 4 * len(bounded(model)) - 6 * model.ndof


RELATION_CASES = {
    "plant": [
        ({"inertia[2,1]": -1e-3}, "parameter inertia[2,1..6] = (-0.001, 0.01, 0.01, 0, 0, 0) is invalid: "
         "must satisfy Ixx, Iyy, Izz >= 0 and every principal minor >= 0 (positive semi-definite)"),
        ({"inertia[1,4]": 0.02}, "parameter inertia[1,1..6] = (0.01, 0.01, 0.01, 0.02, 0, 0) is invalid"),
        ({"motor_inertia[3]": 0.0}, "parameter motor_inertia[3] = 0 is invalid: must satisfy "
         "motor_inertia > 0 unless rigid (rigid = 0)"),
        ({"torque_error_shape": 2, "torque_error_width": 2.5}, "parameter torque_error_width = 2.5 is invalid: "
         "must satisfy torque_error_width <= torque_error_period for the sin2 pulse "
         "(torque_error_period = 2, torque_error_shape = 2)"),
        ({"encoder_counts": 1}, "parameter encoder_counts = 1 is invalid: must satisfy "
         "encoder_counts = 0 (exact) or >= 256"),
    ],
    "controller": [
        ({"L_min": 5.0}, "parameter k0 = 3 is invalid: must satisfy L_min <= k0 <= L_max "
         "(L_min = 5, L_max = 50)"),
        ({"L_min": 60.0, "k0": 55.0}, "parameter L_max = 50 is invalid: must satisfy L_min <= L_max (L_min = 60)",
         "parameter k0 = 55 is invalid: must satisfy L_min <= k0 <= L_max (L_min = 60, L_max = 50)"),
        ({"mu": 0.6}, "parameter mu = 0.6 is invalid: must satisfy 0 < mu < 1/beta0 (beta0 = 1.99)"),
    ],
}
RELATION_OK = {
    "plant": [{"inertia[1,4]": 0.005}, {"motor_inertia[3]": 0.0, "rigid": True},
              {"torque_error_shape": 2, "torque_error_width": 2.0}, {"encoder_counts": 256}],
    "controller": [{"L_min": 3.0}, {"mu": 0.5}],
}


def test_relations_refuse_alike_in_python_and_c(instance):
    kind = instance.model.model_name.replace("CycleRunner", "").lower()
    for values, *messages in RELATION_CASES[kind]:
        py = instance.model.check(values)
        ok, log = instance.try_values(values)
        assert len(py) == len(messages) and all(p.startswith(m) for p, m in zip(py, messages)), py
        assert not ok and log == py
    for values in RELATION_OK[kind]:
        assert instance.model.check(values) == []
        assert instance.try_values(values) == (True, [])


def test_findings_of_the_scenario_check_are_refused_in_python():
    """L_min: 5.0 among the FASTSMC gains and noise_seed: 3e9 were accepted by the scenario
    check; the variable list refuses both, as the FMUs do."""
    assert controller_variables(4).check({"L_min": 5.0})[0].startswith("parameter k0 = 3 is invalid")
    assert plant_variables(4).check({"noise_seed": 3e9}) == [
        "parameter noise_seed = 3000000000 is out of range; allowed: [-2147483648, 2147483647]"]
    assert plant_variables(4).check({"substeps": 2.5}) == ["parameter substeps = 2.5 is not an integer"]


def test_huge_inputs_are_refused_at_set_and_change_nothing():
    """1e300 on the controller's q or q_ref gave 6e301 N m with status OK; now fmi2SetReal
    refuses it, names the input and its range, and the controller steps on as before."""
    ctrl = FMUInstance(build_fmu("controller", 2), "huge-input")
    ctrl.initialize()
    ctrl.set_parameters({"q": [0.1, 0.2], "q_ref": [0.0, 0.0]})
    before = ctrl.get_state()
    for name, value in (("q[1]", 1e300), ("q_ref[2]", -1e300), ("ddq_ref[1]", 2e6), ("dq[2]", np.inf)):
        with pytest.raises(Exception):
            ctrl.set_parameters({name: value})
        if np.isfinite(value):
            assert f"input {name} = {value:g} is out of range; allowed: [" in ctrl.log.last_error()
        else:
            assert f"fmi2SetReal: {name} = inf is not a finite number" in ctrl.log.last_error()
    ctrl.slave.doStep(0.0, 1e-3)
    tau = ctrl.get_real("tau")
    ctrl.set_state(before)
    ctrl.slave.doStep(0.0, 1e-3)
    assert np.array_equal(ctrl.get_real("tau"), tau) and np.abs(tau).max() < 1e3
    plant = FMUInstance(build_fmu("plant", 2), "huge-tau")
    plant.initialize()
    with pytest.raises(Exception):
        plant.set_parameters({"tau": [1e300, 0.0]})
    assert "input tau[1] = 1e+300 is out of range; allowed: [-1e+06, 1e+06]" in plant.log.last_error()
    ctrl.free()
    plant.free()
