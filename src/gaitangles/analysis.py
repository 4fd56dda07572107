"""One call from a trial to its joint angles: the model choice, the subject, the static.

:func:`analyse` is what ``gaitangles angles`` (and ``cycles``, ``report``, ``kinetics``,
``scores``, ``batch`` through :func:`prepare`) does, for a Python user::

    >>> import gaitangles as ga
    >>> res = ga.analyse(ga.example_path(), "nexus")
    >>> res.angles["LKneeAngles"].shape
    (337, 3)
    >>> res.model_ran
    False

Steps, in this order: read the file (when given a path), fill gaps and filter (when
asked), choose the model (:func:`needs_model`): keep the trial's Nexus bones or compute
the Plug-in Gait virtual markers from the physical markers, resolving the subject from
``subject``, ``subject_file``, ``vsk``, ``mp`` and the PROCESSING groups of the static and
dynamic trials and calibrating on ``static`` (:func:`prepare`), then the angles of the
definition (:func:`gaitangles.pipeline.compute_angles`).

Errors and warnings name this module's parameters (``static=``, ``model='plugingait'``);
the command line turns them into its flags.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from .trial import Trial

if TYPE_CHECKING:
    from .preprocess.fill import FillRecord
    from .preprocess.filters import FilterSpec

__all__ = ["analyse", "prepare", "Results", "Prepared", "Model", "MODELS", "needs_model",
           "has_physical_markers", "any_physical_marker", "virtual_only_error",
           "resolve_model_subject", "prepared_trial", "gap_causes", "gap_message", "BONES",
           "filter_labels", "resolve_body_mass", "choose_body_mass", "BodyMass",
           "BODY_MASS_TOLERANCE"]

#: What ``model`` may be: ``"auto"`` (the trial's Nexus bones when it has them, else the
#: Plug-in Gait model), ``"bones"`` (never the model), ``"plugingait"`` (always the model).
Model = Literal["auto", "bones", "plugingait"]
MODELS: tuple[str, ...] = ("auto", "bones", "plugingait")

#: Nexus's bone points (O, A, L, P of each lower-body segment).
BONES: tuple[str, ...] = ("PEL", "LFE", "LTI", "LFO", "RFE", "RTI", "RFO")

PathLike = str | os.PathLike[str]
#: Subject values: a mapping (PROCESSING or VSK names, mm and radians), ``NAME=VALUE``
#: strings, or the path of a subject JSON (``gaitangles calibrate``).
SubjectArg = Mapping[str, float] | Iterable[str] | PathLike | None


@dataclass(frozen=True)
class Prepared:
    """A trial ready for the angles, and what the model step did to it.

    Attributes
    ----------
    trial : Trial
        The trial to compute angles on: with the computed virtual markers (``PELO`` ...
        ``RFOP``, joint centres) and the subject values used in ``trial.subject`` when the
        model ran; the input trial itself otherwise.
    model_ran : bool
        Whether the Plug-in Gait model computed the virtual markers.
    subject : mapping of str to float
        The subject values the model used (PROCESSING names, mm and radians); empty when
        the model did not run.
    subject_sources : mapping of str to str
        Where each value of ``subject`` came from: ``"subject="``, ``"subject_file=PATH"``,
        ``"vsk=PATH"``, ``"mp=PATH"``, ``"calibrated on STATIC"``, ``"PROCESSING of
        STATIC"``, ``"PROCESSING of TRIAL"`` or ``"default"``.
    static : Trial or None
        The static trial read and calibrated on, if any.
    """

    trial: Trial
    model_ran: bool = False
    subject: Mapping[str, float] = field(default_factory=dict)
    subject_sources: Mapping[str, str] = field(default_factory=dict)
    static: Trial | None = None


@dataclass(frozen=True)
class Results:
    """The result of :func:`analyse`.

    Attributes
    ----------
    angles : dict of str to ndarray, shape (n_frames, 3)
        Nexus labels (``LHipAngles`` ...) to angles in degrees.
    trial : Trial
        The trial the angles were computed on (with the virtual markers the model
        computed, after gap filling and filtering).
    definition : str
        ``"seed"`` or ``"nexus"``.
    model_ran, subject, subject_sources, static
        As :class:`Prepared`.
    warnings : tuple of Warning
        Every warning raised during the analysis (also re-emitted to the caller), each a
        :class:`~gaitangles.errors.GaitAnglesWarning` naming its cause.
    gaps : dict of str to (int, list of (str, int))
        For each output with frames without a value: how many, and the missing input
        markers with the number of those frames each is missing in (empty: degenerate
        geometry).
    fill_report : tuple of FillRecord
        What ``fill_gaps`` filled (empty when not asked).
    """

    angles: dict[str, NDArray[np.float64]]
    trial: Trial
    definition: str
    model_ran: bool = False
    subject: Mapping[str, float] = field(default_factory=dict)
    subject_sources: Mapping[str, str] = field(default_factory=dict)
    static: Trial | None = None
    warnings: tuple[Warning, ...] = ()
    gaps: dict[str, tuple[int, list[tuple[str, int]]]] = field(default_factory=dict)
    fill_report: tuple[FillRecord, ...] = ()

    def __repr__(self) -> str:
        return (f"Results({self.trial.name!r}, definition={self.definition!r}, "
                f"{len(self.angles)} outputs x {self.trial.n_frames} frames, "
                f"model_ran={self.model_ran}, {len(self.warnings)} warnings)")

    def table(self) -> dict[str, NDArray[np.generic]]:
        """The angle table: ``frame``, ``time``, then the angle columns, as
        :func:`gaitangles.pipeline.angle_table` (what ``gaitangles angles`` writes)."""
        from .pipeline import angle_table

        return angle_table(self.trial, self.angles)

    def to_dataframe(self) -> Any:
        """The angle table as a pandas DataFrame, the columns of the ``angles`` CSV.

        Raises
        ------
        MissingDependencyError
            pandas is not installed.
        """
        from ._optional import require

        pd = require("pandas", "Results.to_dataframe()")
        return pd.DataFrame(self.table())


# --------------------------------------------------------------------------- the model choice
def has_physical_markers(trial: Trial) -> bool:
    """Whether the trial holds every physical marker of the lower-body model."""
    from .plugin_gait.model import PHYSICAL_MARKERS

    m = trial.markers
    pelvis_back = "LPSI" in m or "RPSI" in m or "SACR" in m  # one PSI will do (Nexus)
    rest = [k for k in PHYSICAL_MARKERS if k not in ("LPSI", "RPSI", "SACR")]
    return pelvis_back and all(k in m for k in rest)


def any_physical_marker(trial: Trial) -> bool:
    """Whether the trial holds at least one physical marker of the lower-body model."""
    from .plugin_gait.model import PHYSICAL_MARKERS

    return any(k in trial.markers for k in PHYSICAL_MARKERS)


def needs_model(trial: Trial, model: str = "auto", *, asked: bool = False) -> bool:
    """Whether :func:`prepare` runs the Plug-in Gait model on ``trial``.

    Parameters
    ----------
    trial : Trial
    model : {"auto", "bones", "plugingait"}
    asked : bool
        A static or subject values were given: with ``model="auto"``, a trial without its
        bones then runs the model even when physical markers are missing (so that the
        model names them).
    """
    from .pipeline import missing_seed_markers

    _check_model(model)
    if model == "bones":
        return False
    if model == "plugingait":
        return True
    if not missing_seed_markers(trial.markers):
        return False
    # bones missing: run the model when asked for (a static, subject values) or when the
    # trial has every physical marker it needs; otherwise let the definition report the
    # missing markers (its message suggests static=)
    return asked or has_physical_markers(trial)


def filter_labels(trial: Trial, model_runs: bool) -> list[str] | None:
    """The points a filter smooths: the measured markers when the model runs (it then
    recomputes the virtual markers from them), else every labelled point the trial holds,
    Nexus's bones and joint centres included, since the angles and kinetics are then
    computed from those (``None``: :func:`gaitangles.preprocess.fill.physical_labels`).
    ``batch`` follows the same rule."""
    if model_runs:
        return None
    return [k for k in trial.markers if not k.startswith("*")]


def warn_unfilled_bones(trial: Trial, report: Sequence[Any]) -> None:
    """Warn once (:class:`~gaitangles.errors.FillWarning`) when filled physical markers
    leave the trial's stored bones with gaps over the same frames.

    Called when the model does not run: the angles then come from Nexus's bones, which the
    fill does not touch (a rigid segment's origin and axis points are not filled point by
    point), so the filled frames stay without a value. The warning names the frames and
    the fix, ``model='plugingait'`` (the virtual markers recomputed from the filled ones).
    """
    from .plugin_gait.model import PHYSICAL_MARKERS

    frames = np.zeros(trial.n_frames, dtype=bool)
    for rec in report:
        if rec.filled and rec.marker in PHYSICAL_MARKERS:
            frames[rec.first_frame - trial.first_frame: rec.last_frame - trial.first_frame + 1] \
                = True
    bones = [f"{s}{k}" for s in BONES for k in "OALP" if f"{s}{k}" in trial.markers]
    holed = [b for b in bones if np.isnan(trial.markers[b][frames]).any()]
    if not holed:
        return
    gap = frames & np.isnan(np.stack([trial.markers[b] for b in holed])).any(axis=(0, 2))
    idx = np.flatnonzero(gap) + trial.first_frame
    cuts = np.flatnonzero(np.diff(idx) > 1)
    runs = [f"{a}-{b}" if a != b else f"{a}" for a, b in
            zip(idx[np.r_[0, cuts + 1]], idx[np.r_[cuts, len(idx) - 1]], strict=True)]
    from .errors import FillWarning

    warnings.warn(FillWarning(
        f"{trial.source or trial.name}: the filled markers leave Nexus's stored bones "
        f"({', '.join(holed[:4])}{'...' if len(holed) > 4 else ''}) with gaps in frames "
        f"{', '.join(runs)}: the angles and kinetics use the bones, so those frames stay "
        "without a value; pass model='plugingait' to recompute the virtual markers from "
        "the filled markers"), stacklevel=3)


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(map(repr, MODELS))}, got {model!r}")


def virtual_only_error(trial: Trial, definition: str | None = None) -> Exception:
    """The error for a trial of virtual markers only, some of which are missing.

    The model cannot compute virtual markers without the physical ones, so the missing
    virtual markers are named (rather than the subject values the model would ask for).
    """
    from .errors import MissingMarkerError
    from .pipeline import missing_seed_markers
    from .plugin_gait.model import PHYSICAL_MARKERS

    m = trial.markers
    missing = [b + s for b in BONES for s in "OALP" if b + s not in m
               and any(b + t in m for t in "OALP")]
    missing += [b + "O" for b in BONES if not any(b + t in m for t in "OALP")]
    missing += [k for k in missing_seed_markers(m) if k not in missing
                and k not in PHYSICAL_MARKERS]
    what = (f"these virtual markers are missing: {', '.join(missing)}" if missing else
            "the Plug-in Gait model has nothing to compute them from")
    seed_physical = [k for k in missing_seed_markers(m) if k in PHYSICAL_MARKERS]
    if definition == "seed" and seed_physical:
        what += (f" (and the seed definition needs {', '.join(seed_physical)}; "
                 "definition='nexus' does not)")
    return MissingMarkerError(
        f"{trial.source or trial.name}: the trial holds only virtual markers (none of the "
        f"model's physical markers {', '.join(PHYSICAL_MARKERS[:4])}...), so they cannot be "
        f"computed again; {what}; export the trial again from Nexus with them, or with the "
        "physical markers"
    )


# --------------------------------------------------------------------------- the subject
def _split_subject(subject: SubjectArg, subject_file: PathLike | Mapping[str, float] | None
                   ) -> tuple[dict[str, float], PathLike | Mapping[str, float] | None]:
    """``subject`` as parsed values, and the subject file (``subject`` may be one)."""
    from .subject import parse_assignments

    if isinstance(subject, str | os.PathLike):
        if subject_file is not None:
            raise TypeError("give the subject file as subject= or as subject_file=, not both")
        return {}, subject
    if subject is None:
        return {}, subject_file
    if isinstance(subject, Mapping):
        from .subject import canonical_name

        return {canonical_name(str(k)): float(v) for k, v in subject.items()}, subject_file
    return parse_assignments(list(subject)), subject_file


def resolve_model_subject(
    *,
    subject: SubjectArg = None,
    subject_file: PathLike | Mapping[str, float] | None = None,
    vsk: PathLike | Mapping[str, float] | None = None,
    mp: PathLike | Mapping[str, float] | None = None,
    static: Trial | None = None,
    dynamic: Trial | None = None,
) -> tuple[dict[str, float], dict[str, str]]:
    """The subject values from every source (calibrated on ``static``) and where each
    came from.

    Precedence, highest first: ``subject``, the calibration on ``static`` (for the values
    it measures), ``subject_file``, ``vsk``, ``mp``, the static's PROCESSING, the dynamic
    trial's PROCESSING (:func:`gaitangles.plugin_gait.calibrate_with_sources`).

    Returns
    -------
    (values, sources) : dict of str to float, dict of str to str
        PROCESSING names to values (mm, radians), and to their source (see
        :attr:`Prepared.subject_sources`).

    Raises
    ------
    MissingParameterError
        A value the model needs comes from no source (the message names the parameters
        that can give it).
    """
    from .plugin_gait import calibrate_with_sources

    values, subject_file = _split_subject(subject, subject_file)
    out = calibrate_with_sources(cli=values, vsk=vsk, mp=mp, subject_file=subject_file,
                                 static=static, dynamic=dynamic)
    return out, _sources(out, values, subject_file, vsk, mp, static, dynamic)


def _sources(out: Mapping[str, float], values: Mapping[str, float], subject_file: object,
             vsk: object, mp: object, static: Trial | None, dynamic: Trial | None
             ) -> dict[str, str]:
    from .plugin_gait.calibration import CALIBRATED
    from .subject import _load, _processing, read_mp, read_subject_file, read_vsk

    def named(what: str, src: object) -> str:
        return f"{what}={src}" if isinstance(src, str | os.PathLike) else f"{what}="

    layers: list[tuple[str, Mapping[str, float]]] = [("subject=", values)]
    layers += [(named("subject_file", subject_file), _load(subject_file, read_subject_file)),
               (named("vsk", vsk), _load(vsk, read_vsk)), (named("mp", mp), _load(mp, read_mp))]
    if static is not None:
        layers.append((f"PROCESSING of {static.source or static.name}", _processing(static)))
    if dynamic is not None:
        layers.append((f"PROCESSING of {dynamic.source or dynamic.name}", _processing(dynamic)))
    sources: dict[str, str] = {}
    for k, v in out.items():
        if k in values:
            sources[k] = "subject="
            continue
        if static is not None and k in CALIBRATED:
            sources[k] = f"calibrated on {static.source or static.name}"
            continue
        sources[k] = next((name for name, layer in layers if layer.get(k) == v), "default")
    return sources


# --------------------------------------------------------------------------- body mass
#: Two body masses closer than this (kg) agree (float32 PROCESSING values, rounded MP files).
BODY_MASS_TOLERANCE = 0.1
#: The words of the :class:`~gaitangles.errors.BodyMassWarning` (``batch`` prints it per trial).
BODY_MASS_DISAGREE = "the body mass sources disagree"


@dataclass(frozen=True)
class BodyMass:
    """The kinetics' body mass and where it came from (:func:`resolve_body_mass`).

    Attributes
    ----------
    kg : float or None
        The mass used, kg; None when no source gives one (``required=False``).
    source : str
        The source of ``kg`` in the words of the parameters (``"body_mass=70"``,
        ``"the trial's PROCESSING:Bodymass"``, ``"mp='S.mp'"``...); empty when none.
    candidates : tuple of (str, float)
        Every source that gives a mass, in precedence order (the first is used).
    """

    kg: float | None
    source: str = ""
    candidates: tuple[tuple[str, float], ...] = ()


def _mass(value: object) -> float | None:
    """A body mass in kg, or None for "not set" (absent, zero, negative, not finite)."""
    try:
        kg = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return kg if np.isfinite(kg) and kg > 0 else None


def choose_body_mass(where: str, candidates: Iterable[tuple[str, object]], *,
                     required: bool = True, asked: str = "") -> BodyMass:
    """The first valid mass of ``candidates`` (``(source, value)`` in precedence order),
    warning when another source disagrees by more than :data:`BODY_MASS_TOLERANCE`.

    The rule of :func:`resolve_body_mass`, for a caller with sources of its own
    (``batch``'s sessions).

    Raises
    ------
    MissingParameterError
        ``required`` and no candidate gives a mass (> 0, finite); ``asked`` names the
        sources that were looked in.

    Warns
    -----
    BodyMassWarning
        Two sources disagree: both values and the one used are named.
    """
    found = tuple((src, kg) for src, v in candidates if (kg := _mass(v)) is not None)
    if not found:
        if not required:
            return BodyMass(None)
        from .errors import MissingParameterError

        raise MissingParameterError(
            f"{where}: no body mass ({asked or 'no source gives one'}); give it with "
            "body_mass=KG (or subject={'Bodymass': KG}, or an MP/VSK/subject file "
            "holding Bodymass)")
    src, kg = found[0]
    off = [(s, v) for s, v in found[1:] if abs(v - kg) > BODY_MASS_TOLERANCE]
    if off:
        from .errors import BodyMassWarning

        others = "; ".join(f"{s} gives {v:.6g} kg" for s, v in off)
        warnings.warn(BodyMassWarning(
            f"{where}: {BODY_MASS_DISAGREE}: {kg:.6g} kg from {src} is used, "
            f"{others} (precedence: body_mass=, subject={{'Bodymass': KG}}, the trial's "
            "PROCESSING, subject_file=/vsk=/mp=, the static's PROCESSING)"), stacklevel=3)
    return BodyMass(kg, src, found)


def resolve_body_mass(
    trial: Trial,
    *,
    body_mass: float | None = None,
    subject: SubjectArg = None,
    subject_file: PathLike | Mapping[str, float] | None = None,
    vsk: PathLike | Mapping[str, float] | None = None,
    mp: PathLike | Mapping[str, float] | None = None,
    static: Trial | PathLike | None = None,
    subject_prefix: str | None = None,
    required: bool = True,
    **_model: Any,
) -> BodyMass:
    """The body mass of the kinetics (kg), one rule whatever the model does.

    Precedence, highest first: ``body_mass``, ``subject``'s ``Bodymass``, the trial's own
    PROCESSING:Bodymass (what Nexus used for the kinetics it stored), the subject files
    (``subject_file``, ``vsk``, ``mp``'s ``$Bodymass``, in that order), the static's
    PROCESSING:Bodymass. A zero, negative or non-finite value means "not set". The model
    choice plays no part: ``mp=`` gives the mass with the trial's bones too.

    Parameters
    ----------
    trial : Trial
        The dynamic trial as read (its ``subject`` is its PROCESSING; not the trial
        :func:`prepare` returns, whose subject holds the resolved model values).
    body_mass : float, optional
        kg.
    subject, subject_file, vsk, mp, static, subject_prefix
        As :func:`prepare` (a static path is read for its PROCESSING group).
    required : bool
        Raise when no source gives a mass (else ``BodyMass(None)``).
    **_model
        Other keywords of :func:`prepare` (``model``...), ignored: the mass does not
        depend on them.

    Returns
    -------
    BodyMass

    Raises
    ------
    MissingParameterError
        ``required`` and no source gives a mass.
    InvalidFileError
        A subject file given cannot be read.

    Warns
    -----
    BodyMassWarning
        Two sources disagree by more than 0.1 kg (both values and the one used named).
    """
    from .subject import _load, read_mp, read_subject_file, read_vsk

    where = str(trial.source or trial.name)
    values, subject_file = _split_subject(subject, subject_file)

    def named(what: str, src: object) -> str:
        return f"{what}='{src}'" if isinstance(src, str | os.PathLike) else f"{what}= (values)"

    cands: list[tuple[str, object]] = []
    if body_mass is not None:
        cands.append((f"body_mass={float(body_mass):g}", body_mass))
    if "Bodymass" in values:
        given = float(values["Bodymass"])
        from .errors import MissingParameterError

        if not (np.isfinite(given) and given > 0):  # asked for, so not "not set"
            raise MissingParameterError(
                f"{where}: subject={{'Bodymass': {given:g}}} is not a body mass; give a "
                "number of kg > 0, or leave it out to take the trial's PROCESSING:Bodymass")
        cands.append((f"subject={{'Bodymass': {given:g}}}", values["Bodymass"]))
    cands.append(("the trial's PROCESSING:Bodymass", trial.subject.get("Bodymass")))
    for what, src, reader in (("subject_file", subject_file, read_subject_file),
                              ("vsk", vsk, read_vsk), ("mp", mp, read_mp)):
        if src is not None:
            cands.append((named(what, src), _load(src, reader).get("Bodymass")))
    if static is not None:
        st = _read(static, subject_prefix if _is_c3d(static) else None)
        cands.append((f"the static {Path(str(st.source or st.name)).name}'s "
                       "PROCESSING:Bodymass", st.subject.get("Bodymass")))
    got = trial.subject.get("Bodymass")
    asked = [f"PROCESSING:Bodymass is {'absent' if got is None else got}"]
    asked += [f"{what}= gives none" for what, src in (
        ("subject", values or None), ("subject_file", subject_file), ("vsk", vsk), ("mp", mp),
        ("static", static)) if src is not None]
    return choose_body_mass(where, cands, required=required, asked=", ".join(asked))


# --------------------------------------------------------------------------- prepare
def _read(path: Trial | PathLike, subject_prefix: str | None = None) -> Trial:
    if isinstance(path, Trial):
        return path
    from .io import read_trial

    return read_trial(path, subject_prefix=subject_prefix)


def _is_c3d(source: object) -> bool:
    """Whether ``source`` is the path of a C3D (a file that a subject prefix applies to)."""
    return isinstance(source, str | os.PathLike) and Path(source).suffix.lower() == ".c3d"


def fill_as_fill_gaps(trial: Trial, fill_gaps: int, fill_method: str = "auto",
                      ) -> tuple[Trial, list[Any]]:
    """:func:`gaitangles.preprocess.fill_trial` called for :func:`analyse`'s ``fill_gaps``
    and ``fill_method``: its errors and warnings name those parameters (the caller passed
    them), not ``max_gap`` and ``method``. Returns (trial, fill records)."""
    from .preprocess.fill import METHODS, fill_trial

    if fill_method not in METHODS:
        raise ValueError(f"fill_method must be one of {', '.join(METHODS)}, got "
                         f"{fill_method!r}")
    if isinstance(fill_gaps, bool) or not isinstance(fill_gaps, int | np.integer) or (
            fill_gaps < 1):
        raise ValueError(f"fill_gaps must be a whole number of frames >= 1, got {fill_gaps!r}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        filled, records = fill_trial(trial, max_gap=int(fill_gaps), method=fill_method)
    for w in caught:
        msg = str(w.message).replace("max_gap=", "fill_gaps=")
        category = w.category
        warnings.warn(category(msg) if isinstance(w.message, Warning) else msg, category,
                      stacklevel=3)
    return filled, [_in_fill_gaps_words(r) for r in records]


def _in_fill_gaps_words(record: Any) -> Any:
    """A fill record whose reason names ``fill_gaps=`` instead of ``max_gap=``."""
    import dataclasses

    reason = getattr(record, "reason", "")
    if isinstance(reason, str) and "max_gap=" in reason:
        return dataclasses.replace(record, reason=reason.replace("max_gap=", "fill_gaps="))
    return record


def prepare(
    trial: Trial,
    *,
    model: Model = "auto",
    static: Trial | PathLike | None = None,
    subject: SubjectArg = None,
    subject_file: PathLike | Mapping[str, float] | None = None,
    vsk: PathLike | Mapping[str, float] | None = None,
    mp: PathLike | Mapping[str, float] | None = None,
    definition: str | None = None,
    subject_prefix: str | None = None,
) -> Prepared:
    """The trial to compute angles on: with computed virtual markers when the model runs.

    Parameters
    ----------
    trial : Trial
        The dynamic trial.
    model : {"auto", "bones", "plugingait"}
        ``"auto"``: keep the trial's Nexus bones when it has them, else compute them from
        the physical markers; ``"bones"``: never compute them; ``"plugingait"``: always
        (stored bones replaced).
    static : Trial or path, optional
        A static trial to calibrate the model on (foot offsets, inter-ASIS distance).
    subject : mapping, iterable of ``"NAME=VALUE"`` or path, optional
        Subject values (VSK or PROCESSING names, mm and radians), or the path of a subject
        JSON written by ``gaitangles calibrate``.
    subject_file, vsk, mp : path or mapping, optional
        A subject JSON, a Vicon VSK (radians), a Vicon MP file (degrees, converted).
    definition : str, optional
        The definition the angles will use (names what it needs in a missing-marker
        error).
    subject_prefix : str, optional
        The subject to read in a ``static`` C3D whose labels carry several (``B`` for
        ``B:LASI``); only with a static C3D path.

    Returns
    -------
    Prepared

    Raises
    ------
    MissingMarkerError
        The model must run but the trial holds no physical marker.
    MissingParameterError
        A subject value the model needs comes from no source.
    InvalidFileError
        A label the model needs appears twice; a subject value is not ``NAME=VALUE``.
    UnsupportedParameterError
        ``subject_prefix`` without a static C3D to read.

    Warns
    -----
    GaitAnglesWarning
        Subject sources were given but the trial's Nexus bones are used.
    """
    if subject_prefix is not None and not _is_c3d(static):
        from .errors import UnsupportedParameterError

        raise UnsupportedParameterError(
            f"subject_prefix={subject_prefix!r}: prepare() reads no C3D (static is "
            f"{'a Trial' if isinstance(static, Trial) else repr(static)}); it picks the "
            "subject of a static C3D whose labels carry several")
    values, subject_file = _split_subject(subject, subject_file)  # a typo fails early
    # a static given as its own calibration gets a static's outputs (its anatomical foot)
    own = static is trial or (not isinstance(static, Trial) and _same_file(static, trial.source))
    from .plugin_gait.model import upper_case_markers

    trial = upper_case_markers(trial)  # 'lasi' read as LASI, with a warning
    given = [name for name, v in (("static", static), ("vsk", vsk), ("mp", mp),
                                  ("subject_file", subject_file), ("subject", values))
             if v is not None and not (isinstance(v, Mapping) and not v)]
    if not needs_model(trial, model, asked=bool(given)):
        if given:
            from .errors import GaitAnglesWarning

            warnings.warn(
                GaitAnglesWarning(
                    f"{trial.source or trial.name}: {', '.join(g + '=' for g in given)} "
                    "ignored by the model: the trial holds Nexus's virtual markers, which "
                    "are used; pass model='plugingait' to compute them from the physical "
                    "markers instead (a Bodymass they give still serves the kinetics)"
                ),
                stacklevel=2,
            )
        return Prepared(trial)
    from .pipeline import refuse_duplicate_labels
    from .plugin_gait import apply_model
    from .plugin_gait.model import PHYSICAL_MARKERS

    if not any_physical_marker(trial):
        raise virtual_only_error(trial, definition)
    refuse_duplicate_labels(trial, PHYSICAL_MARKERS)
    static_trial = _read(static, subject_prefix) if static is not None else None
    if static_trial is not None:
        static_trial = upper_case_markers(static_trial)
        refuse_duplicate_labels(static_trial, PHYSICAL_MARKERS)
    out, sources = resolve_model_subject(subject=values, subject_file=subject_file, vsk=vsk,
                                         mp=mp, static=static_trial, dynamic=trial)
    return Prepared(apply_model(trial, out, static=own), True, out, sources, static_trial)


def prepared_trial(trial: Trial, definition: str = "seed", **model: Any) -> Trial:
    """:func:`prepare`'s trial, with the seed definition's torsion warning
    (:func:`gaitangles.pipeline.warn_seed_torsion`): what :func:`analyse` computes the
    angles on. ``model``: the keywords of :func:`prepare` (``model``, ``static``...)."""
    from .pipeline import warn_seed_torsion

    out = prepare(trial, definition=definition, **model).trial
    warn_seed_torsion(out, definition)
    return out


def _same_file(a: PathLike | None, b: PathLike | None) -> bool:
    if a is None or b is None:
        return False
    try:
        return Path(a).samefile(b)
    except OSError:
        return False


# --------------------------------------------------------------------------- analyse
def gap_causes(trial: Trial, angles: Mapping[str, NDArray[np.float64]], definition: str
               ) -> dict[str, tuple[int, list[tuple[str, int]]]]:
    """For each output with frames without a value: their number and the missing inputs
    (marker, frames it is missing in); an empty list means degenerate geometry."""
    from .plugin_gait.nexus import missing_inputs

    out: dict[str, tuple[int, list[tuple[str, int]]]] = {}
    for k, v in angles.items():
        bad = np.asarray(np.isnan(v).any(axis=1))
        count = int(bad.sum())
        if count:
            out[k] = (count, list(missing_inputs(trial.markers, k, bad, definition)))
    return out


def gap_message(trial: Trial, gaps: Mapping[str, tuple[int, list[tuple[str, int]]]]) -> str:
    """``LKneeAngles 12/300 (missing: LANK in 12), ...``; empty when there is no gap."""
    parts = []
    for k, (count, named) in gaps.items():
        why = ", ".join(f"{m} in {c}" for m, c in named) if named else "none: degenerate geometry"
        parts.append(f"{k} {count}/{trial.n_frames} (missing: {why})")
    return ", ".join(parts)


def analyse(
    trial: Trial | PathLike,
    definition: str = "seed",
    *,
    model: Model = "auto",
    static: Trial | PathLike | None = None,
    subject: SubjectArg = None,
    subject_file: PathLike | Mapping[str, float] | None = None,
    vsk: PathLike | Mapping[str, float] | None = None,
    mp: PathLike | Mapping[str, float] | None = None,
    allow_truncated: bool = False,
    subject_prefix: str | None = None,
    fill_gaps: int | None = None,
    fill_method: str = "auto",
    filter: FilterSpec | str | None = None,  # noqa: A002 - the CLI's --filter
    analogs: bool = False,
    gap_warning: bool = True,
) -> Results:
    """The joint angles of a trial, as ``gaitangles angles`` computes them.

    Parameters
    ----------
    trial : Trial or path
        A trial, or a ``.c3d`` / Nexus ``.csv`` / ``.trc`` file to read.
    definition : str
        A registered angle definition (``"seed"``, ``"nexus"``, or one added with
        :func:`gaitangles.registry.register`; :func:`gaitangles.pipeline.compute_angles`).
    model, static, subject, subject_file, vsk, mp
        The model choice and the subject's sources (:func:`prepare`).
    allow_truncated : bool
        Read the complete frames of a C3D cut short (path input only).
    subject_prefix : str, optional
        In a C3D whose labels carry several subjects (``NAME:LKNE``), the one to read: in
        ``trial`` when it is a C3D path, and in ``static`` when it is one (the static of a
        multi-subject session is read as the same subject).
    fill_gaps : int, optional
        Fill marker gaps up to this many frames (``fill_method``: ``"auto"``, ``"spline"``,
        ``"pattern"``, ``"rigid"``) before the model.
    filter : FilterSpec or str, optional
        ``"woltring:MSE"`` or ``"butterworth:HZ"``: smooth the markers after filling.
    analogs : bool
        Also read the analog channels and force plates (for the kinetics; path input
        only).
    gap_warning : bool
        Warn (:class:`~gaitangles.errors.GapWarning`) about frames without a value
        (``Results.gaps`` holds them either way; ``gaitangles cycles`` flags gappy cycles
        instead).

    Returns
    -------
    Results

    Raises
    ------
    GaitAnglesError
        Bad input (the subclass says which: a missing marker, a subject value, a damaged
        file); messages name the parameters of this function.
    UnsupportedParameterError
        A reading option with nothing to read: ``allow_truncated`` or ``analogs`` with a
        :class:`Trial`, ``subject_prefix`` when neither ``trial`` nor ``static`` is a C3D
        path (an option is refused, never ignored).

    Warns
    -----
    GapWarning
        Frames without a value, naming the missing markers.
    TorsionWarning
        With the seed definition, a tibial torsion above 1 deg.
    """
    seen: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                res = _analyse(trial, definition, model=model, static=static,
                               subject=subject, subject_file=subject_file, vsk=vsk, mp=mp,
                               allow_truncated=allow_truncated, subject_prefix=subject_prefix,
                               fill_gaps=fill_gaps, fill_method=fill_method, filter=filter,
                               analogs=analogs, gap_warning=gap_warning)
            finally:
                seen = list(caught)
    finally:  # also when it failed: what was warned before the error is said
        for w in seen:  # the caller's filters decide what is shown (or raised)
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return Results(**{**res, "warnings": tuple(w.message for w in seen  # type: ignore[misc]
                                                   if isinstance(w.message, Warning))})


def _analyse(trial: Trial | PathLike, definition: str, *, model: Model,
             static: Trial | PathLike | None, subject: SubjectArg,
             subject_file: PathLike | Mapping[str, float] | None,
             vsk: PathLike | Mapping[str, float] | None,
             mp: PathLike | Mapping[str, float] | None, allow_truncated: bool,
             subject_prefix: str | None, fill_gaps: int | None, fill_method: str,
             filter: FilterSpec | str | None, analogs: bool,  # noqa: A002
             gap_warning: bool) -> dict[str, Any]:
    from .pipeline import compute_angles, warn_seed_torsion
    from .registry import get_definition

    get_definition(definition)  # an unknown name: UnknownDefinitionError, before any read
    _check_model(model)
    _split_subject(subject, subject_file)  # a typo fails before the file is read
    _refuse_reading_options(trial, static, allow_truncated=allow_truncated,
                            subject_prefix=subject_prefix, analogs=analogs)
    if not isinstance(trial, Trial):
        trial = _read_input(Path(trial), allow_truncated=allow_truncated,
                            subject_prefix=subject_prefix if _is_c3d(trial) else None,
                            analogs=analogs)
    spec = filter
    if isinstance(spec, str):
        from .preprocess.filters import parse_filter

        spec = parse_filter(spec)
    if spec is not None:
        spec.check_rate(trial.rate, trial.source or trial.name)
    report: tuple[Any, ...] = ()
    if fill_gaps is not None:
        trial, records = fill_as_fill_gaps(trial, fill_gaps, fill_method)
        report = tuple(records)
        asked = any(v is not None for v in (static, subject, subject_file, vsk, mp))
        if not needs_model(trial, model, asked=asked):
            warn_unfilled_bones(trial, report)
    if spec is not None:
        from .preprocess.filters import filter_trial

        asked = any(v is not None for v in (static, subject, subject_file, vsk, mp))
        trial = filter_trial(trial, spec,
                             labels=filter_labels(trial, needs_model(trial, model, asked=asked)))
    prep = prepare(trial, model=model, static=static, subject=subject,
                   subject_file=subject_file, vsk=vsk, mp=mp, definition=definition,
                   subject_prefix=subject_prefix if _is_c3d(static) else None)
    warn_seed_torsion(prep.trial, definition)
    angles = compute_angles(prep.trial, definition)  # type: ignore[arg-type]
    gaps = gap_causes(prep.trial, angles, definition)
    if gaps and gap_warning:
        from .errors import GapWarning

        where = prep.trial.source or prep.trial.name
        warnings.warn(GapWarning(f"{where}: frames without a value: "
                                 f"{gap_message(prep.trial, gaps)}"), stacklevel=3)
    return {"angles": angles, "trial": prep.trial, "definition": definition,
            "model_ran": prep.model_ran, "subject": prep.subject,
            "subject_sources": prep.subject_sources, "static": prep.static, "gaps": gaps,
            "fill_report": report}


def _refuse_reading_options(trial: Trial | PathLike, static: Trial | PathLike | None, *,
                            allow_truncated: bool, subject_prefix: str | None,
                            analogs: bool) -> None:
    """Refuse, by name, a reading option that no file read here would take."""
    from .errors import UnsupportedParameterError

    if isinstance(trial, Trial):
        given = [f"{name}=True" for name, v in (("allow_truncated", allow_truncated),
                                                ("analogs", analogs)) if v]
        if given:
            raise UnsupportedParameterError(
                f"{trial.source or trial.name}: {', '.join(given)}: trial is a Trial, "
                "already read; these options apply to reading a file (pass its path, or "
                "give them to read_trial)")
    if subject_prefix is not None and not (_is_c3d(trial) or _is_c3d(static)):
        what = (trial.source or trial.name) if isinstance(trial, Trial) else str(trial)
        raise UnsupportedParameterError(
            f"{what}: subject_prefix={subject_prefix!r}: no C3D is read here (neither "
            "trial nor static is a C3D path); it picks the subject of a C3D whose labels "
            "carry several")


def _read_input(path: Path, *, allow_truncated: bool, subject_prefix: str | None,
                analogs: bool) -> Trial:
    from .io import read_trial

    return read_trial(path, analogs=analogs, allow_truncated=allow_truncated,
                      subject_prefix=subject_prefix)
