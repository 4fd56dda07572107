"""gaitangles: Vicon / Plug-in Gait lower-limb joint angles.

>>> import gaitangles as ga
>>> trial = ga.read_trial(ga.example_path())
>>> angles = ga.seed_angles(trial.markers)
>>> angles["LKneeAngles"].shape[1]
3

One call does what ``gaitangles angles`` does (the model, subject and static included)::

    >>> res = ga.analyse(ga.example_path(), "nexus")
    >>> res.angles["LPelvisAngles"].shape
    (337, 3)
"""

from __future__ import annotations

from pathlib import Path

from .analysis import Results, analyse, prepare
from .angles import ANGLE_COLUMNS, JOINT_OUTPUTS, joint_angles, seed_angles
from .errors import GaitAnglesError
from .io import read_c3d, read_nexus_csv, read_trial
from .trial import Event, Trial

__version__ = "0.1.0"

__all__ = [
    "ANGLE_COLUMNS",
    "JOINT_OUTPUTS",
    "Event",
    "Results",
    "analyse",
    "GaitAnglesError",
    "Trial",
    "example_path",
    "joint_angles",
    "prepare",
    "read_c3d",
    "read_nexus_csv",
    "read_trial",
    "seed_angles",
    "__version__",
]


def example_path() -> Path:
    """Path of the real Nexus 2.10 trial shipped with the package.

    ``test_small.c3d`` from python-gaitalytics (MIT licence, (c) 2024 Andre Boeni): 337
    frames at 100 Hz, Plug-in Gait full body with Vicon's virtual markers, angles and 13
    gait events.
    """
    return Path(__file__).parent / "data" / "test_small.c3d"
