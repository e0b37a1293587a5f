"""One law on one case, in process, and what the report keeps of it.

A run is the case's scenario with ``--law`` applied, no MCAP logs; its figures are the
runner's own (cycle_runner.metrics) and land in ``runs/<case>/<law>/summary.json``
(cycle_runner.summary.write_summary), so the report's numbers can be checked against the
summaries. The report uses the last cycle of a run (the paper shows "the 10th
iteration"); the figures keep its signals every FIGURE_STRIDE-th row.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, Mapping, Optional

import numpy as np

from ..cycle import AssemblyRun, RunStopped
from ..metrics import CycleFigures, JointFigures, joint_figures
from ..scenario import Scenario, with_overrides
from ..summary import write_summary

FIGURE_STRIDE = 10          # rows kept for the figures: every 10 ms at h = 1 ms
JOINT_THRESHOLD = 1e-3      # rad: the 2-link settling threshold (cycle_runner.metrics.joint_figures)
STEADY_FROM = 5.0           # s: the 2-link steady window (joint_figures' steady_from)


@dataclass
class Run:
    """What the report keeps of one (case, law) run. `error`: why it stopped early, else None."""

    case: str
    law: str
    cycles: list[CycleFigures]
    joint: Optional[JointFigures]       # of the last cycle, against the scenario's reference
    flags: tuple[str, ...]
    error: Optional[str]
    t: np.ndarray                       # (N,) s, every FIGURE_STRIDE-th row of the last cycle
    q: np.ndarray                       # (N, n) rad, encoder side
    q_ref: np.ndarray                   # (N, n) rad
    tool: np.ndarray                    # (N, 3) m
    tool_ref: np.ndarray                # (N, 3) m
    tau: np.ndarray                     # (N, n) N m
    tools: list[np.ndarray]             # every cycle's tool path (strided), for Fig 13
    deflection_residual: float          # eq. 34 check (nan where the case has no tool push)
    effort: float                       # N^2 m^2 s: integral of |tau|^2 over the last cycle
    wall_time: float                    # s (timings only, never in report.md)
    sigma0: float = float("nan")        # largest |sigma_i| at the first step of the last cycle

    @property
    def last(self) -> Optional[CycleFigures]:
        return self.cycles[-1] if self.cycles else None


def _eq34_residual(run: AssemblyRun, rec) -> float:
    """How well eq. 34, dX = J K^-1 J^T F_e, predicts the tool's deflection under the push:
    RMS(x - x_ref - dX) / RMS(dX) over the rows where the push is at its plateau, J the
    nominal tool Jacobian along the reference, F_e the true force. nan without a tool push."""
    from ..stiffness import tool_deflection
    s = run.scenario
    c = s.disturbances.contact
    if c is None or c.link != s.robot.ndof or run.steps == 0:
        return float("nan")
    k = rec.rows - 1
    F = rec.F_contact[:k]
    mag = np.linalg.norm(F, axis=1)
    plateau = mag >= 0.999 * mag.max() if mag.max() > 0 else np.zeros(k, bool)
    if not plateau.any():
        return float("nan")
    dX = tool_deflection(run.jacobians[:k][plateau], s.robot.stiffness, F[plateau])
    err = rec.tool[:k][plateau] - rec.tool_ref[:k][plateau]
    return float(np.sqrt(np.mean(np.sum((err - dX) ** 2, axis=1)) / np.mean(np.sum(dX ** 2, axis=1))))


def run_case(case: str, scenario: Scenario, law: str, out_dir: Optional[Path],
             gains: Mapping[str, float] | None = None,
             progress: Callable[[str], None] | None = None, steady_from: float = STEADY_FROM) -> Run:
    """Run `law` on the scenario (gains overlaid when given); write its summary.json under
    out_dir (when given) and return what the report keeps."""
    s = with_overrides(scenario, law=law)
    if gains:
        s = replace(s, controller=replace(s.controller, gains={**s.controller.gains, **gains}))
    t0 = time.perf_counter()
    run = AssemblyRun(s, None, log=False)
    cycles: list[CycleFigures] = []
    tools: list[np.ndarray] = []
    flags: tuple[str, ...] = ()
    error: Optional[str] = None
    rec = None
    try:
        try:
            for result in run.cycles():
                cycles.append(result.figures)
                rec = result.record
                tools.append(rec.tool[:rec.rows:FIGURE_STRIDE].copy())
                flags = tuple(result.flags)
                if progress is not None:
                    progress(f"cycle {result.figures.cycle}/{s.cycle.iterations}")
                if result.error is not None:
                    error = result.error
        except RunStopped as e:
            error = str(e)
        wall = time.perf_counter() - t0
        if rec is None:
            z2, zn = np.zeros((0, 3)), np.zeros((0, run.ndof))
            return Run(case, law, cycles, None, flags, error, np.zeros(0), zn, zn, z2, z2, zn,
                       tools, float("nan"), float("nan"), wall)
        k = rec.rows - 1
        q_ref = rec.q_ref[:k] if run.closed else run.predeflected.q[:k]
        joint = joint_figures(rec.t[:k], rec.q[:k], q_ref, rec.tau[:k], rec.saturated[:k],
                              run.step, threshold=JOINT_THRESHOLD, steady_from=steady_from) if k else None
        effort = float(np.sum(rec.tau[:k] ** 2) * run.step)
        residual = _eq34_residual(run, rec)
        sl = slice(0, k, FIGURE_STRIDE)
        out = Run(case, law, cycles, joint, flags, error, rec.t[sl].copy(), rec.q[sl].copy(),
                  q_ref[sl].copy(), rec.tool[sl].copy(), rec.tool_ref[sl].copy(), rec.tau[sl].copy(),
                  tools, residual, effort, wall, float(np.abs(rec.sigma[0]).max()) if k else float("nan"))
    finally:
        run.free()
    if out_dir is not None:
        write_run_summary(out, s.name, Path(out_dir))
    return out


def summary_extra(r: Run) -> dict:
    """The entries of a run's summary.json beyond the per-cycle figures."""
    return {"law": r.law, "case": r.case, "error": r.error, "flags": list(r.flags),
            "joint": asdict(r.joint) if r.joint is not None else None,
            "control_effort": r.effort, "deflection_residual": r.deflection_residual}


def write_run_summary(r: Run, scenario_name: str, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path, _ = write_summary(out_dir, scenario_name, r.cycles, summary_extra(r))
    return json_path
