"""Scenario files: YAML -> typed, frozen dataclasses, validated before anything runs.

Every problem is one line, ``<file>:<line>: <dotted.field>: <what is wrong>; allowed: <what is
allowed>``, raised as :class:`ScenarioError` (a ``ValueError``). List indices in field names are
1-based (``robot.links[2].mass``), like joints and FMI structured names (``q[2]``).

Numbers may be written as plain YAML numbers (``3e-4`` is a number here, unlike YAML 1.1) or as
short expressions of numbers and ``pi`` (``-pi/2``), so DH tables read as they are usually written.
"""
from __future__ import annotations

import difflib
import functools
import os
import stat
import math
import re
from collections.abc import Hashable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, NoReturn, Optional, Sequence, Union

import numpy as np
import yaml

from . import expressions
from .robot import ArmModel
from .trajectory import TrajectoryError, evaluate_expression
from .laws import LAWS as LAW_REGISTRY, all_gains
from .variables import LAWS, TORQUE_ERROR_SHAPES, plant_variables

__all__ = [
    "ScenarioError", "Scenario", "Uncertainty", "TorqueError", "Contact", "Disturbances",
    "JointTrajectory", "ClosedCurve", "Trajectory", "Mpc", "Controller", "Cosim", "Ilc", "Cycle",
    "Logging", "SourceFile", "load_scenario", "with_overrides", "gain_names",
    "JOINT_MODELS", "CURVE_SHAPES", "LEARNING", "COUPLINGS",
]

JOINT_MODELS = ("elastic", "rigid")
CURVE_SHAPES = ("circle", "ellipse", "rounded_rectangle", "figure_eight", "spline")
from .learning import LEARNING_METHODS as LEARNING  # noqa: E402 (declared with the learners)
COUPLINGS = ("gauss-seidel", "jacobi")
TRAJECTORY_KINDS = ("joint", "closed_curve")


@dataclass(frozen=True)
class Limits:
    """What one run may ask of memory and time; a scenario beyond them is refused on loading.

    A cycle's blocks hold about 100 float64 columns per step (~1 kB), so steps_per_cycle bounds
    a cycle's memory at ~200 MB; the hold allocates its own blocks. The MPC gain is a Riccati
    recursion of `mpc_horizon` steps (~10 us each)."""

    file_bytes: int = 1_000_000          # a scenario or robot file
    duration: float = 600.0              # s, trajectory.duration and trajectory.dwell each
    hold: float = 60.0                   # s, cosim.hold
    steps_per_cycle: int = 200_000       # (duration + dwell) / step, and hold / step
    iterations: int = 10_000             # cycle.iterations (--iterations)
    simulated_time: float = 100_000.0    # s, iterations * (duration + dwell)
    mpc_horizon: int = 20_000            # controller.mpc.horizon, steps
    waypoints: int = 1_000               # trajectory.waypoints of a spline

    def describe(self) -> str:
        """One paragraph for --help and the docs."""
        return (f"Limits: files up to {self.file_bytes // 1000} kB; trajectory duration and dwell up "
                f"to {self.duration:g} s each; cosim.hold up to {self.hold:g} s; at most "
                f"{self.steps_per_cycle} steps per cycle and per hold; up to {self.iterations} cycles "
                f"and {self.simulated_time:g} s simulated in all; MPC horizon up to "
                f"{self.mpc_horizon} steps; up to {self.waypoints} spline waypoints.")


LIMITS = Limits()
# Bounds of scenario-only fields (the FMU parameters carry their own, in variables.py).
MAX_SEED = 2 ** 31 - 1                  # seeds: the plant FMU takes them as a C int
MIN_ENCODER_COUNTS = 256                # per revolution; fewer is a coarse switch, not an encoder
MAX_ENCODER_COUNTS = 2 ** 30
MIN_CURVE_SIZE = 1e-3                   # m, radius, semi-axes, size and corner radius of a curve


# ----------------------------------------------------------------------------------------------
# Errors


class ScenarioError(ValueError):
    """One line: ``file:line: field: what; allowed: allowed``. The CLI prints it and exits 2."""

    def __init__(self, file: str, line: Optional[int], field: str, what: str, allowed: str):
        self.file, self.line, self.field, self.what, self.allowed = file, line, field, what, allowed
        where = f"{file}:{line}" if line else str(file)
        # Newlines would break the one-line contract (YAML problems sometimes carry them).
        msg = f"{where}: {field}: {what}; allowed: {allowed}"
        super().__init__(" ".join(msg.split()))


# ----------------------------------------------------------------------------------------------
# The scenario


@dataclass(frozen=True)
class SourceFile:
    """A file the scenario was read from, kept verbatim so logs can attach it."""

    path: Path
    text: str


@dataclass(frozen=True)
class Uncertainty:
    inertial: float = 0.15      # relative bound on the plant's mass, com and inertia vs nominal
    seed: int = 1


@dataclass(frozen=True)
class TorqueError:
    amplitude: float = 0.2      # tau_d = amplitude * sat(tau) * p(t)
    shape: str = "sine"         # key of variables.TORQUE_ERROR_SHAPES
    period: float = 2.0         # s
    width: float = 0.5          # s, pulse width of sin2_pulse
    random_phase: bool = False  # p(t + phi_k), phi_k ~ U(0, period) drawn per cycle: nothing repeats

    @property
    def shape_code(self) -> int:
        """The plant FMU's Integer parameter ``torque_error_shape``."""
        return TORQUE_ERROR_SHAPES[self.shape]


@dataclass(frozen=True)
class Contact:
    """The human's push: magnitude + U(-variation, variation) per cycle, ramped on and off."""

    magnitude: float                    # N
    variation: float                    # N, half-width of the per-cycle uniform variation
    direction: tuple[float, float, float]   # unit vector, base frame (normalised by the loader)
    link: int                           # 1..n
    point: tuple[float, float, float]   # m, in the frame of `link`
    ramp_on: tuple[float, float]        # s, within the cycle
    ramp_off: tuple[float, float]       # s
    seed: int = 1
    stiffness: float = 0.0              # N/m, eq. 6's contact impedance K_h (0: the force as given)
    damping: float = 0.0                # N s/m, D_h


@dataclass(frozen=True)
class Disturbances:
    torque_error: TorqueError = TorqueError()
    torque_noise: float = 0.0           # N m, standard deviation per step
    noise_seed: int = 1
    encoder_counts: int = 0             # counts per revolution, 0 = exact
    contact: Optional[Contact] = None


@dataclass(frozen=True)
class JointTrajectory:
    """Joint-space reference given as expressions in t (e.g. scenarios/two_link.yaml)."""

    q: tuple[str, ...]
    dq: tuple[str, ...]
    ddq: tuple[str, ...]
    duration: float                     # s
    initial_q: tuple[float, ...]        # plant start, at rest (default q(0))
    kind: str = "joint"

    @property
    def period(self) -> float:
        return self.duration


@dataclass(frozen=True)
class ClosedCurve:
    """A closed tool path in a horizontal plane; trajectory.py turns it into joint references.

    Only the fields of the chosen shape are set; the others are None. Where each shape starts:
    circle/ellipse at ``start`` (see start_angle), rounded_rectangle mid -x edge, figure_eight at
    its centre crossing, spline at its first waypoint (the loader rotates the list to ``start``).
    ``tool_pitch`` is an elevation (pitch joints summed, -pi/2 = pointing down); robot.tool_pitch
    and trajectory.cartesian_reference(pitch=) measure below horizontal: pass ``tool_pitch_down``.
    """

    shape: str
    duration: float                     # s, the curve itself (quintic timing)
    dwell: float = 0.0                  # s at the start point after the curve
    center: Optional[tuple[float, float, float]] = None
    radius: Optional[float] = None                      # circle
    semi_axes: Optional[tuple[float, float]] = None     # ellipse; figure_eight: x, y half-extents
                                                        # (trajectory.figure_eight's `size`)
    size: Optional[tuple[float, float]] = None          # rounded_rectangle (x, y full extents)
    corner_radius: Optional[float] = None               # rounded_rectangle
    waypoints: Optional[tuple[tuple[float, float, float], ...]] = None  # spline, base frame
    start: Optional[tuple[float, float, float]] = None  # None: the shape's own start point
    plane: str = "xy"
    direction: str = "ccw"              # seen from above (+z)
    tool_pitch: float = -math.pi / 2    # rad, -pi/2: tool pointing down
    elbow: str = "up"
    timing: str = "quintic"
    kind: str = "closed_curve"

    @property
    def period(self) -> float:
        return self.duration + self.dwell

    @property
    def tool_pitch_down(self) -> float:
        """Tool angle below horizontal (robot.tool_pitch's convention): pi/2 = pointing down."""
        return -self.tool_pitch

    @property
    def start_angle(self) -> float:
        """Circle/ellipse: angle th of ``start`` in x = c + a cos(th), y = c + b sin(th); else 0."""
        if self.start is None or self.shape not in ("circle", "ellipse"):
            return 0.0
        a, b = self.semi_axes if self.shape == "ellipse" else (self.radius, self.radius)
        return math.atan2((self.start[1] - self.center[1]) / b, (self.start[0] - self.center[0]) / a)


