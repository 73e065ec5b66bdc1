"""Error types shared by the library and the command line.

Every error a user can cause names the file (and line, where there is one) and says what is
wrong; the CLI maps the class to an exit code and prints the message without a traceback.
"""
from __future__ import annotations


class LazyrigError(Exception):
    """Base class: an expected failure with a message meant for the user."""

    exit_code = 1


class InputError(LazyrigError):
    """Malformed or unreadable input file (exit code 2)."""

    exit_code = 2

    def __init__(self, path: str | None, message: str, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.message = message
        where = self.path or "<input>"
        if line is not None:
            where = f"{where}:{line}"
        super().__init__(f"{where}: {message}")


class RefusedError(LazyrigError):
    """Well-formed input that the method cannot handle, e.g. a mesh that is not a standing
    humanoid or a motion skeleton that is not humanoid (exit code 3)."""

    exit_code = 3

    def __init__(self, path: str | None, reason: str):
        self.path = None if path is None else str(path)
        self.reason = reason
        super().__init__(f"{self.path or '<input>'}: refused: {reason}")


class OutputError(LazyrigError):
    """An output that cannot be written (exit code 2)."""

    exit_code = 2

    def __init__(self, path: str, message: str):
        self.path = str(path)
        self.message = message
        super().__init__(f"{self.path}: cannot write: {message}")
