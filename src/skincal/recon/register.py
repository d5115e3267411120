"""Register views to each other without known camera poses.

Three steps, each fixing what the previous cannot: a global match of FPFH features of the
whole depth scene (no initial guess; the room and the neighbouring links are as rigid as the
part), point-to-plane ICP with a robust kernel on the depth near the skin (sub-millimetre on
shape), then the taxels themselves (ICP on the detections, inside half a pad pitch), which pin
the sliding along a limb's axis that depth alone leaves loose on a near-cylinder, and whose
thermal pads tell the right pose from a turned one that pairs the taxel lattice as well.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.geometry.fit import fit_rigid
from skincal.geometry.pairs import SameKindIndex
from skincal.geometry.transforms import scaled_frame
from skincal.recon.lift import LiftedTaxels, depth_points

GLOBAL_VOXEL_M = 5e-3
FINE_VOXEL_M = 1.5e-3
SKIN_MARGIN_M = 0.04  # depth kept around the detected taxels for the fine ICP
TAXEL_PAIR_M = 2.5e-3  # under half the pad pitch: a pair is the same pad
MIN_TAXEL_PAIRS = 12
MIN_PAIRED_SHARE = 0.25  # of the view with fewer taxels: a real overlap pairs many
# a right pose pairs the same pads tighter than half the pairing distance; which of the
# poses that do is right is told by ``_pairing_score``. 1 mm rejected the right pose of a
# view whose pads geometry had found (1.0004 mm; twin seed 3500000, right lower leg), and
# a half-turned pose to another view passed at 0.95 mm, 631 mm off
MAX_TAXEL_RMS_M = 0.5 * TAXEL_PAIR_M
# the spread of a pad's position between two views, as the views' detections and depth give
# it: a pair this far apart counts e^-0.5 as much as a coincident one (``_pairing_score``)
PAIR_SIGMA_M = 1.0e-3
GOOD_PAIRED_SHARE = 0.6  # this many paired: accept without trying more proposals
# global matches tried in all while no pose pairs the views tightly: on a near-cylinder the
# depth's global match can land on the right pose once in ten seeds (the demo part, twin seed
# 5: nine poses 88-90 mm off, pairing 23-52 pads at 1.1-1.8 mm, then the right one, 91 pads
# at 0.85 mm with 10 thermal pads)
MAX_TRIES = 12


@dataclass(frozen=True)
class ViewRegistration:
    """Pose of view ``view`` in the reference view's camera frame.

    ``T_ref_cam`` (4, 4); ``converged`` false with ``reason`` when the view could not be
    registered (its taxels are then left out); ``method``: 'reference' | 'poses' | 'depth+taxels';
    ``fitness`` share of the view's skin depth within 2 mm of the other view after ICP;
    ``rms_m`` depth rms after ICP, metres; ``taxel_pairs`` detections paired with the other
    view; ``taxel_rms_m`` their rms distance, metres.
    """

    view: int
    T_ref_cam: np.ndarray
    converged: bool
    method: str
    fitness: float = 1.0
    rms_m: float = 0.0
    taxel_pairs: int = 0
    taxel_rms_m: float = 0.0
    reason: str = ""

    def __bool__(self) -> bool:
        return self.converged

    def scaled(self, factor: float) -> ViewRegistration:
        """This registration with the reference frame ``factor`` times larger about its
        origin (``FramedRecord.scaled``): the translation and the lengths scale."""
        return replace(
            self,
            T_ref_cam=scaled_frame(self.T_ref_cam, factor),
            rms_m=self.rms_m * factor,
            taxel_rms_m=self.taxel_rms_m * factor,
        )


def _cloud(points: np.ndarray, voxel: float, normal_radius: float, colors=None):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    if colors is not None:
        cloud.colors = o3d.utility.Vector3dVector(colors.astype(np.float64))
    cloud = cloud.voxel_down_sample(voxel)
    if len(cloud.points) < 10:
        return cloud  # too little depth: registration says so
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius, max_nn=30))
    cloud.orient_normals_towards_camera_location(np.zeros(3))
    return cloud


@dataclass
class ViewClouds:
    """Depth of one view, in its camera frame: the scene for the global match, the skin's
    surroundings for ICP, and its lifted taxels. The clouds are Open3D's, for this module's
    registration only: outside recon, ``skin_surface_in_reference`` hands back arrays."""

    scene: object
    skin: object
    taxels: LiftedTaxels


def view_clouds(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    taxels: LiftedTaxels,
    color: np.ndarray | None = None,
):
    """Clouds of one frame for registration; depth beyond the skin by 0.3 m is dropped.
    ``color`` (H, W, 3) uint8 RGB colours the skin cloud (coloured ICP: the pads' pattern
    pins the sliding a near-cylinder leaves to geometry)."""
    from scipy.spatial import cKDTree

    points = depth_points(depth, intrinsics).reshape(-1, 3)
    valid = points[:, 2] > 0
    colors = None if color is None else color.reshape(-1, 3)[valid] / 255.0
    points = points[valid]
    if len(taxels):
        far = float(np.percentile(taxels.points[:, 2], 95)) + 0.3
        keep = points[:, 2] < far
        points, colors = points[keep], None if colors is None else colors[keep]
    scene = _cloud(points, GLOBAL_VOXEL_M, 3 * GLOBAL_VOXEL_M)
    if len(taxels):
        near, _ = cKDTree(taxels.points).query(points, distance_upper_bound=SKIN_MARGIN_M)
        keep = np.isfinite(near)
        points, colors = points[keep], None if colors is None else colors[keep]
    skin = _cloud(points, FINE_VOXEL_M, 4 * FINE_VOXEL_M, colors)
    return ViewClouds(scene, skin, taxels)


def _global(source: ViewClouds, target: ViewClouds, seed: int = 0):
    import open3d as o3d

    reg = o3d.pipelines.registration
    feature = o3d.geometry.KDTreeSearchParamHybrid(radius=5 * GLOBAL_VOXEL_M, max_nn=100)
    fs = reg.compute_fpfh_feature(source.scene, feature)
    ft = reg.compute_fpfh_feature(target.scene, feature)
    o3d.utility.random.seed(seed)
    distance = 2.0 * GLOBAL_VOXEL_M
    result = reg.registration_ransac_based_on_feature_matching(
        source.scene,
        target.scene,
        fs,
        ft,
        True,
        distance,
        reg.TransformationEstimationPointToPoint(False),
        3,
        [
            reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
            reg.CorrespondenceCheckerBasedOnDistance(distance),
        ],
        reg.RANSACConvergenceCriteria(200000, 0.999),
    )
    return np.asarray(result.transformation), float(result.fitness)


def _icp(source: ViewClouds, target: ViewClouds, T_init: np.ndarray, colour: bool = True):
    """Coloured ICP when ``colour`` and both skins have colour (geometry alone slides along a
    limb), else point-to-plane with a robust kernel; (T, fitness, rms), fitness 0 when it
    found nothing."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    coloured = colour and source.skin.has_colors() and target.skin.has_colors()
    T = T_init
    result = None
    for distance in (8e-3, 4e-3, 2e-3):
        criteria = reg.ICPConvergenceCriteria(max_iteration=30)
        try:
            if coloured:
                estimation = reg.TransformationEstimationForColoredICP(
                    lambda_geometric=0.9, kernel=reg.TukeyLoss(k=distance)
                )
                result = reg.registration_colored_icp(
                    source.skin, target.skin, distance, T, estimation, criteria
                )
            else:
                estimation = reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=distance))
                result = reg.registration_icp(
                    source.skin, target.skin, distance, T, estimation, criteria
                )
        except RuntimeError:  # no correspondences: the proposal is far off
            return T_init, 0.0, np.inf
        T = np.asarray(result.transformation)
    return T, float(result.fitness), float(result.inlier_rmse)


