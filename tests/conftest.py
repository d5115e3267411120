"""Shared fixtures: the real iCub reference files (never copied into the repository).

They are found via ``SKINCAL_ICUB_DATA`` or ``../shared/data/icub`` next to the repository.
Tests that need them skip with a reason when absent, or fail when ``SKINCAL_REQUIRE_DATA=1``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _icub_data_dir() -> Path | None:
    candidates = []
    if os.environ.get("SKINCAL_ICUB_DATA"):
        candidates.append(Path(os.environ["SKINCAL_ICUB_DATA"]))
    candidates.append(REPO.parent / "shared" / "data" / "icub")
    for candidate in candidates:
        if (candidate / "skinGui").is_dir() and (candidate / "positions").is_dir():
            return candidate
    return None


@pytest.fixture(scope="session")
def icub_data() -> Path:
    found = _icub_data_dir()
    if found is None:
        message = (
            "iCub reference data not found: set SKINCAL_ICUB_DATA or place it at "
            f"{REPO.parent / 'shared' / 'data' / 'icub'}"
        )
        if os.environ.get("SKINCAL_REQUIRE_DATA") == "1":
            pytest.fail(message + " (SKINCAL_REQUIRE_DATA=1)")
        pytest.skip(message)
    return found


@pytest.fixture(scope="session")
def robot():
    from skincal.model.urdf import RobotDescription

    return RobotDescription.load()
