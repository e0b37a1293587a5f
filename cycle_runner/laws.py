"""The control laws of the controller FMU, declared once.

Each `Law` names its code (the FMU's Integer parameter ``law``), its own gain
variables, the disturbance signal the learners get from it, the largest
communication step its update carries and, where it has one, the Python-side
derivation of FMU parameters from the scenario (MPC's feedback gains). From
`LAWS` follow the controller FMU's variable list (variables.controller_variables),
the generated C enum and dispatch table (codegen.laws_header / laws_source), the
scenario's gain names and checks, the CLI's ``--law`` choices and the tests' law
lists. A law's C code is ``fmu/controller/laws/<name>.c``, which defines the
``const LawOps law_<name>`` the generated table points to.

Adding a law: write its C file and add one entry to `LAWS` (its gains inside it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Optional

import numpy as np

from .variables import Relation, Variable

DISTURBANCE_KINDS = ("estimate", "torque_residual")

# Margin on the stability limit of a sampled loop gain: 0.8 keeps the loop stable when the
# arm's inertia is up to 25 % below the nominal model's (the true loop gain is M0/M times the
# nominal one).
LOOP_MARGIN = 0.8

# A step passes while h <= max_step * (1 + STEP_ROUNDING): a master's t_{k+1} - t_k differs from
# its nominal step by round-off (fmu/controller/law.h has the same constant).
STEP_ROUNDING = 1e-9

Violation = tuple[tuple[str, ...], str, str]   # (gain names, what is wrong, what is allowed)


def _no_bound(gains: Mapping[str, float]) -> float:
    return math.inf


@dataclass(frozen=True)
class Law:
    """One control law of the controller FMU.

    ``gains``: its scalar gain parameters (scenario ``controller.gains``); ``joint_parameters``:
    per-joint parameters (declared with shape (), one value a joint in the FMU) that
    ``derive_parameters`` computes from the scenario rather than the user tuning them.
    ``disturbance``: "estimate" (the FMU's ``disturbance`` output is the law's estimate) or
    "torque_residual" (the law has none; the learners compute it from the nominal model).
    """

    name: str
    code: int
    summary: str
    gains: tuple[Variable, ...]
    disturbance: str
    step_bound: Callable[[Mapping[str, float]], float] = _no_bound
    step_rule: str = ""            # the step bound as a rule, for messages
    relations: tuple[Relation, ...] = ()   # conditions between its gains (checked by the FMU too)
    joint_parameters: tuple[Variable, ...] = ()
    derive_parameters: Optional[Callable[[object, float, int], dict[str, object]]] = None

    def __post_init__(self) -> None:
        if self.disturbance not in DISTURBANCE_KINDS:
            raise ValueError(f"law {self.name}: disturbance {self.disturbance!r} not in {DISTURBANCE_KINDS}")

    def gain_defaults(self) -> dict[str, float]:
        """The shared gains and this law's, at the controller FMU's start values."""
        return {v.name: float(v.start) for v in SHARED_GAINS + self.gains}

    def max_step(self, gains: Mapping[str, float]) -> float:
        """Largest communication step h (s) the law's update carries at these gains (missing
        ones at their start values); math.inf where the law imposes none. The FMU refuses a
        doStep with a larger h, computing the same number."""
        return self.step_bound({**self.gain_defaults(), **gains})

    def allows_step(self, step: float, gains: Mapping[str, float]) -> bool:
        """Whether the FMU accepts a doStep of `step` seconds at these gains."""
        return step <= self.max_step(gains) * (1.0 + STEP_ROUNDING)

    def problems(self, gains: Mapping[str, float], label: str) -> list[Violation]:
        """Relations between this law's gains (missing ones at their start values) that fail."""
        g = {**self.gain_defaults(), **gains}
        return [(rel.names, f"{rel.text} does not hold for {label} ("
                 + ", ".join(f"{name} = {g[name]:g}" for name in rel.names) + ")", rel.text)
                for rel in self.relations if not rel.holds(g)]

    def fmu_gains(self, controller, step: float, ndof: int) -> dict[str, object]:
        """The controller FMU parameters for this law: the scenario's explicit gains
        (``controller.gains``) plus those the law derives from the scenario and the step."""
        out: dict[str, object] = dict(controller.gains)
        if self.derive_parameters is not None:
            out.update(self.derive_parameters(controller, step, ndof))
        return out


def _gain(name: str, start: float, unit: str, description: str, *, strict: bool = True,
          lo: float = 0.0, hi: float = 1e4) -> Variable:
    """A Real gain parameter in [lo, hi]; strict: must be > lo, else >= lo. The upper bounds
    are far beyond any tuning, there so that an absurd value is refused, not run."""
    return Variable(name, "Real", "parameter", (), start, unit, description,
                    min=lo, max=hi, min_exclusive=strict)


