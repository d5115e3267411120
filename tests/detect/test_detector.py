"""The shipped detector on twin renders, the training tools, labelling and the command."""

import csv
from dataclasses import replace

import numpy as np
import pytest
import torch

from skincal.detect.dataset import load_cutouts
from skincal.detect.detector import (
    SURE_DENSE_SCORE,
    Detections,
    DetectorSettings,
    TaxelDetector,
    default_weights_path,
)
from skincal.detect.labelling import apply_clicks
from skincal.detect.networks import VERIFIER_OUTPUTS
from skincal.detect.training import TrainConfig, save_weights, train
from skincal.errors import SkincalError
from skincal.evaluate.detection import evaluate_frame


@pytest.fixture(scope="module")
def detector():
    return TaxelDetector.load()


def test_shipped_weights_load_from_the_package(detector):
    assert default_weights_path().stat().st_size < 1_000_000
    assert detector.name
    # the cascade: candidates below the working threshold, rescored by the verifier
    assert detector.verifier is not None
    assert detector.candidate_threshold < detector.threshold
    # ... which also moves each candidate onto its pad's centre
    assert detector.verifier[-1].out_features == VERIFIER_OUTPUTS
    alone = TaxelDetector.load(use_verifier=False)
    assert alone.verifier is None and alone.candidate_threshold == alone.threshold


def test_detector_finds_twin_taxels(detector):
    from skincal.synth.parts import load_part
    from skincal.synth.twin import RenderSettings, render_capture

    capture, truth, _ = render_capture(
        load_part("demo"), RenderSettings(2, (1280, 720), seed=9001, style="mixed")
    )
    recalls, precisions, errors = [], [], []
    for frame, seen in zip(capture.frames, truth["frames"], strict=True):
        found = detector.detect(frame.color, frame.depth, capture.intrinsics.fx).of_kind("taxel")
        hits, good, right, n_found, frame_errors = evaluate_frame(found.uv, seen)
        recalls.append(hits / good)
        precisions.append(right / max(1, n_found))
        errors += frame_errors
    assert np.mean(recalls) > 0.9 and np.mean(precisions) > 0.9
    assert np.median(errors) < 0.8


def test_empty_scene_gives_no_detections(detector):
    found = detector.detect(np.full((120, 160, 3), 200, np.uint8))
    assert isinstance(found, Detections) and found.uv.shape == (0, 2)
    with pytest.raises(SkincalError, match="uint8"):
        detector.detect(np.zeros((10, 10), np.float32))


