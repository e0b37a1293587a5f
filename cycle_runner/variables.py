"""The FMU variables, written once.

Each FMU's variable list generates both its ``modelDescription.xml`` and the C
header of value references, so the two cannot drift. Value references are
numbered per type from 0 (FMI 2.0 allows a separate space per type), so the C
layer stores Reals in ``r[vr]``, Integers in ``i[vr]`` and so on, and an array
variable ``q`` of shape (n,) is the scalars ``q[1]..q[n]`` at ``VR_q + k``.

Every parameter and input carries its bounds (``min``, ``max``, ``min_exclusive``), and
the few conditions between variables are a relation table per FMU (``PLANT_RELATIONS``;
the controller's come from its laws, ``laws.controller_relations``), each a Python predicate with the matching C expression. The
generated C checks both in the FMI layer; ``ModelVariables.check`` applies the same ones
in Python, with the same messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence, Union

import numpy as np

Start = Union[float, int, bool, str, Sequence[float], None]

CAUSALITIES = ("parameter", "input", "output", "local")
TYPES = ("Real", "Integer", "Boolean", "String")

INT_MIN, INT_MAX = -2**31, 2**31 - 1  # the C int of fmi2Integer

# Torque-error shapes of the plant FMU, as the Integer parameter `torque_error_shape`.
TORQUE_ERROR_SHAPES = {"none": 0, "sine": 1, "sin2_pulse": 2}

# What the controller pre-deflects its reference by, as the Integer parameter `push_compensation`
# (fmu/controller/push_observer.c, docs/learning.md#online).
PUSH_COMPENSATION = {"none": 0, "observer": 1, "sensor": 2}


@dataclass(frozen=True)
class Variable:
    """One (possibly array-valued) FMU variable."""

    name: str
    type: str
    causality: str
    shape: tuple[int, ...] = ()
    start: Start = None
    unit: str = ""
    description: str = ""
    tunable: bool = False  # a parameter the importer may change between steps
    min: float | None = None      # inclusive lower bound, written to modelDescription.xml
    max: float | None = None      # inclusive upper bound, written to modelDescription.xml
    min_exclusive: bool = False   # the value must be > min (not >=); the XML still carries min
    # An output's direct dependencies (ModelStructure): base names of the inputs and
    # continuous states whose present value it reads; "tau[i]" reads element i only.
    depends_on: tuple[str, ...] = ()
    derivative_of: str = ""       # Model Exchange: this variable is the derivative of that state

    @property
    def size(self) -> int:
        return math.prod(self.shape) if self.shape else 1

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "tunable" if self.tunable else "fixed"
        if self.type == "Real" and self.causality in ("input", "output", "local"):
            return "continuous"
        return "discrete"

    def scalar_names(self) -> list[str]:
        """FMI structured names, 1-based: q[1], com[2,3]."""
        if not self.shape:
            return [self.name]
        if len(self.shape) == 1:
            return [f"{self.name}[{k + 1}]" for k in range(self.shape[0])]
        rows, cols = self.shape
        return [f"{self.name}[{i + 1},{j + 1}]" for i in range(rows) for j in range(cols)]

    def scalar_starts(self) -> list:
        if self.start is None:
            return [None] * self.size
        if isinstance(self.start, (list, tuple)):
            flat = _flatten(self.start)
            if len(flat) != self.size:
                raise ValueError(f"start of {self.name} has {len(flat)} values, expected {self.size}")
            return flat
        return [self.start] * self.size


@dataclass(frozen=True)
class ScalarVariable:
    name: str
    base: str
    type: str
    causality: str
    variability: str
    vr: int
    start: object
    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False

    def range_text(self) -> str:
        """The allowed range as the FMU's messages state it: '[1, 4]', '(0, 1000]'."""
        unbounded = (INT_MIN, INT_MAX) if self.type == "Integer" else (-_DBL_MAX, _DBL_MAX)
        lo = _fmt(self.type, unbounded[0] if self.min is None else self.min)
        hi = _fmt(self.type, unbounded[1] if self.max is None else self.max)
        return f"{'(' if self.min_exclusive else '['}{lo}, {hi}]"

    def bound_problem(self, value: object) -> str | None:
        """Why `value` is outside this scalar's bounds (the FMU's message), or None."""
        if self.type == "Real":
            x = float(value)  # type: ignore[arg-type]
            if not math.isfinite(x):
                return f"{self.name} = {x:g} is not a finite number"
        elif self.type == "Integer":
            if isinstance(value, float) and not value.is_integer():
                return f"{self.name} = {value:g} is not an integer"
            x = int(value)  # type: ignore[call-overload]
        else:
            return None
        below = self.min is not None and (x <= self.min if self.min_exclusive else x < self.min)
        above = self.max is not None and x > self.max
        if below or above:
            return f"{self.name} = {_fmt(self.type, x)} is out of range; allowed: {self.range_text()}"
        return None


_DBL_MAX = 1.7976931348623157e308  # the C tables' bound of an unbounded Real


def _fmt(type_: str, x: float) -> str:
    """A number as the C side prints it: %d for Integer, %g for Real."""
    return "%d" % x if type_ == "Integer" else "%g" % x


@dataclass(frozen=True)
class Relation:
    """A condition between variables that their bounds alone cannot state, written once:
    a Python predicate and the matching C expression (the FMI layer checks the C one at
    initialisation, ModelVariables.check the Python one).

    `names` are the base names read, `subject` first (the variable the message names). In
    `c`, `{name}` stands for the value: a scalar, element k of an (n,) variable or a
    pointer to row k of an (n, m) one when `per_joint`, for k = 1..n. `holds` takes the
    same values by name (row k as a tuple). `c_helpers` is C code the expression calls,
    emitted once into the generated variables.c."""

    text: str
    names: tuple[str, ...]
    c: str
    holds: Callable[[Mapping[str, object]], bool] = field(repr=False, compare=False)
    per_joint: bool = False
    c_helpers: str = ""

    @property
    def subject(self) -> str:
        return self.names[0]


