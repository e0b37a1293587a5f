"""The controller + plant cycle in a third engine: Ecos (ecospy 0.7.2, NTNU-IHB).

The same two FMUs, wired name for name as in cycle_runner.cosim: plant ``q[i]``,
``dq[i]`` -> controller ``q[i]``, ``dq[i]``; controller ``tau[i]`` -> plant
``tau[i]``. Parameters go in as values set on the simulation before ``init``
(Ecos caches a set and applies it at the instance's next ``apply_sets``,
which is in initialisation mode). The runner's inputs (``q_ref``, ``dq_ref``,
``ddq_ref`` of the controller, ``F_contact`` of the plant) are set from
Python before each macro-step; the plant's outputs and both ``tau`` are read
after it.

What Ecos does (from Ecos's simulation.cpp and fixed_step_algorithm.cpp; the
behaviour of ecospy 0.7.2 is checked bit for bit against an fmpy loop in
tests/test_third_engine.py):

- initialisation: enterInitializationMode of every instance, then as many
  rounds as there are instances (2) of apply sets / apply gets / transfer
  over the connections, then exitInitializationMode, gets, one more
  transfer and sets. Values set before ``init`` (parameters, the first
  reference row) reach the FMUs in the first round, so the controller leaves
  initialisation with the plant's start outputs and the first reference row
  as inputs: the tau the plant holds over step 1 is the start pose's.
- every macro-step: each instance (in parallel) applies its pending sets,
  steps from t_k and reads its outputs; then the connections are transferred.
  That is Jacobi with a one-step delay of tau: CoSimulation(coupling='jacobi').
- time is a double accumulated by addition: t_{k+1} = t_k + h, and every
  doStep gets the step size h itself (see ecos_time_grid). The fmpy master
  (and libcosim) count whole nanoseconds, t_k = k h_ns / 1e9 and
  h_k = t_{k+1} - t_k. At 1 ms the two grids differ by rounding (t by up to
  3.4e-12 s after 20 s, as the sum drifts; h by up to the ulp of t); that is
  the only difference between the engines (on a dyadic step such as 2^-9 s
  both grids are exact and the engines agree bit for bit).
- FMU status codes are discarded: ecospy 0.7.2's FMI 2 slave returns a
  bool that Ecos's model instance ignores, and ``init`` returns True even
  if exitInitializationMode failed. A refused fmi2SetReal (e.g. a NaN input)
  leaves the old value in place and the run goes on. The runner therefore
  (1) initialises both FMUs once in fmpy with the same parameters (precheck),
  which raises a clean CosimError; (2) refuses non-finite inputs, and inputs
  outside their bounds in the variable list, before it sets them; (3) checks after each run that the plant kept moving (an FMU
  whose doStep failed stays in its error state and its outputs freeze: q
  and dq both unchanged over a step while |dq| h is far above q's ulp; dq is
  never quantised, so an encoder's coarse q does not trip it).
  An error of the controller's doStep is not detectable this way.

Cost (2-link arm, this machine): Ecos's own macro-step ~18-20 us with both
FMUs; with the runner's six reference sets and eight reads a step (bound
ctypes prototypes, identifiers encoded once) ~33-35 us, ~0.7 s for 20 s at 1 ms.
"""
from __future__ import annotations

import ctypes
import time
from typing import Mapping

import numpy as np

from .cosim import EngineResult, precheck as precheck_fmus, runner_inputs
from .fmus import BuiltFMU


class EcosError(RuntimeError):
    """Ecos refused a call, an input could not be fed, or an FMU stopped in a run."""


