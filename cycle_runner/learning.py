"""Corrections between assembly cycles (docs/learning.md).

A learner sees one finished cycle (a CycleObservation) and returns the joint
offset to add to the next cycle's motor reference: q_ref,k+1 = q_ref,base + u_k+1,
where q_ref,base is the curve's joint path with its gravity pre-deflection. The
offset u is the total correction (not an increment), sampled on the cycle's
grid, (N, n) rad; its derivatives come from JointOffset.from_samples (a periodic
cubic spline on a closed cycle, a not-a-knot one on an open reference), so q_ref,
q_ref', q_ref'' stay consistent. Filters and shifts follow the reference too: on an
open reference nothing wraps from the end of the cycle to its start.

What a learner is kept from: samples where a joint's torque saturated are left out
of what it learns (the error there is the limit's, not the reference's), the ILC's
joint map is a damped least-squares inverse whose gain is bounded near singular
poses, and the ILC's change of correction per cycle is bounded.

The methods are declared once, in LEARNERS (name, class, the scenario `cycle.*`
fields it takes, whether it needs the tool position sensor, a one-line summary, whether
it needs the force sensor and the controller FMU parameters it sets: the `online*` and
`sensor*` methods switch on the controller's in-cycle push compensation);
scenario validation, the CLI's --learning choices and its --help follow from it.
Adding a method is one Learner class plus one LEARNERS line.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from cycle_runner.robot import ArmModel, point_jacobian, tool_pitch_jacobian
from cycle_runner.stiffness import estimate_contact_force, stiffness_correction
from cycle_runner.trajectory import JointOffset, JointReference, lowpass, shift
from cycle_runner.variables import PUSH_COMPENSATION


@dataclass(frozen=True)
class CycleObservation:
    """What one cycle left behind, on its sample grid t_k = k h (N samples).

    q_ref: motor reference used (N, n) rad; q_m: encoder angles (N, n) rad;
    tool: measured tool position (N, 3) m; tool_ref: its reference (N, 3) m;
    disturbance: the controller's joint disturbance estimate (N, n) N m, in the
    sense of the motor torque; tau: applied torque (N, n) N m; push_magnitude: N.
    """

    t: np.ndarray
    q_ref: np.ndarray
    q_m: np.ndarray
    tool: np.ndarray
    tool_ref: np.ndarray
    disturbance: np.ndarray
    tau: np.ndarray
    push_magnitude: float = 0.0
    cycle: int = 0
    saturated: np.ndarray | None = None     # (N,) bool: some joint's torque at its limit

    def learnable(self) -> np.ndarray:
        """(N,) bool: the samples a learner may learn from (no joint saturated)."""
        if self.saturated is None:
            return np.ones(len(self.t), bool)
        return ~np.asarray(self.saturated, bool).reshape(len(self.t), -1).any(axis=1)

    @property
    def step(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def tool_error(self) -> np.ndarray:
        """e = tool_ref - tool, (N, 3) m."""
        return np.asarray(self.tool_ref, float) - np.asarray(self.tool, float)


class Learner(ABC):
    """A between-cycle correction: update(observation of cycle k) -> u_{k+1} (N, n) rad."""

    name: str = "learner"

    @abstractmethod
    def update(self, cycle_data: CycleObservation) -> np.ndarray:
        """The total joint offset for the next cycle, (N, n) rad."""

    def reset(self) -> None:
        """Forget what was learned."""

    def state(self) -> dict[str, np.ndarray]:
        """What the learner has learned, as arrays (for keeping a cycle's state or resuming)."""
        return {}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Go back to a state() taken earlier."""

    @staticmethod
    def offset(correction: np.ndarray, step: float, periodic: bool = True) -> JointOffset:
        """The correction with consistent derivatives (periodic or open), to add to the reference."""
        return JointOffset.from_samples(correction, step, periodic)


class NoLearning(Learner):
    """u = 0 every cycle."""

    name = "none"

    def __init__(self, arm: ArmModel, reference: JointReference):
        self._shape = reference.q.shape

    def update(self, cycle_data: CycleObservation) -> np.ndarray:
        return np.zeros(self._shape)


class StiffnessLearner(Learner):
    """S: u = -K^-1 J(q_c)^T F_hat, F_hat = (J^T)^+ d (the joint disturbance estimate).

    Smoothed zero-phase at `cutoff` Hz (periodic or open as the reference is). The
    correction replaces the previous one (it does not accumulate): the push, and so
    its estimate, is the same whether or not the reference was pre-deflected. With
    every_cycle=False it is computed once, after the first cycle, and then held.
    Samples in saturation are left out: F_hat there is interpolated linearly in time
    from the nearest samples on either side that were not saturated. The change from
    the previous correction is bounded per cycle (bounded_increment, max_step rad).
    """

    name = "stiffness"

    def __init__(self, arm: ArmModel, reference: JointReference, cutoff: float | None = 5.0,
                 every_cycle: bool = True, max_step: float | None = 0.05):
        self.arm, self.reference = arm, reference
        self.cutoff, self.every_cycle, self.max_step = cutoff, every_cycle, max_step
        self._J = point_jacobian(arm, reference.q)
        self._u: np.ndarray | None = None

    def force_estimate(self, cycle_data: CycleObservation) -> np.ndarray:
        """F_hat (N, 3) N from the cycle's joint disturbance, saturated samples bridged."""
        F = estimate_contact_force(self._J, cycle_data.disturbance)
        return bridge_gaps(F, cycle_data.learnable())

    def update(self, cycle_data: CycleObservation) -> np.ndarray:
        if self._u is None or self.every_cycle:
            u = stiffness_correction(self.arm, self.reference, self.force_estimate(cycle_data), self.cutoff).q
            before = np.zeros_like(u) if self._u is None else self._u
            self._u = before + bounded_increment(u - before, self.max_step)
        return self._u.copy()

    def reset(self) -> None:
        self._u = None

    def state(self) -> dict[str, np.ndarray]:
        return {} if self._u is None else {"u": self._u.copy()}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        self._u = np.array(state["u"], float) if "u" in state else None


def bridge_gaps(y: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """y with the samples where keep is False replaced by linear interpolation in the
    sample index between the kept ones (held constant beyond the first and last kept
    sample; zeros if none is kept). y (N, m), keep (N,) bool -> (N, m)."""
    y = np.asarray(y, float)
    keep = np.asarray(keep, bool)
    if keep.all():
        return y
    if not keep.any():
        return np.zeros_like(y)
    k = np.arange(len(y))
    out = y.copy()
    for j in range(y.shape[1]):
        out[~keep, j] = np.interp(k[~keep], k[keep], y[keep, j])
    return out


def damped_pseudoinverse(J: np.ndarray, rel_damping: float = 0.02) -> np.ndarray:
    """Damped least-squares inverse of a path of Jacobians, damping tied to their singular values.

    With J_k = U S V^T (singular values s_i,k), eps = rel_damping * max_k,i s_i,k the
    threshold below which a pose counts as near-singular, and per pose
        lambda_k^2 = eps^2 - s_min,k^2   if s_min,k < eps,   else 0
        J_k^# = sum_i s_i / (s_i^2 + lambda_k^2) v_i u_i^T
    which minimises |J dq - e|^2 + lambda_k^2 |dq|^2. Away from singular poses it is
    the pseudoinverse; near them no direction gains more than 1 / eps (s / (s^2 +
    eps^2 - s^2) <= 1 / eps for s < eps, 1 / s <= 1 / eps otherwise), so a small tool
    error never turns into a large joint step. J (N, m, n) -> (N, n, m).
    """
    J = np.asarray(J, float)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)        # (N, m, r), (N, r), (N, r, n)
    eps = rel_damping * float(S.max()) if S.size else 0.0
    lam2 = np.maximum(eps**2 - S.min(axis=1) ** 2, 0.0)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(S > 0, S / (S**2 + lam2), 0.0)           # (N, r)
    return np.einsum("kri,kr,kjr->kij", Vt, w, U)


def bounded_increment(du: np.ndarray, max_step: float | None) -> np.ndarray:
    """du scaled down as a whole so that max |du| <= max_step (rad); unchanged below it
    or with max_step None. Scaling (not clipping) keeps the increment's shape smooth."""
    peak = float(np.abs(du).max()) if du.size else 0.0
    if max_step is None or peak <= max_step or not np.isfinite(peak):
        return du if np.isfinite(peak) else np.zeros_like(du)
    return du * (max_step / peak)


def pitch_extended_jacobian(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """[J_tool; d pitch / dq] along a path: (N, n) -> (N, 4, n). Square for the 4-DOF arm."""
    return np.concatenate([point_jacobian(arm, q), tool_pitch_jacobian(arm, q)[:, None, :]], axis=1)


class IlcLearner(Learner):
    """Reference-update ILC with a lead and a zero-phase Q filter:

        dq_k(t) = J_e(q_c(t))^# [m_k(t) e_k(t); 0]   (tool error to joints, pitch held)
        u_k+1   = Q( u_k + B(gain * dq_k(t + lead)) )
    J_e the pitch-extended Jacobian (for n >= 4; the tool Jacobian alone below), ^# its
    damped least-squares inverse (damped_pseudoinverse, rel_damping), e the tool error,
    m_k(t) = 0 where a joint saturated (those samples keep the previous correction),
    B the per-cycle bound (bounded_increment: max |change| <= max_step rad), Q a
    Butterworth (order 2 at `cutoff` Hz by default) run forward and back: periodic on a
    closed cycle, with reflected edges on an open reference (trajectory.lowpass). The
    lead (rounded to whole steps) advances the error by the loop's lag; on an open
    reference the last `lead` of the cycle holds its final value.
    """

    name = "ilc"

    def __init__(self, arm: ArmModel, reference: JointReference, gain: float = 0.9, lead: float = 0.010,
                 cutoff: float = 3.0, order: int = 2, use_pitch: bool | None = None,
                 rel_damping: float = 0.02, max_step: float | None = 0.02):
        self.arm, self.reference = arm, reference
        self.gain, self.lead, self.cutoff, self.order = gain, lead, cutoff, order
        self.rel_damping, self.max_step = rel_damping, max_step
        self.periodic = reference.periodic
        use_pitch = arm.ndof >= 4 if use_pitch is None else use_pitch
        J = pitch_extended_jacobian(arm, reference.q) if use_pitch else point_jacobian(arm, reference.q)
        self._Jinv = damped_pseudoinverse(J, rel_damping)  # (N, n, m)
        self._rows = J.shape[1]
        self._u = np.zeros(reference.q.shape)

    def joint_error(self, tool_error: np.ndarray) -> np.ndarray:
        """J_e^+ [e; 0]: (N, 3) m -> (N, n) rad."""
        e = np.zeros((len(tool_error), self._rows))
        e[:, :3] = tool_error
        return np.einsum("knm,km->kn", self._Jinv, e)

    def q_filter(self, y: np.ndarray) -> np.ndarray:
        return lowpass(y, self.reference.step, self.cutoff, self.order, periodic=self.periodic)

    def update(self, cycle_data: CycleObservation) -> np.ndarray:
        e = np.where(cycle_data.learnable()[:, None], cycle_data.tool_error, 0.0)
        dq = shift(self.joint_error(e), self.lead, self.reference.step, periodic=self.periodic)
        self._u = self.q_filter(self._u + bounded_increment(self.gain * dq, self.max_step))
        return self._u.copy()

    def reset(self) -> None:
        self._u = np.zeros_like(self._u)

    def state(self) -> dict[str, np.ndarray]:
        return {"u": self._u.copy()}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        self._u = np.array(state["u"], float) if "u" in state else np.zeros_like(self._u)


class StiffnessThenIlc(Learner):
    """S once, from cycle 1; ILC on the residual from cycle 2 on: u = u_S + u_ILC.

    The two are never updated from the same cycle: cycle 1's tool error is the
    deflection S removes, and learning it as well would count it twice.
    """

    name = "stiffness+ilc"

    def __init__(self, arm: ArmModel, reference: JointReference, stiffness_cutoff: float | None = 5.0,
                 **ilc_params):
        self.s = StiffnessLearner(arm, reference, stiffness_cutoff, every_cycle=False)
        self.ilc = IlcLearner(arm, reference, **ilc_params)
        self._u_s: np.ndarray | None = None

    def update(self, cycle_data: CycleObservation) -> np.ndarray:
        if self._u_s is None:
            self._u_s = self.s.update(cycle_data)
            return self._u_s.copy()
        return self._u_s + self.ilc.update(cycle_data)

    def reset(self) -> None:
        self._u_s = None
        self.s.reset()
        self.ilc.reset()

    def state(self) -> dict[str, np.ndarray]:
        out = {f"ilc.{k}": v for k, v in self.ilc.state().items()}
        out |= {f"s.{k}": v for k, v in self.s.state().items()}
        if self._u_s is not None:
            out["u_s"] = self._u_s.copy()
        return out

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        self.ilc.load_state({k[4:]: v for k, v in state.items() if k.startswith("ilc.")})
        self.s.load_state({k[2:]: v for k, v in state.items() if k.startswith("s.")})
        self._u_s = np.array(state["u_s"], float) if "u_s" in state else None


class OnlineCompensation(NoLearning):
    """No correction between cycles: the controller FMU estimates the push while it happens
    (its torque-residual observer) and pre-deflects the reference at once by -K^-1 J^T F_hat
    (fmu/controller/push_observer.c, docs/learning.md#online)."""

    name = "online"


class OnlineThenIlc(IlcLearner):
    """The online compensation inside the cycle, ILC between cycles on what is left: what
    repeats (the torque error's share of F_hat, the model error, the filter's lag), not the
    push, which the compensation has already taken out."""

    name = "online+ilc"


class SensorCompensation(NoLearning):
    """As `online`, with F_hat from the force sensor at the contact point instead of the observer."""

    name = "sensor"


class SensorThenIlc(IlcLearner):
    """As `online+ilc`, with F_hat from the force sensor."""

    name = "sensor+ilc"


@dataclass(frozen=True)
class LearnerSpec:
    """One learning method as the scenario, the CLI and the cycle loop see it.

    cls is built as cls(arm, reference, **keywords), the keywords read from the scenario's
    `cycle` section: params maps each constructor keyword to its field path under `cycle.`
    (e.g. "gain" -> "ilc.gain"). needs_tool_sensor: the method learns from the measured tool
    position (cycle.tool_sensor_noise applies to it); the others use only encoders, torques
    and the controller's disturbance estimate. needs_force_sensor: the controller reads the
    force sensor at the contact point (cycle.force_sensor_noise, force_sensor_bias apply).
    controller_parameters: the controller FMU parameters the method sets (its in-cycle
    push compensation, variables.PUSH_COMPENSATION).
    """

    name: str
    cls: type[Learner]
    params: Mapping[str, str] = field(default_factory=dict)
    needs_tool_sensor: bool = False
    summary: str = ""
    needs_force_sensor: bool = False
    controller_parameters: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "controller_parameters", MappingProxyType(dict(self.controller_parameters)))

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors beyond encoders and torque the method needs: "tool position", "force"."""
        return tuple(s for s, needed in (("tool position", self.needs_tool_sensor),
                                         ("force", self.needs_force_sensor)) if needed)

    @property
    def scenario_fields(self) -> tuple[str, ...]:
        """The scenario fields the method reads, e.g. ("cycle.ilc.gain", ...)."""
        return tuple(f"cycle.{path}" for path in self.params.values())

    def keywords(self, cycle_settings: Any) -> dict[str, Any]:
        """Constructor keywords from the scenario's `cycle` settings (scenario.Cycle)."""
        out = {}
        for keyword, path in self.params.items():
            value = cycle_settings
            for part in path.split("."):
                value = getattr(value, part)
            out[keyword] = value
        return out


_ILC_PARAMS = {"gain": "ilc.gain", "lead": "ilc.lead", "cutoff": "ilc.q_cutoff"}
# The sensor's reading does not depend on the compensation, so its filter may be faster than the
# observer's loop allows (60 against 40 rad/s); faster, 0.1 N of sensor noise reaches the torque
# through F_hat'' (torque total variation 66 N m at 60 rad/s, 103 at 100, 351 at 200 on closed_curve).
_SENSOR_COMPENSATION = {"push_compensation": PUSH_COMPENSATION["sensor"], "push_filter_bandwidth": 60.0}

LEARNERS: dict[str, LearnerSpec] = {spec.name: spec for spec in (
    LearnerSpec("none", NoLearning, {}, False, "no correction: every cycle runs the same reference"),
    LearnerSpec("stiffness", StiffnessLearner, {}, False,
                "pre-deflect by K^-1 J^T F, F estimated from the joint disturbance"),
    LearnerSpec("ilc", IlcLearner, _ILC_PARAMS, True,
                "iterative learning: the tool error, in joints, added to the reference"),
    LearnerSpec("stiffness+ilc", StiffnessThenIlc, _ILC_PARAMS, True,
                "the stiffness correction once after cycle 1, then ILC on what is left"),
    LearnerSpec("online", OnlineCompensation, {}, False,
                "the push estimated in the cycle by the controller's observer, compensated at once",
                controller_parameters={"push_compensation": PUSH_COMPENSATION["observer"]}),
    LearnerSpec("online+ilc", OnlineThenIlc, _ILC_PARAMS, True,
                "online compensation in the cycle, ILC between cycles on what repeats",
                controller_parameters={"push_compensation": PUSH_COMPENSATION["observer"]}),
    LearnerSpec("sensor", SensorCompensation, {}, False,
                "the push read by a force sensor at the contact point, compensated at once",
                needs_force_sensor=True,
                controller_parameters=_SENSOR_COMPENSATION),
    LearnerSpec("sensor+ilc", SensorThenIlc, _ILC_PARAMS, True,
                "force-sensor compensation in the cycle, ILC between cycles on what repeats",
                needs_force_sensor=True,
                controller_parameters=_SENSOR_COMPENSATION),
)}
LEARNING_METHODS: tuple[str, ...] = tuple(LEARNERS)


def learning_methods_text(indent: str = "  ") -> str:
    """Per method, for --help: its name and summary, then what it needs and which scenario
    fields it reads."""
    width = max(map(len, LEARNERS))
    lines = []
    for s in LEARNERS.values():
        lines.append(f"{indent}{s.name:<{width}}  {s.summary}")
        needs = "needs the tool position sensor" if s.needs_tool_sensor else "no tool sensor"
        if s.needs_force_sensor:
            needs += ("; needs the force sensor" if s.needs_tool_sensor else ", needs the force sensor")
        reads = "; reads " + ", ".join(s.scenario_fields) if s.params else ""
        lines.append(f"{indent}{'':<{width}}  ({needs}{reads})")
    return "\n".join(lines)


def make_learner(method: str, arm: ArmModel, reference: JointReference, **params) -> Learner:
    """The learner of `method` (a key of LEARNERS) for the curve's joint path `reference`.

    reference is q_c, the joint path that puts the tool on the curve (without the
    gravity pre-deflection): the Jacobians are evaluated along it. params: constructor
    keywords (see LearnerSpec.keywords for those a scenario sets).
    """
    spec = LEARNERS.get(method)
    if spec is None:
        raise ValueError(f"unknown learning method {method!r}; one of {', '.join(LEARNERS)}")
    return spec.cls(arm, reference, **params)
