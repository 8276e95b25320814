"""auv-launch's exit codes and its one-line error, shared by its configuration, processes and supervision."""

from __future__ import annotations

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_COLLISION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class LaunchError(Exception):
    """A run that cannot start or go on: ``str(self)`` is the one line auv-launch prints, ``code`` its exit code."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code