def _taxel_icp(source: LiftedTaxels, target: LiftedTaxels, T: np.ndarray, iterations: int = 8):
    """Refine ``T`` (target <- source) on detections: pairs of the same kind within
    ``TAXEL_PAIR_M``; returns (T, pairs, thermal pairs, rms)."""
    index = SameKindIndex(target.points, target.kind)
    pairs, thermal_pairs, rms = 0, 0, 0.0
    for _ in range(iterations):
        moved = source.points @ T[:3, :3].T + T[:3, 3]
        rows, _ = index.query(moved, source.kind, TAXEL_PAIR_M)
        good = rows >= 0
        src, dst = source.points[good], target.points[rows[good]]
        n_thermal = int((good & (source.kind == "thermal")).sum())
        if len(src) < MIN_TAXEL_PAIRS:
            return T, len(src), n_thermal, rms
        fit = fit_rigid(src, dst)
        T_new = fit.transform
        pairs, thermal_pairs, rms = len(src), n_thermal, fit.rms
        if np.abs(T_new - T).max() < 1e-7:
            break
        T = T_new
    return T, pairs, thermal_pairs, rms


def _refine(source: ViewClouds, target: ViewClouds, T: np.ndarray):
    """ICP on the depth and colour, then on the taxels, then the depth again: (T, fitness,
    rms, pairs, thermal pairs, taxel rms)."""
    T, fitness, rms = _icp(source, target, T)
    T, pairs, thermal_pairs, taxel_rms = _taxel_icp(source.taxels, target.taxels, T)
    if pairs >= MIN_TAXEL_PAIRS:
        # the taxels may only correct what ICP could not see; refit the depth after them, by
        # its shape alone: the taxels have pinned the slide along the limb, and a view's
        # colours are its light's too (a ring light moves with the camera), which pulled the
        # views 0.6-1.7 mm apart at the skin (the twin's copper right lower leg and right
        # forearm, seeds 5100003 and 4800013, the true pixels; 0.1-0.3 mm so)
        T, fitness, rms = _icp(source, target, T, colour=False)
    return T, fitness, rms, pairs, thermal_pairs, taxel_rms


