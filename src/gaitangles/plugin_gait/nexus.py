"""The Nexus-compatible definition: every lower-limb angle Vicon Nexus writes.

Differences from the seed (``docs/conventions.md``, ``../shared/PLUGIN-GAIT.md``):

* segment frames come from the PiG bones (``xxxO``, ``xxxL``, ``xxxP``) when the trial has
  them, else from the seed's reduced marker set;
* the **knee** is measured against the *untorsioned* tibia (the ``LTI*`` bones), the
  **ankle** against the *torsioned* tibia: the untorsioned one turned about its own z by
  ``-TT`` (left) / ``+TT`` (right); from the reduced set (``LTIO``, ``LANK``, ``LFEO``) the
  tibia is the torsioned one and the knee uses it turned back;
* ``TT`` (tibial torsion, radians) comes from the caller; else, with the ``LTI*`` bones and
  ``LANK`` present, from the file's own geometry (the angle between the two tibia y axes
  about the tibia's z axis: equal to ``PROCESSING:L/RTibialTorsion`` on every dynamic trial,
  and 0 in KAD-Med statics, whose stored tibia already is the torsioned one); else from
  ``PROCESSING``; else 0;
* pelvis and foot progression angles are measured against the PiG progression frame
  (:func:`progression_frame`) and kept continuous across +-180 deg.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..angles import _SEED_SPEC, JOINT_OUTPUTS, joint_angles, unwrap_deg, wrap_deg
from ..errors import MissingMarkerError
from ..geometry import (
    angle_about,
    frame_from_axes,
    frame_from_bones,
    frame_from_zy,
    rotate_about_z,
    unit,
)
from ..trial import Trial

__all__ = [
    "NEXUS_OUTPUTS",
    "nexus_angles",
    "nexus_angles_from_markers",
    "nexus_continuous",
    "missing_inputs",
    "segment_frames",
    "progression_frame",
    "progression_axis",
    "tibial_torsion_from_markers",
    "vicon_outputs",
]

#: The 30 outputs (10 labels x 3 components) of the nexus definition, in table order.
NEXUS_OUTPUTS: tuple[str, ...] = JOINT_OUTPUTS + (
    "LPelvisAngles",
    "RPelvisAngles",
    "LFootProgressAngles",
    "RFootProgressAngles",
)

#: A torsion recovered from the bones within this of PROCESSING's confirms PROCESSING (rad).
TORSION_AGREEMENT_RAD = 1e-3

#: Travel of LASI (mm) beyond which the progression axis is the lab axis of travel.
PROGRESSION_TRAVEL_MM = 800.0

_BONES = {"pelvis": "PEL", "Lfemur": "LFE", "Rfemur": "RFE", "Ltibia": "LTI",
          "Rtibia": "RTI", "Lfoot": "LFO", "Rfoot": "RFO"}

# reduced construction: (origin, z target, y target, y sign), the seed's (19)-(39)
_REDUCED = _SEED_SPEC

Source = Literal["bones", "reduced"]


def _has(m: Mapping[str, object], labels: tuple[str, ...]) -> bool:
    return all(k in m for k in labels)




def segment_frames(
    markers: Mapping[str, NDArray[np.float64]],
    prefer: Literal["bones", "reduced"] = "bones",
    *,
    resolution: float = 0.0,
) -> tuple[dict[str, NDArray[np.float64]], dict[str, Source]]:
    """Build each lower-limb segment frame from bones, else from the reduced set.

    ``resolution`` is the markers' storage resolution in mm (integer C3D; 0 for float):
    a frame from markers collinear within it is NaN
    (:func:`gaitangles.geometry.frames_cf_inplace`).

    Returns
    -------
    frames : dict of str to ndarray, shape (n, 3, 3)
        ``pelvis``, ``Lfemur`` ... ``Rfoot``. For the tibiae the frame is the one the source
        gives: untorsioned from the bones, torsioned from the reduced set.
    sources : dict of str to {"bones", "reduced"}
    """
    frames: dict[str, NDArray[np.float64]] = {}
    sources: dict[str, Source] = {}
    for seg, bone in _BONES.items():
        bone_labels = (bone + "O", bone + "L", bone + "P")
        o, zt, yt, ysign = _REDUCED[seg]
        use_bones = _has(markers, bone_labels) and (
            prefer == "bones" or not _has(markers, (o, zt, yt))
        )
        if use_bones:
            frames[seg] = frame_from_bones(*(markers[k] for k in bone_labels),
                                           resolution=resolution)
            sources[seg] = "bones"
        elif _has(markers, (o, zt, yt)):
            origin = markers[o]
            frames[seg] = frame_from_zy(markers[zt] - origin, ysign * (markers[yt] - origin),
                                        resolution=resolution)
            sources[seg] = "reduced"
    return frames, sources


def tibial_torsion_from_markers(
    markers: Mapping[str, NDArray[np.float64]], side: str
) -> float | None:
    """Recover the tibial torsion (radians) from the ``xTI*`` bones and ``xANK``.

    The torsioned tibia's y axis is along ``+-(ANK - AJC)``; its angle about the
    untorsioned tibia's z axis is ``-TT`` on the left and ``+TT`` on the right. The median
    over frames is returned, or None when the markers are absent.
    """
    bone = side + "TI"
    labels = (bone + "O", bone + "L", bone + "P", side + "ANK")
    if not _has(markers, labels):
        return None
    R = frame_from_bones(markers[bone + "O"], markers[bone + "L"], markers[bone + "P"])
    sign = 1.0 if side == "L" else -1.0
    # the ankle direction's angle about the untorsioned tibia's z, from its y
    ankle = unit(sign * (markers[side + "ANK"] - markers[bone + "O"]))
    theta = angle_about(R[:, :, 2], R[:, :, 1], ankle)
    if not np.isfinite(theta).any():
        return None
    th = float(np.nanmedian(theta))
    return -th if side == "L" else th


def progression_axis(
    markers: Mapping[str, NDArray[np.float64]],
    pelvis: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The forward lab axis of Plug-in Gait's progression frame, shape (3,).

    If LASI (else PELO) travels more than 800 mm between its first and last valid
    frames, forward is the lab axis (+-X or +-Y) of the larger displacement. Otherwise it
    is the direction the pelvis faces (its x axis, horizontal), averaged over the middle
    10 % of frames (``int(0.1 * n)`` frames; a trial of fewer than 10 frames keeps +X, as
    Nexus does on a 1-frame static), snapped to the nearest of +-X, +-Y (Vicon snaps it: a
    treadmill trial matches exactly -Y).
    """
    for lab in ("LASI", "RASI", "PELO", "SACR"):
        if lab in markers:
            pts = markers[lab]
            ok = np.flatnonzero(np.isfinite(pts).all(axis=1))
            if ok.size >= 2:
                d = pts[ok[-1]] - pts[ok[0]]
                if np.hypot(d[0], d[1]) > PROGRESSION_TRAVEL_MM:
                    return _snap(d)
                break
    if pelvis is not None:
        n = pelvis.shape[0]
        count = int(0.1 * n)
        if count == 0:  # fewer than 10 frames: Nexus keeps the lab's +X
            return np.array([1.0, 0.0, 0.0])
        start = (n - count) // 2
        x = pelvis[start : start + count, :, 0]
        facing = np.nanmean(x, axis=0) if np.isfinite(x).any() else None
        if facing is not None and np.hypot(facing[0], facing[1]) > 0:
            return _snap(facing)
        finite = np.isfinite(pelvis[:, 0, 0])
        if finite.any():
            return _snap(np.nanmean(pelvis[finite, :, 0], axis=0))
    return np.array([1.0, 0.0, 0.0])


