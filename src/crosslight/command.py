"""The ``crosslight`` command's entry point.

It does three things around :func:`crosslight.cli.main`:

- a Ctrl-C while the command-line interface is still being imported (the first part of
  every call: typer, rich, pydantic, the controllers) ends like one a moment later, with
  ``interrupted`` and exit code 130, not with a traceback;
- the garbage collector is off while the interface is imported: every object an import
  makes lives on, so the collections it would run are wasted work (~40 ms of every call);
  the objects are then moved out of its sight (``gc.freeze``) and it is switched on again;
- a command that finished (with any exit code) ends the process without the interpreter's
  tear-down: its exit functions run and stdout and stderr are flushed, but the modules are
  not torn down one by one and the native libraries' destructors (libsumo's, pyarrow's) do
  not run (~80 ms of every ``crosslight run``, docs/benchmarks.md). Every file a command
  writes is closed by then; if another thread is still alive, the normal exit waits for it.

``main`` therefore never returns: call :func:`crosslight.cli.main` to run the interface in
a process that goes on (the tests do).
"""

from __future__ import annotations

import atexit
import gc
import os
import sys
import threading
from typing import NoReturn

# What Python itself exits with when it cannot flush stdout at the end (a closed pipe).
_FLUSH_FAILED = 120


def main() -> NoReturn:
    gc.disable()
    try:
        from crosslight.cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
    finally:
        gc.freeze()
        gc.enable()
    try:
        cli_main()
    except SystemExit as exc:
        _end_process(exc.code)
    _end_process(0)


def _end_process(code: object) -> NoReturn:
    """Exit with ``code`` (what ``sys.exit`` takes) as the interpreter would, minus its
    tear-down."""
    if threading.active_count() > 1:  # the normal exit joins them
        raise SystemExit(code)
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # sys.exit("message"): printed, exit code 1
        sys.stderr.write(f"{code}\n")
        status = 1
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            status = status or _FLUSH_FAILED
    os._exit(status & 0xFF)
