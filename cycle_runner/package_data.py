"""Where the files shipped beside the code are: a folder of the checkout, or its copy that
pyproject.toml installs as package data (the FMUs' sources, the robot files, the layouts)."""
from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def shipped_folder(in_checkout: str, installed: str) -> Path:
    """The checkout's folder ``in_checkout`` (relative to the repository root, e.g.
    "scenarios/robots") if this is a checkout, else the installed package data folder
    ``installed`` (relative to the cycle_runner package, e.g. "robots")."""
    checkout = _PACKAGE.parent / in_checkout
    return checkout if checkout.is_dir() else _PACKAGE / installed
