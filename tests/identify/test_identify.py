"""Identification on constructions with known answers: the demo part's exact pads, moved by a
seeded rigid transform, with noise and missing pads; priors right, wrong and absent."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skincal.geometry.transforms import make_transform
from skincal.identify.identify import identify
from skincal.identify.layout_match import match_layout
from skincal.identify.modules import find_modules, symmetric_rotations
from skincal.identify.prior import register_to_prior
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import DEMO_FRAME, demo_layout, demo_module_frames
from skincal.model.module_geometry import TRIANGLE_10PAD


@pytest.fixture(scope="module")
def demo():
    layout = demo_layout()
    model = model_from_module_frames(layout, demo_module_frames(layout), DEMO_FRAME)
    return layout, model


def observe(model, seed, noise=0.2e-3, drop=0.1, drop_thermal=0.0):
    """Pads of ``model`` seen in some camera frame: (points, normals, kind, true ids, T)."""
    rng = np.random.default_rng(seed)
    T = make_transform(Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3) * 0.2)
    keep = rng.random(len(model.taxel_ids)) >= np.where(model.thermal, drop_thermal, drop)
    points = model.positions[keep] @ T[:3, :3].T + T[:3, 3]
    points += rng.normal(scale=noise, size=points.shape)
    normals = model.normals[keep] @ T[:3, :3].T
    kind = np.where(model.thermal[keep], "thermal", "taxel")
    order = rng.permutation(len(points))
    return points[order], normals[order], kind[order], model.taxel_ids[keep][order], T


def test_symmetric_rotations_of_the_10_pad_module():
    rotations = symmetric_rotations(TRIANGLE_10PAD)
    assert sorted(round(np.degrees(a)) for a, _ in rotations) == [120, 240]
    for _, permutation in rotations:
        # taxels go to taxels; one thermal pad onto the other, the other nowhere
        assert sorted(permutation[TRIANGLE_10PAD.taxel_pads]) == list(TRIANGLE_10PAD.taxel_pads)
        thermal = permutation[TRIANGLE_10PAD.thermal_pads]
        assert sorted(thermal.tolist())[0] == -1 and set(thermal) <= {-1, 6, 10}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_modules_found_and_named_from_the_layout_alone(demo, seed):
    layout, model = demo
    points, normals, kind, ids, _ = observe(model, seed)
    modules = find_modules(points, normals, kind)
    assert len(modules) == len(layout.modules)
    match = match_layout(modules, layout)
    assert match.unique
    for k, module in enumerate(modules):
        pad_of = module.labellings[match.variant[k]][1]
        seen = np.flatnonzero(pad_of >= 0)
        assert (ids[pad_of[seen]] == match.module_ids[k] * 12 + seen).all()


def test_identify_without_prior_assigns_every_seen_pad_its_true_id(demo):
    layout, model = demo
    points, normals, kind, ids, _ = observe(model, 7, drop=0.15, drop_thermal=0.3)
    result = identify(points, normals, kind, layout)
    assigned = result.pad_ids >= 0
    assert assigned.mean() > 0.95
    assert (result.pad_ids[assigned] == ids[assigned]).all()
    assert result.prior is None


def test_prior_registration_needs_no_initial_guess(demo):
    layout, model = demo
    points, normals, kind, _, T = observe(model, 11)
    modules = find_modules(points, normals, kind)
    registration = register_to_prior(modules, points, kind, model)
    assert registration, registration.reason
    error = registration.T_prior_ref @ T
    assert np.linalg.norm(error[:3, 3]) < 1e-3 and np.allclose(error[:3, :3], np.eye(3), atol=5e-3)


def test_a_prior_with_two_modules_swapped_is_reported_and_overruled(demo):
    layout, model = demo
    points, normals, kind, ids, _ = observe(model, 13)
    a, b = 3, 8
    swapped = model.module_ids.copy()
    swapped[model.module_ids == a], swapped[model.module_ids == b] = b, a
    placements = {(b if m == a else a if m == b else m): p for m, p in model.placements.items()}
    from dataclasses import replace

    wrong = replace(
        model,
        module_ids=swapped,
        taxel_ids=swapped * 12 + model.pads,
        placements={m: replace(p, module_id=m) for m, p in placements.items()},
    )
    result = identify(points, normals, kind, layout, wrong)
    assigned = result.pad_ids >= 0
    assert (result.pad_ids[assigned] == ids[assigned]).all()
    text = " ".join(result.findings)
    assert f"module {a}: the prior has module {b} here" in text
    assert f"module {b}: the prior has module {a} here" in text


def test_pads_of_no_module_give_an_empty_answer(demo):
    layout, _ = demo
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.05, 0.05, size=(40, 3))
    normals = np.tile([0.0, 0.0, 1.0], (40, 1))
    result = identify(points, normals, np.full(40, "taxel"), layout)
    assert result.n_identified == 0 and (result.pad_ids == -1).all()


def test_a_placement_off_by_its_anchor_pads_error_is_refitted_to_its_pads():
    # the template placed on a pad lifted 1.45 mm off (a match needs 1.6 mm): every pad is
    # matched, but each about 1.45 mm away, so the placement scores little; refitted to the
    # pads it matched it lands on them and scores nearly the 14 of a perfect fit
    from skincal.identify.modules import _match_score, _refined, _turned

    geometry = TRIANGLE_10PAD
    thermal = np.array([k.value == "thermal" for k in geometry.kinds])
    kind = np.array([k.value for k in geometry.kinds])
    centre = geometry.centre_pad
    rel = geometry.offsets_m - geometry.offsets_m[centre]
    seen = rel - [1.45e-3, 0.0]  # every pad, seen from the anchor pad's wrong position
    seen[centre] = 0.0
    predicted = _turned(rel, np.array([0.0]))
    score, match = _match_score(predicted, seen, kind, thermal)
    assert score[0] < 4.0
    refitted, labels = _refined(score[0], match[0], predicted[0], seen, kind, thermal)
    assert refitted > 13.0
    assert list(labels) == list(range(geometry.n_pads))


def _corner_taxels(geometry):
    """The 3 taxels at the triangle's corners (farthest from its centre)."""
    taxels = geometry.taxel_pads
    radius = np.linalg.norm(geometry.offsets_m[taxels], axis=1)
    return taxels[np.argsort(radius)[-3:]]