@dataclass(frozen=True)
class ModelVariables:
    """The variables of one FMU for a given number of joints."""

    model_name: str
    description: str
    ndof: int
    variables: tuple[Variable, ...]
    relations: tuple[Relation, ...] = ()
    # Model Exchange: the continuous states' base names, in the order of the state vector
    # (each has a variable declaring derivative_of it); empty: co-simulation only.
    states: tuple[str, ...] = ()

    def derivative(self, state: str) -> Variable:
        """The variable that is the time derivative of `state`."""
        for v in self.variables:
            if v.derivative_of == state:
                return v
        raise KeyError(f"{self.model_name}: no variable is the derivative of {state!r}")

    def scalars(self) -> list[ScalarVariable]:
        counters = {t: 0 for t in TYPES}
        out = []
        for v in self.variables:
            for name, start in zip(v.scalar_names(), v.scalar_starts()):
                out.append(ScalarVariable(name, v.name, v.type, v.causality, v.variability,
                                          counters[v.type], start, v.unit, v.description,
                                          v.min, v.max, v.min_exclusive))
                counters[v.type] += 1
        return out

    def base_vr(self) -> dict[str, int]:
        """Value reference of the first scalar of every variable, by base name."""
        first: dict[str, int] = {}
        for s in self.scalars():
            first.setdefault(s.base, s.vr)
        return first

    def vr(self, name: str) -> int:
        """Value reference of a scalar by its FMI name, e.g. 'q[2]'."""
        for s in self.scalars():
            if s.name == name:
                return s.vr
        raise KeyError(name)

    def vrs(self, base: str) -> list[int]:
        """Value references of all scalars of one variable, in order."""
        return [s.vr for s in self.scalars() if s.base == base]

    def _pairs(self, values: Mapping[str, object]) -> list[tuple[ScalarVariable, object]]:
        """{variable: value} -> (scalar, value as given), arrays flattened row-major."""
        scalars = self.scalars()
        by_base: dict[str, list[ScalarVariable]] = {}
        by_name = {s.name: s for s in scalars}
        for s in scalars:
            by_base.setdefault(s.base, []).append(s)
        out = []
        for key, value in values.items():
            targets = by_base.get(key) or ([by_name[key]] if key in by_name else None)
            if targets is None:
                raise KeyError(f"{self.model_name} has no variable {key!r}")
            flat = [value] if isinstance(value, str) else list(np.ravel(np.asarray(value, dtype=object)))
            if len(flat) != len(targets):
                raise ValueError(f"{self.model_name}.{key}: {len(flat)} values given, "
                                 f"{len(targets)} expected")
            out += list(zip(targets, flat))
        return out

    def assignments(self, values: Mapping[str, object]) -> list[tuple[ScalarVariable, object]]:
        """{variable: value} -> (scalar, value) pairs, arrays flattened row-major and values
        converted to the scalar's type. A key may be a base name ('q', whole array) or a
        scalar name ('q[2]'). KeyError for an unknown variable, ValueError for a wrong count."""
        return [(t, _CONVERT[t.type](v)) for t, v in self._pairs(values)]

    def check(self, values: Mapping[str, object]) -> list[str]:
        """The FMU's checks of its parameters and inputs, done in Python: the start values
        overridden by `values` (keys as in `assignments`) against every scalar's bounds,
        then, if those hold, every relation. Returns the messages the FMU logs for them,
        e.g. 'parameter stiffness[2] = 0 is out of range; allowed: [1, 1e+07]'; empty if
        everything holds. KeyError / ValueError for an unknown variable or a wrong count."""
        scalars = self.scalars()
        current: dict[str, object] = {s.name: s.start for s in scalars}
        current.update({s.name: v for s, v in self._pairs(values)})
        problems = []
        for s in scalars:
            if s.causality in ("parameter", "input"):
                why = s.bound_problem(current[s.name])
                if why:
                    problems.append(f"{s.causality} {why}")
        if problems:
            return problems
        typed = {s.name: _CONVERT[s.type](current[s.name]) for s in scalars
                 if s.causality == "parameter"}
        for rel in self.relations:
            problems += self._relation_problems(rel, typed)
        return problems

    def _relation_problems(self, rel: Relation, typed: Mapping[str, object]) -> list[str]:
        """Messages of `rel` on the scalar values `typed`, worded as the generated C words them."""
        out = []
        for k in range(self.ndof if rel.per_joint else 1):
            shown = [_element_text(self.variable(b), k, typed) for b in rel.names]
            values = {b: _element_value(self.variable(b), k, typed) for b in rel.names}
            if not rel.holds(values):
                others = ", ".join(text for text in shown[1:])
                out.append(f"parameter {shown[0]} is invalid: must satisfy {rel.text}"
                           + (f" ({others})" if others else ""))
        return out

    def variable(self, base: str) -> Variable:
        for v in self.variables:
            if v.name == base:
                return v
        raise KeyError(base)


_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def _element_names(v: Variable, k: int) -> list[str]:
    """Scalar names of element k (0-based) of v as a relation reads it: the scalar itself,
    element k of an (n,) variable, or row k of an (n, m) one."""
    names = v.scalar_names()
    if not v.shape:
        return names
    if len(v.shape) == 1:
        return [names[k]]
    cols = v.shape[1]
    return names[k * cols:(k + 1) * cols]


def _element_value(v: Variable, k: int, typed: Mapping[str, object]) -> object:
    names = _element_names(v, k)
    if len(v.shape) == 2:
        return tuple(typed[n] for n in names)
    return typed[names[0]]


