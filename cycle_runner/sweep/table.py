"""The sweep's tidy table: a row per run and cycle, the run's overrides as columns.

Columns: run (1-based, the sweep's order), run_id, one column per varied field (its dotted
name), status, reason, cycle, percent_of_cycle1 (tool RMS as % of the run's cycle 1), the
figures of metrics.CycleFigures in SI units (m, rad, s, N m, N), flags, kept_previous,
cycle_error. A run with no finished cycle has one row, its cycle empty. Rows are in the sweep's
order whatever order the runs finished in, and floats are written exactly (shortest repr), so
the same results give the same bytes.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

from .execute import FIGURE_COLUMNS
from .spec import RunSpec

RUN_COLUMNS = ("run", "run_id")
CYCLE_COLUMNS = ("status", "reason", "cycle", "percent_of_cycle1", *FIGURE_COLUMNS, "flags",
                 "kept_previous", "cycle_error")


def columns(fields: Sequence[str]) -> tuple[str, ...]:
    return (*RUN_COLUMNS, *fields, *CYCLE_COLUMNS)


def rows(runs: Sequence[RunSpec], fields: Sequence[str], outcomes: dict[str, dict]) -> list[dict[str, Any]]:
    """The table's rows for the runs that have an outcome, in the runs' order."""
    out = []
    for run in runs:
        res = outcomes.get(run.run_id)
        if res is None:
            continue
        over = dict(run.overrides)
        head = {"run": run.index, "run_id": run.run_id, **{f: over.get(f) for f in fields},
                "status": res["status"], "reason": res["reason"]}
        cycles = res["cycles"]
        first = cycles[0]["tool_rms"] if cycles else math.nan
        if not cycles:
            out.append({**head, **{c: None for c in CYCLE_COLUMNS[2:]}})
        for c in cycles:
            pct = 100.0 * c["tool_rms"] / first if first and math.isfinite(first) else math.nan
            out.append({**head, "cycle": c["cycle"], "percent_of_cycle1": pct,
                        **{k: c[k] for k in FIGURE_COLUMNS}, "flags": c["flags"],
                        "kept_previous": c["kept_previous"], "cycle_error": c["error"]})
    return out


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return str(v)


def csv_text(table: list[dict[str, Any]], cols: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in table:
        w.writerow([_cell(r[c]) for c in cols])
    return buf.getvalue()


def _arrow_type(values: list[Any]):
    import pyarrow as pa
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_(), values
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64(), values
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.float64(), [None if v is None else float(v) for v in values]
    if present and all(isinstance(v, str) for v in present):
        return pa.string(), values
    return pa.string(), [None if v is None else _cell(v) for v in values]


def arrow_table(table: list[dict[str, Any]], cols: Sequence[str]):
    import pyarrow as pa
    arrays, names = [], []
    for c in cols:
        values = [r[c] for r in table]
        if c in FIGURE_COLUMNS and c != "completed" or c == "percent_of_cycle1":
            typ, values = pa.float64(), [None if v is None else float(v) for v in values]
        elif c in ("run", "cycle"):
            typ = pa.int64()
        elif c in ("completed", "kept_previous"):
            typ = pa.bool_()
        elif c in ("run_id", "status", "reason", "flags", "cycle_error"):
            typ = pa.string()
        else:
            typ, values = _arrow_type(values)
        arrays.append(pa.array(values, type=typ))
        names.append(c)
    return pa.Table.from_arrays(arrays, names=names)


def write_table(out: Path, table: list[dict[str, Any]], cols: Sequence[str]) -> tuple[Path, Path]:
    """table.csv and table.parquet in `out`, each written whole then renamed over the old."""
    import pyarrow.parquet as pq
    csv_path, pq_path = out / "table.csv", out / "table.parquet"
    tmp = csv_path.with_name(csv_path.name + ".part")
    tmp.write_text(csv_text(table, cols))
    tmp.replace(csv_path)
    tmp = pq_path.with_name(pq_path.name + ".part")
    pq.write_table(arrow_table(table, cols), tmp)
    tmp.replace(pq_path)
    return csv_path, pq_path