def _pairing_score(source: LiftedTaxels, target: LiftedTaxels, T: np.ndarray) -> float:
    """How well ``T`` (target <- source) lays the source's pads on the target's: over the
    pairs of the same kind within ``TAXEL_PAIR_M``, a Gaussian weight of their distance
    (``PAIR_SIGMA_M``), thermal pads counting double (off the taxel lattice, they pair only
    at the right pose). A wrong pose of a near-cylinder and a near-periodic layout can pair
    as many pads as the right one, but loosely: on the twin's right lower leg with geometry's
    pads, 23 for a pose 140 mm off against 42 for the right one, which paired fewer (62 to
    68)."""
    index = SameKindIndex(target.points, target.kind)
    moved = source.points @ T[:3, :3].T + T[:3, 3]
    rows, _ = index.query(moved, source.kind, TAXEL_PAIR_M)
    good = rows >= 0
    distance = np.linalg.norm(moved[good] - target.points[rows[good]], axis=1)
    weight = np.where(source.kind[good] == "thermal", 2.0, 1.0)
    return float((weight * np.exp(-0.5 * (distance / PAIR_SIGMA_M) ** 2)).sum())


def register_pair(
    source: ViewClouds,
    target: ViewClouds,
    seed: int = 0,
    tries: int = 3,
    proposals: list | None = None,
):
    """``T_target_source`` (4, 4) and its quality: (T, fitness, rms, pairs, taxel_rms, reason).

    Proposals: ``proposals`` given by the caller (e.g. from modules matched between the views),
    the identity (views taken close together) and ``tries`` global matches with different
    seeds (up to ``MAX_TRIES`` while none pairs the views tightly), each refined. A limb is
    nearly a cylinder and a layout nearly periodic, so a wrong proposal can still pair many
    taxels, but loosely: the proposals are ranked by ``_pairing_score``. The best must pair a
    share ``MIN_PAIRED_SHARE`` of the taxels within ``MAX_TAXEL_RMS_M``; ``reason`` says why
    not."""
    for name, clouds in (("source", source), ("target", target)):
        if len(clouds.scene.points) < 100 or len(clouds.skin.points) < 100:
            return np.eye(4), 0.0, np.inf, 0, np.inf, f"too little depth near the {name}'s skin"
    smaller = min(len(source.taxels), len(target.taxels))
    needed = max(MIN_TAXEL_PAIRS, int(MIN_PAIRED_SHARE * smaller))
    given = list(proposals or []) + [np.eye(4)]
    best = None
    for attempt in range(len(given) + max(tries, MAX_TRIES)):
        if attempt < len(given):
            proposal = given[attempt]
        else:
            proposal, global_fitness = _global(source, target, seed + attempt - len(given))
            if global_fitness < 0.05:
                continue
        T, fitness, rms, pairs, thermal_pairs, taxel_rms = _refine(source, target, proposal)
        score = _pairing_score(source.taxels, target.taxels, T)
        if taxel_rms <= MAX_TAXEL_RMS_M and (best is None or score > best[0]):
            best = (score, T, fitness, rms, pairs, taxel_rms)
        if best is not None and best[4] >= GOOD_PAIRED_SHARE * smaller:
            break  # most taxels paired: no other pose can do better
        if (
            pairs >= needed
            and taxel_rms <= 0.75 * MAX_TAXEL_RMS_M
            and thermal_pairs >= 0.08 * pairs
        ):
            break  # tight, and the thermal pads agree: a turned or shifted pose would not
        if attempt == len(given) - 1 and best is not None and best[4] >= needed:
            break  # the given proposals found it: the global match is the fallback
        tight = best is not None and best[4] >= needed and best[5] <= 0.75 * MAX_TAXEL_RMS_M
        if attempt >= len(given) + tries - 1 and tight:
            break  # ``tries`` global matches found a tight pose; else up to MAX_TRIES
    if best is None:
        return np.eye(4), 0.0, np.inf, 0, np.inf, "no proposal paired the two views' taxels"
    _, T, fitness, rms, pairs, taxel_rms = best
    if pairs < needed:
        reason = f"only {pairs} taxels paired with the other view (need {needed})"
    elif fitness < 0.3:
        reason = f"depth overlap {fitness:.0%} after ICP"
    else:
        reason = ""
    return T, fitness, rms, pairs, taxel_rms, reason


