"""Reference results inside each delivered FMU, in the style of the FMI cross-check rules:
``documentation/cross-check/`` holds ``<model>_in.csv`` (the inputs over the run; none for
the player, which has no inputs), ``<model>_ref.csv`` (every output at every communication
point), ``<model>_ref.opt`` (start and stop time, step, relative tolerance) and a
ReadMe.md. The reference is the FMU's own run in fmpy (simulate_fmu, start values only,
the input file), so an importer that replays the input on the same step gets it back:
bit for bit on the platform it was made on, within the tolerance on another.

The inputs exercise the FMU around its start values for 0.1 s at 1 ms: the plant gets the
torque holding its start pose plus 0.5 N m at 20 Hz on every joint and a contact force
ramping to (-3, -4, 0) N; the controller a 1 mrad, 20 Hz wobble of the measured angles
(with its rate) about its start pose and its start reference.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from ..fmus import BuiltFMU

START, STOP, STEP, REL_TOL = 0.0, 0.1, 1e-3, 1e-6
FOLDER = "documentation/cross-check"


def _start(built: BuiltFMU, base: str) -> np.ndarray:
    return np.array([float(s.start) for s in built.model.scalars() if s.base == base])


def inputs(built: BuiltFMU) -> np.ndarray | None:
    """The input signals as a structured array (time and one field per input scalar), or
    None for an FMU without inputs."""
    t = np.arange(int(round((STOP - START) / STEP)) + 1) * STEP + START
    w = 2 * np.pi * 20.0
    cols: dict[str, np.ndarray] = {}
    if built.kind == "plant":
        for k, tau in enumerate(_start(built, "tau")):
            cols[f"tau[{k + 1}]"] = tau + 0.5 * np.sin(w * t)
        for k, f in enumerate((-3.0, -4.0, 0.0)):
            cols[f"F_contact[{k + 1}]"] = f * t / STOP
    elif built.kind == "controller":
        for k, q in enumerate(_start(built, "q")):
            cols[f"q[{k + 1}]"] = q + 1e-3 * np.sin(w * t)
            cols[f"dq[{k + 1}]"] = 1e-3 * w * np.cos(w * t)
        for base in ("q_ref", "dq_ref", "ddq_ref"):
            for k, x in enumerate(_start(built, base)):
                cols[f"{base}[{k + 1}]"] = np.full_like(t, x)
    else:
        return None
    data = np.zeros(len(t), dtype=[("time", float)] + [(name, float) for name in cols])
    data["time"] = t
    for name, x in cols.items():
        data[name] = x
    return data


def csv_text(data: np.ndarray) -> str:
    """A structured array as CSV: names in double quotes, values by repr (round trip)."""
    names = data.dtype.names
    lines = [",".join(f'"{n}"' for n in names)]
    lines += [",".join(repr(float(row[n])) for n in names) for row in data]
    return "\n".join(lines) + "\n"


def options_text() -> str:
    return f"StartTime, {START!r}\nStopTime, {STOP!r}\nStepSize, {STEP!r}\nRelTol, {REL_TOL!r}\n"


def simulate(path: Path, data: np.ndarray | None, outputs: list[str]) -> np.ndarray:
    """fmpy's run of the FMU at `path` with the cross-check settings."""
    from fmpy import simulate_fmu
    return simulate_fmu(str(path), start_time=START, stop_time=STOP, step_size=STEP,
                        output_interval=STEP, input=data, output=outputs, fmi_type="CoSimulation")


def cross_check_files(built: BuiltFMU) -> dict[str, bytes]:
    """The cross-check files of an FMU, by name under documentation/cross-check/."""
    name = built.model.model_name
    data = inputs(built)
    outputs = [s.name for s in built.model.scalars() if s.causality == "output"]
    result = simulate(built.path, data, outputs)
    files = {f"{name}_ref.csv": csv_text(result).encode(), f"{name}_ref.opt": options_text().encode()}
    if data is not None:
        files[f"{name}_in.csv"] = csv_text(data).encode()
    files["ReadMe.md"] = (
        f"# Reference results of {name}\n\n"
        f"Made by cycle-runner with fmpy's simulate_fmu (co-simulation, FMI 2.0): the FMU from its "
        f"start values, {'the inputs of ' + name + '_in.csv' if data is not None else 'no inputs'}, "
        f"from {START} s to {STOP} s at {STEP} s; every output at every communication point in "
        f"{name}_ref.csv. Replaying the input on the same step reproduces it bit for bit on the "
        f"platform it was made on (linux64); compare with a relative tolerance of {REL_TOL} "
        f"elsewhere.\n").encode()
    return files


def add_cross_check(built: BuiltFMU, dest: Path) -> Path:
    """Copy the FMU to `dest` with its cross-check files under documentation/cross-check/."""
    files = cross_check_files(built)
    with tempfile.TemporaryDirectory() as tmp:
        part = Path(tmp) / dest.name
        shutil.copyfile(built.path, part)
        with zipfile.ZipFile(part, "a", zipfile.ZIP_DEFLATED) as z:
            for name, data in files.items():
                z.writestr(f"{FOLDER}/{name}", data)
        shutil.copyfile(part, dest)
    return dest
