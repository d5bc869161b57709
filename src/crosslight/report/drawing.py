"""Where a report's figures are drawn: here, one after another, or in worker processes.

A report is text and tables composed in one pass, and figures, each a module-level function
of :mod:`crosslight.report.figures` that writes one PNG to a path it is given. The text does
not need the pixels, only the paths, so the figures can be drawn anywhere while the text is
composed, as long as every file is written before the HTML (which embeds them) is rendered:
:func:`figure_drawer` is that place. With several processes (``compare --jobs``, ``report
--jobs``) each figure is drawn in one of them; the files are the same as drawn here (a test
compares them byte for byte).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Protocol


class FigureDrawer(Protocol):
    """Draws ``figure(*args, **kwargs)``, a figure function writing its file, now or before
    the block that made the drawer ends."""

    def draw(self, figure: Callable[..., object], *args: Any, **kwargs: Any) -> None: ...


class DrawHere:
    """Each figure at once, in this process."""

    def draw(self, figure: Callable[..., object], *args: Any, **kwargs: Any) -> None:
        figure(*args, **kwargs)


class DrawInProcesses:
    """Each figure in one of the ``pool``'s processes. Its arguments are serialised when the
    figure is asked for, so what the caller changes afterwards does not reach the drawing."""

    def __init__(self, pool: ProcessPoolExecutor) -> None:
        self._pool = pool
        self._pending: list[Future[None]] = []

    def draw(self, figure: Callable[..., object], *args: Any, **kwargs: Any) -> None:
        call = pickle.dumps((figure, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
        self._pending.append(self._pool.submit(_draw_pickled, call))

    def finish(self) -> None:
        """Wait for every figure, in the order asked; the first failure is raised."""
        for pending in self._pending:
            pending.result()


def _draw_pickled(call: bytes) -> None:
    figure, args, kwargs = pickle.loads(call)  # made by this process's parent
    figure(*args, **kwargs)


def _ignore_interrupts() -> None:
    # A terminal's Ctrl-C reaches the whole process group: the caller stops the report.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def figure_drawer(jobs: int) -> Iterator[FigureDrawer]:
    """Where the figures asked for inside the block are drawn: here with ``jobs`` 1, else in
    up to ``jobs`` spawned processes (at most one per core: matplotlib keeps global state,
    which a fresh process does not share with the caller). Every figure's file exists when the block
    ends without an error; a figure's error is raised there."""
    workers = min(jobs, os.cpu_count() or 1)
    if workers <= 1:
        yield DrawHere()
        return
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_ignore_interrupts)
    drawer = DrawInProcesses(pool)
    try:
        yield drawer
        drawer.finish()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
