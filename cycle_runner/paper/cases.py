"""The paper's cases: which scenario file, which figures, how --quick shortens it."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from ..scenario import ClosedCurve, JointTrajectory, Scenario, load_scenario

# scenarios/paper/ of the source tree (the command runs from a clone or an editable install).
SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "paper"

# In --quick every time of a closed-curve case (duration, dwell, push ramps, hold) is scaled
# by this factor, the 2-link horizon cut to QUICK_JOINT_DURATION s and every case runs at
# most QUICK_ITERATIONS cycles: short horizons with the same structure.
QUICK_TIME_SCALE = 0.125
QUICK_JOINT_DURATION = 4.0
QUICK_ITERATIONS = 2


@dataclass(frozen=True)
class Case:
    """One case of the paper: its key (also the run folder's name), the scenario file in
    SCENARIO_DIR, the paper's figures it stands for and its title."""

    key: str
    file: str
    paper_figures: str
    title: str

    @property
    def joint_space(self) -> bool:
        return self.key == "two_link"


CASES: tuple[Case, ...] = (
    Case("two_link", "two_link.yaml", "Figs 2-4",
         "Section 3.4: the 2-link arm, q_d = [cos(0.5 t), 2 sin(0.5 t)]"),
    Case("case1_joint2", "case1_joint2.yaml", "Figs 6-7",
         "Case 1: large smooth curve, periodic force on the second link (as the paper's Simscape model)"),
    Case("case1_tool", "case1_tool.yaml", "Figs 6-7",
         "Case 1: large smooth curve, periodic force at the tool"),
    Case("case1_impedance", "case1_impedance.yaml", "Figs 6-7, eq. 6",
         "Case 1 with the push at the tool through eq. 6's contact impedance (K_h 1000 N/m, D_h 20 N s/m)"),
    Case("case2", "case2.yaml", "Figs 8-9", "Case 2: small curve with sharp turns, no force"),
    Case("case3", "case3.yaml", "Figs 10-11",
         "Case 3: case 2's curve with case 1's force, stiffness model between cycles"),
    Case("fig13a", "fig13a.yaml", "Fig 13(a)",
         "Fig 13(a): closed curve, 10 iterations, stiffness model, Table 3 link lengths"),
    Case("fig13b", "fig13b.yaml", "Fig 13(b)",
         "Fig 13(b): as 13(a) with links 2 and 3 at 0.20 m"),
    Case("table3", "table3.yaml", "Table 3",
         "The 4-DOF arm with the paper's Table 3 gains (beside fig13a's tuned ones)"),
)
CASE_KEYS: tuple[str, ...] = tuple(c.key for c in CASES)


def quick(s: Scenario) -> Scenario:
    """The scenario on a short horizon (--quick): see QUICK_TIME_SCALE."""
    f = QUICK_TIME_SCALE
    traj = s.trajectory
    if isinstance(traj, JointTrajectory):
        traj = replace(traj, duration=min(traj.duration, QUICK_JOINT_DURATION))
    elif isinstance(traj, ClosedCurve):
        traj = replace(traj, duration=traj.duration * f, dwell=traj.dwell * f)
    d = s.disturbances
    if d.contact is not None:
        c = d.contact
        d = replace(d, contact=replace(c, ramp_on=tuple(x * f for x in c.ramp_on),
                                       ramp_off=tuple(x * f for x in c.ramp_off)))
    return replace(s, trajectory=traj, disturbances=d,
                   cosim=replace(s.cosim, hold=s.cosim.hold * f),
                   cycle=replace(s.cycle, iterations=min(s.cycle.iterations, QUICK_ITERATIONS)))


def load_case(case: Case, scenario_dir: Path = SCENARIO_DIR, short: bool = False) -> Scenario:
    """The case's scenario, shortened for --quick when `short`."""
    s = load_scenario(Path(scenario_dir) / case.file)
    return quick(s) if short else s
