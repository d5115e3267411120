"""The capture's scale from the pads' pitch: a model built from the layout, scaled by a known
factor and moved, is measured at that factor."""

import numpy as np

from skincal.geometry.fit import fit_scale
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import demo_layout, demo_module_frames
from skincal.model.metric_scale import estimate_metric_scale


def measured_demo_model(scale: float, noise_m: float, seed: int = 0):
    """The demo part, every module's pads ``scale`` times apart, with noise; all measured."""
    layout = demo_layout()
    model = model_from_module_frames(layout, demo_module_frames(layout), "demo_link")
    rng = np.random.default_rng(seed)
    positions = model.positions * scale + rng.normal(0, noise_m, model.positions.shape)
    sources = np.full(len(positions), "measured")
    return layout, type(model)(**{**model.__dict__, "positions": positions, "sources": sources})


def test_fit_scale_recovers_a_similarity():
    rng = np.random.default_rng(1)
    source = rng.normal(size=(20, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    target = 1.037 * source @ q.T + (0.1, 0.2, -0.3)
    assert abs(fit_scale(source, target) - 1.037) < 1e-12


def test_a_known_scale_is_measured():
    for scale in (0.99, 1.0, 1.012):
        layout, model = measured_demo_model(scale, noise_m=0.0)
        estimate = estimate_metric_scale(model, layout)
        assert abs(estimate.scale - scale) < 1e-9  # the modules are rigid and flat
        assert estimate.n_modules == len(layout.modules)


def test_noise_gives_an_honest_standard_error():
    errors, reported = [], []
    for seed in range(20):
        layout, model = measured_demo_model(1.01, noise_m=0.25e-3, seed=seed)
        estimate = estimate_metric_scale(model, layout)
        errors.append(estimate.scale - 1.01)
        reported.append(estimate.std_error)
    # the spread over noise draws is what the estimate says it is, within a factor 2
    assert 0.5 < np.std(errors) / np.mean(reported) < 2.0


def test_too_few_measured_modules_tell_nothing():
    layout, model = measured_demo_model(1.0, noise_m=0.0)
    model.sources[model.module_ids > np.unique(model.module_ids)[3]] = "layout-fill"
    assert estimate_metric_scale(model, layout) is None


def wrapped_on_cylinder(layout, radius_m: float, scale: float, noise_m: float, seed: int = 0):
    """Every module of the demo layout as a flexible PCB wrapped round a cylinder of
    ``radius_m`` (lengths along the surface kept: the pattern's x becomes an arc), its axis
    at a random angle in the module's plane, then the whole ``scale`` times larger."""
    from skincal.model.module_geometry import placed_offsets

    rng = np.random.default_rng(seed)
    rows = {"module": [], "pad": [], "p": []}
    for sensor in layout.modules:
        flat = placed_offsets(sensor.geometry.offsets_m, 0.0, sensor.mirror)
        angle = rng.uniform(0, np.pi)
        c, s = np.cos(angle), np.sin(angle)
        x, y = ((flat - flat.mean(axis=0)) @ np.array([[c, -s], [s, c]])).T
        bent = np.c_[radius_m * np.sin(x / radius_m), y, radius_m * (1 - np.cos(x / radius_m))]
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q *= np.sign(np.linalg.det(q))
        placed = scale * bent @ q.T + rng.normal(0, 0.1, 3)
        rows["module"] += [sensor.module_id] * len(flat)
        rows["pad"] += list(range(len(flat)))
        rows["p"].append(placed + rng.normal(0, noise_m, placed.shape))
    return np.array(rows["module"]), np.array(rows["pad"]), np.vstack(rows["p"])


def test_modules_bent_on_a_shell_read_their_true_scale():
    layout, model = measured_demo_model(1.0, noise_m=0.0)
    by_pad = {(m, p): i for i, (m, p) in enumerate(zip(model.module_ids, model.pads, strict=True))}
    for radius_m in (0.03, 0.06):
        for scale in (0.99, 1.01):
            modules, pads, points = wrapped_on_cylinder(layout, radius_m, scale, 0.05e-3)
            positions = model.positions.copy()
            for m, p, point in zip(modules, pads, points, strict=True):
                positions[by_pad[(m, p)]] = point
            bent = type(model)(**{**model.__dict__, "positions": positions})
            estimate = estimate_metric_scale(bent, layout)
            # a flat pattern would read these up to about 1 % small
            assert abs(estimate.scale - scale) < 0.001, (radius_m, scale, estimate.scale)
