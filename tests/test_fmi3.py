"""The FMI 3.0 builds of the FMUs: the same C models under the FMI 3.0 layer (fmu/fmi3/),
the same variables as scalars with value references unique across types. fmpy validates
them clean; in fmpy and in Ecos they give the FMI 2.0 builds' outputs bit for bit."""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cycle_runner import codegen
from cycle_runner.ecos_runner import EcosSystem
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import KINDS, build_fmu, validate
from cycle_runner.robot import two_link_arm
from cycle_runner.variables import LAWS

N = 2
STEPS = 400
H = 1e-3


@pytest.fixture(scope="module")
def builds():
    return {(kind, v): build_fmu(kind, N, fmi_version=v) for kind in ("plant", "controller")
            for v in ("2.0", "3.0")}


def reference(steps: int) -> np.ndarray:
    t = np.arange(steps) * H
    return np.column_stack([0.5 + 0.3 * np.sin(2 * t), 0.5 - 0.2 * t, 0.6 * np.cos(2 * t),
                            np.full_like(t, -0.2), -1.2 * np.sin(2 * t), np.zeros_like(t)])


class Slave:
    """One instance of either FMI version, its scalars addressed by name (the same names)."""

    def __init__(self, built, name: str):
        self.built = built
        unzip = extract(str(built.path))
        if built.fmi_version == "2.0":
            self.vr = {s.name: s.vr for s in built.model.scalars()}
            self.fmu = FMU2Slave(guid=built.guid, unzipDirectory=unzip,
                                 modelIdentifier=built.model.model_name, instanceName=name)
        else:
            self.vr = codegen.fmi3_value_references(built.model)
            self.fmu = FMU3Slave(guid=built.guid, unzipDirectory=unzip,
                                 modelIdentifier=built.model.model_name, instanceName=name)
        self.fmu.instantiate()
        self.v3 = built.fmi_version == "3.0"
        self.by_base: dict[str, list[int]] = {}
        for s in built.model.scalars():
            self.by_base.setdefault(s.base, []).append(self.vr[s.name])
        self._get = self.fmu.getFloat64 if self.v3 else self.fmu.getReal
        self._set = self.fmu.setFloat64 if self.v3 else self.fmu.setReal

    def set(self, values) -> None:
        for s, v in self.built.model.assignments(values):
            vr = [self.vr[s.name]]
            if s.type == "Real":
                (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vr, [v])
            elif s.type == "Integer":
                (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)(vr, [v])
            else:
                self.fmu.setBoolean(vr, [v])

    def get(self, base: str) -> np.ndarray:
        return np.array(self._get(self.by_base[base]))

    def set_real(self, values: dict[str, object]) -> None:
        """Reals by base name, in the step loop: one call for all of them."""
        vrs = [vr for base in values for vr in self.by_base[base]]
        self._set(vrs, [float(x) for v in values.values() for x in np.ravel(v)])

    def initialize(self) -> None:
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def closed_loop(plant_fmu, controller_fmu, steps: int) -> dict[str, np.ndarray]:
    """Gauss-Seidel loop of the controller (FASTSMC) and the plant (2-link arm, sin^2
    torque error, a push on the tool), recording every output of both each step."""
    arm = two_link_arm()
    plant, ctrl = Slave(plant_fmu, "plant"), Slave(controller_fmu, "controller")
    plant.set(plant_parameters(arm, [0.5, 0.5], torque_error_amplitude=0.2, torque_error_shape=2))
    ctrl.set(controller_parameters(arm, LAWS["fastsmc"], {"lambda": 5.0}))
    ref = reference(steps)
    plant.initialize()
    ctrl.set({"q": plant.get("q"), "dq": plant.get("dq"), "q_ref": ref[0, :N], "dq_ref": ref[0, N:2 * N],
              "ddq_ref": ref[0, 2 * N:]})
    ctrl.initialize()
    outputs = {"plant": [s.base for s in plant_fmu.model.scalars() if s.causality == "output"],
               "controller": [s.base for s in controller_fmu.model.scalars() if s.causality == "output"]}
    record: dict[str, list] = {}
    for k in range(steps):
        t = k * H
        ctrl.set_real({"q": plant.get("q"), "dq": plant.get("dq"), "q_ref": ref[k, :N],
                       "dq_ref": ref[k, N:2 * N], "ddq_ref": ref[k, 2 * N:]})
        ctrl.step(t, H)
        plant.set_real({"tau": ctrl.get("tau"), "F_contact": [0.0, 2.0 if k > 100 else 0.0, 0.0]})
        plant.step(t, H)
        for who, inst in (("plant", plant), ("controller", ctrl)):
            for base in dict.fromkeys(outputs[who]):
                record.setdefault(f"{who}.{base}", []).append(inst.get(base))
        record.setdefault("plant.ddq", []).append(plant.get("ddq"))  # a derivative, computed when read
    plant.free()
    ctrl.free()
    return {k: np.array(v) for k, v in record.items()}


