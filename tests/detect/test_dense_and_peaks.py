"""Dense evaluation equals the window-by-window classifier; peaks recover drawn disks."""

import numpy as np
import pytest
import torch

from skincal.detect.baseline import log_blobs
from skincal.detect.dense import dense_logits, densify, sliding_window
from skincal.detect.filters import HSV_GREEN, RGB_THESIS, ColorGate, depth_range_auto
from skincal.detect.networks import NETWORKS
from skincal.detect.peaks import find_peaks, subpixel


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_dense_pass_equals_sliding_window(name):
    torch.manual_seed(1)
    network = NETWORKS[name]().eval()
    for p in network.parameters():  # non-trivial weights, not just the initialisation
        p.data.normal_(0, 0.2)
    image = np.random.default_rng(2).integers(0, 256, (37, 45, 3), dtype=np.uint8)
    dense = dense_logits(densify(network), image)
    assert dense.shape == (2, 37 - 15, 45 - 15)
    ys, xs = np.mgrid[0 : dense.shape[1], 0 : dense.shape[2]]
    positions = np.c_[xs.ravel(), ys.ravel()]
    one_by_one = sliding_window(network, image, positions[:50], batch=1)
    batched = sliding_window(network, image, positions, batch=128)
    scale = max(1.0, np.abs(batched).max())
    np.testing.assert_allclose(dense.reshape(2, -1).T, batched, atol=1e-4 * scale)
    np.testing.assert_allclose(one_by_one, batched[:50], atol=1e-4 * scale)
    # in bands of 16 rows (the least a band holds), the pass gives the same logits
    banded = dense_logits(densify(network), image, band_bytes=1)
    np.testing.assert_allclose(banded.reshape(2, -1).T, batched, atol=1e-4 * scale)


def blob_image(centres, shape=(60, 80), sigma=1.6):
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    image = np.zeros(shape)
    for x, y in centres:
        image += np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return image


def test_peaks_recover_blobs_at_known_subpixel_positions():
    centres = np.array([[10.3, 12.7], [30.5, 40.2], [55.8, 20.1], [70.2, 50.6]])
    score = blob_image(centres)
    peaks = find_peaks(score, 0.5, 4.0)
    assert len(peaks) == len(centres)
    found = subpixel(score, peaks)
    for c in centres:
        assert np.min(np.linalg.norm(found - c, axis=1)) < 0.12


def test_peaks_are_the_local_maxima_of_the_whole_map_and_centres_reach_its_edges():
    from scipy import ndimage

    rng = np.random.default_rng(3)
    score = (rng.random((60, 80)) * (rng.random((60, 80)) > 0.8)).astype(np.float32)
    # the definition, over the whole map (find_peaks searches only the box above threshold)
    local = (score == ndimage.maximum_filter(score, size=3, mode="constant")) & (score > 0.5)
    ys, xs = np.nonzero(local)
    peaks = find_peaks(score, 0.5, 0.5, 3)
    assert {tuple(p) for p in peaks} == set(zip(xs.tolist(), ys.tolist(), strict=True))
    # a blob cut by the map's corner: its centroid from the cells inside only
    corner = blob_image([[0.0, 0.0]])
    (u, v), *_ = subpixel(corner, np.array([[0, 0]]))
    assert 0 <= u < 1 and 0 <= v < 1


def test_nothing_found_is_an_empty_array():
    peaks = find_peaks(np.zeros((20, 20)), 0.5, 3.0)
    assert peaks.shape == (0, 2)
    assert subpixel(np.zeros((20, 20)), peaks).shape == (0, 2)


def test_nms_keeps_the_stronger_of_two_close_peaks():
    score = blob_image([[20, 20]]) + 0.8 * blob_image([[23, 20]])
    assert len(find_peaks(score, 0.3, 4.0)) == 1
    assert len(find_peaks(score, 0.3, 1.0)) >= 1


