"""The co-simulation master: steps the controller and the plant FMU through a cycle.

Both FMUs are FMI 2.0 co-simulation instances loaded with fmpy's FMU2Slave.
Connections are name for name: the controller's inputs ``q[i]``, ``dq[i]``,
``F_sensor[i]`` read the plant outputs of the same name, the plant's ``tau[i]`` reads the
controller's. The reference and the contact force come from the runner.

Coupling, per communication step from t_k to t_k + h:

- ``gauss-seidel`` (default): plant outputs at t_k -> controller, controller
  doStep, controller outputs -> plant, plant doStep. The plant sees tau(t_k).
- ``jacobi``: both FMUs step from t_k on the outputs the other had at t_k,
  so the plant sees the controller output of the previous step (what libcosim
  and most parallel masters do).

The step loop is the hot path: it calls the FMUs' C functions through ctypes
prototypes that take raw addresses, reads outputs straight into rows of
preallocated numpy blocks and does no allocation, dict lookup or string work.
"""
from __future__ import annotations

import ctypes
import itertools
import shutil
import tempfile
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

from .fmus import BuiltFMU

COUPLINGS = ("gauss-seidel", "jacobi")
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

# Raw prototypes: addresses are passed as plain integers.
_GetSetReal = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                               ctypes.c_void_p)
_DoStep = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                           ctypes.c_int)


class CosimError(RuntimeError):
    """An FMU returned a status worse than Warning; names the FMU, call and time."""

    def __init__(self, fmu: str, call: str, time: float, status: int, log: str, steps_done: int):
        self.fmu, self.call, self.time, self.status = fmu, call, time, status
        self.log, self.steps_done = log, steps_done
        detail = f": {log}" if log else ""
        super().__init__(f"{fmu}: {call} returned {STATUS_NAMES[status] if 0 <= status < 6 else status}"
                         f" at t = {time:.4f} s{detail}")


@dataclass
class FMULog:
    """Messages an FMU instance sent through the logger callback."""

    messages: list[tuple[int, str, str]] = field(default_factory=list)

    def last_error(self) -> str:
        for status, _category, text in reversed(self.messages):
            if status >= 3:
                return text
        return ""


# fmpy's logger proxy formats the FMU's variadic message in C and then calls one
# process-wide Python logger. That logger is this module-level function (never
# collected), and it routes each message by the instance's componentEnvironment.
_LOGS: dict[int, FMULog] = {}
_IDS = itertools.count(1)


def _route_log(env, instance_name, status, category, message) -> None:
    log = _LOGS.get(env or 0)
    if log is None:  # an instance this module did not create: print as fmpy would
        printLogMessage(env, instance_name, status, category, message)
        return
    log.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))


_ROUTE_LOG = fmi2CallbackLoggerTYPE(_route_log)


