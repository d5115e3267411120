"""3D models from the robot's own files, checked against the CAD-based reference files."""

import numpy as np
import pytest

from skincal.errors import ModelError, RobotModelError
from skincal.model.builders import model_from_positions, model_from_urdf
from skincal.model.layout import read_layout
from skincal.model.lint import lint
from skincal.model.mirror import mirror_model, pair_layouts, sagittal_mirror
from skincal.model.positions import read_positions


def per_taxel_errors_mm(model, reference):
    """taxel id -> distance (mm) between ``model`` and ``reference`` for ids in both."""
    model = model.taxels()
    ref_ids = {int(t): i for i, t in enumerate(reference.taxel_ids)}
    errors = {}
    for i, tid in enumerate(model.taxel_ids):
        if int(tid) in ref_ids:
            errors[int(tid)] = (
                np.linalg.norm(model.positions[i] - reference.positions[ref_ids[int(tid)]]) * 1e3
            )
    return errors


@pytest.fixture(scope="module")
def right_lower(icub_data, robot):
    layout = read_layout(icub_data / "skinGui" / "right_leg_lower.ini")
    return layout, model_from_urdf(layout, robot, "r_lower_leg")


def test_urdf_skin_frames_are_found_through_their_parent_link(robot):
    frames = robot.skin_frames("r_lower_leg")
    assert len(frames) == 38 and all(
        name.startswith("r_lower_leg_skin_") for name, _ in frames.values()
    )
    soles = robot.skin_frames("r_foot")
    assert soles and all(name.startswith("r_sole_skin_") for name, _ in soles.values())
    for _, T in frames.values():
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_link_mesh_is_in_the_link_frame(icub_data, robot):
    mesh = robot.link_mesh("r_lower_leg")
    reference = read_positions(icub_data / "positions" / "right_leg_lower.txt")
    used = reference.positions[reference.used_rows]
    distance = np.abs(mesh.nearest.signed_distance(used[::10]))
    # the CAD-based file lies on the link's CAD mesh
    assert np.median(distance) < 2e-3


def test_wrong_link_and_link_without_frames(icub_data, robot):
    layout = read_layout(icub_data / "skinGui" / "right_leg_lower.ini")
    with pytest.raises(RobotModelError, match="not in robot") as info:
        model_from_urdf(layout, robot, "r_lower_leg_typo")
    assert info.value.field == "--link"
    with pytest.raises(ModelError, match="no skin module frames on link 'r_upper_leg'"):
        model_from_urdf(layout, robot, "r_upper_leg")
    with pytest.raises(RobotModelError, match="unknown robot"):
        type(robot).load(robot="iCubNoSuchRobot")


def test_right_lower_leg_model_matches_reference_file(icub_data, robot, right_lower):
    layout, model = right_lower
    reference_file = read_positions(icub_data / "positions" / "right_leg_lower.txt")
    reference = model_from_positions(reference_file, layout)
    report = lint(
        layout,
        reference_file,
        frames={m: T for m, (_, T) in robot.skin_frames("r_lower_leg").items()},
    )
    flagged = report.flagged_modules()
    assert flagged, "the public files disagree on some modules; lint must flag them"
    errors = per_taxel_errors_mm(model, reference)
    good = np.array([e for tid, e in errors.items() if tid // 12 not in flagged])
    assert len(good) >= 300
    assert np.percentile(good, 95) <= 2.5
    assert good.max() <= 4.0
    # normals are real and outward (agree with the CAD mesh's outward side)
    mesh = robot.link_mesh("r_lower_leg")
    taxels = model.taxels()
    _, _, faces = mesh.nearest.on_surface(taxels.positions)
    assert np.mean(np.einsum("ij,ij->i", taxels.normals, mesh.face_normals[faces]) > 0.5) > 0.95
    np.testing.assert_allclose(np.linalg.norm(taxels.normals, axis=1), 1.0, atol=1e-9)


def test_flagged_modules_are_the_disagreeing_ones(icub_data, robot, right_lower):
    layout, model = right_lower
    reference = model_from_positions(
        read_positions(icub_data / "positions" / "right_leg_lower.txt"), layout
    )
    errors = per_taxel_errors_mm(model, reference)
    far = {tid // 12 for tid, e in errors.items() if e > 5.0}
    report = lint(
        layout,
        read_positions(icub_data / "positions" / "right_leg_lower.txt"),
        frames={m: T for m, (_, T) in robot.skin_frames("r_lower_leg").items()},
    )
    assert far and far <= report.flagged_modules()


def test_mirrored_left_lower_leg_matches_reference_file(icub_data, robot, right_lower):
    right_layout, right_model = right_lower
    left_layout = read_layout(icub_data / "skinGui" / "left_leg_lower.ini")
    M = sagittal_mirror(robot, "r_lower_leg", "l_lower_leg")
    assert np.linalg.det(M[:3, :3]) == pytest.approx(-1.0)
    left = mirror_model(right_model, right_layout, left_layout, M, "l_lower_leg")
    assert left.frame == "l_lower_leg"
    reference = model_from_positions(
        read_positions(icub_data / "positions" / "left_leg_lower.txt"), left_layout
    )
    pairing = pair_layouts(right_layout, left_layout)
    assert pairing.reflected
    # a twin whose right-side source is itself flagged (43/46 disagree between URDF and file)
    # cannot be checked against the left file; the rest must agree.
    right_report = lint(
        right_layout,
        read_positions(icub_data / "positions" / "right_leg_lower.txt"),
        frames={m: T for m, (_, T) in robot.skin_frames("r_lower_leg").items()},
    )
    bad_sources = right_report.flagged_modules()
    errors = per_taxel_errors_mm(left, reference)
    checked = [e for tid, e in errors.items() if pairing.twins.get(tid // 12) not in bad_sources]
    assert len(checked) >= 250
    assert np.median(checked) <= 2.0


def test_modules_placed_differently_on_the_two_sides_are_reported(icub_data, robot, right_lower):
    right_layout, right_model = right_lower
    left_layout = read_layout(icub_data / "skinGui" / "left_leg_lower.ini")
    left = mirror_model(
        right_model,
        right_layout,
        left_layout,
        sagittal_mirror(robot, "r_lower_leg", "l_lower_leg"),
        "l_lower_leg",
    )
    # left module 28 has no right twin: the two reference files place it where the other
    # side has nothing (checked independently: its left centre is 17 mm from any mirrored
    # right module)
    left_ref = read_positions(icub_data / "positions" / "left_leg_lower.txt")
    right_ref = read_positions(icub_data / "positions" / "right_leg_lower.txt")
    M = sagittal_mirror(robot, "r_lower_leg", "l_lower_leg")
    mirrored_right = right_ref.positions[right_ref.used_rows] @ M[:3, :3].T + M[:3, 3]
    lonely = []
    for module in left_ref.module_ids:
        centre = left_ref.positions[module * 12 + 3]
        if np.linalg.norm(mirrored_right - centre, axis=1).min() > 5e-3:
            lonely.append(int(module))
    assert lonely
    reported = {t for f in left.findings if f.check == "no-mirror-twin" for t in f.triangles}
    assert set(lonely) <= reported
    assert not set(lonely) & set(left.modules.tolist()), "modules without a twin must not be placed"
