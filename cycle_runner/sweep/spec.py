"""Sweep files: a base scenario and axes over its fields -> the runs, each validated.

A sweep file (YAML, read with the scenario loader's line tracking, so every problem is one
line ``file:line: field: what; allowed: ...`` and exit 2)::

    name: robustness                  # the output folder's name (default: the file's stem)
    scenario: ../scenarios/closed_curve.yaml   # relative to the sweep file
    set:                              # dotted scenario fields, the same in every run
      cycle.iterations: 10
    combine: grid                     # grid (every combination) or zip (the i-th of each axis)
    axes:
      - field: cycle.learning
        values: all                   # every registered learning method (controller.law: every law)
      - field: controller.gains_by_law.fastsmc.lambda
        range: [5, 20, 5]             # start, stop (included when on a step), step
      - field: disturbances.contact.magnitude
        linspace: [15, 25, 5]         # first, last, count
      - zip:                          # axes paired value by value, one axis of the grid
          - {field: uncertainty.seed, draws: 100, seed: 1, integers: [1, 1000000]}
          - {field: disturbances.contact.seed, draws: 100, seed: 2, integers: [1, 1000000]}
    report:
      group_by: cycle.learning        # one box per value of this field (default: the first axis of names)
      figures: [last_percent, worst_closure_gap_mm]
      tolerance: {last_percent: 20, worst_closure_gap_mm: 0.2}

Random axes draw `draws` values from numpy's default_rng(seed): ``uniform: [lo, hi]``,
``integers: [lo, hi]`` (both included), ``normal: [mean, sd]`` or ``choice: [a, b, ...]``; the
first k draws of an axis do not depend on `draws` (``--draws k`` runs a prefix of the study).
Dotted fields are the scenario's own names, list entries 1-based (``robot.links[2].mass``). A
robot given as a file or a shipped name is written into each run's scenario, so a worker needs
no files, only the project installed.
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import yaml

from ..learning import LEARNING_METHODS
# The scenario loader's located YAML and its value readers: one error format for both files.
from ..scenario import (Scenario, ScenarioError, _At, _Choice, _Ctx, _Fields, _Int, _kind, _Map, _Num, _Seq,
                        _parse_yaml, _read_source, _robot_path, _Str, load_scenario)
from ..variables import LAWS

MAX_RUNS = 100_000
MAX_DRAWS = 100_000
COMBINE = ("grid", "zip")
RANDOM_KINDS = ("uniform", "integers", "normal", "choice")
EXPLICIT_KINDS = ("values", "range", "linspace")
# Axis values standing for "every registered one", by field.
ALL_VALUES: dict[str, Callable[[], tuple[str, ...]]] = {
    "cycle.learning": lambda: tuple(LEARNING_METHODS),
    "controller.law": lambda: tuple(LAWS),
}
_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_+\-]*(\[[1-9][0-9]*\])*(\.[A-Za-z_][A-Za-z0-9_+\-]*(\[[1-9][0-9]*\])*)*")
_PART = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_+\-]*)|\[([1-9][0-9]*)\]")
DOTTED_DESC = "a dotted scenario field, list entries 1-based (cycle.learning, robot.links[2].mass)"

# Per-run figures the report can show (report.py computes them from the table's cycles).
RUN_FIGURES = {
    "last_percent": "tool RMS of the last cycle, % of cycle 1",
    "worst_closure_gap_mm": "largest closure gap over the learned cycles (2..N; cycle 1 if alone), mm",
    "last_tool_rms_mm": "tool RMS of the last cycle, mm",
    "last_joint_rms_mrad": "joint RMS error of the last cycle, mrad",
    "max_saturation_s": "longest saturation of a cycle, s",
    "last_torque_variation": "total variation of the last cycle's torque, N m (chattering)",
}


@dataclass(frozen=True)
class Axis:
    """One axis of the grid: its fields (several when zipped) and its points, one value each."""

    fields: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]
    lines: tuple[int, ...]              # the sweep file's line of each field
    labels: tuple[str, ...]             # axes[k] / axes[k].zip[j], for errors
    random: tuple[bool, ...]            # each field drawn at random (else listed)


@dataclass(frozen=True)
class RunSpec:
    """One run: its overrides (field, value) in the axes' order, its scenario and identity."""

    index: int                          # 1-based, in the sweep's order
    overrides: tuple[tuple[str, Any], ...]
    text: str                           # the generated scenario, YAML
    run_id: str                         # sha256 of `text`, 16 hex digits


