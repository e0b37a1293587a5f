"""A small sweep over a short closed-curve scenario, written into a test's folder."""
from __future__ import annotations

from pathlib import Path

from _short_scenarios import short_closed_curve

SMALL_SWEEP = """\
name: small
scenario: short_cycle.yaml
set:
  cycle.iterations: 2
combine: grid
axes:
  - field: cycle.learning
    values: [none, stiffness+ilc]
  - zip:
      - {field: uncertainty.seed, draws: 4, seed: 1, integers: [1, 1000000]}
      - {field: disturbances.contact.seed, draws: 4, seed: 2, integers: [1, 1000000]}
report:
  group_by: cycle.learning
  tolerance: {last_percent: 50, worst_closure_gap_mm: 0.3}
"""


def small_sweep(tmp: Path, text: str = SMALL_SWEEP, name: str = "small.yaml") -> Path:
    """8 runs (2 learning methods x 4 paired draws) of 2 cycles of 1 s."""
    short_closed_curve(tmp)
    path = tmp / name
    path.write_text(text)
    return path
