"""The skin's height above the shell: the truth moves out along the normals by the thickness,
and the PCB keeps its size at any thickness, as a flexible PCB does."""

import numpy as np
import pytest

from skincal.errors import SkincalError
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, Variant, render_capture


def truth_of(thickness_mm: float):
    _, truth, _ = render_capture(
        load_part("demo"),
        RenderSettings(
            1, (320, 240), seed=3, style="lab", variant=Variant(skin_thickness_mm=thickness_mm)
        ),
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
    # the same lengths on a larger radius span a smaller angle: the module's far pads come in
    # by about (distance from its centre) x thickness / radius
    sideways = np.linalg.norm(thick - painted - outward[:, None] * normals, axis=1)
    assert sideways.max() < 0.5e-3


def test_the_draped_pcb_keeps_its_pads_pitch():
    from skincal.model.module_geometry import placed_offsets

    part = load_part("demo")
    by_id = part.layout.by_id()
    row_of = {int(i): k for k, i in enumerate(part.model.taxel_ids)}
    for thickness_mm in (0.0, 0.6, 2.0):
        ids, points, _ = truth_of(thickness_mm)
        ratios = []
        for module in np.unique(part.model.module_ids):
            rows = [row_of[int(i)] for i in ids if part.model.module_ids[row_of[int(i)]] == module]
            sensor = by_id[int(module)]
            flat = placed_offsets(sensor.geometry.offsets_m, 0.0, sensor.mirror)
            flat = flat[part.model.pads[rows]]
            placed = points[[list(ids).index(part.model.taxel_ids[r]) for r in rows]]
            for a in range(len(rows)):
                for b in range(a + 1, len(rows)):
                    pitch = np.linalg.norm(flat[a] - flat[b])
                    if pitch < 8e-3:  # neighbours: chord and arc agree to 0.1 % on the demo
                        ratios.append(np.linalg.norm(placed[a] - placed[b]) / pitch)
        # (the closest-point drape alone read 0.5 % short painted on the shell's facets)
        assert abs(np.median(ratios) - 1.0) < 1e-3, thickness_mm


def test_a_thickness_out_of_range_is_named():
    with pytest.raises(SkincalError, match="--skin-thickness-mm"):
        Variant(skin_thickness_mm=-1.0)


def seen(thickness_mm: float):
    _, truth, rendered = render_capture(
        load_part("demo"),
        RenderSettings(
            1, (320, 240), seed=3, style="lab", variant=Variant(skin_thickness_mm=thickness_mm)
        ),
    )
    return truth["frames"][0]["visible"], rendered[0]


def test_skin_painted_on_the_shell_is_seen_like_a_sheet_on_it():
    # painted skin lies in the shell's facets: drawn as it lies, the shell would cover it
    painted, view = seen(0.0)
    thick, thick_view = seen(0.6)
    assert len(painted) >= 0.95 * len(thick) > 50
    assert view.skin_mask.sum() >= 0.9 * thick_view.skin_mask.sum()
    own = [view.taxel_mask[round(t["v"]), round(t["u"])] == t["id"] for t in painted]
    assert np.mean(own) >= 0.95
