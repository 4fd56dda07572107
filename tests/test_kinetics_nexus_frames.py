"""Which plates and frames Nexus gives a foot's kinetics, and what the warnings name:
measured against the kinetics Nexus stored in the real files of ../shared/data."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.io import read_trial
from gaitangles.kinetics import compute_kinetics
from gaitangles.kinetics.reference import vicon_kinetics


def _stored_frames(t, side: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Capture frames where Nexus stored a non-zero ground reaction for ``side``."""
    g = vicon_kinetics(t)[side + "GroundReactionForce"]
    with np.errstate(invalid="ignore"):
        on = np.isfinite(g).all(axis=1) & (np.abs(g).sum(axis=1) > 0)
    return np.flatnonzero(on) + t.first_frame


@pytest.mark.parametrize(("rel", "plate", "other"), [
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", 2, "R"),
    ("openma-data/plugingait/PiGKadMed_Motion.c3d", 2, "L"),
    ("openma-data/plugingait/PiGKad_Motion_FootFlat.c3d", 2, "R"),
])
def test_shared_strike_names_capture_frames(rel: str, plate: int, other: str) -> None:
    """The frames the other foot takes of a strike are printed as capture frame numbers:
    those where Nexus stores that foot's ground reaction from the plate."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t)
    line = next(c.describe(t.first_frame) for c in r.contacts if c.plate == plate)
    m = re.search(rf"{other} on frames (\d+)-(\d+) of it", line)
    assert m, line
    a, b = int(m.group(1)), int(m.group(2))
    stored = _stored_frames(t, other)
    # the run of the other foot's stored frames that the printed range names
    assert a in stored and b in stored, (line, stored[:20])
    assert set(range(a, b + 1)) <= set(stored.tolist())
    assert a - 1 not in stored and b + 1 not in stored


def test_lost_frames_name_the_ankle_off_the_plate() -> None:
    """PiG_Motion-FlatFoot-Full: Nexus leaves frames 262-266 of the right stance on plate 1
    empty (the ankle centre 1-3 mm past the plate's edge), mid-trial (frames 148-462): the
    warning names that cause, not the trial's ends."""
    rel = "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = compute_kinetics(t)
    text = [str(w.message) for w in caught]
    lost = [m for m in text if "262-266" in m]
    assert lost, text
    assert all("trial's ends" not in m for m in lost), lost
    m = re.search(r"plate 1's strike .* on frame\(s\) 257, 262-266: its ankle joint centre "
                  r"is past the plate's edge by up to (\d+\.\d) mm", lost[0])
    assert m, lost[0]
    assert 2.0 < float(m.group(1)) < 4.0  # -502.98 against the edge at x = -499.92
    # Nexus leaves exactly those frames empty between the strike and the foot off
    stored = set(_stored_frames(t, "R").tolist())
    assert not stored & {257, 262, 263, 264, 265, 266}
    assert {258, 261, 267}.issubset(stored)
    ours = np.isfinite(r.outputs["RAnkleMoment"]).all(axis=1)
    assert not ours[np.array([257, 262, 266]) - t.first_frame].any()