class FMUInstance:
    """One FMI 2.0 co-simulation instance with its variables addressed by name."""

    def __init__(self, built: BuiltFMU, instance_name: str):
        self.built = built
        self.name = instance_name
        self.log = FMULog()
        self._log_id = next(_IDS)
        _LOGS[self._log_id] = self.log
        self._unzip = extract(str(built.path), unzipdir=tempfile.mkdtemp(prefix=f"{instance_name}-"))
        self.slave = FMU2Slave(guid=built.guid, unzipDirectory=self._unzip,
                               modelIdentifier=built.model.model_name, instanceName=instance_name)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _ROUTE_LOG
        self._callbacks.componentEnvironment = self._log_id
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(ctypes.byref(self._callbacks))
        self.slave.instantiate(callbacks=self._callbacks)
        self.component = self.slave.component
        dll = self.slave.dll
        self.c_get_real = _GetSetReal(ctypes.cast(dll.fmi2GetReal, ctypes.c_void_p).value)
        self.c_set_real = _GetSetReal(ctypes.cast(dll.fmi2SetReal, ctypes.c_void_p).value)
        self.c_do_step = _DoStep(ctypes.cast(dll.fmi2DoStep, ctypes.c_void_p).value)
        scalars = built.model.scalars()
        self._by_base: dict[str, list] = {}
        for s in scalars:
            self._by_base.setdefault(s.base, []).append(s)

    def vrs(self, base: str) -> list[int]:
        return [s.vr for s in self._by_base[base]]

    def set_parameters(self, values: Mapping[str, object]) -> None:
        """Set variables (parameters or inputs) by base name (whole arrays, flattened
        row-major) or scalar name."""
        by_type: dict[str, tuple[list[int], list]] = {}
        for scalar, value in self.built.model.assignments(values):
            vrs, vals = by_type.setdefault(scalar.type, ([], []))
            vrs.append(scalar.vr)
            vals.append(value)
        setters = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                   "Boolean": self.slave.setBoolean, "String": self.slave.setString}
        for kind, (vrs, vals) in by_type.items():
            self._guard(f"fmi2Set{kind}({', '.join(values)})", 0.0,
                        lambda: setters[kind](vrs, vals))

    def get_real(self, base: str) -> np.ndarray:
        return np.array(self.slave.getReal(self.vrs(base)))

    def initialize(self, start_time: float = 0.0) -> None:
        self._guard("fmi2SetupExperiment", start_time, lambda: self.slave.setupExperiment(startTime=start_time))
        self._guard("fmi2EnterInitializationMode", start_time, self.slave.enterInitializationMode)
        self._guard("fmi2ExitInitializationMode", start_time, self.slave.exitInitializationMode)

    def _guard(self, call: str, time: float, fn):
        try:
            return fn()
        except FMICallException as e:
            raise CosimError(self.name, call, time, int(getattr(e, "status", 3)),
                             self.log.last_error(), 0) from None

    def get_state(self):
        return self.slave.getFMUstate()

    def set_state(self, state) -> None:
        self.slave.setFMUstate(state)

    def serialize_state(self) -> bytes:
        """The instance's current state as fmi2SerializeFMUstate's bytes."""
        state = self._guard("fmi2GetFMUstate", 0.0, self.slave.getFMUstate)
        try:
            return self._guard("fmi2SerializeFMUstate", 0.0, lambda: self.slave.serializeFMUstate(state))
        finally:
            self.slave.freeFMUstate(state)

    def deserialize_state(self, data: bytes) -> None:
        """Put the instance in the state serialize_state returned (of an instance of the same FMU)."""
        state = self._guard("fmi2DeSerializeFMUstate", 0.0, lambda: self.slave.deSerializeFMUstate(bytes(data)))
        try:
            self._guard("fmi2SetFMUstate", 0.0, lambda: self.slave.setFMUstate(state))
        finally:
            self.slave.freeFMUstate(state)

    def free(self) -> None:
        try:
            self.slave.terminate()
        except Exception:
            pass  # an instance in the error state may refuse to terminate; freeing is what matters
        self.slave.freeInstance()
        _LOGS.pop(self._log_id, None)
        shutil.rmtree(self._unzip, ignore_errors=True)


@dataclass
class EngineResult:
    """One run of the system in another co-simulation engine (libcosim, Ecos), laid out
    as the master's blocks: row k is at t_k."""

    time: np.ndarray        # (N + 1,) s, t_k as the engine sees it
    q: np.ndarray           # (N + 1, n) plant q at t_k
    dq: np.ndarray          # (N + 1, n) plant dq at t_k
    tau: np.ndarray         # (N, n) controller tau after its step k (CoSimulation's ctrl_block row k)
    plant_tau: np.ndarray   # (N, n) the tau the plant held over [t_k, t_k+1]
    wall_time: float        # s spent in the step loop
    steps: int


def precheck(controller: BuiltFMU, plant: BuiltFMU, controller_parameters: Mapping[str, object],
             plant_parameters: Mapping[str, object]) -> None:
    """Initialise both FMUs once in fmpy with the given parameters and free them again.

    A bad parameter becomes a CosimError naming the FMU and its message. Other engines
    rely on it: libcosim aborts the process on an FMU error during its initialisation,
    Ecos ignores the FMUs' status codes."""
    for built, params, name in ((plant, plant_parameters, "plant"),
                                (controller, controller_parameters, "controller")):
        inst = FMUInstance(built, name)
        try:
            inst.set_parameters(params)
            inst.initialize(0.0)
        finally:
            inst.free()


