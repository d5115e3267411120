"""Anchor on the link's CAD mesh: the observed depth surface of the part registered to the
mesh, with no initial guess.

The skin lies ``skin_thickness_m`` above the shell, so the observed points on the skin are
first moved down by it along their normals; then FPFH features and RANSAC propose poses
(several seeds, since a limb is nearly a cylinder and one run can settle on a turned pose), each
is refined by coarse point-to-plane ICP with a robust kernel, the leading distinct poses by a
fine one, and the pose leaving the most of the skin on the mesh (with agreeing normals) wins.
The leading proposals are also tried turned half round each principal axis of the skin
patch: a patch on a near-cylinder fits it turned so almost as well, and RANSAC may propose
only the turned pose.
RANSAC runs on several threads, so proposals differ from run to run: the choice must not
depend on which one came first.
"""

from __future__ import annotations

import numpy as np

from skincal.anchor.result import AnchorResult

SKIN_THICKNESS_M = 0.6e-3  # skin PCB above the shell; an option, measured on your skin
VOXEL_M = 4e-3
SKIN_REACH_M = 8e-3  # observed points this close to a taxel are on the skin
MIN_FITNESS = 0.6  # share of the skin's surface on the mesh with agreeing normals
AMBIGUOUS_AGREEMENT = 0.03  # a different pose this close to the best: say so
GOOD_AGREEMENT = 0.97  # share of the skin on the mesh with agreeing normals: stop trying
FINE_LEADERS = 3  # distinct coarse poses refined before choosing


def _o3d_cloud(points: np.ndarray, normals: np.ndarray | None = None):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, float))
    return cloud


def mesh_cloud(mesh, spacing_m: float = 2e-3):
    """Points and outward normals sampled on a trimesh (link frame), about ``spacing_m`` apart."""
    import open3d as o3d

    o3d_mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
        o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)),
    )
    o3d_mesh.compute_vertex_normals()
    n = int(np.clip(mesh.area / spacing_m**2, 5000, 200000))
    return o3d_mesh.sample_points_uniformly(n, use_triangle_normal=True)