def _joint(v: Variable, n: int) -> Variable:
    return replace(v, shape=(n,))


# Gains every law reads (the surface theta = e' + lambda e, sigma = psi theta is logged by all).
SHARED_GAINS: tuple[Variable, ...] = (
    _gain("lambda", 5.0, "1/s", "surface slope: theta = e' + lambda e"),
    _gain("psi", 1.0, "1", "surface scale psi (diagonal, equal per joint)", lo=1e-3, hi=1e3, strict=False),
    _gain("filter_tau", 0.005, "s",
          "time constant of the low-pass filters (FASTSMC u_eq, SMC disturbance estimate)",
          lo=1e-6, hi=10.0, strict=False),
)


# ------------------------------------------------------------------------------------------ SMC

def _smc_step(g: Mapping[str, float]) -> float:
    """Classical SMC, v = -k sat(sigma / phi). Inside the boundary layer the sampled loop
    (nominal model exact, v held over the step) is

        sigma_{k+1} = (1 - h K (1 + lambda h / 2)) sigma_k + O(lambda^2 h^2),  K = k / phi,

    stable for h K < 2 (lambda h << 1). With the loop margin 0.8: h k / phi <= 1.6, that is
    h <= 1.6 phi / k."""
    return 2.0 * LOOP_MARGIN * g["smc_phi"] / g["smc_k"]


SMC = Law(
    name="smc", code=1, summary="classical sliding mode, boundary layer phi",
    gains=(
        _gain("smc_k", 8.0, "1/s2", "SMC switching gain", hi=1e6),
        _gain("smc_phi", 0.005, "1/s", "SMC boundary layer", lo=1e-9, hi=1e3, strict=False),
    ),
    disturbance="estimate", step_bound=_smc_step, step_rule="h smc_k / smc_phi <= 1.6",
)


# ---------------------------------------------------------------------------------------- STSMC

STSMC = Law(
    name="stsmc", code=2, summary="conventional super-twisting sliding mode",
    gains=(_gain("stsmc_omega0", 40.0, "1/s3", "STSMC disturbance-rate bound", hi=1e6),),
    # w' = -l2 sgn(sigma) is constant over a step: its Euler update is exact, no step bound.
    disturbance="estimate",
)


# -------------------------------------------------------------------------------------- FASTSMC

def _fastsmc_step(g: Mapping[str, float]) -> float:
    """The adaptive gain's explicit update L_{k+1} = L_k - h (r0 + r_k) atan(s_k), with
    s = L - |u_eq| / (mu beta0) - eps (u_eq held), has ds/dL = 1, so near s = 0

        s_{k+1} = (1 - h (r0 + r_k)) s_k,

    stable for h (r0 + r_k) <= 2 (away from 0, atan(s)/s < 1 only helps). r rises to r_max:
    (r0 + r_max) h <= 2, h <= 2 / (r0 + r_max). The other states (w, Psi, the low-pass
    filters) have exact updates for held inputs."""
    return 2.0 / (g["r0"] + g["r_max"])


_FASTSMC_RELATIONS = (
    Relation("L_min <= L_max", ("L_max", "L_min"), "{L_min} <= {L_max}",
             lambda v: v["L_min"] <= v["L_max"]),
    Relation("L_min <= k0 <= L_max", ("k0", "L_min", "L_max"), "{L_min} <= {k0} && {k0} <= {L_max}",
             lambda v: v["L_min"] <= v["k0"] <= v["L_max"]),
    Relation("0 < mu < 1/beta0", ("mu", "beta0"), "{mu} < 1.0 / {beta0}",
             lambda v: v["mu"] < 1.0 / v["beta0"]),
)


def _fastsmc_parameters(controller, step: float, ndof: int) -> dict[str, object]:
    """fastsmc_psi of every joint: the paper's psi is a constant diagonal matrix (eq. 10).
    The scenario's gain `psi` is one number, meaning every joint; the FMU's parameter
    fastsmc_psi[i] takes one value a joint (another tool may set them apart)."""
    psi = float(controller.gains.get("psi", SHARED_GAINS[1].start))
    return {"fastsmc_psi": np.full(ndof, psi)}