def runner_inputs(reference: np.ndarray, force: np.ndarray | None,
                  ndof: int) -> tuple[np.ndarray, np.ndarray]:
    """The runner's inputs of a run, checked: reference (N, 3n) rows [q_ref, dq_ref, ddq_ref]
    and contact force (N, 3) N (None: zero), both contiguous float arrays."""
    reference = np.ascontiguousarray(reference, dtype=float)
    steps = reference.shape[0]
    force = np.zeros((steps, 3)) if force is None else np.ascontiguousarray(force, dtype=float)
    if reference.ndim != 2 or reference.shape[1] != 3 * ndof:
        raise ValueError(f"reference must be (N, {3 * ndof}), got {reference.shape}")
    if force.shape != (steps, 3):
        raise ValueError(f"force must be ({steps}, 3), got {force.shape}")
    return reference, force


def _contiguous(vrs: Sequence[int]) -> np.ndarray:
    return np.ascontiguousarray(vrs, dtype=np.uint32)


def check_block(name: str, block: np.ndarray, rows: int, columns: int) -> None:
    """Refuse a block whose raw memory C may not address as rows x columns doubles:
    it must be a float64, C-contiguous (row-major, rows packed) 2-D numpy array with
    at least `rows` rows and exactly `columns` columns. Raises ValueError naming it."""
    if not isinstance(block, np.ndarray):
        raise ValueError(f"{name} must be a numpy array, got {type(block).__name__}")
    if block.dtype != np.float64:
        raise ValueError(f"{name} must be float64, got {block.dtype}")
    if block.ndim != 2 or block.shape[1] != columns:
        raise ValueError(f"{name} must have {columns} columns (2-D), got shape {block.shape}")
    if not block.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous (row-major), e.g. np.ascontiguousarray(...)")
    if not block.flags.writeable:
        raise ValueError(f"{name} must be writeable")
    if block.shape[0] < rows:
        raise ValueError(f"{name} has {block.shape[0]} rows, the run needs {rows}")