def test_colour_gate_thesis_box_and_learning():
    gate = ColorGate()
    colours = np.array([[[40, 120, 60], [100, 120, 60], [40, 200, 60], [0, 52, 14]]], np.uint8)
    assert gate.mask(colours).tolist() == [[True, False, False, True]]
    rng = np.random.default_rng(0)
    positives = np.zeros((200, 16, 16, 3), np.uint8)
    positives[..., 0] = rng.integers(20, 40, (200, 16, 16))
    positives[..., 1] = rng.integers(100, 140, (200, 16, 16))
    positives[..., 2] = rng.integers(50, 70, (200, 16, 16))
    learned = ColorGate.learn(positives, margin=0)
    assert learned.low[1] >= 95 and learned.high[1] <= 145
    assert ColorGate("hsv", (35, 50, 40), (90, 255, 255)).mask(colours)[0, 0]


def test_hsv_gate_keeps_dim_and_washed_out_green_the_thesis_box_loses():
    # dim skin (G below the box's 52), pale green around a highlight; grey, red, blue and
    # black are refused by both
    colours = np.array(
        [
            [
                [8, 34, 16],
                [120, 200, 140],
                [40, 120, 60],
                [90, 90, 90],
                [160, 40, 30],
                [30, 60, 160],
            ],
            [[0, 0, 0], [10, 10, 10], [40, 120, 60], [40, 120, 60], [40, 120, 60], [40, 120, 60]],
        ],
        np.uint8,
    )
    assert RGB_THESIS.mask(colours)[0].tolist() == [False, False, True, False, False, False]
    assert HSV_GREEN.mask(colours)[0].tolist() == [True, True, True, False, False, False]
    assert not HSV_GREEN.mask(colours)[1, :2].any()


def test_automatic_depth_range_finds_the_near_surface():
    depth = np.full((100, 100), 1.3, np.float32)
    depth[30:70, 30:70] = 0.42
    low, high = depth_range_auto(depth)
    assert low < 0.42 < high < 1.0


def test_automatic_depth_range_keeps_skin_at_the_near_end_of_a_slope():
    # a large box sloping away from 0.43 to 0.65 m, seen more the further it lies (its mode
    # 10 cm behind its near end), and a patch of skin at 0.44-0.47 m beside its near end
    depth = np.full((600, 300), 1.5, np.float32)
    for col, z in enumerate(np.linspace(0.43, 0.65, 200)):
        depth[: 100 + 2 * col, col] = z
    depth[500:520, 220:260] = np.linspace(0.44, 0.47, 40)[None, :]
    low, high = depth_range_auto(depth)
    skin = depth[500:520, 220:260]
    assert np.mean((skin >= low) & (skin <= high)) > 0.9
    assert high < 1.0


def test_log_baseline_finds_drawn_disks():
    import cv2

    image = np.zeros((80, 100, 3), np.uint8)
    image[:] = (30, 90, 50)  # PCB green, inside the thesis gate
    centres = [(20, 20), (50, 40), (80, 60)]
    for x, y in centres:
        cv2.circle(image, (x, y), 3, (60, 170, 90), -1)
    found = log_blobs(image)
    assert len(found) == 3
    for c in centres:
        assert np.min(np.linalg.norm(found.uv - np.array(c), axis=1)) <= 1.0


def test_thermal_pads_are_kept_only_among_taxels():
    from skincal.detect.detector import among_taxels

    pitch = 12.0
    # a thermal pad with three taxels 0.6 pitches away, one with a single taxel nearby, and
    # one alone; the taxels themselves are always kept
    around = [(100 + 0.6 * pitch * np.cos(a), 100 + 0.6 * pitch * np.sin(a)) for a in (0, 2, 4)]
    uv = np.array(around + [(300, 300), (100, 100), (305, 300), (500, 100)], float)
    kind = np.array(["taxel"] * 4 + ["thermal"] * 3)
    keep = among_taxels(uv, kind, pitch, "thermal")
    assert keep.tolist() == [True] * 4 + [True, False, False]
    # no taxel detections: no thermal pad either; nothing at all: an empty mask
    assert not among_taxels(uv[4:], kind[4:], pitch, "thermal").any()
    assert among_taxels(np.zeros((0, 2)), np.zeros(0, "<U7"), pitch, "thermal").shape == (0,)


