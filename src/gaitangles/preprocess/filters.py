"""Filtering of marker trajectories: Woltring (quintic spline, MSE mode) and Butterworth.

``--filter woltring:MSE`` smooths each continuous run of samples of a marker (X, Y and Z
with one smoothing parameter) with :func:`.woltring.woltring_mse`, the noise variance
``MSE`` in mm**2, as Nexus's "Filter Trajectories - Woltring" does. ``--filter
butterworth:HZ`` runs a 2nd-order low-pass Butterworth forwards and backwards
(:func:`scipy.signal.sosfiltfilt`): 4th order, zero lag, -6 dB at ``HZ`` (no cut-off
correction for the double pass). Gaps stay gaps: each run between gaps is filtered alone;
runs too short to filter (fewer than 6 samples for Woltring, fewer than 2 for Butterworth)
are kept as measured.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import FilterSpecError
from ..io.analog import saturated_samples
from ..trial import Trial
from .fill import find_gaps, physical_labels

__all__ = ["FilterSpec", "FilterSpecError", "parse_filter", "filter_markers", "filter_trial",
           "butterworth", "filter_force_plates", "force_plate_channels", "FILTER_KINDS",
           "force_filter_of"]

FILTER_KINDS = ("woltring", "butterworth")


@dataclasses.dataclass(frozen=True)
class FilterSpec:
    """A filter: ``kind`` ``"woltring"`` (``value`` = MSE, mm**2) or ``"butterworth"``
    (``value`` = cut-off, Hz)."""

    kind: str
    value: float

    def __str__(self) -> str:
        return f"{self.kind}:{self.value:g}"

    def check_rate(self, rate: float, source: object = "", *, what: str = "trial",
                   usual: str = "6 Hz is usual for walking") -> None:
        """Refuse a Butterworth cut-off at or above the Nyquist frequency of ``rate``
        (``what`` names the data in the message: ``"trial"``, ``"analog channels"``)."""
        if self.kind == "butterworth" and self.value >= rate / 2.0:
            where = f"{source}: " if source else ""
            raise FilterSpecError(
                f"{where}the Butterworth cut-off {self.value:g} Hz is not below the Nyquist "
                f"frequency {rate / 2.0:g} Hz of the {rate:g} Hz {what}; pass a lower "
                f"cut-off ({usual})"
            )


def parse_filter(text: str) -> FilterSpec:
    """Parse ``woltring:MSE`` or ``butterworth:HZ``.

    Raises
    ------
    FilterSpecError
        Unknown kind, missing or non-positive value.
    """
    kind, sep, value = text.partition(":")
    kind = kind.strip().lower()
    if kind not in FILTER_KINDS or not sep:
        raise FilterSpecError(
            f"filter {text!r}: use woltring:MSE (noise variance in mm^2, e.g. woltring:10) "
            "or butterworth:HZ (cut-off in Hz, e.g. butterworth:6)"
        )
    try:
        v = float(value)
    except ValueError:
        v = float("nan")
    if not np.isfinite(v) or v <= 0:
        what = "the MSE (mm^2)" if kind == "woltring" else "the cut-off (Hz)"
        raise FilterSpecError(f"filter {text!r}: {what} must be a positive number")
    return FilterSpec(kind, v)


def butterworth(x: NDArray[np.float64], cutoff: float, rate: float) -> NDArray[np.float64]:
    """Zero-lag 4th-order low-pass Butterworth (2nd order, forwards and backwards).

    Parameters
    ----------
    x : ndarray, shape (n, ...)
        Finite samples, time first.
    cutoff, rate : float
        Hz; ``cutoff < rate / 2``.
    """
    from scipy.signal import butter, sosfiltfilt

    FilterSpec("butterworth", cutoff).check_rate(rate)
    sos = butter(2, cutoff / (rate / 2.0), output="sos")
    n = len(x)
    pad = min(3 * (2 * len(sos) + 1), n - 1)
    return np.asarray(sosfiltfilt(sos, x, axis=0, padlen=pad))


def _runs(valid: NDArray[np.bool_]) -> list[tuple[int, int]]:
    return find_gaps(~valid)


def filter_markers(
    markers: Mapping[str, NDArray[np.float64]],
    spec: FilterSpec,
    *,
    rate: float,
    labels: Sequence[str] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Filter marker trajectories, each continuous run of samples on its own.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n_frames, 3), mm
    spec : FilterSpec
    rate : float
        Frame rate in Hz.
    labels : sequence of str, optional
        The markers to filter (default: :func:`~.fill.physical_labels`); the others are
        returned as they are.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
    """
    from .woltring import woltring_mse

    spec.check_rate(rate)
    todo = set(physical_labels(markers) if labels is None else labels)
    out: dict[str, NDArray[np.float64]] = {}
    for lab, arr in markers.items():
        x = np.asarray(arr, dtype=np.float64)
        if lab not in todo:
            out[lab] = x
            continue
        valid = np.all(np.isfinite(x), axis=1)
        new = x.copy()
        for a, b in _runs(valid):
            seg = x[a:b]
            if spec.kind == "butterworth":
                if b - a >= 2:
                    new[a:b] = butterworth(seg, spec.value, rate)
            elif b - a >= 6:
                new[a:b] = woltring_mse(seg, spec.value)[0]
        out[lab] = new
    return out


