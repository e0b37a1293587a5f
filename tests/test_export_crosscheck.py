"""Each delivered FMU carries reference results in the style of the FMI cross-check rules
(documentation/cross-check/: <model>_in.csv, <model>_ref.csv, <model>_ref.opt); replaying
them through fmpy, with nothing but the FMU's own files, gives the reference back."""
from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from cycle_runner.cli import main

MODELS = ("CycleRunnerPlant", "CycleRunnerController", "CycleRunnerPlayer")


@pytest.fixture(scope="module")
def delivered(tmp_path_factory):
    out = tmp_path_factory.mktemp("delivered")
    assert main(["build", "--ndof", "2", "--out", str(out)]) == 0
    return out


def _read(z: zipfile.ZipFile, name: str) -> np.ndarray:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(z.read(f"documentation/cross-check/{name}"))
        return read_csv(str(path))


@pytest.mark.parametrize("model", MODELS)
def test_replaying_the_input_gives_the_reference_back(delivered, model):
    path = delivered / f"{model}.fmu"
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        opt = dict(line.split(",") for line in z.read(f"documentation/cross-check/{model}_ref.opt")
                   .decode().splitlines())
        ref = _read(z, f"{model}_ref.csv")
        data = _read(z, f"{model}_in.csv") if f"documentation/cross-check/{model}_in.csv" in names else None
    assert (data is None) == (model == "CycleRunnerPlayer")    # the player has no inputs
    opt = {k.strip(): float(v) for k, v in opt.items()}
    assert opt == {"StartTime": 0.0, "StopTime": 0.1, "StepSize": 0.001, "RelTol": 1e-6}
    outputs = [n for n in ref.dtype.names if n != "time"]
    result = simulate_fmu(str(path), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                          step_size=opt["StepSize"], output_interval=opt["StepSize"], input=data,
                          output=outputs)
    assert len(result) == len(ref) == 101
    for name in outputs:
        assert np.array_equal(result[name], ref[name]), name      # same binary: bit for bit


def test_the_references_exercise_the_fmus(delivered):
    with zipfile.ZipFile(delivered / "CycleRunnerPlant.fmu") as z:
        plant = _read(z, "CycleRunnerPlant_ref.csv")
    with zipfile.ZipFile(delivered / "CycleRunnerController.fmu") as z:
        ctrl = _read(z, "CycleRunnerController_ref.csv")
    # the 0.5 N m wobble and the push move the arm; the 1 mrad wobble moves the torque
    assert 1e-6 < np.ptp(plant["q[1]"]) < 1e-1
    assert np.ptp(plant["tau_applied[1]"]) > 0.9
    assert np.ptp(ctrl["tau[1]"]) > 1e-3
