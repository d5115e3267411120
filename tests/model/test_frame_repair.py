"""``model.frame_repair``: module frames exchanged by a swap or a 3-cycle against the layout
are found and exchanged back exactly; right frames are left alone; refusing names them."""

import numpy as np
import pytest

from skincal.errors import ModelError
from skincal.model.demo import demo_layout, demo_module_frames
from skincal.model.frame_repair import checked_frames, exchanged_frames, layout_cycles


def _moved(frames, ring):
    """``frames`` with module ring[i + 1] put in ring[i]'s frame."""
    out = dict(frames)
    for a, b in zip(ring, ring[1:] + ring[:1], strict=True):
        out[a] = frames[b]
    return out


@pytest.mark.parametrize("ring", [(2, 7), (1, 5, 9)])
def test_a_cycle_of_frames_is_found_and_undone(ring):
    layout = demo_layout()
    truth = demo_module_frames(layout)
    ids = sorted(truth)
    ring = tuple(ids[i] for i in ring)
    wrong = _moved(truth, ring)
    (cycle,) = layout_cycles(layout, wrong, "frames")
    assert set(cycle.modules) == set(ring)
    assert cycle.kind == ("swap" if len(ring) == 2 else "permutation")
    mended = exchanged_frames(wrong, [cycle])
    for m in ids:
        np.testing.assert_allclose(mended[m], truth[m])


def test_right_frames_pass_and_refusal_names_the_modules():
    layout = demo_layout()
    truth = demo_module_frames(layout)
    frames, cycles = checked_frames(layout, truth, "frames", repair=False)
    assert cycles == [] and frames is truth
    ids = sorted(truth)
    wrong = _moved(truth, (ids[2], ids[7]))
    with pytest.raises(ModelError, match=rf"swap of modules \[{ids[2]}, {ids[7]}\]") as info:
        checked_frames(layout, wrong, "frames", repair=False)
    assert info.value.field == "--repair"
