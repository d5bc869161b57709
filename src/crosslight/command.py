"""The ``crosslight`` command's entry point.

It exists for one thing: a Ctrl-C while the command-line interface is still being imported
(the first second of every call: typer, rich, pydantic, the controllers) ends like one a
moment later, with ``interrupted`` and exit code 130, not with a traceback. Everything else
is :func:`crosslight.cli.main`.
"""

from __future__ import annotations

import sys


def main() -> None:
    try:
        from crosslight.cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
    cli_main()