def _element_text(v: Variable, k: int, typed: Mapping[str, object]) -> str:
    """'k0 = 3', 'motor_inertia[2] = 0', 'inertia[2,1..6] = (0.01, ...)': as the C prints it."""
    names = _element_names(v, k)
    fmt = "%d" if v.type in ("Integer", "Boolean") else "%g"
    if len(v.shape) == 2:
        row = ", ".join(fmt % typed[n] for n in names)
        return f"{v.name}[{k + 1},1..{v.shape[1]}] = ({row})"
    return f"{names[0]} = {fmt % typed[names[0]]}"


def _flatten(x) -> list:
    if isinstance(x, (list, tuple)):
        return [y for item in x for y in _flatten(item)]
    return [x]


# Bounds shared by several variables. They are wide enough for any arm a user may
# describe and narrow enough that every value inside them gives finite numbers.
LENGTH = 10.0            # m: link lengths, offsets, centres of mass, tool and contact points
ANGLE = 2.0 * math.pi    # rad: DH twists and offsets, initial angles (one turn either way)
ENCODER_COUNTS_MIN = 256  # counts per revolution of the coarsest encoder modelled (1.4 deg)


def _arm_parameters(n: int) -> list[Variable]:
    """DH table and inertial parameters shared by plant (true) and controller (nominal)."""
    return [
        Variable("dh_a", "Real", "parameter", (n,), 0.0, "m", "DH link length a_i", min=-LENGTH, max=LENGTH),
        Variable("dh_alpha", "Real", "parameter", (n,), 0.0, "rad", "DH link twist alpha_i", min=-ANGLE, max=ANGLE),
        Variable("dh_d", "Real", "parameter", (n,), 0.0, "m", "DH link offset d_i", min=-LENGTH, max=LENGTH),
        Variable("dh_offset", "Real", "parameter", (n,), 0.0, "rad", "DH joint angle offset",
                 min=-ANGLE, max=ANGLE),
        # Craig's frame-0 rule holds for a modified table: the first row's a and alpha are 0
        Variable("dh_modified", "Integer", "parameter", (), 0, "",
                 "DH convention of the table, com, inertia and contact_point: 0 standard "
                 "Rz(theta) Tz(d) Tx(a) Rx(alpha), 1 modified (Craig) Rx(alpha) Tx(a) Rz(theta) Tz(d)",
                 min=0, max=1),
        # 1 t: beyond the heaviest industrial arm's link
        Variable("mass", "Real", "parameter", (n,), 1.0, "kg", "link mass", min=0.0, max=1e3, min_exclusive=True),
        Variable("com", "Real", "parameter", (n, 3), 0.0, "m", "centre of mass of link i in frame i",
                 min=-LENGTH, max=LENGTH),
        # products of inertia may be negative; the plant checks the tensor (a relation)
        Variable("inertia", "Real", "parameter", (n, 6), [[0.01, 0.01, 0.01, 0, 0, 0]] * n, "kg.m2",
                 "inertia about the centre of mass in frame i: Ixx Iyy Izz Ixy Ixz Iyz", min=-1e3, max=1e3),
        # up to 10 g
        Variable("gravity", "Real", "parameter", (3,), [0.0, 0.0, -9.81], "m/s2", "gravity in the base frame",
                 min=-100.0, max=100.0),
        # 0 for a rigid arm; a huge value models a locked motor (1e7 holds it still to 1e-6 rad)
        Variable("motor_inertia", "Real", "parameter", (n,), 0.02, "kg.m2", "motor-side inertia B",
                 min=0.0, max=1e7),
        Variable("motor_viscous", "Real", "parameter", (n,), 0.0, "N.m.s/rad", "motor viscous friction",
                 min=0.0, max=1e4),
        Variable("motor_coulomb", "Real", "parameter", (n,), 0.0, "N.m", "motor Coulomb friction",
                 min=0.0, max=1e4),
        # below 1e-6 rad/s tanh(v / v_c) is a sign function no fixed step resolves
        Variable("coulomb_velocity", "Real", "parameter", (), 0.01, "rad/s",
                 "velocity scale of the smoothed Coulomb friction tanh(v / v_c)", min=1e-6, max=10.0),
    ]


def _inertia_is_psd(row: Sequence[float]) -> bool:
    """The inertia tensor (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) is positive semi-definite: every
    principal minor >= 0, with a rounding tolerance (a point mass, all zero, is allowed).
    The same arithmetic, in the same order, as the C helper inertia_is_psd."""
    xx, yy, zz, xy, xz, yz = (float(x) for x in row)
    det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)
    trace = abs(xx) + abs(yy) + abs(zz)
    tol = 1e-12 * trace * trace
    return (xx >= 0.0 and yy >= 0.0 and zz >= 0.0 and xx * yy - xy * xy >= -tol
            and xx * zz - xz * xz >= -tol and yy * zz - yz * yz >= -tol and det >= -tol * trace)


_INERTIA_IS_PSD_C = """\
static int inertia_is_psd(const double *v)
{
    const double xx = v[0], yy = v[1], zz = v[2], xy = v[3], xz = v[4], yz = v[5];
    const double det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    const double trace = fabs(xx) + fabs(yy) + fabs(zz);
    const double tol = 1e-12 * trace * trace;
    return xx >= 0.0 && yy >= 0.0 && zz >= 0.0 && xx * yy - xy * xy >= -tol
        && xx * zz - xz * xz >= -tol && yy * zz - yz * yz >= -tol && det >= -tol * trace;
}
"""