def test_bad_weights_file(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(SkincalError, match="weights"):
        TaxelDetector.load(bad)
    with pytest.raises(SkincalError, match="not found"):
        TaxelDetector.load(tmp_path / "absent.pt")


def test_training_learns_and_weights_round_trip(tmp_path):
    from skincal.recipe.cutouts import CutoutScenes, synth_cutouts

    scenes = CutoutScenes(["demo"], scenes_per_part=3, views=1, resolution=(640, 480))
    synth_cutouts(tmp_path / "cuts", scenes, seed=3)
    data = load_cutouts(tmp_path / "cuts")
    train_set, val_set = data.subset(data.split == "train"), data.subset(data.split == "val")
    result = train(train_set, val_set, TrainConfig(network="cnn2", epochs=4, optimizer="adam"))
    assert result.train_loss[-1] < result.train_loss[0]
    assert result.val_accuracy[-1] > 0.8
    save_weights(result, tmp_path / "w.pt")
    loaded = TaxelDetector.load(tmp_path / "w.pt")
    x = torch.rand(4, 3, 16, 16) * 255
    assert torch.allclose(loaded.network(x), result.network(x))


@pytest.fixture(scope="module")
def demo_cutouts(tmp_path_factory):
    """Twin cutouts of two demo scenes, rendered once for the training tests."""
    from skincal.recipe.cutouts import CutoutScenes, synth_cutouts

    folder = tmp_path_factory.mktemp("demo") / "cuts"
    scenes = CutoutScenes(["demo"], scenes_per_part=2, views=1, resolution=(640, 480))
    synth_cutouts(folder, scenes, seed=3)
    return folder


@pytest.mark.parametrize("without_depth", [False, True])
def test_mining_sees_the_dense_pass_as_the_shipped_weights_were_made(
    tmp_path, monkeypatch, demo_cutouts, without_depth
):
    from skincal.recipe import weights as jobs

    mined, depth_gated = [], []
    real_hard_examples = jobs.hard_examples

    def hard_examples(detector, *args, **kwargs):
        settings = detector.settings
        mined.append((settings.clipped_pads, settings.lattice_rules, settings.peak_centring))
        depth_gated.append(settings.use_depth_gate)
        return real_hard_examples(detector, *args, **kwargs)

    monkeypatch.setattr(jobs, "hard_examples", hard_examples)
    monkeypatch.setattr(jobs, "THRESHOLD_SCENES", 1)
    jobs.train_weights(
        [demo_cutouts],
        tmp_path / "w.pt",
        TrainConfig(network="cnn2", epochs=1, optimizer="adam"),
        jobs.Recipe(
            bootstrap_rounds=1,
            bootstrap_scenes=1,
            bootstrap_epochs=1,
            gate_name="hsv",
            mine_without_depth=without_depth,
        ),
    )
    # steps 8-10 came after the shipped weights: mining with them would mine other examples
    assert mined == [(False, False, False)]
    # for weights meant for photos, the whole frame is mined, not only the depth gate
    assert depth_gated == [not without_depth]


def test_training_with_a_verifier_saves_and_loads_the_cascade(tmp_path, monkeypatch, demo_cutouts):
    from skincal.detect import glare, lattice
    from skincal.recipe.mining import DETECTION_CANDIDATE_THRESHOLD
    from skincal.recipe.weights import Recipe, train_weights

    def later_stage(*args, **kwargs):
        raise AssertionError(
            "a later step ran while training; the shipped weights were made without"
        )

    # the seeds' choice, the verifier's candidates and the threshold see the detector as it
    # was when the shipped weights were made, or the recipe would not make them again
    monkeypatch.setattr(glare, "clipped_pads", later_stage)
    monkeypatch.setattr(lattice, "lattice_points", later_stage)
    monkeypatch.setattr(lattice, "on_lattice", later_stage)
    monkeypatch.setattr(lattice, "pulled_onto_lattice", later_stage)
    summary = train_weights(
        [demo_cutouts],
        tmp_path / "w.pt",
        TrainConfig(network="cnn2", epochs=2, optimizer="adam"),
        Recipe(
            bootstrap_rounds=0, gate_name="hsv", verifier_scenes=1, verifier_epochs=1, dense_seeds=2
        ),
    )
    assert summary["verifier"]["cutouts"] > 0
    # the kept dense pass is the seed whose candidates found most taxels (training is seeded:
    # that seed, retrained here, gives the same network)
    recalls = summary["dense_seeds"]
    assert set(recalls) == {0, 1} and summary["dense_seed"] == max(recalls, key=recalls.get)
    data = load_cutouts(demo_cutouts)
    again = train(
        data.subset(data.split != "val"),
        None,
        TrainConfig(network="cnn2", epochs=2, optimizer="adam", seed=summary["dense_seed"]),
    ).network.state_dict()
    kept = torch.load(tmp_path / "w.pt", weights_only=False)["state_dict"]
    assert all(torch.equal(again[k], kept[k]) for k in kept)
    loaded = TaxelDetector.load(tmp_path / "w.pt")
    assert (
        loaded.verifier is not None and loaded.candidate_threshold == DETECTION_CANDIDATE_THRESHOLD
    )
    # the verifier also learnt offsets to the pad's centre
    assert loaded.verifier[-1].out_features == VERIFIER_OUTPUTS
    assert loaded.gate.space == "hsv"
    # the twin's iCub triangles, whose pitch the depth's pitch in pixels is taken from
    assert loaded.pad_pitch_m == pytest.approx(6.5324e-3, rel=1e-4)
    assert TaxelDetector.load(tmp_path / "w.pt", use_verifier=False).verifier is None
    with pytest.raises(SkincalError, match="unknown gate"):
        train_weights(
            [demo_cutouts], tmp_path / "x.pt", TrainConfig(epochs=1), Recipe(gate_name="lab")
        )
    with pytest.raises(SkincalError, match="unknown gate") as err:
        train_weights(
            [demo_cutouts], tmp_path / "x.pt", TrainConfig(epochs=1), Recipe(mining_gate_name="x")
        )
    assert err.value.field == "--mining-gate"
    assert not (tmp_path / "x.pt").exists()


def test_thesis_folder_layout_and_bad_labels(tmp_path):
    import cv2

    for label in ("1", "0"):
        (tmp_path / "thesis" / label).mkdir(parents=True)
        for k in range(3):
            cv2.imwrite(
                str(tmp_path / "thesis" / label / f"{k}.png"), np.zeros((16, 16, 3), np.uint8)
            )
    data = load_cutouts(tmp_path / "thesis")
    assert len(data) == 6 and data.taxel.sum() == 3
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "labels.csv").write_text("file,label\nx.png,yes\n")
    with pytest.raises(SkincalError) as info:
        load_cutouts(tmp_path / "bad")
    assert info.value.line == 2 and info.value.field == "label"