def register_views(clouds: list[ViewClouds], reference: int, seed: int = 0, propose=None):
    """Register every view to ``reference``: directly, else through a view already registered.

    ``propose(i, j)``, when given, returns candidate ``T_j_i`` (4, 4) to try first.
    Returns one ``ViewRegistration`` per view, in order."""
    n = len(clouds)
    results: dict[int, ViewRegistration] = {
        reference: ViewRegistration(reference, np.eye(4), True, "reference")
    }
    pending = [i for i in range(n) if i != reference]
    failures: dict[int, str] = {}
    tried: set[tuple[int, int]] = set()
    progress = True
    while pending and progress:
        progress = False
        for i in list(pending):
            anchors = sorted(
                (j for j in results if results[j]), key=lambda j: (j != reference, abs(j - i))
            )
            for j in anchors:
                if (i, j) in tried:
                    continue
                tried.add((i, j))
                T_j_i, fitness, rms, pairs, taxel_rms, reason = register_pair(
                    clouds[i], clouds[j], seed, proposals=propose(i, j) if propose else None
                )
                if reason:
                    failures[i] = f"to view {j}: {reason}"
                    continue
                results[i] = ViewRegistration(
                    i,
                    results[j].T_ref_cam @ T_j_i,
                    True,
                    "depth+taxels",
                    fitness,
                    rms,
                    pairs,
                    taxel_rms,
                )
                pending.remove(i)
                progress = True
                break
    for i in pending:
        results[i] = ViewRegistration(i, np.eye(4), False, "depth+taxels", reason=failures[i])
    return [results[i] for i in range(n)]


def skin_surface_in_reference(
    clouds: list[ViewClouds], registrations: list[ViewRegistration]
) -> tuple[np.ndarray, np.ndarray]:
    """The skin's surroundings of every registered view in the reference camera frame:
    ``points_ref`` (N, 3) metres and their unit ``normals_ref`` (N, 3), float64."""
    points, normals = [np.zeros((0, 3))], [np.zeros((0, 3))]
    for cloud, registration in zip(clouds, registrations, strict=True):
        if not registration:
            continue
        T_ref_cam = registration.T_ref_cam
        points.append(np.asarray(cloud.skin.points) @ T_ref_cam[:3, :3].T + T_ref_cam[:3, 3])
        normals.append(np.asarray(cloud.skin.normals) @ T_ref_cam[:3, :3].T)
    return np.concatenate(points), np.concatenate(normals)
