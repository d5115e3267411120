import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skincal.geometry import (
    apply_transform,
    fit_plane,
    fit_rigid,
    fit_rigid_2d,
    invert_transform,
    make_transform,
)


@pytest.mark.parametrize("seed", range(5))
def test_fit_rigid_recovers_a_random_transform(seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3)
    source = rng.normal(size=(20, 3))
    target = source @ R.T + t
    fit = fit_rigid(source, target)
    np.testing.assert_allclose(fit.rotation, R, atol=1e-9)
    np.testing.assert_allclose(fit.translation, t, atol=1e-9)
    assert fit.rms < 1e-9 and not fit.reflection


def test_fit_rigid_never_returns_a_reflection():
    rng = np.random.default_rng(3)
    source = rng.normal(size=(10, 3))
    target = source * np.array([-1.0, 1.0, 1.0])  # a mirror image: no rotation fits exactly
    fit = fit_rigid(source, target)
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)
    assert fit.rms > 0.1


def test_fit_rigid_2d_with_reflection():
    rng = np.random.default_rng(4)
    source = rng.normal(size=(8, 2))
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ np.diag([-1.0, 1.0])
    target = source @ R.T + [1.0, 2.0]
    fit = fit_rigid_2d(source, target, allow_reflection=True)
    assert fit.reflection
    np.testing.assert_allclose(fit.rotation, R, atol=1e-9)


def test_transform_inverse_and_apply():
    T = make_transform(Rotation.from_euler("xyz", [0.1, -0.4, 1.2]).as_matrix(), [0.1, 0.2, -0.3])
    points = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(
        apply_transform(invert_transform(T), apply_transform(T, points)), points, atol=1e-12
    )


def test_fit_plane_normal_and_residuals():
    rng = np.random.default_rng(1)
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    basis = np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2]
    points = rng.normal(size=(50, 2)) @ basis.T + 0.5 * normal
    plane = fit_plane(points)
    assert abs(abs(plane.normal @ normal) - 1.0) < 1e-9
    assert plane.rms < 1e-12
    with pytest.raises(ValueError):
        fit_plane(points[:2])