def ecos_time_grid(steps: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The communication points t_k and step sizes h_k the FMUs see under Ecos.

    Ecos keeps a double clock and adds the step size to it after every
    macro-step (``currentTime_ = currentTime_ + stepSize_``); each doStep gets
    ``stepSize_`` itself.
    """
    t = np.empty(steps + 1)
    acc = 0.0
    for k in range(steps + 1):
        t[k] = acc
        acc = acc + float(step)
    return t[:-1], np.full(steps, float(step))


def _dll():
    from ecospy.lib import dll
    return dll


def _last_error() -> str:
    try:
        from ecospy import EcosLib
        return EcosLib.get_last_error()
    except Exception:  # the message is a courtesy; never mask the original failure
        return ""


def _bind(name: str, restype, *argtypes):
    # Own prototypes on the shared CDLL: ecospy's wrapper sets argtypes on the same
    # function objects, so bind fresh function pointers instead of touching those.
    fn = ctypes.CFUNCTYPE(restype, *argtypes)(ctypes.cast(getattr(_dll(), name), ctypes.c_void_p).value)
    return fn


class EcosSystem:
    """Controller and plant FMUs in one Ecos simulation, ready to step (one run)."""

    def __init__(self, controller: BuiltFMU, plant: BuiltFMU,
                 controller_parameters: Mapping[str, object],
                 plant_parameters: Mapping[str, object],
                 step: float = 1e-3, log_level: str = "err", precheck: bool = True):
        from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

        if plant.ndof != controller.ndof:
            raise ValueError("plant and controller are built for different numbers of joints")
        if not (step > 0 and np.isfinite(step)):
            raise ValueError(f"step {step} s must be positive")
        EcosLib.set_log_level(log_level)
        if precheck:
            precheck_fmus(controller, plant, controller_parameters, plant_parameters)
        self.ndof = n = plant.ndof
        self.step = float(step)
        self.controller, self.plant = controller, plant
        # The structure lives as long as the simulation (it holds the loaded models).
        self._structure = structure = EcosSimulationStructure()
        self.sim = None
        structure.add_model("plant", str(plant.path))
        structure.add_model("controller", str(controller.path))
        for base_out, base_in, src, dst, size in (("q", "q", "plant", "controller", n),
                                                  ("dq", "dq", "plant", "controller", n),
                                                  ("F_sensor", "F_sensor", "plant", "controller", 3),
                                                  ("tau", "tau", "controller", "plant", n)):
            for i in range(1, size + 1):
                structure.make_real_connection(f"{src}::{base_out}[{i}]", f"{dst}::{base_in}[{i}]")
        self.sim = EcosSimulation(structure=structure, step_size=self.step)
        self._handle = self.sim.sim
        self._set_real = _bind("ecos_simulation_set_real", ctypes.c_bool, ctypes.c_void_p,
                               ctypes.c_char_p, ctypes.c_double)
        self._get_real = _bind("ecos_simulation_get_real", ctypes.c_bool, ctypes.c_void_p,
                               ctypes.c_char_p, ctypes.POINTER(ctypes.c_double))
        self._step = _bind("ecos_simulation_step", ctypes.c_double, ctypes.c_void_p, ctypes.c_size_t)
        self._set_values("plant", plant, plant_parameters)
        self._set_values("controller", controller, controller_parameters)
        mp, mc = plant.model, controller.model
        self._id_ref = [f"controller::{s.name}".encode() for b in ("q_ref", "dq_ref", "ddq_ref")
                        for s in mc.scalars() if s.base == b]
        self._id_force = [f"plant::{s.name}".encode() for s in mp.scalars() if s.base == "F_contact"]
        # the inputs' bounds, by column, as the FMUs refuse values outside them
        self._input_bounds = {
            "reference": np.array([(s.min, s.max) for b in ("q_ref", "dq_ref", "ddq_ref")
                                   for s in mc.scalars() if s.base == b], dtype=float).T,
            "F_contact": np.array([(s.min, s.max) for s in mp.scalars() if s.base == "F_contact"], dtype=float).T,
        }
        self._observed = {
            "q": [f"plant::{s.name}".encode() for s in mp.scalars() if s.base == "q"],
            "dq": [f"plant::{s.name}".encode() for s in mp.scalars() if s.base == "dq"],
            "tau": [f"controller::{s.name}".encode() for s in mc.scalars() if s.base == "tau"],
            "plant_tau": [f"plant::{s.name}".encode() for s in mp.scalars() if s.base == "tau"],
        }
        self._order = [ident for ids in self._observed.values() for ident in ids]
        self.steps_done = 0

    def _set_values(self, instance: str, built: BuiltFMU, values: Mapping[str, object]) -> None:
        sim = self.sim
        setters = {"Real": sim.set_real, "Integer": sim.set_integer, "Boolean": sim.set_bool,
                   "String": sim.set_string}
        for s, v in built.model.assignments(values):
            try:
                setters[s.type](f"{instance}::{s.name}", v)
            except Exception as exc:  # ecospy raises a bare Exception with Ecos's message
                raise EcosError(f"setting {instance}::{s.name} = {v!r} refused: {exc}") from None

    def _read(self, out: np.ndarray) -> None:
        v = ctypes.c_double()
        ref = ctypes.byref(v)
        h, get = self._handle, self._get_real
        for j, ident in enumerate(self._order):
            if not get(h, ident, ref):
                raise EcosError(f"reading {ident.decode()} failed: {_last_error()}")
            out[j] = v.value

    def run(self, reference: np.ndarray, force: np.ndarray | None = None) -> EngineResult:
        """Step len(reference) macro-steps from t = 0 (one run per system).

        reference: (N, 3n) rows [q_ref, dq_ref, ddq_ref] at t_k, set before
        macro-step k; force: (N, 3) contact force in N, or None for zero.
        """
        if self.steps_done:
            raise RuntimeError("an EcosSystem runs once; build a new one for another run")
        n = self.ndof
        reference, force = runner_inputs(reference, force, n)
        steps = reference.shape[0]
        # Ecos would drop a value the FMU refuses and keep the old one: refuse it here.
        for name, block in (("reference", reference), ("F_contact", force)):
            bad = np.flatnonzero(~np.all(np.isfinite(block), axis=1))
            if bad.size:
                k = int(bad[0])
                raise EcosError(f"{name} row {k} (t = {k * self.step:.4f} s) is not finite: {block[k]}")
            lo, hi = self._input_bounds[name]
            bad = np.flatnonzero(np.any((block < lo) | (block > hi), axis=1))
            if bad.size:
                k = int(bad[0])
                raise EcosError(f"{name} row {k} (t = {k * self.step:.4f} s) is outside the inputs' "
                                f"bounds [{lo.min():g}, {hi.max():g}]: {block[k]}")
        h, set_real, step = self._handle, self._set_real, self._step
        id_ref, id_force = self._id_ref, self._id_force
        ref_rows, force_rows = reference.tolist(), force.tolist()
        force_changes = [True] + np.any(force[1:] != force[:-1], axis=1).tolist()
        # The first reference row (and force) as values before init: the controller leaves
        # initialisation with them, so its initial tau is the one for the start pose.
        for ident, x in zip(id_ref, ref_rows[0]):
            set_real(h, ident, x)
        for ident, x in zip(id_force, force_rows[0]):
            set_real(h, ident, x)
        if not self.sim.init(0.0):
            raise EcosError(f"Ecos initialisation failed: {_last_error()}")
        samples = np.empty((steps + 1, len(self._order)))
        self._read(samples[0])
        read = self._read
        t0 = time.perf_counter()
        for k in range(steps):
            for ident, x in zip(id_ref, ref_rows[k]):
                set_real(h, ident, x)
            if force_changes[k]:
                for ident, x in zip(id_force, force_rows[k]):
                    set_real(h, ident, x)
            step(h, 1)
            read(samples[k + 1])
        wall = time.perf_counter() - t0
        self.steps_done = steps
        return self._collect(samples, steps, wall)

    def _collect(self, samples: np.ndarray, steps: int, wall: float) -> EngineResult:
        out, j = {}, 0
        for name, ids in self._observed.items():
            out[name] = samples[:, j:j + len(ids)]
            j += len(ids)
        t = np.concatenate([ecos_time_grid(steps, self.step)[0], [self.sim.get_time()]])
        # Samples are read after init and after every step: plant q, dq at t_k; the
        # controller's tau after its step k - 1; the plant's tau input after the transfer
        # that follows step k - 1, i.e. the tau it holds over step k.
        result = EngineResult(time=t, q=out["q"].copy(), dq=out["dq"].copy(), tau=out["tau"][1:].copy(),
                            plant_tau=out["plant_tau"][:-1].copy(), wall_time=wall, steps=steps)
        self._check_plant_moved(result)
        return result

    def _check_plant_moved(self, r: EngineResult) -> None:
        """An FMU whose doStep failed keeps its outputs; Ecos does not say so. Detect the plant's."""
        moved = np.abs(r.dq[:-1]) * self.step > 64 * np.spacing(np.abs(r.q[:-1]) + 1.0)
        frozen = moved & (r.q[1:] == r.q[:-1]) & (r.dq[1:] == r.dq[:-1])
        rows = np.flatnonzero(np.any(frozen, axis=1))
        if rows.size:
            k = int(rows[0])
            raise EcosError(f"the plant's outputs froze in step {k} (t = {r.time[k]:.4f} s) while "
                            f"dq = {r.dq[k]}: its doStep failed (Ecos ignores FMU status codes)")

    def free(self) -> None:
        sim = getattr(self, "sim", None)
        if sim is not None and sim.sim is not None:
            try:
                sim.terminate()
            except Exception:
                pass
            sim.free()
        if getattr(self, "_structure", None) is not None:
            self._structure.free()
            self._structure = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


def run_ecos(controller: BuiltFMU, plant: BuiltFMU, controller_parameters: Mapping[str, object],
             plant_parameters: Mapping[str, object], reference: np.ndarray,
             force: np.ndarray | None = None, step: float = 1e-3) -> EngineResult:
    """One run of len(reference) steps of the cycle in Ecos."""
    with EcosSystem(controller, plant, controller_parameters, plant_parameters, step=step) as system:
        return system.run(reference, force)