@dataclass(frozen=True)
class ReportSpec:
    group_by: Optional[str]
    figures: tuple[str, ...]
    tolerance: dict[str, float]


@dataclass(frozen=True)
class Sweep:
    name: str
    path: Path
    scenario_path: Path
    base: Scenario
    combine: str
    fixed: tuple[tuple[str, Any], ...]
    axes: tuple[Axis, ...]
    runs: tuple[RunSpec, ...]
    report: ReportSpec
    locations: dict[str, int] = field(default_factory=dict, repr=False)   # field -> sweep line
    tree: dict = field(default_factory=dict, repr=False)   # the base scenario with `set` applied

    @property
    def fields(self) -> tuple[str, ...]:
        """The varied fields, in the axes' order (the table's override columns)."""
        return tuple(f for a in self.axes for f in a.fields)


class _BadPath(ValueError):
    pass


# ----------------------------------------------------------------------------------------------
# Dotted fields in a plain YAML tree


def parse_dotted(dotted: str) -> list[str | int]:
    """'robot.links[2].mass' -> ['robot', 'links', 1, 'mass'] (indices 0-based)."""
    if not _DOTTED.fullmatch(dotted):
        raise _BadPath(f"{dotted!r} is not a dotted field name")
    return [m.group(1) if m.group(1) is not None else int(m.group(2)) - 1 for m in _PART.finditer(dotted)]


def set_field(tree: dict, dotted: str, value: Any) -> None:
    """Set `dotted` in the plain tree, making the mappings on the way (a section left out)."""
    parts = parse_dotted(dotted)
    node: Any = tree
    for depth, (part, nxt) in enumerate(zip(parts, parts[1:] + [None])):
        last = nxt is None
        where = ".".join(str(p) for p in parts[:depth]) or "the top level"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise _BadPath(f"entry [{part + 1}] of {where}, which is not a list")
            if part >= len(node):
                raise _BadPath(f"entry [{part + 1}] of {where}, which has {len(node)}")
            if last:
                node[part] = value
            else:
                node = node[part]
            continue
        if not isinstance(node, dict):
            raise _BadPath(f"field {part!r} of {where}, which is not a mapping")
        if last:
            node[part] = value
        else:
            if node.get(part) is None:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]


def plain(value: Any) -> Any:
    """The loader's located mappings and lists as plain dicts and lists (for yaml.safe_dump)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def scenario_text(tree: dict) -> str:
    """The generated scenario as YAML: keys in the file's order, floats as repr (exact)."""
    return yaml.safe_dump(tree, sort_keys=False, default_flow_style=None, width=10_000,
                          allow_unicode=True)


def run_identity(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------
# Reading the file


def _values_of(at: _At, fld: str) -> tuple:
    v = at.value
    if v == "all":
        if fld not in ALL_VALUES:
            at.fail(f"'all' is not defined for {fld}", f"a list of values, or 'all' for {', '.join(ALL_VALUES)}")
        return ALL_VALUES[fld]()
    if not isinstance(v, list) or not v:
        at.fail(f"expected a non-empty list, got {_kind(v)}", f"a list of values, or 'all' for {', '.join(ALL_VALUES)}")
    return tuple(plain(x) for x in v)


def _numbers(at: _At, count: int, desc: str) -> tuple[float, ...]:
    if not isinstance(at.value, list) or len(at.value) != count:
        at.fail(f"expected a list of {count} numbers, got {_kind(at.value)}"
                + (f" of {len(at.value)}" if isinstance(at.value, list) else ""), desc)
    out = []
    for item in at.items():
        if isinstance(item.value, bool) or not isinstance(item.value, (int, float)) or not math.isfinite(item.value):
            item.fail(f"expected a finite number, got {_kind(item.value)}", desc)
        out.append(item.value)
    return tuple(out)


def _same_type(a: float, b: float, x: float) -> Any:
    """x as an int when the axis is written in ints (a scenario's integer fields want ints)."""
    if all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b)) and float(x).is_integer():
        return int(x)
    return float(x)


