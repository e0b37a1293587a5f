"""How the FMUs are built: the official FMI headers vendored in fmu/include/ (with their
licence), -Werror only where CYCLE_RUNNER_WERROR is set (the tests and CI), sources/ that
fmpy's builder rebuilds (FMI 2.0 from the SourceFiles, FMI 3.0 from buildDescription.xml),
and a ModelStructure whose dependencies are those the C has."""
from __future__ import annotations

import ctypes
import dataclasses
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi2 import FMU2Model, FMU2Slave

from cycle_runner import fmus
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import BuildError, FMU_ROOT, build_fmu
from cycle_runner.robot import two_link_arm
from cycle_runner.variables import LAWS

N = 2


def test_the_fmus_carry_the_vendored_official_headers_with_their_licence():
    licence = (FMU_ROOT / "include" / "LICENSE.txt").read_text()
    assert "2-Clause BSD License" in licence and "Modelica Association" in licence
    for version, folder, header in (("2.0", "fmi2", "fmi2Functions.h"), ("3.0", "fmi3", "fmi3Functions.h")):
        vendored = sorted(p.name for p in (FMU_ROOT / "include" / folder).glob("*.h"))
        assert len(vendored) == 3 and header in vendored
        built = build_fmu("controller", N, fmi_version=version)
        with zipfile.ZipFile(built.path) as z:
            for name in vendored:
                assert z.read(f"sources/{name}") == (FMU_ROOT / "include" / folder / name).read_bytes()
            # each header carries the licence text itself
            assert b"2-Clause BSD License" in z.read(f"sources/{header}")
    # the build no longer reads fmpy's wheel
    assert "c-code" not in Path(fmus.__file__).read_text()


def test_warnings_are_errors_only_under_cycle_runner_werror(monkeypatch, tmp_path):
    """A model with a warning builds for a user and fails the tests' and CI's build."""
    root = tmp_path / "fmu"
    shutil.copytree(FMU_ROOT, root)
    model = root / "plant" / "model.c"
    model.write_text(model.read_text() + "\nstatic int unused_helper(void) { return 1; }\n")
    monkeypatch.setattr(fmus, "FMU_ROOT", root)
    monkeypatch.setenv("CYCLE_RUNNER_MINGW_CC", "no-such-compiler")  # linux64 alone: quicker
    monkeypatch.setenv("CYCLE_RUNNER_WERROR", "1")
    assert "-Werror" in fmus.compile_flags("linux64")
    with pytest.raises(BuildError, match="unused_helper"):
        build_fmu("plant", N, build_dir=tmp_path / "build")
    monkeypatch.delenv("CYCLE_RUNNER_WERROR")
    assert "-Werror" not in fmus.compile_flags("linux64") and "-Wall" in fmus.compile_flags("linux64")
    built = build_fmu("plant", N, build_dir=tmp_path / "build")
    assert built.path.is_file() and built.platforms == ("linux64",)


def _rezip(folder: Path, path: Path) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for p in folder.rglob("*"):
            if p.is_file():
                z.write(p, p.relative_to(folder).as_posix())
    return path


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_sources_rebuild_with_fmpys_builder(version, tmp_path):
    """fmpy compile: FMI 2.0 from the modelDescription's SourceFiles, FMI 3.0 from
    sources/buildDescription.xml (its NDOF definition included); the rebuilt plant steps
    to the same numbers as the shipped binary."""
    from fmpy.build import build_platform_binary
    from fmpy.simulation import simulate_fmu

    built = build_fmu("plant", N, fmi_version=version)
    unzipped = Path(extract(str(built.path), unzipdir=str(tmp_path / "fmu")))
    folder = "linux64" if version == "2.0" else "x86_64-linux"
    library = unzipped / "binaries" / folder / "CycleRunnerPlant.so"
    library.unlink()
    if version == "3.0":
        bd = ET.parse(unzipped / "sources" / "buildDescription.xml").getroot()
        files = [f.get("name") for f in bd.iter("SourceFile")]
        assert "fmi3_layer.c" in files and "variables.c" in files and "fmi2_layer.c" not in files
        assert [(d.get("name"), d.get("value")) for d in bd.iter("PreprocessorDefinition")] == [("NDOF", str(N))]
    build_platform_binary(str(unzipped.resolve()))
    assert library.is_file()
    rebuilt = _rezip(unzipped, tmp_path / "rebuilt.fmu")
    arm = two_link_arm()
    sv = {s.name: v for s, v in built.model.assignments(plant_parameters(arm, [0.5, 0.5]))}
    sv.update({"tau[1]": 3.0, "tau[2]": -1.0})
    runs = [simulate_fmu(str(p), start_values=sv, stop_time=0.2, step_size=1e-3, output=["q_link[1]", "q[2]"])
            for p in (built.path, rebuilt)]
    assert np.ptp(runs[0]["q_link[1]"]) > 1e-3
    for name in ("q_link[1]", "q[2]"):
        assert np.allclose(runs[0][name], runs[1][name], rtol=1e-12, atol=0)