def test_headless_labelling(tmp_path):
    import cv2

    image = np.zeros((60, 80, 3), np.uint8)
    cv2.circle(image, (30, 30), 4, (90, 170, 60), -1)
    path = tmp_path / "photo.png"
    cv2.imwrite(str(path), image)
    clicks = tmp_path / "clicks.csv"
    clicks.write_text("image,u,v,label\nphoto.png,30,30,1\nphoto.png,60,20,0\nphoto.png,2,2,1\n")
    saved = apply_clicks([path], clicks, tmp_path / "labels")
    assert saved == 2  # the click at the border cannot give a whole cutout
    rows = list(csv.DictReader((tmp_path / "labels" / "labels.csv").open()))
    assert [r["label"] for r in rows] == ["1", "0"]
    data = load_cutouts(tmp_path / "labels")
    assert data.images.shape == (2, 16, 16, 3)
    assert data.images[0, 8, 8, 1] > 150  # the disk is at the cutout's centre
    (tmp_path / "clicks2.csv").write_text("image,u,v,label\nother.png,1,1,1\n")
    with pytest.raises(SkincalError, match="not among the inputs"):
        apply_clicks([path], tmp_path / "clicks2.csv", tmp_path / "labels")


def test_photometric_augmentation_stays_in_range_and_draws_highlights():
    from skincal.detect.training import _augment

    x = torch.full((64, 3, 16, 16), 100.0)
    always = TrainConfig(photometric=True, glare_probability=1.0)
    out = _augment(x.clone(), torch.Generator().manual_seed(0), always)
    assert out.shape == x.shape and out.min() >= 0 and out.max() <= 255
    # every window got a highlight: a clipped or far brighter spot than its median
    peak = out.amax(dim=(1, 2, 3))
    assert (peak > out.flatten(1).median(dim=1).values + 40).all()
    plain = _augment(x.clone(), torch.Generator().manual_seed(0), TrainConfig())
    assert plain.std(dim=(1, 2, 3)).max() < 1e-3  # only a gain: a flat window stays flat


def test_colour_maps_recolour_a_window_but_keep_its_pattern():
    """A grey disc recoloured: each channel is the disc's contrast again (lighter or darker,
    scaled) on a mean of any colour; share 0 leaves the batch alone."""
    from skincal.detect.training import colour_maps

    ys, xs = np.mgrid[:16, :16]
    disc = np.where((xs - 7.5) ** 2 + (ys - 7.5) ** 2 < 16, 10.0, -10.0)
    x = torch.from_numpy(128 + np.broadcast_to(disc, (200, 3, 16, 16)).copy()).float()
    generator = torch.Generator().manual_seed(3)
    assert torch.equal(colour_maps(x, generator, 0.0), x)
    out = colour_maps(x, generator, 1.0)
    assert out.shape == x.shape and out.min() >= 0 and out.max() <= 255
    centred = (out - out.mean(dim=(2, 3), keepdim=True)).flatten(2).numpy()
    pattern = (disc - disc.mean()).ravel()
    correlation = centred @ pattern / (np.linalg.norm(centred, axis=2) * np.linalg.norm(pattern))
    assert np.all(np.abs(correlation) > 0.99)  # the disc in every channel
    darker = (correlation < 0).mean()
    assert 0.3 < darker < 0.7  # lighter and darker pads both
    means = out.mean(dim=(2, 3)).numpy()
    assert means.min() < 60 and means.max() > 200  # boards of any brightness and hue
    assert np.ptp(means[:, 0] - means[:, 1]) > 100


