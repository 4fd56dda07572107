"""Model options: compute Plug-in Gait virtual markers from physical markers when needed."""

from __future__ import annotations

import argparse

from ..trial import Trial


def add_model_options(p: argparse.ArgumentParser) -> None:
    """Options that select and parameterise the Plug-in Gait model (issue: PiG model)."""


def prepare_trial(trial: Trial, args: argparse.Namespace) -> Trial:
    """Return the trial to compute angles on (with computed virtual markers if asked)."""
    return trial
