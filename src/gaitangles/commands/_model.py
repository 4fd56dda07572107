"""Model options: the flags of :func:`gaitangles.analysis.prepare` (the library decides).

``--model auto`` (default) keeps a trial's Nexus bones when it has them and otherwise runs
the model of :mod:`gaitangles.plugin_gait`; ``--model plugingait`` always runs it (the
stored bones are replaced); ``--model bones`` never does. Subject values come from
``--subject NAME=VALUE`` (repeatable), ``--subject-file``, ``--vsk``, ``--mp``, then the
PROCESSING groups of the static and dynamic trials (:func:`gaitangles.subject.resolve_subject`);
with ``--static`` the static trial is calibrated first (:func:`gaitangles.plugin_gait.calibrate`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..analysis import BONES, any_physical_marker, has_physical_markers, virtual_only_error
from ..trial import Trial

__all__ = ["add_model_options", "model_kwargs", "prepare_trial", "model_subject", "static_prefix",
           "body_mass_of",
           "needs_model", "has_physical_markers", "any_physical_marker", "virtual_only_error",
           "BONES"]


def add_model_options(p: argparse.ArgumentParser, *, static: bool = True) -> None:
    """Options that select and parameterise the Plug-in Gait model."""
    g = p.add_argument_group("Plug-in Gait model (virtual markers from physical markers)")
    if static:
        g.add_argument(
            "--static", type=Path, default=None, metavar="STATIC.c3d",
            help="static trial to calibrate the model on (foot offsets, inter-ASIS distance)",
        )
    g.add_argument("--vsk", type=Path, default=None, metavar="SUBJECT.vsk",
                   help="Vicon subject file (angles in radians)")
    g.add_argument("--mp", type=Path, default=None, metavar="SUBJECT.mp",
                   help="Vicon MP file (angles in degrees, converted)")
    g.add_argument(
        "--subject", action="append", default=[], metavar="NAME=VALUE",
        help="a subject parameter, VSK or PROCESSING name, mm / radians (repeatable), "
        "e.g. --subject LeftLegLength=920 --subject MarkerDiameter=14",
    )
    g.add_argument("--subject-file", type=Path, default=None, metavar="subject.json",
                   help="subject values written by 'gaitangles calibrate'")
    g.add_argument(
        "--model", choices=("auto", "bones", "plugingait"), default="auto",
        help="auto: compute the virtual markers only when the trial lacks Nexus's bones "
        "(default); bones: use the stored ones; plugingait: always compute them",
    )


def model_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The model keywords of :func:`gaitangles.analysis.analyse` / ``prepare`` from the
    command's flags (``--model``, ``--static``, ``--subject``, ``--subject-file``, ``--vsk``,
    ``--mp``)."""
    return {
        "model": getattr(args, "model", "auto"),
        "static": getattr(args, "static", None),
        "subject": list(getattr(args, "subject", None) or []) or None,
        "subject_file": getattr(args, "subject_file", None),
        "vsk": getattr(args, "vsk", None),
        "mp": getattr(args, "mp", None),
    }


def needs_model(trial: Trial, args: argparse.Namespace) -> bool:
    """Whether ``prepare_trial`` will run the model on ``trial``."""
    from ..analysis import needs_model as needs

    kw = model_kwargs(args)
    asked = any(kw[k] for k in ("static", "vsk", "mp", "subject_file", "subject"))
    return needs(trial, kw["model"], asked=asked)


def model_subject(
    args: argparse.Namespace,
    *,
    dynamic: Trial | None = None,
    static: Trial | None = None,
) -> dict[str, float]:
    """Resolve the subject from the command's flags and trials, calibrating on ``static``."""
    from ..analysis import resolve_model_subject

    kw = model_kwargs(args)
    return resolve_model_subject(subject=kw["subject"], subject_file=kw["subject_file"],
                                 vsk=kw["vsk"], mp=kw["mp"], static=static,
                                 dynamic=dynamic)[0]


def prepare_trial(trial: Trial, args: argparse.Namespace) -> Trial:
    """The trial to compute angles on: :func:`gaitangles.analysis.prepare` called with the
    command's flags (the returned trial holds the computed virtual markers when the model
    runs, else it is ``trial`` itself)."""
    from ..analysis import prepare

    return prepare(trial, definition=getattr(args, "definition", None),
                   **model_kwargs(args), **static_prefix(args)).trial


def static_prefix(args: argparse.Namespace) -> dict[str, Any]:
    """``subject_prefix`` for reading ``--static`` (a C3D): the static of a multi-subject
    session is read as the subject ``--subject-prefix`` names, like the dynamic trial."""
    prefix = getattr(args, "subject_prefix", None)
    static = getattr(args, "static", None)
    if prefix is not None and static is not None and Path(static).suffix.lower() == ".c3d":
        return {"subject_prefix": prefix}
    return {}


def body_mass_of(trial: Trial, args: argparse.Namespace, static: Trial | None = None
                 ) -> float | None:
    """The kinetics' body mass (kg) from the command's flags and files
    (:func:`gaitangles.analysis.resolve_body_mass`: ``--body-mass``, ``--subject
    Bodymass=``, the trial's PROCESSING, ``--subject-file`` / ``--vsk`` / ``--mp``, the
    static's PROCESSING), whatever ``--model`` is; None when no source gives one (the
    kinetics then say so). ``trial``: the trial as read; ``static``: the static already
    read (else ``--static`` is read for its PROCESSING)."""
    from ..analysis import resolve_body_mass

    kw = model_kwargs(args)
    if static is not None:
        kw["static"] = static
    return resolve_body_mass(trial, body_mass=getattr(args, "body_mass", None),
                             required=False, **kw, **static_prefix(args)).kg