FASTSMC = Law(
    name="fastsmc", code=3,
    summary="fuzzy adaptive super-twisting sliding mode, arctangent surface",
    gains=(
        _gain("beta", 5.0, "1/s", "FASTSMC surface decay rate"),
        _gain("eps_phi", 3e-4, "1", "arctangent switching width", lo=1e-9, hi=10.0, strict=False),
        # eq. 17's 0 < mu < 1/beta0 < 1: beta0 > 1, a bound (mu beta0 < 1 is a relation below).
        _gain("beta0", 1.99, "1", "adaptive gain: beta0 > 1 (eq. 17)", lo=1.0, hi=100.0),
        _gain("k0", 3.0, "1", "adaptive gain: L(0)", hi=1e5),
        _gain("r0", 3.0, "1", "adaptive gain: r0"),
        _gain("gamma", 5.0, "1", "adaptive gain: gamma", strict=False),
        _gain("mu", 0.2, "1", "adaptive gain: mu, 0 < mu < 1/beta0", lo=1e-6, hi=100.0, strict=False),
        _gain("eps", 3.0, "1", "adaptive gain: eps (floor of L)", hi=1e5),
        _gain("L_min", 0.05, "1", "lower bound of L", hi=1e5),
        _gain("L_max", 50.0, "1", "upper bound of L", hi=1e5),
        _gain("r_max", 500.0, "1", "upper bound of r", strict=False, hi=1e5),
        _gain("fuzzy_scale_sigma", 60.0, "1", "fuzzy input scale of sigma", hi=1e6),
        _gain("fuzzy_scale_dsigma", 6.0, "1", "fuzzy input scale of sigma'", hi=1e6),
        _gain("fuzzy_alpha", 3.0, "1", "spacing of the fuzzy set centres", lo=1e-3, hi=100.0, strict=False),
        _gain("fuzzy_rho", 1.4, "1", "width of the fuzzy sets", lo=1e-3, hi=100.0, strict=False),
        _gain("fuzzy_delta", 500.0, "1", "fuzzy adaptation rate delta", strict=False, hi=1e6),
        _gain("fuzzy_psi_max", 10.0, "1", "bound of each fuzzy consequent", hi=1e3),
    ),
    disturbance="estimate", step_bound=_fastsmc_step, step_rule="(r0 + r_max) h <= 2",
    relations=_FASTSMC_RELATIONS,
    joint_parameters=(
        Variable("fastsmc_psi", "Real", "parameter", (), 1.0, "1",
                 "FASTSMC surface scale psi_i, the diagonal of eq. 10's psi (from the gain psi)",
                 min=1e-3, max=1e3),
    ),
    derive_parameters=_fastsmc_parameters,
)


# ------------------------------------------------------------------------------------------ MPC

def _mpc_parameters(controller, step: float, ndof: int) -> dict[str, object]:
    """mpc_kp, mpc_kd of every joint: the first-move gain of the scenario's receding-horizon
    MPC (controller.mpc: horizon, weights) at the communication step (cycle_runner.mpc)."""
    from .mpc import mpc_gains
    m = controller.mpc
    kp, kd = mpc_gains(step, m.horizon, m.q_weight, m.qd_weight, m.r_weight)
    return {"mpc_kp": np.full(ndof, kp), "mpc_kd": np.full(ndof, kd)}


MPC = Law(
    name="mpc", code=4, summary="unconstrained receding-horizon MPC on the linearised error (baseline)",
    gains=(),
    # No controller state; its gains are designed for the step they run at.
    disturbance="torque_residual",
    joint_parameters=(
        Variable("mpc_kp", "Real", "parameter", (), 100.0, "1/s2",
                 "MPC position gain (computed from the MPC horizon and weights)", min=0.0, max=1e8),
        Variable("mpc_kd", "Real", "parameter", (), 20.0, "1/s",
                 "MPC velocity gain (computed from the MPC horizon and weights)", min=0.0, max=1e6),
    ),
    derive_parameters=_mpc_parameters,
)


# ------------------------------------------------------------------ task-space impedance MPC

def _tsmpc_parameters(controller, step: float, ndof: int) -> dict[str, object]:
    """tsmpc_kx, tsmpc_dx: the first-move gains of eq. 35's horizon on the task-space
    impedance error (cycle_runner.mpc.impedance_mpc_gains), one value a joint as MPC's."""
    from .mpc import impedance_mpc_gains
    g = {**{v.name: float(v.start) for v in TSMPC_GAINS}, **controller.gains}
    kx, dx = impedance_mpc_gains(step, g["tsmpc_k"], g["tsmpc_d"], int(round(g["tsmpc_horizon"])))
    return {"tsmpc_kx": np.full(ndof, kx), "tsmpc_dx": np.full(ndof, dx)}


