"""The paper's claims as data, and their verdicts on this implementation's runs.

Each `Claim` names where the paper makes it, says it in a line, and carries the rule that
decides it: a function of the `Evidence` (every run of the report) returning the verdict
"holds", "does not hold" or "not reproducible" with the number that decides it. Rules
compare the runner's own figures (cycle_runner.metrics) of the last cycle of each run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

from .runs import Run
from .sweep import Sweep

HOLDS, FAILS, NOT_REPRODUCIBLE = "holds", "does not hold", "not reproducible"
SLIDING = ("smc", "stsmc", "fastsmc")
COINCIDE = 0.5e-3           # m: start and end points "coincide" (the closure test of the project)
OBVIOUS = 0.01              # "no obvious error": tool max below 1 % of the path's size
CONVERGED = 1e-3            # rad: the 2-link settling threshold
LITTLE_DIFFERENCE = 0.25    # "little difference": within 25 %


@dataclass
class Evidence:
    """Everything the rules read: runs[(case, law)], the FASTSMC run without its fuzzy layer,
    the sweeps, and the instructions per control step by law (None: not measured)."""

    runs: dict[tuple[str, str], Run]
    laws: tuple[str, ...]
    no_fuzzy: Optional[Run] = None
    sweeps: dict[str, Sweep] = field(default_factory=dict)
    instructions: Optional[dict[str, float]] = None

    def run(self, case: str, law: str) -> Optional[Run]:
        return self.runs.get((case, law))

    def fig(self, case: str, law: str, name: str) -> float:
        """A figure of the run's last cycle (CycleFigures field), nan if the run has none
        or stopped early."""
        r = self.run(case, law)
        if r is None or r.last is None or r.error is not None:
            return math.nan
        return float(getattr(r.last, name))

    def joint(self, case: str, law: str, name: str) -> float:
        r = self.run(case, law)
        if r is None or r.joint is None or r.error is not None:
            return math.nan
        return float(getattr(r.joint, name))


@dataclass(frozen=True)
class Verdict:
    status: str
    number: str                 # the number that decides, with its unit


@dataclass(frozen=True)
class Claim:
    key: str
    where: str                  # section, figure or table of the paper
    text: str                   # the claim, in a line
    rule: str                   # what decides it here
    decide: Callable[[Evidence], Verdict]


def _g(x: float, unit: str = "") -> str:
    if x != x:
        return "n/a"
    if math.isinf(x):
        return "never" if unit == "s" else "inf"
    return f"{x:.4g}{(' ' + unit) if unit else ''}"


def _cmp(ok: Optional[bool], number: str) -> Verdict:
    if ok is None:
        return Verdict(NOT_REPRODUCIBLE, number)
    return Verdict(HOLDS if ok else FAILS, number)


def _finite(*xs: float) -> bool:
    return all(x == x for x in xs)


# ----------------------------------------------------------------------------- rules

def _settle(ev: Evidence, law: str) -> float:
    return ev.joint("two_link", law, "settling_time")


def _steady(ev: Evidence, law: str) -> float:
    return ev.joint("two_link", law, "steady_rms_error")


def fastest(ev: Evidence) -> Verdict:
    f, s, st = (_settle(ev, l) for l in ("fastsmc", "smc", "stsmc"))
    n = f"settling FASTSMC {_g(f, 's')}, SMC {_g(s, 's')}, STSMC {_g(st, 's')}"
    return _cmp(f < min(s, st) if _finite(f, s, st) else None, n)


def smc_slowest(ev: Evidence) -> Verdict:
    f, s, st = (_settle(ev, l) for l in ("fastsmc", "smc", "stsmc"))
    n = f"settling SMC {_g(s, 's')}, STSMC {_g(st, 's')}, FASTSMC {_g(f, 's')}"
    return _cmp(s > max(f, st) if _finite(f, s, st) else None, n)


def smc_errors_after(ev: Evidence) -> Verdict:
    s, f, st = (_steady(ev, l) for l in ("smc", "fastsmc", "stsmc"))
    n = f"RMS after 5 s: SMC {_g(s, 'rad')}, STSMC {_g(st, 'rad')}, FASTSMC {_g(f, 'rad')}"
    return _cmp(s > max(f, st) if _finite(f, s, st) else None, n)


def stsmc_excellent(ev: Evidence) -> Verdict:
    st = _steady(ev, "stsmc")
    return _cmp(st < CONVERGED if _finite(st) else None,
                f"STSMC RMS after 5 s {_g(st, 'rad')} (< {CONVERGED:g} rad)")


def stsmc_slower(ev: Evidence) -> Verdict:
    f, st = _settle(ev, "fastsmc"), _settle(ev, "stsmc")
    return _cmp(st > f if _finite(f, st) else None, f"settling STSMC {_g(st, 's')}, FASTSMC {_g(f, 's')}")


def fastsmc_stable(ev: Evidence) -> Verdict:
    f, s, st = (_steady(ev, l) for l in ("fastsmc", "smc", "stsmc"))
    n = f"RMS after 5 s: FASTSMC {_g(f, 'rad')}, SMC {_g(s, 'rad')}, STSMC {_g(st, 'rad')}"
    return _cmp(f <= min(s, st) if _finite(f, s, st) else None, n)


def less_chattering(ev: Evidence) -> Verdict:
    f = ev.joint("two_link", "fastsmc", "steady_torque_variation")
    st = ev.joint("two_link", "stsmc", "steady_torque_variation")
    return _cmp(f < st if _finite(f, st) else None,
                f"torque variation after 5 s: FASTSMC {_g(f, 'N m/s')}, STSMC {_g(st, 'N m/s')}")


def finite_time(ev: Evidence) -> Verdict:
    """Finite-time convergence shortens each decade of the error; exponential convergence
    (eqs. 23-24) spends the same time on each. Decided on FASTSMC's 2-link error: the time
    from 1e-3 to 1e-4 rad against the time from 1e-2 to 1e-3 rad."""
    from ..metrics import settling_time
    r = ev.run("two_link", "fastsmc")
    if r is None or r.error is not None or len(r.t) == 0:
        return Verdict(NOT_REPRODUCIBLE, "no run")
    e = r.q - r.q_ref
    t = [settling_time(r.t, e, th) for th in (1e-2, 1e-3, 1e-4)]
    if not all(math.isfinite(x) for x in t):
        return Verdict(NOT_REPRODUCIBLE, f"the error does not reach 1e-4 rad (settles to 1e-2, 1e-3, "
                                         f"1e-4 rad at {', '.join(_g(x, 's') for x in t)})")
    a, b = t[1] - t[0], t[2] - t[1]
    return _cmp(b < 0.5 * a, f"1e-2 -> 1e-3 rad in {_g(a, 's')}, 1e-3 -> 1e-4 rad in {_g(b, 's')}")


def no_reaching_phase(ev: Evidence) -> Verdict:
    r = ev.run("two_link", "fastsmc")
    if r is None or r.joint is None:
        return Verdict(NOT_REPRODUCIBLE, "no run")
    # theta(0) != 0 (the arm starts off the reference) yet sigma(0) = 0: read from the FMU.
    s0 = getattr(r, "sigma0", math.nan)
    return _cmp(abs(s0) < 1e-12 if _finite(s0) else None, f"|sigma(0)| = {_g(abs(s0))}")


def table3_omega0(ev: Evidence) -> Verdict:
    sw = ev.sweeps.get("stsmc_omega0")
    if sw is None or 4.0 not in sw.values:
        return Verdict(NOT_REPRODUCIBLE, "omega0 = 4 not run")
    r = sw.runs[sw.values.index(4.0)]
    st = r.joint.steady_rms_error if r.joint is not None and r.error is None else math.nan
    return _cmp(st < CONVERGED if _finite(st) else False,
                f"STSMC with omega0 = 4: RMS after 5 s {_g(st, 'rad')} (< {CONVERGED:g} rad)")


def fuzzy_helps(ev: Evidence) -> Verdict:
    f = ev.joint("two_link", "fastsmc", "steady_torque_variation")
    r = ev.no_fuzzy
    g = r.joint.steady_torque_variation if r is not None and r.joint is not None else math.nan
    a = ev.joint("two_link", "fastsmc", "steady_rms_error")
    b = r.joint.steady_rms_error if r is not None and r.joint is not None else math.nan
    return _cmp(f < g if _finite(f, g) else None,
                f"torque variation after 5 s {_g(f, 'N m/s')} with the fuzzy layer, {_g(g, 'N m/s')} "
                f"without; RMS {_g(a, 'rad')} vs {_g(b, 'rad')}")


def _instr(ev: Evidence, law: str) -> float:
    return math.nan if ev.instructions is None else float(ev.instructions.get(law, math.nan))


def table2_order(ev: Evidence) -> Verdict:
    f, s, st = (_instr(ev, l) for l in ("fastsmc", "smc", "stsmc"))
    if not _finite(f, s, st):
        return Verdict(NOT_REPRODUCIBLE, "instructions not measured (valgrind missing or --quick)")
    return _cmp(f > max(s, st), f"instructions/step FASTSMC {f:.0f}, SMC {s:.0f}, STSMC {st:.0f}")


def table2_ratio(ev: Evidence) -> Verdict:
    f, s = _instr(ev, "fastsmc"), _instr(ev, "smc")
    if not _finite(f, s):
        return Verdict(NOT_REPRODUCIBLE, "instructions not measured (valgrind missing or --quick)")
    ratio, paper = f / s, 7.372 / 2.230
    return _cmp(abs(ratio / paper - 1) <= LITTLE_DIFFERENCE,
                f"FASTSMC/SMC {ratio:.2f}x per step (paper {paper:.2f}x; within 25 %)")


def table2_stsmc(ev: Evidence) -> Verdict:
    st, s = _instr(ev, "stsmc"), _instr(ev, "smc")
    if not _finite(st, s):
        return Verdict(NOT_REPRODUCIBLE, "instructions not measured (valgrind missing or --quick)")
    return _cmp(st > s, f"STSMC/SMC {st / s:.2f}x per step (paper {2.520 / 2.230:.2f}x)")


def _not_repro(reason: str) -> Callable[[Evidence], Verdict]:
    return lambda ev: Verdict(NOT_REPRODUCIBLE, reason)


def _all_laws(ev: Evidence, case: str, name: str) -> dict[str, float]:
    return {l: ev.fig(case, l, name) for l in ev.laws}


def no_obvious_error(case: str) -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        r = next((ev.run(case, l) for l in ev.laws if ev.run(case, l) is not None), None)
        if r is None or len(r.tool_ref) == 0:
            return Verdict(NOT_REPRODUCIBLE, "no run")
        size = float((r.tool_ref.max(axis=0) - r.tool_ref.min(axis=0)).max())
        mx = _all_laws(ev, case, "tool_max")
        worst = max(mx, key=lambda l: -1 if mx[l] != mx[l] else mx[l])
        ok = all(v == v and v < OBVIOUS * size for v in mx.values())
        return _cmp(ok, f"largest tool error {worst.upper()} {_g(mx[worst] * 1e3, 'mm')} against "
                        f"{_g(OBVIOUS * size * 1e3, 'mm')} (1 % of the path)")
    return rule


def robust_case1(ev: Evidence) -> Verdict:
    bad = [l for l in ev.laws for c in ("case1_joint2", "case1_tool")
           if (r := ev.run(c, l)) is None or r.error is not None or r.flags]
    return _cmp(not bad, f"{len(bad)} of {2 * len(ev.laws)} case-1 runs lost control"
                         + (f" ({', '.join(sorted(set(bad)))})" if bad else ""))


def _corner(ev: Evidence, case: str, law: str, how: str) -> float:
    r = ev.run(case, law)
    if r is None or r.last is None or r.error is not None:
        return math.nan
    xs = [x for x in r.last.corner_settling if x == x]
    if not xs:
        return math.nan
    return max(xs) if how == "max" else sum(xs) / len(xs)


def corners_fastest(case: str, how: str) -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        v = {l: _corner(ev, case, l, how) for l in ev.laws}
        f = v.get("fastsmc", math.nan)
        others = {l: x for l, x in v.items() if l != "fastsmc"}
        if not _finite(f):
            return Verdict(NOT_REPRODUCIBLE, "no corner figures")
        best_other = min(others, key=lambda l: others[l] if others[l] == others[l] else math.inf)
        ok = all(not (x == x) or f < x for x in others.values())
        return _cmp(ok, f"{how} re-convergence after a turn: FASTSMC {_g(f, 's')}, best other "
                        f"{best_other.upper()} {_g(others[best_other], 's')}")
    return rule


def most_accurate(case: str) -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        v = _all_laws(ev, case, "tool_rms")
        f = v.get("fastsmc", math.nan)
        others = {l: x for l, x in v.items() if l != "fastsmc" and x == x}
        if not _finite(f) or not others:
            return Verdict(NOT_REPRODUCIBLE, "no runs")
        best = min(others, key=others.get)
        return _cmp(f <= others[best], f"tool RMS FASTSMC {_g(f * 1e3, 'mm')}, best other "
                                       f"{best.upper()} {_g(others[best] * 1e3, 'mm')}")
    return rule


def mpc_large(case: str, law: str = "mpc") -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        m, f = ev.fig(case, law, "tool_rms"), ev.fig(case, "fastsmc", "tool_rms")
        return _cmp(m > 2 * f if _finite(m, f) else None,
                    f"tool RMS {law.upper()} {_g(m * 1e3, 'mm')}, FASTSMC {_g(f * 1e3, 'mm')} (more than 2x)")
    return rule


def mpc_worse_case3_of(law: str) -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        a, b = ev.fig("case2", law, "tool_rms"), ev.fig("case3", law, "tool_rms")
        return _cmp(b > a if _finite(a, b) else None,
                    f"{law.upper()} tool RMS case 3 {_g(b * 1e3, 'mm')}, case 2 {_g(a * 1e3, 'mm')}")
    return rule


mpc_worse_case3 = mpc_worse_case3_of("mpc")


def sliding_like_case2(ev: Evidence) -> Verdict:
    ratios = {l: ev.fig("case3", l, "tool_rms") / ev.fig("case2", l, "tool_rms") for l in SLIDING}
    if not all(_finite(x) for x in ratios.values()):
        return Verdict(NOT_REPRODUCIBLE, "a run is missing")
    worst = max(ratios, key=lambda l: abs(ratios[l] - 1))
    return _cmp(all(abs(x - 1) <= LITTLE_DIFFERENCE for x in ratios.values()),
                f"tool RMS case 3 / case 2: " + ", ".join(f"{l.upper()} {ratios[l]:.3g}" for l in SLIDING)
                + f" (worst {worst.upper()}; within 25 %)")


def closes(case: str) -> Callable[[Evidence], Verdict]:
    def rule(ev: Evidence) -> Verdict:
        g = ev.fig(case, "fastsmc", "closure_gap")
        r = ev.run(case, "fastsmc")
        n = len(r.cycles) if r is not None else 0
        return _cmp(g < COINCIDE if _finite(g) else None,
                    f"FASTSMC closure gap after cycle {n}: {_g(g * 1e3, 'mm')} (< {COINCIDE * 1e3:g} mm)")
    return rule


def spec_little_impact(ev: Evidence) -> Verdict:
    a, b = ev.fig("fig13a", "fastsmc", "tool_rms"), ev.fig("fig13b", "fastsmc", "tool_rms")
    if not _finite(a, b):
        return Verdict(NOT_REPRODUCIBLE, "a run is missing")
    return _cmp(0.5 <= b / a <= 2.0, f"tool RMS 13(b) / 13(a) = {b / a:.3g} (within 0.5-2)")


def stiffness_corrects(ev: Evidence) -> Verdict:
    r = ev.run("fig13a", "fastsmc")
    if r is None or len(r.cycles) < 2 or r.error is not None:
        return Verdict(NOT_REPRODUCIBLE, "fewer than 2 cycles")
    first, last = r.cycles[0].tool_rms, r.cycles[-1].tool_rms
    return _cmp(last < 0.5 * first, f"tool RMS cycle {len(r.cycles)} / cycle 1 = {last / first:.3g} (< 0.5)")


def eq34_accurate(ev: Evidence) -> Verdict:
    r = ev.run("case1_tool", "fastsmc")
    x = r.deflection_residual if r is not None else math.nan
    return _cmp(x < 0.1 if _finite(x) else None,
                f"RMS(x - x_ref - J K^-1 J^T F) / RMS(J K^-1 J^T F) = {_g(x)} on the push's plateau (< 0.1)")


def no_sensor(ev: Evidence) -> Verdict:
    from ..learning import LEARNERS
    needs = LEARNERS["stiffness"].needs_tool_sensor
    return _cmp(not needs, "the stiffness learner reads encoders, torques and the controller's "
                           f"estimate only (needs_tool_sensor = {needs})")


def table3_on_4dof(ev: Evidence) -> Verdict:
    e = ev.joint("table3", "fastsmc", "max_error")
    r = ev.run("table3", "fastsmc")
    if r is not None and r.error is not None:
        return Verdict(FAILS, f"FASTSMC with Table 3's gains stopped: {r.error[:80]}")
    t = ev.joint("fig13a", "fastsmc", "max_error")
    return _cmp(e < 0.05 if _finite(e) else None,
                f"FASTSMC max joint error {_g(e, 'rad')} with Table 3's gains, {_g(t, 'rad')} tuned (< 0.05 rad)")


def table3_stsmc_4dof(ev: Evidence) -> Verdict:
    e = ev.joint("table3", "stsmc", "max_error")
    r = ev.run("table3", "stsmc")
    if r is not None and r.error is not None:
        return Verdict(FAILS, f"STSMC with omega0 = 4 stopped: {r.error[:80]}")
    return _cmp(e < 0.05 if _finite(e) else None, f"STSMC max joint error {_g(e, 'rad')} with omega0 = 4 (< 0.05 rad)")


def beta_range(ev: Evidence) -> Verdict:
    sw = ev.sweeps.get("fastsmc_beta")
    s, st = _settle(ev, "smc"), _settle(ev, "stsmc")
    if sw is None or not _finite(s, st):
        return Verdict(NOT_REPRODUCIBLE, "no sweep")
    ok = [v for v, r in zip(sw.values, sw.runs)
          if r.joint is not None and r.error is None and r.joint.settling_time < min(s, st)]
    return _cmp(bool(ok),
                "beta with FASTSMC fastest: " + (", ".join(f"{v:g}" for v in ok) if ok else "none")
                + f" of {', '.join(f'{v:g}' for v in sw.values)}")


CLAIMS: tuple[Claim, ...] = (
    Claim("C01", "Sec 3.4, Fig 4", "FASTSMC converges faster than SMC and STSMC",
          "2-link settling time (all |e_i| < 1e-3 rad for good) is the smallest of the three", fastest),
    Claim("C02", "Sec 3.4, Fig 2", "classical SMC tracks poorly and converges slowly",
          "SMC's settling time is the largest of the three sliding laws", smc_slowest),
    Claim("C03", "Sec 3.4, Fig 2", "after stabilising, SMC still shows errors at times",
          "SMC's RMS error after 5 s is the largest of the three", smc_errors_after),
    Claim("C04", "Sec 3.4, Fig 3", "STSMC's tracking is very excellent",
          "STSMC's RMS error after 5 s below 1e-3 rad", stsmc_excellent),
    Claim("C05", "Sec 3.4, Fig 3", "STSMC's convergence speed is not satisfactory",
          "STSMC settles later than FASTSMC", stsmc_slower),
    Claim("C06", "Sec 3.4, Fig 4", "FASTSMC is better in stability than SMC and STSMC",
          "FASTSMC's RMS error after 5 s is the smallest of the three", fastsmc_stable),
    Claim("C07", "Sec 3.2", "the arctangent switching function reduces chattering",
          "FASTSMC's torque total variation per second after 5 s is below STSMC's (sgn)", less_chattering),
    Claim("C08", "Sec 3.2, eq. 7, Theorem", "the error converges in finite time",
          "time from 1e-3 to 1e-4 rad less than half the time from 1e-2 to 1e-3 rad (FASTSMC, 2-link)",
          finite_time),
    Claim("C09", "Sec 3.1, eq. 10", "the surface starts at sigma(0) = 0: no reaching phase",
          "FASTSMC's sigma at the first step, with the arm off its reference", no_reaching_phase),
    Claim("C10", "Table 3, Sec 3.2", "STSMC runs with omega0 = 4",
          "STSMC with omega0 = 4 on the 2-link case: RMS after 5 s below 1e-3 rad", table3_omega0),
    Claim("C11", "Sec 3.3", "the fuzzy compensation reduces chattering",
          "FASTSMC's torque variation after 5 s below that of FASTSMC without its fuzzy layer", fuzzy_helps),
    Claim("C12", "Sec 3.4, Table 2", "FASTSMC costs more per step than SMC and STSMC",
          "instructions per control step inside the FMU (callgrind)", table2_order),
    Claim("C13", "Table 2", "FASTSMC takes 3.3x SMC's time (7.372 s vs 2.230 s)",
          "FASTSMC/SMC instructions per step within 25 % of 3.31", table2_ratio),
    Claim("C14", "Table 2", "STSMC costs more than SMC (2.520 s vs 2.230 s)",
          "STSMC/SMC instructions per step above 1", table2_stsmc),
    Claim("C15", "Sec 3.4", "FASTSMC's extra time is mainly MATLAB's fuzzy logic module",
          "-", _not_repro("a property of MATLAB's toolbox, not of the law: the FMU's fuzzy layer is "
                          "plain C (Table 2 here)")),
    Claim("C16", "Sec 3.2", "arctan is cheaper than tanh because tanh needs an exponential",
          "-", _not_repro("a libm cost, not a property of the controller; the FMU calls atan only")),
    Claim("C17", "Case 1, Figs 6-7", "no law shows an obvious error under the periodic force (second joint)",
          "every law's largest tool error below 1 % of the path's size", no_obvious_error("case1_joint2")),
    Claim("C18", "Case 1, Figs 6-7", "the same with the force at the tool",
          "every law's largest tool error below 1 % of the path's size", no_obvious_error("case1_tool")),
    Claim("C19", "Case 1", "the compared laws are robust to the periodic force",
          "no case-1 run stops or is flagged as lost control", robust_case1),
    Claim("C20", "Case 2, Fig 8", "FASTSMC tracks the path again faster than the others after each turn",
          "FASTSMC's longest re-convergence after a turn (encoder error at the tool < 10 um) is the shortest",
          corners_fastest("case2", "max")),
    Claim("C21", "Case 2, Fig 9", "FASTSMC has an advantage in convergence speed after sharp turns",
          "FASTSMC's mean re-convergence after a turn is the shortest", corners_fastest("case2", "mean")),
    Claim("C22", "Case 2", "FASTSMC keeps its advantage without an external force",
          "FASTSMC's tool RMS error is the smallest in case 2", most_accurate("case2")),
    Claim("C23", "Figs 9, 11", "MPC's tracking error is large",
          "MPC's tool RMS in case 2 more than twice FASTSMC's", mpc_large("case2")),
    Claim("C24", "Case 3, Fig 10", "with the force, MPC's error is larger than in case 2",
          "MPC's tool RMS case 3 above case 2", mpc_worse_case3),
    Claim("C25", "Case 3, Fig 11", "the sliding laws differ little from case 2 (stiffness prediction)",
          "case 3 / case 2 tool RMS within 25 % for SMC, STSMC, FASTSMC", sliding_like_case2),
    Claim("C26", "Case 3, Fig 11", "FASTSMC still re-converges fastest after the turns",
          "FASTSMC's longest re-convergence after a turn is the shortest", corners_fastest("case3", "max")),
    Claim("C27", "Fig 13(a)", "start and end points coincide after the 10th iteration",
          "FASTSMC's closure gap |x(T) - x(0)| in the last cycle below 0.5 mm", closes("fig13a")),
    Claim("C28", "Fig 13(b)", "the same with other link lengths",
          "FASTSMC's closure gap in the last cycle below 0.5 mm", closes("fig13b")),
    Claim("C29", "Sec 4, Fig 13", "the arm's specification has little impact on the scheme",
          "tool RMS 13(b) / 13(a) between 0.5 and 2", spec_little_impact),
    Claim("C30", "Sec 4, Fig 12", "the stiffness compensation corrects the error before the next iteration",
          "FASTSMC's tool RMS in the last cycle below half of cycle 1's (13(a))", stiffness_corrects),
    Claim("C31", "Sec 3.5, eq. 34", "dX = J K^-1 J^T F_e gives the tool's deflection",
          "residual of eq. 34 with the true force on case 1 (tool push), FASTSMC", eq34_accurate),
    Claim("C32", "Sec 1, Sec 5", "the scheme needs no extra sensor",
          "the stiffness learner's inputs", no_sensor),
    Claim("C33", "Table 3, Sec 4", "Table 3's gains control the 4-DOF arm (FASTSMC)",
          "FASTSMC's max joint error with Table 3's gains below 0.05 rad", table3_on_4dof),
    Claim("C34", "Table 3, Sec 4", "Table 3's omega0 = 4 controls the 4-DOF arm (STSMC)",
          "STSMC's max joint error with omega0 = 4 below 0.05 rad", table3_stsmc_4dof),
    Claim("C35", "Sec 3.5, eqs. 35-36", "the task-space MPC of eqs. 35-36 tracks worse than FASTSMC",
          "TSMPC's tool RMS in case 2 more than twice FASTSMC's", mpc_large("case2", "tsmpc")),
    Claim("C36", "Sec 3.5, eqs. 35-36", "the task-space MPC's error grows with the force (case 3 vs 2)",
          "TSMPC's tool RMS case 3 above case 2", mpc_worse_case3_of("tsmpc")),
    Claim("C37", "Sec 2, eq. 6, Case 1", "with the force as eq. 6's impedance, no law shows an obvious error",
          "every law's largest tool error below 1 % of the path's size", no_obvious_error("case1_impedance")),
    Claim("C38", "Sec 3.4 (beta not given)", "C01 holds for some value of the unpublished beta",
          "the sweep's beta values at which FASTSMC settles before SMC and STSMC (their scenario gains)",
          beta_range),
)


def verdicts(ev: Evidence) -> list[tuple[Claim, Verdict]]:
    return [(c, c.decide(ev)) for c in CLAIMS]
