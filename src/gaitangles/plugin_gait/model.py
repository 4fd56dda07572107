"""Plug-in Gait lower body from the physical markers: the dynamic model.

Pure functions over time-first arrays (points ``(n, 3)`` in mm, frames ``(n, 3, 3)`` whose
columns are the segment's x, y, z axes in lab coordinates). Every frame is computed at
once; there is no per-frame Python loop. A frame whose input markers are missing (NaN)
gives NaN in exactly the outputs that need them; coincident or collinear markers give
NaN and a :class:`~gaitangles.errors.DegenerateGeometryWarning`, never an exception.

The construction (Davis et al. 1991; Vicon's Plug-in Gait reference guide), with the
details checked against the Nexus bones of the files in ``docs/plugin_gait.md``:

* pelvis: y = unit(LASI - RASI), x = the part of (mid-ASIS - SACR) perpendicular to y
  (SACR = mid-PSIS when there is no SACR marker; where one PSI is missing, the other one,
  as Nexus does: :func:`sacrum`), z = x cross y. The bone origin ``PELO``
  is the midpoint of the hip joint centres; the bone scale is ``PelvisLength``.
* hip joint centres: Davis's regression in the pelvis frame from the mid-ASIS point, with
  Nexus's float32 theta and beta (:data:`THETA`, :data:`BETA`) and the mean leg length.
* knee and ankle centres: the chord function (:func:`chord`), closed form; the ankle
  centre turned by the static's ankle abduction offset ``AnkleAbAdd`` (:func:`ankle_centre`,
  non-zero after a KAD-Med static).
* femur: origin KJC, z = unit(HJC - KJC), y = +-(KNE - KJC) (left / right), scale |HJC - KJC|.
* tibia: the torsioned tibia has origin AJC, z = unit(KJC - AJC), y = +-(ANK - AJC); the
  untorsioned tibia (Nexus's ``xTI*`` bones, the knee's distal segment) is the torsioned
  one turned about z by +TT (left) / -TT (right).
* foot: the uncorrected foot z = unit(AJC - TOE), y from the torsioned tibia's y, turned
  by the static offsets: ``R_foot = R_uncorrected Ry(-StaticPlantFlex) Rx(-+StaticRotOff)``
  (left ``-``, right ``+``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ..errors import DegenerateGeometryWarning, GapWarning, MissingMarkerError
from ..geometry import (
    angle_about,
    bone_points,
    dot,
    frame_from_axes,
    frame_from_zy,
    rot_x,
    rot_y,
    rotate_about_z,
    rotate_vectors,
    unit,
)
from ..trial import Trial

__all__ = [
    "THETA",
    "BETA",
    "PHYSICAL_MARKERS",
    "pelvis_frame",
    "hip_joint_centres",
    "chord",
    "sacrum",
    "one_psi_frames",
    "physical_inputs",
    "ankle_centre",
    "virtual_markers",
    "segment_frames",
    "anatomical_foot",
    "default_asis_trocanter",
    "apply_model",
]

#: Davis's theta and beta as Nexus uses them (0.5 rad and 0.314 rad as Nexus's float32
#: arithmetic leaves them; ``../shared/PLUGIN-GAIT.md``).
THETA: float = 0.500000178813934
BETA: float = 0.314000427722931

#: The physical markers of the lower-body model (SACR may replace LPSI and RPSI).
PHYSICAL_MARKERS: tuple[str, ...] = (
    "LASI", "RASI", "LPSI", "RPSI", "SACR",
    "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
    "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE",
)

Array = NDArray[np.float64]


def upper_case_markers(trial: Trial) -> Trial:
    """``trial`` with physical marker labels stored in another case (``lasi``, ``Lasi``)
    renamed to the model's (``LASI``), with a warning naming them.

    Labels are case-sensitive, and before this a trial labelled in lower case (older
    Vicon Workstation and hand-edited files) was refused as holding "only virtual
    markers". A label is renamed only when the model's spelling is absent and exactly one
    label of the trial matches it; nothing else changes (the samples are the same arrays).

    Parameters
    ----------
    trial : Trial

    Returns
    -------
    Trial
        ``trial`` itself when nothing is renamed.
    """
    from ..errors import GaitAnglesWarning

    m = trial.markers
    by_upper: dict[str, list[str]] = {}
    for k in m:
        by_upper.setdefault(k.upper(), []).append(k)
    kad = tuple(s + k for s in "LR" for k in ("KAX", "KD1", "KD2", "MED"))
    rename = {labs[0]: name for name in PHYSICAL_MARKERS + kad
              if name not in m and len(labs := by_upper.get(name, [])) == 1}
    if not rename:
        return trial
    warnings.warn(
        GaitAnglesWarning(
            f"{trial.source or trial.name}: marker labels in another case read as the "
            f"model's: {', '.join(f'{a} as {b}' for a, b in rename.items())}; rename them "
            "in Nexus to silence this"
        ),
        stacklevel=2,
    )
    return trial.with_changes(markers={rename.get(k, k): v for k, v in m.items()})


def _warn_degenerate(what: str, bad: NDArray[np.bool_], n: int) -> None:
    if bad.any():
        warnings.warn(
            DegenerateGeometryWarning(
                f"{what}: coincident or collinear markers in {int(bad.sum())}/{n} frames; "
                "those frames are NaN"
            ),
            stacklevel=3,
        )


def _frame_ok(R: Array) -> NDArray[np.bool_]:
    return np.asarray(np.isfinite(R).all(axis=(1, 2)))


def default_asis_trocanter(leg_length: float) -> float:
    """Davis's ASIS-trochanter distance from the leg length, mm: 0.1288 L - 48.56."""
    return 0.1288 * leg_length - 48.56