TSMPC_GAINS = (
    _gain("tsmpc_k", 100.0, "1/s2", "task-space impedance stiffness K/M (eq. 36)", hi=1e8),
    _gain("tsmpc_d", 20.0, "1/s", "task-space impedance damping D/M (eq. 36)", hi=1e5),
    _gain("tsmpc_horizon", 5.0, "1", "horizon d of eq. 35 (steps, rounded)", strict=False, hi=1000.0),
    _gain("tsmpc_rho", 0.01, "m2", "weight of the joint reference against the tool error (regulariser)",
          lo=1e-9, hi=10.0, strict=False),
)


TSMPC = Law(
    name="tsmpc", code=6,
    summary="task-space impedance MPC of the tool point (eqs. 35-36), null space on the joint reference",
    gains=TSMPC_GAINS,
    disturbance="torque_residual",
    # The task-space error under the held command is the double integrator of the PD law with
    # (k_x, d_x) <= (tsmpc_k, tsmpc_d) (the horizon only lowers them): the PD bound on the
    # one-step gains, with the loop margin.
    step_bound=lambda g: LOOP_MARGIN * min(2.0 / g["tsmpc_d"], 2.0 * g["tsmpc_d"] / g["tsmpc_k"]),
    step_rule="h <= 0.8 min(2 / tsmpc_d, 2 tsmpc_d / tsmpc_k)",
    joint_parameters=(
        Variable("tsmpc_kx", "Real", "parameter", (), 100.0, "1/s2",
                 "task-space MPC position gain (computed from tsmpc_k, tsmpc_d, tsmpc_horizon)",
                 min=0.0, max=1e8),
        Variable("tsmpc_dx", "Real", "parameter", (), 20.0, "1/s",
                 "task-space MPC velocity gain (computed from tsmpc_k, tsmpc_d, tsmpc_horizon)",
                 min=0.0, max=1e6),
    ),
    derive_parameters=_tsmpc_parameters,
)


# The registry, in code order. A new law is one entry here (a Law(...) with its gains inside)
# and its C file fmu/controller/laws/<name>.c.
LAWS: dict[str, Law] = {law.name: law for law in (
    SMC,
    STSMC,
    FASTSMC,
    MPC,
    Law(name="pd", code=5, summary="PD with gravity and friction compensation (industrial baseline)",
        gains=(_gain("pd_kp", 2500.0, "1/s2", "PD position gain, times the axis inertia", hi=1e8),
               _gain("pd_kd", 100.0, "1/s", "PD velocity gain, times the axis inertia", hi=1e5)),
        disturbance="torque_residual",
        # The sampled axis e'' = -kp e_k - kd e'_k is stable for h < min(2/kd, 2 kd/kp) (Jury,
        # derived in fmu/controller/laws/pd.c); with the loop margin:
        step_bound=lambda g: LOOP_MARGIN * min(2.0 / g["pd_kd"], 2.0 * g["pd_kd"] / g["pd_kp"]),
        step_rule="h <= 0.8 min(2 / pd_kd, 2 pd_kd / pd_kp)"),
    TSMPC,
)}
LAW_NAMES: tuple[str, ...] = tuple(LAWS)
LAW_CODES: dict[str, int] = {law.name: law.code for law in LAWS.values()}


def law_variables(n: int) -> list[Variable]:
    """The controller FMU's law parameters: `law`, the shared gains and every law's own."""
    out = [Variable("law", "Integer", "parameter", (), LAWS["fastsmc"].code, "",
                    "control law: " + ", ".join(
                        f"{l.code} {l.name.upper()}" + ("" if l.disturbance == "estimate"
                                                        else " (no disturbance estimate)")
                        for l in LAWS.values()),
                    min=min(LAW_CODES.values()), max=max(LAW_CODES.values())),
           *SHARED_GAINS]
    for law in LAWS.values():
        out += [*law.gains, *(_joint(v, n) for v in law.joint_parameters)]
    return out


def controller_relations() -> tuple[Relation, ...]:
    """Every law's relations: the controller FMU checks them all at initialisation."""
    return tuple(rel for law in LAWS.values() for rel in law.relations)


def all_gains() -> tuple[Variable, ...]:
    """Every scalar gain a scenario may set: the shared ones and every law's."""
    return SHARED_GAINS + tuple(v for law in LAWS.values() for v in law.gains)


def _check_registry() -> None:
    codes = [law.code for law in LAWS.values()]
    if codes != list(range(1, len(codes) + 1)):
        raise ValueError(f"law codes must be 1..{len(codes)} in declaration order, got {codes}")
    names = [v.name for v in all_gains()] + [v.name for l in LAWS.values() for v in l.joint_parameters]
    if len(names) != len(set(names)):
        raise ValueError("two laws declare a gain of the same name")


_check_registry()
