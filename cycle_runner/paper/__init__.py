"""`cycle-runner paper`: the source paper's study in one command.

Runs every control law (cycle_runner.laws.LAWS) on every case of the paper
(scenarios/paper/), and writes a report folder: report.md with a table per case,
figures in the manner of the paper's, a Table-2-style cost table measured inside the
controller FMU, a sensitivity sweep of the gains the paper does not give, and a verdict
for every claim (cycle_runner.paper.claims).

Modules: cases (which scenarios, the quick mode), runs (one case and law, in process),
sweep (the sensitivity sweep), timing (Table 2), claims (the claim list and its verdicts),
figures, report (report.md), cli (the command).
"""
