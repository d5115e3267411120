"""The twin against its own ground truth: geometry, determinism, parts, variants, bad input."""

import json

import numpy as np
import pytest

from skincal.errors import SkincalError
from skincal.recipe.cutouts import CutoutScenes, synth_cutouts
from skincal.synth.parts import PARTS, load_part
from skincal.synth.sensor import depth_rms_m, depth_sensor
from skincal.synth.twin import RenderSettings, Variant, parse_resolution, render_capture


@pytest.fixture(scope="module")
def demo_render():
    part = load_part("demo")
    return part, render_capture(part, RenderSettings(views=2, resolution=(640, 480), seed=3))


def _assert_seen_pixels_project(capture, truth, seen_key: str, points_key: str) -> None:
    K = capture.intrinsics.K
    points = {t["id"]: np.array(t["p_link"]) for t in truth[points_key]}
    for frame in truth["frames"]:
        T = np.array(frame["T_link_cam"])
        assert frame[seen_key], f"the demo part's {points_key} must be seen"
        for seen in frame[seen_key]:
            p_cam = np.linalg.inv(T) @ np.r_[points[seen["id"]], 1.0]
            uvw = K @ p_cam[:3]
            assert uvw[0] / uvw[2] == pytest.approx(seen["u"], abs=1e-6)
            assert uvw[1] / uvw[2] == pytest.approx(seen["v"], abs=1e-6)


def test_truth_pixels_are_projections_of_truth_points(demo_render):
    _, (capture, truth, views) = demo_render
    _assert_seen_pixels_project(capture, truth, "visible", "taxels")


