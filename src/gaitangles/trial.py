"""The one data carrier: a frozen :class:`Trial`.

A trial holds time-first marker trajectories, Vicon's stored model outputs (kept apart
from the markers), the frame rate and numbering, events and subject parameters. Readers in
:mod:`gaitangles.io` build it; every computation takes arrays out of it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Event", "Trial", "display_text"]


def display_text(text: str) -> str:
    """``text`` as writable UTF-8: a file name whose bytes are not UTF-8 (an archive made
    on Windows or an old Mac, a Latin-1 ``é``) is decoded by Python with lone surrogates,
    which no UTF-8 file, Parquet string or font can hold; each such byte becomes ``\\xNN``
    (``caf\\xe9 walk.c3d``), so that two names stay two names. Other text is unchanged."""
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        pass
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:  # a surrogate no file system decoding makes
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return raw.decode("utf-8", "backslashreplace")


@dataclasses.dataclass(frozen=True)
class Event:
    """One gait event.

    Attributes
    ----------
    label : str
        ``"Foot Strike"``, ``"Foot Off"`` or another label as stored (``"Event"``...).
        Foot strike / foot off labels are normalised to this capitalisation.
    context : str
        ``"Left"``, ``"Right"`` or ``"General"``.
    time : float
        Seconds from the start of the capture, as Vicon stores it; the capture frame is
        ``round(time * rate) + 1``.
    frame : int
        The capture frame number (Nexus numbering).
    """

    label: str
    context: str
    time: float
    frame: int

    @property
    def side(self) -> str | None:
        """``"L"``, ``"R"`` or ``None`` for a general event."""
        c = self.context.strip().lower()
        return "L" if c.startswith("l") else "R" if c.startswith("r") else None


def _freeze(d: Mapping[str, NDArray[np.float64]]) -> Mapping[str, NDArray[np.float64]]:
    """Read-only views of the arrays (the caller's own arrays are not touched or copied)."""
    out = {}
    f8 = np.dtype(np.float64)
    for k, v in d.items():
        # a reader's float64 arrays (the usual case) need no conversion
        view = (v if type(v) is np.ndarray and v.dtype == f8
                else np.asarray(v, dtype=np.float64)).view()
        view.setflags(write=False)
        out[k] = view
    return MappingProxyType(out)


@dataclasses.dataclass(frozen=True, eq=False)
class Trial:
    """A motion-capture trial, immutable.

    Attributes
    ----------
    markers : mapping of str to ndarray, shape (n_frames, 3), in mm
        Physical and virtual markers (joint centres, PiG bones), subject prefix
        removed, missing samples as NaN.
    outputs : mapping of str to ndarray, shape (n_frames, 3)
        Model outputs stored by Vicon (``LHipAngles`` in degrees, forces, moments,
        powers), never unit-scaled, missing samples as NaN.
    rate : float
        Point frame rate in Hz.
    first_frame : int
        Capture frame number of the first sample, as Nexus shows it.
    events : tuple of Event
        Events within or outside the exported range, sorted by time.
    subject : mapping of str to float
        Numeric subject parameters (the C3D PROCESSING group, as stored: lengths in mm,
        angles in radians).
    parameters : mapping
        Every C3D parameter group as ``{group: {name: value}}`` (empty for CSV).
    output_types : mapping of str to str
        For each output, its kind: ``"angle"``, ``"force"``, ``"moment"``, ``"power"``,
        ``"scalar"``.
    point_units : str
        The unit the file stored markers in (markers are converted to mm).
    subject_name : str or None
        The subject prefix found on the labels (``"Pat01"`` for ``Pat01:LKNE``).
    source : Path or None
        The file it was read from.
    software : str
        The software that wrote the file, when it says (``"Vicon Nexus 2.10.1"``).
    fmt : str
        ``"c3d"`` or ``"csv"``; ``storage`` says ``"float"`` or ``"integer"`` for C3D.
    analogs : ndarray, shape (n_samples, n_channels), or None
        Scaled analog samples (C3D), read-only; ``analog_rate`` in Hz, ``analog_labels``
        and ``analog_units`` per channel (:mod:`gaitangles.io.analog`).
    force_plates : tuple of ForcePlate
        The FORCE_PLATFORM group (:class:`gaitangles.io.analog.ForcePlate`).
    analog_limits : ndarray, shape (n_channels, 2), or None
        The scaled values at each analog channel's converter rails, NaN where unknown
        (:func:`gaitangles.io.analog.converter_limits`): what saturation is measured
        against.
    resolution : float
        The storage resolution of the marker coordinates in mm: ``POINT:SCALE`` (in mm)
        of an integer C3D, 0 for float storage and CSV. Frames built from markers
        collinear or coincident within it are NaN.
    duplicate_labels : tuple of str
        Point labels (prefix removed) the file holds more than once; the trial keeps the
        first. A computation that needs one of them refuses the trial
        (:func:`gaitangles.pipeline.refuse_duplicate_labels`).
    subjects : tuple of str
        Every subject prefix found on the labels, ``subject_name`` (the one read) first.
    """

    markers: Mapping[str, NDArray[np.float64]]
    rate: float
    first_frame: int
    n_frames: int
    outputs: Mapping[str, NDArray[np.float64]] = dataclasses.field(default_factory=dict)
    events: tuple[Event, ...] = ()
    subject: Mapping[str, float] = dataclasses.field(default_factory=dict)
    parameters: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    output_types: Mapping[str, str] = dataclasses.field(default_factory=dict)
    point_units: str = "mm"
    subject_name: str | None = None
    source: Path | None = None
    software: str = ""
    fmt: str = "c3d"
    storage: str = "float"
    analogs: NDArray[np.float64] | None = dataclasses.field(default=None, repr=False)
    analog_rate: float = 0.0
    analog_labels: tuple[str, ...] = ()
    analog_units: tuple[str, ...] = ()
    force_plates: tuple[Any, ...] = ()
    analog_limits: NDArray[np.float64] | None = dataclasses.field(default=None, repr=False)
    resolution: float = 0.0
    duplicate_labels: tuple[str, ...] = ()
    subjects: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "markers", _freeze(self.markers))
        object.__setattr__(self, "outputs", _freeze(self.outputs))
        object.__setattr__(self, "subject", MappingProxyType(dict(self.subject)))
        object.__setattr__(self, "output_types", MappingProxyType(dict(self.output_types)))
        if self.analogs is not None:
            view = np.asarray(self.analogs, dtype=np.float64).view()
            view.flags.writeable = False
            object.__setattr__(self, "analogs", view)
        object.__setattr__(self, "force_plates", tuple(self.force_plates))
        object.__setattr__(
            self, "events", tuple(sorted(self.events, key=lambda e: (e.time, e.context)))
        )
        for name, arr in list(self.markers.items()) + list(self.outputs.items()):
            if arr.shape != (self.n_frames, 3):
                from .errors import ShapeError

                raise ShapeError(
                    f"'{name}' must have shape ({self.n_frames}, 3), got {arr.shape}"
                )

    def __repr__(self) -> str:
        """A one-line summary (the arrays and parameters are not printed)."""
        subject = f" subject={self.subject_name!r}" if self.subject_name else ""
        return (
            f"<Trial {self.name!r}: {self.n_frames} frames at {self.rate:g} Hz from frame "
            f"{self.first_frame}, {len(self.markers)} markers, {len(self.outputs)} outputs, "
            f"{len(self.events)} events{subject}, {self.fmt}"
            f"{'/' + self.storage if self.fmt == 'c3d' else ''}>"
        )

    @property
    def name(self) -> str:
        """The file name without its folder, or ``"<trial>"``."""
        return display_text(self.source.name) if self.source is not None else "<trial>"

    @property
    def frames(self) -> NDArray[np.int64]:
        """Capture frame numbers, shape (n_frames,)."""
        return np.arange(self.first_frame, self.first_frame + self.n_frames, dtype=np.int64)

    @property
    def times(self) -> NDArray[np.float64]:
        """Seconds from the first exported frame, shape (n_frames,)."""
        return np.arange(self.n_frames, dtype=np.float64) / self.rate

    def with_changes(self, **changes: Any) -> Trial:
        """Return a copy with some fields replaced (the trial itself is immutable)."""
        return dataclasses.replace(self, **changes)

    def without(self, labels: set[str] | list[str], outputs: bool = False) -> Trial:
        """Return a copy without the given markers (and all outputs if ``outputs``)."""
        drop = set(labels)
        markers = {k: v for k, v in self.markers.items() if k not in drop}
        return dataclasses.replace(
            self,
            markers=markers,
            outputs={} if outputs else dict(self.outputs),
            output_types={} if outputs else dict(self.output_types),
        )
