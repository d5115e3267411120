"""Taxels washed out past any disc, from the lattice of the pads found: holes left in a drawn
triangular lattice on clipped white are found at the lattice points, and nowhere else."""

import numpy as np
import pytest
from test_glare import PITCH, draw

from skincal.detect import lattice as lattice_module
from skincal.detect.lattice import lattice_predictions, washed_out_taxels
from skincal.evaluate.detection import match

WHITE = {"substrate": (252, 252, 252), "disc": (252, 252, 252)}  # clipped: no pad shows
SHAPE = (170, 200)
SIDE = 9


def triangle(side: int = SIDE, origin=(20.3, 20.6)) -> np.ndarray:
    """(side (side + 1) / 2, 2) the points of a triangular lattice of pitch ``PITCH`` inside a
    triangle whose edges run along the lattice, as a module's pads do (side 4 for a module)."""
    e1, e2 = np.array([PITCH, 0.0]), np.array([PITCH / 2, PITCH * np.sqrt(3) / 2])
    return np.array([origin + i * e1 + j * e2 for j in range(side) for i in range(side - j)])


def lattice_with_holes():
    """The triangle's points with three inner ones taken out (each with its six neighbours
    found): (found pads, holes)."""
    points = triangle()
    index = {
        (i, j): k for k, (i, j) in enumerate((i, j) for j in range(SIDE) for i in range(SIDE - j))
    }
    holes = points[[index[1, 1], index[4, 1], index[2, 4]]]
    found = np.array([p for p in points if not any(np.allclose(p, q) for q in holes)])
    return found, holes


def test_washed_out_holes_in_a_lattice_are_found_at_the_lattice_points():
    found, holes = lattice_with_holes()
    image = draw(SHAPE, **WHITE)
    uv = washed_out_taxels(image, found, found, PITCH)
    pairs = match(uv, holes, 1.0)
    assert len(uv) == len(holes) == len(pairs)
    assert np.max(pairs[:, 2]) < 0.1  # the lattice is exact here: its predictions agree


def test_a_hole_that_still_shows_its_colour_or_is_not_clipped_is_left_to_the_networks():
    found, _ = lattice_with_holes()
    # saturated in green, but the least channel reads the soldermask's colour
    green = draw(SHAPE, substrate=(110, 250, 100), disc=(110, 250, 100))
    assert washed_out_taxels(green, found, found, PITCH).shape == (0, 2)
    pale = draw(SHAPE, substrate=(215, 205, 190), disc=(215, 205, 190))
    assert washed_out_taxels(pale, found, found, PITCH).shape == (0, 2)


def test_a_hole_where_a_pad_is_detected_is_not_found_again():
    found, holes = lattice_with_holes()
    thermal = holes[:1] + 0.2 * PITCH  # a thermal detection on the first hole
    uv = washed_out_taxels(draw(SHAPE, **WHITE), found, np.r_[found, thermal], PITCH)
    assert len(match(uv, holes[1:], 1.0)) == len(uv) == 2


def test_points_beyond_the_lattices_edge_come_along_too_few_lines(monkeypatch):
    points = triangle()
    image = draw(SHAPE, **WHITE)
    # every lattice point found: only the points just past its edges are predicted, along
    # two lines at most (the edge's row and one diagonal), and none is a taxel
    assert washed_out_taxels(image, points, points, PITCH).shape == (0, 2)
    monkeypatch.setattr(lattice_module, "MIN_DIRECTIONS", 2)
    beyond = washed_out_taxels(image, points, points, PITCH)
    assert len(beyond) > 0
    assert np.min(np.linalg.norm(beyond[:, None] - points[None], axis=2)) > 0.9 * PITCH


def test_two_neighbours_predict_no_point_between_them(monkeypatch):
    points = triangle()
    pairs = [(i, j) for i in range(len(points)) for j in range(i)]
    midpoints = np.array(
        [
            (points[i] + points[j]) / 2
            for i, j in pairs
            if abs(np.linalg.norm(points[i] - points[j]) - PITCH) < 1e-6
        ]
    )

    def near_a_midpoint(predicted):
        gap = np.linalg.norm(predicted[:, None] - midpoints[None], axis=2).min(axis=1)
        return int(np.sum(gap < 0.1 * PITCH))

    predicted, direction = lattice_predictions(points, PITCH)
    assert near_a_midpoint(predicted) == 0
    assert direction.shape == predicted.shape
    # without the two-steps test, neighbours one pitch apart put points between them
    monkeypatch.setattr(lattice_module, "HALF_OF_NEAREST", 0.0)
    assert near_a_midpoint(lattice_predictions(points, PITCH)[0]) > 0


def test_nothing_to_complete_gives_an_empty_array():
    image = draw(SHAPE, **WHITE)
    two = triangle(2)[:2]
    assert washed_out_taxels(image, two, two, PITCH).shape == (0, 2)
    assert washed_out_taxels(image, np.zeros((0, 2)), np.zeros((0, 2)), PITCH).shape == (0, 2)
    with pytest.raises(ValueError, match="pitch_px"):
        washed_out_taxels(image, two, two, 0.0)
    with pytest.raises(ValueError, match="color"):
        washed_out_taxels(image[..., 0], two, two, PITCH)