def _snap(d: NDArray[np.float64]) -> NDArray[np.float64]:
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(d[:2])))
    axis[k] = 1.0 if d[k] >= 0 else -1.0
    return axis


def progression_frame(forward: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """The progression frame: x forward, z lab up, y = z x x.

    Parameters
    ----------
    forward : ndarray, shape (3,)
        A horizontal unit vector (from :func:`progression_axis`).
    n : int
        Frames.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        The same frame for every frame (a read-only broadcast view): z = lab +Z kept, x
        the horizontal part of ``forward`` (:func:`frame_from_axes` ``"zx"``).
    """
    up = np.array([[0.0, 0.0, 1.0]])
    R = frame_from_axes(up, np.asarray(forward, dtype=np.float64).reshape(1, 3), "zx")
    return np.broadcast_to(R[0], (n, 3, 3))


def nexus_angles_from_markers(
    markers: Mapping[str, NDArray[np.float64]],
    n_frames: int,
    *,
    tibial_torsion: Mapping[str, float] | None = None,
    stored_torsion: Mapping[str, float] | None = None,
    progression: NDArray[np.float64] | str | None = None,
    prefer: Literal["bones", "reduced"] = "bones",
    resolution: float = 0.0,
) -> dict[str, NDArray[np.float64]]:
    """The 30 Nexus outputs from markers (pure function; see :func:`nexus_angles`).

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
    n_frames : int
    tibial_torsion : mapping {"L": rad, "R": rad}, optional
        The torsion to use, whatever the markers say.
    stored_torsion : mapping {"L": rad, "R": rad}, optional
        The subject's torsion as stored (PROCESSING). With the tibia bones and ANK present,
        the torsion the file's own geometry shows (:func:`tibial_torsion_from_markers`)
        decides: where it agrees with PROCESSING (within 1e-3 rad, as on every dynamic trial
        in ../shared/data) PROCESSING's exact value is used, otherwise the recovered one
        (0 where Nexus stored the torsioned tibia as the bones: KAD-Med statics). Without
        either, 0.
    progression : ndarray (3,) or {"+X", "-X", "+Y", "-Y"}, optional
        The forward axis; by default Plug-in Gait's rule (:func:`progression_axis`).
    prefer : {"bones", "reduced"}
        Which construction to use when a segment has both.
    resolution : float
        Storage resolution of the markers in mm (0: float storage), see
        :func:`segment_frames`.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        The labels of :data:`NEXUS_OUTPUTS` whose segments are available.
    """
    frames, sources = segment_frames(markers, prefer=prefer, resolution=resolution)
    tt: dict[str, float] = dict(tibial_torsion or {})
    out: dict[str, NDArray[np.float64]] = {}
    for side in "LR":
        sign = -1.0 if side == "L" else 1.0  # torsioned = untorsioned @ Rz(sign * TT)
        tib = frames.get(side + "tibia")
        untors = tors = None
        if tib is not None:
            if side not in tt:
                rec = None
                if sources[side + "tibia"] == "bones":
                    rec = tibial_torsion_from_markers(markers, side)
                stored = (stored_torsion or {}).get(side)
                if rec is None:
                    tt[side] = 0.0 if stored is None else stored
                elif stored is not None and abs(rec - stored) < TORSION_AGREEMENT_RAD:
                    tt[side] = stored  # the stored value is exact; rec carries float32 noise
                else:
                    tt[side] = rec
            if sources[side + "tibia"] == "bones":
                untors = tib
                tors = rotate_about_z(tib, sign * tt[side])
            else:
                tors = tib
                untors = rotate_about_z(tib, -sign * tt[side])
        fem = frames.get(side + "femur")
        foot = frames.get(side + "foot")
        pel = frames.get("pelvis")
        if pel is not None and fem is not None:
            out[f"{side}HipAngles"] = joint_angles(pel, fem, "Hip", side)
        if fem is not None and untors is not None:
            out[f"{side}KneeAngles"] = joint_angles(fem, untors, "Knee", side)
        if tors is not None and foot is not None:
            out[f"{side}AnkleAngles"] = joint_angles(tors, foot, "Ankle", side)
    pel = frames.get("pelvis")
    if isinstance(progression, str):
        axis_names = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0)}
        forward = np.asarray(axis_names[progression.upper()], dtype=np.float64)
    elif progression is not None:
        forward = np.asarray(progression, dtype=np.float64)
    else:
        forward = progression_axis(markers, pel)
    prog = progression_frame(forward, n_frames)
    for side in "LR":
        if pel is not None:
            out[f"{side}PelvisAngles"] = nexus_continuous(
                joint_angles(prog, pel, "Pelvis", side)
            )
        foot = frames.get(side + "foot")
        if foot is not None:
            out[f"{side}FootProgressAngles"] = nexus_continuous(
                joint_angles(prog, foot, "FootProgress", side)
            )
    return {k: out[k] for k in NEXUS_OUTPUTS if k in out}


