"""Units written to FBX GlobalSettings: metres per input unit, as far as the input tells."""
import pytest

from lazyrig.pipeline.units import guess_metres_per_unit


@pytest.mark.parametrize(
    "path, height, expected",
    [
        ("body.obj", 1.75, 1.0),      # metres
        ("body.obj", 16.66, 0.1),     # MakeHuman's decimetres
        ("body.ply", 166.6, 0.01),    # centimetres (the zup_cm body)
        ("body.stl", 1750.0, 0.001),  # millimetres
        ("child.obj", 1.05, 1.0),     # a child in metres stays metres
        ("statue.obj", 2.6, 1.0),     # a tall statue in metres stays metres
        ("body.glb", 166.6, 1.0),     # glTF is metres by its specification
        ("body.gltf", 0.5, 1.0),
    ],
)
def test_guess_metres_per_unit(path, height, expected):
    assert guess_metres_per_unit(path, height) == expected


def test_guess_metres_per_unit_degenerate_height():
    assert guess_metres_per_unit("body.obj", 0.0) == 1.0
    assert guess_metres_per_unit("body.obj", float("nan")) == 1.0