PLANT_RELATIONS = (
    Relation("Ixx, Iyy, Izz >= 0 and every principal minor >= 0 (positive semi-definite)", ("inertia",), "inertia_is_psd({inertia})",
             lambda v: _inertia_is_psd(v["inertia"]), per_joint=True, c_helpers=_INERTIA_IS_PSD_C),
    # the motor equation of the elastic joint divides by B
    Relation("motor_inertia > 0 unless rigid", ("motor_inertia", "rigid"), "{rigid} || {motor_inertia} > 0.0",
             lambda v: bool(v["rigid"]) or v["motor_inertia"] > 0.0, per_joint=True),
    Relation("torque_error_width <= torque_error_period for the sin2 pulse",
             ("torque_error_width", "torque_error_period", "torque_error_shape"),
             "{torque_error_shape} != 2 || {torque_error_width} <= {torque_error_period}",
             lambda v: v["torque_error_shape"] != TORQUE_ERROR_SHAPES["sin2_pulse"]
             or v["torque_error_width"] <= v["torque_error_period"]),
    Relation(f"encoder_counts = 0 (exact) or >= {ENCODER_COUNTS_MIN}", ("encoder_counts",),
             f"{{encoder_counts}} == 0 || {{encoder_counts}} >= {ENCODER_COUNTS_MIN}",
             lambda v: v["encoder_counts"] == 0 or v["encoder_counts"] >= ENCODER_COUNTS_MIN),
)

# The default longest internal RK4 step of the plant: the internal step of the shipped
# settings (1 ms communication step, 4 substeps). The paper arm's fastest mode, the tool
# link swinging on its joint spring, runs at 1.7e3-2.1e3 rad/s over the workspace, so
# omega h <= 0.53 (RK4 is stable to 2.8); the joint angles agree with a DOP853 solution
# to 1.3e-8 rad (tests/test_plant_oracle.py).
MAX_INTERNAL_STEP = 2.5e-4


def plant_variables(n: int, starts: Mapping[str, object] | None = None) -> ModelVariables:
    """Elastic-joint arm (Spong's model) with contact force and torque error; start values
    `starts` (base name -> value), else the working arm of n joints (WORKING_ARMS)."""
    v = _arm_parameters(n) + [
        Variable("link_viscous", "Real", "parameter", (n,), 0.0, "N.m.s/rad", "link-side viscous friction",
                 min=0.0, max=1e4),
        Variable("link_coulomb", "Real", "parameter", (n,), 0.0, "N.m", "link-side Coulomb friction",
                 min=0.0, max=1e4),
        # from a soft series-elastic spring to a stiff harmonic drive; unused when rigid
        Variable("stiffness", "Real", "parameter", (n,), 300.0, "N.m/rad", "joint stiffness k_theta",
                 min=1.0, max=1e7),
        Variable("spring_damping", "Real", "parameter", (n,), 0.2, "N.m.s/rad", "joint spring damping D_k",
                 min=0.0, max=1e4),
        Variable("tau_max", "Real", "parameter", (n,), 1e3, "N.m", "torque limit (saturation)",
                 min=0.0, max=1e6, min_exclusive=True),
        Variable("q0", "Real", "parameter", (n,), 0.0, "rad", "initial link angles (at rest, static equilibrium)",
                 min=-ANGLE, max=ANGLE),
        Variable("tool_point", "Real", "parameter", (3,), 0.0, "m", "tool point in the last link frame",
                 min=-LENGTH, max=LENGTH),
        Variable("contact_point", "Real", "parameter", (3,), 0.0, "m", "contact point in frame contact_link",
                 min=-LENGTH, max=LENGTH),
        # eq. 6's impedance of the contact (docs/model.md#contact-impedance); 0, 0: F_contact as given.
        Variable("contact_stiffness", "Real", "parameter", (), 0.0, "N/m",
                 "contact impedance K_h: the push falls by K_h times the spring-induced deflection", min=0.0, max=1e6),
        Variable("contact_damping", "Real", "parameter", (), 0.0, "N.s/m",
                 "contact impedance D_h: the push falls by D_h times the deflection's rate", min=0.0, max=1e4),
        Variable("torque_error_amplitude", "Real", "parameter", (), 0.2, "1",
                 "relative torque error: tau_d = amplitude * sat(tau) * p(t)", min=-1.0, max=1.0),
        Variable("torque_error_period", "Real", "parameter", (), 2.0, "s", "period of p(t)",
                 min=1e-3, max=1e4),
        Variable("torque_error_width", "Real", "parameter", (), 0.5, "s", "pulse width of the sin2_pulse shape",
                 min=0.0, max=1e4, min_exclusive=True),
        Variable("torque_noise", "Real", "parameter", (), 0.0, "N.m", "standard deviation of torque noise per step",
                 min=0.0, max=1e3),
        Variable("max_internal_step", "Real", "parameter", (), MAX_INTERNAL_STEP, "s",
                 "longest internal RK4 step; shorter where the arm's fastest mode needs it",
                 min=1e-6, max=1e-2),
        Variable("rigid", "Boolean", "parameter", (), False, "", "rigid joints instead of elastic (docs/model.md#rigid)"),
        Variable("substeps", "Integer", "parameter", (), 4, "",
                 "fewest RK4 substeps per communication step", min=1, max=1000),
        Variable("contact_link", "Integer", "parameter", (), n, "", "link (1..n) the contact force acts on",
                 min=1, max=n),
        Variable("torque_error_shape", "Integer", "parameter", (), 1, "",
                 "p(t): 0 none, 1 sin(2 pi t / T), 2 sin^2 pulse of given width every T",
                 min=min(TORQUE_ERROR_SHAPES.values()), max=max(TORQUE_ERROR_SHAPES.values())),
        Variable("encoder_counts", "Integer", "parameter", (), 0, "",
                 f"encoder counts per revolution, 0 = exact, else >= {ENCODER_COUNTS_MIN}", min=0, max=2**30),
        Variable("noise_seed", "Integer", "parameter", (), 1, "",
                 "seed of the torque noise; tunable: a new value reseeds it at the next step",
                 tunable=True, min=INT_MIN, max=INT_MAX),
        # the force sensor at the contact point (docs/model.md#force-sensor); its noise has its
        # own generator, seeded from noise_seed, so the torque noise stays the same with it
        Variable("force_sensor_noise", "Real", "parameter", (), 0.0, "N",
                 "standard deviation of the force sensor's noise per sample and axis", min=0.0, max=1e3),
        Variable("force_sensor_bias", "Real", "parameter", (3,), 0.0, "N", "the force sensor's bias",
                 min=-1e3, max=1e3),
        # a time shift of p(t), so that the torque error need not repeat from cycle to cycle
        Variable("torque_error_phase", "Real", "parameter", (), 0.0, "s",
                 "time shift of the torque error: p(t + phase); tunable, e.g. a new one each cycle",
                 tunable=True, min=-1e4, max=1e4),
        # inputs: far beyond any arm, so that only a broken master sends more
        Variable("tau", "Real", "input", (n,), 0.0, "N.m", "commanded motor torque", min=-1e6, max=1e6),
        Variable("F_contact", "Real", "input", (3,), 0.0, "N", "contact force in the base frame",
                 min=-1e5, max=1e5),
        Variable("q", "Real", "output", (n,), None, "rad", "motor-side angle (encoder)",
                 depends_on=("q_motor[i]",)),
        Variable("dq", "Real", "output", (n,), None, "rad/s", "motor-side velocity",
                 depends_on=("dq[i]",), derivative_of="q_motor"),
        # right after q, dq: the master forwards the three to the controller as one block
        Variable("F_sensor", "Real", "output", (3,), None, "N",
                 "the force sensor's reading of F_contact (base frame): the force held over the "
                 "last step, plus bias and noise"),
        Variable("q_link", "Real", "output", (n,), None, "rad", "link angle", depends_on=("q_link[i]",)),
        Variable("dq_link", "Real", "output", (n,), None, "rad/s", "link velocity",
                 depends_on=("dq_link[i]",), derivative_of="q_link"),
        Variable("tool", "Real", "output", (3,), None, "m", "true tool position in the base frame",
                 depends_on=("q_link",)),
        # co-simulation: of the input held over the last step; Model Exchange: of the present one
        Variable("tau_applied", "Real", "output", (n,), None, "N.m", "saturated torque sat(tau)",
                 depends_on=("tau[i]",)),
        Variable("tau_error", "Real", "output", (n,), None, "N.m", "torque disturbance tau_d",
                 depends_on=("tau[i]",)),
        Variable("saturated", "Real", "output", (n,), None, "1", "1 where the command exceeded tau_max",
                 depends_on=("tau[i]",)),
        Variable("energy", "Real", "output", (), None, "J", "kinetic + gravitational + spring energy",
                 depends_on=("q_link", "dq_link", "q_motor", "dq")),
        # Model Exchange: the continuous states x = [q_link, dq_link, q_motor, dq] and their
        # derivatives (in co-simulation computed when read, at the present state and inputs)
        Variable("q_motor", "Real", "local", (n,), None, "rad", "motor-side angle (exact; q is its encoder reading)"),
        Variable("ddq_link", "Real", "local", (n,), None, "rad/s2", "link acceleration", derivative_of="dq_link"),
        Variable("ddq", "Real", "local", (n,), None, "rad/s2", "motor-side acceleration", derivative_of="dq"),
    ]
    return ModelVariables("CycleRunnerPlant", f"{n}-DOF elastic-joint arm", n,
                          _with_starts(v, _starts(n, "plant", starts)), PLANT_RELATIONS,
                          states=("q_link", "dq_link", "q_motor", "dq"))


