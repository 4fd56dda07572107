"""Shared fixtures: where the real Vicon data live, and small synthetic helpers."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
TESTS_DATA = Path(__file__).resolve().parent / "data"
SHARED = Path(os.environ.get("GAITANGLES_SHARED", REPO.parent / "shared"))
SHARED_DATA = SHARED / "data"

# pyproject's pytest ``pythonpath`` puts src/ on this process's path; the CLI tests run
# ``python -m gaitangles`` (and batch workers) in new processes, which read PYTHONPATH
_SRC = str(REPO / "src")
if _SRC not in os.environ.get("PYTHONPATH", "").split(os.pathsep):
    os.environ["PYTHONPATH"] = os.pathsep.join(
        p for p in (_SRC, os.environ.get("PYTHONPATH", "")) if p
    )

#: Set by ``.ci/run`` when ``../shared/data`` is beside the checkout: then a test that needs the
#: reference data and skips is a failure (a skip there would hide a missing file or a bad path).
REQUIRE_DATA = os.environ.get("GAITANGLES_REQUIRE_DATA", "") not in ("", "0")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):  # type: ignore[no-untyped-def]
    """With GAITANGLES_REQUIRE_DATA, turn a skipped reference test into a failure."""
    outcome = yield
    report = outcome.get_result()
    if not REQUIRE_DATA or not report.skipped or hasattr(report, "wasxfail"):
        return
    longrepr = report.longrepr
    reason = str(longrepr[-1]) if isinstance(longrepr, tuple) else str(longrepr)
    if item.get_closest_marker("reference") is not None or "shared/data" in reason:
        report.outcome = "failed"
        report.longrepr = (
            f"reference test skipped although GAITANGLES_REQUIRE_DATA is set: {reason}"
        )


def shared_file(relative: str) -> Path:
    """Path of a file in ../shared/data, or skip the test with the reason."""
    p = SHARED_DATA / relative
    if not p.exists():
        pytest.skip(f"{relative} not available: ../shared/data is absent on this machine")
    return p


def rewrite_c3d(tmp: Path, name: str, edit: Callable[[Any], None],
                relative: str = "gaitalytics/test_small.c3d") -> Path:
    """A copy of a real C3D of ../shared/data (default the shipped trial's original)
    changed by ``edit(c)`` on its ezc3d object and written to ``tmp / name``."""
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d(str(shared_file(relative)))
    edit(c)
    out = tmp / name
    c.write(str(out))
    return out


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