def _read_axis(at: _At, draws_override: Optional[int]) -> tuple[str, tuple, bool]:
    """(field, values, random) of one single-field axis mapping."""
    keys = ("field", "draws", "seed", *EXPLICIT_KINDS, *RANDOM_KINDS)
    f = _Fields(at, keys, desc="a mapping with 'field' and one of " + ", ".join(EXPLICIT_KINDS + RANDOM_KINDS)
                + " (or 'zip', a list of such axes)")
    fld = f.get("field", _Str(None, DOTTED_DESC))
    if not _DOTTED.fullmatch(fld):
        f.sub("field").fail(f"{fld!r} is not a dotted field name", DOTTED_DESC)
    kinds = [k for k in EXPLICIT_KINDS + RANDOM_KINDS if f.has(k)]
    if len(kinds) != 1:
        what = "none of" if not kinds else f"{len(kinds)} of ({', '.join(kinds)})"
        at.fail(f"{what} the value kinds", f"exactly one of {', '.join(EXPLICIT_KINDS + RANDOM_KINDS)}")
    kind = kinds[0]
    k_at = f.sub(kind)
    if kind in EXPLICIT_KINDS:
        for extra in ("draws", "seed"):
            if f.has(extra):
                f.sub(extra).fail(f"'{extra}' goes with random draws, not '{kind}'",
                                  f"one of {', '.join(RANDOM_KINDS)} with draws and seed")
        if kind == "values":
            return fld, _values_of(k_at, fld), False
        if kind == "range":
            desc = "[start, stop, step], step != 0, stop included when on a step"
            a, b, step = _numbers(k_at, 3, desc)
            if step == 0 or (b - a) / step < 0:
                k_at.fail(f"step {step!r} does not go from {a!r} to {b!r}", desc)
            count = int(math.floor((b - a) / step + 1e-9)) + 1
            if count > MAX_RUNS:
                k_at.fail(f"{count} values, more than {MAX_RUNS}", desc)
            is_int = all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b, step))
            return fld, tuple((a + i * step) if is_int else float(a + i * step) for i in range(count)), False
        desc = "[first, last, count], count an integer >= 1"
        a, b, count = _numbers(k_at, 3, desc)
        if not isinstance(count, int) or not 1 <= count <= MAX_RUNS:
            k_at.fail(f"count {count!r} is not an integer in [1, {MAX_RUNS}]", desc)
        return fld, tuple(_same_type(a, b, x) for x in np.linspace(a, b, count).tolist()), False
    draws = f.get("draws", _Int(1, MAX_DRAWS))
    seed = f.get("seed", _Int(0, 2 ** 63 - 1))
    if draws_override is not None:
        draws = min(draws, draws_override)
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        desc = "[lo, hi] with lo < hi"
        lo, hi = _numbers(k_at, 2, desc)
        if not lo < hi:
            k_at.fail(f"{lo!r} is not below {hi!r}", desc)
        values = tuple(float(x) for x in rng.uniform(lo, hi, MAX_DRAWS)[:draws])
    elif kind == "integers":
        desc = "[lo, hi] integers, lo <= hi, both included"
        lo, hi = _numbers(k_at, 2, desc)
        if not all(isinstance(v, int) for v in (lo, hi)) or lo > hi or abs(lo) > 2 ** 62 or abs(hi) > 2 ** 62:
            k_at.fail(f"[{lo!r}, {hi!r}] is not a range of integers", desc)
        values = tuple(int(x) for x in rng.integers(lo, hi, MAX_DRAWS, endpoint=True)[:draws])
    elif kind == "normal":
        desc = "[mean, sd] with sd > 0"
        mean, sd = _numbers(k_at, 2, desc)
        if not sd > 0:
            k_at.fail(f"sd {sd!r} is not > 0", desc)
        values = tuple(float(x) for x in rng.normal(mean, sd, MAX_DRAWS)[:draws])
    else:
        options = _values_of(k_at, fld)
        values = tuple(options[int(i)] for i in rng.integers(0, len(options), MAX_DRAWS)[:draws])
    return fld, values, True