class CoSimulation:
    """Controller + plant, stepped at a fixed communication step."""

    def __init__(self, controller: FMUInstance, plant: FMUInstance, step: float,
                 coupling: str = "gauss-seidel"):
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling {coupling!r}; allowed: {', '.join(COUPLINGS)}")
        self.controller, self.plant = controller, plant
        self.step, self.coupling = float(step), coupling
        # Time is counted in whole nanoseconds, t_k = k h_ns / 1e9, as libcosim does, so that
        # both masters hand the FMUs the same communication points and step sizes.
        self.step_ns = int(round(self.step * 1e9))
        if self.step_ns <= 0 or abs(self.step_ns * 1e-9 - self.step) > 1e-12 * self.step:
            raise ValueError(f"step {step} s is not a whole number of nanoseconds")
        n = plant.built.ndof
        self.ndof = n
        model_p, model_c = plant.built.model, controller.built.model
        self.plant_outputs = [v.name for v in model_p.variables if v.causality == "output"]
        self.controller_outputs = [v.name for v in model_c.variables if v.causality == "output"]
        # Value references, preallocated once; blocks are addressed by row.
        self._vr_plant_out = _contiguous([vr for b in self.plant_outputs for vr in plant.vrs(b)])
        self._vr_ctrl_out = _contiguous([vr for b in self.controller_outputs for vr in controller.vrs(b)])
        self._vr_ctrl_meas = _contiguous(controller.vrs("q") + controller.vrs("dq") + controller.vrs("F_sensor"))
        self._vr_ctrl_ref = _contiguous(controller.vrs("q_ref") + controller.vrs("dq_ref")
                                        + controller.vrs("ddq_ref"))
        self._vr_plant_tau = _contiguous(plant.vrs("tau"))
        self._vr_ctrl_tau = _contiguous(controller.vrs("tau"))
        self._vr_plant_force = _contiguous(plant.vrs("F_contact"))
        # Offsets of the columns the loop forwards between the FMUs.
        p_cols = self.columns(self.plant_outputs, plant)
        c_cols = self.columns(self.controller_outputs, controller)
        if p_cols["q"].stop != p_cols["dq"].start or p_cols["dq"].stop != p_cols["F_sensor"].start:
            raise ValueError("plant outputs q, dq and F_sensor must be adjacent")
        self._meas_offset = p_cols["q"].start
        self._tau_offset = c_cols["tau"].start
        self.plant_columns, self.controller_columns = p_cols, c_cols
        # Clocks count steps so that t = steps * h exactly, however a run is split.
        self.controller_steps = 0
        self.plant_steps = 0
        self._plant_start_state = None

    @staticmethod
    def columns(bases: Sequence[str], inst: FMUInstance) -> dict[str, slice]:
        cols, k = {}, 0
        for b in bases:
            m = len(inst.vrs(b))
            cols[b] = slice(k, k + m)
            k += m
        return cols

    def initialize(self, reference0: np.ndarray | None = None) -> None:
        """Initialise both FMUs at t = 0 and keep the plant's initial state.

        The controller's inputs are set before its initialisation ends: the plant's outputs
        (q, dq) and, if given, the first reference row [q_ref, dq_ref, ddq_ref] (3n,), so its
        initial tau is the one for the start pose (Jacobi coupling holds it over step 1)."""
        self.plant.initialize(0.0)
        c = self.controller
        c._guard("fmi2SetupExperiment", 0.0, lambda: c.slave.setupExperiment(startTime=0.0))
        c._guard("fmi2EnterInitializationMode", 0.0, c.slave.enterInitializationMode)
        c.set_parameters({"q": self.plant.get_real("q"), "dq": self.plant.get_real("dq")})
        if reference0 is not None:
            n = self.ndof
            r = np.asarray(reference0, float)
            c.set_parameters({"q_ref": r[:n], "dq_ref": r[n:2 * n], "ddq_ref": r[2 * n:]})
        c._guard("fmi2ExitInitializationMode", 0.0, c.slave.exitInitializationMode)
        self._plant_start_state = self.plant.get_state()
        self.controller_steps = 0
        self.plant_steps = 0

    def allocate(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Blocks for one run of `steps` steps: plant outputs (steps + 1 rows), controller outputs."""
        plant = np.zeros((steps + 1, len(self._vr_plant_out)))
        ctrl = np.zeros((steps, len(self._vr_ctrl_out)))
        return plant, ctrl

    def run(self, reference: np.ndarray, force: np.ndarray, plant_block: np.ndarray,
            ctrl_block: np.ndarray, restore_plant: bool = True) -> int:
        """Run len(reference) steps; returns the number of steps completed.

        reference: (N, 3n) rows [q_ref, dq_ref, ddq_ref] at t_k; force: (N, 3) N, base frame.
        The plant starts from its initial state at plant time 0 (restore_plant)
        or goes on; the controller goes on from where it stopped, on its own clock.
        Raises CosimError (with steps_done) on a status worse than Warning.
        """
        reference, force = runner_inputs(reference, force, self.ndof)
        steps = reference.shape[0]
        # C reads and writes these blocks by raw address: check them once, here.
        check_block("plant_block", plant_block, steps + 1, len(self._vr_plant_out))
        check_block("ctrl_block", ctrl_block, steps, len(self._vr_ctrl_out))
        if restore_plant:
            self.restart_plant()
        p, c = self.plant, self.controller
        cp, cc = p.component, c.component
        get_p, set_p, step_p = p.c_get_real, p.c_set_real, p.c_do_step
        get_c, set_c, step_c = c.c_get_real, c.c_set_real, c.c_do_step
        vr_pout, n_pout = self._vr_plant_out.ctypes.data, len(self._vr_plant_out)
        vr_cout, n_cout = self._vr_ctrl_out.ctypes.data, len(self._vr_ctrl_out)
        vr_meas, n_meas = self._vr_ctrl_meas.ctypes.data, len(self._vr_ctrl_meas)
        vr_ref, n_ref = self._vr_ctrl_ref.ctypes.data, len(self._vr_ctrl_ref)
        vr_tau, n_tau = self._vr_plant_tau.ctypes.data, len(self._vr_plant_tau)
        vr_f = self._vr_plant_force.ctypes.data
        pb, cb = plant_block.ctypes.data, ctrl_block.ctypes.data
        p_stride, c_stride = plant_block.strides[0], ctrl_block.strides[0]
        rb, r_stride = reference.ctypes.data, reference.strides[0]
        fb, f_stride = force.ctypes.data, force.strides[0]
        meas_off = self._meas_offset * 8
        tau_off = self._tau_offset * 8
        kc0, kp0 = self.controller_steps, self.plant_steps
        h_ns = self.step_ns
        t_c0, t_p0 = kc0 * h_ns / 1e9, kp0 * h_ns / 1e9
        jacobi = self.coupling == "jacobi"
        # The plant's outputs at its initial time, and (Jacobi) the controller's last tau.
        status = get_p(cp, vr_pout, n_pout, pb)
        if status > 1:
            self._fail(p, "fmi2GetReal", t_p0, status, 0)
        if jacobi:
            held_tau = np.zeros(self.ndof)
            status = get_c(cc, self._vr_ctrl_tau.ctypes.data, self.ndof, held_tau.ctypes.data)
            if status > 1:
                self._fail(c, "fmi2GetReal", t_c0, status, 0)
            held = held_tau.ctypes.data
        k = 0
        try:
            for k in range(steps):
                t_p = (kp0 + k) * h_ns / 1e9
                t_c = (kc0 + k) * h_ns / 1e9
                h_p = (kp0 + k + 1) * h_ns / 1e9 - t_p
                # The controller's clock runs on over the hold and the cycles; its step sizes are
                # the cycle's own (as for the plant), so that every cycle sees the step sizes an
                # engine starting that cycle at t = 0 gives (they differ from t_c's by rounding).
                h_c = h_p
                prow = pb + k * p_stride
                crow = cb + k * c_stride
                status = set_c(cc, vr_meas, n_meas, prow + meas_off)
                if status > 1:
                    self._fail(c, "fmi2SetReal(q, dq, F_sensor)", t_c, status, k)
                status = set_c(cc, vr_ref, n_ref, rb + k * r_stride)
                if status > 1:
                    self._fail(c, "fmi2SetReal(q_ref, dq_ref, ddq_ref)", t_c, status, k)
                status = set_p(cp, vr_f, 3, fb + k * f_stride)
                if status > 1:
                    self._fail(p, "fmi2SetReal(F_contact)", t_p, status, k)
                if jacobi:
                    # Both step on the values at t_k: the plant gets the previous tau.
                    status = set_p(cp, vr_tau, n_tau, held)
                    if status > 1:
                        self._fail(p, "fmi2SetReal(tau)", t_p, status, k)
                    status = step_c(cc, t_c, h_c, 1)
                    if status > 1:
                        self._fail(c, "fmi2DoStep", t_c, status, k)
                    status = step_p(cp, t_p, h_p, 1)
                    if status > 1:
                        self._fail(p, "fmi2DoStep", t_p, status, k)
                    status = get_c(cc, vr_cout, n_cout, crow)
                    if status > 1:
                        self._fail(c, "fmi2GetReal", t_c + h_c, status, k)
                    held = crow + tau_off
                else:
                    status = step_c(cc, t_c, h_c, 1)
                    if status > 1:
                        self._fail(c, "fmi2DoStep", t_c, status, k)
                    status = get_c(cc, vr_cout, n_cout, crow)
                    if status > 1:
                        self._fail(c, "fmi2GetReal", t_c + h_c, status, k)
                    status = set_p(cp, vr_tau, n_tau, crow + tau_off)
                    if status > 1:
                        self._fail(p, "fmi2SetReal(tau)", t_p, status, k)
                    status = step_p(cp, t_p, h_p, 1)
                    if status > 1:
                        self._fail(p, "fmi2DoStep", t_p, status, k)
                status = get_p(cp, vr_pout, n_pout, prow + p_stride)
                if status > 1:
                    self._fail(p, "fmi2GetReal", t_p + h_p, status, k)
            k = steps
        finally:
            self.controller_steps = kc0 + k
            self.plant_steps = kp0 + k
        return steps

    def restart_plant(self) -> None:
        """Put the plant back in its initial state, at plant time 0."""
        self.plant.set_state(self._plant_start_state)
        self.plant_steps = 0

    def save_state(self) -> tuple:
        """A snapshot of both FMUs and the clocks, for restore_state."""
        return (self.controller.get_state(), self.plant.get_state(),
                self.controller_steps, self.plant_steps)

    def restore_state(self, snapshot: tuple) -> None:
        ctrl, plant, self.controller_steps, self.plant_steps = snapshot
        self.controller.set_state(ctrl)
        self.plant.set_state(plant)

    @property
    def controller_time(self) -> float:
        return self.controller_steps * self.step_ns / 1e9

    def _fail(self, inst: FMUInstance, call: str, time: float, status: int, steps_done: int):
        raise CosimError(inst.name, call, time, status, inst.log.last_error(), steps_done)

    def free(self) -> None:
        self.controller.free()
        self.plant.free()
