"""The ``crosslight`` command's entry point: a Ctrl-C while the CLI is still importing."""

from __future__ import annotations

import subprocess
import sys

# A finder that raises KeyboardInterrupt when crosslight.cli is imported: what a Ctrl-C
# during the import of the command-line interface does, at a known moment.
_INTERRUPTED_IMPORT = """
import sys

class CtrlCOnImport:
    def find_spec(self, name, path=None, target=None):
        if name == "crosslight.cli":
            raise KeyboardInterrupt
        return None

sys.meta_path.insert(0, CtrlCOnImport())
from crosslight.command import main
main()
"""


def test_ctrl_c_while_the_cli_imports_says_interrupted_without_a_traceback() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _INTERRUPTED_IMPORT],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 130
    assert proc.stderr.strip() == "interrupted"
    assert "Traceback" not in proc.stderr


def test_the_entry_point_runs_the_cli() -> None:
    code = "import sys; sys.argv = ['crosslight', '--version']\n"
    code += "from crosslight.command import main\nmain()\n"
    proc = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert "crosslight" in proc.stdout.lower()


def _entry_point(*args: str, prelude: str = "") -> subprocess.CompletedProcess[str]:
    code = f"import sys; sys.argv = ['crosslight', *{list(args)!r}]\n{prelude}"
    code += "from crosslight.command import main\nmain()\nprint('not reached')\n"
    return subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60
    )


def test_the_entry_point_ends_the_process_with_the_commands_exit_code_and_output() -> None:
    """It skips the interpreter's tear-down, not the exit code, the exit functions or the
    buffered output."""
    prelude = "import atexit; atexit.register(lambda: print('exit functions ran'))\n"
    proc = _entry_point("run", "--scenario", "atlantis", prelude=prelude)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: unknown scenario 'atlantis'")
    assert proc.stdout == "exit functions ran\n"


def test_with_another_thread_alive_the_entry_point_exits_normally() -> None:
    # the thread ends only once the main thread has ended, as the interpreter's normal exit
    # lets it (whatever the command takes); an os._exit would cut it off
    prelude = (
        "import threading\n"
        "threading.Thread(\n"
        "    target=lambda: (threading.main_thread().join(), print('thread done', flush=True))\n"
        ").start()\n"
    )
    proc = _entry_point("--version", prelude=prelude)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "thread done"