Trajectory = Union[JointTrajectory, ClosedCurve]


@dataclass(frozen=True)
class Mpc:
    horizon: int = 1000                 # steps of cosim.step (1 s at 1 ms: near the LQR gain)
    q_weight: float = 1e4
    qd_weight: float = 1e2
    r_weight: float = 1.0


@dataclass(frozen=True)
class Controller:
    """Law and gains. ``gains`` are the explicit values for ``law`` (common ``gains`` overlaid
    with ``gains_by_law[law]``); the controller FMU's start values cover the rest."""

    law: str                                        # key of variables.LAWS
    gains: dict[str, float]                         # controller FMU parameter -> value, for `law`
    common_gains: dict[str, float] = field(default_factory=dict)
    gains_by_law: dict[str, dict[str, float]] = field(default_factory=dict)
    mpc: Mpc = Mpc()

    @property
    def law_code(self) -> int:
        """The controller FMU's Integer parameter ``law``."""
        return LAWS[self.law]

    def for_law(self, law: str) -> "Controller":
        return replace(self, law=law, gains=_merge_gains(self.common_gains, self.gains_by_law, law))

    def all_gains(self, ndof: int) -> dict[str, float]:
        """Every gain parameter with its value: explicit ones, else the FMU's start value."""
        return {**_gain_defaults(ndof), **self.gains}


@dataclass(frozen=True)
class Cosim:
    step: float = 0.001                 # s, communication step h
    substeps: int = 4                   # plant RK4 substeps per step
    coupling: str = "gauss-seidel"
    hold: float = 2.0                   # s at the start pose before cycle 1


@dataclass(frozen=True)
class Ilc:
    gain: float = 0.9
    lead: float = 0.01                  # s
    q_cutoff: float = 3.0               # Hz, zero-phase Q filter


@dataclass(frozen=True)
class Cycle:
    iterations: int = 10
    learning: str = "none"
    ilc: Ilc = Ilc()
    tool_sensor_noise: float = 0.0      # m, standard deviation
    force_sensor_noise: float = 0.0     # N, standard deviation per sample and axis (methods sensor*)
    force_sensor_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)   # N, base frame


@dataclass(frozen=True)
class Logging:
    dir: Path = Path("logs")            # relative paths are relative to the working directory
    rate_3d: float = 50.0               # Hz, /tf and scene topics
    enabled: bool = True


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    text: str                           # the scenario file verbatim (attached to the logs)
    robot: ArmModel
    trajectory: Trajectory
    controller: Controller
    description: str = ""
    uncertainty: Uncertainty = Uncertainty()
    disturbances: Disturbances = Disturbances()
    cosim: Cosim = Cosim()
    cycle: Cycle = Cycle()
    logging: Logging = Logging()
    sources: tuple[SourceFile, ...] = ()   # every file read: the scenario, then a robot file
    # dotted field -> (file, line), so later stages can point at the line (e.g. an unreachable start)
    locations: dict[str, tuple[str, int]] = field(default_factory=dict, compare=False, repr=False)

    @property
    def ndof(self) -> int:
        return self.robot.ndof

    @property
    def period(self) -> float:
        """Duration of one assembly cycle, s."""
        return self.trajectory.period

    @property
    def seeds(self) -> dict[str, int]:
        out = {"uncertainty": self.uncertainty.seed, "noise": self.disturbances.noise_seed}
        if self.disturbances.contact is not None:
            out["contact"] = self.disturbances.contact.seed
        return out

    def _locate(self, dotted: str) -> tuple[str, Optional[int]]:
        key = dotted
        while key:
            if key in self.locations:
                return self.locations[key]
            key = re.sub(r"(\[\d+\]|\.[^.\[]*)$", "", key)  # drop the last .field or [i]
        return str(self.path), None

    def where(self, dotted: str) -> str:
        """``file:line`` of a field, or of its nearest parent that the file names."""
        file, line = self._locate(dotted)
        return f"{file}:{line}" if line else file

    def error(self, dotted: str, what: str, allowed: str) -> ScenarioError:
        """A ScenarioError pointing at a field, for problems found after loading (e.g. IK)."""
        file, line = self._locate(dotted)
        return ScenarioError(file, line, dotted, what, allowed)


# ----------------------------------------------------------------------------------------------
# YAML with line numbers


class _Map(dict):
    """A mapping that remembers where its keys are."""

    line: int
    key_lines: dict
    duplicates: list  # (key, line, first line)


class _Seq(list):
    line: int
    item_lines: list


class _LineLoader(yaml.SafeLoader):
    """SafeLoader that records the line of every mapping key and sequence item."""


# YAML 1.1 wants a dot and a signed exponent ("3e-4" would be a string); accept YAML 1.2 floats.
_LineLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _construct_map(loader: yaml.SafeLoader, node: yaml.MappingNode) -> _Map:
    loader.flatten_mapping(node)  # merge keys (<<)
    out = _Map()
    out.line, out.key_lines, out.duplicates = node.start_mark.line + 1, {}, []
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, Hashable):
            raise yaml.constructor.ConstructorError(None, None, "a mapping key cannot be a list or mapping",
                                                    key_node.start_mark)
        line = key_node.start_mark.line + 1
        if key in out:
            out.duplicates.append((key, line, out.key_lines[key]))
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines.setdefault(key, line)
    return out


