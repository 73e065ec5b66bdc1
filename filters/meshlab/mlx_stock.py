"""What pymeshlab knows of MeshLab's stock filters (names, parameters, value types) and how a
run of them goes through its own script machinery, with its C-level chatter silenced."""
from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import re
import sys
import tempfile
from pathlib import Path

from lazyrig.errors import LazyrigError


def _flush_c_stdout() -> None:
    """Flush C stdio buffers, so what C code printed lands before a descriptor is restored."""
    try:
        ctypes.CDLL(None).fflush(None)
    except Exception:
        pass


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level stdout and stderr (pymeshlab's script loader prints 'Reading filter with
    name ...' on stderr); Python exceptions still propagate."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real descriptors
        yield
        return
    with open(os.devnull, "wb") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            _flush_c_stdout()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _capture_stdout(fn, *args) -> str:
    """What `fn(*args)` prints on C-level stdout, as text."""
    sys.stdout.flush()
    fd = os.dup(1)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        try:
            fn(*args)
        finally:
            sys.stdout.flush()
            _flush_c_stdout()
            os.dup2(fd, 1)
            os.close(fd)
        sink.seek(0)
        return sink.read().decode("utf-8", "replace")


def pymeshlab_script_name(display_name: str) -> str:
    """The name pymeshlab gives a filter read from an .mlx (its `print_filter_script` name):
    lower case, runs of non-alphanumerics as one underscore."""
    return re.sub(r"[^a-z0-9]+", "_", display_name.lower()).strip("_")


@functools.lru_cache(maxsize=1)
def _renames() -> dict[str, str]:
    """pymeshlab's renames of old filter names (its keys.txt): old -> new."""
    import pymeshlab

    keys = Path(pymeshlab.__file__).with_name("keys.txt")
    out: dict[str, str] = {}
    if keys.is_file():
        for line in keys.read_text().splitlines():
            parts = line.split()
            if len(parts) == 2:
                out[parts[0]] = parts[1]
    return out


@functools.lru_cache(maxsize=1)
def _stock_filters() -> frozenset[str]:
    """Every stock filter pymeshlab has, by Python name."""
    import pymeshlab

    return frozenset(pymeshlab.filter_list())


def stock_filter_name(display_name: str) -> str | None:
    """pymeshlab's Python name of the stock MeshLab filter with this display name, or None."""
    old = pymeshlab_script_name(display_name)
    new = _renames().get(old, old)
    return new if new in _stock_filters() else None


@functools.lru_cache(maxsize=512)
def stock_parameter_names(python_name: str) -> frozenset[str] | None:
    """Lower-case parameter names of a stock filter (from print_filter_parameter_list), or None
    when pymeshlab cannot list them."""
    import pymeshlab

    try:
        text = _capture_stdout(pymeshlab.print_filter_parameter_list, python_name)
    except Exception:
        return None
    marker = "list of parameter names:"
    if marker not in text:
        return None
    names = set()
    for line in text.split(marker, 1)[1].splitlines():
        m = re.match(r"^\t([A-Za-z0-9_]+) : ", line)
        if m:
            names.add(m.group(1).lower())
    return frozenset(names)


STOCK_VALUE_CHECKS = {
    "RichInt": lambda v: re.fullmatch(r"\s*[-+]?\d+\s*", v) is not None,
    "RichEnum": lambda v: re.fullmatch(r"\s*\d+\s*", v) is not None,
    "RichFloat": lambda v: _is_float(v),
    "RichAbsPerc": lambda v: _is_float(v),
    "RichDynamicFloat": lambda v: _is_float(v),
    "RichBool": lambda v: v.strip().lower() in ("true", "false", "0", "1"),
}


def _is_float(v: str) -> bool:
    """Whether `v` reads as a number."""
    try:
        float(v)
        return True
    except ValueError:
        return False

def _stock_script_text(filters: list) -> str:
    """An .mlx holding exactly these `<filter>` elements."""
    body = "\n".join(" " + f.xml.strip() for f in filters)
    return f"<!DOCTYPE FilterScript>\n<FilterScript>\n{body}\n</FilterScript>\n"


# ----------------------------------------------------------------------------- running


def run_stock_chunk(ms, filters: list) -> str:
    """Apply consecutive stock filters through pymeshlab's own script machinery."""
    with tempfile.TemporaryDirectory(prefix="lazyrig_mlx_") as tmp:
        script = Path(tmp) / "chunk.mlx"
        script.write_text(_stock_script_text(filters))
        try:
            with quiet_stdout():
                ms.load_filter_script(str(script))
                ms.apply_filter_script()
        except Exception as exc:
            names = ", ".join(f.name for f in filters)
            raise LazyrigError(f"MeshLab filter run failed ({names}): {exc}") from None
        finally:
            with contextlib.suppress(Exception):
                ms.clear_filter_script()
    m = ms.current_mesh()
    return f"current layer {m.label()!r}: {m.vertex_number()} vertices, {m.face_number()} faces"


