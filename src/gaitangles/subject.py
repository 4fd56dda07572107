"""Subject parameters for the Plug-in Gait model: where they come from, in which units.

Names are Nexus's ``PROCESSING`` names (``LLegLength``, ``RKneeWidth``, ``MarkerDiameter``,
``LTibialTorsion``...). The VSK spelling (``LeftLegLength``, ``RightKneeWidth``), the
Workstation spelling (``Marker Diameter``, ``Left Foot Flat``) and the MP spelling
(``$LLegLength``) are mapped onto them by :func:`canonical_name`.

Units (checked on the files in ``../shared/data``, see ``docs/plugin_gait.md``):

* lengths in mm everywhere;
* angles (``*TibialTorsion``, ``*ThighRotation``, ``*ShankRotation``, ``*StaticPlantFlex``,
  ``*StaticRotOff``, ``*AnkleAbAdd``) in **radians** in PROCESSING and in VSK files
  (``Test.vsk``'s LeftStaticPlantFlex = 0.25269871950149536 is byte for byte the value in
  ``Static_trial.c3d``'s PROCESSING) and in **degrees** in MP files (``42798.mp``:
  ``$LTibialTorsion = -19``); :func:`read_mp` converts them to radians.

Precedence (:func:`resolve_subject`): the CLI, then a subject file written by
``gaitangles calibrate``, then the VSK, then the MP file, then the PROCESSING group of the
static trial, then that of the dynamic trial. A zero in a PROCESSING group means "not
set" (Nexus writes zeros before calibration) and gives way to a later source; an explicit
zero from the CLI, a subject file, a VSK or an MP file is kept.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .errors import (  # noqa: F401 - SubjectUsageError, SubjectValueError re-exported
    DefaultParameterWarning,
    InvalidFileError,
    MissingParameterError,
    SubjectUsageError,
    SubjectValueError,
)

__all__ = [
    "ANGLE_PARAMETERS",
    "MODEL_PARAMETERS",
    "REQUIRED_PARAMETERS",
    "DEFAULT_MARKER_DIAMETER",
    "canonical_name",
    "parse_assignments",
    "read_vsk",
    "read_mp",
    "read_subject_file",
    "write_subject_file",
    "resolve_subject",
    "missing_parameter_error",
    "check_plausible",
    "PLAUSIBLE_MM",
]

#: Nexus's default marker diameter (mm) when no source gives one.
DEFAULT_MARKER_DIAMETER = 14.0

#: Parameters the dynamic model cannot do without (lengths, mm).
REQUIRED_PARAMETERS: tuple[str, ...] = (
    "LLegLength", "RLegLength", "LKneeWidth", "RKneeWidth", "LAnkleWidth", "RAnkleWidth",
)

#: The parameters of the lower-body model (what ``gaitangles calibrate`` writes).
MODEL_PARAMETERS: tuple[str, ...] = (
    "MarkerDiameter", "InterAsisDistance", "PelvisLength", "Bodymass", "Height",
    *(s + n for s in "LR" for n in (
        "LegLength", "KneeWidth", "AnkleWidth", "AsisTrocanterDistance", "TibialTorsion",
        "ThighRotation", "ShankRotation", "StaticPlantFlex", "StaticRotOff", "SoleDelta",
        "FootFlat", "AnkleAbAdd")),
)

_ANGLE_STEMS = ("TibialTorsion", "ThighRotation", "ShankRotation", "StaticPlantFlex",
                "StaticRotOff", "AnkleAbAdd")
#: Angle-valued parameters (radians inside gaitangles).
ANGLE_PARAMETERS: frozenset[str] = frozenset(s + a for s in "LR" for a in _ANGLE_STEMS)

_WHERE = {
    "LLegLength": "the subject's measurements (VSK LeftLegLength)",
    "InterAsisDistance": "a static trial (measured) or the VSK",
}


def canonical_name(name: str) -> str:
    """Map a VSK / MP / Workstation / PROCESSING parameter name to the PROCESSING name.

    >>> canonical_name("LeftLegLength"), canonical_name("$RKneeWidth")
    ('LLegLength', 'RKneeWidth')
    >>> canonical_name("Marker Diameter"), canonical_name("Left Foot Flat")
    ('MarkerDiameter', 'LFootFlat')
    """
    n = name.strip().lstrip("$").replace(" ", "")
    for long, short in (("Left", "L"), ("Right", "R")):
        if n.startswith(long) and len(n) > len(long) and n[len(long)].isupper():
            n = short + n[len(long):]
    if n not in KNOWN_PARAMETERS:  # 'leftleglength', 'LLEGLENGTH': any case
        n = _LOWER_NAMES.get(n.lower(), n)
    return n


def missing_parameter_error(name: str, value: object = None) -> MissingParameterError:
    """The error for a required parameter that no source gave (or gave as 0)."""
    vsk = name
    if name[:1] in "LR" and name[1:2].isupper():
        vsk = ("Left" if name[0] == "L" else "Right") + name[1:]
    got = "" if value is None else f" (got {value!r}; zeros mean 'not set' in PROCESSING)"
    where = _WHERE.get(name, "the subject's measurements")
    return MissingParameterError(
        f"subject parameter '{name}' is needed by the Plug-in Gait model and no source gives "
        f"it{got}; it comes from {where}: pass subject={{'{vsk}': VALUE}}, a VSK file (vsk=, "
        f"parameter {vsk}), an MP file (mp=, ${name}), a subject file (subject_file=), or "
        "a static/dynamic C3D whose PROCESSING group holds it"
    )


#: Names ``subject=`` (``--subject``) accepts (PROCESSING spelling; VSK spellings map onto them).
KNOWN_PARAMETERS: frozenset[str] = frozenset(MODEL_PARAMETERS) | ANGLE_PARAMETERS | frozenset(
    s + n for s in "LR" for n in ("HindFootFlat", "UseFloorFF", "ElbowWidth", "WristWidth",
                                  "HandThickness", "ShoulderOffset")
) | {"HeadOffset", "Static"}


#: Lower-cased PROCESSING and VSK spellings of every known name, to its PROCESSING name.
_LOWER_NAMES: dict[str, str] = {
    **{k.lower(): k for k in KNOWN_PARAMETERS},
    **{("left" if k[0] == "L" else "right") + k[1:].lower(): k
       for k in KNOWN_PARAMETERS if k[:1] in "LR" and k[1:2].isupper()},
}

#: Plausible values (mm) of the lengths the model uses; outside: a unit mistake.
PLAUSIBLE_MM: dict[str, tuple[float, float]] = {
    **{s + "LegLength": (250.0, 1500.0) for s in "LR"},
    **{s + "KneeWidth": (40.0, 250.0) for s in "LR"},
    **{s + "AnkleWidth": (30.0, 200.0) for s in "LR"},
    **{s + "AsisTrocanterDistance": (10.0, 200.0) for s in "LR"},
    "InterAsisDistance": (80.0, 500.0),
    "MarkerDiameter": (3.0, 50.0),
}


def check_plausible(name: str, value: float, source: str) -> None:
    """Refuse a length outside :data:`PLAUSIBLE_MM` (zero, "not set", is let through).

    Raises
    ------
    SubjectValueError
        The message names the parameter, its source, the unit and the likely fix.
    """
    bounds = PLAUSIBLE_MM.get(name)
    if bounds is None or value == 0.0:
        return
    lo, hi = bounds
    if lo <= value <= hi:
        return
    hint = ""
    if value < lo:
        for unit, factor in (("m", 1000.0), ("cm", 10.0)):
            if lo <= value * factor <= hi:
                hint = f"; it looks like {unit}: {value:g} {unit} is {value * factor:g} mm"
                break
    raise SubjectValueError(
        f"subject parameter {name} = {value:g} (from {source}) is not a plausible length in "
        f"mm (expected {lo:g}-{hi:g} mm){hint}; subject lengths are in millimetres: give "
        f"{_vsk_name(name)} in mm"
    )


def parse_assignments(items: Iterable[str]) -> dict[str, float]:
    """Parse ``NAME=VALUE`` strings (``subject=[...]``, the CLI's ``--subject``), values as
    stored (radians, mm).

    Raises
    ------
    SubjectUsageError
        Not ``NAME=VALUE``, not a number, or a name no Plug-in Gait parameter has (with the
        closest known name): a typo must not silently leave the real value unset.
    """
    import difflib

    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise SubjectUsageError(
                f"subject value {item!r}: expected NAME=VALUE, e.g. "
                "subject={'LeftLegLength': 920}"
            )
        try:
            v = float(value)
        except ValueError:
            raise SubjectUsageError(
                f"subject value {item!r}: the value {value!r} is not a number"
                f"{_comma_hint(value)}"
            ) from None
        key = canonical_name(name)
        if key not in KNOWN_PARAMETERS:
            close = difflib.get_close_matches(key, sorted(KNOWN_PARAMETERS), n=1, cutoff=0.6)
            hint = f"; did you mean '{_vsk_name(close[0])}'?" if close else ""
            raise SubjectUsageError(
                f"subject value {item!r}: '{name.strip()}' is not a Plug-in Gait subject parameter"
                f"{hint} (VSK names such as LeftLegLength, or PROCESSING names such as "
                "LLegLength)"
            )
        out[key] = v
    return out


def _vsk_name(name: str) -> str:
    if name[:1] in "LR" and name[1:2].isupper():
        return ("Left" if name[0] == "L" else "Right") + name[1:]
    return name


def read_vsk(path: str | os.PathLike[str]) -> dict[str, float]:
    """Subject parameters of a Vicon VSK (XML) file, angles in radians as stored.

    Every ``<StaticParameter>`` / ``<Parameter>`` with a numeric ``VALUE`` is kept;
    one without a ``VALUE`` (unset in Nexus) is left out.
    """
    import xml.etree.ElementTree as ET

    p = Path(path)
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InvalidFileError(f"{p}: not a readable VSK (XML) file: {exc}") from None
    out: dict[str, float] = {}
    for el in root.iter():
        if el.tag not in ("StaticParameter", "Parameter"):
            continue
        name, value = el.get("NAME"), el.get("VALUE")
        if not name or value is None:
            continue
        if not value.strip():
            continue  # VALUE="": unset, as without a VALUE
        key = canonical_name(name)
        try:
            v = float(value)
        except ValueError:
            if key not in KNOWN_PARAMETERS:
                continue  # a text value of a parameter the model does not use
            raise InvalidFileError(
                f"{p}: parameter {name} has VALUE={value!r}, not a number"
                f"{_comma_hint(value)}; correct it in the VSK (or remove its VALUE to leave "
                "it unset)"
            ) from None
        if key in out and out[key] != v and key in KNOWN_PARAMETERS:
            raise InvalidFileError(
                f"{p}: parameter {name} is given twice, as {out[key]:g} and {v:g}; keep "
                "one of them in the VSK"
            )
        out[key] = v
    if not out:
        raise InvalidFileError(f"{p}: no subject parameters (<StaticParameter NAME VALUE>)")
    return out


_MP_LINE = re.compile(r"^\s*\$?([A-Za-z][\w ]*?)\s*=\s*([-+0-9.eE]\S*)")


def _comma_hint(value: str) -> str:
    """The fix for a decimal comma (``1040,5``), else nothing."""
    if re.fullmatch(r"\s*[-+]?[0-9]*,[0-9]+\s*", value):
        return f" (a decimal comma? write {value.strip().replace(',', '.')})"
    return ""


def read_mp(path: str | os.PathLike[str]) -> dict[str, float]:
    """Subject parameters of a Vicon MP file (``$Name = value``); angles to radians.

    MP files store angles in degrees (``$LTibialTorsion = -19``); they are converted to
    radians so that every source has the units of PROCESSING.
    """
    p = Path(path)
    try:
        # utf-8-sig: a BOM (Notepad's "UTF-8") must not hide the first parameter
        text = p.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise InvalidFileError(f"{p}: cannot read the MP file: {exc}") from None
    out: dict[str, float] = {}
    seen: dict[str, tuple[int, float]] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        m = _MP_LINE.match(line)
        if not m:
            continue
        name = canonical_name(m.group(1))
        raw = m.group(2)
        try:
            v = float(raw)
        except ValueError:
            if name not in KNOWN_PARAMETERS:
                continue
            # before: the number was cut at the first other character ("1040,5" read as
            # 1040, "92cm" as 92), a wrong value used without a word
            raise InvalidFileError(
                f"{p}: line {lineno}: ${m.group(1)} = {raw!r} is not a number"
                f"{_comma_hint(raw)}; correct the value in the MP file"
            ) from None
        if name in seen and seen[name][1] != v and name in KNOWN_PARAMETERS:
            raise InvalidFileError(
                f"{p}: ${m.group(1)} is given twice, {seen[name][1]:g} on line {seen[name][0]} "
                f"and {v:g} on line {lineno}; keep one of them in the MP file"
            )
        seen[name] = (lineno, v)
        out[name] = math.radians(v) if name in ANGLE_PARAMETERS else v
    if not out:
        raise InvalidFileError(f"{p}: no '$Name = value' lines: not an MP file")
    return out


def read_subject_file(path: str | os.PathLike[str]) -> dict[str, float]:
    """A subject JSON written by ``gaitangles calibrate`` (or by hand): ``{name: value}``.

    Either a flat object of numbers or ``{"parameters": {...}}``; angles in radians.
    """
    p = Path(path)
    text = ""
    try:
        text = p.read_text(encoding="utf-8-sig")
        data = json.loads(text)
    except (OSError, ValueError) as exc:
        kind = _other_kind(text) if isinstance(exc, ValueError) else ""
        raise InvalidFileError(f"{p}: not a readable subject JSON file: {exc}{kind}") from None
    if not isinstance(data, dict):
        raise InvalidFileError(f"{p}: expected a JSON object of parameter: number")
    nested = isinstance(data.get("parameters"), dict)
    if nested:
        data = data["parameters"]
    out: dict[str, float] = {}
    names: dict[str, str] = {}
    for k, v in data.items():
        if not nested and str(k).strip().lower() in _SUBJECT_FILE_NOTES:
            continue  # "units", "source": notes beside the values of a flat file
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise InvalidFileError(
                f"{p}: {k!r} is {json.dumps(v)}, not a number; give each subject value as a "
                "number (lengths mm, angles radians)"
            )
        try:
            value = float(v)
        except ValueError:
            raise InvalidFileError(
                f"{p}: {k!r} is {json.dumps(v)}, not a number; give each subject value as a "
                "number (lengths mm, angles radians)"
            ) from None
        if not math.isfinite(value):
            raise InvalidFileError(f"{p}: {k!r} is {v!r}; give a finite number")
        key = canonical_name(str(k))
        if key not in KNOWN_PARAMETERS:
            _check_typo(p, str(k), key)
        if key in out and out[key] != value:
            # before: "LKneeWidth": 102 and "LeftKneeWidth": 110, the later won silently
            raise InvalidFileError(
                f"{p}: {key} is given twice, {names[key]!r}: {out[key]:g} and {k!r}: "
                f"{value:g}; keep one of them"
            )
        out[key] = value
        names[key] = str(k)
    return out


def _other_kind(text: str) -> str:
    """The fix when a subject file is a VSK or an MP file given in the wrong place."""
    head = text.lstrip()[:200]
    if head.startswith("<"):
        return "; it is XML: give a VSK with vsk=VSK"
    if head.startswith("$"):
        return "; it holds '$Name = value' lines: give an MP file with mp=MP"
    return ""


def _check_typo(p: Path, name: str, key: str) -> None:
    """Refuse a subject file's name that is a misspelt parameter (``LKneeWidht``): before,
    it was ignored and the real parameter taken from another source without a word."""
    import difflib

    known = sorted(KNOWN_PARAMETERS | {_vsk_name(k) for k in KNOWN_PARAMETERS})
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.85) or \
        difflib.get_close_matches(name, known, n=1, cutoff=0.85)
    if close:
        raise InvalidFileError(
            f"{p}: {name!r} is not a Plug-in Gait subject parameter; did you mean "
            f"'{close[0]}'? Correct the name (an unknown name is not used)"
        )


#: Keys of a flat subject file that are notes, not values.
_SUBJECT_FILE_NOTES = frozenset({"units", "source", "comment", "comments", "description",
                                 "subject", "name"})


def write_subject_file(
    values: Mapping[str, float], path: str | os.PathLike[str], *, source: str = ""
) -> None:
    """Write ``values`` as subject JSON (atomic), with a note on units."""
    from .io.writers import atomic_path

    doc: dict[str, Any] = {
        "units": "lengths mm, angles radians (Nexus PROCESSING names)",
        "source": source,
        "parameters": {k: float(v) for k, v in sorted(values.items())},
    }
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")


def _processing(src: object) -> dict[str, float]:
    if src is None:
        return {}
    subj = getattr(src, "subject", src)
    out = {}
    for k, v in dict(subj).items():  # type: ignore[call-overload]
        try:
            out[canonical_name(str(k))] = float(v)
        except (TypeError, ValueError):
            continue
    return out


def _load(src: object, reader: Any) -> dict[str, float]:
    if src is None:
        return {}
    if isinstance(src, Mapping):
        return {canonical_name(str(k)): float(v) for k, v in src.items()}
    return dict(reader(src))


def _source_name(src: object, default: str, *, processing: bool = False) -> str:
    if isinstance(src, (str, os.PathLike)):
        return str(src)
    where = getattr(src, "source", None) or getattr(src, "name", None)
    if where:
        return f"{where} PROCESSING" if processing else str(where)
    return default


def resolve_subject(
    cli: Mapping[str, float] | Iterable[str] | None = None,
    vsk: str | os.PathLike[str] | Mapping[str, float] | None = None,
    mp: str | os.PathLike[str] | Mapping[str, float] | None = None,
    subject_file: str | os.PathLike[str] | Mapping[str, float] | None = None,
    static: object = None,
    dynamic: object = None,
    *,
    required: Iterable[str] = REQUIRED_PARAMETERS,
) -> dict[str, float]:
    """Merge subject parameters from every source, highest precedence first.

    Parameters
    ----------
    cli : mapping or iterable of ``"NAME=VALUE"``, optional
        ``subject=`` values (the CLI's ``--subject``; any spelling, units as PROCESSING:
        mm, radians).
    vsk, mp, subject_file : path or mapping, optional
        A VSK file, an MP file (degrees, converted), a ``gaitangles calibrate`` JSON.
    static, dynamic : Trial or mapping, optional
        Trials (or their ``subject`` mappings) whose PROCESSING values are used last,
        the static's first. Zeros there mean "not set".
    required : iterable of str
        Names that must end up positive; others are optional.

    Returns
    -------
    dict of str to float
        PROCESSING names to values (mm, radians). ``MarkerDiameter`` is always present.

    Raises
    ------
    MissingParameterError
        A required parameter is absent from every source (the message names it and
        where it could come from).

    Warns
    -----
    DefaultParameterWarning
        ``MarkerDiameter`` came from no source: Nexus's default of 14 mm is used.
    """
    if cli is not None and not isinstance(cli, Mapping):
        cli = parse_assignments(cli)
    explicit = [
        _load(cli, dict),
        _load(subject_file, read_subject_file),
        _load(vsk, read_vsk),
        _load(mp, read_mp),
    ]
    processing = [_processing(static), _processing(dynamic)]
    names = ["subject=", _source_name(subject_file, "the subject file"),
             _source_name(vsk, "the VSK"), _source_name(mp, "the MP file"),
             _source_name(static, "the static trial", processing=True),
             _source_name(dynamic, "the dynamic trial", processing=True)]
    for layer, where in zip(explicit + processing, names, strict=True):
        for k, v in layer.items():
            check_plausible(k, v, where)
    out: dict[str, float] = {}
    for layer in reversed(processing):
        for k, v in layer.items():
            if v != 0.0 or k not in out:
                out[k] = v
    for layer in reversed(explicit):
        out.update(layer)
    if not out.get("MarkerDiameter"):
        # the trial it is for (the dynamic's name, else the static's), so that a batch's or
        # a report's warnings say which trial
        trial = next((str(w) for src in (dynamic, static)
                      if (w := getattr(src, "source", None) or getattr(src, "name", None))),
                     None)
        warnings.warn(
            DefaultParameterWarning(
                (f"{trial}: " if trial else "")
                + "MarkerDiameter is not given by any source; using Nexus's default of "
                f"{DEFAULT_MARKER_DIAMETER:g} mm (set it with subject={{'MarkerDiameter': VALUE}})"
            ),
            stacklevel=2,
        )
        out["MarkerDiameter"] = DEFAULT_MARKER_DIAMETER
    for name in required:
        got = out.get(name)
        if got is None or not (got > 0.0):
            raise missing_parameter_error(name, got)
    return out
