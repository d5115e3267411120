"""Solid (3D) procedural textures evaluated at surface points: a sum of random plane waves
over a few octaves. Smooth, seeded, and cheap enough for every pixel of every view."""

from __future__ import annotations

import numpy as np

WAVES_PER_OCTAVE = 4


class SolidNoise:
    """Noise in [0, 1] at 3D points; the waves are drawn once, so every view agrees."""

    def __init__(self, rng: np.random.Generator, octaves: int = 3):
        directions = rng.normal(size=(octaves * WAVES_PER_OCTAVE, 3))
        self.directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
        self.octave = np.repeat(np.arange(octaves), WAVES_PER_OCTAVE)
        self.phases = rng.uniform(0, 2 * np.pi, size=len(directions))
        self.jitter = rng.uniform(0.7, 1.4, size=len(directions))

    def __call__(self, points: np.ndarray, frequency: float) -> np.ndarray:
        """Noise at ``points`` (N, 3) metres; ``frequency`` in waves per metre (base octave)."""
        k = (2 * np.pi * frequency * self.jitter * 2.0**self.octave)[:, None] * self.directions
        amplitude = 0.5**self.octave
        waves = np.sin(
            np.asarray(points, dtype=np.float32) @ k.T.astype(np.float32)
            + self.phases.astype(np.float32)
        )
        value = waves @ amplitude.astype(np.float32)
        return 0.5 + 0.5 * value / amplitude.sum() * 2.0

    fractal = __call__