def pelvis_frame(lasi: Array, rasi: Array, sacr: Array) -> Array:
    """Pelvis frames, shape (n, 3, 3).

    Parameters
    ----------
    lasi, rasi, sacr : ndarray, shape (n, 3), mm
        ASIS markers and the sacrum (or the mid-point of the PSIS markers).

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Columns x (anterior), y (left), z (up): y = unit(LASI - RASI) kept exactly, x the
        part of (mid-ASIS - SACR) perpendicular to it (:func:`frame_from_axes` ``"yx"``);
        NaN where undefined.
    """
    return frame_from_axes(lasi - rasi, (lasi + rasi) / 2.0 - sacr, "yx")


def hip_joint_centres(
    pelvis2lab: Array,
    mid_asis: Array,
    subject: Mapping[str, float],
) -> tuple[Array, Array]:
    """Left and right hip joint centres in the lab, Davis's regression as Nexus does it.

    In the pelvis frame, with C = 0.115 * mean leg length - 15.3, r = marker radius and
    aa = InterAsisDistance / 2::

        x = C cos(theta) sin(beta) - (AsisTroc + r) cos(beta)
        y = +-(aa - C sin(theta))            (left +)
        z = -C cos(theta) cos(beta) - (AsisTroc + r) sin(beta)

    Parameters
    ----------
    pelvis2lab : ndarray, shape (n, 3, 3)
    mid_asis : ndarray, shape (n, 3), mm
    subject : mapping
        ``LLegLength``, ``RLegLength``, ``InterAsisDistance``, ``MarkerDiameter`` (mm);
        ``L/RAsisTrocanterDistance`` (mm; 0 or absent: Davis's default from the leg).

    Returns
    -------
    (ndarray, ndarray), each shape (n, 3), mm
    """
    ll, rl = _req(subject, "LLegLength"), _req(subject, "RLegLength")
    iad = _req(subject, "InterAsisDistance")
    r = _req(subject, "MarkerDiameter") / 2.0
    c = 0.115 * (ll + rl) / 2.0 - 15.3
    aa = iad / 2.0
    out = []
    for side, leg, sign in (("L", ll, 1.0), ("R", rl, -1.0)):
        at = float(subject.get(f"{side}AsisTrocanterDistance", 0.0) or 0.0)
        if at == 0.0:
            at = default_asis_trocanter(leg)
        local = np.array(
            [
                c * np.cos(THETA) * np.sin(BETA) - (at + r) * np.cos(BETA),
                sign * (aa - c * np.sin(THETA)),
                -c * np.cos(THETA) * np.cos(BETA) - (at + r) * np.sin(BETA),
            ]
        )
        out.append(mid_asis + np.einsum("nij,j->ni", pelvis2lab, local))
    return out[0], out[1]


