"""Exceptions and warnings of gaitangles.

Every exception subclasses :class:`GaitAnglesError` *and* the natural built-in, so
``except KeyError`` and ``except GaitAnglesError`` both work. Messages say what went
wrong, what was expected and how to fix it; the CLI prints them as one line.
"""

from __future__ import annotations

__all__ = [
    "GaitAnglesError",
    "InvalidFileError",
    "TruncatedFileError",
    "UnsupportedFormatError",
    "MissingMarkerError",
    "MissingParameterError",
    "SubjectValueError",
    "SubjectUsageError",
    "EventError",
    "NoViconOutputsError",
    "ShapeError",
    "OutputExistsError",
    "MissingDependencyError",
    "OutputError",
    "OutputWriteError",
    "DatasetBusyError",
    "DatasetMismatchError",
    "WorkerDiedError",
    "SchedulerUnreachableError",
    "FilterSpecError",
    "UnsupportedParameterError",
    "UnknownDefinitionError",
    "GaitAnglesWarning",
    "GapWarning",
    "FillWarning",
    "StoredOutputsWarning",
    "DegenerateGeometryWarning",
    "DefaultParameterWarning",
    "BodyMassWarning",
    "NoGaitWarning",
    "CycleWarning",
    "UnitsWarning",
    "TorsionWarning",
    "CalibrationWarning",
    "GaitParameterWarning",
    "BadPartWarning",
]


class GaitAnglesError(Exception):
    """Base class of every error raised by gaitangles.

    Attributes
    ----------
    hint_params : tuple of str
        The parameters whose other value would fix the problem (``"events"``,
        ``"foot_marker"``...): the message speaks of them in the library's words, and a
        command adds the matching option of its own (``FLAG_HINTS`` of the command module).
    """

    hint_params: tuple[str, ...] = ()

    def with_hint(self, *params: str) -> GaitAnglesError:
        """Set :attr:`hint_params` and return the exception (``raise E(msg).with_hint(..)``)."""
        self.hint_params = tuple(params)
        return self


class InvalidFileError(GaitAnglesError, ValueError):
    """A file exists but cannot be read as the format it claims to be."""


class TruncatedFileError(InvalidFileError):
    """A C3D file is shorter than its header and parameters declare."""


class UnsupportedFormatError(GaitAnglesError, ValueError):
    """A file of a layout or extension that no reader handles."""


class MissingMarkerError(GaitAnglesError, KeyError):
    """Markers needed for a computation are absent from the trial."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class MissingParameterError(GaitAnglesError, KeyError):
    """A subject parameter needed by the model is not available from any source."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class SubjectValueError(InvalidFileError):
    """A subject value that cannot be right (a length in metres where mm are meant)."""


class SubjectUsageError(InvalidFileError):
    """A malformed ``NAME=VALUE`` subject value (``subject=[...]``; on the command line,
    ``--subject``: a usage error, exit code 2)."""


class EventError(GaitAnglesError, ValueError):
    """Gait events are missing or inconsistent."""


class NoViconOutputsError(GaitAnglesError, LookupError):
    """The file stores none of Vicon's lower-limb angle outputs."""


class ShapeError(GaitAnglesError, ValueError):
    """An array does not have the documented shape."""


class OutputExistsError(GaitAnglesError, FileExistsError):
    """An output would overwrite something that must be kept."""


class OutputError(GaitAnglesError, OSError):
    """An output cannot be written where it was asked for (a folder, a write-protected
    file, a folder that cannot be written, a full or read-only disk); the message names
    the user's path, never a temporary file, and the fix."""

    def __str__(self) -> str:  # OSError would prefix an errno
        return str(self.args[0]) if self.args else ""


class OutputWriteError(OutputError):
    """A batch dataset's file could not be written (disk full, read-only folder); names it."""


class DatasetBusyError(GaitAnglesError, RuntimeError):
    """Another batch run is writing the same dataset folder."""


