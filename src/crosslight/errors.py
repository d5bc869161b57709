"""Errors a user can fix. The CLI turns each into one line on stderr and exit code 2."""


class CrosslightError(Exception):
    """A problem with the user's input or environment, with the fix in its message."""


class ScenarioError(CrosslightError):
    """A scenario that cannot be found, built or read."""


class NetworkError(CrosslightError):
    """A network file that is missing, malformed or unusable (e.g. no traffic lights)."""


class SumoNotFoundError(CrosslightError):
    """SUMO's binaries or Python bindings are not installed."""


class ConfigError(CrosslightError):
    """A bad option value."""


class Stopped(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP arrived: stop like Ctrl-C, exit 128 + ``signum``. (Here, in
    the module everything imports first, so a signal handler never has to import it while
    an import is under way.)"""

    def __init__(self, signum: int = 2) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def error_line(exc: BaseException) -> str:
    """One line naming what went wrong (a user error's message; otherwise its type too)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, CrosslightError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