# Bounds of the controller's inputs: far beyond any motion, so that only a broken master
# (or a diverged plant) sends more; every value inside gives finite torques.
_ANGLE_IN = 1e4      # rad, ~1600 turns
_SPEED_IN = 1e4      # rad/s
_ACCEL_IN = 1e6      # rad/s2


def push_observer_variables(n: int) -> list[Variable]:
    """The controller's push observer and compensation (fmu/controller/push_observer.c)."""
    return [
        Variable("push_compensation", "Integer", "parameter", (), PUSH_COMPENSATION["none"], "",
                 "pre-deflect the reference by -K^-1 J^T F_hat: 0 no, 1 F from the observer, "
                 "2 F from the force sensor input F_sensor",
                 min=min(PUSH_COMPENSATION.values()), max=max(PUSH_COMPENSATION.values())),
        # 1/s to 1e4 rad/s: from slower than any push to the 1 ms step's Nyquist rate and beyond;
        # both updates are exact for held inputs, so no step bound follows
        Variable("push_observer_bandwidth", "Real", "parameter", (), 100.0, "rad/s",
                 "bandwidth of the torque-residual observer of the joint disturbance", min=1.0, max=1e4),
        Variable("push_filter_bandwidth", "Real", "parameter", (), 40.0, "rad/s",
                 "bandwidth of the critically damped filter giving F_hat, F_hat', F_hat''",
                 min=1.0, max=1e4),
        Variable("push_damping", "Real", "parameter", (), 1e-3, "1",
                 "damped least squares of the force: mu^2 = push_damping trace(J K^-1 J^T)",
                 min=0.0, max=1.0),
        Variable("push_direction", "Real", "parameter", (3,), 0.0, "1",
                 "the push's direction where it is known (base frame, normalised): only its magnitude "
                 "is estimated; 0 0 0: unknown, all three components estimated", min=-1.0, max=1.0),
        # the nominal joint stiffness K and the contact point, as the plant has them
        Variable("stiffness", "Real", "parameter", (n,), 300.0, "N.m/rad", "nominal joint stiffness k_theta",
                 min=1.0, max=1e7),
        Variable("contact_link", "Integer", "parameter", (), n, "", "link (1..n) the push acts on",
                 min=1, max=n),
        Variable("contact_point", "Real", "parameter", (3,), 0.0, "m", "contact point in frame contact_link",
                 min=-LENGTH, max=LENGTH),
    ]


