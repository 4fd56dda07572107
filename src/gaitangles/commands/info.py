"""``gaitangles info INPUT``: what a trial holds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..angles import SEED_MARKERS
from ..io import read_trial
from ..trial import Trial
from ._shared import add_input, resolve_input, subject_kwargs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "info",
        help="describe a trial: rate, frames, markers, outputs, events, subject",
        description="Print what a trial holds: rate, frames, units, markers, which of the "
        "markers the seed needs are present, Vicon outputs, events, subject parameters.",
    )
    add_input(p)
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (rate, frames, markers, analogs, force plates...)")
    return p


def info_dict(t: Trial, path: Path) -> dict[str, Any]:
    """What ``info --json`` prints: one JSON-ready object."""
    from ..report import subject_of

    return {
        "file": str(path),
        "format": t.fmt,
        "storage": t.storage,
        "software": t.software,
        "subject": subject_of(t),
        "rate": t.rate,
        "frames": t.n_frames,
        "first_frame": t.first_frame,
        "units": t.point_units,
        "markers": list(t.markers),
        "outputs": {k: t.output_types.get(k, "?") for k in t.outputs},
        "events": [{"label": e.label, "context": e.context, "time": e.time, "frame": e.frame}
                   for e in t.events],
        "subject_parameters": dict(t.subject),
        # null, not 0.0, for a file without analog channels (there is no analog rate)
        "analog_rate": t.analog_rate if (t.analog_labels or t.analogs is not None) else None,
        "analog_channels": list(t.analog_labels),
        "analog_units": list(t.analog_units),
        "analog_samples": 0 if t.analogs is None else int(t.analogs.shape[0]),
        "force_plates": [p.as_dict() for p in t.force_plates],
        "unread_force_plates": [{"number": k, "why": why} for k, why in _unread(t)],
    }


def _unread(t: Trial) -> tuple[tuple[int, str], ...]:
    from ..io.analog import unread_plates

    return unread_plates(t.parameters) if t.fmt == "c3d" else ()


def run(args: argparse.Namespace) -> int:
    path = resolve_input(args, "info")
    t = read_trial(path, **subject_kwargs(args, path))
    if t.fmt == "c3d" and _has_analogs(t):
        # the analog channels and force plates come through ezc3d, which reads at most
        # 65535 frames: a longer capture is listed without them, and says so
        from ..errors import GaitAnglesError

        try:
            t = read_trial(path, analogs=True, **subject_kwargs(args, path))
        except GaitAnglesError as exc:
            import warnings

            warnings.warn(f"{path}: analog channels and force plates not listed: "
                          f"{' '.join(str(exc).split())}", stacklevel=1)
    if getattr(args, "json", False):
        print(json.dumps(info_dict(t, path), indent=2, allow_nan=False, default=float))
        return 0
    needed = sorted({m for labels in SEED_MARKERS.values() for m in labels})
    present = [m for m in needed if m in t.markers]
    missing = [m for m in needed if m not in t.markers]
    lines = [
        f"file:          {path}",
        f"format:        {t.fmt}" + (f" ({t.storage} storage)" if t.fmt == "c3d" else ""),
        f"software:      {t.software or 'unknown'}",
        f"subject:       {t.subject_name or '(no prefix)'}"
        + (f" (read; the labels carry {len(t.subjects)} subjects: {', '.join(t.subjects)};"
           " choose one with --subject-prefix NAME)" if len(t.subjects) > 1 else ""),
        f"rate:          {t.rate:g} Hz",
        f"frames:        {t.n_frames} (capture frames {t.first_frame}-"
        f"{t.first_frame + t.n_frames - 1}, {t.n_frames / t.rate:.2f} s)",
        f"units:         {t.point_units} (markers converted to mm)",
        f"markers:       {len(t.markers)}: {', '.join(t.markers)}",
        f"seed markers:  {len(present)}/{len(needed)} present"
        + (f"; missing: {', '.join(missing)}" if missing else ""),
    ]
    gaps = {m: int(np.isnan(t.markers[m][:, 0]).sum()) for m in present}
    gaps = {m: g for m, g in gaps.items() if g}
    if gaps:
        lines.append("gaps:          " + ", ".join(f"{m} {g} frames" for m, g in gaps.items()))
    outs = [f"{k} ({t.output_types.get(k, '?')})" for k in t.outputs]
    lines.append(f"model outputs: {len(outs)}" + (f": {', '.join(outs)}" if outs else ""))
    if t.events:
        lines.append(f"events:        {len(t.events)}")
        for e in t.events:
            inside = t.first_frame <= e.frame < t.first_frame + t.n_frames
            lines.append(
                f"  {e.context:<8} {e.label:<12} frame {e.frame:>6}  t={e.time:.3f} s"
                + ("" if inside else "  (outside the exported frames)")
            )
    else:
        lines.append("events:        none")
    unread = _unread(t)
    if t.force_plates or unread:
        lines.append(f"analogs:       {len(t.analog_labels)} channels at {t.analog_rate:g} Hz")
        for fp in t.force_plates:
            lines.append(f"  force plate {fp.number}: type {fp.type}, channels "
                         f"{', '.join(map(str, fp.channels))}")
        for k, why in unread:
            lines.append(f"  force plate {k}: not read ({why})")
    if t.subject:
        lines.append(f"subject parameters ({len(t.subject)}):")
        lines += [f"  {k} = {v:g}" for k, v in t.subject.items()]
    else:
        lines.append("subject parameters: none (no PROCESSING group)")
    print("\n".join(lines))
    return 0


def _has_analogs(t: Trial) -> bool:
    """The C3D declares analog channels (ANALOG:USED > 0)."""
    used = t.parameters.get("ANALOG", {}).get("USED")
    try:
        return int(np.asarray(used).ravel()[0]) > 0
    except (TypeError, ValueError, IndexError):
        return False
