"""A corpus of malformed scenario files: every kind of mistake a user's own file can have.

``write_corpus(folder)`` writes them (plus a named pipe, a directory and links to devices) and
returns one :class:`Case` per file. Each must be refused by both `cycle-runner run` and
`cycle-runner validate` with exactly one stderr line matching :data:`ERROR_LINE`, exit 2.
``mutations(folder, n)`` adds random mutations of the shipped scenarios (hypothesis, fixed seed);
those may also be valid, and are then checked to pass both ways alike.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
CLOSED = (SCENARIOS / "closed_curve.yaml").read_text()
TWO_LINK = (SCENARIOS / "two_link.yaml").read_text()

# error: FILE:LINE: FIELD: what; allowed: ...   or, where no line exists, error: FILE: (kind): ...
ERROR_LINE = re.compile(r"error: (?P<file>.+?)(?::(?P<line>\d+))?: (?P<field>\S[^:]*?): .+; allowed: .+")


@dataclass(frozen=True)
class Case:
    name: str
    kind: str              # syntax, types, encodings, nesting, huge numbers, absurd physics, ...
    path: Path
    field: str = ""        # the field the error must name ("" = not checked)


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _closed(old: str, new: str) -> str:
    return _sub(CLOSED, old, new)


def _two(old: str, new: str) -> str:
    return _sub(TWO_LINK, old, new)


def _text_cases() -> list[tuple[str, str, bytes | str, str]]:
    """(name, kind, content, field)."""
    deep_list = "name: x\nrobot: " + "[" * 10000 + "]" * 10000 + "\n"
    deep_map = "name: x\nrobot: " + "{a: " * 10000 + "1" + "}" * 10000 + "\n"
    cases: list[tuple[str, str, bytes | str, str]] = [
        # --- syntax
        ("unclosed_bracket", "syntax", _closed("semi_axes: [0.05, 0.04]", "semi_axes: [0.05, 0.04"), "(yaml)"),
        ("extra_bracket", "syntax", _closed("semi_axes: [0.05, 0.04]", "semi_axes: [0.05, 0.04]]"), "(yaml)"),
        ("bad_indent", "syntax", _closed("  shape: ellipse", "    shape: ellipse\n  bad"), "(yaml)"),
        ("tab_indent", "syntax", _closed("  shape: ellipse", "\tshape: ellipse"), "(yaml)"),
        ("unclosed_quote", "syntax", _closed("name: closed_curve", 'name: "closed_curve'), "(yaml)"),
        ("undefined_alias", "syntax", _closed("  seed: 1", "  seed: *nothing"), "(yaml)"),
        ("python_tag", "syntax", _closed("  seed: 1", "  seed: !!python/object:os.system 1"), "(yaml)"),
        ("duplicate_key", "syntax", _closed("  seed: 1", "  seed: 1\n  seed: 2"), "uncertainty.seed"),
        ("list_key", "syntax", _closed("  seed: 1", "  ? [1, 2]\n  : 3"), "(yaml)"),
        ("top_level_list", "syntax", "- 1\n- 2\n", "(top level)"),
        ("top_level_scalar", "syntax", "just a string\n", "(top level)"),
        ("empty", "syntax", "", "(top level)"),
        ("only_comments", "syntax", "# nothing here\n", "(top level)"),
        ("two_documents", "syntax", CLOSED + "---\nname: other\n", "(yaml)"),
        ("unknown_top_key", "syntax", _closed("name: closed_curve", "name: closed_curve\nrobots: x"), "robots"),
        ("missing_trajectory", "syntax", "name: x\nrobot: paper_4dof\n", "trajectory"),
        ("missing_robot", "syntax", "name: x\n", "robot"),
        ("unknown_shape", "syntax", _closed("shape: ellipse", "shape: elipse"), "trajectory.shape"),
        ("unknown_law", "syntax", _closed("  law: fastsmc", "  law: fast_smc"), "controller.law"),
        ("unknown_gain", "syntax", _closed("      lambda: 20.0", "      lamda: 20.0"),
         "controller.gains_by_law.fastsmc.lamda"),
        ("bad_name", "syntax", _closed("name: closed_curve", "name: ../../etc"), "name"),
        # --- types
        ("mass_string", "types", _two("- {mass: 1.0,", "- {mass: heavy,"), "robot.links[1].mass"),
        ("mass_list", "types", _two("- {mass: 1.0,", "- {mass: [1],"), "robot.links[1].mass"),
        ("iterations_float", "types", _closed("  iterations: 10", "  iterations: 2.5"), "cycle.iterations"),
        ("iterations_string", "types", _closed("  iterations: 10", "  iterations: ten"), "cycle.iterations"),
        ("iterations_bool", "types", _closed("  iterations: 10", "  iterations: true"), "cycle.iterations"),
        ("step_null", "types", _closed("  step: 0.001", "  step: null"), "cosim.step"),
        ("step_mapping", "types", _closed("  step: 0.001", "  step: {a: 1}"), "cosim.step"),
        ("learning_number", "types", _closed("  learning: online", "  learning: 3"), "cycle.learning"),
        ("center_scalar", "types", _closed("center: [0.20, 0.0, 0.12]", "center: 0.2"), "trajectory.center"),
        ("center_short", "types", _closed("center: [0.20, 0.0, 0.12]", "center: [0.2, 0.0]"), "trajectory.center"),
        ("dh_row_short", "types", _two("    - [1.0, 0.0, 0.0, 0.0]", "    - [1.0, 0.0, 0.0]"), "robot.dh[1]"),
        ("robot_number", "types", _closed("robot: paper_4dof", "robot: 42"), "robot"),
        ("enabled_string", "types", _closed("  enabled: true", "  enabled: maybe"), "logging.enabled"),
        ("gain_nan", "types", _closed("      lambda: 20.0", "      lambda: .nan"),
         "controller.gains_by_law.fastsmc.lambda"),
        ("gain_inf", "types", _closed("      lambda: 20.0", "      lambda: .inf"),
         "controller.gains_by_law.fastsmc.lambda"),
        ("expression_attribute", "types", _closed("tool_pitch: -pi/2", "tool_pitch: (1).__class__"),
         "trajectory.tool_pitch"),
        ("expression_import", "types", _closed("tool_pitch: -pi/2", "tool_pitch: __import__('os')"),
         "trajectory.tool_pitch"),
        ("expression_caret", "types", _closed("tool_pitch: -pi/2", "tool_pitch: 2^3"), "trajectory.tool_pitch"),
        ("joint_expr_bad", "types", _two('"cos(0.5*t)"', '"cos(0.5*t"'), "trajectory.q[1]"),
        ("joint_expr_name", "types", _two('"cos(0.5*t)"', '"cos(0.5*x)"'), "trajectory.q[1]"),
        ("joint_expr_lambda", "types", _two('"cos(0.5*t)"', '"(lambda: 1)()"'), "trajectory.q[1]"),
        # --- encodings
        ("utf16", "encodings", CLOSED.encode("utf-16"), "(file)"),
        ("utf16_le_nobom", "encodings", CLOSED.encode("utf-16-le"), "(file)"),
        ("latin1_byte", "encodings", _closed("description: >-", "description: caf\xe9 >-").encode("latin-1"), "(file)"),
        ("binary_junk", "encodings", bytes(range(256)) * 8, "(file)"),
        ("nul_bytes", "encodings", CLOSED.replace("name:", "na\x00me:").encode(), "(file)"),
        ("control_chars", "encodings", _closed("name: closed_curve", "name: a\x07b"), "(yaml)"),
        ("utf32", "encodings", CLOSED.encode("utf-32"), "(file)"),
        ("gzip_magic", "encodings", b"\x1f\x8b\x08\x00" + bytes(200), "(file)"),
        # --- nesting
        ("nested_lists_10000", "nesting", deep_list, "(yaml)"),
        ("nested_maps_10000", "nesting", deep_map, "(yaml)"),
        ("nested_lists_500", "nesting", "name: x\nrobot: " + "[" * 500 + "]" * 500 + "\n", ""),
        ("nested_block_1400", "nesting", "name: x\nrobot:\n" + "".join(" " * k + "a:\n" for k in range(1, 1400)),
         "(yaml)"),
        ("nested_value", "nesting", _closed("  seed: 1", "  seed: [[[[[[1]]]]]]"), "uncertainty.seed"),
        ("deep_expression", "nesting", _closed("tool_pitch: -pi/2", "tool_pitch: " + "sin(" * 60 + "1" + ")" * 60),
         "trajectory.tool_pitch"),
        ("alias_bomb", "nesting", "a: &a [1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
                                  "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
                                  "e: [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n", "a"),
        # --- huge numbers
        ("int_5000_digits", "huge numbers", _closed("  seed: 1", "  seed: " + "9" * 5000), "(yaml)"),
        ("int_400_digits_mass", "huge numbers", _two("- {mass: 1.0,", "- {mass: " + "9" * 400 + ","),
         "robot.links[1].mass"),
        ("int_30_digits_iterations", "huge numbers", _closed("  iterations: 10", "  iterations: " + "9" * 30),
         "cycle.iterations"),
        ("float_overflow", "huge numbers", _closed("      lambda: 20.0", "      lambda: 1e999"),
         "controller.gains_by_law.fastsmc.lambda"),
        ("power_tower_pitch", "huge numbers", _closed("tool_pitch: -pi/2", 'tool_pitch: "9**9**9"'),
         "trajectory.tool_pitch"),
        ("power_tower_joint", "huge numbers", _two('"cos(0.5*t)"', '"9**9**9*t"'), "trajectory.q[1]"),
        ("expression_overflow", "huge numbers", _closed("      lambda: 20.0", "      lambda: 1e308*10"),
         "controller.gains_by_law.fastsmc.lambda"),
        ("expression_long", "huge numbers", _closed("      lambda: 20.0", "      lambda: " + "+".join(["1"] * 400)),
         "controller.gains_by_law.fastsmc.lambda"),
        ("hold_1e7", "huge numbers", _closed("  hold: 2.0", "  hold: 1e7"), "cosim.hold"),
        ("duration_1e7", "huge numbers", _closed("  duration: 8.0", "  duration: 1e7"), "trajectory.duration"),
        ("mpc_horizon_1e9", "huge numbers", _closed("    horizon: 1000\n", "    horizon: 1000000000\n"),
         "controller.mpc.horizon"),
        ("iterations_1e9", "huge numbers", _closed("  iterations: 10", "  iterations: 1000000000"), "cycle.iterations"),
        ("iterations_time", "huge numbers", _two("  iterations: 1", "  iterations: 6000"), "cycle.iterations"),
        ("tiny_step", "huge numbers", _closed("  step: 0.001", "  step: 1.0e-6"), ""),
        ("waypoints_many", "huge numbers", _closed(
            "  shape: ellipse\n  plane: xy\n  center: [0.20, 0.0, 0.12]\n  semi_axes: [0.05, 0.04]\n"
            "  start: [0.15, 0.0, 0.12]\n  direction: ccw\n",
            "  shape: spline\n  waypoints: [" + ", ".join(f"[0.2, {k * 1e-4:.4f}, 0.12]" for k in range(1500)) + "]\n"),
         "trajectory.waypoints"),
        # --- absurd physics
        ("mass_1e9", "absurd physics", _two("- {mass: 1.0,", "- {mass: 1.0e9,"), "robot.links[1].mass"),
        ("encoder_1", "absurd physics", _closed("  encoder_counts: 0", "  encoder_counts: 1"),
         "disturbances.encoder_counts"),
        ("ellipse_1e-12", "absurd physics", _closed("semi_axes: [0.05, 0.04]", "semi_axes: [1.0e-12, 1.0e-12]"),
         "trajectory.semi_axes"),
        ("torque_noise_1e6", "absurd physics", _closed("  torque_noise: 0.0", "  torque_noise: 1.0e6"),
         "disturbances.torque_noise"),
        ("noise_seed_3e9", "absurd physics", _closed("  torque_noise: 0.0", "  torque_noise: 0.0\n  noise_seed: 3000000000"),
         "disturbances.noise_seed"),
        ("noise_seed_3e9_float", "absurd physics", _closed("  torque_noise: 0.0", "  torque_noise: 0.0\n  noise_seed: 3e9"),
         "disturbances.noise_seed"),
        ("noise_seed_near_max", "absurd physics", _closed("  torque_noise: 0.0", "  torque_noise: 0.0\n  noise_seed: 2147483647"),
         "disturbances.noise_seed"),
        ("L_min_5", "absurd physics", _closed("      lambda: 20.0", "      lambda: 20.0\n      L_min: 5.0"),
         "controller.gains_by_law.fastsmc"),
        ("mu_beta0", "absurd physics", _closed("      lambda: 20.0", "      lambda: 20.0\n      mu: 0.6"),
         "controller.gains_by_law.fastsmc.mu"),
        ("negative_mass", "absurd physics", _two("- {mass: 1.0,", "- {mass: -1.0,"), "robot.links[1].mass"),
        ("zero_step", "absurd physics", _closed("  step: 0.001", "  step: 0"), "cosim.step"),
        ("inertia_unphysical", "absurd physics", _two("inertia: [0, 1/12, 1/12, 0, 0, 0]}", "inertia: [1, 0, 5, 0, 0, 0]}"),
         "robot.links[1].inertia"),
        ("tau_max_zero", "absurd physics", _two("tau_max: [1.0e3, 1.0e3]", "tau_max: [0, 1.0e3]"), "robot.tau_max"),
        ("contact_huge", "absurd physics", _closed("    magnitude: 20.0", "    magnitude: 1.0e9"),
         "disturbances.contact.magnitude"),
        ("sensor_noise_huge", "absurd physics", _closed("  iterations: 10", "  iterations: 10\n  tool_sensor_noise: 5"),
         "cycle.tool_sensor_noise"),
        ("gravity_inf", "absurd physics", _two("gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, -1e999, 0.0]"),
         "robot.gravity[2]"),
        # --- unreachable curves
        ("center_far", "unreachable curves", _closed("center: [0.20, 0.0, 0.12]", "center: [5.0, 0.0, 0.12]")
         .replace("start: [0.15, 0.0, 0.12]", "start: [4.95, 0.0, 0.12]"), "trajectory"),
        ("ellipse_too_big", "unreachable curves", _closed("semi_axes: [0.05, 0.04]", "semi_axes: [0.5, 0.4]")
         .replace("start: [0.15, 0.0, 0.12]", "start: [-0.3, 0.0, 0.12]"), "trajectory"),
        ("too_high", "unreachable curves", CLOSED.replace("0.12]", "2.0]"), "trajectory"),
        ("start_off_curve", "unreachable curves", _closed("start: [0.15, 0.0, 0.12]", "start: [0.16, 0.0, 0.12]"),
         "trajectory.start"),
        ("pitch_impossible", "unreachable curves", _closed("tool_pitch: -pi/2", "tool_pitch: pi/2"), "trajectory"),
        ("joint_not_derivative", "unreachable curves", _two('"-0.5*sin(0.5*t)"', '"0.5*sin(0.5*t)"'),
         "trajectory.dq[1]"),
        ("joint_not_finite", "unreachable curves", _two('"cos(0.5*t)"', '"log(t-1)"'), "trajectory.q[1]"),
        ("rect_corner", "unreachable curves", _closed(
            "  shape: ellipse\n  plane: xy\n  center: [0.20, 0.0, 0.12]\n  semi_axes: [0.05, 0.04]\n"
            "  start: [0.15, 0.0, 0.12]\n",
            "  shape: rounded_rectangle\n  plane: xy\n  center: [0.20, 0.0, 0.12]\n  size: [0.1, 0.08]\n"
            "  corner_radius: 0.2\n"), "trajectory.corner_radius"),
        ("spline_repeat", "unreachable curves", _closed(
            "  shape: ellipse\n  plane: xy\n  center: [0.20, 0.0, 0.12]\n  semi_axes: [0.05, 0.04]\n"
            "  start: [0.15, 0.0, 0.12]\n  direction: ccw\n",
            "  shape: spline\n  waypoints: [[0.2, 0, 0.12], [0.2, 0, 0.12], [0.25, 0.05, 0.12]]\n"),
         "trajectory.waypoints[2]"),
        # --- special files named from the scenario
        ("robot_dev_zero", "special files", _closed("robot: paper_4dof", "robot: /dev/zero"), "robot"),
        ("robot_dev_null", "special files", _closed("robot: paper_4dof", "robot: /dev/null"), "robot"),
        ("robot_missing", "special files", _closed("robot: paper_4dof", "robot: no_such_robot.yaml"), "robot"),
        ("robot_directory", "special files", _closed("robot: paper_4dof", "robot: ."), "robot"),
        ("robot_fifo", "special files", _closed("robot: paper_4dof", "robot: pipe.fifo"), "robot"),
        ("robot_unknown_name", "special files", _closed("robot: paper_4dof", "robot: paper_5dof"), "robot"),
        ("robot_utf16", "special files", _closed("robot: paper_4dof", "robot: robot16.yaml"), "robot"),
        ("too_big", "special files", CLOSED + "#" * 1_100_000 + "\n", "(file)"),
    ]
    return cases


def write_corpus(folder: Path) -> list[Case]:
    """Write the malformed files into `folder`; returns them with the special paths."""
    folder.mkdir(parents=True, exist_ok=True)
    out: list[Case] = []
    for name, kind, content, field in _text_cases():
        p = folder / f"{name}.yaml"
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        out.append(Case(name, kind, p, field))
    # The absurd stiffness lives in its own robot file, named from a scenario.
    (folder / "stiff_robot.yaml").write_text(_stiff_robot())
    stiff = folder / "stiffness_1e-9.yaml"
    stiff.write_text(_closed("robot: paper_4dof", "robot: stiff_robot.yaml"))
    out.append(Case("stiffness_1e-9", "absurd physics", stiff, "robot.stiffness[1]"))
    (folder / "robot16.yaml").write_bytes(SCENARIOS.joinpath("robots", "paper_4dof.yaml").read_text().encode("utf-16"))
    fifo = folder / "pipe.fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    (folder / "a_directory.yaml").mkdir(exist_ok=True)
    zero = folder / "zero.yaml"
    if not zero.is_symlink():
        zero.symlink_to("/dev/zero")
    out += [
        Case("scenario_dev_zero", "special files", Path("/dev/zero"), "(file)"),
        Case("scenario_zero_link", "special files", zero, "(file)"),
        Case("scenario_fifo", "special files", fifo, "(file)"),
        Case("scenario_directory", "special files", folder / "a_directory.yaml", "(file)"),
        Case("scenario_missing", "special files", folder / "does_not_exist.yaml", "(file)"),
    ]
    return out


def _stiff_robot() -> str:
    text = SCENARIOS.joinpath("robots", "paper_4dof.yaml").read_text()
    m = re.search(r"^stiffness: \[([^,\]]+)", text, re.M)
    assert m, "paper_4dof.yaml has a stiffness row"
    return text[:m.start(1)] + "1.0e-9" + text[m.end(1):]


# ----------------------------------------------------------------------------------------------
# Random mutations of the shipped scenarios

JUNK = ("-1", "0", "1e400", "-1e-300", ".nan", "[]", "{}", "''", "~", "true", "'x'", "9**9**9",
        "[1, [2, [3]]]", "1/0", "pi**pi**pi", "2147483648", "99999999999999999999", "[0.1, 0.2]",
        "{a: 1}", "!!binary aGVsbG8=", "&x 1", "*x", "- 1", ": :", "'\\u0000'", "1e-12", "1e12")
SHIPPED = ("closed_curve.yaml", "two_link.yaml", "rounded_rectangle.yaml", "figure_eight.yaml")


def mutate(text: str, how: int, where: int, junk: str) -> str:
    """One mutation of a scenario's text: `how` picks the kind, `where` the line."""
    rows = text.splitlines()
    k = where % len(rows)
    row = rows[k]
    kind = how % 7
    if kind == 0 and ":" in row:                       # a value replaced by junk
        key = row.split(":", 1)[0]
        rows[k] = f"{key}: {junk}"
    elif kind == 1:                                    # a line deleted
        del rows[k]
    elif kind == 2:                                    # a line repeated
        rows.insert(k, row)
    elif kind == 3:                                    # junk typed into a line
        cut = len(row) // 2
        rows[k] = row[:cut] + junk + row[cut:]
    elif kind == 4:                                    # the file cut short
        rows = rows[:k]
    elif kind == 5:                                    # two lines swapped
        j = (k * 7 + 3) % len(rows)
        rows[k], rows[j] = rows[j], rows[k]
    else:                                              # indentation changed
        rows[k] = "   " + row
    return "\n".join(rows) + "\n"