def _listed_sources(unzipped: Path, version: str) -> tuple[list[str], list[str]]:
    """The C files an importer compiles (FMI 2.0: the first SourceFiles; FMI 3.0:
    buildDescription.xml) and the -D definitions it passes."""
    if version == "2.0":
        md = ET.parse(unzipped / "modelDescription.xml").getroot()
        listing = next(el.find("SourceFiles") for el in md if el.find("SourceFiles") is not None)
        return [f.get("name") for f in listing], []
    bd = ET.parse(unzipped / "sources" / "buildDescription.xml").getroot()
    return ([f.get("name") for f in bd.iter("SourceFile")],
            [f"-D{d.get('name')}={d.get('value')}" for d in bd.iter("PreprocessorDefinition")])


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("kind", fmus.KINDS)
def test_every_fmu_compiles_from_its_own_listed_sources(kind, version, tmp_path):
    """The shipped sources/ hold every file the build used (the call bodies in fmu/common/
    included), the source list names every .c there, and those files alone, with only the
    definitions listed (FMI 2.0 lists none: variables.h defines NDOF), compile warning-free
    to a library exporting the version's API."""
    built = build_fmu(kind, N, fmi_version=version)
    unzipped = Path(extract(str(built.path), unzipdir=str(tmp_path / "fmu")))
    shipped = {p.name for p in (unzipped / "sources").iterdir()}
    assert {p.name for p in (FMU_ROOT / "common").iterdir() if p.suffix in (".c", ".h")} <= shipped
    listed, defines = _listed_sources(unzipped, version)
    assert sorted(listed) == sorted(n for n in shipped if n.endswith(".c"))
    assert {"layer.c", "fmu_state.c", "model_exchange.c", "layer_checks.c"} <= set(listed)
    library = tmp_path / "rebuilt.so"
    src = unzipped / "sources"
    cmd = [fmus.find_compiler(), *fmus.CFLAGS, "-fPIC", "-Werror", *defines,
           "-I", str(src), *[str(src / f) for f in listed], "-o", str(library), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    lib = ctypes.CDLL(str(library))
    api = (["fmi2Instantiate", "fmi2DoStep", "fmi2GetFMUstate", "fmi2SerializeFMUstate"] if version == "2.0"
           else ["fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFMUState", "fmi3SerializeFMUState"])
    assert [name for name in api if not hasattr(lib, name)] == []


def _outputs_structure(built) -> dict[str, set[str]]:
    with zipfile.ZipFile(built.path) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    names = [sv.get("name") for sv in md.find("ModelVariables")]
    out = {}
    for u in md.find("ModelStructure").find("Outputs"):
        deps = u.get("dependencies")
        assert deps is not None  # declared, not "depends on everything"
        out[names[int(u.get("index")) - 1]] = {names[int(i) - 1] for i in deps.split()}
    return out


def test_model_structure_declares_each_outputs_own_dependencies():
    plant = _outputs_structure(build_fmu("plant", N))
    assert plant["q[2]"] == {"q_motor[2]"} and plant["dq[1]"] == {"dq[1]"}
    assert plant["tool[1]"] == {"q_link[1]", "q_link[2]"}
    assert plant["tau_applied[2]"] == {"tau[2]"} and plant["saturated[1]"] == {"tau[1]"}
    assert not any("F_contact" in n for deps in plant.values() for n in deps)
    controller = _outputs_structure(build_fmu("controller", N))
    assert controller and all(deps == set() for deps in controller.values())


def test_declared_dependencies_are_the_ones_the_c_has():
    """Perturb each input in turn and read every output, without a step: Model Exchange for
    the plant (at t = 0.3 s, where the torque error's sine is not 0), step mode for the
    controller. No output changes that does not declare the input; every declared one
    changes (but `saturated`, a 0/1 flag that changes only across tau_max)."""
    arm = two_link_arm()
    cases = [("plant", plant_parameters(arm, [0.5, 0.5], torque_error_amplitude=0.2, torque_error_shape=1),
              {"tau": [2.0, -1.0], "F_contact": [1.0, 0.5, -2.0]}),
             ("controller", controller_parameters(arm, LAWS["fastsmc"], {"lambda": 5.0}),
              {"q": [0.4, 0.6], "dq": [0.1, 0.0], "q_ref": [0.5, 0.5], "dq_ref": [0.1, 0.2], "ddq_ref": [0.0, 1.0]})]
    seen = {}
    for kind, params, inputs in cases:
        built = build_fmu(kind, N)
        declared = _outputs_structure(built)
        scalars = built.model.scalars()
        vr = {s.name: s.vr for s in scalars}
        cls = FMU2Model if kind == "plant" else FMU2Slave
        fmu = cls(guid=built.guid, unzipDirectory=extract(str(built.path)),
                  modelIdentifier=built.model.model_name, instanceName=kind)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for s, v in built.model.assignments(params | inputs):
            {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}[s.type]([s.vr], [v])
        fmu.exitInitializationMode()
        if kind == "plant":
            fmu.newDiscreteStates()
            fmu.enterContinuousTimeMode()
            fmu.setTime(0.3)
        else:
            fmu.doStep(0.0, 1e-3)
        outputs = [s.name for s in scalars if s.causality == "output"]
        base = dict(zip(outputs, fmu.getReal([vr[n] for n in outputs])))
        changes = set()
        for s, v in built.model.assignments(inputs):
            fmu.setReal([s.vr], [v + 0.1])
            now = dict(zip(outputs, fmu.getReal([vr[n] for n in outputs])))
            fmu.setReal([s.vr], [v])
            for name in outputs:
                if now[name] != base[name]:
                    assert s.name in declared[name], f"{kind}: {name} reads {s.name}, undeclared"
                    changes.add((name, s.name))
                elif s.name in declared[name]:
                    assert name.startswith("saturated["), f"{kind}: {name} declares {s.name}, unread"
        seen[kind] = changes
        fmu.terminate()
        fmu.freeInstance()
    assert seen["plant"] == {(f"{o}[{i}]", f"tau[{i}]") for o in ("tau_applied", "tau_error")
                             for i in range(1, N + 1)}
    assert seen["controller"] == set()