def _read_axes(at: _At, draws_override: Optional[int]) -> tuple[Axis, ...]:
    if not isinstance(at.value, list) or not at.value:
        at.fail(f"expected a non-empty list, got {_kind(at.value)}", "a list of axes (mappings with 'field', or 'zip')")
    axes = []
    seen: dict[str, int] = {}
    for item in at.items():
        if isinstance(item.value, dict) and "zip" in item.value:
            zf = _Fields(item, ("zip",), desc="a mapping with only 'zip', a list of axes")
            z_at = zf.sub("zip")
            if not isinstance(z_at.value, list) or not z_at.value:
                z_at.fail(f"expected a non-empty list, got {_kind(z_at.value)}", "a list of axes paired value by value")
            parts = [(sub, *_read_axis(sub, draws_override)) for sub in z_at.items()]
            lengths = {len(v) for _, _, v, _ in parts}
            if len(lengths) > 1:
                z_at.fail(f"the paired axes have {', '.join(str(len(v)) for _, _, v, _ in parts)} values",
                          "axes of one length")
            fields = tuple(p[1] for p in parts)
            points = tuple(zip(*(p[2] for p in parts)))
            axes.append(Axis(fields, points, tuple(p[0].line for p in parts),
                             tuple(p[0].field for p in parts), tuple(p[3] for p in parts)))
        else:
            fld, values, rnd = _read_axis(item, draws_override)
            axes.append(Axis((fld,), tuple((v,) for v in values), (item.line,), (item.field,), (rnd,)))
        for fld, line in zip(axes[-1].fields, axes[-1].lines):
            if fld in seen:
                _At(at.ctx, axes[-1].labels[axes[-1].fields.index(fld)], line, None).fail(
                    f"field {fld} is varied twice (first at line {seen[fld]})", "each field on one axis")
            seen[fld] = line
    return tuple(axes)


def _read_report(at: _At, axes: Sequence[Axis]) -> ReportSpec:
    f = _Fields(at, ("group_by", "figures", "tolerance"))
    varied = [fl for a in axes for fl in a.fields]
    default_group = next((fl for a in axes for fl, rnd in zip(a.fields, a.random)
                          if not rnd and all(isinstance(p[a.fields.index(fl)], str) for p in a.points)), None)
    group = f.get("group_by", _Choice(varied, "varied field"), default_group) if varied else None
    figures = ("last_percent", "worst_closure_gap_mm")
    if f.has("figures"):
        fig_at = f.sub("figures")
        if not isinstance(fig_at.value, list) or not fig_at.value:
            fig_at.fail(f"expected a non-empty list, got {_kind(fig_at.value)}", ", ".join(RUN_FIGURES))
        figures = tuple(_Choice(tuple(RUN_FIGURES), "figure").read(x) for x in fig_at.items())
    tolerance: dict[str, float] = {}
    if f.has("tolerance") and f.sub("tolerance").value is not None:
        t_at = f.sub("tolerance")
        tf = _Fields(t_at, tuple(RUN_FIGURES), desc=f"a mapping from figure ({', '.join(RUN_FIGURES)}) to its bound")
        for name in t_at.value:
            tolerance[name] = tf.get(name, _Num(0))
    return ReportSpec(group, figures, tolerance)