def _construct_seq(loader: yaml.SafeLoader, node: yaml.SequenceNode) -> _Seq:
    out = _Seq(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out.item_lines = [child.start_mark.line + 1 for child in node.value]
    return out


_LineLoader.add_constructor("tag:yaml.org,2002:map", _construct_map)
_LineLoader.add_constructor("tag:yaml.org,2002:seq", _construct_seq)


def read_text_file(path: Path, limit: int = LIMITS.file_bytes) -> str:
    """The text of a regular file of at most `limit` bytes, UTF-8 (a BOM is allowed).

    Raises OSError for anything else (a directory, a pipe, a device, too big, undecodable): the
    checks come before reading, so /dev/zero or a named pipe never blocks or fills memory."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise OSError(f"{kind}")
    if st.st_size > limit:
        raise OSError(f"{st.st_size} bytes, more than {limit}")
    # O_NONBLOCK: should the path become a pipe between stat and open, the read returns at once.
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise OSError("not a regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise OSError(f"more than {limit} bytes")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise OSError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line})") from None
    if "\x00" in text:
        raise OSError("not text (it contains NUL bytes)")
    return text


def _read_source(path: Path, file: str, at: Optional["_At"] = None, what: str = "") -> str:
    """read_text_file, its failure a ScenarioError (at `at` if given, else the file itself)."""
    try:
        return read_text_file(path)
    except OSError as exc:
        why = exc.strerror or str(exc)
        allowed = (f"a YAML text file (UTF-8, at most {LIMITS.file_bytes // 1000} kB)")
        if at is not None:
            at.fail(f"cannot read {what} {str(path)!r} ({why})",
                    f"a mapping, a shipped robot ({', '.join(shipped_robots()) or 'none'}), or a path to "
                    f"{allowed} relative to the scenario")
        raise ScenarioError(file, None, "(file)", f"cannot read ({why})", allowed) from None


MAX_NESTING = 64  # levels of [ ] and { } in a file; the schema's deepest is 3


def _too_deep(text: str) -> Optional[int]:
    """The 1-based line where flow collections ([ ], { }) nest beyond MAX_NESTING, else None.
    A cheap scan before parsing: PyYAML takes seconds to fail on 10 000 nested lists."""
    depth, line, quote, comment = 0, 1, "", False
    prev = "\n"
    for ch in text:
        if ch == "\n":
            line, comment = line + 1, False  # a quoted scalar may go on over lines
        elif comment:
            pass
        elif quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"" and prev in " \t[{,:\n":
            quote = ch
        elif ch == "#" and prev in " \t\n":
            comment = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_NESTING:
                return line
        elif ch in "]}":
            depth = max(depth - 1, 0)
        prev = ch
    return None


def _parse_yaml(text: str, file: str) -> Any:
    deep = _too_deep(text)
    if deep is not None:
        raise ScenarioError(file, deep, "(yaml)", f"lists or mappings nested more than {MAX_NESTING} levels deep",
                            "valid YAML nested a few levels deep")
    try:
        return yaml.load(text, Loader=_LineLoader)
    except RecursionError:
        raise ScenarioError(file, None, "(yaml)", "nested too deeply", "valid YAML nested a few levels deep") from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise ScenarioError(file, None, "(yaml)", f"a value cannot be read ({_clip(str(exc), 80)})",
                            "valid YAML with numbers of at most a few hundred digits") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        col = f" (column {mark.column + 1})" if mark else ""
        raise ScenarioError(file, line, "(yaml)", f"{exc.problem or exc.context}{col}",
                            "valid YAML") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(file, None, "(yaml)", str(exc), "valid YAML") from None


# ----------------------------------------------------------------------------------------------
# A located value and the readers that validate it


@dataclass
class _Ctx:
    file: str
    locations: dict


@dataclass(frozen=True)
class _At:
    """A value in the YAML tree, with its file, dotted field name and line."""

    ctx: _Ctx
    field: str
    line: int
    value: Any

    def fail(self, what: str, allowed: str) -> NoReturn:
        raise ScenarioError(self.ctx.file, self.line, self.field or "(top level)", what, allowed)

    def key(self, key: str) -> "_At":
        name = f"{self.field}.{key}" if self.field else key
        line = self.value.key_lines.get(key, self.line)
        self.ctx.locations[name] = (self.ctx.file, line)
        return _At(self.ctx, name, line, self.value[key])

    def items(self) -> list["_At"]:
        out = []
        for i, v in enumerate(self.value):
            line = self.value.item_lines[i] if isinstance(self.value, _Seq) else self.line
            name = f"{self.field}[{i + 1}]"
            self.ctx.locations[name] = (self.ctx.file, line)
            out.append(_At(self.ctx, name, line, v))
        return out


_REQUIRED = object()


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, (int, float)):
        return f"number {v!r}"
    if isinstance(v, str):
        return f"string {_clip(v)!r}"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    return type(v).__name__


def _clip(s: str, n: int = 40) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."


def _suggest(word: str, options: Sequence[str]) -> str:
    # Case-insensitive: "stiffness+ILC" means stiffness+ilc, not stiffness.
    lower = {str(o).lower(): str(o) for o in options}
    close = difflib.get_close_matches(str(word).lower(), list(lower), n=1, cutoff=0.6)
    return f" (did you mean '{lower[close[0]]}'?)" if close else ""


def _fmt(x: float) -> str:
    return str(x) if isinstance(x, int) and not isinstance(x, bool) else f"{x:g}"


class _Spec:
    """Validates one value. `desc` is what the error's `allowed:` part says."""

    desc: str = ""
    plural: str = ""

    def read(self, at: _At) -> Any:  # pragma: no cover - interface
        raise NotImplementedError


class _Num(_Spec):
    def __init__(self, lo: Optional[float] = None, hi: Optional[float] = None, *, lo_open: bool = False,
                 hi_open: bool = False, unit: str = ""):
        self.lo, self.hi, self.lo_open, self.hi_open, self.unit = lo, hi, lo_open, hi_open, unit
        rng = self._range()
        u = f" ({unit})" if unit else ""
        self.desc = f"a number{rng}{u}"
        self.plural = f"numbers{rng}{u}"

    def _range(self) -> str:
        lo, hi = self.lo, self.hi
        if lo is not None and hi is not None:
            return f" in {'(' if self.lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if self.hi_open else ']'}"
        if lo is not None:
            return f" {'>' if self.lo_open else '>='} {_fmt(lo)}"
        if hi is not None:
            return f" {'<' if self.hi_open else '<='} {_fmt(hi)}"
        return ""

    def read(self, at: _At) -> float:
        v = at.value
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            at.fail(f"expected a number, got {_kind(v)}", self.desc)
        if isinstance(v, str):
            try:
                v = expressions.constant(v)
            except expressions.ExpressionError as exc:
                # Explain the expression only when it looks like one ("pi/3*"), not for "heavy".
                why = f" ({exc})" if re.search(r"[0-9+\-*/()]|\bpi\b", at.value) else ""
                at.fail(f"expected a number, got {_kind(at.value)}{why}", self.desc)
        try:
            x = float(v)
        except OverflowError:  # an integer of hundreds of digits
            at.fail(f"{_clip(str(v))} is too large", self.desc)
        if not math.isfinite(x):
            at.fail(f"{x} is not finite", self.desc)
        self.check(at, x)
        return x

    def check(self, at: _At, x: float) -> None:
        lo, hi = self.lo, self.hi
        if lo is not None and (x < lo or (self.lo_open and x == lo)):
            at.fail(f"{_fmt(x)} is out of range", self.desc)
        if hi is not None and (x > hi or (self.hi_open and x == hi)):
            at.fail(f"{_fmt(x)} is out of range", self.desc)


class _Int(_Num):
    def __init__(self, lo: Optional[int] = None, hi: Optional[int] = None):
        super().__init__(lo, hi)
        self.desc = self.desc.replace("a number", "an integer")
        self.plural = self.plural.replace("numbers", "integers")

    def read(self, at: _At) -> int:
        v = at.value
        if isinstance(v, bool) or not isinstance(v, int):
            at.fail(f"expected an integer, got {_kind(v)}", self.desc)
        if abs(v) > 2 ** 63:
            at.fail(f"{_clip(str(v))} is too large", self.desc)
        self.check(at, v)
        return int(v)


class _Bool(_Spec):
    desc, plural = "true or false", "booleans"

    def read(self, at: _At) -> bool:
        if not isinstance(at.value, bool):
            at.fail(f"expected true or false, got {_kind(at.value)}", self.desc)
        return at.value


class _Str(_Spec):
    def __init__(self, pattern: Optional[str] = None, desc: str = "a string"):
        self.pattern, self.desc, self.plural = pattern, desc, "strings"

    def read(self, at: _At) -> str:
        v = at.value
        if not isinstance(v, str):
            at.fail(f"expected a string, got {_kind(v)}", self.desc)
        if self.pattern and not re.fullmatch(self.pattern, v):
            at.fail(f"{v!r} is not allowed", self.desc)
        return v


class _Choice(_Spec):
    def __init__(self, options: Sequence[str], noun: str = "value"):
        self.options, self.noun = tuple(options), noun
        self.desc = ", ".join(self.options)
        self.plural = f"each one of {self.desc}"

    def read(self, at: _At) -> str:
        v = at.value
        if not isinstance(v, str):
            at.fail(f"expected a string, got {_kind(v)}", self.desc)
        if v not in self.options:
            at.fail(f"unknown {self.noun} {v!r}{_suggest(v, self.options)}", self.desc)
        return v


class _Vec(_Spec):
    """A list; `length` exact if given, else at least `min_len`. `per` names what an entry is."""

    def __init__(self, item: _Spec, length: Optional[int] = None, *, min_len: int = 0,
                 max_len: Optional[int] = None, per: str = "", desc: Optional[str] = None):
        self.item, self.length, self.min_len, self.max_len, self.per = item, length, min_len, max_len, per
        count = f"{length} " if length is not None else (f"{min_len} or more " if min_len else "")
        per_s = f", one per {per}" if per else ""
        self.desc = desc or f"a list of {count}{item.plural}{per_s}"
        self.plural = f"lists of {count}{item.plural}"

    def read(self, at: _At) -> tuple:
        if not isinstance(at.value, list):
            at.fail(f"expected a list, got {_kind(at.value)}", self.desc)
        k = len(at.value)
        per = f" (one per {self.per})" if self.per else ""
        if self.length is not None and k != self.length:
            at.fail(f"has {k} entries, expected {self.length}{per}", self.desc)
        if k < self.min_len:
            at.fail(f"has {k} entries, expected at least {self.min_len}", self.desc)
        if self.max_len is not None and k > self.max_len:
            at.fail(f"has {k} entries, more than {self.max_len}", self.desc)
        return tuple(self.item.read(a) for a in at.items())


class _Fn(_Spec):
    """A reader function with a description (for mappings inside lists)."""

    def __init__(self, fn: Callable[[_At], Any], desc: str, plural: str = ""):
        self.fn, self.desc, self.plural = fn, desc, plural or desc

    def read(self, at: _At) -> Any:
        return self.fn(at)


class _Fields:
    """The keys of one mapping: unknown keys are errors, each key is read by a spec."""

    def __init__(self, at: _At, keys: Sequence[str], desc: str = "", reserved: dict[str, str] | None = None):
        self.at, self.keys = at, tuple(keys)
        allowed = desc or f"a mapping with keys {', '.join(self.keys)}"
        v = at.value
        if not isinstance(v, dict):
            at.fail(f"expected a mapping, got {_kind(v)}", allowed)
        for key, line, first in getattr(v, "duplicates", ()):
            _At(at.ctx, f"{at.field}.{key}" if at.field else str(key), line, None).fail(
                f"duplicate key (first at line {first})", "each key once")
        for key in v:
            if not isinstance(key, str):
                _At(at.ctx, f"{at.field}.{key}" if at.field else str(key), v.key_lines.get(key, at.line),
                    None).fail(f"key {key!r} is not a string", ", ".join(self.keys))
            if key not in self.keys:
                sub = at.key(key)
                if reserved and key in reserved:
                    sub.fail(reserved[key], ", ".join(self.keys))
                sub.fail(f"unknown key{_suggest(key, self.keys)}", ", ".join(self.keys))

    def has(self, key: str) -> bool:
        return key in self.at.value

    def sub(self, key: str) -> _At:
        return self.at.key(key)

    def missing(self, key: str, allowed: str, why: str = "") -> NoReturn:
        name = f"{self.at.field}.{key}" if self.at.field else key
        _At(self.at.ctx, name, self.at.line, None).fail(f"missing required field{why}", allowed)

    def get(self, key: str, spec: _Spec, default: Any = _REQUIRED) -> Any:
        if key not in self.at.value:
            if default is _REQUIRED:
                self.missing(key, spec.desc)
            return default
        return spec.read(self.sub(key))


def _mapping_at(parent: _Fields, key: str) -> Optional[_At]:
    """The child mapping `key`, or None if absent (a null value counts as absent: `cosim:`)."""
    if not parent.has(key) or parent.at.value[key] is None:
        return None
    return parent.sub(key)


def _empty_map(at: _At, key: str) -> _At:
    """An empty mapping standing for an absent section, so defaults flow through one code path."""
    m = _Map()
    m.line, m.key_lines, m.duplicates = at.line, {}, []
    return _At(at.ctx, f"{at.field}.{key}" if at.field else key, at.line, m)


def _section(parent: _Fields, key: str) -> _At:
    return _mapping_at(parent, key) or _empty_map(parent.at, key)


# ----------------------------------------------------------------------------------------------
# Gains


def _arm_description_names(n: int) -> frozenset[str]:
    """Controller parameters the plant also has describe the arm (dh_*, mass, ..., tau_max)."""
    return frozenset(v.name for v in plant_variables(n).variables)


def gain_names(n: int) -> tuple[str, ...]:
    """Allowed keys of controller.gains: the shared gains and every law's own (cycle_runner.laws;
    per-joint parameters such as mpc_kp/kd are derived by their law, not tuned)."""
    return tuple(v.name for v in all_gains())


def _gain_defaults(n: int) -> dict[str, float]:
    return {v.name: float(v.start) for v in all_gains()}


# Gains that divide or take roots must be > 0; the rest >= 0 (each gain's bound in cycle_runner.laws).
_GAIN_STRICT = frozenset(v.name for v in all_gains() if v.min_exclusive)


def _gain_spec(name: str) -> _Num:
    return _Num(0.0, lo_open=name in _GAIN_STRICT)


def _merge_gains(common: dict[str, float], by_law: dict[str, dict[str, float]], law: str) -> dict[str, float]:
    return {**common, **by_law.get(law, {})}


# ----------------------------------------------------------------------------------------------
# Sections


_TOP_KEYS = ("name", "description", "robot", "uncertainty", "disturbances", "trajectory", "controller",
             "cosim", "cycle", "logging")
_ROBOT_KEYS = ("name", "dh", "links", "gravity", "tool_point", "joint_model", "stiffness", "spring_damping",
               "motor_inertia", "motor_viscous", "motor_coulomb", "link_viscous", "link_coulomb", "tau_max",
               "coulomb_velocity", "joint_limits", "dh_convention", "tool_axis", "rest_pose")
_DH_CONVENTIONS = ("standard", "modified")
_LINK_KEYS = ("mass", "com", "inertia")
_VEC3 = _Vec(_Num(), 3, desc="a list of 3 numbers [x, y, z]")


def shipped_robots() -> dict[str, Path]:
    """Robot files shipped with the package, by name (paper_4dof, ...): scenarios/robots/ of
    the checkout, or its copy installed as the package data cycle_runner.robots."""
    from .package_data import shipped_folder
    return {p.stem: p for p in sorted(shipped_folder("scenarios/robots", "robots").glob("*.yaml"))}


_ROBOT_NAME = re.compile(r"[A-Za-z0-9_-]+")


def _robot_path(value: str, base_dir: Path) -> Path:
    """A robot reference: a path (relative to the scenario) or the name of a shipped robot.
    A file next to the scenario wins, so a user's own robots/ folder is never shadowed."""
    p = Path(value) if Path(value).is_absolute() else base_dir / value
    if not p.exists() and _ROBOT_NAME.fullmatch(value) and value in shipped_robots():
        return shipped_robots()[value]
    return p


def _read_robot(at: _At, base_dir: Path, sources: list[SourceFile]) -> ArmModel:
    default_name = "arm"
    if isinstance(at.value, str):
        p = _robot_path(at.value, base_dir)
        text = _read_source(p, at.ctx.file, at, "robot file")
        sources.append(SourceFile(p, text))
        value = _parse_yaml(text, str(p))
        if value is None:
            _At(_Ctx(str(p), at.ctx.locations), "robot", 1, None).fail(
                "the robot file is empty", f"a mapping with keys {', '.join(_ROBOT_KEYS)}")
        line = value.line if isinstance(value, _Map) else 1
        at = _At(_Ctx(str(p), at.ctx.locations), "robot", line, value)
        at.ctx.locations["robot"] = (str(p), line)
        default_name = p.stem
    f = _Fields(at, _ROBOT_KEYS)

    dh = f.get("dh", _Vec(_Vec(_Num(), 4, desc="a row [a, alpha, d, offset] (m, rad, m, rad)"), min_len=1,
                          desc="a list of rows [a, alpha, d, offset] (m, rad, m, rad), one per joint"))
    n = len(dh)

    def joint(spec: _Num) -> _Vec:
        return _Vec(spec, n, per="joint")

    link_desc = "a mapping with keys mass (kg), com [x, y, z] (m), inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2)"
    links = f.get("links", _Vec(_Fn(_read_link, link_desc), n, per="joint",
                                desc=f"a list of {n} links ({link_desc}), one per joint"))
    name = f.get("name", _Str(), default_name)
    joint_model = f.get("joint_model", _Choice(JOINT_MODELS, "joint model"), "elastic")
    rigid = joint_model == "rigid"
    elastic_why = " (joint_model is elastic)"
    if not rigid:
        for k, spec in (("stiffness", joint(_Num(0, lo_open=True, unit="N m/rad"))),
                        ("motor_inertia", joint(_Num(0, lo_open=True, unit="kg m^2")))):
            if not f.has(k):
                f.missing(k, spec.desc, elastic_why)
    # Rigid joints: the plant ignores stiffness; a very stiff default keeps K^-1 finite and ~0.
    stiffness = f.get("stiffness", joint(_Num(0, lo_open=True, unit="N m/rad")), (1e6,) * n)
    zero = (0.0,) * n
    nonneg = {"spring_damping": "N m s/rad", "motor_inertia": "kg m^2", "motor_viscous": "N m s/rad",
              "motor_coulomb": "N m", "link_viscous": "N m s/rad", "link_coulomb": "N m"}
    vals = {k: f.get(k, joint(_Num(0, lo_open=(k == "motor_inertia" and not rigid), unit=u)), zero)
            for k, u in nonneg.items()}
    tau_max = f.get("tau_max", joint(_Num(0, lo_open=True, unit="N m")))
    limits_spec = _Vec(_Vec(_Num(unit="rad"), 2, desc="a row [lower, upper] (rad)"), n, per="joint",
                       desc=f"a list of {n} rows [lower, upper] (rad), one per joint")
    limits = f.get("joint_limits", limits_spec, ((-math.pi, math.pi),) * n)
    if f.has("joint_limits"):
        for a, (lo, hi) in zip(f.sub("joint_limits").items(), limits):
            if not lo < hi:
                a.fail(f"lower {_fmt(lo)} is not below upper {_fmt(hi)}", "a row [lower, upper] with lower < upper")
    gravity = f.get("gravity", _VEC3, (0.0, 0.0, -9.81))
    tool_point = f.get("tool_point", _VEC3, (0.0, 0.0, 0.0))
    v_c = f.get("coulomb_velocity", _Num(0, lo_open=True, unit="rad/s"), 0.01)
    convention = f.get("dh_convention", _Choice(_DH_CONVENTIONS, "DH convention"), "standard")
    if convention == "modified" and (dh[0][0] != 0 or dh[0][1] != 0):
        f.sub("dh").items()[0].fail(
            f"a modified-DH first row must have a = alpha = 0 (frame 0 on joint 1's axis), got "
            f"a = {_fmt(dh[0][0])}, alpha = {_fmt(dh[0][1])}", "[0, 0, d, offset]")
    tool_axis = f.get("tool_axis", _VEC3, (0.0, 0.0, 1.0))
    if abs(float(np.linalg.norm(tool_axis)) - 1.0) > 1e-9:
        f.sub("tool_axis").fail(f"length {float(np.linalg.norm(tool_axis)):.6g}, not 1", "a unit vector [x, y, z]")
    rest = f.get("rest_pose", joint(_Num(unit="rad")), None)
    if rest is not None:
        for k, (a, r) in enumerate(zip(f.sub("rest_pose").items(), rest)):
            if not limits[k][0] <= r <= limits[k][1]:
                a.fail(f"joint {k + 1} rest angle {_fmt(r)} rad outside its limits", "a pose inside joint_limits")

    return ArmModel(
        dh=np.array(dh, float), mass=np.array([lk[0] for lk in links]),
        com=np.array([lk[1] for lk in links]), inertia=np.array([lk[2] for lk in links]),
        gravity=np.array(gravity), tool_point=np.array(tool_point), stiffness=np.array(stiffness),
        spring_damping=np.array(vals["spring_damping"]), motor_inertia=np.array(vals["motor_inertia"]),
        motor_viscous=np.array(vals["motor_viscous"]), motor_coulomb=np.array(vals["motor_coulomb"]),
        link_viscous=np.array(vals["link_viscous"]), link_coulomb=np.array(vals["link_coulomb"]),
        tau_max=np.array(tau_max), joint_limits=np.array(limits, float), coulomb_velocity=v_c,
        rigid=rigid, name=name, dh_convention=convention, tool_axis=np.array(tool_axis, float),
        rest_pose=None if rest is None else np.array(rest, float))


def _read_link(at: _At) -> tuple[float, tuple, tuple]:
    f = _Fields(at, _LINK_KEYS)
    mass = f.get("mass", _Num(0, lo_open=True, unit="kg"))
    com = f.get("com", _VEC3)
    inertia = f.get("inertia", _Vec(_Num(unit="kg m^2"), 6, desc="a list of 6 numbers [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2)"))
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    # Products as tensor entries (URDF's convention). A body's principal moments are >= 0 and obey
    # the triangle inequality; anything else makes the mass matrix indefinite sooner or later.
    ev = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    tol = 1e-9 + 1e-6 * float(np.sum(np.abs(ev)))
    if ev[0] < -tol or ev[2] > ev[0] + ev[1] + tol:
        f.sub("inertia").fail(
            f"not a physical inertia (principal moments {', '.join(f'{x:.3g}' for x in ev)})",
            "a tensor about the com with principal moments >= 0, each at most the sum of the other two")
    return mass, com, inertia


def _read_uncertainty(at: _At) -> Uncertainty:
    f = _Fields(at, ("inertial", "seed"))
    return Uncertainty(inertial=f.get("inertial", _Num(0, 1, hi_open=True), 0.15),
                       seed=f.get("seed", _Int(0, MAX_SEED), 1))


def _read_disturbances(at: _At, n: int, tool_point: tuple, period: float, tau_max: Sequence[float]) -> Disturbances:
    f = _Fields(at, ("torque_error", "torque_noise", "noise_seed", "encoder_counts", "contact"))
    te_at = _section(f, "torque_error")
    g = _Fields(te_at, ("amplitude", "shape", "period", "width", "random_phase"))
    te = TorqueError(amplitude=g.get("amplitude", _Num(0, 1), 0.2),
                     shape=g.get("shape", _Choice(tuple(TORQUE_ERROR_SHAPES), "torque error shape"), "sine"),
                     period=g.get("period", _Num(0, lo_open=True, unit="s"), 2.0),
                     width=g.get("width", _Num(0, lo_open=True, unit="s"), 0.5),
                     random_phase=g.get("random_phase", _Bool(), False))
    if te.shape == "sin2_pulse" and te.width > te.period:
        (g.sub("width") if g.has("width") else g.sub("period")).fail(
            f"pulse width {_fmt(te.width)} s exceeds the period {_fmt(te.period)} s", "width <= period")
    contact = None
    c_at = _mapping_at(f, "contact")
    if c_at is not None:
        contact = _read_contact(c_at, n, tool_point, period)
    # Noise beyond the torque limit only saturates the motors: not a disturbance to reject.
    noise = f.get("torque_noise", _Num(0, float(min(tau_max)), unit="N m, at most the smallest tau_max"), 0.0)
    counts = f.get("encoder_counts", _Int(0, MAX_ENCODER_COUNTS), 0)
    if 0 < counts < MIN_ENCODER_COUNTS:
        f.sub("encoder_counts").fail(f"{counts} counts per revolution is a resolution of "
                                     f"{360 / counts:.3g} degrees",
                                     f"0 (exact) or an integer in [{MIN_ENCODER_COUNTS}, {MAX_ENCODER_COUNTS}]")
    # The run reseeds the plant with noise_seed + cycle: that must stay a C int.
    return Disturbances(torque_error=te, torque_noise=noise,
                        noise_seed=f.get("noise_seed", _Int(0, MAX_SEED - LIMITS.iterations), 1),
                        encoder_counts=counts, contact=contact)


def _read_contact(at: _At, n: int, tool_point: tuple, period: float) -> Contact:
    f = _Fields(at, ("magnitude", "variation", "direction", "link", "point", "ramp_on", "ramp_off", "seed",
                     "stiffness", "damping"))
    magnitude = f.get("magnitude", _Num(0, 1e4, lo_open=True, unit="N"), 20.0)
    variation = f.get("variation", _Num(0, unit="N"), 2.0)
    if variation >= magnitude:
        (f.sub("variation") if f.has("variation") else f.sub("magnitude")).fail(
            f"variation {_fmt(variation)} N is not below the magnitude {_fmt(magnitude)} N",
            "0 <= variation < magnitude")
    direction = np.array(f.get("direction", _VEC3), float)
    norm = float(np.linalg.norm(direction))
    if norm < 1e-12:
        f.sub("direction").fail("is the zero vector", "a non-zero [x, y, z] (normalised on loading)")
    link = f.get("link", _Int(1, n), n)
    point_spec = _Vec(_Num(unit="m"), 3, desc=f"a list of 3 numbers [x, y, z] (m) in the frame of link {link}")
    if link == n:
        point = f.get("point", point_spec, tuple(float(x) for x in tool_point))
    else:
        # tool_point is in the last link's frame: it means nothing on another link.
        point = f.get("point", point_spec) if f.has("point") else f.missing(
            "point", point_spec.desc, f" (link {link} is not the last link)")
    ramp = _Vec(_Num(0, unit="s"), 2, desc="a list [start, end] (s) with start < end, within the cycle")
    ramp_on, ramp_off = f.get("ramp_on", ramp), f.get("ramp_off", ramp)
    for key, (t0, t1) in (("ramp_on", ramp_on), ("ramp_off", ramp_off)):
        if not t0 < t1:
            f.sub(key).fail(f"start {_fmt(t0)} s is not before end {_fmt(t1)} s", ramp.desc)
    if ramp_on[1] > ramp_off[0]:
        f.sub("ramp_off").fail(f"starts at {_fmt(ramp_off[0])} s, before ramp_on ends ({_fmt(ramp_on[1])} s)",
                               "ramp_off after ramp_on")
    if ramp_off[1] > period + 1e-12:
        f.sub("ramp_off").fail(f"ends at {_fmt(ramp_off[1])} s, after the cycle ({_fmt(period)} s)",
                               f"times within [0, {_fmt(period)}] s")
    return Contact(magnitude=magnitude, variation=variation, direction=tuple(float(x) for x in direction / norm),
                   link=link, point=tuple(point), ramp_on=tuple(ramp_on), ramp_off=tuple(ramp_off),
                   seed=f.get("seed", _Int(0, MAX_SEED), 1),
                   stiffness=f.get("stiffness", _Num(0, 1e6, unit="N/m"), 0.0),
                   damping=f.get("damping", _Num(0, 1e4, unit="N s/m"), 0.0))


def _step_budget(at: _At, seconds: float, step: float) -> None:
    """A cycle (or the hold) of more steps than LIMITS.steps_per_cycle would not fit in memory."""
    steps = seconds / step
    if steps > LIMITS.steps_per_cycle + 0.5:
        at.fail(f"{_fmt(seconds)} s is {steps:.0f} steps of cosim.step ({_fmt(step)} s), more than "
                f"{LIMITS.steps_per_cycle}", f"at most {_fmt(LIMITS.steps_per_cycle * step)} s at this step")


def _whole_steps(at: _At, value: float, step: float) -> None:
    """Cycle times must be whole numbers of steps, or the cycle's last sample is not its end."""
    k = value / step
    if abs(k - round(k)) > 1e-6:
        at.fail(f"{_fmt(value)} s is not a whole number of cosim.step ({_fmt(step)} s)",
                f"a multiple of {_fmt(step)} s")


_JOINT_KEYS = ("kind", "q", "dq", "ddq", "duration", "initial_q")
_CURVE_COMMON = ("kind", "shape", "plane", "start", "tool_pitch", "elbow", "duration", "dwell", "timing")
_SHAPE_KEYS = {
    "circle": ("center", "radius", "direction"),
    "ellipse": ("center", "semi_axes", "direction"),
    "rounded_rectangle": ("center", "size", "corner_radius", "direction"),
    "figure_eight": ("center", "semi_axes", "direction"),
    "spline": ("waypoints",),   # the waypoints' order is the direction
}


def _read_trajectory(at: _At, n: int, step: float) -> Trajectory:
    if not isinstance(at.value, dict):
        at.fail(f"expected a mapping, got {_kind(at.value)}", "a mapping with kind: joint or kind: closed_curve")
    if "kind" not in at.value:
        _At(at.ctx, f"{at.field}.kind", at.line, None).fail("missing required field", ", ".join(TRAJECTORY_KINDS))
    kind = _Choice(TRAJECTORY_KINDS, "trajectory kind").read(at.key("kind"))
    if kind == "joint":
        return _read_joint_trajectory(at, n, step)
    return _read_closed_curve(at, step)


def _read_joint_trajectory(at: _At, n: int, step: float) -> JointTrajectory:
    f = _Fields(at, _JOINT_KEYS)
    duration = f.get("duration", _Num(0, LIMITS.duration, lo_open=True, unit="s"))
    _whole_steps(f.sub("duration"), duration, step)
    _step_budget(f.sub("duration"), duration, step)
    expr_desc = f"a list of {n} expressions in t (s), one per joint, using {expressions.HELP}"
    exprs: dict[str, tuple[str, ...]] = {}
    t = np.linspace(0.0, duration, 401)
    values: dict[str, list[np.ndarray]] = {}
    for key in ("q", "dq", "ddq"):
        items_at = f.sub(key) if f.has(key) else f.missing(key, expr_desc)
        strs = _Vec(_Fn(lambda a: a.value, "an expression"), n, per="joint", desc=expr_desc).read(items_at)
        exprs[key], values[key] = (), []
        for a, e in zip(items_at.items(), strs):
            if isinstance(e, bool) or not isinstance(e, (str, int, float)):
                a.fail(f"expected an expression, got {_kind(e)}", expr_desc)
            e = str(e)
            if "^" in e:  # numpy would call it bitwise_xor; say what was meant
                a.fail(f"{key}[{len(exprs[key]) + 1}] {_clip(e)!r}: use ** for powers, not ^", expr_desc)
            fn = functools.partial(evaluate_expression, e, what=f"{key}[{len(exprs[key]) + 1}]")
            try:
                fn(t)
            except TrajectoryError as exc:
                # Its message may carry its own "; allowed: ..." list; ours follows.
                a.fail(str(exc).split("; allowed:")[0], expr_desc)
            exprs[key] += (e,)
            values[key].append(fn)
    # dq and ddq are the controller's feed-forward: a typo there is silent, so check them against q.
    h = 1e-5
    for key, base in (("dq", "q"), ("ddq", "dq")):
        for j in range(n):
            fd = (values[base][j](t + h) - values[base][j](t - h)) / (2 * h)
            d = values[key][j](t)
            err = np.abs(fd - d)
            tol = 1e-4 * (1.0 + float(np.max(np.abs(d))))
            if float(np.max(err)) > tol:
                k = int(np.argmax(err))
                f.sub(key).items()[j].fail(
                    f"is not the time derivative of {base}[{j + 1}] (off by {err[k]:.3g} at t = {_fmt(float(t[k]))} s)",
                    f"d/dt of trajectory.{base}[{j + 1}]")
    q0 = tuple(float(fn(np.zeros(1))[0]) for fn in values["q"])
    initial_q = f.get("initial_q", _Vec(_Num(unit="rad"), n, per="joint"), q0)
    return JointTrajectory(q=exprs["q"], dq=exprs["dq"], ddq=exprs["ddq"], duration=duration,
                           initial_q=tuple(initial_q))


def _read_closed_curve(at: _At, step: float) -> ClosedCurve:
    all_shape_keys = tuple(dict.fromkeys(k for ks in _SHAPE_KEYS.values() for k in ks))
    # The shape first: which keys are allowed depends on it.
    if "shape" not in at.value:
        _At(at.ctx, f"{at.field}.shape", at.line, None).fail("missing required field", ", ".join(CURVE_SHAPES))
    shape = _Choice(CURVE_SHAPES, "curve shape").read(at.key("shape"))
    own = _SHAPE_KEYS[shape]
    reserved = {k: f"not used by shape '{shape}' (it takes {', '.join(own)})" for k in all_shape_keys if k not in own}
    f = _Fields(at, _CURVE_COMMON + own, reserved=reserved)

    def pos(unit: str = "m") -> _Num:
        # A curve below a millimetre is below what the arm's encoders and the figures resolve.
        return _Num(MIN_CURVE_SIZE, unit=unit)

    duration = f.get("duration", _Num(0, LIMITS.duration, lo_open=True, unit="s"))
    _whole_steps(f.sub("duration"), duration, step)
    dwell = f.get("dwell", _Num(0, LIMITS.duration, unit="s"), 0.0)
    if f.has("dwell"):
        _whole_steps(f.sub("dwell"), dwell, step)
    _step_budget(f.sub("dwell") if f.has("dwell") else f.sub("duration"), duration + dwell, step)
    kw: dict[str, Any] = {}
    if "center" in own:
        kw["center"] = f.get("center", _VEC3)
        kw["direction"] = f.get("direction", _Choice(("ccw", "cw"), "direction"), "ccw")
    if shape == "circle":
        kw["radius"] = f.get("radius", pos())
    if shape in ("ellipse", "figure_eight"):
        kw["semi_axes"] = f.get("semi_axes", _Vec(pos(), 2, desc="a list of 2 numbers > 0 [x, y] (m), half-extents"))
    if shape == "rounded_rectangle":
        kw["size"] = size = f.get("size", _Vec(pos(), 2, desc="a list of 2 numbers > 0 [x, y] (m), full extents"))
        half = min(size) / 2
        kw["corner_radius"] = cr = f.get("corner_radius", pos())
        if cr > half:
            f.sub("corner_radius").fail(f"{_fmt(cr)} m exceeds half the smaller side ({_fmt(half)} m)",
                                        f"a number in (0, {_fmt(half)}] (m)")
    if shape == "spline":
        kw["waypoints"] = wps = f.get("waypoints", _Vec(
            _VEC3, min_len=3, max_len=LIMITS.waypoints,
            desc=f"a list of 3 to {LIMITS.waypoints} points [x, y, z] (m)"))
        items = f.sub("waypoints").items()
        for i in range(len(wps)):
            j = (i + 1) % len(wps)
            if np.linalg.norm(np.subtract(wps[i], wps[j])) < 1e-9:
                items[j].fail("repeats the previous waypoint (the spline closes by itself)",
                              "distinct consecutive points")
            if abs(wps[i][2] - wps[0][2]) > 1e-9:
                items[i].fail(f"z = {_fmt(wps[i][2])} m differs from the first waypoint's",
                              "points in one horizontal (xy) plane")
    plane = f.get("plane", _Choice(("xy",), "plane"), "xy")
    start = f.get("start", _VEC3, None)
    if start is not None:
        start, kw = _check_start(f.sub("start"), shape, kw, start)
    return ClosedCurve(
        shape=shape, duration=duration, dwell=dwell, start=start, plane=plane,
        tool_pitch=f.get("tool_pitch", _Num(unit="rad"), -math.pi / 2),
        elbow=f.get("elbow", _Choice(("up", "down"), "elbow"), "up"),
        timing=f.get("timing", _Choice(("quintic",), "timing"), "quintic"), **kw)


def _check_start(at: _At, shape: str, kw: dict, start: tuple) -> tuple[tuple, dict]:
    """The start must be a point the curve starts from (trajectory.py's parameterisations): any
    point of a circle or ellipse, a waypoint of a spline (the list is rotated to begin there), the
    fixed start of the other shapes."""
    p = np.array(start)
    if shape == "spline":
        d = [float(np.linalg.norm(p - np.array(w))) for w in kw["waypoints"]]
        k = int(np.argmin(d))
        if d[k] > 1e-9:
            at.fail(f"is {d[k] * 1e3:.3g} mm from the nearest waypoint", "one of the waypoints")
        kw = {**kw, "waypoints": kw["waypoints"][k:] + kw["waypoints"][:k]}
        return tuple(kw["waypoints"][0]), kw
    c = np.array(kw["center"])
    x, y, dz = p[0] - c[0], p[1] - c[1], abs(p[2] - c[2])
    if shape in ("circle", "ellipse"):
        a, b = kw["semi_axes"] if shape == "ellipse" else (kw["radius"],) * 2
        # The scaled radial residual: exact on the curve, within a factor a/b of the distance off it.
        off = math.hypot(abs(math.hypot(x / a, y / b) - 1.0) * min(a, b), dz)
        if off > 1e-6:
            at.fail(f"is {off * 1e3:.3g} mm off the {shape}", f"a point on the {shape}")
        return start, kw
    fixed = c + (np.array([-kw["size"][0] / 2, 0.0, 0.0]) if shape == "rounded_rectangle" else 0.0)
    off = float(np.linalg.norm(p - fixed))
    if off > 1e-6:
        where = "the middle of its -x edge" if shape == "rounded_rectangle" else "its centre crossing"
        at.fail(f"is {off * 1e3:.3g} mm from where a {shape} starts ({where})",
                f"[{', '.join(_fmt(float(v)) for v in fixed)}] or no start")
    return start, kw


def _read_gain_map(at: _At, n: int) -> dict[str, float]:
    names = gain_names(n)
    arm = _arm_description_names(n)
    reserved = {k: "is part of the arm description (set it under robot)" for k in arm}
    reserved["law"] = "is chosen by controller.law"
    f = _Fields(at, names, desc=f"a mapping of controller parameters to numbers: {', '.join(names)}",
                reserved=reserved)
    out = {}
    for k in at.value:
        out[k] = _gain_spec(k).read(f.sub(k))
    return out


def _check_gain_set(f_at: dict[str, _At], gains: dict[str, float], n: int, label: str, law: str) -> None:
    """The relations between `law`'s gains (cycle_runner.laws), where one of them is set here."""
    for keys, problem, allowed in LAW_REGISTRY[law].problems(gains, label):
        where = [f_at[k] for k in keys if k in f_at and k in gains]
        if where:
            where[0].fail(problem, allowed)


def _check_step(f_at: dict[str, _At], gains: dict[str, float], step: float, law: str, at: _At) -> None:
    """`law`'s update must carry cosim.step at these gains (cycle_runner.laws: its max_step)."""
    spec = LAW_REGISTRY[law]
    if not spec.allows_step(step, gains):
        where = next((f_at[v.name] for v in spec.gains if v.name in f_at), at)
        where.fail(f"cosim.step {_fmt(step)} s is more than law {law}'s update carries at these gains: "
                   f"h <= {spec.max_step(gains):.6g} s", f"gains with {spec.step_rule}, or a smaller cosim.step")


def _read_controller(at: _At, n: int, step: Optional[float] = None) -> Controller:
    f = _Fields(at, ("law", "gains", "gains_by_law", "mpc"))
    law = f.get("law", _Choice(tuple(LAWS), "law"), "fastsmc")
    common, where = {}, {}
    if (g_at := _mapping_at(f, "gains")) is not None:
        common = _read_gain_map(g_at, n)
        where.update({k: g_at.key(k) for k in common})
    by_law: dict[str, dict[str, float]] = {}
    by_where: dict[str, dict[str, _At]] = {}
    if (b_at := _mapping_at(f, "gains_by_law")) is not None:
        bf = _Fields(b_at, tuple(LAWS), desc=f"a mapping from law ({', '.join(LAWS)}) to gains")
        for lw in b_at.value:
            sub = bf.sub(lw)
            by_law[lw] = _read_gain_map(sub, n) if sub.value is not None else {}
            by_where[lw] = {k: sub.key(k) for k in by_law[lw]}
    for lw in LAWS:
        _check_gain_set({**where, **by_where.get(lw, {})}, _merge_gains(common, by_law, lw), n, f"law {lw}", lw)
        if step is not None and (lw == law or lw in by_law):   # the laws the scenario means to run
            _check_step({**where, **by_where.get(lw, {})}, _merge_gains(common, by_law, lw), step, lw, at)
    m_at = _section(f, "mpc")
    mf = _Fields(m_at, ("horizon", "q_weight", "qd_weight", "r_weight"))
    mpc = Mpc(horizon=mf.get("horizon", _Int(1, LIMITS.mpc_horizon), Mpc.horizon), q_weight=mf.get("q_weight", _Num(0, lo_open=True), 1e4),
              qd_weight=mf.get("qd_weight", _Num(0), 1e2), r_weight=mf.get("r_weight", _Num(0, lo_open=True), 1.0))
    return Controller(law=law, gains=_merge_gains(common, by_law, law), common_gains=common,
                      gains_by_law=by_law, mpc=mpc)


def _read_cosim(at: _At) -> Cosim:
    f = _Fields(at, ("step", "substeps", "coupling", "hold"))
    step = f.get("step", _Num(0, 0.1, lo_open=True, unit="s"), 0.001)
    hold = f.get("hold", _Num(0, LIMITS.hold, unit="s"), 2.0)
    if f.has("hold"):
        _whole_steps(f.sub("hold"), hold, step)
    elif abs(hold / step - round(hold / step)) > 1e-6:
        f.sub("step").fail(f"the default hold of {_fmt(hold)} s is not a whole number of steps",
                           "a step dividing cosim.hold")
    if f.has("hold") or f.has("step"):
        _step_budget(f.sub("hold") if f.has("hold") else f.sub("step"), hold, step)
    return Cosim(step=step, substeps=f.get("substeps", _Int(1, 1000), 4),
                 coupling=f.get("coupling", _Choice(COUPLINGS, "coupling"), "gauss-seidel"), hold=hold)


def _read_cycle(at: _At, step: float, period: float) -> Cycle:
    f = _Fields(at, ("iterations", "learning", "ilc", "tool_sensor_noise", "force_sensor_noise",
                     "force_sensor_bias"))
    i_at = _section(f, "ilc")
    g = _Fields(i_at, ("gain", "lead", "q_cutoff"))
    nyquist = 0.5 / step
    ilc = Ilc(gain=g.get("gain", _Num(0, 2, lo_open=True), 0.9),
              lead=g.get("lead", _Num(0, period, hi_open=True, unit="s"), 0.01),
              q_cutoff=g.get("q_cutoff", _Num(0, nyquist, lo_open=True, hi_open=True, unit="Hz"), 3.0))
    iterations = f.get("iterations", _Int(1, LIMITS.iterations), 10)
    if iterations * period > LIMITS.simulated_time:
        f.sub("iterations").fail(
            f"{iterations} cycles of {_fmt(period)} s are {_fmt(iterations * period)} s simulated, more than "
            f"{_fmt(LIMITS.simulated_time)} s", f"at most {int(LIMITS.simulated_time // period)} cycles of this length")
    return Cycle(iterations=iterations,
                 learning=f.get("learning", _Choice(LEARNING, "learning method"), "none"), ilc=ilc,
                 tool_sensor_noise=f.get("tool_sensor_noise", _Num(0, 0.1, unit="m"), 0.0),
                 force_sensor_noise=f.get("force_sensor_noise", _Num(0, 100.0, unit="N"), 0.0),
                 force_sensor_bias=tuple(f.get("force_sensor_bias",
                                               _Vec(_Num(-100.0, 100.0, unit="N"), 3,
                                                    desc="a list of 3 numbers [x, y, z] (N)"),
                                               (0.0, 0.0, 0.0))))


def _read_logging(at: _At, step: float) -> Logging:
    f = _Fields(at, ("dir", "rate_3d", "enabled"))
    return Logging(dir=Path(f.get("dir", _Str(r".+", "a directory path"), "logs")),
                   rate_3d=f.get("rate_3d", _Num(0, 1.0 / step, lo_open=True, unit="Hz"), 50.0),
                   enabled=f.get("enabled", _Bool(), True))


# ----------------------------------------------------------------------------------------------
# Entry points


def load_scenario(path: Union[str, Path], text: Optional[str] = None, root: Any = None) -> Scenario:
    """Read and validate a scenario; raises ScenarioError (one line, file:line) on any problem.

    With `text`, that is the file's content (a generated variant, e.g. a sweep's run): `path`
    still names it in errors, gives the default name and the folder relative robot paths are in.
    With `root` too, the text as already parsed (_Map and _Seq, as _parse_yaml returns it)."""
    path = Path(path)
    file = str(path)
    text = _read_source(path, file) if text is None else text
    root = _parse_yaml(text, file) if root is None else root
    ctx = _Ctx(file, {})
    if root is None:
        _At(ctx, "", 1, None).fail("the file is empty", f"a mapping with keys {', '.join(_TOP_KEYS)}")
    top = _At(ctx, "", root.line if isinstance(root, _Map) else 1, root)
    f = _Fields(top, _TOP_KEYS)
    sources = [SourceFile(path, text)]

    name = f.get("name", _Str(r"[A-Za-z0-9][A-Za-z0-9._-]*", "letters, digits, '.', '_', '-' (it names the log folder)"),
                 path.stem)
    description = f.get("description", _Str(), "")
    if not f.has("robot"):
        f.missing("robot", f"a mapping, a shipped robot ({', '.join(shipped_robots())}), or a path to a "
                           "YAML robot file relative to the scenario")
    robot = _read_robot(f.sub("robot"), path.parent, sources)
    n = robot.ndof
    cosim = _read_cosim(_section(f, "cosim"))
    if not f.has("trajectory"):
        f.missing("trajectory", "a mapping with kind: joint or kind: closed_curve")
    trajectory = _read_trajectory(f.sub("trajectory"), n, cosim.step)
    return Scenario(
        name=name, path=path, text=text, robot=robot, trajectory=trajectory,
        controller=_read_controller(_section(f, "controller"), n, cosim.step), description=description,
        uncertainty=_read_uncertainty(_section(f, "uncertainty")),
        disturbances=_read_disturbances(_section(f, "disturbances"), n, tuple(robot.tool_point), trajectory.period,
                                        tuple(robot.tau_max)),
        cosim=cosim, cycle=_read_cycle(_section(f, "cycle"), cosim.step, trajectory.period),
        logging=_read_logging(_section(f, "logging"), cosim.step), sources=tuple(sources),
        locations=dict(ctx.locations))


def with_overrides(scenario: Scenario, iterations: Optional[int] = None, learning: Optional[str] = None,
                   law: Optional[str] = None, out: Union[str, Path, None] = None) -> Scenario:
    """The scenario with command-line overrides applied (validated like the file's values)."""

    def bad(flag: str, field_: str, what: str, allowed: str) -> NoReturn:
        raise ScenarioError(str(scenario.path), None, f"{field_} ({flag})", what, allowed)

    s = scenario
    if iterations is not None:
        if isinstance(iterations, bool) or not isinstance(iterations, int) or not 1 <= iterations <= LIMITS.iterations:
            bad("--iterations", "cycle.iterations", f"{iterations!r} is out of range",
                f"an integer in [1, {LIMITS.iterations}]")
        if iterations * s.period > LIMITS.simulated_time:
            bad("--iterations", "cycle.iterations",
                f"{iterations} cycles of {_fmt(s.period)} s are {_fmt(iterations * s.period)} s simulated, more "
                f"than {_fmt(LIMITS.simulated_time)} s", f"at most {int(LIMITS.simulated_time // s.period)} cycles")
        s = replace(s, cycle=replace(s.cycle, iterations=iterations))
    if learning is not None:
        if learning not in LEARNING:
            bad("--learning", "cycle.learning", f"unknown learning method {learning!r}{_suggest(learning, LEARNING)}",
                ", ".join(LEARNING))
        s = replace(s, cycle=replace(s.cycle, learning=learning))
    if law is not None:
        if law not in LAWS:
            bad("--law", "controller.law", f"unknown law {law!r}{_suggest(law, tuple(LAWS))}", ", ".join(LAWS))
        s = replace(s, controller=s.controller.for_law(law))
        spec = LAW_REGISTRY[law]
        if not spec.allows_step(s.cosim.step, s.controller.gains):
            bad("--law", "controller.law", f"law {law}'s update does not carry cosim.step {_fmt(s.cosim.step)} s "
                f"at the scenario's gains: h <= {spec.max_step(s.controller.gains):.6g} s",
                f"gains_by_law.{law} with {spec.step_rule}, or a smaller cosim.step")
    if out is not None:
        if not str(out):
            bad("--out", "logging.dir", "is empty", "a directory path")
        s = replace(s, logging=replace(s.logging, dir=Path(out)))
    return s