def nexus_continuous(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Make a trial's pelvis or foot progression angles continuous, as Nexus stores them.

    Nexus's rule, measured on every trial of ``../shared/data`` (docs/conventions.md):

    1. each frame is the principal Y-X-Z decomposition with the side's signs (``a``);
    2. at the first frame with a value, if ``|Y| > 90`` the whole trial takes the other
       triplet ``(X + 180, 180 - Y, Z + 180)``: the "other solution" rule written for a
       triplet whose middle angle is Y. For the pelvis (Y = +-E2) that never happens; for
       foot progression (Y = +-E3, Z = -+E2) it is not the same rotation: a foot turned
       more than about 90 deg from the progression axis at the first frame comes out
       mirrored, ``(X, -Y, -Z)`` of the geometric answer, for the whole trial;
    3. each column is then unwrapped over time (+-360 deg jumps between consecutive
       valid frames removed), from its first value in (-180, 180].

    Parameters
    ----------
    a : ndarray, shape (n, 3)
        Degrees, from :func:`gaitangles.angles.joint_angles` (principal values).

    Returns
    -------
    ndarray, shape (n, 3)
        Degrees; NaN stays NaN.
    """
    out = np.array(a, dtype=np.float64, copy=True)
    ok = np.flatnonzero(np.isfinite(out).all(axis=1))
    if ok.size and abs(out[ok[0], 1]) > 90.0:
        out[:, 0] += 180.0
        out[:, 1] = 180.0 - out[:, 1]
        out[:, 2] += 180.0
        out = wrap_deg(out)
    return np.stack([unwrap_deg(out[:, k]) for k in range(3)], axis=1)


def nexus_angles(
    trial: Trial,
    *,
    strict: bool = True,
    tibial_torsion: Mapping[str, float] | None = None,
    progression: NDArray[np.float64] | str | None = None,
    prefer: Literal["bones", "reduced"] = "bones",
) -> dict[str, NDArray[np.float64]]:
    """Every lower-limb angle Vicon Nexus writes, computed from a trial.

    Parameters
    ----------
    trial : Trial
    strict : bool
        Raise :class:`MissingMarkerError` when a segment can be built neither from bones
        nor from the reduced set; otherwise its outputs are left out.
    tibial_torsion : mapping {"L": rad, "R": rad}, optional
        Overrides ``PROCESSING:L/RTibialTorsion``.
    progression : optional
        Forward axis override (see :func:`nexus_angles_from_markers`).
    prefer : {"bones", "reduced"}

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        ``LHipAngles`` ... ``RFootProgressAngles`` (:data:`NEXUS_OUTPUTS`), degrees.
    """
    stored = {
        side: float(trial.subject[name])
        for side, name in (("L", "LTibialTorsion"), ("R", "RTibialTorsion"))
        if name in trial.subject
    }
    frames, _ = segment_frames(trial.markers, prefer=prefer)
    missing = [seg for seg in _BONES if seg not in frames]
    if missing and strict:
        need = []
        for seg in missing:
            o, zt, yt, _s = _REDUCED[seg]
            bone = _BONES[seg]
            absent = [k for k in (o, zt, yt) if k not in trial.markers]
            need.append(f"{bone}O/L/P or {'/'.join(absent)}")
        raise MissingMarkerError(
            f"{trial.source or trial.name}: cannot build the "
            f"{', '.join(missing)} segment(s) for the nexus definition: missing "
            f"{'; '.join(need)}; process the trial with Plug-in Gait in Nexus or pass "
            "static=STATIC.c3d to compute the virtual markers"
        )
    return nexus_angles_from_markers(
        trial.markers,
        trial.n_frames,
        tibial_torsion=tibial_torsion,
        stored_torsion=stored,
        progression=progression,
        prefer=prefer,
        resolution=getattr(trial, "resolution", 0.0),
    )


#: Label variants under which Vicon's own outputs are stored, most specific first.
def vicon_outputs(trial: Trial) -> dict[str, NDArray[np.float64]]:
    """Vicon's stored angle outputs, under their plain labels.

    Files that also hold another tool's outputs keep Vicon's as ``LHipAnglesV`` or
    ``LViconHipAngles`` beside a foreign ``LHipAngles``; those variants win.
    """
    found: dict[str, NDArray[np.float64]] = {}
    for label in NEXUS_OUTPUTS:
        side, rest = label[0], label[1:]
        for cand in (f"{side}Vicon{rest}", f"{label}V", label):
            if cand in trial.outputs:
                found[label] = trial.outputs[cand]
                break
    return found


#: Segments each output is measured between (virtual markers: no chain).
_VIRTUAL_SEGMENTS: dict[str, tuple[str, ...]] = {
    "Hip": ("pelvis", "femur"),
    "Knee": ("femur", "tibia"),
    "Ankle": ("tibia", "foot"),
    "Pelvis": ("pelvis",),
    "FootProgress": ("foot",),
}


def missing_inputs(
    markers: Mapping[str, NDArray[np.float64]],
    label: str,
    frames: NDArray[np.bool_],
    definition: str = "nexus",
) -> list[tuple[str, int]]:
    """The markers that are missing where an output has no value.

    Physical markers (of the Plug-in Gait model) are named first: when the virtual
    markers were computed from them, they are the cause. Otherwise the virtual markers
    the definition uses (the bones, else the seed's reduced set; the seed's markers for
    ``definition="seed"``).

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3)
    label : str
        ``LHipAngles`` ... ``RFootProgressAngles``.
    frames : ndarray of bool, shape (n,)
        The frames where the output has no value.
    definition : str
        A registered definition: the bones are named when it builds the segments from
        them (its ``bones``, :mod:`gaitangles.registry`: nexus) and the trial has them.

    Returns
    -------
    list of (str, int)
        Marker (or ``"LPSI/RPSI/SACR"`` for the sacrum) and the number of those frames it
        is missing in (absent labels count in every frame), in dependency order; empty
        when every input is there (degenerate geometry).
    """
    from ..angles import SEED_MARKERS
    from ..registry import get_definition
    from .model import physical_inputs

    from_bones = get_definition(definition).bones

    n_bad = int(np.count_nonzero(frames))

    def gap(group: tuple[str, ...]) -> int:
        present = [k for k in group if k in markers]
        if not present:
            return n_bad
        have = np.zeros(frames.shape[0], bool)
        for k in present:
            have |= np.isfinite(markers[k]).all(axis=1)
        return int(np.count_nonzero(frames & ~have))

    def named(groups: tuple[tuple[str, ...], ...]) -> list[tuple[str, int]]:
        out = []
        for g in groups:
            c = gap(g)
            if c:
                out.append(("/".join(g), c))
        return out

    side, joint = label[0], label[1:].replace("Angles", "")
    physical = physical_inputs(label)
    if any(k in markers for g in physical for k in g):
        found = named(physical)
        if found:
            return found
    groups: list[tuple[str, ...]] = []
    for seg in _VIRTUAL_SEGMENTS.get(joint, ()):
        key = seg if seg == "pelvis" else side + seg
        bone = _BONES[key]
        bone_labels = (bone + "O", bone + "L", bone + "P")
        if from_bones and _has(markers, bone_labels):
            groups += [(k,) for k in bone_labels]
        else:
            groups += [(k,) for k in SEED_MARKERS[key]]
    return named(tuple(dict.fromkeys(groups)))