def controller_variables(n: int, starts: Mapping[str, object] | None = None) -> ModelVariables:
    """Trajectory controller: the laws of cycle_runner.laws, their shared and own gains; start
    values `starts` (base name -> value), else the working arm of n joints (WORKING_ARMS)."""
    from .laws import controller_relations, law_variables
    v = _arm_parameters(n) + law_variables(n) + [
        Variable("tau_max", "Real", "parameter", (n,), 1e3, "N.m", "torque limit the MPC saturates at",
                 min=0.0, max=1e6, min_exclusive=True),
        *push_observer_variables(n),
        # a run's controller carries its states from cycle to cycle (and from the hold)
        Variable("warm_state", "String", "parameter", (), "", "",
                 "file in resources/ holding an fmi2SerializeFMUstate of this controller (e.g. a "
                 "cycle-runner run's after a cycle): initialisation takes its law states and its "
                 "outputs from it; empty: start cold"),
        Variable("q", "Real", "input", (n,), 0.0, "rad", "measured joint angle (motor side)",
                 min=-_ANGLE_IN, max=_ANGLE_IN),
        Variable("dq", "Real", "input", (n,), 0.0, "rad/s", "measured joint velocity", min=-_SPEED_IN, max=_SPEED_IN),
        Variable("q_ref", "Real", "input", (n,), 0.0, "rad", "reference angle q_d", min=-_ANGLE_IN, max=_ANGLE_IN),
        Variable("dq_ref", "Real", "input", (n,), 0.0, "rad/s", "reference velocity q_d'",
                 min=-_SPEED_IN, max=_SPEED_IN),
        Variable("ddq_ref", "Real", "input", (n,), 0.0, "rad/s2", "reference acceleration q_d''",
                 min=-_ACCEL_IN, max=_ACCEL_IN),
        Variable("F_sensor", "Real", "input", (3,), 0.0, "N",
                 "force sensor reading at the contact point, base frame (push_compensation = 2)",
                 min=-1e5, max=1e5),
        Variable("tau", "Real", "output", (n,), None, "N.m", "commanded torque"),
        Variable("sigma", "Real", "output", (n,), None, "1/s", "sliding variable"),
        Variable("adaptive_gain", "Real", "output", (n,), None, "1", "adaptive gain L (FASTSMC)"),
        Variable("fuzzy", "Real", "output", (n,), None, "1/s2", "fuzzy compensation P"),
        Variable("disturbance", "Real", "output", (n,), None, "N.m", "disturbance estimate in joint torque"),
        Variable("F_hat", "Real", "output", (3,), None, "N",
                 "the push estimate the reference is pre-deflected for (filtered), base frame"),
    ]
    return ModelVariables("CycleRunnerController", f"{n}-DOF sliding-mode trajectory controller", n,
                          _with_starts(v, _starts(n, "controller", starts)), controller_relations())


def player_variables(n: int, starts: Mapping[str, object] | None = None) -> ModelVariables:
    """Reference player: one cycle's controller reference and contact force from a table."""
    v = [
        Variable("table", "String", "parameter", (), "reference.csv", "",
                 "CSV file in the FMU's resources/ folder: a header time,q_ref[1],..,F_contact[3], "
                 "then rows at uniformly spaced times (docs/fmus/player.md)"),
        Variable("periodic", "Boolean", "parameter", (), True, "",
                 "true: the table repeats (period = rows x spacing); false: its last row holds"),
        Variable("q_ref", "Real", "output", (n,), None, "rad", "reference angle q_d (motor side)"),
        Variable("dq_ref", "Real", "output", (n,), None, "rad/s", "reference velocity q_d'"),
        Variable("ddq_ref", "Real", "output", (n,), None, "rad/s2", "reference acceleration q_d''"),
        Variable("F_contact", "Real", "output", (3,), None, "N", "contact force in the base frame"),
    ]
    return ModelVariables("CycleRunnerPlayer", f"{n}-DOF reference player (one assembly cycle)", n,
                          _with_starts(v, _starts(n, "player", starts)))


def _starts(n: int, kind: str, starts: Mapping[str, object] | None) -> Mapping[str, object]:
    """The start values of an FMU: the given ones, else the working arm of n joints (WORKING_ARMS)."""
    if starts is not None:
        return starts
    return WORKING_ARMS.get(n, {}).get(kind, {})


def _start_value(v: Variable, value: object) -> Start:
    """A start value in the variable's type and shape (nested lists for a matrix)."""
    convert = _CONVERT[v.type]
    if not v.shape:
        return convert(np.asarray(value).item() if isinstance(value, np.ndarray) else value)
    a = np.asarray(value, dtype=float if v.type == "Real" else object)
    if a.shape != v.shape:
        raise ValueError(f"start of {v.name}: shape {a.shape}, expected {v.shape}")
    return [convert(x) for x in a] if len(v.shape) == 1 else [[convert(x) for x in row] for row in a]


def _with_starts(variables: Sequence[Variable], starts: Mapping[str, object]) -> tuple[Variable, ...]:
    """The variables with their start values replaced by `starts` (base name -> value).
    KeyError for a name the FMU does not have or a variable that takes no start value."""
    by_name = {v.name: v for v in variables}
    for name in starts:
        if name not in by_name or by_name[name].causality not in ("parameter", "input"):
            raise KeyError(f"no parameter or input {name!r} to give a start value")
    return tuple(replace(v, start=_start_value(v, starts[v.name])) if v.name in starts else v
                 for v in variables)


def __getattr__(name: str):
    # LAWS (law name -> the Integer parameter `law`) lives in cycle_runner.laws, which needs
    # Variable from here: resolved on first use.
    if name == "LAWS":
        from .laws import LAW_CODES
        return LAW_CODES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# The start values of the FMUs built for 2 and 4 joints: each a working arm, so that the