def test_close_points_keep_the_strongest():
    from skincal.detect.peaks import suppress_close

    uv = np.array([[10.0, 10.0], [12.0, 10.0], [14.5, 10.0], [40.0, 40.0]])
    score = np.array([0.6, 0.9, 0.7, 0.1])
    # 12 suppresses 10 and 14.5 (within 3 px); 40,40 is alone
    assert suppress_close(uv, score, 3.0).tolist() == [False, True, False, True]
    # greedy: with 12 weak, 14.5 goes first and suppresses only 12; 10 stays
    assert suppress_close(uv, [0.6, 0.1, 0.7, 0.1], 3.0).tolist() == [True, False, True, True]
    assert suppress_close(np.zeros((0, 2)), np.zeros(0), 3.0).shape == (0,)


def test_taxels_need_other_taxels_around():
    from skincal.detect.detector import among_taxels

    pitch = 12.0
    # a row of four taxels a pitch apart: the inner ones have 3 others within 2 pitches, the
    # end ones 2; a thermal pad alone is not judged here; a lone taxel has none
    row = [[100.0 + k * pitch, 100.0] for k in range(4)]
    uv = np.array(row + [[300.0, 100.0], [400.0, 100.0]])
    kind = np.array(["taxel"] * 4 + ["thermal", "taxel"])
    assert among_taxels(uv, kind, pitch, "taxel").tolist() == [
        False,
        True,
        True,
        False,
        True,
        False,
    ]
    assert among_taxels(uv, kind, pitch, "taxel", min_taxels=2)[:4].all()
    # thermal pads do not count as neighbours
    kind_thermal = np.array(["taxel", "thermal", "thermal", "thermal", "thermal", "taxel"])
    assert not among_taxels(uv, kind_thermal, pitch, "taxel", min_taxels=1)[[0, 5]].any()
    assert among_taxels(np.zeros((0, 2)), np.zeros(0, "<U7"), pitch, "taxel").shape == (0,)


def test_a_weaker_peak_on_the_diagonal_is_a_3x3_maximum():
    # 5.7 px apart, outside a 4 px NMS disc but inside the 9 x 9 square around it
    score = blob_image([[20, 20]]) + 0.8 * blob_image([[24, 24]])
    assert len(find_peaks(score, 0.3, 4.0)) == 1
    peaks = find_peaks(score, 0.3, 4.0, local_px=3)
    assert sorted(map(tuple, peaks)) == [(20, 20), (24, 24)]


def test_points_move_a_share_of_the_way_to_the_nearest_peak_above_the_floor():
    from skincal.detect.peaks import toward_nearest_peak

    # three pads the map reads plainly, one it reads weakly (under the floor)
    strong = np.array([[12.0, 15.0], [22.0, 15.0], [50.4, 30.7]])
    weak = np.array([[70.0, 45.0]])
    score = blob_image(strong) + 0.4 * blob_image(weak)
    uv = np.array(
        [
            [13.5, 16.0],  # 1.8 px off the first pad, 8.6 from the second: goes to the first
            [20.0, 14.0],  # 2.2 px off the second
            [49.0, 32.0],  # off the sub-pixel pad
            [69.0, 44.0],  # near the weak pad only: stays
            [36.0, 40.0],  # near nothing: stays
        ]
    )
    moved = toward_nearest_peak(score, uv, radius_px=4.0, share=0.3, min_score=0.5)
    expected = uv.copy()
    expected[:3] += 0.3 * (strong - uv[:3])
    np.testing.assert_allclose(moved, expected, atol=0.05)
    np.testing.assert_array_equal(moved[3:], uv[3:])
    # the whole way lands on the pads' centres; a radius too small for any leaves all
    np.testing.assert_allclose(toward_nearest_peak(score, uv, 4.0, 1.0, 0.5)[:3], strong, atol=0.12)
    np.testing.assert_array_equal(toward_nearest_peak(score, uv, 1.0, 0.3, 0.5), uv)
    assert toward_nearest_peak(score, np.zeros((0, 2)), 4.0, 0.3, 0.5).shape == (0, 2)
    np.testing.assert_array_equal(toward_nearest_peak(np.zeros((20, 20)), uv, 4.0, 0.3, 0.5), uv)
    with pytest.raises(ValueError, match="share"):
        toward_nearest_peak(score, uv, 4.0, 1.5, 0.5)
    with pytest.raises(ValueError, match="radius_px"):
        toward_nearest_peak(score, uv, 0.0, 0.3, 0.5)
