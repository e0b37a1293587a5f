"""The Dask worker plugin (imported only when a sweep runs on Dask)."""
from __future__ import annotations

from distributed import WorkerPlugin

from .execute import heap_like_a_plain_process, warm_fmus


class WarmFMUs(WorkerPlugin):
    """Each worker (those there now and any that join later) builds or takes the FMUs from
    its cache once, before its first run, so runs neither wait for nor race to compile them,
    and gets the heap behaviour of a plain process (execute.heap_like_a_plain_process)."""

    name = "cycle-runner-fmus"

    def __init__(self, ndofs: tuple[int, ...]):
        self.ndofs = tuple(ndofs)

    def setup(self, worker) -> None:
        heap_like_a_plain_process()
        warm_fmus(self.ndofs)
