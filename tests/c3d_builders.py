"""Test helpers that build modified copies of real C3D files with ezc3d."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_in_metres(src: Path, dst: Path) -> Path:
    """Copy ``src`` with its markers stored in metres (POINT:UNITS 'm').

    Model outputs (POINT:ANGLES, FORCES, MOMENTS, POWERS) are left as they are: a reader
    must scale markers only.
    """
    import ezc3d

    c = ezc3d.c3d(str(src))
    point = c["parameters"]["POINT"]
    outputs: set[str] = set()
    for group in ("ANGLES", "FORCES", "MOMENTS", "POWERS"):
        if group in point:
            outputs |= {s.strip() for s in point[group]["value"]}
    is_marker = np.array([lab.strip() not in outputs for lab in point["LABELS"]["value"]])
    pts = c["data"]["points"]
    pts[:3, is_marker, :] /= 1000.0
    c["data"]["points"] = pts
    point["UNITS"]["value"] = ["m"]
    del c["data"]["meta_points"]
    c.write(str(dst))
    return dst
