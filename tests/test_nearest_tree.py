"""mesh.nearest.kd_tree: scipy's cKDTree itself (the same class, so the same answers bit for bit,
ties included), loaded without the scipy.spatial package, whose import a rig never needs."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import SHARED
from lazyrig.mesh.nearest import ckdtree_class, kd_tree
from lazyrig.sample import write_sample

WALK = SHARED / "motions" / "cmu_cgspeed_01_01.bvh"

# In a fresh process: build, query, then import scipy.spatial and compare with its class.
PROBE = """
import sys
import numpy as np
from lazyrig.mesh.nearest import kd_tree
rng = np.random.default_rng(1)
p = np.round(rng.normal(size=(3000, 3)), 1)  # duplicates and exact ties
x = np.concatenate([p[:500], rng.normal(size=(500, 3))])
tree = kd_tree(p)
got = tree.query(x, k=3), tree.query_ball_point(x[:50], 0.3), tree.query_pairs(0.05, output_type="ndarray")
alone = "scipy.spatial" in sys.modules
import scipy.spatial
ref = scipy.spatial.cKDTree(p)
want = ref.query(x, k=3), ref.query_ball_point(x[:50], 0.3), ref.query_pairs(0.05, output_type="ndarray")
same = all(a.tobytes() == b.tobytes() for a, b in zip(got[0], want[0])) and list(got[1]) == list(want[1])
same = same and got[2].tobytes() == want[2].tobytes()
print(alone, type(tree) is scipy.spatial.cKDTree, same)
"""

RIG = """
import contextlib, io, sys
from lazyrig.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(["rig", sys.argv[1], sys.argv[2], "-o", sys.argv[3], "--no-cache"])
print(code, "scipy.spatial" in sys.modules)
"""


def _run(code: str, *args: str) -> str:
    """The last line a fresh interpreter prints running `code`."""
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True).stdout
    return out.strip().splitlines()[-1]


def test_kd_tree_is_scipys_tree():
    """The class scipy.spatial exports, with the options passed through, and its answers."""
    rng = np.random.default_rng(0)
    p = np.round(rng.normal(size=(2000, 3)), 1)
    x = np.concatenate([p[::7], rng.normal(size=(300, 3))])
    tree = kd_tree(p, balanced_tree=False, compact_nodes=False)
    assert ckdtree_class() is cKDTree and type(tree) is cKDTree
    ref = cKDTree(p, balanced_tree=False, compact_nodes=False)
    for k in (1, 2, 5):
        for a, b in zip(tree.query(x, k=k), ref.query(x, k=k)):
            assert a.tobytes() == b.tobytes()
    assert tree.query_ball_point(x[0], 0.4) == ref.query_ball_point(x[0], 0.4)


def test_a_fresh_process_builds_the_tree_without_scipy_spatial():
    """No scipy.spatial after building and asking a tree; importing it later gives the very
    class that was used, and the same answers (k nearest, ball, pairs)."""
    assert _run(PROBE) == "False True True"


def test_without_the_compiled_module_alone_the_package_is_used():
    """When the compiled module cannot be found alone, scipy.spatial is imported as before."""
    probe = "import os\nos.listdir = lambda folder: []\n" + PROBE
    assert _run(probe) == "True True True"


def test_a_cold_rig_of_the_sample_imports_no_scipy_spatial(tmp_path):
    """The procedural sample rigged with no cache: prepare, skin and export without scipy.spatial."""
    paths = write_sample(tmp_path / "sample", pose="A")
    assert _run(RIG, str(paths["mesh"]), str(paths["motion"]), str(tmp_path / "a.glb")) == "0 False"


@pytest.mark.parametrize("body", ["meshes/makehuman_base", "meshes/makehuman_parts", "meshes_to_fit/sintel"])
def test_a_cold_rig_of_a_shared_body_imports_no_scipy_spatial(body, tmp_path):
    """Shared bodies (the loose-shell and separate-part paths included) rigged with no cache."""
    mesh = SHARED / body / "mesh.obj"
    if not (mesh.exists() and WALK.exists()):
        pytest.skip("shared data absent")
    assert _run(RIG, str(mesh), str(WALK), str(tmp_path / "a.glb")) == "0 False"
