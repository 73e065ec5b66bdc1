"""Run MeshLab `.mlx` filter scripts that mix stock MeshLab filters with LMSA filters.

The file is MeshLab's own XML (`<!DOCTYPE FilterScript><FilterScript><filter name="...">
<Param name= type= value=/></filter>...`). Consecutive stock filters run as one chunk through
pymeshlab (`load_filter_script` + `apply_filter_script` on a temporary .mlx holding exactly
those `<filter>` elements); LMSA filters (by display name) run through the registry.

The whole script is validated before anything runs: an unknown LMSA filter or parameter, a
stock filter pymeshlab does not have (pymeshlab's `load_filter_script` accepts any name and
only fails at apply time with "Something really bad happened", so names are checked here:
display name -> pymeshlab's snake-case name -> its `keys.txt` rename -> `pymeshlab.filter_list()`),
an unknown stock parameter or a value of the wrong type is an InputError naming the file,
line and filter. LMSA string/file parameters may use `${MESH}`, `${MESH_DIR}`, `${MESH_STEM}`,
`${OUT_DIR}`, `${MOTION}` and `${AMC}`; relative LMSA output paths are taken in OUT_DIR.
Stock filter facts and runs are in `lazyrig.meshlab.mlx_stock`.
"""
from __future__ import annotations

import os
import re
import time
import xml.etree.ElementTree as ET
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from lazyrig.errors import InputError, LazyrigError
from lazyrig.meshlab.apply import apply_filter
from lazyrig.meshlab.meshset import load_mesh, mesh_ids, save_layer
from lazyrig.meshlab.mlx_stock import (STOCK_VALUE_CHECKS, pymeshlab_script_name, quiet_stdout, run_stock_chunk,
                                       stock_filter_name, stock_parameter_names)
from lazyrig.meshlab.registry import FilterError, FilterSpec, find_filter

VARIABLES = ("MESH", "MESH_DIR", "MESH_STEM", "OUT_DIR", "MOTION", "AMC")
_OPTIONAL_VARIABLES = ("AMC",)  # an unset optional variable becomes the empty string
_VAR_RE = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")


@dataclass(frozen=True)
class MlxParam:
    name: str
    type: str
    value: str | None
    attrs: dict


@dataclass(frozen=True)
class MlxFilter:
    """One `<filter>` element: display name, parameters, source line, raw XML."""

    name: str
    params: tuple[MlxParam, ...]
    line: int
    xml: str
    lmsa: FilterSpec | None = None
    stock_name: str | None = None  # pymeshlab's Python name for stock filters


@dataclass
class MlxRun:
    """What a run did: one (kind, names, log, seconds) entry per step."""

    script: str
    steps: list[dict] = field(default_factory=list)

    @property
    def log(self) -> str:
        return "\n".join(f"[{s['kind']}] {', '.join(s['filters'])}: {s['log']}".rstrip(": ") for s in self.steps)


# ----------------------------------------------------------------------------- parsing


def _filter_lines(data: bytes, path: str) -> list[int]:
    """Line of each <filter> start tag, in order (ElementTree keeps no line numbers)."""
    lines: list[int] = []
    parser = xml.parsers.expat.ParserCreate()

    def start(name, attrs):
        if name == "filter":
            lines.append(parser.CurrentLineNumber)

    parser.StartElementHandler = start
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise InputError(path, f"not a valid .mlx (XML): {xml.parsers.expat.ErrorString(exc.code)}", exc.lineno) from None
    return lines


