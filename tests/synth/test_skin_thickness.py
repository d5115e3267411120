"""The skin's height above the shell: the truth moves out along the normals by the thickness."""

import numpy as np
import pytest

from skincal.errors import SkincalError
from skincal.synth.parts import load_part
from skincal.synth.twin import Variant, render_capture


def truth_of(thickness_mm: float):
    _, truth, _ = render_capture(
        load_part("demo"),
        1,
        (320, 240),
        seed=3,
        style="lab",
        variant=Variant(skin_thickness_mm=thickness_mm),
    )
    ids = np.array([t["id"] for t in truth["taxels"]])
    points = np.array([t["p_link"] for t in truth["taxels"]])
    normals = np.array([t["n_link"] for t in truth["taxels"]])
    return ids, points, normals


def test_a_thicker_skin_sits_that_much_further_out():
    ids_painted, painted, normals = truth_of(0.0)
    ids_thick, thick, _ = truth_of(2.0)
    assert np.array_equal(ids_painted, ids_thick)
    outward = np.einsum("ij,ij->i", thick - painted, normals)
    assert np.allclose(outward, 2.0e-3, atol=0.05e-3)
    sideways = np.linalg.norm(thick - painted - outward[:, None] * normals, axis=1)
    assert sideways.max() < 0.1e-3


def test_a_thickness_out_of_range_is_named():
    with pytest.raises(SkincalError, match="--skin-thickness-mm"):
        Variant(skin_thickness_mm=-1.0)