def chord(
    proximal: Array,
    lateral: Array,
    wand: Array,
    delta: float,
    offset: float = 0.0,
    iterations: int = 4,
) -> Array:
    """The chord function: a joint centre from a lateral and a wand marker, vectorised.

    The joint centre J lies at ``delta`` from the lateral marker K with (K - J)
    perpendicular to (P - J) (P the proximal joint centre): J is on the circle of centre
    ``K + (delta^2 / L) u`` and radius ``delta sqrt(1 - (delta / L)^2)`` about
    u = unit(P - K), L = |P - K|. Its position on the circle is set by the wand W: about
    the segment axis z = unit(P - J), the direction of W makes the angle ``offset`` with
    the lateral direction unit(K - J), right-handed about z (Nexus's thigh / shank
    rotation: ``offset = +ThighRotation`` on the left, ``-ThighRotation`` on the right).

    With ``offset = 0`` the solution is closed form (W in the plane of P, K, J, on the
    other side of the line P-K). Otherwise J is turned about u by the residual angle a
    fixed number of secant steps, all frames at once (3 steps reach float64 round-off
    on gait data; the test suite checks the residual).

    Parameters
    ----------
    proximal, lateral, wand : ndarray, shape (n, 3), mm
    delta : float
        (joint width + marker diameter) / 2, mm.
    offset : float
        Radians (see above).
    iterations : int
        Secant steps when ``offset != 0``.

    Returns
    -------
    ndarray, shape (n, 3), mm
        NaN where a marker is missing, where W is on the line P-K, or where
        ``delta >= |P - K|``.
    """
    pk = proximal - lateral
    length = np.sqrt(dot(pk, pk))
    u = unit(pk)
    wk = wand - lateral
    v = wk - dot(wk, u)[:, None] * u
    w = -unit(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = delta / length
        s = np.sqrt(1.0 - c * c)
    centre = lateral + (delta * c)[:, None] * u
    radial = (delta * s)[:, None] * w
    if offset:
        n = radial.shape[0]

        def residual(psi: Array) -> Array:
            j = centre + rotate_vectors(radial, u, psi)
            return angle_about(unit(proximal - j), unit(lateral - j), wand - j) - offset

        # Secant iterations on the angle psi by which J turns about u (vectorised).
        psi0 = np.zeros(n)
        r0 = residual(psi0)
        psi1 = r0.copy()
        for _ in range(iterations):
            r1 = residual(psi1)
            with np.errstate(invalid="ignore", divide="ignore"):
                slope = (r1 - r0) / (psi1 - psi0)
                nxt = np.where(np.abs(r1) > 0.0, psi1 - r1 / slope, psi1)
            psi0, r0, psi1 = psi1, r1, np.where(np.isfinite(nxt), nxt, psi1)
        radial = rotate_vectors(radial, u, psi1)
    return centre + radial


def ankle_centre(
    knee: Array,
    ankle: Array,
    wand: Array,
    delta: float,
    offset: float = 0.0,
    abadd: float = 0.0,
) -> Array:
    """The dynamic ankle joint centre: the chord solution tilted by ``AnkleAbAdd``.

    ``J0 = chord(knee, ankle, wand, delta, offset)`` puts the centre in the tibia's
    transverse plane through the lateral malleolus marker. With a medial malleolus marker
    in the static (KAD-Med), Nexus's static AJC lies on the bimalleolar line, which is
    tilted out of that plane; the static stores the tilt as ``AnkleAbAdd`` (radians; zero
    otherwise) and the dynamic centre keeps it: in the chord's frame (z0 = unit(knee - J0),
    l0 = unit(ankle - J0))::

        AJC = ankle - delta (cos(abadd) l0 - sin(abadd) z0)

    i.e. the centre is turned about the ankle marker, around the chord frame's anterior
    axis, by ``abadd`` towards the knee (same formula on both sides). Measured on the
    Nexus bones of PiGKadMed_Motion and PiGKadMed_Motion2: 1.4e-4 mm (the plain chord
    solution is 6-9 mm off).

    Parameters
    ----------
    knee, ankle, wand : ndarray, shape (n, 3), mm
        Knee joint centre, lateral malleolus marker (ANK), tibial wand (TIB).
    delta : float
        (AnkleWidth + MarkerDiameter) / 2, mm.
    offset : float
        Shank rotation, radians, signed as in :func:`chord` (+ left, - right).
    abadd : float
        ``L/RAnkleAbAdd``, radians.

    Returns
    -------
    ndarray, shape (n, 3), mm
        NaN where :func:`chord` is.
    """
    j0 = chord(knee, ankle, wand, delta, offset)
    if not abadd:
        return j0
    z0 = unit(knee - j0)
    l0 = unit(ankle - j0)
    return ankle - delta * (np.cos(abadd) * l0 - np.sin(abadd) * z0)


def _req(subject: Mapping[str, float], name: str) -> float:
    """A required length (mm): present, finite and positive (PROCESSING zeros = unset)."""
    value = subject.get(name)
    if value is None or not np.isfinite(value) or float(value) <= 0.0:
        from ..subject import missing_parameter_error

        raise missing_parameter_error(name, value)
    return float(value)


def _get(markers: Mapping[str, Array], name: str, needed_for: str) -> Array:
    if name not in markers:
        raise MissingMarkerError(
            f"marker '{name}' is missing; the Plug-in Gait model needs it for {needed_for}"
        )
    return np.asarray(markers[name], dtype=np.float64)


def _finite(p: Array) -> NDArray[np.bool_]:
    return np.asarray(np.isfinite(p).all(axis=1))


def sacrum(markers: Mapping[str, Array]) -> Array:
    """The pelvis's posterior point, shape (n, 3), mm: what Nexus uses as the sacrum.

    Per frame, the mid-point of LPSI and RPSI; where one of them is missing, SACR when the
    trial has it, else the remaining PSI marker (Nexus builds the pelvis from the one PSI
    left: the issue's Nexus 2.7 trial matches that to 9e-5 deg). A trial with SACR and no
    PSI pair uses SACR. NaN where none of them is there.

    Raises
    ------
    MissingMarkerError
        None of LPSI, RPSI, SACR is in the trial.
    """
    psis = [np.asarray(markers[k], dtype=np.float64) for k in ("LPSI", "RPSI") if k in markers]
    sacr = np.asarray(markers["SACR"], dtype=np.float64) if "SACR" in markers else None
    if not psis:
        return _get(markers, "SACR", "the pelvis (or LPSI and RPSI)")
    if len(psis) == 2:
        out = (psis[0] + psis[1]) / 2.0
    elif sacr is not None:  # one PSI label only: SACR is the midline marker
        out = sacr.copy()
    else:
        out = psis[0].copy()
    for fill in ([sacr] if sacr is not None else []) + psis:
        gap = ~_finite(out)
        if not gap.any():
            break
        out = np.where(gap[:, None], fill, out)
    return out


def one_psi_frames(markers: Mapping[str, Array]) -> dict[str, int]:
    """Frames where the pelvis is built from one PSI marker: ``{"LPSI": n, ...}`` (missing).

    Counts the frames where that PSI is missing while the other PSI is there and no SACR
    is (see :func:`sacrum`); empty when the trial has SACR in those frames.
    """
    if "LPSI" not in markers and "RPSI" not in markers:
        return {}
    n = next(iter(markers.values())).shape[0]
    have = {k: _finite(np.asarray(markers[k])) if k in markers else np.zeros(n, bool)
            for k in ("LPSI", "RPSI", "SACR")}
    out = {}
    for miss, other in (("LPSI", "RPSI"), ("RPSI", "LPSI")):
        count = int((~have[miss] & have[other] & ~have["SACR"]).sum())
        if count:
            out[miss] = count
    return out


def anatomical_foot(
    heel: Array, toe: Array, tibia_y: Array, *, flat: bool = False, sole_delta: float = 0.0
) -> Array:
    """The static's anatomical foot frame, shape (n, 3, 3).

    z = unit(HEE - TOE), with the foot-flat option the heel taken at the toe's height plus
    ``sole_delta`` (mm); y from ``tibia_y`` (the untorsioned tibia's y axis). The static
    offsets are this frame's Y and X angles in the uncorrected foot
    (:func:`gaitangles.plugin_gait.calibrate`), and it is the foot Nexus reports in a
    static trial's own outputs (its ``xFO*`` bones, to 4e-5 deg).
    """
    hee = np.array(heel, dtype=np.float64, copy=True)
    if flat:
        hee[:, 2] = np.asarray(toe)[:, 2] + sole_delta
    return frame_from_zy(hee - toe, tibia_y)


def _has_kad(markers: Mapping[str, Array], side: str) -> bool:
    """A knee alignment device (KAX, KD1, KD2) or a medial malleolus marker on ``side``."""
    return all(f"{side}{k}" in markers for k in ("KAX", "KD1", "KD2")) or (
        f"{side}MED" in markers
    )


def segment_frames(
    markers: Mapping[str, Array], subject: Mapping[str, float], *, static: bool = False
) -> dict[str, Array]:
    """Joint centres and segment frames of the lower-body model.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        The physical markers of :data:`PHYSICAL_MARKERS` (SACR or LPSI/RPSI).
    subject : mapping of str to float
        Nexus PROCESSING names: ``MarkerDiameter``, ``InterAsisDistance``,
        ``L/RLegLength``, ``L/RKneeWidth``, ``L/RAnkleWidth``, and optionally
        ``L/RAsisTrocanterDistance``, ``L/RTibialTorsion``, ``L/RThighRotation``,
        ``L/RShankRotation``, ``L/RStaticPlantFlex``, ``L/RStaticRotOff``,
        ``L/RAnkleAbAdd`` (radians; see :func:`ankle_centre`).
    static : bool
        The trial is the static itself (its own calibration): the foot is the anatomical
        foot measured from HEE and TOE (:func:`anatomical_foot`), as Nexus reports a static,
        instead of the uncorrected foot turned by the offsets. The static offsets correct
        two of its three angles only; the third (about the foot's long axis) is why a static
        computed with the dynamic foot differs from Nexus's by a near-constant 0.7-5.7 deg
        in ankle adduction and foot progression Y. With a tibial torsion TT entered (and no
        KAD), the static's ankle chord uses the knee axis (KNE) as its wand, turned by TT
        (``+TT`` left, ``-TT`` right): Nexus's static ``xTIO`` (biomechZoo statics: the TIB
        wand then sits at ShankRotation from it on average, not in every frame).

    Returns
    -------
    dict
        Points ``(n, 3)``: ``PelvisOrigin`` (mid-ASIS), ``LHJC``, ``RHJC``, ``LKJC``,
        ``RKJC``, ``LAJC``, ``RAJC``; frames ``(n, 3, 3)``: ``pelvis``, ``Lfemur``,
        ``Rfemur``, ``Ltibia`` (untorsioned), ``Ltibia_torsioned``, ``Lfoot``,
        ``Lfoot_uncorrected`` and the R ones.
    """
    md = _req(subject, "MarkerDiameter")
    lasi = _get(markers, "LASI", "the pelvis")
    rasi = _get(markers, "RASI", "the pelvis")
    n = lasi.shape[0]
    sacr = sacrum(markers)
    for miss, count in one_psi_frames(markers).items():
        other = "RPSI" if miss == "LPSI" else "LPSI"
        warnings.warn(
            GapWarning(
                f"{miss} missing in {count}/{n} frames: the pelvis uses {other} as the "
                "sacrum there, as Nexus does"
            ),
            stacklevel=3,
        )
    pel = pelvis_frame(lasi, rasi, sacr)
    present = np.isfinite(lasi).all(1) & np.isfinite(rasi).all(1) & np.isfinite(sacr).all(1)
    _warn_degenerate("pelvis (LASI, RASI, SACR/PSIS)", present & ~_frame_ok(pel), n)
    mid = (lasi + rasi) / 2.0
    lhjc, rhjc = hip_joint_centres(pel, mid, subject)
    out: dict[str, Array] = {
        "PelvisOrigin": mid, "pelvis": pel, "LHJC": lhjc, "RHJC": rhjc,
    }
    for side, sign in (("L", 1.0), ("R", -1.0)):
        hjc = out[f"{side}HJC"]
        kne = _get(markers, f"{side}KNE", f"the {side} knee centre")
        thi = _get(markers, f"{side}THI", f"the {side} knee centre")
        ank = _get(markers, f"{side}ANK", f"the {side} ankle centre")
        tib = _get(markers, f"{side}TIB", f"the {side} ankle centre")
        toe = _get(markers, f"{side}TOE", f"the {side} foot")
        kw = _req(subject, f"{side}KneeWidth")
        aw = _req(subject, f"{side}AnkleWidth")
        tt = float(subject.get(f"{side}TibialTorsion", 0.0))
        thr = float(subject.get(f"{side}ThighRotation", 0.0))
        shr = float(subject.get(f"{side}ShankRotation", 0.0))
        kjc = chord(hjc, kne, thi, (kw + md) / 2.0, sign * thr)
        abadd = float(subject.get(f"{side}AnkleAbAdd", 0.0))
        if static and tt and not _has_kad(markers, side):
            # a static with a tibial torsion entered: the ankle chord's wand is the knee
            # axis (KNE) turned by the torsion; the TIB wand's offset (ShankRotation) is
            # what the static then measures for the dynamic trials
            ajc = ankle_centre(kjc, ank, kne, (aw + md) / 2.0, sign * tt, abadd)
        else:
            ajc = ankle_centre(kjc, ank, tib, (aw + md) / 2.0, sign * shr, abadd)
        fem = frame_from_zy(hjc - kjc, sign * (kne - kjc))
        tib_t = frame_from_zy(kjc - ajc, sign * (ank - ajc))
        tib_u = rotate_about_z(tib_t, sign * tt)
        unc = frame_from_zy(ajc - toe, tib_u[:, :, 1])
        pf = float(subject.get(f"{side}StaticPlantFlex", 0.0))
        ro = float(subject.get(f"{side}StaticRotOff", 0.0))
        if static:
            hee = _get(markers, f"{side}HEE", f"the {side} foot of a static trial")
            foot = anatomical_foot(
                hee, toe, tib_u[:, :, 1], flat=bool(subject.get(f"{side}FootFlat", 0.0)),
                sole_delta=float(subject.get(f"{side}SoleDelta", 0.0)),
            )
        else:
            foot = unc @ rot_y(-pf) @ rot_x(-sign * ro)
        for what, R, inputs in (
            ("femur", fem, (hjc, kne, thi)),
            ("tibia", tib_t, (kjc, ank, tib)),
            ("foot", unc, (ajc, toe)),
        ):
            have = np.all([np.isfinite(p).all(1) for p in inputs], axis=0)
            _warn_degenerate(f"{side} {what}", have & ~_frame_ok(R), n)
        out.update({
            f"{side}KJC": kjc, f"{side}AJC": ajc,
            f"{side}femur": fem, f"{side}tibia": tib_u, f"{side}tibia_torsioned": tib_t,
            f"{side}foot": foot, f"{side}foot_uncorrected": unc,
        })
    return out


def _bones(prefix: str, origin: Array, R: Array, scale: Array | float) -> dict[str, Array]:
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), origin.shape[:1])
    return {prefix + k: v for k, v in bone_points(origin, R, s).items()}