def parse_mlx(path: str | os.PathLike) -> list[MlxFilter]:
    """The filters of an .mlx file, LMSA ones resolved to their spec (no validation of params)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(str(p), exc.strerror or "cannot read") from None
    if not data.strip():
        raise InputError(str(p), "file is empty")
    lines = _filter_lines(data, str(p))
    root = ET.fromstring(data)
    if root.tag != "FilterScript":
        raise InputError(str(p), f"root element is <{root.tag}>, expected <FilterScript>", 1)
    out = []
    for k, el in enumerate(root.iter("filter")):
        line = lines[k] if k < len(lines) else None
        name = el.get("name")
        if not name:
            raise InputError(str(p), "<filter> without a name attribute", line)
        params = tuple(MlxParam(q.get("name") or "", q.get("type") or "", q.get("value"), dict(q.attrib)) for q in el.iter("Param"))
        spec = find_filter(name)
        raw = ET.tostring(el, encoding="unicode")
        out.append(MlxFilter(name, params, line or 0, raw, spec, None))
    if not out:
        raise InputError(str(p), "the script has no <filter> elements")
    return out


# ----------------------------------------------------------------------------- validation


def _substitute(value: str, variables: dict, path: str, line: int, where: str) -> str:
    def repl(m):
        key = m.group(1)
        if key not in VARIABLES:
            raise InputError(path, f"{where}: unknown variable ${{{key}}} (known: {', '.join(VARIABLES)})", line)
        if variables.get(key) in (None, ""):
            if key in _OPTIONAL_VARIABLES:
                return ""
            hint = " (give --motion)" if key == "MOTION" else " (give --amc)" if key == "AMC" else ""
            raise InputError(path, f"{where}: ${{{key}}} is not set for this run{hint}", line)
        return str(variables[key])

    return _VAR_RE.sub(repl, value)


def validate(filters: list[MlxFilter], path: str, variables: dict | None = None) -> list[MlxFilter]:
    """Check every filter and parameter; returns the filters with LMSA params resolved.

    Raises InputError (file, line, filter, parameter) on the first problem."""
    variables = dict(variables or {})
    checked = []
    for f in filters:
        if f.name.lower().startswith("lmsa") and f.lmsa is None:
            raise InputError(path, f"unknown LMSA filter {f.name!r}", f.line)
        if f.lmsa is not None:
            resolved = {}
            for q in f.params:
                spec = f.lmsa.param(q.name)
                if spec is None:
                    known = ", ".join(p.name for p in f.lmsa.params)
                    raise InputError(path, f"filter {f.name!r}: unknown parameter {q.name!r} (known: {known})", f.line)
                value = q.value if q.value is not None else ""
                if spec.type in ("string", "file_open", "file_save"):
                    value = _substitute(value, variables, path, f.line, f"filter {f.name!r}, parameter {q.name!r}")
                    if spec.type == "file_save" and value and not os.path.isabs(value) and variables.get("OUT_DIR"):
                        value = os.path.join(str(variables["OUT_DIR"]), value)
                try:
                    resolved[spec.name] = spec.coerce(value, f.lmsa.name)
                except FilterError as exc:
                    raise InputError(path, str(exc), f.line) from None
            checked.append((f, f.lmsa.resolve(resolved)))
            continue
        stock = stock_filter_name(f.name)
        if stock is None:
            raise InputError(path, f"unknown filter {f.name!r}: neither an LMSA filter nor a MeshLab filter pymeshlab knows "
                             f"(looked for {pymeshlab_script_name(f.name)!r})", f.line)
        known = stock_parameter_names(stock)
        for q in f.params:
            if known is not None and q.name.lower() not in known:
                raise InputError(path, f"filter {f.name!r} ({stock}): unknown parameter {q.name!r} "
                                 f"(known: {', '.join(sorted(known)) or 'none'})", f.line)
            check = STOCK_VALUE_CHECKS.get(q.type)
            if check is not None and (q.value is None or not check(q.value)):
                raise InputError(path, f"filter {f.name!r}: parameter {q.name!r} of type {q.type} has value {q.value!r}", f.line)
        checked.append((MlxFilter(f.name, f.params, f.line, f.xml, None, stock), None))
    return checked


def chunks(checked: list) -> list[tuple[str, list]]:
    """Group validated filters into ("stock", [...]) runs and single ("lmsa", [(f, params)]) steps."""
    out: list[tuple[str, list]] = []
    for f, params in checked:
        if f.lmsa is None:
            if out and out[-1][0] == "stock":
                out[-1][1].append((f, None))
            else:
                out.append(("stock", [(f, None)]))
        else:
            out.append(("lmsa", [(f, params)]))
    return out


def mlx_variables(mesh_path: str | None = None, out_dir: str | None = None, motion: str | None = None,
                  amc: str | None = None) -> dict:
    """The ${...} variables of a run."""
    v: dict = {"OUT_DIR": out_dir, "MOTION": motion, "AMC": amc}
    if mesh_path:
        mp = Path(mesh_path)
        v.update(MESH=str(mp), MESH_DIR=str(mp.parent), MESH_STEM=mp.stem)
    return v


def check_mlx(script: str | os.PathLike, variables: dict | None = None) -> list[tuple[str, list]]:
    """Parse and validate a script; its run plan. Nothing is applied."""
    path = str(script)
    return chunks(validate(parse_mlx(path), path, variables))


def run_mlx(script: str | os.PathLike, ms, variables: dict | None = None) -> MlxRun:
    """Validate the whole script, then apply it to the MeshSet `ms` chunk by chunk."""
    plan = check_mlx(script, variables)
    run = MlxRun(str(script))
    for kind, items in plan:
        t0 = time.perf_counter()
        if kind == "stock":
            if ms.mesh_number() == 0 and not items[0][0].stock_name.startswith("create_"):
                raise LazyrigError(f"{script}: stock filters need a mesh; load one first")
            log = run_stock_chunk(ms, [f for f, _ in items])
        else:
            f, params = items[0]
            log = apply_filter(ms, f.lmsa.name, **params)["log"]
        run.steps.append({"kind": kind, "filters": [f.name for f, _ in items], "log": log,
                          "seconds": round(time.perf_counter() - t0, 4)})
    return run


def run_mlx_on_file(script: str | os.PathLike, mesh_path: str | os.PathLike, out_dir: str | os.PathLike,
                    motion: str | None = None, amc: str | None = None, save_layers: bool = True) -> tuple[MlxRun, list[str]]:
    """Load `mesh_path`, run `script` on it and (optionally) save every layer as PLY in `out_dir`."""
    import pymeshlab

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    variables = mlx_variables(str(mesh_path), str(out), motion, amc)
    check_mlx(script, variables)  # fail before loading anything
    mp = Path(mesh_path)
    if not mp.is_file():
        raise InputError(str(mp), "no such file")
    if mp.stat().st_size == 0:
        raise InputError(str(mp), "file is empty")
    ms = pymeshlab.MeshSet()
    try:
        with quiet_stdout():
            load_mesh(ms, str(mp))
    except Exception as exc:
        raise InputError(str(mp), f"cannot read mesh: {exc}") from None
    run = run_mlx(script, ms, variables)
    saved = []
    if save_layers:
        for k, mid in enumerate(mesh_ids(ms)):
            label = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(ms.mesh(mid).label()).stem) or "layer"
            target = out / f"{k:02d}_{label}.ply"
            with quiet_stdout():
                save_layer(ms, target, mid)
            saved.append(str(target))
    return run, saved
