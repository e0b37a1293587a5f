"""A plain fmpy master for FMUs wired name for name, from their start values only.

It imports nothing of cycle_runner: it reads each FMU's modelDescription.xml with fmpy,
connects every input to the output of the same name on another FMU, and steps them all
(Jacobi: every FMU steps on the others' outputs at t_k; or Gauss-Seidel in the given
order), as any importer would. Time is t_k = k h_ns / 1e9, as libcosim and the project's
master count it. Only values an importer would set are set: the connected inputs.
"""
from __future__ import annotations

import shutil
import tempfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Plain:
    def __init__(self, paths: dict[str, str]):
        self.names = list(paths)
        self.md, self.slaves, self._dirs = {}, {}, []
        for name, path in paths.items():
            md = read_model_description(path)
            unzip = extract(path, unzipdir=tempfile.mkdtemp(prefix=f"plain-{name}-"))
            self._dirs.append(unzip)
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            slave.instantiate()
            self.md[name], self.slaves[name] = md, slave
        outputs = {}
        for name in self.names:
            for v in self.md[name].modelVariables:
                if v.causality == "output":
                    outputs[v.name] = (name, v.valueReference)
        # (sink fmu, sink vr, source fmu, source vr) for every connected input
        self.links = [(name, v.valueReference, *outputs[v.name])
                      for name in self.names for v in self.md[name].modelVariables
                      if v.causality == "input" and v.name in outputs and outputs[v.name][0] != name]

    def vrs(self, fmu: str, base: str) -> list[int]:
        return [v.valueReference for v in self.md[fmu].modelVariables
                if v.name == base or v.name.startswith(base + "[")]

    def _transfer(self, into: str | None = None) -> None:
        values = {(src, vr): self.slaves[src].getReal([vr])[0] for _, _, src, vr in self.links}
        for sink, svr, src, vr in self.links:
            if into is None or sink == into:
                self.slaves[sink].setReal([svr], [values[(src, vr)]])

    def run(self, steps: int, step_ns: int, record: dict[str, tuple[str, str]],
            coupling: str = "jacobi") -> dict[str, np.ndarray]:
        """Initialise (two rounds of transfers in initialisation mode, as libcosim and Ecos
        do), then step; returns each recorded (fmu, variable) at t_0..t_N."""
        for s in self.slaves.values():
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        for _ in range(2):
            self._transfer()
        for s in self.slaves.values():
            s.exitInitializationMode()
        self._transfer()
        rec_vrs = {key: (fmu, self.vrs(fmu, base)) for key, (fmu, base) in record.items()}
        out = {key: np.empty((steps + 1, len(v))) for key, (_, v) in rec_vrs.items()}
        for key, (fmu, v) in rec_vrs.items():
            out[key][0] = self.slaves[fmu].getReal(v)
        for k in range(steps):
            t, h = k * step_ns / 1e9, (k + 1) * step_ns / 1e9 - k * step_ns / 1e9
            if coupling == "jacobi":
                for s in self.slaves.values():
                    s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                self._transfer()
            else:
                for name in self.names:
                    self._transfer(into=name)
                    self.slaves[name].doStep(currentCommunicationPoint=t, communicationStepSize=h)
                self._transfer()
            for key, (fmu, v) in rec_vrs.items():
                out[key][k + 1] = self.slaves[fmu].getReal(v)
        return out

    def free(self) -> None:
        for s in self.slaves.values():
            try:
                s.terminate()
            except Exception:
                pass
            s.freeInstance()
        for d in self._dirs:
            shutil.rmtree(d, ignore_errors=True)