def virtual_markers(
    markers: Mapping[str, Array], subject: Mapping[str, float], *, static: bool = False
) -> dict[str, Array]:
    """Plug-in Gait virtual markers (Nexus bone labels) from the physical markers.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        Physical markers (see :func:`segment_frames`).
    subject : mapping of str to float
        Subject parameters with Nexus PROCESSING names (lengths mm, angles radians).
    static : bool
        The markers are the static trial itself (see :func:`segment_frames`).

    Returns
    -------
    dict of str to ndarray, shape (n, 3), mm
        ``PELO/PELA/PELL/PELP``, ``LFEO..LFEP``, ``RFEO..``, ``LTIO..`` (untorsioned
        tibia), ``RTIO..``, ``LFOO..``, ``RFOO..``, and the joint centres ``LHJC``,
        ``RHJC``, ``LKJC``, ``RKJC``, ``LAJC``, ``RAJC``. Bone points lie at
        ``O + scale * axis``: the pelvis scale is |LHJC - RHJC| (Nexus's PelvisLength), the
        femur |HJC - KJC|, the tibia |KJC - AJC| - KneeWidth / 5 (as measured on the Nexus
        bones), the foot |AJC - TOE|. The foot origin is the TOE marker (Nexus's ``xFOO`` is
        elsewhere on the foot axis: compare foot axes only).
    """
    f = segment_frames(markers, subject, static=static)
    vm: dict[str, Array] = {}
    hip_mid = (f["LHJC"] + f["RHJC"]) / 2.0
    # Nexus's PelvisLength is the inter-HJC distance (IAD - 2 C sin(theta)).
    vm.update(_bones("PEL", hip_mid, f["pelvis"], np.linalg.norm(f["LHJC"] - f["RHJC"], axis=1)))
    for side in "LR":
        hjc, kjc, ajc = f[f"{side}HJC"], f[f"{side}KJC"], f[f"{side}AJC"]
        toe = np.asarray(markers[f"{side}TOE"], dtype=np.float64)
        vm.update(_bones(f"{side}FE", kjc, f[f"{side}femur"], np.linalg.norm(hjc - kjc, axis=1)))
        tib_scale = np.linalg.norm(kjc - ajc, axis=1) - float(subject[f"{side}KneeWidth"]) / 5.0
        vm.update(_bones(f"{side}TI", ajc, f[f"{side}tibia"], tib_scale))
        foot = f[f"{side}foot"]
        origin = np.where(_frame_ok(foot)[:, None], toe, np.nan)
        vm.update(_bones(f"{side}FO", origin, foot, np.linalg.norm(ajc - toe, axis=1)))
    for k in ("LHJC", "RHJC", "LKJC", "RKJC", "LAJC", "RAJC"):
        vm[k] = f[k]
    return vm



