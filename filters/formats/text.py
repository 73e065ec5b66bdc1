"""Reading motion files as text, with the errors every format gives the same way."""
from __future__ import annotations

from pathlib import Path

from lazyrig.errors import InputError


def read_motion_bytes(path: str | Path, empty_line: int | None = 1) -> bytes:
    """The file's bytes; InputError for missing, unreadable or empty files (an empty file's
    error names `empty_line`, None for binary formats)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError(str(p), "no such file") from None
    except IsADirectoryError:
        raise InputError(str(p), "is a directory, not a file") from None
    except OSError as exc:
        raise InputError(str(p), f"cannot read: {exc.strerror or exc}") from None
    if not data or data.isspace():  # blank (no stripped copy of the file)
        raise InputError(str(p), "empty file", empty_line)
    return data


def decode_motion_text(data: bytes) -> str:
    """UTF-8, else Latin-1 (old exporters write Latin-1 names)."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def read_motion_text(path: str | Path) -> str:
    """The file's text; InputError for missing, unreadable or empty files."""
    return decode_motion_text(read_motion_bytes(path))
