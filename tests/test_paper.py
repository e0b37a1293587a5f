"""`cycle-runner paper --quick`: the report folder's structure, finite figures, and the
report's numbers equal to the summaries of the same runs."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from cycle_runner.cli import main as cli_main
from cycle_runner.laws import LAW_NAMES
from cycle_runner.paper.cases import CASES
from cycle_runner.paper.claims import CLAIMS


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    assert cli_main(["paper", "--quick", "--out", str(out)]) == 0
    return out


def _tables(text: str) -> dict[str, list[dict[str, str]]]:
    """The case tables of report.md by case key: rows as {header: cell}."""
    out: dict[str, list[dict[str, str]]] = {}
    for m in re.finditer(r"^### (\w+): .*?\n\n.*?\n\n((?:\|.*\n)+)", text, re.M):
        lines = [l.strip().strip("|").split(" | ") for l in m.group(2).strip().splitlines()]
        head = [h.strip() for h in lines[0]]
        out[m.group(1)] = [dict(zip(head, (c.strip() for c in row))) for row in lines[2:]]
    return out


def test_report_has_every_case_law_and_claim(report):
    text = (report / "report.md").read_text()
    tables = _tables(text)
    assert list(tables) == [c.key for c in CASES]
    for key, rows in tables.items():
        assert [r["law"] for r in rows] == list(LAW_NAMES), key
    verdict_rows = re.findall(r"^\| (C\d\d) \| .*? \| \*\*(holds|does not hold|not reproducible)\*\* \|", text, re.M)
    assert [k for k, _ in verdict_rows] == [c.key for c in CLAIMS]
    assert len(CLAIMS) >= 30
    claims = json.loads((report / "claims.json").read_text())
    assert [c["verdict"] for c in claims] == [v for _, v in verdict_rows]
    # Claims decided by a measured number carry it; the quick mode does not count instructions.
    assert dict(verdict_rows)["C09"] == "holds"            # sigma(0) = 0 by construction (eq. 10)
    assert dict(verdict_rows)["C12"] == "not reproducible"
    for section in ("## Key table: laws x cases", "## Table 2", "## Sensitivity", "## The project's assumptions"):
        assert section in text
    assert "wall" not in (report / "report.md").read_text().split("## Key table")[1].lower()


def test_every_figure_exists_and_plots_finite_numbers(report):
    text = (report / "report.md").read_text()
    names = re.findall(r"!\[[^\]]*\]\(figures/([^)]+)\)", text)
    # Figs 2-4 (one), 6-7 (three force variants), 8-9, 10-11 and Table 3: joints and tool each;
    # Fig 13 (a, b); the sensitivity sweep.
    assert len(names) == 1 + 2 * 6 + 2 + 1
    for name in names:
        png = report / "figures" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        with np.load(png.with_suffix(".npz")) as z:
            assert z.files
            for k in z.files:
                assert z[k].size and np.isfinite(z[k]).all(), (name, k)
    with np.load(report / "figures" / "fig13a_closed_curves.npz") as z:
        assert sorted(k for k in z.files if k.startswith("cycle")) == ["cycle1", "cycle2"]


def _num(cell: str) -> float:
    return float(cell.split()[0])


@pytest.mark.parametrize("case", [c.key for c in CASES])
def test_report_numbers_are_the_runs_summaries(report, case):
    rows = _tables((report / "report.md").read_text())[case]
    for row in rows:
        s = json.loads((report / "runs" / case / row["law"] / "summary.json").read_text())
        last = s["cycles"][-1]
        pairs = [("tool RMS (mm)", last["tool_rms"] * 1e3), ("tool max (mm)", last["tool_max"] * 1e3),
                 ("joint RMS (rad)", s["joint"]["rms_error"]), ("joint max (rad)", s["joint"]["max_error"]),
                 ("torque TV (N m)", last["torque_variation"]), ("effort (N^2 m^2 s)", s["control_effort"]),
                 ("saturated (s)", last["saturation_time"])]
        if "closure gap (mm)" in row:
            pairs.append(("closure gap (mm)", last["closure_gap"] * 1e3))
        for header, value in pairs:
            assert _num(row[header]) == pytest.approx(value, rel=6e-4, abs=1e-12), (case, row["law"], header)
        assert int(row["cycles"]) == len(s["cycles"])
        if "re-converge per turn (s)" in row and last["corner_settling"]:
            cells = row["re-converge per turn (s)"].split(" / ")
            assert len(cells) == len(last["corner_settling"])


def test_bad_out_is_one_line_and_exit_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert cli_main(["paper", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--out" in err