def _skin_sample(source, taxels_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The voxel cloud's points (S, 3) and normals (S, 3) that proposals are judged on: those
    on the skin when there are at least 20, else all of them."""
    from scipy.spatial import cKDTree

    # proposals are judged on the skin only: it lies on this link by definition, while the
    # surroundings (neighbouring links, the room) help the features but are not on the mesh
    sample = np.asarray(source.points)
    sample_normals = np.asarray(source.normals)
    skin_sample = np.isfinite(
        cKDTree(taxels_ref).query(sample, distance_upper_bound=SKIN_REACH_M)[0]
    )
    if skin_sample.sum() >= 20:
        sample, sample_normals = sample[skin_sample], sample_normals[skin_sample]
    return sample, sample_normals


def _ransac_proposals(source, target, fs, ft, judge: tuple, tries, seed, debug_keys) -> list:
    """(agreement, pose) of up to ``tries`` RANSAC proposals, each refined by coarse ICP;
    stops early once one puts nearly all the skin on the mesh. ``judge``: the arguments of
    ``_agreement`` before the pose."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    tried = []
    for attempt in range(tries):
        o3d.utility.random.seed(seed + attempt)
        result = reg.registration_ransac_based_on_feature_matching(
            source,
            target,
            fs,
            ft,
            True,
            2 * VOXEL_M,
            reg.TransformationEstimationPointToPoint(False),
            3,
            [
                reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                reg.CorrespondenceCheckerBasedOnDistance(2 * VOXEL_M),
                reg.CorrespondenceCheckerBasedOnNormal(np.radians(30)),
            ],
            reg.RANSACConvergenceCriteria(100000, 0.999),
        )
        # coarse ICP on the voxel clouds to judge the proposal; fine ICP for the leaders only
        T = _icp(source, target, np.asarray(result.transformation), (8e-3, 4e-3))[0]
        key = _agreement(*judge, T)
        if debug_keys is not None:
            debug_keys.append(key)
        tried.append((key, T))
        if key >= GOOD_AGREEMENT:
            break  # nearly all the skin on the mesh: no other pose can do better
    return tried


def _refine_leaders(tried: list, fine_source, target_dense, judge: tuple):
    """The leading distinct poses of ``tried`` refined by fine ICP and judged again (a turned
    pose can lead coarsely). Returns the best (agreement, pose, ICP result) or None, and the
    (agreement, pose) of the other distinct poses."""
    leaders = _distinct(tried)
    refined = []
    for _, T in leaders[:FINE_LEADERS]:
        T, fine = _icp(fine_source, target_dense, T, (3e-3, 1.5e-3))
        refined.append((_agreement(*judge, T), T, fine))
    refined.sort(key=lambda r: -r[0])
    best = refined[0] if refined else None
    others = [(k, T) for k, T, _ in refined[1:]] + [(k, T) for k, T in leaders[FINE_LEADERS:]]
    return best, others


def _mesh_anchor_result(best, others: list, n_surface: int) -> AnchorResult:
    """The anchor of the best refined pose: refused below ``MIN_FITNESS``, with a note when
    another pose fits almost as well."""
    if best is None or best[0] < MIN_FITNESS:
        fitness = 0.0 if best is None else best[0]
        return AnchorResult(
            np.eye(4) if best is None else best[1],
            "link-mesh",
            False,
            np.inf,
            n_surface,
            f"only {fitness:.0%} of the observed skin lies on the link's mesh "
            "after registration: wrong --link, or too little of the link seen",
        )
    _, T, fine = best
    rivals = [k for k, other in others if not _same_pose(other, T, 5e-3, 3.0)]
    note = ""
    if rivals and max(rivals) >= best[0] - AMBIGUOUS_AGREEMENT:
        note = (
            f"the link mesh fits another pose almost as well ({max(rivals):.0%} vs "
            f"{best[0]:.0%} of the skin on it): check the report, add views showing more "
            "of the link, or anchor with a prior or known poses"
        )
    return AnchorResult(
        T, "link-mesh", True, float(fine.inlier_rmse), int(len(fine.correspondence_set)), "", note
    )


def anchor_by_mesh(
    surface_ref: np.ndarray,
    surface_normals_ref: np.ndarray,
    taxels_ref: np.ndarray,
    mesh,
    skin_thickness_m: float = SKIN_THICKNESS_M,
    tries: int = 6,
    seed: int = 0,
    debug_keys: list | None = None,
) -> AnchorResult:
    """``T_link_ref`` registering the observed ``surface_ref`` (P, 3) with outward normals
    (P, 3) onto ``mesh`` (trimesh, link frame); ``taxels_ref`` (N, 3) mark the skin."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    reg = o3d.pipelines.registration
    if len(surface_ref) < 100 or len(taxels_ref) == 0:
        return AnchorResult(
            np.eye(4), "link-mesh", False, np.inf, len(surface_ref), "too little depth surface"
        )
    on_skin = np.isfinite(
        cKDTree(taxels_ref).query(surface_ref, distance_upper_bound=SKIN_REACH_M)[0]
    )
    shell_points = surface_ref - on_skin[:, None] * skin_thickness_m * surface_normals_ref
    source = _o3d_cloud(shell_points, surface_normals_ref).voxel_down_sample(VOXEL_M)
    target_dense = mesh_cloud(mesh)
    target = target_dense.voxel_down_sample(VOXEL_M)
    feature = o3d.geometry.KDTreeSearchParamHybrid(radius=5 * VOXEL_M, max_nn=100)
    source.normalize_normals()  # the voxel averages of the views' outward normals
    fs = reg.compute_fpfh_feature(source, feature)
    ft = reg.compute_fpfh_feature(target, feature)
    fine_source = _o3d_cloud(shell_points, surface_normals_ref).voxel_down_sample(1.5e-3)
    sample, sample_normals = _skin_sample(source, taxels_ref)
    target_normals = np.asarray(target_dense.normals)
    target_tree = cKDTree(np.asarray(target_dense.points))
    judge = (sample, sample_normals, target_tree, target_normals)
    tried = _ransac_proposals(source, target, fs, ft, judge, tries, seed, debug_keys)
    # a patch of skin on a near-cylinder also fits the mesh turned half round: each leading
    # proposal's half turns are tried too, so the choice does not rest on RANSAC's luck
    for _, T in _distinct(tried)[:FINE_LEADERS]:
        for turned in _half_turns(sample, T):
            T = _icp(source, target, turned, (8e-3, 4e-3))[0]
            tried.append((_agreement(*judge, T), T))
    best, others = _refine_leaders(tried, fine_source, target_dense, judge)
    return _mesh_anchor_result(best, others, len(surface_ref))


def anchor_mesh(evidence) -> AnchorResult:
    """The link-mesh anchor on an ``anchor.plan.AnchorEvidence``; a ``SkincalError`` without
    a mesh."""
    from skincal.errors import SkincalError

    if evidence.mesh is None:
        raise SkincalError(
            "anchoring on the link mesh needs the robot's URDF (--robot or --urdf)",
            field="--link",
        )
    thickness = evidence.skin_thickness_m
    return anchor_by_mesh(
        evidence.surface_ref,
        evidence.surface_normals_ref,
        evidence.pads_ref[evidence.kind == "taxel"],
        evidence.mesh,
        SKIN_THICKNESS_M if thickness is None else thickness,
    )


def _distinct(tried: list) -> list:
    """The (agreement, pose) pairs of ``tried``, best first, without poses within 5 mm and 3
    degrees of a better one."""
    kept: list[tuple[float, np.ndarray]] = []
    for key, T in sorted(tried, key=lambda t: -t[0]):
        if all(not _same_pose(T, other, 5e-3, 3.0) for _, other in kept):
            kept.append((key, T))
    return kept


def _half_turns(sample: np.ndarray, T: np.ndarray) -> list[np.ndarray]:
    """(3,) poses (4, 4): ``T`` followed by a half turn of the ``sample`` (P, 3) points it
    moves about each principal axis of theirs, through their centroid (in the link frame)."""
    moved = sample @ T[:3, :3].T + T[:3, 3]
    centre = moved.mean(axis=0)
    _, axes = np.linalg.eigh(np.cov((moved - centre).T))
    turns = []
    for axis in axes.T:
        R = 2.0 * np.outer(axis, axis) - np.eye(3)  # a half turn about ``axis``
        turn = np.eye(4)
        turn[:3, :3], turn[:3, 3] = R, centre - R @ centre
        turns.append(turn @ T)
    return turns


def _icp(source, target, T, distances):
    import open3d as o3d

    reg = o3d.pipelines.registration
    result = None
    for distance in distances:
        result = reg.registration_icp(
            source,
            target,
            distance,
            T,
            reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=distance)),
            reg.ICPConvergenceCriteria(max_iteration=40),
        )
        T = np.asarray(result.transformation)
    return T, result


def _agreement(sample, sample_normals, target_tree, target_normals, T) -> float:
    """Share of the sample within 3 mm of the mesh with agreeing normals (a pose turned
    inside out can sit on a thin shell with opposite normals)."""
    moved = sample @ T[:3, :3].T + T[:3, 3]
    d, j = target_tree.query(moved, distance_upper_bound=3e-3)
    near = np.isfinite(d)
    agree = (sample_normals[near] @ T[:3, :3].T * target_normals[j[near]]).sum(axis=1) > 0.5
    return float(agree.sum()) / len(sample)


def _same_pose(T_a: np.ndarray, T_b: np.ndarray, metres: float = 2e-3, degrees: float = 1.0):
    delta = np.linalg.inv(T_a) @ T_b
    angle = np.degrees(np.arccos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1, 1)))
    return np.linalg.norm(delta[:3, 3]) < metres and angle < degrees