def apply_model(
    dynamic: Trial, subject: Mapping[str, float], *, static: bool = False
) -> Trial:
    """A copy of a dynamic trial with the Plug-in Gait virtual markers and subject values.

    Parameters
    ----------
    dynamic : Trial
        A trial with the physical markers (see :func:`segment_frames`).
    subject : mapping of str to float
        Resolved subject parameters (:func:`gaitangles.subject.resolve_subject`, or the
        dict :func:`gaitangles.plugin_gait.calibrate` returns), Nexus PROCESSING names.
    static : bool
        ``dynamic`` is the static trial itself, calibrated on itself: its foot is the
        anatomical foot Nexus reports in a static (:func:`segment_frames`).

    Returns
    -------
    Trial
        ``markers`` = the trial's markers with the computed virtual markers added (any
        stored ones of the same labels replaced); ``subject`` = the trial's PROCESSING
        values updated with ``subject``; Vicon's stored outputs are kept, untouched.
    """
    vm = virtual_markers(dynamic.markers, subject, static=static)
    markers = dict(dynamic.markers)
    markers.update(vm)
    merged = dict(dynamic.subject)
    merged.update({k: float(v) for k, v in subject.items()})
    return dynamic.with_changes(markers=markers, subject=merged)


#: The physical markers each segment frame of the model needs beyond its parent's
#: (the chain: pelvis -> hip centres -> knee centre -> ankle centre -> foot).
_PHYSICAL_CHAIN: dict[str, tuple[str, ...]] = {
    "pelvis": ("LASI", "RASI"),  # and the sacrum: see physical_inputs
    "femur": ("KNE", "THI"),
    "tibia": ("ANK", "TIB"),
    "foot": ("TOE",),
}