def _base_tree(base: Scenario) -> dict:
    """The base scenario's tree, its robot written in (a worker then needs no files)."""
    tree = plain(_parse_yaml(base.text, str(base.path)))
    robot = tree.get("robot")
    if isinstance(robot, str):
        p = _robot_path(robot, base.path.parent)
        robot_tree = plain(_parse_yaml(_read_source(p, str(p)), str(p)))
        robot_tree.setdefault("name", p.stem)
        tree["robot"] = robot_tree
    tree["name"] = base.name
    return tree


def load_sweep(path: str | Path, draws: Optional[int] = None) -> Sweep:
    """Read a sweep file and generate its runs, each validated as a scenario (ScenarioError,
    one line, at the sweep file's line of the value that made it invalid). `draws` caps every
    random axis at its first `draws` values."""
    path = Path(path)
    file = str(path)
    root = _parse_yaml(_read_source(path, file), file)
    ctx = _Ctx(file, {})
    top_keys = ("name", "description", "scenario", "set", "combine", "axes", "report")
    if root is None:
        _At(ctx, "", 1, None).fail("the file is empty", f"a mapping with keys {', '.join(top_keys)}")
    top = _At(ctx, "", root.line if isinstance(root, _Map) else 1, root)
    f = _Fields(top, top_keys)
    name = f.get("name", _Str(r"[A-Za-z0-9][A-Za-z0-9._-]*", "letters, digits, '.', '_', '-' (it names the output folder)"),
                 path.stem)
    f.get("description", _Str(), "")
    rel = f.get("scenario", _Str(r".+", "the base scenario's path, relative to the sweep file"))
    scenario_path = path.parent / rel
    base = load_scenario(scenario_path)        # its own errors, at its own lines
    tree = _base_tree(base)
    locations: dict[str, int] = {}
    fixed: list[tuple[str, Any]] = []
    if f.has("set") and f.sub("set").value is not None:
        s_at = f.sub("set")
        if not isinstance(s_at.value, dict):
            s_at.fail(f"expected a mapping, got {_kind(s_at.value)}", "a mapping from dotted field to value")
        for key in s_at.value:
            k_at = s_at.key(str(key))
            if not isinstance(key, str) or not _DOTTED.fullmatch(key):
                k_at.fail(f"{key!r} is not a dotted field name", DOTTED_DESC)
            fixed.append((key, plain(k_at.value)))
            locations[key] = k_at.line
    combine = f.get("combine", _Choice(COMBINE, "combination"), "grid")
    if not f.has("axes"):
        f.missing("axes", "a list of axes (mappings with 'field', or 'zip')")
    axes_at = f.sub("axes")
    axes = _read_axes(axes_at, draws)
    for a in axes:
        for fld, line in zip(a.fields, a.lines):
            if fld in locations:
                _At(ctx, a.labels[a.fields.index(fld)], line, None).fail(
                    f"field {fld} is also under 'set' (line {locations[fld]})", "each field in one place")
            locations[fld] = line
    if combine == "zip" and len({len(a.points) for a in axes}) > 1:
        axes_at.fail(f"combine: zip pairs axes of {', '.join(str(len(a.points)) for a in axes)} values",
                     "axes of one length, or combine: grid")
    count = math.prod(len(a.points) for a in axes) if combine == "grid" else len(axes[0].points)
    if count > MAX_RUNS:
        axes_at.fail(f"{count} runs, more than {MAX_RUNS}", f"at most {MAX_RUNS} runs")
    report = _read_report(f.sub("report") if f.has("report") and f.sub("report").value is not None
                          else _At(ctx, "report", top.line, _empty_map(top.line)), axes)
    sweep = Sweep(name, path, scenario_path, base, combine, tuple(fixed), axes, (), report, locations)
    runs = tuple(_runs(sweep, tree, ctx))
    return Sweep(name, path, scenario_path, base, combine, tuple(fixed), axes, runs, report, locations,
                 _fixed_tree(sweep, tree, ctx))


def _empty_map(line: int) -> _Map:
    m = _Map()
    m.line, m.key_lines, m.duplicates = line, {}, []
    return m