def test_lattice_placements_of_the_10_pad_module():
    from skincal.identify.modules import lattice_placements

    geometry = TRIANGLE_10PAD
    template = geometry.offsets_m
    thermal = np.array([k.value == "thermal" for k in geometry.kinds])

    def turns_and_shifts(seen):
        return sorted(
            (
                round(np.degrees(np.arctan2(M[1, 0], M[0, 0]))) % 360,
                round(1e3 * np.linalg.norm(M[:2, 3]), 1),
            )
            for M, _ in lattice_placements(template, thermal, seen)
        )

    # every taxel seen: only the triangle's own turns
    assert turns_and_shifts(~thermal) == [(120, 0.0), (240, 0.0)]
    # with a thermal pad seen, no other placement puts it on a thermal pad
    assert turns_and_shifts(np.ones(len(template), bool)) == []
    # without its corners, the 7 taxels also fit the triangle turned upside down
    seen = ~thermal
    seen[_corner_taxels(geometry)] = False
    assert (180, 0.0) in turns_and_shifts(seen)
    for M, permutation in lattice_placements(template, thermal, seen):
        moved = template[seen] @ M[:2, :2].T + M[:2, 3]
        assert np.allclose(moved, template[permutation[seen]], atol=0.05 * geometry.pitch_m)


@pytest.mark.parametrize("with_prior", [True, False])
@pytest.mark.parametrize("seed", [21, 22, 23])
def test_a_module_seen_without_corners_or_thermal_pads_is_labelled_by_its_place(
    demo, seed, with_prior
):
    # seven taxels of a module fit its template pointing up and pointing down: its pads alone
    # cannot tell; the prior's module frame does, and so does its place among its
    # neighbours in the layout
    layout, model = demo
    points, normals, kind, ids, _ = observe(model, seed, drop=0.0)
    corners = _corner_taxels(TRIANGLE_10PAD)
    target = int(layout.modules[seed % len(layout.modules)].module_id)
    pad = ids % 12
    hidden = (ids // 12 == target) & (np.isin(pad, corners) | (kind == "thermal"))
    points, normals, kind, ids = points[~hidden], normals[~hidden], kind[~hidden], ids[~hidden]
    result = identify(points, normals, kind, layout, model if with_prior else None)
    on_target = ids // 12 == target
    assert (result.pad_ids[on_target] == ids[on_target]).all()


def _stray_for_a_shifted_labelling(geometry, seen_pads):
    """(2,) metres in the module's frame: a place where a turned or shifted labelling of the
    module puts a taxel, 3 mm or more from every pad of the module, with ``seen_pads`` seen:
    a false pad there makes that labelling hold one pad more than the true one."""
    from skincal.identify.modules import lattice_placements

    template = geometry.offsets_m
    kinds_thermal = ~np.isin(np.arange(len(template)), geometry.taxel_pads)
    seen = np.isin(np.arange(len(template)), seen_pads)
    for M, _ in lattice_placements(template, kinds_thermal, seen):
        moved = (
            np.c_[template, np.zeros(len(template)), np.ones(len(template))] @ np.linalg.inv(M).T
        )
        for i in geometry.taxel_pads:
            place = moved[i, :2]
            if np.linalg.norm(template - place, axis=1).min() > 3e-3:
                return place
    raise AssertionError("no shifted labelling puts a taxel off the module")


def test_a_stray_pad_does_not_shift_a_module_its_neighbours_place(demo):
    # four taxels of a module and one false pad where a shifted labelling puts a taxel: the
    # module's own fit holds all five in that labelling (the true one holds four), and its
    # neighbours, seen whole, place it right through the layout (the twin's copper lower
    # leg, adapted: 4 taxels under wrong ids so)
    layout, model = demo
    points, normals, kind, ids, T = observe(model, 3, drop=0.0)
    target = int(layout.modules[len(layout.modules) // 2].module_id)
    seen_pads = [2, 4, 5, 7]
    hidden = (ids // 12 == target) & ~np.isin(ids % 12, seen_pads)
    points, normals, kind, ids = points[~hidden], normals[~hidden], kind[~hidden], ids[~hidden]
    place = _stray_for_a_shifted_labelling(TRIANGLE_10PAD, seen_pads)
    T_frame_module = model.placements[target].T_frame_module
    stray = T @ T_frame_module @ np.r_[place, 0.0, 1.0]
    points = np.vstack([points, stray[:3]])
    normals = np.vstack([normals, normals[ids // 12 == target][0]])
    kind = np.append(kind, "taxel")
    result = identify(points, normals, kind, layout)
    on_target = ids // 12 == target
    assert (result.pad_ids[: len(ids)][on_target] == ids[on_target]).all()
    assert result.pad_ids[-1] == -1
