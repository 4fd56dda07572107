"""C3D reader: the only module that imports ezc3d for reading.

Converts ezc3d's ``(4, n_points, n_frames)`` arrays once into time-first ``(n_frames, 3)``
arrays in mm, separates Vicon's model outputs (POINT:ANGLES, FORCES, MOMENTS, POWERS) from
the markers without unit-scaling them, strips subject prefixes, merges POINT:LABELS2...,
treats residual -1 and exact 0,0,0 as gaps, and reads the EVENT group.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import (
    GaitAnglesWarning,
    InvalidFileError,
    UnsupportedFormatError,
)
from ..trial import Event, Trial
from ._common import (
    UNIT_TO_MM,
    duplicates,
    guess_output_type,
    make_events,
    segment_length_problem,
    split_subjects,
    zeros_to_nan,
)
from .analog import AnalogBlock, analogs_from_ezc3d
from .c3d_format import (  # noqa: F401  (re-exported: the write-back and tools use them)
    HEADER_MAX_FRAMES,
    C3DLayout,
    ParamRecord,
    check_c3d_layout,
    dec_float,
    frames_to_read,
    parameter_lookup,
    parse_parameter_section,
)

__all__ = ["read_c3d", "check_c3d_layout", "C3DLayout"]

_OUTPUT_GROUPS = {
    "ANGLES": "angle",
    "FORCES": "force",
    "MOMENTS": "moment",
    "POWERS": "power",
    "SCALARS": "scalar",
    "REACTIONS": "force",
}

_dec_float = dec_float  # the name earlier versions exported


def _param_dict(ez: Any) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for gname, group in ez["parameters"].items():
        if not isinstance(group, dict):
            continue
        out[gname] = {}
        for pname, p in group.items():
            if pname == "__METADATA__" or not isinstance(p, dict):
                continue
            out[gname][pname] = p.get("value")
    return out


def _strings(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    return list(map(str, value))  # a new list (callers extend it)


def _texts(group: Mapping[str, Any], name: str) -> tuple[str, ...]:
    """``tuple(_strings(group.get(name)))``; from the fast reader's groups, the text
    decoded once per process, without copies."""
    text = getattr(group, "text", None)
    if text is not None:
        found = text(name)
        if found is not None:
            return found  # type: ignore[no-any-return]
    return tuple(_strings(group.get(name)))


def _scalar(value: Any) -> float | None:
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    return float(arr[0]) if arr.size else None


def _point_labels(point: Mapping[str, Any], n_points: int) -> list[str]:
    labels = list(_texts(point, "LABELS"))
    k = 2
    while f"LABELS{k}" in point:
        labels += _texts(point, f"LABELS{k}")
        k += 1
    labels = labels[:n_points]
    labels += [f"unnamed_{i}" for i in range(len(labels), n_points)]
    return labels


def _events(params: Mapping[str, Mapping[str, Any]], rate: float) -> tuple[Event, ...]:
    ev = params.get("EVENT", {})
    labels = _texts(ev, "LABELS")
    if not labels:
        return ()
    n = len(labels)
    # EVENT:USED may be absent (ezc3d-written files): the arrays' length says it then
    used = None
    if "USED" in ev:  # the fast reader's group decodes the first number alone
        scalar = getattr(ev, "scalar", None)
        used = scalar("USED") if scalar is not None else _scalar(ev.get("USED"))
    if used is not None and np.isfinite(used) and used >= 0:
        n = min(n, int(used))
    contexts = [*_texts(ev, "CONTEXTS"), *["General"] * n]
    raw = ev.get("TIMES")
    if raw is None:
        return ()
    times = np.asarray(raw, dtype=float)
    if times.ndim == 2 and times.shape[0] == 2:
        secs = times[0] * 60.0 + times[1]
    elif times.ndim == 2 and times.shape[1] == 2:
        secs = times[:, 0] * 60.0 + times[:, 1]
    else:  # flat, interleaved [min, sec, min, sec, ...]
        flat = times.ravel()
        pairs = flat[: (flat.size // 2) * 2].reshape(-1, 2)
        secs = pairs[:, 0] * 60.0 + pairs[:, 1]
    n = min(n, secs.size)
    return make_events(labels[:n], contexts[:n], secs[:n].tolist(), rate)


def _event_problem(params: Mapping[str, Mapping[str, Any]]) -> str | None:
    """Why the EVENT group's arrays do not describe the same events (LABELS, CONTEXTS and
    TIMES of different lengths, or shorter than EVENT:USED), or None: :func:`_events`
    reads the events all of them describe, and the others are lost."""
    ev = params.get("EVENT", {})
    labels = _texts(ev, "LABELS")
    raw = ev.get("TIMES")
    if not labels or raw is None:
        return None
    times = np.asarray(raw, dtype=float)
    n_times = (times.shape[1] if times.ndim == 2 and times.shape[0] == 2
               else times.shape[0] if times.ndim == 2 and times.shape[1] == 2
               else times.size // 2)
    sizes = {"LABELS": len(labels), "TIMES": n_times}
    contexts = _texts(ev, "CONTEXTS")
    if contexts:
        sizes["CONTEXTS"] = len(contexts)
    used = None
    if "USED" in ev:
        scalar = getattr(ev, "scalar", None)
        used = scalar("USED") if scalar is not None else _scalar(ev.get("USED"))
    n = min(sizes.values())
    if used is not None and np.isfinite(used) and used >= 0:
        if int(used) <= n:
            return None  # USED says how many: the arrays may be longer (padding)
        head = f"EVENT:USED says {int(used)} events, but "
        n_read = min(int(used), sizes["LABELS"], n_times)
    elif len(set(sizes.values())) == 1:
        return None
    else:
        head = ""
        n_read = min(sizes["LABELS"], n_times)
    counts = ", ".join(f"{k} holds {v}" for k, v in sizes.items())
    sideless = n_read - sizes.get("CONTEXTS", n_read)
    what = (f"{n_read} events are read" + (f", the last {sideless} without a side (no "
                                           "CONTEXTS: General)" if sideless > 0 else ""))
    return (f"{head}EVENT:{counts}: {what}; the EVENT group is damaged: check the events "
            "(the stances and cycles follow them)")


def read_c3d(
    path: str | os.PathLike[str],
    *,
    allow_truncated: bool = False,
    subject_prefix: str | None = None,
) -> Trial:
    """Read a C3D file (any Vicon version) into a :class:`~gaitangles.Trial`.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    allow_truncated : bool
        Read a file shorter than its header declares, keeping the complete frames.
    subject_prefix : str, optional
        The subject to read in a trial of several (``Pat01`` for ``Pat01:LKNE``); default:
        the first, with a warning naming the others.

    Returns
    -------
    Trial
        Markers in mm (n_frames, 3), model outputs unscaled, events, PROCESSING values.

    Raises
    ------
    InvalidFileError, TruncatedFileError
        Not a C3D, or cut short.
    UnsupportedFormatError
        A big-endian file, or more than the 65535 frames ezc3d decodes (the fast reader,
        ``read_trial``'s default, reads both).
    """
    path = Path(path)
    layout = check_c3d_layout(path)
    if layout.n_frames > HEADER_MAX_FRAMES:
        # ezc3d 1.7 decodes at most the 16-bit header's 65535 frames: refuse rather than
        # return a shorter trial (the fast reader reads every frame)
        raise UnsupportedFormatError(
            f"{path}: the trial holds {layout.n_frames} frames, more than the "
            f"{HEADER_MAX_FRAMES} the C3D library ezc3d reads; read it with engine='fast' "
            "(what the commands use)"
        )
    layout.warn()
    n_read = frames_to_read(path, layout, allow_truncated)
    truncated_frames = n_read if n_read < layout.n_frames else None

    import ezc3d  # the only place ezc3d is imported for reading

    try:
        ez = ezc3d.c3d(str(path), extract_forceplat_data=False)
    except Exception as exc:  # ezc3d raises RuntimeError / IOError for damaged files
        detail = str(exc).split(". If you want to ignore")[0]  # ezc3d's own API hint
        raise InvalidFileError(
            f"{path}: damaged C3D: the C3D library ezc3d could not read it ({detail}); "
            "re-export the trial from Nexus or copy the file again"
        ) from exc
    trial = trial_from_ezc3d(ez, path, truncated_frames=truncated_frames,
                             first_frame=layout.capture_first, subject_prefix=subject_prefix)
    if trial.n_frames != n_read:  # ezc3d and the layout checks must agree
        raise InvalidFileError(
            f"{path}: damaged C3D: the header and parameters declare {n_read} frames but "
            f"the C3D library ezc3d decoded {trial.n_frames}; re-export the trial"
        )
    return trial


def _sort_points(
    arrays: Mapping[str, NDArray[np.float64]], typed: Mapping[str, str], factor: float
) -> tuple[dict[str, NDArray[np.float64]], dict[str, NDArray[np.float64]], dict[str, str]]:
    """Split decoded points into markers (scaled to mm) and model outputs (never scaled).

    ``typed`` maps labels listed in POINT:ANGLES/FORCES/... to their kind; a file without
    such lists falls back to the label's name (``LHipAngles`` -> angle).
    """
    markers: dict[str, NDArray[np.float64]] = {}
    outputs: dict[str, NDArray[np.float64]] = {}
    output_types: dict[str, str] = {}
    for lab, arr in arrays.items():
        kind = typed.get(lab)
        if kind is None and not typed:
            kind = guess_output_type(lab)
        if kind is not None:
            outputs[lab] = arr
            output_types[lab] = kind
        else:
            markers[lab] = arr * factor if factor != 1.0 else arr
    return markers, outputs, output_types


def _subject_and_software(params: Mapping[str, Mapping[str, Any]]) -> tuple[dict[str, float], str]:
    """Numeric PROCESSING values, and the MANUFACTURER software line."""
    subject: dict[str, float] = {}
    processing = params.get("PROCESSING", {})
    # the fast reader's groups decode first numbers alone (a Nexus file holds dozens)
    scalars = getattr(processing, "scalars", None)
    firsts = scalars() if scalars is not None else dict.fromkeys(processing)
    isfinite = math.isfinite
    if None not in firsts.values():  # all numbers (a Nexus file's PROCESSING)
        subject = {name: v for name, v in firsts.items() if isfinite(v)}  # type: ignore[arg-type,misc]
    else:
        for name, v in firsts.items():
            if v is None:
                v = _scalar(processing[name])
            if v is not None and isfinite(v):
                subject[name] = v
    manu = params.get("MANUFACTURER", {})
    names = [*_texts(manu, "SOFTWARE")[:1], *_texts(manu, "VERSION_LABEL")[:1]]
    software = " ".join(s for s in names if s).strip()
    if not software and "VERSION" in manu:
        software = " ".join(str(v) for v in np.ravel(manu["VERSION"]))
    return subject, software


def _output_kinds(point: Mapping[str, Any], prefix: str | None) -> dict[str, str]:
    """Labels listed in POINT:ANGLES / FORCES / ... (``prefix`` stripped) -> their kind."""
    lists = tuple(_texts(point, group) for group in _OUTPUT_GROUPS)
    # a lab's files list the same outputs: converted once per process (read only)
    typed = _KINDS.get((prefix, lists))
    if typed is None:
        typed = {}
        head = f"{prefix}:" if prefix else None
        for labels, kind in zip(lists, _OUTPUT_GROUPS.values(), strict=True):
            for lab in labels:
                lab = lab.strip()
                if head and lab.startswith(head):
                    lab = lab[len(head) :]
                typed[lab] = kind
        if len(_KINDS) > 256:
            _KINDS.clear()
        _KINDS[prefix, lists] = typed
    return typed


#: :func:`_output_kinds` by (prefix, the stored lists), shared by the reads of a process.
_KINDS: dict[tuple[str | None, tuple[tuple[str, ...], ...]], dict[str, str]] = {}


def assemble_trial(
    path: Path | None,
    arrays: Mapping[str, NDArray[np.float64]],
    params: Mapping[str, Mapping[str, Any]],
    *,
    rate: float,
    first_frame: int,
    n_frames: int,
    units: str,
    prefix: str | None,
    storage: str,
    analog: AnalogBlock | None = None,
    subjects: tuple[str, ...] = (),
    duplicate_labels: tuple[str, ...] = (),
    chosen: bool = False,
) -> Trial:
    """The :class:`Trial` both C3D readers return, from decoded points and parameters.

    ``arrays`` are the points by label (prefix stripped), (n_frames, 3), in the file's
    unit with gaps already NaN; markers are scaled to mm, outputs are not. ``analog``
    (:func:`gaitangles.io.analog.analog_block`, from either reader) fills the analog
    fields; the trial keeps its arrays without copying them.
    ``subjects``: every subject prefix (the one read first); unless ``chosen``, more than
    one is warned about.
    """
    if len(subjects) > 1 and not chosen:
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: the labels carry {len(subjects)} subjects ({', '.join(subjects)}); "
                f"reading {subjects[0]}, the first; choose another with "
                f"subject_prefix='{subjects[1]}'"
            ),
            stacklevel=3,
        )
    markers, outputs, output_types = _sort_points(
        arrays, _output_kinds(params.get("POINT", {}), prefix),
        UNIT_TO_MM.get(units.lower(), 1.0)
    )
    subject, software = _subject_and_software(params)
    problem = segment_length_problem(markers, units)
    if problem is not None:
        from ..errors import UnitsWarning

        warnings.warn(UnitsWarning(f"{path}: {problem}"), stacklevel=3)
    event_problem = _event_problem({"EVENT": params.get("EVENT", {})})
    if event_problem is not None:
        warnings.warn(GaitAnglesWarning(f"{path}: {event_problem}"), stacklevel=3)
    return Trial(
        markers=markers,
        outputs=outputs,
        output_types=output_types,
        rate=rate,
        first_frame=first_frame,
        n_frames=n_frames,
        events=_events({"EVENT": params.get("EVENT", {})}, rate),  # decodes what it uses
        subject=subject,
        parameters=params,
        point_units=units,
        subject_name=prefix,
        source=path,
        software=software,
        fmt="c3d",
        storage=storage,
        resolution=_resolution(params, storage, units),
        duplicate_labels=duplicate_labels,
        subjects=subjects,
        **_analog_fields(analog),
    )


def _analog_fields(analog: AnalogBlock | None) -> dict[str, Any]:
    if analog is None:
        return {}
    return {
        "analogs": analog.values,
        "analog_rate": analog.rate,
        "analog_labels": analog.labels,
        "analog_units": analog.units,
        "force_plates": analog.force_plates,
        "analog_limits": analog.limits,
    }


def _resolution(params: Mapping[str, Mapping[str, Any]], storage: str, units: str) -> float:
    """The marker storage resolution in mm: |POINT:SCALE| x unit for integer storage."""
    if storage != "integer":
        return 0.0
    scale = _scalar(params.get("POINT", {}).get("SCALE"))
    if scale is None or not np.isfinite(scale):
        return 0.0
    return abs(float(scale)) * UNIT_TO_MM.get(units.lower(), 1.0)


def trial_from_ezc3d(
    ez: Any,
    path: Path | None,
    truncated_frames: int | None = None,
    first_frame: int | None = None,
    subject_prefix: str | None = None,
) -> Trial:
    """Build a :class:`Trial` from an ``ezc3d.c3d`` object (see :func:`read_c3d`).

    ``first_frame`` is the capture number of the first frame
    (:attr:`C3DLayout.capture_first`, TRIAL fields included); without it, the header's.
    """
    params = _param_dict(ez)
    point = params.get("POINT", {})
    header = ez["header"]["points"]
    rate = float(header["frame_rate"]) or (_scalar(point.get("RATE")) or 0.0)
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidFileError(
            f"{path}: the C3D declares a point rate of {rate} Hz; the file is damaged"
        )
    data = np.asarray(ez["data"]["points"], dtype=np.float64)
    if data.ndim != 3 or data.shape[0] < 3:
        data = np.zeros((4, 0, 0))
    n_points, n_frames = data.shape[1], data.shape[2]
    if truncated_frames is not None:
        n_frames = min(n_frames, truncated_frames)
        data = data[:, :, :n_frames]
    residuals = ez["data"]["meta_points"].get("residuals") if "meta_points" in ez["data"] else None
    first = int(header["first_frame"]) + 1 if first_frame is None else first_frame

    labels, prefix, subjects = split_subjects(_point_labels(point, n_points), subject_prefix,
                                              path)
    units = (_strings(point.get("UNITS")) or ["mm"])[0].strip() or "mm"
    storage = "integer" if (_scalar(point.get("SCALE")) or -1.0) > 0 else "float"
    xyz = np.ascontiguousarray(np.transpose(data[:3], (1, 2, 0)))  # (n_points, n_frames, 3)
    if residuals is not None:
        res = np.asarray(residuals)[0, :, :n_frames]
        xyz[res < 0] = np.nan
    arrays: dict[str, np.ndarray] = {}
    for i, lab in enumerate(labels):
        if lab not in arrays:
            arrays[lab] = zeros_to_nan(xyz[i])
    analog = analogs_from_ezc3d(ez, params, n_frames, rate)
    return assemble_trial(path, arrays, params, rate=rate, first_frame=first,
                          n_frames=n_frames, units=units, prefix=prefix, storage=storage,
                          analog=analog, subjects=subjects,
                          duplicate_labels=duplicates(labels),
                          chosen=subject_prefix is not None)