def test_bootstrap_mines_false_detections_and_missed_taxels(monkeypatch):
    import skincal.recipe.mining as jobs
    from skincal.capture.types import Frame
    from skincal.recipe.cutouts import cutout

    color = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    seen = {
        "visible": [
            {"u": 40.0, "v": 40.0, "incidence_deg": 10.0},  # found
            {"u": 80.0, "v": 60.0, "incidence_deg": 30.0},  # missed
            {"u": 120.0, "v": 80.0, "incidence_deg": 70.0},  # missed, but too grazing to count
        ]
    }
    frame = Frame(name="000000", color=color, depth=np.full((120, 160), 0.3, np.float32))
    monkeypatch.setattr(jobs, "training_frames", lambda *a, **k: iter([(frame, seen, 600.0)]))

    class Fixed:
        def detect(self, color, depth, fx):
            # one right (1 px off), one false, one false too near the border for a window
            uv = np.array([[41.0, 40.0], [100.0, 30.0], [3.0, 3.0]])
            return Detections(uv, np.ones(3), np.array(["taxel"] * 3))

    negatives, positives = jobs.hard_examples(Fixed(), seed=0, scenes=1)
    assert len(negatives) == 1 and negatives.taxel.tolist() == [0.0]
    assert len(positives) == 1 and positives.taxel.tolist() == [1.0]
    assert np.array_equal(negatives.images[0], cutout(color, 100.0, 30.0, 16))
    assert np.array_equal(positives.images[0], cutout(color, 80.0, 60.0, 16))


