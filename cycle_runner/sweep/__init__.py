"""Sweeps: many runs of one scenario, its fields varied, on Dask's distributed scheduler.

A sweep file (sweeps/*.yaml, docs: spec.py) names a base scenario and axes over its dotted
fields: explicit lists, ranges and seeded random draws, combined as a grid or zipped. Each
generated scenario is validated before anything runs; a run is one task (execute.py), run on a
local cluster of worker processes, an existing cluster (`--scheduler`) or in this process
(`--workers 0`); the results go to one tidy table, CSV and Parquet (table.py), and a report
with figures (report.py). A run's identity is the hash of its generated scenario, so a sweep
run again skips the runs it has.

    spec.py     the sweep file -> runs (overrides, scenario text, identity), validation
    execute.py  one run, as a worker runs it -> its figures per cycle or its failure
    runner.py   serial or Dask execution, progress, Ctrl-C, the per-run result store
    plugin.py   the Dask worker plugin: each worker builds or takes the FMUs once
    table.py    the tidy table (a row per run and cycle), CSV and Parquet
    report.py   report.md and its box plots
    cli.py      `cycle-runner sweep`
"""