def _address_space() -> int:
    """This process's virtual memory size, bytes (Linux)."""
    for row in Path("/proc/self/status").read_text().splitlines():
        if row.startswith("VmSize:"):
            return int(row.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")


def _run_corpus(folder: Path, n_mutations: int, memory_mb: int = 300, seconds: float = 5.0) -> dict:
    """Call main() in this process for every case (validate and run) and n_mutations mutations,
    each call under a `seconds` alarm, all of them within `memory_mb` of address space beyond
    what the process holds once numpy, scipy, fmpy and both FMUs are loaded (RLIMIT_AS: a case
    that tries to allocate more fails with MemoryError, reported as a failure). Returns the
    failures and counts as a dict (printed as JSON)."""
    import contextlib
    import io
    import resource
    import signal

    from cycle_runner import cli

    class Timeout(Exception):
        pass

    def on_alarm(signum, frame):
        raise Timeout()

    signal.signal(signal.SIGALRM, on_alarm)

    def call(argv: list[str]) -> tuple[object, list[str], str]:
        err, out = io.StringIO(), io.StringIO()
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                if argv[0] == "run-check":    # run's refusal without running: main's check
                    cli._LOADED.clear()
                    rc = cli._refuse_run(cli._run_parser().parse_args(argv[1:]))
                else:
                    rc = cli.main(argv)
        except Timeout:
            rc = f"timeout ({seconds:g} s)"
        except BaseException as e:  # a traceback would have escaped main
            rc = f"{type(e).__name__}: {e}"[:300]
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        return rc, err.getvalue().splitlines(), out.getvalue()

    def refused_in_one_line(rc, lines) -> bool:
        return rc == 2 and len(lines) == 1 and ERROR_LINE.fullmatch(lines[0]) is not None

    cases = write_corpus(folder)
    failures: list[str] = []
    # Load everything once (imports, FMU builds, fmpy's validation) before the limits apply.
    signal.signal(signal.SIGALRM, signal.SIG_IGN)
    with contextlib.redirect_stdout(io.StringIO()):
        cli.main(["validate", str(SCENARIOS / "two_link.yaml"), str(SCENARIOS / "closed_curve.yaml")])
    signal.signal(signal.SIGALRM, on_alarm)
    from hypothesis import HealthCheck, given, settings, strategies as st
    budget = _address_space() + memory_mb * 2 ** 20
    resource.setrlimit(resource.RLIMIT_AS, (budget, resource.getrlimit(resource.RLIMIT_AS)[1]))
    for case in cases:
        lines_of = {}
        for argv in (["validate", str(case.path)], [str(case.path), "--no-log"]):
            rc, lines, _ = call(argv)
            lines_of[argv[0]] = lines
            if not refused_in_one_line(rc, lines):
                failures.append(f"{case.name} {argv[0]}: exit {rc}, stderr {lines[:3]}")
            elif case.field and f": {case.field}: " not in lines[0] and f": {case.field}" not in lines[0]:
                failures.append(f"{case.name} {argv[0]}: expected field {case.field}, got {lines[0]}")
        if lines_of[str(case.path)] != lines_of["validate"]:
            failures.append(f"{case.name}: run says {lines_of[str(case.path)]}, validate {lines_of['validate']}")

    # Mutations: refused in one line by both, or passed by both.
    counts = {"refused": 0, "passed": 0}
    texts = [(name, (SCENARIOS / name).read_text()) for name in SHIPPED]
    mut_dir = folder / "mutations"
    mut_dir.mkdir(exist_ok=True)
    seen = iter(range(10 ** 9))

    @settings(max_examples=n_mutations, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(st.integers(0, len(texts) - 1), st.integers(0, 6), st.integers(0, 10 ** 6),
           st.sampled_from(JUNK))
    def one(which: int, how: int, where: int, junk: str) -> None:
        name, text = texts[which]
        p = mut_dir / f"m{next(seen):04d}-{name}"
        p.write_text(mutate(text, how, where, junk))
        rc_v, lines_v, _ = call(["validate", str(p)])
        rc_r, lines_r, _ = call(["run-check", str(p), "--no-log"])
        if rc_v == 0 and rc_r == 0:
            counts["passed"] += 1
            return
        counts["refused"] += 1
        if not (refused_in_one_line(rc_v, lines_v) and refused_in_one_line(rc_r, lines_r) and lines_v == lines_r):
            failures.append(f"mutation {p.name} (how {how % 7}, line {where}, {junk!r}): "
                            f"validate {rc_v} {lines_v[:2]}, run {rc_r} {lines_r[:2]}")

    one()
    usage = resource.getrusage(resource.RUSAGE_SELF)
    kinds: dict[str, int] = {}
    for c in cases:
        kinds[c.kind] = kinds.get(c.kind, 0) + 1
    return {"cases": len(cases), "kinds": kinds, "mutations": counts, "failures": failures,
            "max_rss_mb": usage.ru_maxrss / 1024}


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(_run_corpus(Path(sys.argv[1]), int(sys.argv[2]))))