# FMUs wired name for name hold its start pose with no other values set. 4 joints: the
# paper's 4-DOF arm (robot paper_4dof) with scenarios/closed_curve.yaml's FASTSMC gains
# and disturbances, at the curve's start pose; 2 joints: scenarios/two_link.yaml's arm,
# gains and torque error, at its initial pose. The plant gets the nominal arm (no inertial
# uncertainty); the controller's reference inputs and the player hold the start pose
# (motor side). Other numbers of joints keep the generic starts above.
# Generated by cycle_runner.fmu_parameters.working_arms_source(); tests/test_defaults.py
# checks that it still equals what those scenarios give.
# BEGIN WORKING_ARMS
WORKING_ARMS: dict[int, dict[str, dict[str, object]]] = {
    2: {
        "plant": {
            "dh_a": [1.0, 1.0],
            "dh_alpha": [0.0, 0.0],
            "dh_d": [0.0, 0.0],
            "dh_offset": [0.0, 0.0],
            "dh_modified": 0,
            "mass": [1.0, 1.0],
            "com": [[-0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]],
            "inertia": [[0.0, 0.08333333333333333, 0.08333333333333333, 0.0, 0.0, 0.0], [0.0, 0.08333333333333333, 0.08333333333333333, 0.0, 0.0, 0.0]],
            "gravity": [0.0, -9.81, 0.0],
            "motor_inertia": [0.0, 0.0],
            "motor_viscous": [0.0, 0.0],
            "motor_coulomb": [0.0, 0.0],
            "coulomb_velocity": 0.01,
            "link_viscous": [0.0, 0.0],
            "link_coulomb": [0.0, 0.0],
            "stiffness": [1000000.0, 1000000.0],
            "spring_damping": [0.0, 0.0],
            "tau_max": [1000.0, 1000.0],
            "q0": [0.5, 0.5],
            "tool_point": [0.0, 0.0, 0.0],
            "contact_point": [0.0, 0.0, 0.0],
            "contact_link": 2,
            "rigid": True,
            "substeps": 4,
            "torque_error_amplitude": 0.2,
            "torque_error_shape": 2,
            "torque_error_period": 2.0,
            "torque_error_width": 0.5,
            "torque_noise": 0.0,
            "noise_seed": 1,
            "encoder_counts": 0,
            "contact_stiffness": 0.0,
            "contact_damping": 0.0,
            "force_sensor_noise": 0.0,
            "force_sensor_bias": [0.0, 0.0, 0.0],
            "F_contact": [0.0, 0.0, 0.0],
        },
        "controller": {
            "dh_a": [1.0, 1.0],
            "dh_alpha": [0.0, 0.0],
            "dh_d": [0.0, 0.0],
            "dh_offset": [0.0, 0.0],
            "dh_modified": 0,
            "mass": [1.0, 1.0],
            "com": [[-0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]],
            "inertia": [[0.0, 0.08333333333333333, 0.08333333333333333, 0.0, 0.0, 0.0], [0.0, 0.08333333333333333, 0.08333333333333333, 0.0, 0.0, 0.0]],
            "gravity": [0.0, -9.81, 0.0],
            "motor_inertia": [0.0, 0.0],
            "motor_viscous": [0.0, 0.0],
            "motor_coulomb": [0.0, 0.0],
            "coulomb_velocity": 0.01,
            "tau_max": [1000.0, 1000.0],
            "stiffness": [1000000.0, 1000000.0],
            "law": 3,
            "lambda": 5.0,
            "psi": 1.0,
            "filter_tau": 0.005,
            "smc_k": 8.0,
            "smc_phi": 0.005,
            "stsmc_omega0": 40.0,
            "beta": 5.0,
            "eps_phi": 0.0003,
            "beta0": 1.99,
            "k0": 3.0,
            "r0": 3.0,
            "gamma": 5.0,
            "mu": 0.2,
            "eps": 3.0,
            "L_min": 0.05,
            "L_max": 50.0,
            "r_max": 500.0,
            "fuzzy_scale_sigma": 60.0,
            "fuzzy_scale_dsigma": 6.0,
            "fuzzy_alpha": 3.0,
            "fuzzy_rho": 1.4,
            "fuzzy_delta": 500.0,
            "fuzzy_psi_max": 10.0,
            "fastsmc_psi": [1.0, 1.0],
            "mpc_kp": [100.0, 100.0],
            "mpc_kd": [20.0, 20.0],
            "pd_kp": 2500.0,
            "pd_kd": 100.0,
            "tsmpc_k": 100.0,
            "tsmpc_d": 20.0,
            "tsmpc_horizon": 5.0,
            "tsmpc_rho": 0.01,
            "tsmpc_kx": [100.0, 100.0],
            "tsmpc_dx": [20.0, 20.0],
            "push_compensation": 0,
            "push_observer_bandwidth": 100.0,
            "push_filter_bandwidth": 40.0,
            "push_damping": 0.001,
            "push_direction": [0.0, 0.0, 0.0],
            "contact_link": 2,
            "contact_point": [0.0, 0.0, 0.0],
            "q": [0.5, 0.5],
            "dq": [0.0, 0.0],
            "q_ref": [0.5, 0.5],
            "dq_ref": [0.0, 0.0],
            "ddq_ref": [0.0, 0.0],
        },
    },
    4: {
        "plant": {
            "dh_a": [0.0, 0.15, 0.15, 0.05],
            "dh_alpha": [1.5707963267948966, 0.0, 0.0, 0.0],
            "dh_d": [0.25, 0.0, 0.0, 0.0],
            "dh_offset": [0.0, 0.0, 0.0, 0.0],
            "dh_modified": 0,
            "mass": [0.45, 0.3, 0.5, 0.1],
            "com": [[0.0, -0.1, 0.0], [-0.075, 0.0, 0.0], [-0.06, 0.0, 0.0], [-0.02, 0.0, 0.0]],
            "inertia": [[0.0024375, 0.00018750000000000006, 0.0024375, 0.0, 0.0, 0.0], [8e-05, 0.0006025, 0.0006025, 0.0, 0.0, 0.0], [0.00013333333333333334, 0.0010041666666666667, 0.0010041666666666667, 0.0, 0.0, 0.0], [6.6666666666666675e-06, 2.416666666666667e-05, 2.416666666666667e-05, 0.0, 0.0, 0.0]],
            "gravity": [0.0, 0.0, -9.81],
            "motor_inertia": [0.02, 0.03, 0.02, 0.02],
            "motor_viscous": [0.05, 0.05, 0.05, 0.05],
            "motor_coulomb": [0.05, 0.05, 0.05, 0.05],
            "coulomb_velocity": 0.01,
            "link_viscous": [0.0, 0.0, 0.0, 0.0],
            "link_coulomb": [0.0, 0.0, 0.0, 0.0],
            "stiffness": [300.0, 420.0, 300.0, 300.0],
            "spring_damping": [0.2, 0.3, 0.2, 0.02],
            "tau_max": [6.0, 8.4, 6.0, 6.0],
            "q0": [8.57252759403147e-17, 0.47838436715617805, -1.9366833868198121, -0.11249730713126249],
            "tool_point": [0.0, 0.0, 0.0],
            "contact_point": [0.0, 0.0, 0.0],
            "contact_link": 4,
            "rigid": False,
            "substeps": 4,
            "torque_error_amplitude": 0.2,
            "torque_error_shape": 1,
            "torque_error_period": 2.0,
            "torque_error_width": 0.5,
            "torque_noise": 0.0,
            "noise_seed": 1,
            "encoder_counts": 0,
            "contact_stiffness": 0.0,
            "contact_damping": 0.0,
            "force_sensor_noise": 0.0,
            "force_sensor_bias": [0.0, 0.0, 0.0],
            "F_contact": [0.0, 0.0, 0.0],
        },
        "controller": {
            "dh_a": [0.0, 0.15, 0.15, 0.05],
            "dh_alpha": [1.5707963267948966, 0.0, 0.0, 0.0],
            "dh_d": [0.25, 0.0, 0.0, 0.0],
            "dh_offset": [0.0, 0.0, 0.0, 0.0],
            "dh_modified": 0,
            "mass": [0.45, 0.3, 0.5, 0.1],
            "com": [[0.0, -0.1, 0.0], [-0.075, 0.0, 0.0], [-0.06, 0.0, 0.0], [-0.02, 0.0, 0.0]],
            "inertia": [[0.0024375, 0.00018750000000000006, 0.0024375, 0.0, 0.0, 0.0], [8e-05, 0.0006025, 0.0006025, 0.0, 0.0, 0.0], [0.00013333333333333334, 0.0010041666666666667, 0.0010041666666666667, 0.0, 0.0, 0.0], [6.6666666666666675e-06, 2.416666666666667e-05, 2.416666666666667e-05, 0.0, 0.0, 0.0]],
            "gravity": [0.0, 0.0, -9.81],
            "motor_inertia": [0.02, 0.03, 0.02, 0.02],
            "motor_viscous": [0.05, 0.05, 0.05, 0.05],
            "motor_coulomb": [0.05, 0.05, 0.05, 0.05],
            "coulomb_velocity": 0.01,
            "tau_max": [6.0, 8.4, 6.0, 6.0],
            "stiffness": [300.0, 420.0, 300.0, 300.0],
            "law": 3,
            "lambda": 20.0,
            "psi": 1.0,
            "filter_tau": 0.005,
            "smc_k": 8.0,
            "smc_phi": 0.005,
            "stsmc_omega0": 40.0,
            "beta": 5.0,
            "eps_phi": 0.003,
            "beta0": 1.99,
            "k0": 3.0,
            "r0": 3.0,
            "gamma": 5.0,
            "mu": 0.2,
            "eps": 450.0,
            "L_min": 0.05,
            "L_max": 2000.0,
            "r_max": 500.0,
            "fuzzy_scale_sigma": 60.0,
            "fuzzy_scale_dsigma": 6.0,
            "fuzzy_alpha": 3.0,
            "fuzzy_rho": 1.4,
            "fuzzy_delta": 500.0,
            "fuzzy_psi_max": 10.0,
            "fastsmc_psi": [1.0, 1.0, 1.0, 1.0],
            "mpc_kp": [100.0, 100.0, 100.0, 100.0],
            "mpc_kd": [20.0, 20.0, 20.0, 20.0],
            "pd_kp": 2500.0,
            "pd_kd": 100.0,
            "tsmpc_k": 100.0,
            "tsmpc_d": 20.0,
            "tsmpc_horizon": 5.0,
            "tsmpc_rho": 0.01,
            "tsmpc_kx": [100.0, 100.0, 100.0, 100.0],
            "tsmpc_dx": [20.0, 20.0, 20.0, 20.0],
            "push_compensation": 1,
            "push_observer_bandwidth": 100.0,
            "push_filter_bandwidth": 40.0,
            "push_damping": 0.001,
            "push_direction": [0.0, 0.0, 0.0],
            "contact_link": 4,
            "contact_point": [0.0, 0.0, 0.0],
            "q": [8.57252759403147e-17, 0.4808743866946465, -1.9364631323670758, -0.11249730713126249],
            "dq": [0.0, 0.0, 0.0, 0.0],
            "q_ref": [8.57252759403147e-17, 0.4808743866946465, -1.9364631323670758, -0.11249730713126249],
            "dq_ref": [0.0, 0.0, 0.0, 0.0],
            "ddq_ref": [0.0, 0.0, 0.0, 0.0],
        },
    },
}
# END WORKING_ARMS
