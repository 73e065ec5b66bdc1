"""The code of the methods `dataclasses` generates, compiled once and kept for the next `lazyrig rig`
process of its own, as Python keeps a module's bytecode in __pycache__.

Every dataclass the rig's modules define has its __init__, __repr__, __eq__, __hash__ and (frozen)
__setattr__ / __delattr__ written as source text by `dataclasses` and compiled by `exec(text)`
when its module is imported: a cold or cached makehuman_base rig imports ~35 of them, ~60 % of
their creation time (9-17 ms of CPU, the loaded 2-core machine) spent compiling ~170 small
texts that are the same in every run. Here `dataclasses`' `exec` is one that looks the text up
among the code objects compiled by an earlier process (kept, marshalled, beside this module's
bytecode) and compiles only a text it has not seen, exactly as `exec` would (filename
"<string>", no inherited future flags: the code `dataclasses` would run, the same methods).
The kept file is read once, written (atomically, only when a text was new, and never while
bytecode writing is off: PYTHONDONTWRITEBYTECODE, `-B`) when the process ends.
"""
from __future__ import annotations

import builtins
import marshal
import os
import sys
from importlib.util import MAGIC_NUMBER
from pathlib import Path

# Texts kept at most: the rig's dataclasses need ~170; beyond this the file starts afresh (a
# long-lived checkout whose classes changed many times). Not tuning: a bound on the file.
MAX_ENTRIES = 4096


def default_path() -> Path:
    """The kept file: beside this module's compiled bytecode, named for this interpreter."""
    return Path(__file__).resolve().parent / "__pycache__" / f"dataclass_code.{sys.implementation.cache_tag}.bin"


class CodeCache:
    """Source text -> code object, read from `path` (an unreadable, foreign or damaged file: empty)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.codes: dict[str, object] = {}
        self.new = 0
        try:
            data = path.read_bytes()
            if data[: len(MAGIC_NUMBER)] == MAGIC_NUMBER:
                codes = marshal.loads(data[len(MAGIC_NUMBER):])
                if isinstance(codes, dict):
                    self.codes = codes
        except (OSError, ValueError, EOFError, TypeError):
            self.codes = {}

    def exec(self, source, globals=None, locals=None):  # noqa: A002 (the builtin's own names)
        """builtins.exec of `source`, a text compiled once (as exec compiles it) and then kept."""
        if isinstance(source, str):
            code = self.codes.get(source)
            if code is None:
                code = compile(source, "<string>", "exec", dont_inherit=True)
                self.codes[source] = code
                self.new += 1
            source = code
        return builtins.exec(source, globals, locals)

    def save(self) -> bool:
        """Write the kept file when a text was new and bytecode may be written; whether it wrote."""
        if not self.new or sys.dont_write_bytecode:
            return False
        codes = self.codes if len(self.codes) <= MAX_ENTRIES else {}
        tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(exist_ok=True)
            tmp.write_bytes(MAGIC_NUMBER + marshal.dumps(codes))
            os.replace(tmp, self.path)  # a concurrent process reads the old file or this one, whole
        except (OSError, ValueError):
            try:
                tmp.unlink()
            except OSError:
                pass
            return False
        self.new = 0
        return True


def install(path: Path | None = None) -> CodeCache | None:
    """`dataclasses` given the caching exec (its module global, before the builtin), the kept file
    written at exit; None (nothing changed) when `dataclasses` already has an exec of its own."""
    import atexit
    import dataclasses

    if "exec" in vars(dataclasses):
        return None
    cache = CodeCache(path or default_path())
    dataclasses.exec = cache.exec
    atexit.register(cache.save)
    return cache
