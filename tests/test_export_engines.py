"""The exported cycle in two other engines, with no project code in the loop.

`cycle-runner export` writes an .ssp; the two scripts it writes beside it
(run_libcosim.py, run_ecos.py: they import libcosimpy or ecospy and nothing of
cycle_runner) load the archive alone and run it, each in a subprocess here. Their plant
joint angles are compared with cycle-runner's: the run's record of the cycle
(AssemblyRun, `cosim.coupling: jacobi`, the same step) and cycle-runner's master
(CoSimulation, Jacobi) stepping the exported FMUs on a clock from 0.

The case: scenarios/closed_curve.yaml cut to 1 s cycles (tests/_short_scenarios.py),
Jacobi coupling, 2 cycles, the 0.2 s pre-cycle hold; the exported controller starts warm
from the state the run's had (after the hold for cycle 1, after cycle 1 for cycle 2).

What decides the figures, all measured on this machine:

- libcosim and cycle-runner: bit for bit, both cycles, against the run's record and the
  master alike. Both are Jacobi with the plant holding the controller's previous torque,
  both count time in whole nanoseconds (t_k = k h_ns / 1e9, h_k = t_k+1 - t_k), and the
  run's controller, whose clock runs on over the hold and the cycles, is given each
  cycle's own step sizes (cosim.CoSimulation), as an engine starting the cycle at 0 is.
- Ecos and cycle-runner: 1.6e-12 rad (cycle 1), 6.5e-6 rad (cycle 2). Ecos keeps a double
  clock, t_k+1 = t_k + h, and passes h itself: its step sizes differ from h_k by ulps,
  which FASTSMC's states amplify, the more so from cycle 2's warm start with the push
  (not within 1e-9 there: the grids, not the engine; on a common grid it is exact, below).
- Where the time grids coincide, the runs are equal bit for bit: with no hold on a step of
  2^-9 s (a whole number of nanoseconds, and exact in double, so Ecos's sum is exact too),
  libcosim, Ecos and the run's record of cycle 1 agree exactly.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("libcosimpy")
pytest.importorskip("ecospy")

from _short_scenarios import short_closed_curve  # noqa: E402
from cycle_runner.cli import main  # noqa: E402
from cycle_runner.cosim import CoSimulation, FMUInstance  # noqa: E402
from cycle_runner.cycle import AssemblyRun  # noqa: E402
from cycle_runner.export.bake import bake_cycle, build_baked  # noqa: E402
from cycle_runner.scenario import load_scenario  # noqa: E402

JACOBI = [("coupling: gauss-seidel", "coupling: jacobi"), ("iterations: 10", "iterations: 2")]


def engine(out: Path, script: str, ssp: str) -> np.ndarray:
    """The plant's q after every step, from the export's own script run alone: (N, n)."""
    csv = out / f"{script}.csv"
    subprocess.run([sys.executable, str(out / f"{script}.py"), str(out / ssp), "--out", str(csv)],
                   check=True, capture_output=True, cwd=out)
    return np.loadtxt(csv, delimiter=",", skiprows=1)[:, 1:]


def master(scenario, run_dir: Path | None, cycle: int) -> np.ndarray:
    """cycle-runner's master (Jacobi) on the exported FMUs from their start values, clock from 0."""
    baked = bake_cycle(scenario, run_dir, cycle)
    fmus = build_baked(baked)
    c, p = FMUInstance(fmus["controller"], "controller"), FMUInstance(fmus["plant"], "plant")
    try:
        sim = CoSimulation(c, p, scenario.cosim.step, "jacobi")
        sim.initialize(baked.table.reference[0])
        pb, cb = sim.allocate(baked.steps)
        sim.run(baked.table.reference, baked.table.force, pb, cb)
        return pb[1:, sim.plant_columns["q"]].copy()
    finally:
        c.free()
        p.free()


def run_records(scenario, run_dir: Path | None) -> list[np.ndarray]:
    """The run's q of each cycle, rows t_1..t_N."""
    run = AssemblyRun(scenario, run_dir, log=run_dir is not None)
    try:
        return [r.record.q[1:r.record.rows].copy() for r in run.cycles()]
    finally:
        run.free()


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export-engines")
    path = short_closed_curve(tmp, extra=JACOBI)
    scenario = load_scenario(path)
    run_dir = tmp / "run"
    run_dir.mkdir()
    records = run_records(scenario, run_dir)
    out = {}
    for k in (1, 2):
        out[k] = tmp / f"cycle{k}"
        assert main(["export", str(path), "--out", str(out[k]), "--run", str(run_dir), "--cycle", str(k)]) == 0
    results = {k: {name: engine(out[k], f"run_{name}", f"short_cycle-cycle{k:02d}.ssp")
                   for name in ("libcosim", "ecos")} for k in (1, 2)}
    masters = {k: master(scenario, run_dir, k) for k in (1, 2)}
    return records, results, masters


@pytest.mark.parametrize("cycle", [1, 2])
def test_libcosim_equals_the_run_and_the_master_bit_for_bit(case, cycle):
    records, results, masters = case
    assert results[cycle]["libcosim"].shape == masters[cycle].shape == records[cycle - 1].shape == (1000, 4)
    assert np.array_equal(results[cycle]["libcosim"], masters[cycle])
    assert np.array_equal(results[cycle]["libcosim"], records[cycle - 1])
    # the exported cycle tracks the curve as the run's did
    assert np.abs(records[cycle - 1]).max() > 0.4


@pytest.mark.parametrize("cycle, bound", [(1, 1e-10), (2, 1e-4)])
def test_ecos_is_within_its_clocks_rounding_of_the_run(case, cycle, bound):
    records, results, masters = case
    d = np.abs(results[cycle]["ecos"] - records[cycle - 1]).max()
    assert 0.0 < d < bound     # measured 1.6e-12 (cycle 1), 6.5e-6 rad (cycle 2)
    assert np.abs(results[cycle]["ecos"] - masters[cycle]).max() == d


def test_on_a_dyadic_step_with_no_hold_all_agree_bit_for_bit(tmp_path):
    path = short_closed_curve(tmp_path, extra=JACOBI + [("hold: 0.2 ", "hold: 0.0 "),
                                                        ("step: 0.001", "step: 0.001953125"),
                                                        ("duration: 0.8", "duration: 0.75"),
                                                        ("dwell: 0.2", "dwell: 0.25")])
    scenario = load_scenario(path)
    record = run_records(scenario, None)[0]
    out = tmp_path / "out"
    assert main(["export", str(path), "--out", str(out)]) == 0
    assert record.shape == (512, 4)
    for name in ("libcosim", "ecos"):
        assert np.array_equal(engine(out, f"run_{name}", "short_cycle-cycle01.ssp"), record), name
