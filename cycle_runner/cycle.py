"""The assembly-cycle service: per cycle, reference -> co-simulation -> figures -> log -> learning.

One `AssemblyRun` holds the two FMU instances for a scenario. The controller keeps
its internal states from one cycle to the next, as on a running line; the plant
starts every cycle from the same initial state (a saved FMU state), at rest on
the start pose. Before cycle 1 the arm holds the start pose for `cosim.hold`
seconds so the controller's adaptive states are warm.

A cycle is run in slices of `RunLimits.check_every` seconds; after each slice the
plant's outputs are checked, and a plant that diverges (non-finite outputs, a joint
error beyond `max_joint_error`, an energy runaway, saturation over most of the cycle)
stops the cycle with a message naming the cause. A finished cycle that lost control
without diverging (tool error a fraction of the curve's size, long saturation, error
growing under learning) carries flags, which the command line reports and turns into
its exit code. A learned correction that made a cycle clearly worse is dropped: the
next cycle runs with the correction before it (`RunLimits.worse_factor`).

With a run folder, each finished cycle leaves `cycle-NN.state.npz` beside its log:
the correction and learner state for the next cycle, the controller FMU's serialised
state and the run's other carried state, so an interrupted run can be resumed from
its last complete cycle (AssemblyRun.resume) and gives the same figures, bit for bit,
as one never interrupted.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterator

import numpy as np

from . import __version__
from .cosim import CoSimulation, CosimError, FMUInstance
from .disturbances import contact_force_profile, cycle_push_magnitudes, cycle_torque_error_phases
from .fmu_parameters import scenario_parameters
from .fmus import build_fmu
from .metrics import CycleFigures, corner_windows, cycle_figures, push_estimate_along, tracked_reference
from .record import CycleRecord
from .laws import LAWS
from .learning import LEARNERS, CycleObservation, Learner, make_learner
from .robot import ArmModel, point_jacobian
from .scenario import ClosedCurve, JointTrajectory, Scenario
from .stiffness import predeflected_reference, torque_residual_disturbance
from .trajectory import (JointOffset, JointReference, TrajectoryError, cartesian_reference,
                         joint_expression_reference, make_curve)
from .uncertainty import perturbed_arm


# The log-time origin of every cycle unless the run is given one (--epoch): a fixed
# instant, so that the same scenario gives the same log, byte for byte, whenever it runs.
DEFAULT_LOG_EPOCH_S = 1_767_225_600          # 2026-01-01T00:00:00Z


class RunStopped(RuntimeError):
    """The run could not start its cycles (the pre-cycle hold failed or diverged)."""


@dataclass(frozen=True)
class RunLimits:
    """When a cycle has diverged (it is stopped) or lost control (it is flagged).

    Diverged, checked every `check_every` s inside a cycle:
      - a plant output not finite;
      - |q_m,i - q_ref,i| > max_joint_error rad on some joint (a full turn off: a push can
        swing an arm round by more than half a turn, which is lost control, not divergence);
      - |E - E_0| > energy_factor * sum_i(tau_max,i) * 2 pi  J, E the plant's energy,
        E_0 at the cycle's start: far beyond what the motors at their limits put in
        over a turn of every joint;
      - some joint saturated for more than max_saturated_fraction of the cycle.
    Lost control, checked at the end of a cycle:
      - tool RMS error > lost_tool_fraction of the reference path's size (the largest
        extent of the tool reference over the cycle);
      - saturation (any joint) for longer than lost_saturation_time s;
      - error growing under learning: the tool RMS error is above worse_factor times
        the last accepted cycle's and above worse_floor times the first cycle's. The
        correction that made it so is dropped and the next cycle runs with the one
        before it.
    """

    check_every: float = 0.5
    max_joint_error: float = 2 * math.pi
    energy_factor: float = 1e3
    max_saturated_fraction: float = 0.5
    lost_tool_fraction: float = 0.25
    lost_saturation_time: float = 1.0
    worse_factor: float = 1.25
    worse_floor: float = 0.5


@dataclass
class CycleResult:
    """One finished (or stopped) cycle."""

    figures: CycleFigures
    record: CycleRecord
    log_path: Path | None
    seconds: dict[str, float]            # wall time: cosim, learning, logging
    error: str | None = None             # why the cycle stopped early
    flags: tuple[str, ...] = ()          # how the cycle lost control (empty: it did not)
    kept_previous: bool = False          # its learned correction was dropped (the cycle got worse)


@dataclass
class _Carried:
    """What one cycle hands the next besides the FMUs: the correction to run with and the
    learner's state that produced it, the ones before (for dropping a bad correction), and
    the errors the next cycle is compared with."""

    u: np.ndarray                         # (N, n) rad, the correction of the next cycle
    learner: dict[str, np.ndarray]
    prev_u: np.ndarray
    prev_learner: dict[str, np.ndarray]
    accepted_error: float = math.nan      # tool RMS of the last accepted cycle, m
    first_error: float = math.nan         # tool RMS of cycle 1, m
    history: list[dict] = field(default_factory=list)   # figures and flags of finished cycles


@dataclass
class RunTimes:
    setup: float = 0.0
    hold: float = 0.0
    cosim: float = 0.0
    learning: float = 0.0
    logging: float = 0.0          # the logs' wall time on the run's critical path
    log_writer: float = 0.0       # the writer process's own wall time (beside the next cycle)


def build_reference(scenario: Scenario, arm: ArmModel) -> JointReference:
    """The scenario's joint path q_c for one cycle (no pre-deflection)."""
    traj, h = scenario.trajectory, scenario.cosim.step
    try:
        if isinstance(traj, JointTrajectory):
            return joint_expression_reference(traj.q, traj.dq, traj.ddq, traj.duration, h, arm=arm)
        assert isinstance(traj, ClosedCurve)
        curve = make_curve(traj.shape, **_curve_parameters(traj))
        return cartesian_reference(arm, curve, traj.duration, traj.dwell, h,
                                   pitch=traj.tool_pitch_down, elbow=traj.elbow)
    except TrajectoryError as e:
        raise scenario.error("trajectory", str(e), "a curve the arm reaches within its joint limits") from None


