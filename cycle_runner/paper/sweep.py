"""Sensitivity where the paper is silent: FASTSMC's beta (eq. 10; no value in Table 3) and
STSMC's omega0 (Table 3 gives 4, which docs/control-laws.md#stsmc reads as a bound on the
disturbance's rate) swept on the 2-link case, one in-process run a value."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..scenario import Scenario
from .runs import Run, run_case

BETAS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
OMEGA0S = (2.0, 4.0, 10.0, 20.0, 40.0, 100.0, 400.0)
QUICK_BETAS = (2.0, 5.0, 50.0)
QUICK_OMEGA0S = (4.0, 40.0, 400.0)


@dataclass
class Sweep:
    """One gain swept: its law, name, values and the run at each value."""

    law: str
    gain: str
    values: tuple[float, ...]
    runs: list[Run]


def sweep(scenario: Scenario, law: str, gain: str, values: tuple[float, ...], out_dir: Optional[Path],
          progress: Callable[[str], None] | None = None, steady_from: float = 5.0) -> Sweep:
    runs = []
    for v in values:
        if progress is not None:
            progress(f"sweep {law} {gain} = {v:g}")
        d = None if out_dir is None else Path(out_dir) / f"sweep_{gain}" / f"{v:g}"
        runs.append(run_case(f"sweep_{gain}", scenario, law, d, gains={gain: v}, steady_from=steady_from))
    return Sweep(law, gain, tuple(values), runs)
