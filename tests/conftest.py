"""Shared fixtures: where the real recordings are, and small synthetic motions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("skelfix", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("skelfix")

REPO = Path(__file__).resolve().parent.parent
#: the shared recordings (not shipped with the package); override with SKELFIX_SHARED_DATA
SHARED_DATA = Path(os.environ.get("SKELFIX_SHARED_DATA", REPO.parent / "shared" / "data"))
TEST_DATA = Path(__file__).resolve().parent / "data"


def shared(*parts: str) -> Path:
    """Path to a file under the shared data folder; skips the test when it is absent."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared recording {p} not available (set SKELFIX_SHARED_DATA to the data folder)")
    return p


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.exists():
        pytest.skip(f"shared data folder {SHARED_DATA} not available (set SKELFIX_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
