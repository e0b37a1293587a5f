"""The controller + plant cycle in a second engine: DNV's libcosim (libcosimpy).

The same two FMUs, wired name for name as in cycle_runner.cosim: plant ``q[i]``,
``dq[i]`` -> controller ``q[i]``, ``dq[i]``; controller ``tau[i]`` -> plant
``tau[i]``. Parameters go in as libcosim initial values (Real, Integer,
Boolean). The runner's inputs (``q_ref``, ``dq_ref``, ``ddq_ref`` of the
controller, ``F_contact`` of the plant) are fed from Python through an
override manipulator before each macro-step; a buffered time-series observer
records the plant's outputs and both ``tau``.

What libcosim does (from libcosim's fixed_step_algorithm source; the
behaviour of libcosimpy 0.0.6 is checked bit for bit against the fmpy master
and an fmpy loop in tests/test_second_engine.py):

- initialisation: setup + enterInitializationMode of both, then N (= 2)
  rounds of get outputs / transfer while in initialisation mode, then
  exitInitializationMode of both and one more transfer. With these FMUs the
  controller's tau after exitInitializationMode (evaluated with its inputs
  at their values then) is what the plant holds over its first step.
- every macro-step: the override manipulator applies its values, both FMUs
  step in parallel from t_k on their inputs, then the outputs are transferred.
  That is Jacobi with a one-step delay of tau: CoSimulation(coupling='jacobi').
- time is an int64 count of nanoseconds: the FMUs see
  t_k = double(k * step_ns) / 1e9 and h_k = t_{k+1} - t_k, not k * h and h.
  That is the only difference from the fmpy master's Jacobi mode.
- libcosim initialises lazily on the first step, so nothing can be read
  before it; the observer's sample of step 0 holds the values after
  initialisation (plant outputs at t_0).
- an FMU error during that initialisation aborts the process (libcosim throws
  it from a worker thread); the runner therefore first initialises both FMUs
  once in fmpy with the same parameters (precheck), which raises a clean
  CosimError instead. Errors in later steps come back as LibcosimError.

libcosimpy's own wrappers rebuild a ctypes prototype per call, and its
time-series reader trims the result by the number of zero step numbers it
finds (taking them for unused slots), so a series read from step 0 loses its
last sample; the two calls of the step loop and the sample read therefore go
through prototypes bound once here, on libcosimc's C API.

Cost (benchmarks/step_cost.py): libcosim's macro-step ~12 us with both FMUs;
the six reference overrides add ~8-9 us a step (libcosim looks each variable
up and installs a modifier per call), so a Python-fed run costs ~21 us a step.
"""
from __future__ import annotations

import ctypes
import time
from typing import Mapping

import numpy as np

from .cosim import EngineResult, precheck as precheck_fmus, runner_inputs
from .fmus import BuiltFMU

STEP_NS_DEFAULT = 1_000_000

_SetReal = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                            ctypes.c_size_t, ctypes.c_void_p)
_Step = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int64)
_GetSamples = ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32,
                               ctypes.c_int64, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p,
                               ctypes.c_void_p)


class LibcosimError(RuntimeError):
    """libcosim refused a call or a step failed; carries libcosim's last error message."""