def _curve_parameters(c: ClosedCurve) -> dict:
    """Keyword arguments of trajectory.make_curve for the scenario's curve."""
    ccw = c.direction == "ccw"
    if c.shape == "ellipse":
        return {"centre": c.center, "semi_axes": c.semi_axes, "start_angle": c.start_angle, "ccw": ccw}
    if c.shape == "circle":
        return {"centre": c.center, "radius": c.radius, "start_angle": c.start_angle, "ccw": ccw}
    if c.shape == "rounded_rectangle":
        return {"centre": c.center, "size": c.size, "corner_radius": c.corner_radius, "ccw": ccw}
    if c.shape == "figure_eight":
        return {"centre": c.center, "size": c.semi_axes, "ccw": ccw}
    return {"waypoints": c.waypoints}


class AssemblyRun:
    """The cycles of one scenario run, with their logs under `run_dir`."""

    def __init__(self, scenario: Scenario, run_dir: Path | None = None, log: bool = True,
                 epoch: float | None = None, limits: RunLimits = RunLimits()):
        t0 = time.perf_counter()
        self.scenario = scenario
        self.times = RunTimes()
        self.limits = limits
        s = scenario
        self.nominal = s.robot
        self.true_arm = perturbed_arm(s.robot, s.uncertainty.inertial, s.uncertainty.seed)
        self.step = s.cosim.step
        # q_c puts the tool on the curve; the motor reference is pre-deflected for the
        # nominal link load so that an unpushed arm does not sag (docs/learning.md#reference-chain).
        self.reference = build_reference(s, self.nominal)
        self.closed = isinstance(s.trajectory, ClosedCurve)
        self.predeflected = predeflected_reference(self.nominal, self.reference)
        n, N = self.nominal.ndof, len(self.reference.t)
        self.ndof, self.steps = n, N
        q0 = (np.asarray(s.trajectory.initial_q, float) if isinstance(s.trajectory, JointTrajectory)
              else self.reference.q[0])
        self.jacobians = point_jacobian(self.nominal, self.reference.q)
        # The curve is back at its start after `duration`; the dwell follows.
        closes = s.trajectory.duration if self.closed else s.period
        self.closure_row = int(round(closes / self.step))
        self.corners = corner_windows(self.reference.x, self.step) if self.closed else []
        x = self.reference.x
        self.path_size = float((x.max(axis=0) - x.min(axis=0)).max()) if len(x) else 0.0
        self.energy_limit = limits.energy_factor * float(np.sum(self.nominal.tau_max)) * 2 * np.pi
        contact = s.disturbances.contact
        iterations = s.cycle.iterations
        if contact is not None:
            self.pushes = cycle_push_magnitudes(contact.magnitude, contact.variation, iterations,
                                                contact.seed)
            self.force_shape = contact_force_profile(self.reference.t, 1.0, contact.direction,
                                                     contact.ramp_on, contact.ramp_off)
        else:
            self.pushes = np.zeros(iterations)
            self.force_shape = np.zeros((N, 3))

        te = s.disturbances.torque_error
        # seeded apart from the torque noise (noise_seed + cycle) and the push (contact.seed)
        self.torque_error_phases = cycle_torque_error_phases(te.period, iterations,
                                                             s.disturbances.noise_seed + 5000,
                                                             te.random_phase)
        self.fmus = {k: build_fmu(k, n) for k in ("plant", "controller")}
        self.plant = FMUInstance(self.fmus["plant"], "plant")
        self.controller = FMUInstance(self.fmus["controller"], "controller")
        plant_params, controller_params = scenario_parameters(s, self.true_arm, q0)
        self.plant.set_parameters(plant_params)
        self.controller.set_parameters(controller_params)
        # Where the controller pre-deflects for its push estimate, the joint figures take the
        # reference it tracks, q_ref - K^-1 J_c(q_ref)^T F_hat (tracked_reference), J_c the
        # contact point's Jacobian, K the controller's stiffness.
        self.compensates_push = int(controller_params.get("push_compensation", 0)) != 0
        self.contact_point = (int(controller_params["contact_link"]),
                              np.asarray(controller_params["contact_point"], float))
        self.controller_stiffness = np.asarray(controller_params["stiffness"], float)
        self.sim = CoSimulation(self.controller, self.plant, self.step, s.cosim.coupling)
        p0 = self.predeflected
        self.sim.initialize(np.concatenate([p0.q[0], p0.dq[0], p0.ddq[0]]))
        self.plant_block, self.ctrl_block = self.sim.allocate(N)
        self.learner = self._make_learner()
        self.sensor_rng = np.random.default_rng(s.uncertainty.seed + 1000)
        self.log_enabled = log and s.logging.enabled
        self.run_dir = run_dir
        # Cycle k's log is written by another process while cycle k+1 runs (cycles(); the
        # process starts there, once the run has its folder: the caller may set run_dir after
        # construction, as the command line does).
        self._log_writer = None
        self._unsettled: dict[int, tuple] = {}      # cycle -> (its PendingLog, its state snapshot)
        self._submitted: dict[int, float] = {}      # cycle -> when its log was handed over
        self._ended = 0.0                           # when the last run_cycle returned
        # One origin for every cycle of the run so Foxglove overlays them: --epoch, else the
        # scenario's logging.epoch where it has one, else a fixed instant, so that the same
        # input gives the same log.
        if epoch is None:
            epoch = getattr(s.logging, "epoch", None)
        self.log_time_origin_ns = int(round((DEFAULT_LOG_EPOCH_S if epoch is None else epoch) * 1e9))
        zeros = np.zeros((N, n))
        self._carried = _Carried(zeros, {}, zeros, {})
        self._next_cycle = 1
        self.first_tool: np.ndarray | None = None     # cycle 1's tool path, for the summary plot
        self.last_tool: np.ndarray | None = None      # the latest cycle's
        self.times.setup = time.perf_counter() - t0

    # ------------------------------------------------------------------ pieces

    def hold(self) -> None:
        """Hold the start pose for cosim.hold seconds (controller warm-up); the plant is
        restored to its initial state afterwards. Raises RunStopped on an FMU error or a
        plant that diverges (as RunLimits says) during the hold."""
        steps = int(round(self.scenario.cosim.hold / self.step))
        if steps == 0:
            return
        t0 = time.perf_counter()
        q_start = self.predeflected.q[0]
        ref = np.zeros((steps, 3 * self.ndof))
        ref[:, :self.ndof] = q_start
        pb, cb = self.sim.allocate(steps)
        try:
            done, why = self._run_checked(ref, np.zeros((steps, 3)), pb, cb, restart=True)
        except CosimError as e:
            raise RunStopped(f"the pre-cycle hold failed {e.steps_done * self.step:.3f} s in: {e}") from None
        finally:
            self.times.hold = time.perf_counter() - t0
        if why is not None:
            raise RunStopped(f"the pre-cycle hold diverged {done * self.step:.3f} s in: {why}")

    def _run_checked(self, block: np.ndarray, force: np.ndarray, pb: np.ndarray, cb: np.ndarray,
                     restart: bool) -> tuple[int, str | None]:
        """Run the block in slices of limits.check_every s, checking the plant after each.

        Returns (steps done, None) or, when the plant diverged, (steps done, why); raises
        CosimError (steps_done counted from the block's start) on an FMU error. The
        slices are views, so the FMUs see exactly the calls of one run."""
        steps = len(block)
        chunk = max(1, int(round(self.limits.check_every / self.step)))
        n = self.ndof
        pc = self.sim.plant_columns
        q_cols, sat_cols, e_col = pc["q"], pc["saturated"], pc["energy"].start
        if restart:
            self.sim.restart_plant()
        k0 = 0
        saturated_rows = 0
        sat_limit = self.limits.max_saturated_fraction * steps
        energy0 = None
        while k0 < steps:
            k1 = min(steps, k0 + chunk)
            try:
                self.sim.run(block[k0:k1], force[k0:k1], pb[k0:], cb[k0:], restore_plant=False)
            except CosimError as e:
                e.steps_done += k0
                raise
            rows = pb[k0 + 1:k1 + 1]
            if energy0 is None:
                energy0 = float(pb[0, e_col])
            bad = ~np.isfinite(rows).all(axis=1)
            if bad.any():
                r = int(np.argmax(bad))
                return k0 + r, f"the plant's outputs are not finite at t = {(k0 + r + 1) * self.step:.3f} s"
            # Row k of the plant block is the state at t_k, where reference row k applies.
            err = np.abs(pb[k0:k1, q_cols] - block[k0:k1, :n])
            if (err > self.limits.max_joint_error).any():
                r, j = np.unravel_index(int(np.argmax(err > self.limits.max_joint_error)), err.shape)
                return k0 + int(r), (f"joint {j + 1} is {err[r, j]:.3g} rad off its reference at "
                                     f"t = {(k0 + r) * self.step:.3f} s (limit "
                                     f"{self.limits.max_joint_error:.3g} rad)")
            de = np.abs(rows[:, e_col] - energy0)
            if (de > self.energy_limit).any():
                r = int(np.argmax(de > self.energy_limit))
                return k0 + r, (f"energy runaway: the plant's energy changed by {de[r]:.3g} J at "
                                f"t = {(k0 + r + 1) * self.step:.3f} s (limit {self.energy_limit:.3g} J)")
            saturated_rows += int((rows[:, sat_cols] > 0.5).any(axis=1).sum())
            if saturated_rows > sat_limit:
                return k1, (f"torque saturated for {saturated_rows * self.step:.3f} s, more than "
                            f"{self.limits.max_saturated_fraction:.0%} of the "
                            f"{steps * self.step:g} s run")
            k0 = k1
        return steps, None

    def reference_block(self, correction: JointOffset) -> tuple[JointReference, np.ndarray]:
        ref = self.predeflected.offset_by(correction)
        return ref, np.hstack([ref.q, ref.dq, ref.ddq])

    def record(self, ref: JointReference, force: np.ndarray, steps: int) -> CycleRecord:
        """The cycle's signals after `steps` co-simulation steps: rows 0..steps, row k
        describing step k and the last the state at the end (see cycle_runner.record)."""
        rows = steps + 1
        rec = CycleRecord.allocate(rows, self.ndof)
        plant, ctrl = self.plant_block[:rows], self.ctrl_block[:steps]
        plant_cols, ctrl_cols = self.sim.plant_columns, self.sim.controller_columns
        # Record signal <- controller output (the adaptive gain L is the FMU's "gain").
        controller_signals = {"tau": "tau", "sigma": "sigma", "adaptive_gain": "adaptive_gain", "fuzzy": "fuzzy",
                              "disturbance": "disturbance", "F_hat": "F_hat"}
        # A closed cycle is periodic (its row N is row 0); an open reference holds its last row.
        ref_idx = (np.arange(rows) % self.steps if self.closed
                   else np.minimum(np.arange(rows), self.steps - 1))
        rec.t[:] = np.arange(rows) * self.step
        for name in ("q", "dq", "q_link", "dq_link", "tool"):
            getattr(rec, name)[:] = plant[:, plant_cols[name]]
        rec.energy[:] = plant[:, plant_cols["energy"]][:, 0]
        if steps:
            # Step k's row in the controller's block; the end row repeats the last step.
            step_row = np.minimum(np.arange(rows), steps - 1)
            for name, output in controller_signals.items():
                getattr(rec, name)[:] = ctrl[step_row, ctrl_cols[output]]
            # The plant reports what it applied over step k in its output row k + 1.
            rec.tau_applied[:] = plant[step_row + 1, plant_cols["tau_applied"]]
            rec.saturated[:] = plant[step_row + 1, plant_cols["saturated"]] > 0.5
        rec.q_ref[:], rec.dq_ref[:], rec.ddq_ref[:] = ref.q[ref_idx], ref.dq[ref_idx], ref.ddq[ref_idx]
        rec.tool_ref[:] = ref.x[ref_idx]
        rec.F_contact[:] = force[ref_idx]
        rec.rows = rows
        return rec

    def figures(self, cycle: int, rec: CycleRecord, correction: JointOffset, push: float,
                completed: bool) -> CycleFigures:
        """The cycle's figures. On a closed curve the joint error is the encoders' against the
        reference the controller tracks (the one it was given, pre-deflected inside it for the
        push estimate where its method compensates in the cycle); on an open joint reference it is against the
        scenario's own reference (before any learned correction), the error the task is about."""
        k = rec.rows - 1  # steps: the end row starts none
        q_ref = rec.q_ref[:k] if self.closed else self.predeflected.q[:k]
        if self.closed and self.compensates_push:   # the reference the controller tracks
            J_c = point_jacobian(self.nominal, rec.q_ref[:k], *self.contact_point)
            q_ref = tracked_reference(q_ref, J_c, rec.F_hat[:k], self.controller_stiffness)
        figures = cycle_figures(cycle, rec.tool, rec.tool_ref, rec.q[:k], q_ref,
                                self.jacobians[:k], rec.tau[:k], rec.saturated[:k], correction.q,
                                self.step, push, min(self.closure_row, k), self.corners, completed)
        return replace(figures, push_estimate=push_estimate_along(rec.F_hat[:k], rec.F_contact[:k]))

    # ------------------------------------------------------------------ the run

    def _make_learner(self) -> Learner:
        c = self.scenario.cycle
        return make_learner(c.learning, self.nominal, self.reference, **LEARNERS[c.learning].keywords(c))

    def observation(self, cycle: int, rec: CycleRecord, push: float) -> CycleObservation:
        """What the learner may use: encoders, torque and the controller's estimate, and
        the tool position sensor (the plant's true tool output plus the sensor's noise)."""
        N = self.steps
        tool = rec.tool[:N]
        noise = self.scenario.cycle.tool_sensor_noise
        if noise > 0:
            tool = tool + self.sensor_rng.normal(0.0, noise, tool.shape)
        disturbance = rec.disturbance[:N]
        if LAWS[self.scenario.controller.law].disturbance == "torque_residual":
            # A law without a disturbance estimate: take it from the torque residual of the
            # nominal model along the encoder path instead.
            disturbance = torque_residual_disturbance(self.nominal, self.step, rec.q[:N], rec.tau[:N],
                                                      periodic=self.reference.periodic)
        return CycleObservation(rec.t[:N], rec.q_ref[:N], rec.q[:N], tool, rec.tool_ref[:N],
                                disturbance, rec.tau[:N], push, cycle)

    def log_writer(self):
        """The run's log writer process (cycle_runner.log_writer.LogWriter), started on first
        use, once the run logs and has its folder; None otherwise."""
        if self._log_writer is None and self.log_enabled and self.run_dir is not None:
            from .log_writer import LogWriter
            self._log_writer = LogWriter()
            self._log_writer.warm_up(self.nominal, self.ndof)
        return self._log_writer

    def cycles(self) -> Iterator[CycleResult]:
        """Run the scenario's cycles one by one, yielding each as it finishes; between
        cycles the learner turns the finished cycle into the next one's correction.
        Raises RunStopped if the pre-cycle hold fails; a cycle that stops (an FMU error or
        a diverging plant) is yielded with its error and ends the run. With logs, cycle k is
        yielded while cycle k+1 already runs (in a thread; the writer process writes cycle
        k's log meanwhile), once cycle k's log and state file are on disk."""
        self.log_writer()
        if self._next_cycle == 1:
            self.hold()
        last = self.scenario.cycle.iterations
        if self._log_writer is None:
            for i in range(self._next_cycle - 1, last):
                result = self.run_cycle(i + 1)
                yield result
                if result.error is not None:
                    return
            return
        # Pipelined: cycle k+1 runs in a thread while cycle k's log is written by the writer
        # process; cycle k is yielded (reported) once its log and state are on disk.
        ahead: _Ahead | None = None
        try:
            k = self._next_cycle
            result = self.run_cycle(k) if k <= last else None
            while result is not None:
                if result.error is None and k < last:
                    ahead = _Ahead(self.run_cycle, k + 1)
                submitted = self._submitted.pop(k, None)
                settled = self._settle(result)
                # What the run loses to cycle k's log: the part of its writing that does not
                # fit beside cycle k+1 (for the last cycle, all of it).
                if ahead is None and submitted is not None:
                    result.seconds["logging"] += settled - submitted
                    self.times.logging += settled - submitted
                yield result
                if ahead is None:
                    return
                result_k = result
                result, ahead, k = ahead.join(), None, k + 1
                if submitted is not None:
                    stall = max(0.0, settled - self._ended)
                    result_k.seconds["logging"] += stall
                    self.times.logging += stall
        finally:
            if ahead is not None:       # interrupted, or the caller stopped: let it finish
                ahead.join(raise_error=False)

    def run_cycle(self, cycle: int) -> CycleResult:
        """Cycle `cycle` (1-based) with the carried correction; learns from it for the next."""
        i = cycle - 1
        c = self._carried
        seconds: dict[str, float] = {}
        t0 = time.perf_counter()
        correction = Learner.offset(c.u, self.step, self.reference.periodic)
        ref, block = self.reference_block(correction)
        force = self.force_shape * self.pushes[i]
        error = None
        # Every cycle starts from the same plant state; its torque noise is drawn afresh.
        self.sim.restart_plant()
        self.plant.set_parameters({"noise_seed": self.scenario.disturbances.noise_seed + cycle,
                                   "torque_error_phase": float(self.torque_error_phases[i])})
        try:
            steps_done, why = self._run_checked(block, force, self.plant_block, self.ctrl_block,
                                                restart=False)
            if why is not None:
                error = f"the plant diverged: {why}"
        except CosimError as e:
            # The FMU's own clock runs on over the hold and earlier cycles; say where in
            # this cycle it stopped too.
            steps_done = e.steps_done
            error = f"{steps_done * self.step:.3f} s into the cycle, {e}"
        seconds["cosim"] = time.perf_counter() - t0
        self.times.cosim += seconds["cosim"]
        rec = self.record(ref, force, steps_done)
        figures = self.figures(cycle, rec, correction, self.pushes[i], error is None)
        flags, worse = self.lost_control(cycle, figures) if error is None else ((), False)
        log_path = self.write_log(cycle, rec, figures, seconds)
        pending = self._unsettled.pop(cycle, None)
        result = CycleResult(figures, rec, log_path, seconds, error, flags, worse)
        if error is None:
            t1 = time.perf_counter()
            self._advance(cycle, rec, figures, worse)
            seconds["learning"] = time.perf_counter() - t1
            self.times.learning += seconds["learning"]
            c.history.append({"figures": figures.as_dict(), "flags": list(flags), "kept_previous": worse,
                              "log": log_path.name if log_path else None,
                              "tool": rec.tool[:rec.rows]})
            if pending is None:
                self.save_state(cycle)
            else:       # written when its log is on disk (_settle)
                self._unsettled[cycle] = (pending, self._state_snapshot(cycle))
            c.history[-1].pop("tool")
        elif pending is not None:
            self._unsettled[cycle] = (pending, None)
        self.last_tool = rec.tool[:rec.rows].copy()
        if cycle == 1:
            self.first_tool = self.last_tool
        self._ended = time.perf_counter()
        return result

    def lost_control(self, cycle: int, f: CycleFigures) -> tuple[tuple[str, ...], bool]:
        """(flags, worse): how a finished cycle lost control (RunLimits), and whether its
        error grew under learning so that its correction is to be dropped."""
        lim, c = self.limits, self._carried
        flags = []
        if self.path_size > 0 and f.tool_rms > lim.lost_tool_fraction * self.path_size:
            flags.append(f"tool RMS {f.tool_rms * 1e3:.1f} mm is over {lim.lost_tool_fraction:.0%} "
                         f"of the path's {self.path_size * 1e3:.1f} mm")
        if f.saturation_time > lim.lost_saturation_time:
            flags.append(f"saturated for {f.saturation_time:.2f} s (over {lim.lost_saturation_time:g} s)")
        worse = (cycle > 1 and self.scenario.cycle.learning != "none"
                 and f.tool_rms > lim.worse_factor * c.accepted_error
                 and f.tool_rms > lim.worse_floor * c.first_error)
        if worse:
            flags.append(f"error grew under learning ({f.tool_rms / c.accepted_error:.2f}x the last "
                         f"accepted cycle): its correction is dropped")
        return tuple(flags), worse

    def _advance(self, cycle: int, rec: CycleRecord, figures: CycleFigures, worse: bool) -> None:
        """The next cycle's correction: learned from this cycle, or (worse) the one before."""
        c = self._carried
        if cycle == 1:
            c.first_error = figures.tool_rms
        if worse:
            # Back to the correction before the one that made this cycle worse.
            c.u, c.learner = c.prev_u, c.prev_learner
            self.learner.load_state(c.learner)
            return
        c.accepted_error = figures.tool_rms
        if cycle >= self.scenario.cycle.iterations:
            return
        c.prev_u, c.prev_learner = c.u, c.learner
        obs = self.observation(cycle, rec, float(self.pushes[cycle - 1]))
        # Samples in saturation are left out of what the learner learns from.
        obs = replace(obs, saturated=rec.saturated[:self.steps].any(axis=1))
        c.u = np.asarray(self.learner.update(obs), float)
        c.learner = self.learner.state()

    # ------------------------------------------------------------------ resuming

    def state_path(self, cycle: int) -> Path | None:
        return None if self.run_dir is None else self.run_dir / f"cycle-{cycle:02d}.state.npz"

    def save_state(self, cycle: int) -> Path | None:
        """cycle-NN.state.npz: everything the next cycle starts from, written atomically.

        Arrays: u, prev_u (N, n) rad; learner.* / prev_learner.* the learner's state;
        controller (uint8) the controller FMU's serialised state; tool (rows, 3) m this
        cycle's tool path; meta (a JSON string) the clocks, the sensor noise generator's
        state, the accepted and first errors and this cycle's figures and flags."""
        snapshot = self._state_snapshot(cycle)
        return None if snapshot is None else self._write_state(*snapshot)

    def _state_snapshot(self, cycle: int) -> tuple[Path, dict] | None:
        """save_state's file and arrays, taken now (the next cycle changes them)."""
        path = self.state_path(cycle)
        if path is None or not self.log_enabled:
            return None
        c = self._carried
        meta = {"cycle": cycle, "controller_steps": self.sim.controller_steps,
                "sensor_rng": self.sensor_rng.bit_generator.state,
                "accepted_error": c.accepted_error, "first_error": c.first_error,
                "scenario": self.scenario.name, "law": self.scenario.controller.law,
                "learning": self.scenario.cycle.learning, "iterations": self.scenario.cycle.iterations,
                "step": self.step, "log_time_origin_ns": self.log_time_origin_ns,
                "sources_sha256": self.sources_digest(),
                "cycle_result": {k: v for k, v in c.history[-1].items() if k != "tool"}}
        arrays = {"u": c.u, "prev_u": c.prev_u, "tool": c.history[-1]["tool"],
                  "controller": np.frombuffer(self.controller.serialize_state(), np.uint8),
                  "meta": np.array(json.dumps(meta))}
        arrays |= {f"learner.{k}": v for k, v in c.learner.items()}
        arrays |= {f"prev_learner.{k}": v for k, v in c.prev_learner.items()}
        return path, {k: np.array(v) for k, v in arrays.items()}

    @staticmethod
    def _write_state(path: Path, arrays: dict) -> Path:
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        tmp.replace(path)
        return path

    def sources_digest(self) -> str:
        """SHA-256 over the scenario's source files (scenario and robot YAML), as read."""
        import hashlib
        h = hashlib.sha256()
        for src in self.scenario.sources:
            h.update(src.path.name.encode() + b"\0" + src.text.encode() + b"\0")
        return h.hexdigest()

    def resume(self) -> list[dict]:
        """Continue from the last complete cycle whose state is in run_dir.

        Returns the finished cycles' entries (figures as dicts, flags, log file name) in
        order; cycles() then runs the rest. Raises ValueError if run_dir holds no state or
        one from another scenario set-up."""
        if self.run_dir is None:
            raise ValueError("resuming needs the run folder")
        done = 0
        while self.state_path(done + 1).is_file():
            done += 1
        if done == 0:
            raise ValueError(f"{self.run_dir}: no finished cycle to resume from (no cycle-01.state.npz)")
        history = []
        for k in range(1, done + 1):
            with np.load(self.state_path(k), allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if k == 1:
                    self.first_tool = np.array(z["tool"])
                if k == done:
                    arrays = {name: np.array(z[name]) for name in z.files}
                    self.last_tool = arrays["tool"]
            history.append(meta["cycle_result"])
        want = {"scenario": self.scenario.name, "law": self.scenario.controller.law,
                "learning": self.scenario.cycle.learning, "step": self.step}
        for key, value in want.items():
            if meta[key] != value:
                raise ValueError(f"{self.run_dir}: the run was made with {key} {meta[key]!r}, "
                                 f"not {value!r}")
        if meta.get("sources_sha256") != self.sources_digest():
            raise ValueError(f"{self.run_dir}: the scenario or robot file changed since the run started")
        if arrays["u"].shape != (self.steps, self.ndof):
            raise ValueError(f"{self.run_dir}: the stored correction has shape {arrays['u'].shape}, "
                             f"the scenario needs {(self.steps, self.ndof)}")
        self.controller.deserialize_state(arrays["controller"].tobytes())
        self.sim.controller_steps = int(meta["controller_steps"])
        self.sensor_rng.bit_generator.state = meta["sensor_rng"]
        self.log_time_origin_ns = int(meta["log_time_origin_ns"])
        learner = {k[8:]: v for k, v in arrays.items() if k.startswith("learner.")}
        prev = {k[13:]: v for k, v in arrays.items() if k.startswith("prev_learner.")}
        self._carried = _Carried(arrays["u"], learner, arrays["prev_u"], prev,
                                 float(meta["accepted_error"]), float(meta["first_error"]),
                                 [dict(h) for h in history])
        self.learner.load_state(learner)
        self._next_cycle = done + 1
        return history

    def write_log(self, cycle: int, rec: CycleRecord, figures: CycleFigures,
                  seconds: dict) -> Path | None:
        if not self.log_enabled or self.run_dir is None:
            return None
        from .logbook import write_cycle_file
        t0 = time.perf_counter()
        path = self.run_dir / f"cycle-{cycle:02d}.mcap"
        args = (path, rec, self.nominal, cycle, self.log_time_origin_ns)
        kwargs = dict(metadata=self.metadata(cycle, figures), attachments=self.attachments(),
                      scene_rate_hz=self.scenario.logging.rate_3d)
        if self._log_writer is not None:
            self._unsettled[cycle] = self._log_writer.submit(*args, **kwargs)
        else:
            write_cycle_file(*args, **kwargs)
        self._submitted[cycle] = time.perf_counter()
        seconds["logging"] = self._submitted[cycle] - t0
        self.times.logging += seconds["logging"]
        return path

    def metadata(self, cycle: int, figures: CycleFigures) -> dict[str, dict[str, str]]:
        s = self.scenario
        return {
            "scenario": {"name": s.name, "file": str(s.path), "law": s.controller.law,
                         "learning": s.cycle.learning, "iterations": str(s.cycle.iterations),
                         "step": repr(self.step), "coupling": s.cosim.coupling},
            "seeds": {k: str(v) for k, v in s.seeds.items()},
            "fmus": {f"{k}_guid": b.guid for k, b in self.fmus.items()}
                    | {f"{k}_file": b.path.name for k, b in self.fmus.items()},
            "versions": {"cycle_runner": __version__, **_package_versions()},
            "figures": {k: repr(v) for k, v in figures.as_dict().items()},
        }

    def attachments(self) -> list[tuple[str, bytes, str]]:
        return [(src.path.name, src.text.encode(), "application/yaml") for src in self.scenario.sources]

    def _settle(self, result: CycleResult) -> float:
        """Wait for the cycle's log to be on disk, then write its state file (so a state
        file always has its log beside it)."""
        got = self._unsettled.pop(result.figures.cycle, None)
        if got is None:
            return time.perf_counter()
        pending, snapshot = got
        pending.wait()
        if snapshot is not None:
            self._write_state(*snapshot)
        result.seconds["log_writer"] = pending.writer_s
        self.times.log_writer += pending.writer_s
        return time.perf_counter()

    def free(self) -> None:
        if self._log_writer is not None:
            self._log_writer.close()
            self._log_writer = None
        self.sim.free()


class _Ahead:
    """fn(*args) run in a thread; join() returns its result or raises what it raised."""

    def __init__(self, fn, *args) -> None:
        import threading
        self._out: tuple = (None, None)
        self._thread = threading.Thread(target=self._run, args=(fn, args), name="next-cycle", daemon=True)
        self._thread.start()

    def _run(self, fn, args) -> None:
        try:
            self._out = (fn(*args), None)
        except BaseException as e:      # KeyboardInterrupt included: re-raised in join()
            self._out = (None, e)

    def join(self, raise_error: bool = True):
        self._thread.join()
        result, error = self._out
        if error is not None and raise_error:
            raise error
        return result


def _package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for pkg in ("fmpy", "mcap", "numpy", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def new_run_dir(scenario: Scenario, out: Path | None) -> Path:
    """logs/<scenario>/<run-id>/, the run id a UTC timestamp (unique per process)."""
    base = Path(out) if out is not None else Path(scenario.logging.dir)
    run_id = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + f"-{os.getpid()}"
    path = base / scenario.name / run_id
    path.mkdir(parents=True, exist_ok=False)
    return path
