"""Anchors recover seeded rigid transforms: the link mesh from a patch of its own surface, the
prior from pads with ids, and the mesh refinement of a prior that is off along the normal."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skincal.anchor.mesh import anchor_by_mesh
from skincal.anchor.poses import anchor_by_poses
from skincal.anchor.prior import anchor_by_prior
from skincal.anchor.refine import refine_on_mesh
from skincal.geometry.transforms import invert_transform, make_transform
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import DEMO_FRAME, demo_layout, demo_module_frames

THICKNESS = 0.6e-3


def seeded_transform(seed, translation=0.3):
    rng = np.random.default_rng(seed)
    return make_transform(
        Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3) * translation
    )


@pytest.fixture(scope="module")
def leg_patch(robot):
    """Skin-top points on a patch of r_lower_leg's mesh (link frame) and their normals."""
    import trimesh

    mesh = robot.link_mesh("r_lower_leg")
    points, faces = trimesh.sample.sample_surface_even(mesh, 40000, seed=0)
    normals = mesh.face_normals[faces]
    centre = points[np.argmax(points[:, 0])]  # one side of the shank
    patch = np.linalg.norm(points - centre, axis=1) < 0.06
    return mesh, points[patch] + THICKNESS * normals[patch], normals[patch]


def test_link_mesh_anchor_recovers_the_pose_of_a_surface_patch(leg_patch):
    mesh, points_link, normals_link = leg_patch
    T_ref_link = seeded_transform(4)
    rng = np.random.default_rng(4)
    points_ref = points_link @ T_ref_link[:3, :3].T + T_ref_link[:3, 3]
    points_ref += rng.normal(scale=0.3e-3, size=points_ref.shape)
    normals_ref = normals_link @ T_ref_link[:3, :3].T
    result = anchor_by_mesh(points_ref, normals_ref, points_ref[::50], mesh, THICKNESS)
    assert result, result.reason
    error = np.linalg.norm(
        points_ref @ result.T_link_ref[:3, :3].T + result.T_link_ref[:3, 3] - points_link, axis=1
    )
    assert np.median(error) < 1.0e-3


def test_link_mesh_anchor_on_the_wrong_link_fails_with_a_reason(robot, leg_patch):
    _, points_link, normals_link = leg_patch
    head = robot.link_mesh("head") if "head" in robot.link_names else robot.link_mesh("chest")
    result = anchor_by_mesh(points_link, normals_link, points_link[::50], head, THICKNESS)
    assert not result and "wrong --link" in result.reason


@pytest.fixture(scope="module")
def demo_model():
    layout = demo_layout()
    return model_from_module_frames(layout, demo_module_frames(layout), DEMO_FRAME)


def test_prior_anchor_ignores_a_remounted_module(demo_model):
    T_ref_link = seeded_transform(8)
    rng = np.random.default_rng(8)
    points_ref = demo_model.positions @ T_ref_link[:3, :3].T + T_ref_link[:3, 3]
    points_ref += rng.normal(scale=0.2e-3, size=points_ref.shape)
    ids = demo_model.taxel_ids.copy()
    # the prior has one module 8 mm off: the fit must not follow it
    prior_positions = demo_model.positions.copy()
    prior_positions[demo_model.module_ids == 5] += [0.008, 0.0, 0.0]
    from dataclasses import replace

    prior = replace(demo_model, positions=prior_positions)
    result = anchor_by_prior(points_ref, ids, prior)
    assert result and result.method == "prior"
    T = result.T_link_ref @ T_ref_link
    assert np.linalg.norm(T[:3, 3]) < 0.3e-3 and np.allclose(T[:3, :3], np.eye(3), atol=2e-3)
    assert result.n_points < len(ids)  # module 5's pads were trimmed


def test_too_few_ids_in_the_prior_is_a_falsy_result(demo_model):
    result = anchor_by_prior(demo_model.positions[:3], np.array([-1, -1, -1]), demo_model)
    assert not result and "identified taxels" in result.reason


def test_mesh_refinement_removes_a_prior_offset_along_the_normal(leg_patch):
    mesh, points_link, normals_link = leg_patch
    T_ref_link = seeded_transform(9)
    points_ref = points_link @ T_ref_link[:3, :3].T + T_ref_link[:3, 3]
    normals_ref = normals_link @ T_ref_link[:3, :3].T
    pads = np.arange(0, len(points_link), 40)
    # a prior 1 mm under the skin (frames on the CAD surface) and 1 mm off in plane at random
    rng = np.random.default_rng(9)
    prior = (
        points_link[pads] - 1e-3 * normals_link[pads] + rng.normal(scale=1e-3, size=(len(pads), 3))
    )
    start = anchor_by_prior(points_ref[pads], np.arange(len(pads)), _as_model(prior))
    refined = refine_on_mesh(
        start, points_ref, normals_ref, points_ref[pads], prior, mesh, THICKNESS
    )
    assert refined.method == "prior+mesh"
    moved = points_ref @ refined.T_link_ref[:3, :3].T + refined.T_link_ref[:3, 3]
    before = points_ref @ start.T_link_ref[:3, :3].T + start.T_link_ref[:3, 3]
    error_after = np.linalg.norm(moved - points_link, axis=1)
    error_before = np.linalg.norm(before - points_link, axis=1)
    assert np.median(error_after) < 0.3e-3 < np.median(error_before)


def _as_model(positions):
    from skincal.model.skin_model import SkinModel

    n = len(positions)
    return SkinModel(
        "link",
        np.arange(n),
        np.arange(n) // 12,
        np.arange(n) % 12,
        positions,
        np.tile([0.0, 0.0, 1.0], (n, 1)),
        np.zeros(n, bool),
        np.full(n, "test"),
    )


def test_known_poses_anchor_is_the_reference_pose():
    T_link_cams = [seeded_transform(s) for s in range(3)]
    T_ref_cams = [invert_transform(T_link_cams[1]) @ T for T in T_link_cams]
    result = anchor_by_poses(T_link_cams, T_ref_cams, 1)
    assert result and np.allclose(result.T_link_ref, T_link_cams[1]) and result.residual_m < 1e-9
    missing = anchor_by_poses([None, *T_link_cams[1:]], T_ref_cams, 1)
    assert not missing and "no pose" in missing.reason


def test_half_turns_turn_the_patch_about_its_own_axes(leg_patch):
    """The mesh anchor also tries each proposal turned half round the skin patch's principal
    axes (a patch on a near-cylinder fits it turned so almost as well): each turn keeps the
    patch's centroid and axes, is a rotation, and undoes itself."""
    from skincal.anchor.mesh import _half_turns

    _, points_link, _ = leg_patch
    T = seeded_transform(7, translation=0.1)
    points_ref = (points_link - T[:3, 3]) @ T[:3, :3]  # so that T moves them onto the link
    for turned in _half_turns(points_ref, T):
        moved = points_ref @ turned[:3, :3].T + turned[:3, 3]
        assert np.allclose(moved.mean(axis=0), points_link.mean(axis=0), atol=1e-9)
        assert np.isclose(np.linalg.det(turned[:3, :3]), 1.0)
        assert not np.allclose(moved, points_link, atol=1e-3)  # a different pose
        delta = turned @ invert_transform(T)
        assert np.allclose(delta @ delta, np.eye(4), atol=1e-9)  # a half turn
