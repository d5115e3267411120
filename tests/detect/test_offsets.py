"""The verifier's offsets to the pad's centre: labels, augmentation, learning."""

import cv2
import numpy as np
import torch

from skincal.detect.dataset import Cutouts
from skincal.detect.detector import Detections
from skincal.detect.networks import OFFSET_SCALE, VERIFIER_OUTPUTS
from skincal.detect.training import TrainConfig, _turn, train
from skincal.detect.verify import MAX_OFFSET_PITCHES, verifier_outputs


def disc_window(offset_px, size=16, radius=2.5):
    """A 16 x 16 window with a bright disc ``offset_px`` (du, dv) from its centre (7.5, 7.5)."""
    image = np.full((size, size, 3), 30, np.uint8)
    centre = (int(round((7.5 + offset_px[0]) * 16)), int(round((7.5 + offset_px[1]) * 16)))
    cv2.circle(image, centre, int(radius * 16), (210, 210, 210), -1, shift=4)
    return image


def centroids(x):
    """(B, 2) offsets (du, dv) of the bright pixels' centroid from the window's centre."""
    yy, xx = torch.meshgrid(torch.arange(16.0), torch.arange(16.0), indexing="ij")
    weight = x[:, 0] - 30
    total = weight.sum((1, 2))
    return (
        torch.stack([(weight * xx).sum((1, 2)) / total, (weight * yy).sum((1, 2)) / total], 1) - 7.5
    )


def test_turns_and_flips_carry_the_offsets_with_the_image():
    offsets = np.array([[3.0, -2.0], [-4.0, 1.0], [1.5, 3.5]])
    x = torch.from_numpy(np.stack([disc_window(o) for o in offsets]).transpose(0, 3, 1, 2)).float()
    # labels: where the drawn discs really are (rasterising moves them a little)
    y = torch.cat([torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]), centroids(x)], dim=1)
    seen = set()
    for seed in range(40):
        turned, labels = _turn(x.clone(), y.clone(), torch.Generator().manual_seed(seed))
        assert torch.allclose(centroids(turned), labels[:, 2:], atol=1e-4)
        assert torch.equal(labels[:, :2], y[:, :2])
        seen.add(tuple(np.round(labels[0, 2:].numpy(), 3)))
    assert len(seen) == 8  # all four turns, flipped and not


def test_a_verifier_learns_where_the_pad_is():
    # windows of a disc at random offsets (pitch = 16 px / CONTEXT_PITCHES): after a short
    # training the predicted offsets are far closer to the truth than "no offset" is
    rng = np.random.default_rng(0)
    pitch = 16 / 2.5
    offsets = rng.uniform(-3.5, 3.5, (1500, 2))
    images = np.stack([disc_window(o) for o in offsets])
    n = len(images)
    cutouts = Cutouts(
        images,
        np.ones(n, np.float32),
        np.zeros(n, np.float32),
        np.full(n, "context"),
        np.full(n, "s"),
        np.full(n, "train"),
        (offsets / pitch).astype(np.float32),
    )
    config = TrainConfig(
        network="cnn4", epochs=6, optimizer="adam", outputs=VERIFIER_OUTPUTS, seed=1
    )
    network = train(cutouts, None, config).network
    test = rng.uniform(-3.0, 3.0, (200, 2))
    x = torch.from_numpy(np.stack([disc_window(o) for o in test]).transpose(0, 3, 1, 2)).float()
    with torch.no_grad():
        predicted = network(x)[:, 2:].numpy() / OFFSET_SCALE * pitch
    error = np.linalg.norm(predicted - test, axis=1)
    assert np.median(error) < 0.3 * np.median(np.linalg.norm(test, axis=1))


def test_verifier_cutouts_carry_offsets_and_shifted_copies(monkeypatch):
    import skincal.recipe.mining as jobs
    from skincal.capture.types import Frame
    from skincal.evaluate.detection import MATCH_PX

    color = np.random.default_rng(0).integers(0, 255, (200, 300, 3), dtype=np.uint8)
    seen = {
        "visible": [
            {"u": 100.0, "v": 100.0, "incidence_deg": 10.0},
            {"u": 200.0, "v": 100.0, "incidence_deg": 10.0},
        ]
    }
    frame = Frame(name="000000", color=color, depth=np.full((200, 300), 0.3, np.float32))
    monkeypatch.setattr(jobs, "training_frames", lambda *a, **k: iter([(frame, seen, 600.0)]))
    pitch = 12.0

    class Fixed:
        def detect(self, color, depth, fx):
            # on a taxel (1 px off), 5 px off the other one, and far from both
            uv = np.array([[101.0, 100.0], [200.0, 105.0], [150.0, 160.0]])
            return Detections(uv, np.ones(3), np.array(["taxel"] * 3))

        def pitch_px(self, depth, fx, mask):
            return pitch

        def gate_mask(self, color, depth):
            return np.ones(color.shape[:2], bool)

    plain = jobs.verifier_cutouts(Fixed(), seed=0, scenes=1, shifted=False)
    assert plain.taxel.tolist() == [1.0, 0.0, 0.0]
    assert np.allclose(plain.offset[:2], [[-1 / pitch, 0.0], [0.0, -5 / pitch]])
    assert np.isnan(plain.offset[2]).all()  # no pad within MAX_OFFSET_PITCHES
    shifted = jobs.verifier_cutouts(Fixed(), seed=0, scenes=1)
    assert len(shifted) == 5 and np.array_equal(shifted.images[:3], plain.images)
    copies = shifted.offset[3:] * pitch  # from each copy to its taxel
    assert np.all(np.linalg.norm(copies, axis=1) <= jobs.SHIFT_PITCHES * pitch + 1e-6)
    for label, distance in zip(shifted.taxel[3:], np.linalg.norm(copies, axis=1), strict=True):
        if distance < jobs.MATCH_SHIFTED_PX:
            assert label == 1.0
        elif distance > MATCH_PX + 1:
            assert label == 0.0
        else:
            assert np.isnan(label)
    assert MAX_OFFSET_PITCHES * pitch > 5


def test_offsets_are_pixels_at_every_pitch():
    # the same window content at two pitches: the offset in pixels scales with the pitch
    class Constant(torch.nn.Module):
        def forward(self, x):
            return torch.tensor([[0.0, 0.0, 0.2 * OFFSET_SCALE, -0.1 * OFFSET_SCALE]]).repeat(
                len(x), 1
            )

    image = np.zeros((300, 400, 3), np.uint8)
    for pitch in (8.0, 20.0):
        _, offset = verifier_outputs(Constant(), image, np.array([[200.0, 150.0]]), pitch)
        assert np.allclose(offset, [[0.2 * pitch, -0.1 * pitch]])
