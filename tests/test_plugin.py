"""libfilter_lmsa.so, the native MeshLab plugin: pymeshlab variant (and the GUI variant when built).

Each check runs in its own Python process (pymeshlab.load_plugin is process-wide and a broken
plugin must not take pytest down). Skips with the reason when the plugin is not built
(`plugin/build.sh`, or `.ci/build_plugin` in CI).

The C++ marshalling is checked against tests/plugin_mock/lmsa_mock.py (LAZYRIG_NATIVE_MODULE),
which answers every real filter name with values derived from what it received; the real
filters are then checked against lazyrig's own pymeshlab route.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SHARED

PLUGIN = REPO / "plugin" / "build" / "pymeshlab" / "libfilter_lmsa.so"
GUI_PLUGIN = REPO / "plugin" / "build" / "meshlab-gui" / "libfilter_lmsa.so"
GUI_MESHLAB = REPO / "plugin" / "_build" / "meshlab-gui-app" / "src" / "distrib" / "meshlab"
MOCK_DIR = REPO / "tests" / "plugin_mock"

needs_plugin = pytest.mark.skipif(
    not PLUGIN.exists(),
    reason=f"{PLUGIN.relative_to(REPO)} not built: run plugin/build.sh (needs cmake, g++, ninja, "
    "qtbase5-dev, libqt5opengl5-dev, libglew-dev, libeigen3-dev, libglu1-mesa-dev)",
)


def run_python(code: str, tmp_path: Path, mock: bool = False, timeout: int = 600) -> dict:
    """Run `code` in a fresh interpreter with the plugin loaded; it prints one JSON line last."""
    env = dict(os.environ)
    if mock:
        env["LAZYRIG_NATIVE_MODULE"] = "lmsa_mock"
        env["LMSA_MOCK_ECHO"] = str(tmp_path / "echo.jsonl")
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(MOCK_DIR), env.get("PYTHONPATH")]))
    prelude = textwrap.dedent(f"""
        import json, sys
        import numpy as np
        import pymeshlab
        pymeshlab.load_plugin({str(PLUGIN)!r})
    """)
    proc = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise AssertionError(f"subprocess failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def echoes(tmp_path: Path) -> list[dict]:
    path = tmp_path / "echo.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def registry():
    from lazyrig.meshlab.registry import list_filters

    return list_filters()


@needs_plugin
def test_native_filters_have_the_registry_names_parameters_and_defaults(tmp_path):
    got = run_python("""
        ms = pymeshlab.MeshSet()
        ms.create_cube()
        from lazyrig.meshlab.registry import list_filters
        out = {}
        for spec in list_filters():
            out[spec.name] = {k: (v if isinstance(v, (bool, int, float, str)) else str(v))
                              for k, v in ms.filter_parameter_values(spec.name).items()}
        print(json.dumps(out))
    """, tmp_path)
    specs = registry()
    assert set(got) == {s.name for s in specs}
    for spec in specs:
        values = got[spec.name]
        assert list(values) == [p.name for p in spec.params], spec.name
        for p in spec.params:
            v = values[p.name]
            if p.type == "enum":
                assert v == p.choices.index(p.default), (spec.name, p.name)
            elif p.type == "float":
                assert v == pytest.approx(p.default, rel=1e-6), (spec.name, p.name)
            else:
                assert v == p.default and type(v) is type(p.default), (spec.name, p.name, v)


@needs_plugin
def test_layers_attributes_quality_colours_and_params_cross_the_boundary(tmp_path):
    got = run_python("""
        ms = pymeshlab.MeshSet()
        ms.create_sphere(subdiv=2)
        body = ms.current_mesh()
        body.add_vertex_custom_scalar_attribute(np.arange(body.vertex_number(), dtype=float), "mine")
        ms.create_cube()            # a second layer, not current
        ms.set_current_mesh(0)
        before = ms.current_mesh().vertex_matrix().copy()
        ms.apply_filter("save_rigged_mesh", motion_path="walk.bvh", output_path="o.fbx", format="fbx",
                        face_budget=1234, cache_dir="cache dir")
        out = {"n": ms.mesh_number(), "current": ms.current_mesh_id()}
        m0, m2 = ms.mesh(0), ms.mesh(2)
        out["labels"] = [ms.mesh(i).label() for i in range(ms.mesh_number())]
        out["body_same"] = bool(np.array_equal(m0.vertex_matrix(), before))
        out["quality_ok"] = bool(np.allclose(m0.vertex_scalar_array(), 2 * before[:, 1]))
        red = before[:, 0] > 0
        c = m0.vertex_color_matrix()
        out["colour_ok"] = bool(np.allclose(c[red], [1, 0, 0, 1]) and np.allclose(c[~red], [0, 0, 1, 1]))
        out["mine_kept"] = bool(np.array_equal(m0.vertex_custom_scalar_attribute_array("mine"), np.arange(len(before))))
        out["height_ok"] = bool(np.allclose(m0.vertex_custom_scalar_attribute_array("echo_height"), before[:, 1]))
        out["new_vertices"] = m2.vertex_matrix().tolist()
        out["new_edges"] = m2.edge_matrix().tolist()
        out["new_rank"] = m2.vertex_custom_scalar_attribute_array("rank").tolist()
        out["centroid"] = before.mean(axis=0).tolist()
        print(json.dumps(out))
    """, tmp_path, mock=True)
    assert got["n"] == 3 and got["current"] == 0  # new layer behind, current unchanged
    assert got["labels"][2] == "echo_save_rigged_mesh"
    assert got["body_same"] and got["quality_ok"] and got["colour_ok"]
    assert got["mine_kept"] and got["height_ok"]
    k = 3  # two layers in, so the mock adds 3 points
    expected = [[got["centroid"][0], got["centroid"][1] + 0.1 * i, got["centroid"][2]] for i in range(k)]
    assert np.allclose(got["new_vertices"], expected, rtol=0, atol=1e-12)
    assert got["new_edges"] == [[0, 1], [1, 2]]
    assert got["new_rank"] == [0.0, 1.0, 2.0]

    (echo,) = echoes(tmp_path)
    assert echo["filter"] == "save_rigged_mesh" and echo["current"] == 0
    assert echo["params"] == {"motion_path": "walk.bvh", "amc_path": "", "output_path": "o.fbx",
                              "format": "fbx", "report_path": "", "face_budget": 1234,
                              "cache_dir": "cache dir"}
    sphere, cube = echo["layers"]
    assert (sphere["n_faces"], sphere["n_edges"], cube["n_vertices"], cube["n_faces"]) == (320, 0, 8, 12)
    assert sphere["attributes"] == ["mine"] and not sphere["has_quality"]
    assert (sphere["vertices_dtype"], sphere["faces_dtype"]) == ("float64", "int32")


@needs_plugin
def test_float_parameters_reach_python_as_typed(tmp_path):
    """MeshLab stores float parameters as C++ float; the plugin hands Python the decimal typed."""
    run_python("""
        ms = pymeshlab.MeshSet()
        ms.create_cube()
        ms.apply_filter("compute_candidate_skeleton", add_klines=True, face_budget=0)
        print("{}")
    """, tmp_path, mock=True)
    (echo,) = echoes(tmp_path)
    assert echo["params"] == {"add_klines": True, "face_budget": 0, "cache_dir": ""}


@needs_plugin
def test_python_failure_is_a_meshlab_error_naming_the_filter(tmp_path):
    got = run_python("""
        ms = pymeshlab.MeshSet()
        ms.create_cube()
        try:
            ms.apply_filter("compute_skin_weights", show_joint="__raise__")
            print(json.dumps({"raised": None}))
        except pymeshlab.PyMeshLabException as exc:
            print(json.dumps({"raised": str(exc), "n": ms.mesh_number()}))
    """, tmp_path, mock=True)
    assert got["raised"] and "compute_skin_weights" in got["raised"]
    assert "mock failure requested by show_joint" in got["raised"]
    assert got["n"] == 1  # nothing was added


@needs_plugin
def test_a_mesh_with_removed_vertices_arrives_compacted_and_is_updated_in_place(tmp_path):
    got = run_python("""
        ms = pymeshlab.MeshSet()
        ms.create_sphere(subdiv=2)
        ms.compute_selection_by_condition_per_vertex(condselect="y > 0")
        ms.meshing_remove_selected_vertices()
        m = ms.current_mesh()
        v = m.vertex_matrix().copy()
        ms.apply_filter("generate_candidate_joints")
        m = ms.current_mesh()
        print(json.dumps({"n": len(v), "faces": m.face_number(), "max_index": int(m.face_matrix().max()),
                          "quality_ok": bool(np.allclose(m.vertex_scalar_array(), 2 * v[:, 1])),
                          "same": bool(np.array_equal(m.vertex_matrix(), v))}))
    """, tmp_path, mock=True)
    (echo,) = echoes(tmp_path)
    (layer,) = echo["layers"]
    assert layer["n_vertices"] == got["n"] < 162 and layer["n_faces"] == got["faces"]
    assert got["max_index"] < got["n"] and got["quality_ok"] and got["same"]


@needs_plugin
def test_mlx_recorded_with_the_native_filters_replays(tmp_path):
    specs = registry()
    got = run_python("""
        from lazyrig.meshlab.registry import list_filters
        ms = pymeshlab.MeshSet()
        ms.create_sphere(subdiv=1)
        for spec in list_filters():
            ms.set_current_mesh(0)
            ms.apply_filter(spec.name, face_budget=777) if any(p.name == "face_budget" for p in spec.params) \\
                else ms.apply_filter(spec.name, root_vertex=2) if spec.name == "compute_joint_semantics" \\
                else ms.apply_filter(spec.name)
        ms.save_filter_script("recorded.mlx")
        first = [(ms.mesh(i).label(), ms.mesh(i).vertex_matrix().tolist()) for i in range(ms.mesh_number())]
        replay = pymeshlab.MeshSet()   # the script starts with MeshLab's own "Sphere" filter
        replay.load_filter_script("recorded.mlx")
        replay.apply_filter_script()
        second = [(replay.mesh(i).label(), replay.mesh(i).vertex_matrix().tolist()) for i in range(replay.mesh_number())]
        print(json.dumps({"first": first, "second": second}))
    """, tmp_path, mock=True)
    assert len(got["first"]) == 1 + len(specs)
    assert got["first"] == got["second"]
    runs = echoes(tmp_path)
    assert len(runs) == 2 * len(specs)
    assert runs[: len(specs)] == runs[len(specs):]  # same params and layers on replay

    # The script is MeshLab's own format with the registry's display names and parameters.
    root = ET.parse(tmp_path / "recorded.mlx").getroot()
    lmsa = [f for f in root.findall("filter") if f.get("name", "").startswith("LMSA")]
    assert [f.get("name") for f in lmsa] == [s.display_name for s in specs]
    for f, spec in zip(lmsa, specs):
        params = {p.get("name"): p for p in f.findall("Param")}
        assert list(params) == [p.name for p in spec.params]
        for p in spec.params:
            assert params[p.name].get("type") == p.mlx_type, (spec.name, p.name)
            assert params[p.name].get("description") == (p.label or p.name)
            assert params[p.name].get("tooltip") == p.description


# ---- the real lazyrig filters through the plugin ---------------------------------------------


def shared_body_and_motion():
    body = SHARED / "meshes" / "makehuman_base" / "mesh.obj"
    motion = SHARED / "motions" / "cmu_cgspeed_01_01.bvh"
    if not (body.exists() and motion.exists()):
        pytest.skip(f"shared data not available: {body}, {motion}")
    return body, motion


@needs_plugin
@pytest.mark.shared
@pytest.mark.slow
def test_native_candidate_joints_equal_the_python_filter(tmp_path):
    body, _ = shared_body_and_motion()
    got = run_python(f"""
        from lazyrig.meshlab.apply import apply_filter
        from lazyrig.meshlab.meshset import load_mesh
        def layers(ms):
            return {{ms.mesh(i).label(): (ms.mesh(i).vertex_matrix().tolist(), ms.mesh(i).edge_matrix().tolist())
                     for i in range(ms.mesh_number())}}
        py = pymeshlab.MeshSet()
        load_mesh(py, {str(body)!r})
        try:
            apply_filter(py, "generate_candidate_joints", cache_dir="cache")
            apply_filter(py, "compute_candidate_skeleton", cache_dir="cache")
        except (ImportError, AttributeError) as exc:
            print(json.dumps({{"missing": repr(exc)}})); raise SystemExit
        native = pymeshlab.MeshSet()
        native.load_new_mesh({str(body)!r})
        native.apply_filter("generate_candidate_joints", cache_dir="cache")
        native.apply_filter("compute_candidate_skeleton", cache_dir="cache")
        print(json.dumps({{"python": layers(py), "native": layers(native)}}))
    """, tmp_path)
    assert "missing" not in got, f"lazyrig's own MeshLab filters cannot be imported: {got['missing']}"
    assert set(got["native"]) == set(got["python"])
    assert {"lmsa_candidates", "lmsa_candidate_skeleton"} <= set(got["native"])
    for name, (verts, edges) in got["python"].items():
        assert np.allclose(got["native"][name][0], verts, rtol=0, atol=1e-12), name
        assert got["native"][name][1] == edges, name


def strip_timings(obj):
    """A report without timing entries (keys mentioning time, timing, seconds, duration)."""
    if isinstance(obj, dict):
        return {k: strip_timings(v) for k, v in obj.items()
                if not any(t in k.lower() for t in ("time", "timing", "seconds", "elapsed", "duration"))}
    if isinstance(obj, list):
        return [strip_timings(v) for v in obj]
    return obj


@needs_plugin
@pytest.mark.shared
@pytest.mark.slow
def test_full_rig_through_native_filters_gives_the_lazyrig_rig_report(tmp_path):
    body, motion = shared_body_and_motion()
    cli = subprocess.run([sys.executable, "-m", "lazyrig.cli", "rig", "--help"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr[-3000:]
    rig = subprocess.run([sys.executable, "-m", "lazyrig.cli", "rig", str(body), str(motion),
                          "-o", str(tmp_path / "cli.glb"), "--report", str(tmp_path / "cli.json")],
                         capture_output=True, text=True, timeout=900)
    assert rig.returncode == 0, rig.stderr[-3000:]
    got = run_python(f"""
        import os
        from lazyrig.meshlab.apply import apply_filter
        from lazyrig.meshlab.meshset import load_mesh
        body, motion = {str(body)!r}, {str(motion)!r}
        def rig(ms, apply, report):
            for name in ("generate_candidate_joints", "compute_candidate_skeleton"):
                apply(ms, name)
            for name in ("compute_skeleton_match", "compute_skin_weights"):
                apply(ms, name, motion_path=motion)
            apply(ms, "save_rigged_mesh", motion_path=motion, output_path=report + ".glb", report_path=report)
        # lazyrig's own (Python) filters first: if they fail, that is not the plugin's doing.
        py = pymeshlab.MeshSet()
        load_mesh(py, body)
        try:
            rig(py, lambda ms, name, **kw: apply_filter(ms, name, **kw), "python.json")
        except Exception as exc:
            print(json.dumps({{"python_route_error": repr(exc)}})); raise SystemExit
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(body)
        rig(ms, lambda ms, name, **kw: ms.apply_filter(name, **kw), "native.json")
        ms.save_filter_script("rig_native.mlx")
        os.replace("native.json", "first.json")
        replay = pymeshlab.MeshSet()
        replay.load_new_mesh(body)
        replay.load_filter_script("rig_native.mlx")
        replay.apply_filter_script()
        print("{{}}")
    """, tmp_path, timeout=1800)
    assert "python_route_error" not in got, f"lazyrig's Python filters fail on their own: {got['python_route_error']}"
    cli_report = strip_timings(json.loads((tmp_path / "cli.json").read_text()))
    for name in ("python.json", "first.json", "native.json"):  # Python route, native, .mlx replay
        native = strip_timings(json.loads((tmp_path / name).read_text()))
        for key in ("output", "outputs", "report", "report_path", "mesh_path"):
            cli_report.pop(key, None), native.pop(key, None)
        assert native == cli_report, name


# ---- build script and GUI variant ------------------------------------------------------------


def test_missing_prerequisites_give_one_message_saying_what_to_install(tmp_path):
    """build.sh without cmake/ninja on PATH: exit 3 and a single line naming the packages."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("bash", "env", "dirname", "cat", "ls", "grep", "head", "tr", "cut", "sha256sum", "tar", "xz",
                 "mkdir", "ln", "cp", "mv", "nice", "sed"):
        found = shutil.which(tool)
        if found:
            (bin_dir / tool).symlink_to(found)
    env = {"PATH": str(bin_dir), "HOME": str(tmp_path), "PYTHON": sys.executable}
    proc = subprocess.run(["bash", str(REPO / "plugin" / "build.sh")], env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 3, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert "missing cmake" in lines[0] and "C++ compiler" in lines[0] and "ninja" in lines[0]
    assert "apt-get install -y --no-install-recommends cmake g++ ninja-build" in lines[0]


def test_the_python_package_does_not_need_the_plugin():
    """lazyrig's filters and registry import without anything from plugin/."""
    code = ("import sys, lazyrig.meshlab as lm; lm.list_filters(); "
            "assert not any('lmsa' in m and 'shim' in m for m in sys.modules); print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "LAZYRIG_NATIVE_MODULE": "does_not_exist"})
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


# ---- MeshLab GUI variant under Xvfb ----------------------------------------------------------

GUI_TOOLS = ("Xvfb", "xdotool", "import")
needs_gui = pytest.mark.skipif(
    not (GUI_PLUGIN.exists() and GUI_MESHLAB.exists() and all(shutil.which(t) for t in GUI_TOOLS)),
    reason="MeshLab GUI variant not built (plugin/build.sh gui) or Xvfb/xdotool/imagemagick missing",
)

MESHLAB_CONF = r'''[General]
informativeShown=true
MeshLab%3A%3ASystem%3A%3AcheckForUpdate="<!DOCTYPE MeshLabSettings>\n<Param name=\"MeshLab::System::checkForUpdate\" value=\"false\" description=\"\" type=\"RichBool\" tooltip=\"\"/>\n"
MeshLab%3A%3ASystem%3A%3AsendAnonymousData="<!DOCTYPE MeshLabSettings>\n<Param name=\"MeshLab::System::sendAnonymousData\" value=\"false\" description=\"\" type=\"RichBool\" tooltip=\"\"/>\n"
'''


def wait_for(predicate, timeout: float, what: str, step: float = 0.5):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


class MeshLabSession:
    """MeshLab GUI on its own Xvfb display, driven with xdotool (keyboard in menus, clicks at
    positions relative to a dialog's geometry), with screenshots via ImageMagick's import."""

    # Buttons of MeshLab's filter script dialog, (dx from left, dy from bottom), measured on
    # screenshots of this build under Xvfb 1280x1024 with the default Qt style.
    SAVE_SCRIPT, OPEN_SCRIPT, APPLY_SCRIPT = (51, 27), (141, 27), (467, 27)

    def __init__(self, tmp_path: Path, mesh: Path, trace: Path):
        self.home = tmp_path / "home"
        (self.home / ".config" / "VCG").mkdir(parents=True, exist_ok=True)
        self.home.chmod(0o700)
        (self.home / ".config" / "VCG" / "MeshLab_64bit_fp.conf").write_text(MESHLAB_CONF)  # no first-run dialog
        self.xvfb = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.env = {**os.environ, "DISPLAY": ":" + self.xvfb.stdout.readline().strip(), "HOME": str(self.home),
                    "XDG_RUNTIME_DIR": str(self.home), "LMSA_TRACE_FILE": str(trace)}
        with open(tmp_path / "meshlab.log", "a") as log:
            self.meshlab = subprocess.Popen([str(GUI_MESHLAB), str(mesh)], env=self.env, cwd=tmp_path,
                                            stdout=log, stderr=subprocess.STDOUT)
        self.main = wait_for(lambda: self.window("MeshLab 2025.07"), 60, "the MeshLab main window")
        time.sleep(2)  # the mesh loads

    def x(self, *args, check=True) -> str:
        return subprocess.run(["xdotool", *args], env=self.env, capture_output=True, text=True, check=check).stdout

    def window(self, name: str) -> str | None:
        found = self.x("search", "--name", name, check=False).split()
        return found[0] if found else None

    def shot(self, path: Path) -> None:
        subprocess.run(["import", "-window", "root", str(path)], env=self.env, check=True)

    def filters_menu(self, *keys: str) -> None:
        self.x("windowfocus", self.main, check=False)
        self.x("key", "alt+l")  # Fi&lters
        time.sleep(0.8)
        if keys:
            self.x("key", *keys)
            time.sleep(0.8)

    def click(self, window: str, offset: tuple[int, int]) -> None:
        geo = dict(line.split("=") for line in self.x("getwindowgeometry", "--shell", window).split())
        x = int(geo["X"]) + offset[0]
        y = int(geo["Y"]) + int(geo["HEIGHT"]) - offset[1]
        self.x("mousemove", str(x), str(y), "click", "1")
        time.sleep(1.0)

    def file_dialog(self, title: str, path: Path) -> None:
        dialog = wait_for(lambda: self.window(title), 20, f"the '{title}' dialog")
        self.x("windowfocus", dialog, check=False)
        self.x("type", "--delay", "10", str(path))
        self.x("key", "Return")
        time.sleep(1.0)

    def close(self) -> None:
        self.meshlab.terminate()
        try:
            self.meshlab.wait(10)
        except subprocess.TimeoutExpired:
            self.meshlab.kill()
            self.meshlab.wait()
        self.xvfb.terminate()
        self.xvfb.wait()


def trace_runs(trace: Path) -> list[dict]:
    return [json.loads(line) for line in trace.read_text().splitlines()] if trace.exists() else []


@needs_gui
@pytest.mark.shared
@pytest.mark.slow
def test_gui_lists_the_filters_in_the_menu_runs_one_and_records_and_replays_mlx(tmp_path, artifacts_dir):
    """MeshLab 2025.07 (single precision) with libfilter_lmsa.so, driven through its menus."""
    body, _ = shared_body_and_motion()
    trace, recorded = tmp_path / "trace.jsonl", tmp_path / "gui_recorded.mlx"

    menu = sorted(spec.display_name for spec in registry())  # MeshLab sorts each submenu
    target = menu.index("LMSA: Generate Candidate Joints")
    gui = MeshLabSession(tmp_path, body, trace)
    try:
        gui.filters_menu("Up", "Right")  # the last submenu, "Other", opened
        gui.shot(artifacts_dir / "plugin_gui_filters_menu.png")
        gui.x("key", "Escape", "Escape")
        # Every entry of Filters > Other opens the parameter dialog of that LMSA filter.
        for k in [i for i in range(len(menu)) if i != target] + [target]:
            gui.filters_menu("Up", "Right")
            gui.x("key", *(["Down"] * k), "Return")
            dialog = wait_for(lambda: gui.window(re.escape(menu[k])), 30, f"the dialog of {menu[k]}")
        gui.x("windowfocus", dialog, check=False)
        gui.x("key", "Return")  # Apply
        wait_for(lambda: trace_runs(trace), 600, "the filter to finish")
        time.sleep(1)
        gui.shot(artifacts_dir / "plugin_gui_after_filter.png")
        gui.x("key", "Escape")
        gui.filters_menu("Down", "Return")  # "Show current filter script" (below "Apply filter ...")
        script = wait_for(lambda: gui.window("^Dialog$"), 20, "the filter script dialog")
        gui.click(script, MeshLabSession.SAVE_SCRIPT)
        gui.file_dialog("Save Filter Script File", recorded)
        wait_for(recorded.exists, 20, "the recorded .mlx")
    finally:
        gui.close()

    (run,) = trace_runs(trace)
    assert run["filter"] == "generate_candidate_joints" and run["scalar_bytes"] == 4  # the float build
    assert run["params"] == {"face_budget": 50000, "cache_dir": ""}
    mesh, candidates = run["layers"]
    assert run["current"] == 0 and mesh["faces"] > 20000
    assert candidates["name"] == "lmsa_candidates" and candidates["faces"] == 0
    assert {"lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number"} <= set(candidates["attributes"])
    assert candidates["has_colors"]

    # MeshLab recorded the filter in its .mlx with the registry's display and parameter names.
    (f,) = ET.parse(recorded).getroot().findall("filter")
    assert f.get("name") == "LMSA: Generate Candidate Joints"
    assert {p.get("name"): p.get("value") for p in f.findall("Param")} == {"face_budget": "50000", "cache_dir": ""}

    # The recorded script replays in a fresh MeshLab (Filters > Show current filter script >
    # Open Script > Apply Script) and gives the same layer.
    gui = MeshLabSession(tmp_path, body, trace)
    try:
        gui.filters_menu("Return")  # nothing applied yet: the script entry is the first enabled one
        script = wait_for(lambda: gui.window("^Dialog$"), 20, "the filter script dialog")
        gui.click(script, MeshLabSession.OPEN_SCRIPT)
        gui.file_dialog("Open Filter Script File", recorded)
        gui.click(script, MeshLabSession.APPLY_SCRIPT)
        wait_for(lambda: len(trace_runs(trace)) == 2, 600, "the replayed script to finish")
        gui.shot(artifacts_dir / "plugin_gui_replayed_mlx.png")
    finally:
        gui.close()
    replay = trace_runs(trace)[1]
    assert replay["filter"] == "generate_candidate_joints" and len(replay["layers"]) == 2
    assert replay["layers"][1]["name"] == "lmsa_candidates"
    assert replay["layers"][1]["vertices"] == candidates["vertices"]
    assert replay["layers"][1]["first_vertices"] == candidates["first_vertices"]

    # Same candidates as the pymeshlab route on the geometry this MeshLab holds (the body rounded
    # to float, so no longer identical to its file: lazyrig prepares it from a cached PLY); and
    # the GUI's .mlx replays in pymeshlab like a direct call there.
    ref = run_python(f"""
        src = pymeshlab.MeshSet()
        src.load_new_mesh({str(body)!r})
        v = src.current_mesh().vertex_matrix().astype(np.float32).astype(np.float64)
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=src.current_mesh().face_matrix()), "mesh")
        ms.apply_filter("generate_candidate_joints", cache_dir="cache")
        m = ms.mesh(1)
        direct = pymeshlab.MeshSet()
        direct.load_new_mesh({str(body)!r})
        direct.apply_filter("generate_candidate_joints")
        replayed = pymeshlab.MeshSet()
        replayed.load_new_mesh({str(body)!r})
        replayed.load_filter_script({str(recorded)!r})
        replayed.apply_filter_script()
        print(json.dumps({{"n": m.vertex_number(), "first": m.vertex_matrix()[:3].tolist(),
                          "height": float(np.ptp(v, axis=0).max()),
                          "direct": direct.mesh(1).vertex_matrix().tolist(),
                          "replayed": replayed.mesh(1).vertex_matrix().tolist(),
                          "replayed_name": replayed.mesh(1).label()}}))
    """, tmp_path)
    assert candidates["vertices"] == ref["n"]
    assert np.allclose(candidates["first_vertices"], ref["first"], rtol=0, atol=1e-5 * ref["height"])
    assert ref["replayed_name"] == "lmsa_candidates" and ref["replayed"] == ref["direct"]