class DatasetMismatchError(GaitAnglesError, ValueError):
    """The output folder holds a dataset made with other settings."""


class WorkerDiedError(GaitAnglesError, RuntimeError):
    """A batch worker process died (a signal: segfault, bus error, killed) on a trial."""


class SchedulerUnreachableError(GaitAnglesError, ConnectionError):
    """No Dask scheduler answers at the address given."""
class FilterSpecError(GaitAnglesError, ValueError):
    """A filter specification that cannot be used (unknown kind, cut-off above Nyquist)."""


class NoKineticsError(GaitAnglesError, ValueError):
    """Force plates load a foot, but no joint kinetics can be computed on any frame (bones
    missing on every loaded frame, or too few frames for the derivatives)."""


class PlateSpecError(GaitAnglesError, ValueError):
    """A plate assignment (``plates=``) that cannot be used: malformed, empty, or naming a
    plate the file does not have (on the command line, ``--plates``: exit code 2)."""


class UnsupportedParameterError(GaitAnglesError, TypeError):
    """A parameter the chosen angle definition does not take (``tibial_torsion`` with the
    seed definition), or an option that does not apply to the input (``subject_prefix``
    for a Nexus CSV, ``allow_truncated`` for a trial already read); the message names the
    parameter and why it does not apply."""


class UnknownDefinitionError(GaitAnglesError, ValueError):
    """An angle definition name that is not registered (:mod:`gaitangles.registry`)."""


class MissingDependencyError(GaitAnglesError, ImportError):
    """An optional dependency (pyarrow, matplotlib, Dask) is not installed; the message
    names the extra that brings it."""


class GaitAnglesWarning(UserWarning):
    """Base class of every warning emitted by gaitangles."""


class GapWarning(GaitAnglesWarning):
    """Some frames could not be computed because markers are missing."""


class FillWarning(GaitAnglesWarning):
    """A gap was filled by a method whose measured error at that gap length is large (the
    message names the marker, frames, method and the expected error)."""


class DegenerateGeometryWarning(GaitAnglesWarning):
    """Coincident or collinear markers made a segment frame undefined (NaN)."""


class StoredOutputsWarning(GaitAnglesWarning):
    """The outputs stored in a file are not what they seem (not Plug-in Gait's, rescaled)."""


class BodyMassWarning(GaitAnglesWarning):
    """Two sources of the kinetics' body mass disagree by more than 0.1 kg (the message
    names both values and the one used)."""


class DefaultParameterWarning(GaitAnglesWarning):
    """A subject parameter was missing and a documented default was used."""


class NoGaitWarning(GaitAnglesWarning):
    """The subject does not walk in the trial (a static, a standing trial): no events."""


class CycleWarning(GaitAnglesWarning):
    """A gait cycle failed the plausibility checks of its events and was left out."""


class UnitsWarning(GaitAnglesWarning):
    """Segment lengths are implausible for the unit the file declares (POINT:UNITS)."""


class TorsionWarning(GaitAnglesWarning):
    """The seed's knee rotation includes a tibial torsion that Nexus's does not."""


class CalibrationWarning(GaitAnglesWarning):
    """The static trial, or the options of its calibration, look wrong (a moving static)."""


class GaitParameterWarning(GaitAnglesWarning):
    """A spatiotemporal parameter or gait score could not be computed as asked (side left
    out, marker missing at an event, normative data incomplete)."""
class KineticsWarning(GaitAnglesWarning):
    """Some frames or one side have no kinetics (saturated plate, no contact, gaps), or a
    force plate's channels are not what their units say."""


class BadPartWarning(GaitAnglesWarning):
    """A damaged or duplicate part of a batch dataset was set aside; its trials are redone."""


class InputListWarning(GaitAnglesWarning):
    """A file found in an input folder was left out (a symbolic link to a file also
    taken, macOS metadata) or is another name of one (a hard link); the message names it."""