def combinations(sweep: Sweep) -> list[tuple[tuple[str, Any], ...]]:
    """Each run's overrides, in the sweep's order: the grid with the first axis outermost, or
    the axes zipped."""
    if sweep.combine == "grid":
        combos = itertools.product(*(a.points for a in sweep.axes))
    else:
        combos = zip(*(a.points for a in sweep.axes))
    out = []
    for combo in combos:
        out.append(tuple((fld, v) for a, point in zip(sweep.axes, combo) for fld, v in zip(a.fields, point)))
    return out


def _runs(sweep: Sweep, tree: dict, ctx: _Ctx) -> list[RunSpec]:
    """The runs' scenario texts: the base dumped once with a marker where each varied field's
    value goes, then the values written in (dumping the whole tree per run is ~0.1 s)."""
    base_tree = _fixed_tree(sweep, tree, ctx)
    fields = sweep.fields
    marks = [f"SWEEPVALUE{k}X7Q" for k in range(len(fields))]
    template_tree = copy.deepcopy(base_tree)
    for fld, mark in zip(fields, marks):
        _set(template_tree, fld, mark, sweep, ctx)
    template = scenario_text(template_tree)
    pieces = re.split("(" + "|".join(marks) + ")", template)
    exact = all(template.count(m) == 1 for m in marks)
    slot = {m: k for k, m in enumerate(marks)}
    cache: dict[tuple, str] = {}
    runs = []
    for i, overrides in enumerate(combinations(sweep), start=1):
        if exact:
            values = [v for _, v in overrides]
            text = "".join(_yaml_value(values[slot[x]], cache) if x in slot else x for x in pieces)
        else:   # a marker the dump split or repeated: the whole tree, run by run
            text = scenario_text(_run_tree(sweep, base_tree, overrides, ctx))
        runs.append(RunSpec(i, overrides, text, run_identity(text)))
    if runs and plain(_parse_yaml(runs[0].text, "(generated)")) != _run_tree(sweep, base_tree, runs[0].overrides, ctx):
        raise AssertionError("a generated scenario does not read back as its tree")  # the dump's contract
    return runs


def _yaml_value(v: Any, cache: dict) -> str:
    """v as it stands after `key: ` in the dump (flow style for lists and mappings)."""
    key = (type(v).__name__, repr(v))
    if key not in cache:
        text = yaml.safe_dump(v, default_flow_style=True, width=10_000, allow_unicode=True)
        cache[key] = text[:-5] if text.endswith("\n...\n") else text.rstrip("\n")
    return cache[key]


def _fixed_tree(sweep: Sweep, tree: dict, ctx: _Ctx) -> dict:
    t = copy.deepcopy(tree)
    for fld, value in sweep.fixed:
        _set(t, fld, value, sweep, ctx)
    return t


def _run_tree(sweep: Sweep, base_tree: dict, overrides: Sequence[tuple[str, Any]], ctx: Optional[_Ctx] = None) -> dict:
    t = copy.deepcopy(base_tree)
    for fld, value in overrides:
        _set(t, fld, value, sweep, ctx or _Ctx(str(sweep.path), {}))
    return t


def located(value: Any) -> Any:
    """A plain tree as the scenario loader's located mappings and lists (no lines: a generated
    scenario's errors are placed at the sweep file's lines, see _blame)."""
    if isinstance(value, dict):
        m = _Map((k, located(v)) for k, v in value.items())
        m.line, m.key_lines, m.duplicates = 0, {}, []
        return m
    if isinstance(value, list):
        q = _Seq(located(v) for v in value)
        q.line, q.item_lines = 0, [0] * len(q)
        return q
    return value


def _set(tree: dict, fld: str, value: Any, sweep: Sweep, ctx: _Ctx) -> None:
    try:
        set_field(tree, fld, value)
    except _BadPath as e:
        raise ScenarioError(ctx.file, sweep.locations.get(fld), fld, f"cannot be set: {e}",
                            f"a field of {sweep.scenario_path.name} (docs/scenarios.md)") from None


