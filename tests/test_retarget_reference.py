"""A motion whose rest pose is not a standing body (Bandai Namco's zero pose, every bone along
one axis) is retargeted relative to its first frame, so limbs do not pick up the twist of a
90-degree minimal rotation out of the zero pose (measured as surface stretch)."""
import numpy as np
import pytest

from conftest import shared_path
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample
from test_fbx import skinned_vertices


def edge_stretch(rigged, frame: int) -> float:
    """Total edge-length change of the skinned surface over its total edge length."""
    f = rigged.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    rest = np.linalg.norm(rigged.vertices[edges[:, 0]] - rigged.vertices[edges[:, 1]], axis=1)
    posed = skinned_vertices(rigged, frame)
    now = np.linalg.norm(posed[edges[:, 0]] - posed[edges[:, 1]], axis=1)
    return float(np.abs(now - rest).sum() / rest.sum())


@pytest.fixture(scope="module")
def bandai_on_sample(tmp_path_factory):
    motion = shared_path("motions", "bandai_namco_walk_normal_001.bvh")
    root = tmp_path_factory.mktemp("reference")
    paths = write_sample(root / "sample", pose="A")
    return rig_mesh(str(paths["mesh"]), str(motion), cache_dir=str(root / "cache"))


def test_zero_rest_pose_is_analysed_on_frame_0(bandai_on_sample):
    assert bandai_on_sample.fit.anatomy.pose_source == "frame0"


@pytest.mark.parametrize("frame", [0, 50, 100, 150])
def test_surface_is_not_wrung_by_the_zero_rest_pose(bandai_on_sample, frame):
    # Aligned on the zero rest pose the stretch was 0.23-0.24 at these frames; relative to
    # frame 0 it is 0.07-0.08 (linear-blend creases at shoulders and hips remain).
    assert edge_stretch(bandai_on_sample.rigged, frame) < 0.12
