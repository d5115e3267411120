"""The anchor plan: ``auto`` resolved in one order, a missing input named by its option, and
every anchor run through one call shape on the same evidence."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skincal.anchor.plan import (
    AUTO_ORDER,
    AnchorEvidence,
    AnchorInputs,
    plan_anchor,
    run_anchor,
)
from skincal.errors import CaptureError, SkincalError
from skincal.geometry.transforms import make_transform
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import DEMO_FRAME, demo_layout, demo_module_frames


def test_auto_takes_the_first_anchor_the_inputs_allow():
    everything = AnchorInputs(prior=True, markers=True, origin=True, poses=True)
    assert plan_anchor("auto", everything).method == "origin"
    assert plan_anchor("auto", AnchorInputs(prior=True, markers=True, poses=True)).method == (
        "markers"
    )
    assert plan_anchor("auto", AnchorInputs(prior=True, poses=True)).method == "prior"
    assert plan_anchor("auto", AnchorInputs(poses=True)).method == "poses"
    nothing = plan_anchor("auto", AnchorInputs())
    assert nothing.method == "mesh" and nothing.needs_mesh
    assert AUTO_ORDER[-1] == "mesh"
    # asked for by name, an anchor is kept even when another would come first
    assert plan_anchor("mesh", everything).method == "mesh"
    assert plan_anchor("poses", everything).places_views_by_poses


@pytest.mark.parametrize(
    "anchor, option, error",
    [
        ("prior", "--anchor", SkincalError),
        ("markers", "--markers", SkincalError),
        ("origin", "--anchor", SkincalError),
        ("poses", "poses.json", CaptureError),
        ("somewhere", "--anchor", SkincalError),
    ],
)
def test_an_anchor_without_its_input_names_the_option(anchor, option, error):
    with pytest.raises(error) as caught:
        plan_anchor(anchor, AnchorInputs())
    assert caught.value.field == option


def test_every_anchor_runs_on_the_same_evidence_and_recovers_a_known_pose():
    """The demo part's taxels in a fused frame at a seeded pose: the prior, the known poses
    and the origin module each give back ``T_link_ref`` (the origin: its module's frame)."""
    layout = demo_layout()
    frames_link = demo_module_frames(layout)
    model = model_from_module_frames(layout, frames_link, DEMO_FRAME)
    T_ref_link = make_transform(Rotation.random(random_state=3).as_matrix(), [0.1, -0.2, 0.4])
    pads_ref = model.positions @ T_ref_link[:3, :3].T + T_ref_link[:3, 3]
    T_link_cam = make_transform(Rotation.random(random_state=4).as_matrix(), [0.0, 0.3, 0.1])
    module = int(model.module_ids[0])
    evidence = AnchorEvidence(
        pads_ref,
        np.full(len(pads_ref), "taxel"),
        model.taxel_ids,
        pads_ref,
        np.tile([0.0, 0.0, 1.0], (len(pads_ref), 1)),
        prior=model,
        T_link_cams=[T_link_cam],
        T_ref_cams=[T_ref_link @ T_link_cam],
        module_frames_ref={module: T_ref_link @ frames_link[module]},
        origin_module=module,
    )
    T_link_ref = np.linalg.inv(T_ref_link)
    for method in ("prior", "poses"):
        result = run_anchor(method, evidence)
        assert result, (method, result.reason)
        assert np.allclose(result.T_link_ref, T_link_ref, atol=1e-6), method
    origin = run_anchor("origin", evidence)
    assert origin and np.allclose(
        origin.T_link_ref, np.linalg.inv(frames_link[module]) @ T_link_ref, atol=1e-6
    )
    markers = run_anchor("markers", evidence)
    assert not markers and "markers seen" in markers.reason
    with pytest.raises(SkincalError) as caught:
        run_anchor("mesh", evidence)
    assert caught.value.field == "--link"