def test_on_lattice_tells_pads_from_points_between_them():
    points = triangle()
    between = (points[0] + points[1]) / 2 + [0.0, 0.3 * PITCH]  # inside a triangle of pads
    inside = lattice_module.on_lattice(np.r_[points, [between]], PITCH)
    assert inside[:-1].all() and not inside[-1]
    assert lattice_module.on_lattice(points[:2], PITCH).tolist() == [False, False]


def test_lattice_points_along_two_lines_include_the_edges_points():
    points = triangle()
    # along two lines, the points just past the triangle's edges are predicted too; along
    # three, none (every lattice point is found)
    two = lattice_module.lattice_points(points, points, PITCH, SHAPE, 2)
    three = lattice_module.lattice_points(points, points, PITCH, SHAPE, 3)
    assert len(two) > 0 and len(three) == 0


class _Detector:
    """What ``TaxelDetector._lattice_step`` reads of its detector: a verifier (its scores are
    stubbed below)."""

    verifier = object()


def lattice_step(monkeypatch, verifier_score, dense_score, uv, score):
    from skincal.detect import verify
    from skincal.detect.detector import TaxelDetector

    monkeypatch.setattr(
        verify,
        "verifier_scores",
        lambda network, color, points, pitch: np.full(len(points), verifier_score),
    )
    image = draw(SHAPE, substrate=(40, 120, 60), disc=(90, 170, 90))
    taxel_scores = np.full(SHAPE, dense_score, np.float32)
    kind = np.full(len(uv), "taxel")
    return TaxelDetector._lattice_step(_Detector(), image, taxel_scores, uv, score, kind, PITCH)


def test_a_lattice_point_the_networks_score_highly_enough_is_a_taxel(monkeypatch):
    from skincal.detect.detector import LATTICE_THRESHOLD

    found, holes = lattice_with_holes()
    score = np.full(len(found), 0.95)
    uv, new_score, _ = lattice_step(monkeypatch, 0.45, 0.6, found, score)
    added = uv[len(found) :]
    assert len(match(added, holes, 1.0)) == len(holes)
    assert np.allclose(new_score[len(found) :][: len(holes)], 0.525)
    # the mean of the two scores under the threshold: not a taxel
    low = LATTICE_THRESHOLD - 0.05
    uv, _, _ = lattice_step(monkeypatch, low, low, found, score)
    assert len(match(uv[len(found) :], holes, 1.0)) == 0


FAR = np.array([185.0, 155.0])  # well away from the triangle's points and predictions


def test_a_weak_detection_off_the_lattice_is_dropped(monkeypatch):
    from skincal.detect.detector import OFF_LATTICE_SCORE

    points = triangle()
    between = (points[0] + points[1]) / 2 + [0.0, 0.3 * PITCH]
    uv = np.r_[points, [between], [FAR]]
    score = np.r_[np.full(len(points), OFF_LATTICE_SCORE - 0.1), OFF_LATTICE_SCORE - 0.1, 0.99]
    assert not lattice_module.on_lattice(uv, PITCH)[-2:].any()
    # no lattice point may pass: the networks say no everywhere
    kept, _, _ = lattice_step(monkeypatch, 0.0, 0.0, uv, score)
    # the weak detection between pads goes, the sure one off the lattice and the weak pads
    # on it stay
    assert len(match(kept, [between], 1.0)) == 0
    assert len(match(kept, points, 1.0)) == len(points)
    assert len(match(kept, [FAR], 1.0)) == 1


def displaced_inner_point():
    """The triangle's points with one inner point moved 3.6 px off its lattice point:
    (points, index of the moved one, its lattice point)."""
    points = triangle()
    moved = int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    truth = points[moved].copy()
    points[moved] += [3.0, -2.0]
    return points, moved, truth


def test_a_detection_under_glare_moves_halfway_onto_the_lattice_of_its_neighbours():
    points, moved, truth = displaced_inner_point()
    pulled = lattice_module.pulled_onto_lattice(draw(SHAPE, **WHITE), points, PITCH)
    # its neighbours' lines all predict its lattice point: the detection goes halfway there
    assert np.allclose(pulled[moved], (points[moved] + truth) / 2, atol=1e-9)
    # the others are on the lattice already; the moved point shifts a few of their
    # predictions, never their median by more than a fraction of a pixel
    others = np.arange(len(points)) != moved
    assert np.max(np.linalg.norm(pulled[others] - points[others], axis=1)) < 0.5


def test_a_detection_without_glare_or_lattice_support_stays_where_it_is():
    points, moved, _ = displaced_inner_point()
    # the pads show: no channel saturated near any detection
    unclipped = draw(SHAPE, points, substrate=(40, 120, 60), disc=(90, 170, 90))
    assert np.array_equal(lattice_module.pulled_onto_lattice(unclipped, points, PITCH), points)
    # under glare, but fewer than two lattice predictions near it: a lone row of three
    row = triangle()[:3]
    row[1] += [2.0, 2.0]
    assert np.array_equal(lattice_module.pulled_onto_lattice(draw(SHAPE, **WHITE), row, PITCH), row)
    assert lattice_module.pulled_onto_lattice(draw(SHAPE, **WHITE), row[:2], PITCH).shape == (2, 2)