# ----------------------------------------------------------------------------------------------
# Validation of the generated scenarios


def _blame(sweep: Sweep, run: RunSpec, err: ScenarioError) -> ScenarioError:
    """A generated scenario's error, at the sweep file's line of the value it is about (the
    nearest varied or set field), naming the run's overrides when it is their combination."""
    pairs = list(run.overrides) + list(sweep.fixed)
    fld = err.field
    hit = next((o for o in pairs if fld == o[0] or fld.startswith(o[0] + ".") or fld.startswith(o[0] + "[")), None)
    if hit is None:
        hit = next((o for o in pairs if o[0].startswith(fld + ".") or o[0].startswith(fld + "[")), None)
    shown = ", ".join(f"{k}={v!r}" for k, v in run.overrides)
    if hit is not None:
        return ScenarioError(str(sweep.path), sweep.locations.get(hit[0]), f"{fld} = {hit[1]!r} (run {run.index}: {shown})",
                             err.what, err.allowed)
    line = sweep.locations.get(run.overrides[0][0]) if run.overrides else None
    return ScenarioError(str(sweep.path), line, f"{fld} (run {run.index}: {shown})", err.what, err.allowed)


def run_scenario(sweep_or_path: Sweep | str | Path, run: RunSpec) -> Scenario:
    """The run's scenario, loaded from its text (named by the base scenario's path)."""
    path = sweep_or_path.scenario_path if isinstance(sweep_or_path, Sweep) else Path(sweep_or_path)
    return load_scenario(path, run.text)


def validate_runs(sweep: Sweep) -> list[Scenario]:
    """Every run's scenario, validated as a scenario file is (from its tree: the text it is
    dumped to reads back as that tree); the first problem raises, at the sweep file's line
    (see _blame)."""
    out = []
    for run in sweep.runs:
        try:
            root = located(_run_tree(sweep, sweep.tree, run.overrides))
            out.append(load_scenario(sweep.scenario_path, run.text, root))
        except ScenarioError as e:
            raise _blame(sweep, run, e) from None
    return out


def preflight_sample(sweep: Sweep, cap: int = 32) -> list[RunSpec]:
    """The runs the pre-run check (preflight: reference over the whole path, FMU parameters,
    both FMUs initialised, ~0.5 s a run) is made on: runs that together take every listed value
    of every axis and each drawn field's smallest and largest value, at most `cap`, in the
    sweep's order. (Every run's scenario is validated as a file is; this adds the checks that
    build the reference and the FMUs.)"""
    runs = list(sweep.runs)
    wanted: set[tuple[str, Any]] = set()
    for a in sweep.axes:
        for j, (fld, rnd) in enumerate(zip(a.fields, a.random)):
            values = [p[j] for p in a.points]
            if rnd and all(isinstance(v, (int, float)) for v in values):
                wanted |= {(fld, _key(min(values))), (fld, _key(max(values)))}
            else:
                wanted |= {(fld, _key(v)) for v in values}
    chosen: list[RunSpec] = []
    for run in runs:
        have = {(fld, _key(v)) for fld, v in run.overrides}
        if have & wanted:
            chosen.append(run)
            wanted -= have
        if not wanted or len(chosen) >= cap:
            break
    return chosen


def _key(v: Any) -> Any:
    return repr(v)


def preflight(sweep: Sweep, scenarios: Sequence[Scenario], runs: Sequence[RunSpec],
              progress: Callable[[int, int], None] | None = None) -> None:
    """check_runnable on `runs` (their scenarios from `scenarios`, in sweep order); raises the
    first ScenarioError at the sweep file's line, or BuildError."""
    from ..preflight import check_runnable
    for k, run in enumerate(runs, start=1):
        try:
            check_runnable(scenarios[run.index - 1])
        except ScenarioError as e:
            raise _blame(sweep, run, e) from None
        if progress is not None:
            progress(k, len(runs))
