"""Least-squares rigid fits (Kabsch) and plane fits, with results that say how well they fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RigidFit:
    """Result of fitting ``target ~ R @ source + t``.

    ``rotation`` (d, d) (a proper rotation unless ``reflection``), ``translation`` (d,),
    ``residuals`` (N,) per-point distances after the fit, in the points' units.
    """

    rotation: np.ndarray
    translation: np.ndarray
    residuals: np.ndarray
    reflection: bool = False

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2))) if self.residuals.size else 0.0

    @property
    def max(self) -> float:
        return float(self.residuals.max()) if self.residuals.size else 0.0

    @property
    def transform(self) -> np.ndarray:
        """(d+1, d+1) homogeneous matrix of the fit."""
        d = self.rotation.shape[0]
        T = np.eye(d + 1)
        T[:d, :d] = self.rotation
        T[:d, d] = self.translation
        return T

    def apply(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation


def _kabsch(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray | None, allow_reflection: bool
):
    source = np.asarray(source, dtype=float)
    target = np.asarray(target, dtype=float)
    if source.shape != target.shape or source.ndim != 2:
        raise ValueError(f"source {source.shape} and target {target.shape} must both be (N, d)")
    if source.shape[0] == 0:
        raise ValueError("cannot fit a rigid transform to zero points")
    w = np.ones(len(source)) if weights is None else np.asarray(weights, dtype=float)
    w = w / w.sum()
    mu_s = w @ source
    mu_t = w @ target
    H = (source - mu_s).T @ ((target - mu_t) * w[:, None])
    U, _, Vt = np.linalg.svd(H)
    d = np.ones(source.shape[1])
    reflection = np.linalg.det(Vt.T @ U.T) < 0
    if reflection and not allow_reflection:
        d[-1] = -1.0
        reflection = False
    R = Vt.T @ np.diag(d) @ U.T
    t = mu_t - R @ mu_s
    residuals = np.linalg.norm(source @ R.T + t - target, axis=1)
    return RigidFit(R, t, residuals, bool(reflection))


def fit_rigid(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None
) -> RigidFit:
    """Best rotation + translation mapping ``source`` (N, 3) onto ``target`` (N, 3)."""
    return _kabsch(source, target, weights, allow_reflection=False)


def fit_scale(source: np.ndarray, target: np.ndarray) -> float:
    """The scale of the best similarity (rotation, translation, scale; Umeyama 1991) mapping
    ``source`` (N, 3) onto ``target`` (N, 3): how many times larger ``target`` is."""
    source = np.asarray(source, dtype=float)
    target = np.asarray(target, dtype=float)
    rotation = fit_rigid(source, target).rotation
    spread = source - source.mean(axis=0)
    return float(np.sum((target - target.mean(axis=0)) * (spread @ rotation.T)) / np.sum(spread**2))


def fit_rigid_2d(
    source: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray | None = None,
    allow_reflection: bool = False,
) -> RigidFit:
    """Best 2D rotation (optionally with reflection) + translation, (N, 2) -> (N, 2)."""
    return _kabsch(source, target, weights, allow_reflection)


@dataclass(frozen=True)
class PlaneFit:
    """A plane through ``centroid`` (3,) with unit ``normal`` (3,); ``residuals`` (N,) signed."""

    centroid: np.ndarray
    normal: np.ndarray
    residuals: np.ndarray

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2))) if self.residuals.size else 0.0


def fit_plane(points: np.ndarray) -> PlaneFit:
    """Least-squares plane through ``points`` (N>=3, 3); the normal's sign is arbitrary."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise ValueError(f"need (N>=3, 3) points, got {points.shape}")
    centroid = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - centroid)
    normal = Vt[2] / np.linalg.norm(Vt[2])
    return PlaneFit(centroid, normal, (points - centroid) @ normal)