def test_train_command_rejects_a_bad_schedule_before_rendering(tmp_path):
    from typer.testing import CliRunner

    from skincal.cli.app import app

    out = tmp_path / "w.pt"
    args = ["train", "--twin", "--out", str(out), "--optimizer", "adam", "--schedule", "steps"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code != 0 and "--schedule" in result.output
    assert "rendered" not in result.output and not out.exists()


def test_detect_drops_thermal_peaks_away_from_taxels(monkeypatch):
    from skincal.detect.networks import build_network

    # score maps drawn by hand: four taxel peaks around a thermal peak, and a thermal peak
    # alone; without depth the pitch is the default (DEFAULT_NMS_PX / NMS_PITCH_FRACTION)
    detector = TaxelDetector(build_network("cnn2"), settings=DetectorSettings(gate=None))
    pitch = detector.pitch_px(None, None, np.ones((1, 1), bool))
    scores = np.zeros((2, 200, 300), np.float32)
    for a in (0, 1.5, 3, 4.5):
        x, y = 100 + 0.6 * pitch * np.cos(a), 100 + 0.6 * pitch * np.sin(a)
        scores[0, int(round(y)), int(round(x))] = 0.9
    scores[1, 100, 100] = 0.9
    scores[1, 100, 250] = 0.9
    monkeypatch.setattr(detector, "score_maps", lambda color, depth=None: (scores, None))
    found = detector.detect(np.zeros((200, 300, 3), np.uint8))
    assert (found.kind == "taxel").sum() == 4
    thermal = found.of_kind("thermal").uv
    assert len(thermal) == 1 and np.allclose(thermal[0], (99.5, 99.5), atol=0.6)


def test_detect_drops_taxels_with_few_taxels_around(monkeypatch):
    from skincal.detect.networks import build_network

    # a patch of skin (a 3 x 3 lattice at one pitch) and, far away, two lone taxel peaks
    detector = TaxelDetector(build_network("cnn2"), settings=DetectorSettings(gate=None))
    pitch = detector.pitch_px(None, None, np.ones((1, 1), bool))
    scores = np.zeros((2, 200, 300), np.float32)
    sheet = [(60 + i * pitch, 60 + j * pitch) for i in range(3) for j in range(3)]
    lone = [(240.0, 150.0), (240.0 + pitch, 150.0)]
    for x, y in sheet + lone:
        scores[0, int(round(y)), int(round(x))] = 0.9
    monkeypatch.setattr(detector, "score_maps", lambda color, depth=None: (scores, None))
    found = detector.detect(np.zeros((200, 300, 3), np.uint8))
    assert len(found) == 9 and (found.uv[:, 0] < 200).all()
    detector.settings = replace(detector.settings, neighbour_rule=False)
    assert len(detector.detect(np.zeros((200, 300, 3), np.uint8))) == 11


def constant_verifier(logit: float):
    """A verifier whose taxel logit is ``logit`` for every window (yes: +5, no: -5)."""
    import torch
    from torch import nn

    verifier = nn.Sequential(nn.Flatten(), nn.Linear(3 * 16 * 16, 2))
    with torch.no_grad():
        verifier[1].weight.zero_()
        verifier[1].bias.fill_(logit)
    return verifier


def detect_on_scores(monkeypatch, scores, **settings):
    """Detections of a cnn2 detector (no gate, no neighbour rule) whose dense pass gives the
    hand-drawn ``scores`` (2, H, W), on a black image."""
    from skincal.detect.networks import build_network

    verifier = settings.pop("verifier", None)
    settings = DetectorSettings(**{"gate": None, "neighbour_rule": False, **settings})
    detector = TaxelDetector(build_network("cnn2"), verifier=verifier, settings=settings)
    monkeypatch.setattr(detector, "score_maps", lambda color, depth=None: (scores, None))
    return detector.detect(np.zeros((*scores.shape[1:], 3), np.uint8))


def verified_on_scores(monkeypatch, scores, logit, **settings):
    """``detect_on_scores`` with a verifier answering ``logit`` for every window, and neither
    the clipped-pad nor the lattice rules."""
    return detect_on_scores(
        monkeypatch,
        scores,
        verifier=constant_verifier(logit),
        clipped_pads=False,
        lattice_rules=False,
        **settings,
    )


def test_with_a_verifier_every_3x3_maximum_is_a_candidate(monkeypatch):
    # two taxel peaks 5.7 px apart on the diagonal, beyond the default 4 px NMS radius: the
    # dense pass alone keeps the stronger only (the weaker is no maximum of the 9 x 9 square
    # around it); a verifier that says yes everywhere judges both
    scores = np.zeros((2, 200, 300), np.float32)
    scores[0, 100, 100], scores[0, 104, 104] = 0.9, 0.8
    found = {
        name: detect_on_scores(
            monkeypatch, scores, threshold=0.5, verifier=verifier, candidate_threshold=0.5
        ).uv
        for name, verifier in (("alone", None), ("verified", constant_verifier(5.0)))
    }
    assert np.allclose(found["alone"], [[99.5, 99.5]], atol=0.3)
    assert len(found["verified"]) == 2


def test_a_candidate_the_verifier_cannot_see_needs_the_dense_pass_alones_threshold(monkeypatch):
    # two candidates scoring 0.7: one in the middle, which a verifier saying yes judges, and
    # one 3 px from the border, past its window (2.5 pitches wide): that one has the dense
    # score alone, which passes the cascade's threshold (0.5) but not the dense pass alone's
    scores = np.zeros((2, 200, 300), np.float32)
    scores[0, 100, 150], scores[0, 3, 150] = 0.7, 0.7
    kept = {
        alone: verified_on_scores(
            monkeypatch,
            scores,
            5.0,
            threshold=0.5,
            candidate_threshold=0.5,
            unverified_threshold=alone,
        ).uv
        for alone in (None, 0.75)
    }
    assert len(kept[None]) == 2
    assert np.allclose(kept[0.75], [[149.5, 99.5]], atol=0.3)
    shipped = TaxelDetector.load()
    assert shipped.unverified_threshold > shipped.threshold


def test_a_candidate_the_dense_pass_is_sure_of_survives_the_verifiers_veto(monkeypatch):
    # a verifier that says no everywhere; candidates scoring 0.99 and 0.9 in the dense pass:
    # the first is sure enough (SURE_DENSE_SCORE) to stay, unless the veto is unlimited
    scores = np.zeros((2, 200, 300), np.float32)
    scores[0, 100, 100], scores[0, 100, 200] = 0.99, 0.9
    kept = {
        sure: verified_on_scores(
            monkeypatch, scores, -5.0, threshold=0.6, candidate_threshold=0.2, sure_threshold=sure
        )
        for sure in (SURE_DENSE_SCORE, None)
    }
    assert np.allclose(kept[SURE_DENSE_SCORE].uv, [[99.5, 99.5]], atol=0.3)
    assert np.isclose(kept[SURE_DENSE_SCORE].score[0], 0.99)
    assert len(kept[None]) == 0