def libcosim_time_grid(steps: int, step_ns: int = STEP_NS_DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """The communication points t_k and step sizes h_k the FMUs see under libcosim.

    libcosim converts its int64 nanosecond clock with
    ``duration_cast<duration<double>>`` (count / 1e9) and passes
    ``to_double_duration(d, t) = t(k+1) - t(k)`` as the step size.
    """
    ticks = np.arange(steps + 1, dtype=np.int64) * int(step_ns)
    t = ticks.astype(float) / 1e9
    return t[:-1], np.diff(t)


def _lib():
    from libcosimpy._internal import libcosimc
    return libcosimc()


def _last_error() -> str:
    from libcosimpy._internal import get_last_error_message
    try:
        return get_last_error_message()
    except Exception:  # the message is a courtesy; never mask the original failure
        return ""


def _fn(proto, name: str):
    return proto(ctypes.cast(getattr(_lib(), name), ctypes.c_void_p).value)


def _address(ptr) -> int:
    return ctypes.cast(ptr, ctypes.c_void_p).value


class LibcosimSystem:
    """Controller and plant FMUs in one libcosim execution, ready to step."""

    def __init__(self, controller: BuiltFMU, plant: BuiltFMU,
                 controller_parameters: Mapping[str, object],
                 plant_parameters: Mapping[str, object],
                 step_ns: int = STEP_NS_DEFAULT, buffer_steps: int = 0, log_level: str = "ERROR",
                 precheck: bool = True):
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave

        log_output_level(getattr(CosimLogLevel, log_level))
        if plant.ndof != controller.ndof:
            raise ValueError("plant and controller are built for different numbers of joints")
        if precheck:
            precheck_fmus(controller, plant, controller_parameters, plant_parameters)
        self.ndof = plant.ndof
        self.step_ns = int(step_ns)
        self.controller, self.plant = controller, plant
        self.execution = ex = CosimExecution.from_step_size(self.step_ns)
        # Keep the slave objects alive as long as the execution.
        self._slaves = [CosimLocalSlave(fmu_path=str(plant.path), instance_name="plant"),
                        CosimLocalSlave(fmu_path=str(controller.path), instance_name="controller")]
        self.i_plant = ex.add_local_slave(self._slaves[0])
        self.i_ctrl = ex.add_local_slave(self._slaves[1])
        if self.i_plant < 0 or self.i_ctrl < 0:
            raise LibcosimError(f"adding the FMUs failed: {_last_error()}")
        self._set_initial(self.i_plant, plant, plant_parameters)
        self._set_initial(self.i_ctrl, controller, controller_parameters)
        mp, mc = plant.model, controller.model
        for base_out, base_in, src, dst, m_src, m_dst in (
                ("q", "q", self.i_plant, self.i_ctrl, mp, mc),
                ("dq", "dq", self.i_plant, self.i_ctrl, mp, mc),
                ("F_sensor", "F_sensor", self.i_plant, self.i_ctrl, mp, mc),
                ("tau", "tau", self.i_ctrl, self.i_plant, mc, mp)):
            for vr_out, vr_in in zip(m_src.vrs(base_out), m_dst.vrs(base_in), strict=True):
                if ex.connect_real_variables(src, vr_out, dst, vr_in) != 0:
                    raise LibcosimError(f"connecting {base_out} -> {base_in} failed: {_last_error()}")
        self.manipulator = CosimManipulator.create_override()
        ex.add_manipulator(self.manipulator)
        self.buffer_steps = int(buffer_steps)
        self.observer = CosimObserver.create_time_series(buffer_size=self.buffer_steps + 2) \
            if self.buffer_steps else CosimObserver.create_time_series()
        ex.add_observer(self.observer)
        self._observed = {
            "q": (self.i_plant, mp.vrs("q")), "dq": (self.i_plant, mp.vrs("dq")),
            "plant_tau": (self.i_plant, mp.vrs("tau")), "tau": (self.i_ctrl, mc.vrs("tau")),
        }
        for slave, vrs in self._observed.values():
            for vr in vrs:
                self.observer.start_time_series(slave, vr, CosimVariableType.REAL)
        self._vr_ref = np.ascontiguousarray(mc.vrs("q_ref") + mc.vrs("dq_ref") + mc.vrs("ddq_ref"),
                                            dtype=np.uint32)
        self._vr_force = np.ascontiguousarray(mp.vrs("F_contact"), dtype=np.uint32)
        self._set_real = _fn(_SetReal, "cosim_manipulator_slave_set_real")
        self._step = _fn(_Step, "cosim_execution_step")
        self._get_samples = _fn(_GetSamples, "cosim_observer_slave_get_real_samples")
        self._ex_ptr = _address(ex._CosimExecution__ptr)  # libcosimpy keeps it private
        self._man_ptr = _address(self.manipulator.ptr())
        self._obs_ptr = _address(self.observer.ptr())
        self.steps_done = 0

    def _set_initial(self, index: int, built: BuiltFMU, values: Mapping[str, object]) -> None:
        ex = self.execution
        setters = {"Real": ex.real_initial_value, "Integer": ex.integer_initial_value,
                   "Boolean": ex.boolean_initial_value, "String": ex.string_initial_value}
        for s, v in built.model.assignments(values):
            if not setters[s.type](index, s.vr, v):
                raise LibcosimError(f"initial value {s.name} = {v!r} refused: {_last_error()}")

    def run(self, reference: np.ndarray, force: np.ndarray | None = None) -> EngineResult:
        """Step len(reference) macro-steps from t = 0 (one run per system).

        reference: (N, 3n) rows [q_ref, dq_ref, ddq_ref] at t_k, applied before
        macro-step k; force: (N, 3) contact force in N, or None for zero.
        """
        if self.steps_done:
            raise RuntimeError("a LibcosimSystem runs once; build a new one for another run")
        n = self.ndof
        reference, force = runner_inputs(reference, force, n)
        steps = reference.shape[0]
        if self.buffer_steps and steps > self.buffer_steps:
            raise ValueError(f"the observer buffers {self.buffer_steps} steps, {steps} asked")
        # The first reference row as the controller's initial inputs, as the fmpy master
        # gives them: its initial tau (held over step 1 by the Jacobi coupling) is then the
        # one for the start pose.
        n_ = self.ndof
        self._set_initial(self.i_ctrl, self.controller, {
            "q_ref": reference[0, :n_], "dq_ref": reference[0, n_:2 * n_], "ddq_ref": reference[0, 2 * n_:]})
        set_real, step = self._set_real, self._step
        ex, man, ic, ip = self._ex_ptr, self._man_ptr, self.i_ctrl, self.i_plant
        vr_ref, n_ref = self._vr_ref.ctypes.data, len(self._vr_ref)
        vr_f = self._vr_force.ctypes.data
        rb, r_stride = reference.ctypes.data, reference.strides[0]
        fb, f_stride = force.ctypes.data, force.strides[0]
        # An override holds until changed: the force is set where it changes only.
        force_changes = [True] + np.any(force[1:] != force[:-1], axis=1).tolist()
        t0 = time.perf_counter()
        for k in range(steps):
            if set_real(man, ic, vr_ref, n_ref, rb + k * r_stride) != 0:
                raise LibcosimError(f"override of the reference at step {k} failed: {_last_error()}")
            if force_changes[k]:
                if set_real(man, ip, vr_f, 3, fb + k * f_stride) != 0:
                    raise LibcosimError(f"override of F_contact at step {k} failed: {_last_error()}")
            if step(ex, 1) != 0:
                self.steps_done = k
                raise LibcosimError(f"libcosim step {k} (t = {k * self.step_ns / 1e9:.4f} s) failed: "
                                    f"{_last_error()}")
        wall = time.perf_counter() - t0
        self.steps_done = steps
        return self._collect(steps, wall)

    def set_inputs(self, reference_row: np.ndarray, force_row: np.ndarray | None = None) -> None:
        """Override the runner's inputs (held until overridden again): [q_ref, dq_ref, ddq_ref], F."""
        row = np.ascontiguousarray(reference_row, dtype=float)
        if row.shape != (len(self._vr_ref),):
            raise ValueError(f"reference row must have {len(self._vr_ref)} values")
        if self._set_real(self._man_ptr, self.i_ctrl, self._vr_ref.ctypes.data, len(row),
                          row.ctypes.data) != 0:
            raise LibcosimError(f"override of the reference failed: {_last_error()}")
        f = np.zeros(3) if force_row is None else np.ascontiguousarray(force_row, dtype=float)
        if self._set_real(self._man_ptr, self.i_plant, self._vr_force.ctypes.data, 3, f.ctypes.data) != 0:
            raise LibcosimError(f"override of F_contact failed: {_last_error()}")

    def step_only(self, steps: int) -> float:
        """Step `steps` macro-steps in one libcosim call with the overrides unchanged: seconds."""
        t0 = time.perf_counter()
        if self._step(self._ex_ptr, steps) != 0:
            raise LibcosimError(f"libcosim step failed: {_last_error()}")
        self.steps_done += steps
        return time.perf_counter() - t0

    def samples(self, slave: int, vr: int, from_step: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(values, step numbers) of one observed Real from `from_step`, at most `count`."""
        values = np.zeros(count)
        step_numbers = np.zeros(count, dtype=np.int64)
        times = np.zeros(count, dtype=np.int64)
        got = self._get_samples(self._obs_ptr, slave, vr, from_step, count, values.ctypes.data,
                                step_numbers.ctypes.data, times.ctypes.data)
        if got < 0:
            raise LibcosimError(f"reading samples failed: {_last_error()}")
        return values[:got], step_numbers[:got]

    def _collect(self, steps: int, wall: float) -> EngineResult:
        out = {}
        for name, (slave, vrs) in self._observed.items():
            cols = []
            for vr in vrs:
                values, numbers = self.samples(slave, vr, 0, steps + 1)
                if len(values) != steps + 1 or not np.array_equal(numbers, np.arange(steps + 1)):
                    raise LibcosimError(f"observer returned {len(values)} samples of {name}, "
                                        f"{steps + 1} expected")
                cols.append(values)
            out[name] = np.column_stack(cols)
        t = np.arange(steps + 1, dtype=np.int64) * self.step_ns / 1e9
        # Sample j >= 1 is read from the FMUs after step j - 1: the controller's tau
        # after its step j - 1, the plant's tau input as it held it over step j - 1.
        return EngineResult(time=t, q=out["q"], dq=out["dq"], tau=out["tau"][1:],
                              plant_tau=out["plant_tau"][1:], wall_time=wall, steps=steps)


def run_libcosim(controller: BuiltFMU, plant: BuiltFMU, controller_parameters: Mapping[str, object],
                 plant_parameters: Mapping[str, object], reference: np.ndarray,
                 force: np.ndarray | None = None, step: float = 1e-3) -> EngineResult:
    """One run of len(reference) steps of the cycle in libcosim."""
    step_ns = int(round(step * 1e9))
    if abs(step_ns / 1e9 - step) > 1e-15:
        raise ValueError(f"step {step} s is not a whole number of nanoseconds")
    system = LibcosimSystem(controller, plant, controller_parameters, plant_parameters,
                            step_ns=step_ns, buffer_steps=reference.shape[0])
    return system.run(reference, force)
