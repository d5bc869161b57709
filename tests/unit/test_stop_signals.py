"""Stop signals while a child process starts: held back and delivered, never lost."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from multiprocessing.connection import Connection
from types import FrameType

import pytest

from crosslight.experiment import scheduler


@pytest.mark.parametrize("other_thread", [False, True])
def test_a_stop_signal_while_a_child_starts_is_delivered_after_not_lost(
    other_thread: bool,
) -> None:
    """Also when another thread (a progress display's) takes it: a mask is per thread."""
    got: list[int] = []

    def record(signum: int, frame: FrameType | None) -> None:
        got.append(signum)

    previous = signal.signal(signal.SIGHUP, record)
    done = threading.Event()
    waiting = threading.Thread(target=done.wait, daemon=True)
    if other_thread:
        waiting.start()
    try:
        with scheduler._signals_held():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)  # time for another thread to take it and the handler to run
            assert got == []  # held back while the child starts
        assert got == [signal.SIGHUP]  # and delivered once it has
    finally:
        done.set()
        signal.signal(signal.SIGHUP, previous)


def _report_mask(pipe: Connection) -> None:
    held = set(signal.pthread_sigmask(signal.SIG_BLOCK, []))
    scheduler.child_stop_signals()
    after = set(signal.pthread_sigmask(signal.SIG_BLOCK, []))
    pipe.send((sorted(held), sorted(after)))


def test_a_child_starts_with_the_stop_signals_held_until_it_releases_them() -> None:
    context = multiprocessing.get_context("spawn")
    parent_end, child_end = context.Pipe()
    process = context.Process(target=_report_mask, args=(child_end,))
    with scheduler._signals_held():
        process.start()
    held, after = parent_end.recv()
    process.join(timeout=30)
    stops = set(scheduler.STOP_SIGNALS)
    assert stops <= set(held)
    assert not stops & set(after)
    # and the parent takes them again once the child has started
    assert not stops & set(signal.pthread_sigmask(signal.SIG_BLOCK, []))