#: The segments each output depends on (the model's chain makes every segment need the
#: segments above it).
_OUTPUT_SEGMENTS: dict[str, tuple[str, ...]] = {
    "Hip": ("pelvis", "femur"),
    "Knee": ("pelvis", "femur", "tibia"),
    "Ankle": ("pelvis", "femur", "tibia", "foot"),
    "Pelvis": ("pelvis",),
    "FootProgress": ("pelvis", "femur", "tibia", "foot"),
}


def physical_inputs(label: str) -> tuple[tuple[str, ...], ...]:
    """The physical markers an output of the model depends on, as groups.

    Each group is missing in a frame only when all its markers are (the sacrum group
    ``("LPSI", "RPSI", "SACR")``: the model uses whichever is there, :func:`sacrum`).

    Parameters
    ----------
    label : str
        A Nexus output label, ``LHipAngles`` ... ``RFootProgressAngles``.

    Returns
    -------
    tuple of tuple of str
    """
    side, joint = label[0], label[1:].replace("Angles", "")
    groups: list[tuple[str, ...]] = []
    for seg in _OUTPUT_SEGMENTS.get(joint, ()):
        if seg == "pelvis":
            groups += [("LASI",), ("RASI",), ("LPSI", "RPSI", "SACR")]
        else:
            groups += [(side + k,) for k in _PHYSICAL_CHAIN[seg]]
    return tuple(groups)