@pytest.mark.parametrize("kind", ["plant", "controller"])
def test_fmi3_builds_validate_clean_with_unique_value_references(builds, kind):
    built = builds[(kind, "3.0")]
    assert validate(built.path) == []
    with zipfile.ZipFile(built.path) as z:
        names = set(z.namelist())
        md = ET.fromstring(z.read("modelDescription.xml"))
    assert md.get("fmiVersion") == "3.0"
    assert f"binaries/x86_64-linux/{built.model.model_name}.so" in names
    assert "sources/buildDescription.xml" in names and "sources/fmi3Functions.h" in names
    variables = list(md.find("ModelVariables"))
    vrs = [int(v.get("valueReference")) for v in variables]
    assert len(set(vrs)) == len(vrs) == len(built.model.scalars()) + 1   # + time
    assert variables[0].get("causality") == "independent" and vrs[0] == 0
    # the FMI 2 names, one scalar each: q[1], com[2,3]
    assert [v.get("name") for v in variables[1:]] == [s.name for s in built.model.scalars()]
    tags = {v.get("name"): v.tag for v in variables}
    assert tags["q[1]"] == "Float64"
    assert tags.get("law", tags.get("substeps")) == "Int32"


def test_fmi3_equals_fmi2_bit_for_bit_in_fmpy(builds):
    two = closed_loop(builds[("plant", "2.0")], builds[("controller", "2.0")], STEPS)
    three = closed_loop(builds[("plant", "3.0")], builds[("controller", "3.0")], STEPS)
    assert two.keys() == three.keys() and len(two) >= 14
    for key in two:
        assert np.array_equal(two[key], three[key]), key
    # the run is not trivial: the arm moved, the controller worked, the push acted
    assert np.ptp(two["plant.q"][:, 0]) > 0.05 and np.max(np.abs(two["controller.tau"])) > 1.0
    assert np.max(np.abs(two["plant.ddq"])) > 0.1


def test_fmi3_runs_from_start_values_alone_in_fmpy_as_fmi2_does(builds):
    from fmpy import simulate_fmu
    runs = [simulate_fmu(str(builds[("plant", v)].path), stop_time=0.05, output_interval=1e-3,
                         output=["q_link[1]", "q_link[2]", "energy"]) for v in ("2.0", "3.0")]
    assert runs[0].dtype.names == runs[1].dtype.names and len(runs[0]) == 51
    for name in runs[0].dtype.names:
        assert np.array_equal(runs[0][name], runs[1][name]), name


def test_fmi3_equals_fmi2_bit_for_bit_in_ecos(builds):
    arm = two_link_arm()
    pp = plant_parameters(arm, [0.5, 0.5], torque_error_amplitude=0.2, torque_error_shape=2)
    cp = controller_parameters(arm, LAWS["fastsmc"], {"lambda": 5.0})
    results = []
    for v in ("2.0", "3.0"):
        # the fmpy precheck is FMI 2 only; both builds take the same (valid) parameters
        with EcosSystem(builds[("controller", v)], builds[("plant", v)], cp, pp, step=H,
                        precheck=False) as system:
            results.append(system.run(reference(STEPS)))
    for name in ("q", "dq", "tau", "plant_tau"):
        assert np.array_equal(getattr(results[0], name), getattr(results[1], name)), name
    assert np.ptp(results[1].q[:, 0]) > 0.05


def test_every_kind_builds_for_fmi3():
    """The build is generic over the kinds (a new kind needs no FMI 3 code of its own)."""
    for kind in KINDS:
        built = build_fmu(kind, N, fmi_version="3.0")
        assert built.fmi_version == "3.0" and built.path.is_file()
    with pytest.raises(ValueError, match="unknown FMI version '1.0'"):
        build_fmu("plant", N, fmi_version="1.0")
