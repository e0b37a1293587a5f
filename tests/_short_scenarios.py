"""Short copies of the shipped scenarios, written into a test's folder (with the robot file)."""
from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def _copy(tmp: Path, name: str, text: str) -> Path:
    (tmp / "robots").mkdir(parents=True, exist_ok=True)
    shutil.copy(SCENARIOS / "robots" / "paper_4dof.yaml", tmp / "robots" / "paper_4dof.yaml")
    path = tmp / f"{name}.yaml"
    path.write_text(text)
    return path


def _replace(text: str, pairs: list[tuple[str, str]]) -> str:
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new)
    return text


def short_closed_curve(tmp: Path, name: str = "short_cycle", extra: list[tuple[str, str]] = ()) -> Path:
    """closed_curve.yaml cut to 1 s cycles (0.8 s on a 20 x 16 mm ellipse, 0.2 s dwell),
    the push ramped on at 0.3-0.4 s and off at 0.6-0.7 s, a 0.2 s hold."""
    text = _replace((SCENARIOS / "closed_curve.yaml").read_text(), [
        ("name: closed_curve", f"name: {name}"),
        ("semi_axes: [0.05, 0.04]", "semi_axes: [0.01, 0.008]"),
        ("start: [0.15, 0.0, 0.12]", "start: [0.19, 0.0, 0.12]"),
        ("duration: 8.0", "duration: 0.8"), ("dwell: 2.0", "dwell: 0.2"),
        ("ramp_on: [4.8, 5.2]", "ramp_on: [0.3, 0.4]"), ("ramp_off: [8.2, 8.6]", "ramp_off: [0.6, 0.7]"),
        ("hold: 2.0 ", "hold: 0.2 "),
        # the robustness and resume checks learn between cycles, as the scenario did before its
        # default became the in-cycle compensation
        ("  learning: online\n", "  learning: stiffness+ilc\n"), *extra])
    return _copy(tmp, name, text)


def closed_curve_copy(tmp: Path, name: str, pairs: list[tuple[str, str]]) -> Path:
    """closed_curve.yaml with text replacements."""
    text = _replace((SCENARIOS / "closed_curve.yaml").read_text(),
                    [("name: closed_curve", f"name: {name}"),
                     ("  learning: online\n", "  learning: stiffness+ilc\n"), *pairs])
    return _copy(tmp, name, text)


def two_link_copy(tmp: Path, name: str, pairs: list[tuple[str, str]]) -> Path:
    """two_link.yaml with text replacements."""
    text = _replace((SCENARIOS / "two_link.yaml").read_text(), [("name: two_link", f"name: {name}"), *pairs])
    return _copy(tmp, name, text)
