"""The house rules the code keeps: no import cycle, short modules and functions, imports on top.

Read from the source with `ast`, so a rule broken anywhere in `filters/` fails here with the
place named.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

FILTERS = Path(__file__).resolve().parents[1] / "filters"
MAX_MODULE_LINES = 400  # a module longer than this holds more than one idea
MAX_FUNCTION_LINES = 60  # a function longer than this hides named steps
# Optional heavy dependencies (or ones a fast path must not pay for) may be imported where used.
LAZY_IMPORTS = ("pymeshlab", "scipy", "pygltflib", "distributed", "dask", "tqdm", "fast_simplification",
                "robust_laplacian")
# The package's own modules a cached rig must not pay for, imported where the work that needs them
# runs: the mesh preparation's (a cache miss), the skinning methods' (a skin-cache miss), the
# FBX reader's and writer's (an FBX input or output), COMPUTE_TRANS's (a retarget-cache miss, a
# further clip or clip options), the mesh's landmarks (a fit-cache miss), the skin's measures (a
# report asked for) and the fit picture's (--png). tests/test_rig_cli.py checks a cached GLB rig
# loads none of them.
LAZY_MODULES = ("lazyrig.mesh.decimate", "lazyrig.mesh.frame", "lazyrig.mesh.klines", "lazyrig.mesh.recut", "lazyrig.mesh.skeleton",
                "lazyrig.skin.bound", "lazyrig.skin.gaussian", "lazyrig.skin.heat", "lazyrig.skin.limits",
                "lazyrig.formats.fbx_write", "lazyrig.formats.fbx_mesh_read",
                "lazyrig.animate.retarget", "lazyrig.animate.floor", "lazyrig.animate.clip", "lazyrig.report.render",
                "lazyrig.fit.landmarks", "lazyrig.skin.metrics", "lazyrig.skin.smoothing",
                "lazyrig.sparse_graph")  # (cheap itself: its names load scipy's graph routines when asked for)


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for path in sorted(FILTERS.rglob("*.py")):
        parts = list(path.relative_to(FILTERS).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(["lazyrig", *parts])] = path
    return out


def top_level_imports(path: Path, known: set[str]) -> set[str]:
    """The lazyrig modules a module imports when it is loaded (module-level statements only)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("lazyrig"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in known else node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("lazyrig"))
    return {m for m in found if m in known}


def test_no_import_cycle():
    mods = modules()
    graph = {name: top_level_imports(path, set(mods)) for name, path in mods.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name)


def test_modules_are_short():
    long = {str(p.relative_to(FILTERS)): n for p in modules().values()
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_functions_are_short():
    long = []
    for path in modules().values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(FILTERS)}:{node.lineno} {node.name} ({n})")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(long)


def test_imports_are_at_module_top():
    """Imports inside functions only for optional or heavy dependencies (listed above)."""
    inner = []
    for path in modules().values():
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                names = ([node.module or ""] if isinstance(node, ast.ImportFrom)
                         else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
                for name in names:
                    if not (name.split(".")[0] in LAZY_IMPORTS or name in LAZY_MODULES):
                        inner.append(f"{path.relative_to(FILTERS)}:{node.lineno} {name}")
    assert not inner, "imports inside functions of standard or always-needed modules:\n" + "\n".join(inner)


STAGES = ("mesh", "fit", "skin", "animate")  # the method's steps: their tuning lives in thresholds.py
# Literals that are structure, not tuning: counts, halves, signs, axes, degrees, and epsilons.
STRUCTURAL = {0, 1, 2, 3, 4, -1, 0.5, 0.25, 90, 180, 360, 100}
EPSILON = 1e-6  # smaller magnitudes guard divisions, they are not tuned


def tuning_literals(path: Path) -> list[str]:
    """Numeric literals in function bodies that are neither structural nor an epsilon."""
    found = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if (isinstance(node, ast.Constant) and type(node.value) in (int, float)
                    and node.value not in STRUCTURAL and abs(node.value) >= EPSILON):
                found.append(f"{path.relative_to(FILTERS)}:{node.lineno} {node.value!r}")
    return found


@pytest.mark.parametrize("stage", STAGES)
def test_stage_tuning_is_named(stage):
    """Every tuning number of a stage is a named, documented field of its thresholds object."""
    bare = [hit for path in sorted((FILTERS / stage).glob("*.py")) if path.name != "thresholds.py"
            for hit in tuning_literals(path)]
    assert not bare, f"bare tuning literals in {stage}/ (name them in {stage}/thresholds.py):\n" + "\n".join(bare)


def test_every_package_is_installed():
    """pyproject lists every package folder of filters/ (a missing one is left out of a wheel)."""
    import tomllib

    listed = set(tomllib.loads((FILTERS.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {".".join(["lazyrig", *p.parent.relative_to(FILTERS).parts]) for p in FILTERS.rglob("__init__.py")}
    assert folders <= listed, f"package folders missing from pyproject.toml: {sorted(folders - listed)}"


def test_every_asset_is_packaged():
    """Each file of the viewer's assets sits in a folder pyproject lists as a package and matches
    one of that package's package-data globs: a wheel carries it, and setuptools warns of no data
    folder left out of `packages` (one it says later versions would ignore)."""
    import fnmatch
    import tomllib

    setup = tomllib.loads((FILTERS.parent / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed, data = set(setup["packages"]), setup["package-data"]
    assets = FILTERS / "report" / "assets"
    files = [p for p in assets.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert files, f"no assets under {assets}"
    left_out = []
    for path in files:
        package = ".".join(["lazyrig", *path.parent.relative_to(FILTERS).parts])
        if package not in listed or not any(fnmatch.fnmatch(path.name, glob) for glob in data.get(package, ())):
            left_out.append(str(path.relative_to(FILTERS)))
    assert not left_out, f"assets a wheel would leave out (pyproject packages / package-data): {left_out}"