def filter_trial(trial: Trial, spec: FilterSpec, labels: Sequence[str] | None = None) -> Trial:
    """:func:`filter_markers` on a trial's markers (the cut-off checked against its rate)."""
    spec.check_rate(trial.rate, trial.source or trial.name)
    return trial.with_changes(
        markers=filter_markers(trial.markers, spec, rate=trial.rate, labels=labels)
    )


def force_filter_of(spec: FilterSpec | None) -> FilterSpec | None:
    """The force plates' filter that a marker filter implies: a Butterworth filters the
    forces at the same cut-off; Woltring's MSE is a marker noise (mm**2), meaningless for
    a force, so it leaves them (None). The rule of ``kinetics --filter`` and ``batch``."""
    return spec if spec is not None and spec.kind == "butterworth" else None


def force_plate_channels(trial: Trial) -> list[int]:
    """0-based analog channel indices used by the trial's force plates (sorted, unique)."""
    n_ch = 0 if trial.analogs is None else trial.analogs.shape[1]
    chans = {int(c) - 1 for p in trial.force_plates for c in p.channels}
    return sorted(c for c in chans if 0 <= c < n_ch)


def filter_force_plates(trial: Trial, cutoff: float) -> Trial:
    """The trial with its force-plate analog channels low-pass filtered.

    A zero-lag 4th-order Butterworth (:func:`butterworth`) at the analog rate on every
    channel a force plate uses (``FORCE_PLATFORM:CHANNEL``); the other channels (EMG,
    ...) are kept as recorded. Each continuous run of finite samples is filtered on its
    own. A clipped run (3 or more samples at a channel's converter rail, a saturated
    amplifier: :func:`gaitangles.io.analog.saturated_samples`, the kinetics' rule)
    is kept as recorded and the filtered channel is held within the recorded range, so
    the kinetics still find the saturation and leave those frames empty.

    Parameters
    ----------
    trial : Trial
        With ``analogs`` (n_samples, n_channels) and ``force_plates``.
    cutoff : float
        Hz, below the Nyquist frequency of ``trial.analog_rate``.

    Returns
    -------
    Trial
        A copy with a filtered copy of ``analogs`` (the input is not changed); the trial
        itself when it has no force plate channel.

    Raises
    ------
    FilterSpecError
        The cut-off is not below the analog Nyquist frequency.
    """
    idx = force_plate_channels(trial)
    if trial.analogs is None or not idx:
        return trial
    FilterSpec("butterworth", cutoff).check_rate(
        trial.analog_rate, trial.source or trial.name, what="analog channels",
        usual="force plates are usually filtered at 6-50 Hz")
    values = np.array(trial.analogs, dtype=np.float64)
    raw = values[:, idx]
    new = raw.copy()
    finite = np.isfinite(raw)
    if finite.all() and len(raw) >= 2:
        new = butterworth(raw, cutoff, trial.analog_rate)
    else:
        for k in range(raw.shape[1]):
            for a, b in find_gaps(~finite[:, k]):
                if b - a >= 2:
                    new[a:b, k] = butterworth(raw[a:b, k], cutoff, trial.analog_rate)
    lim = trial.analog_limits
    known = lim is not None and np.shape(lim)[0] == values.shape[1]
    clip = saturated_samples(raw, np.asarray(lim)[idx] if known else None,
                             trial.analog_rate)
    if clip.any():
        cols = clip.any(axis=0)
        lo, hi = np.nanmin(raw[:, cols], axis=0), np.nanmax(raw[:, cols], axis=0)
        new[:, cols] = np.clip(new[:, cols], lo, hi)
        new[clip] = raw[clip]
    values[:, idx] = new
    values.flags.writeable = False
    return trial.with_changes(analogs=values)
