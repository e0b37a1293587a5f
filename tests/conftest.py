"""Test-wide settings: the FMUs are compiled with -Werror here (and in CI), never in a
user's build (cycle_runner.fmus.werror)."""
import os

os.environ.setdefault("CYCLE_RUNNER_WERROR", "1")
