"""Shared fixtures: where the real Vicon data live, and small synthetic helpers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
TESTS_DATA = Path(__file__).resolve().parent / "data"
SHARED = Path(os.environ.get("GAITANGLES_SHARED", REPO.parent / "shared"))
SHARED_DATA = SHARED / "data"


def shared_file(relative: str) -> Path:
    """Path of a file in ../shared/data, or skip the test with the reason."""
    p = SHARED_DATA / relative
    if not p.exists():
        pytest.skip(f"{relative} not available: ../shared/data is absent on this machine")
    return p


def data_file(relative: str) -> Path:
    """A real file: ../shared/data when present, else the open-licence copy in tests/data."""
    p = SHARED_DATA / relative
    if p.exists():
        return p
    local = TESTS_DATA / Path(relative).name
    if local.exists():
        return local
    pytest.skip(f"{relative}: neither ../shared/data nor tests/data holds it")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


@pytest.fixture
def example_c3d() -> Path:
    import gaitangles

    return gaitangles.example_path()