def test_visible_thermal_pads_are_projections_beside_visible_taxels(demo_render):
    _, (capture, truth, views) = demo_render
    _assert_seen_pixels_project(capture, truth, "visible_thermal", "thermal_pads")
    for frame in truth["frames"]:
        modules_seen = {seen["id"] // 12 for seen in frame["visible"]}
        assert {seen["id"] // 12 for seen in frame["visible_thermal"]} <= modules_seen


def test_depth_at_truth_pixels_matches_truth_points(demo_render):
    _, (capture, truth, views) = demo_render
    points = {t["id"]: np.array(t["p_link"]) for t in truth["taxels"]}
    differences = []
    for frame, measured in zip(truth["frames"], capture.frames, strict=True):
        T = np.array(frame["T_link_cam"])
        for seen in frame["visible"]:
            if seen["incidence_deg"] > 60:
                continue
            z = (np.linalg.inv(T) @ np.r_[points[seen["id"]], 1.0])[2]
            d = measured.depth[int(round(seen["v"])), int(round(seen["u"]))]
            if d > 0:
                differences.append(d - z)
    differences = np.abs(differences)
    assert len(differences) > 50
    assert np.median(differences) < 1.0e-3  # noise ~0.3 mm rms + 1 mm quantisation
    assert np.percentile(differences, 95) < 2.5e-3


def test_rendered_pads_sit_at_the_truth_pixels(demo_render):
    _, (capture, truth, views) = demo_render
    offsets = []
    for frame, view in zip(truth["frames"], views, strict=True):
        for seen in frame["visible"]:
            ys, xs = np.nonzero(view.taxel_mask == seen["id"])
            if len(xs) >= 8:
                offsets.append(np.hypot(xs.mean() - seen["u"], ys.mean() - seen["v"]))
    assert len(offsets) > 50 and np.median(offsets) < 0.3


@pytest.mark.parametrize("name, seed", [("right_leg_lower", 61013), ("left_leg_lower", 61065)])
def test_every_visible_taxel_shows_its_pad(icub_data, robot, name, seed):
    # in these scenes a module's edge dips under the shell: the shell hides pads there
    part = load_part(name, robot, icub_data)
    _, truth, views = render_capture(
        part,
        RenderSettings(1, (1280, 720), seed, "mixed", Variant(remount_mm=0.5, remount_deg=1.0)),
    )
    hidden = []
    for seen in truth["frames"][0]["visible"]:
        x, y = int(round(seen["u"])), int(round(seen["v"]))
        around = views[0].taxel_mask[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2]
        if seen["incidence_deg"] <= 80 and not (around == seen["id"]).any():
            hidden.append(seen["id"])
    assert len(truth["frames"][0]["visible"]) > 300 and hidden == []


def test_same_seed_same_capture_other_seed_other_capture():
    part = load_part("demo")
    a = render_capture(part, RenderSettings(1, (320, 240), seed=7))[0].frames[0]
    b = render_capture(part, RenderSettings(1, (320, 240), seed=7))[0].frames[0]
    c = render_capture(part, RenderSettings(1, (320, 240), seed=8))[0].frames[0]
    assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)
    assert not np.array_equal(a.color, c.color)


@pytest.mark.parametrize("name", sorted(set(PARTS) - {"demo"}))
def test_every_named_part_renders(icub_data, robot, name):
    part = load_part(name, robot, icub_data)
    capture, truth, _ = render_capture(part, RenderSettings(1, (320, 240), seed=1))
    assert truth["link"] == PARTS[name].link
    assert len(truth["taxels"]) >= 100
    assert len(truth["frames"][0]["visible"]) >= 30
    assert (capture.frames[0].depth > 0).mean() > 0.5


def test_variants_remount_missing_dead():
    part = load_part("demo")
    _, truth, _ = render_capture(
        part,
        RenderSettings(
            1,
            (320, 240),
            seed=2,
            variant=Variant(remount_mm=1.0, remount_deg=2.0, missing=2, dead=1),
        ),
    )
    assert len(truth["missing_modules"]) == 2 and len(truth["dead_modules"]) == 1
    modules = {t["module"] for t in truth["taxels"]}
    assert not modules & set(truth["missing_modules"])
    assert {t["module"] for t in truth["taxels"] if t["dead"]} == set(truth["dead_modules"])
    _, plain, _ = render_capture(part, RenderSettings(1, (320, 240), seed=2))
    before = {t["id"]: np.array(t["p_link"]) for t in plain["taxels"]}
    moved = [np.linalg.norm(np.array(t["p_link"]) - before[t["id"]]) for t in truth["taxels"]]
    assert 0.5e-3 < np.median(moved) < 3e-3


def test_depth_noise_follows_the_d435_model():
    rng = np.random.default_rng(0)
    z = np.full((200, 200), 1.5)
    measured = depth_sensor(z, np.zeros_like(z), np.zeros_like(z, bool), 930.0, rng)
    valid = measured > 0
    expected = depth_rms_m(1.5, 930.0)
    # minus the smooth distortion: residual about a low-order fit
    residual = measured[valid] - np.median(measured[valid])
    assert 0.7 * expected < residual.std() < 1.6 * expected
    assert np.allclose(np.round(measured[valid] * 1000), measured[valid] * 1000, atol=1e-3)
    grazing = depth_sensor(
        np.full((50, 50), 0.4), np.full((50, 50), 88.0), np.zeros((50, 50), bool), 930.0, rng
    )
    assert (grazing == 0).all()


def test_bad_arguments_give_clear_errors(icub_data, robot, tmp_path):
    reference = icub_data / "positions" / "right_leg_lower.txt"

    def custom(positions, link):
        ini = icub_data / "skinGui" / "right_leg_lower.ini"
        return load_part("custom", robot, ini=ini, positions=positions, link=link)

    with pytest.raises(SkincalError, match="unknown part 'nope'"):
        load_part("nope")
    with pytest.raises(SkincalError, match="not in robot"):
        custom(reference, "r_shank")
    shifted = tmp_path / "shifted.txt"
    lines = reference.read_text().splitlines()
    start = lines.index("[calibration]")
    rows = []
    for line in lines[start + 1 :]:
        values = [float(v) for v in line.split()]
        if any(values):
            values[0] += 0.2
        rows.append(" ".join(f"{v:.6f}" for v in values))
    shifted.write_text("\n".join(lines[: start + 1] + rows) + "\n")
    with pytest.raises(SkincalError, match="not in that link's frame"):
        custom(shifted, "r_lower_leg")
    with pytest.raises(SkincalError, match="not in link 'l_lower_leg'"):
        custom(reference, "l_lower_leg")
    with pytest.raises(SkincalError, match="WIDTHxHEIGHT"):
        parse_resolution("big")
    with pytest.raises(SkincalError, match="unknown style"):
        render_capture(load_part("demo"), RenderSettings(1, (320, 240), style="noir"))


def test_cutouts_have_scene_level_splits(tmp_path):
    scenes = CutoutScenes(["demo"], scenes_per_part=3, views=1, resolution=(640, 480))
    counts = synth_cutouts(tmp_path / "cuts", scenes, seed=1)
    import csv

    rows = list(csv.DictReader((tmp_path / "cuts" / "labels.csv").open()))
    assert len(rows) == counts["patches"] > 100
    splits = json.loads((tmp_path / "cuts" / "splits.json").read_text())
    assert splits["val"] and not set(splits["train"]) & set(splits["val"])
    for row in rows:
        assert row["split"] == ("val" if row["scene"] in splits["val"] else "train")
        assert (row["label"] == "1") == (row["kind"] == "taxel")
    kinds = {r["kind"] for r in rows}
    assert {"taxel", "thermal", "pcb", "edge", "offset", "background"} <= kinds
    import cv2

    patch = cv2.imread(str(tmp_path / "cuts" / rows[0]["file"]))
    assert patch.shape == (16, 16, 3)


def test_thermal_cutouts_sit_on_thermal_pads_the_camera_sees(tmp_path, monkeypatch, icub_data):
    import csv

    import skincal.recipe.cutouts as jobs

    seen = {}  # scene seed order -> visible thermal pixels per frame

    def recording(*args, **kwargs):
        capture, truth, views = render_capture(*args, **kwargs)
        seen[len(seen)] = [
            {(round(t["u"], 2), round(t["v"], 2)) for t in f["visible_thermal"]}
            for f in truth["frames"]
        ]
        return capture, truth, views

    monkeypatch.setattr(jobs, "render_capture", recording)
    # a leg: thermal pads on its far side project into the image behind the near skin
    synth_cutouts(tmp_path / "cuts", CutoutScenes(["right_leg_lower"], 1, 2, (848, 480)), seed=4)
    rows = [
        r
        for r in csv.DictReader((tmp_path / "cuts" / "labels.csv").open())
        if r["kind"] == "thermal"
    ]
    assert len(rows) > 20
    for row in rows:
        frame = int(row["file"].split("_")[-2])
        assert (round(float(row["u"]), 2), round(float(row["v"]), 2)) in seen[0][frame]


@pytest.mark.parametrize("name", ["right_forearm", "left_forearm"])
def test_forearm_skin_lies_on_the_forearm_cad_mesh(icub_data, robot, name):
    # the README's facts: the URDF module frames sit on the forearm link's mesh; the older
    # positions files (collapsed and mirrored modules) are not what the twin draws
    part = load_part(name, robot, icub_data)
    assert part.model.frame == PARTS[name].link and len(part.model.modules) == 24
    mesh = robot.link_mesh(PARTS[name].link)
    distance = np.abs(mesh.nearest.signed_distance(part.model.positions))
    assert np.median(distance) < 1e-3 and np.percentile(distance, 95) < 3e-3
    # every module is a whole pad pattern: pads 6.5 mm apart, none collapsed onto another
    for module in part.model.modules:
        pads = part.model.positions[part.model.module_ids == module]
        gaps = np.linalg.norm(pads[:, None] - pads[None], axis=2) + np.eye(len(pads))
        assert gaps.min() > 3e-3


def test_truth_normals_are_unit_vectors_on_every_named_part(icub_data, robot):
    from skincal.synth.skin_sheet import build_skin_sheet
    from skincal.synth.twin import apply_variant

    for name in PARTS:
        part = load_part(name, robot, icub_data)
        for seed in range(3):  # remounted modules can fold a sheet triangle on a shell edge
            rng = np.random.default_rng(seed)
            model, _, _ = apply_variant(part.model, part.layout, Variant(0.5, 1.0, 1, 0), rng)
            sheet = build_skin_sheet(model, part.layout, part.shell, rng)
            assert np.all(np.isfinite(sheet.truth_positions)), name
            lengths = np.linalg.norm(sheet.truth_normals, axis=1)
            np.testing.assert_allclose(lengths, 1.0, atol=1e-9, err_msg=name)


def test_triangle_normals_face_the_reference_and_survive_folded_triangles():
    from skincal.synth.skin_sheet import triangle_normals

    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    folded = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)  # no area
    normals = triangle_normals(np.stack([flat, flat[::-1], folded]), np.array([0, 0.6, 0.8]))
    np.testing.assert_allclose(normals, [[0, 0, 1], [0, 0, 1], [0, 0.6, 0.8]])


def _clipped_share(style: str, seeds=range(4)) -> float:
    """Share of the visible taxels (incidence <= 60 degrees) of the demo part with a saturated
    pixel within 2 px of their centre, over ``seeds``."""
    part = load_part("demo")
    clipped, seen = 0, 0
    for seed in seeds:
        _, truth, views = render_capture(
            part, RenderSettings(1, (640, 480), seed=seed, style=style)
        )
        saturated = views[0].saturated
        for taxel in truth["frames"][0]["visible"]:
            if taxel["incidence_deg"] > 60:
                continue
            u, v = int(round(taxel["u"])), int(round(taxel["v"]))
            clipped += bool(saturated[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3].any())
            seen += 1
    return clipped / seen


def test_gloss_is_the_training_style_whose_pads_clip():
    # the detector sees clipped pads in training only through `gloss` (docs/detector.md)
    from skincal.synth.styles import TRAINING_STYLES

    assert "gloss" in TRAINING_STYLES and "glare" not in TRAINING_STYLES
    gloss, default = _clipped_share("gloss"), _clipped_share("default")
    assert gloss > 0.1 and gloss > 3 * default, (gloss, default)
