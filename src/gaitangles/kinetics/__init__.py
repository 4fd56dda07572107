"""Plug-in Gait kinetics: ground reaction, plate assignment, inverse dynamics.

:func:`compute_kinetics` takes a trial with Plug-in Gait bones (stored by Nexus or computed
by :func:`gaitangles.plugin_gait.apply_model`), force plates and a body mass, and returns
Nexus's kinetic outputs (``LGroundReactionForce``... ``RHipPower``) in Nexus's units. The
method and the figures measured against Nexus are in docs/kinetics.md.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ..errors import (
    GaitAnglesError,
    InvalidFileError,
    KineticsWarning,
    MissingMarkerError,
    MissingParameterError,
    NoKineticsError,
    PlateSpecError,
)
from ..geometry import cross, norm, rows_finite
from ..trial import Event, Trial
from .assign import STRIKE_FORCE, Contact, assign_contacts, parse_plates
from .dynamics import (
    DEMPSTER,
    GRAVITY,
    com_accelerations,
    express,
    leg_geometry,
    solve_segment,
)
from .forceplate import PlateReaction, plate_reactions

__all__ = [
    "KINETIC_OUTPUTS",
    "KINETIC_POWERS",
    "KineticsResult",
    "compute_kinetics",
    "kinetic_columns",
    "parse_plates",
    "progression_direction",
    "fore_aft_grf",
    "NoForcePlatesError",
    "NoContactError",
    "KineticsWarning",
]

#: The three-component outputs, in the order of the pinned columns.
KINETIC_OUTPUTS: tuple[str, ...] = (
    "GroundReactionForce", "NormalisedGRF", "AnkleForce", "KneeForce", "HipForce",
    "AnkleMoment", "KneeMoment", "HipMoment",
)
#: The powers (one column each: Nexus's Z).
KINETIC_POWERS: tuple[str, ...] = ("AnklePower", "KneePower", "HipPower")

_BONES = ("FOO", "FOA", "FOL", "FOP", "TIO", "TIA", "TIL", "TIP", "FEO", "FEA", "FEL", "FEP")


class NoForcePlatesError(MissingParameterError):
    """The trial has no force plate (or no analog channels) to compute kinetics from."""


class NoContactError(MissingParameterError):
    """No plate holds a valid foot contact."""


def kinetic_columns() -> list[str]:
    """The pinned column names after ``frame`` and ``time``: those of the kinetics family
    (:data:`gaitangles.registry.KINETICS`, built from :data:`KINETIC_OUTPUTS` and
    :data:`KINETIC_POWERS`)."""
    from ..registry import KINETICS

    return list(KINETICS.frame_columns())


@dataclasses.dataclass(frozen=True, eq=False)
class KineticsResult:
    """Kinetic outputs of one trial.

    Attributes
    ----------
    outputs : dict of str to ndarray
        ``LGroundReactionForce``... as Nexus names them: (n, 3) for forces and moments,
        (n, 3) for powers too (X = Y = 0, the total in Z, as Nexus stores them). NaN where
        the foot has no valid contact.
    contacts : list of Contact
        Every strike on every plate and the foot it was given (or why not).
    reactions : list of PlateReaction
    frames, times : ndarray, shape (n,)
    """

    outputs: dict[str, NDArray[np.float64]]
    contacts: list[Contact]
    reactions: list[PlateReaction]
    frames: NDArray[np.int64]
    times: NDArray[np.float64]

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """``{column: (n,)}`` in the pinned order (after frame and time)."""
        from ..registry import KINETICS

        return {col: self.outputs[label][:, k]
                for label, cols in KINETICS.label_columns().items() for k, col in cols}


def _body_mass(trial: Trial, body_mass: float | None) -> float:
    where = trial.source or trial.name
    if body_mass is not None:
        if not (np.isfinite(body_mass) and body_mass > 0):
            raise MissingParameterError(
                f"{where}: body_mass={body_mass} is not a body mass; give it in kg, > 0")
        return float(body_mass)
    bm = trial.subject.get("Bodymass")
    if bm is None or not np.isfinite(bm) or bm <= 0:
        stored = "absent" if bm is None else f"{bm}"
        if bm is None:  # a stored value the subject reader could not take as a number
            raw = trial.parameters.get("PROCESSING", {}).get("Bodymass")
            if raw is not None and np.size(raw):
                v = np.ravel(raw)[0]
                shown = f"{float(v):g}" if isinstance(v, (int, float, np.number)) else repr(
                    str(v).strip())
                stored = f"{shown}, not a mass"
        raise MissingParameterError(
            f"{where}: no body mass (PROCESSING:Bodymass is {stored}); give it with "
            "body_mass=KG"
        )
    return float(bm)


def compute_kinetics(
    trial: Trial,
    *,
    plates: Mapping[int, str | None] | str | None = None,
    body_mass: float | None = None,
    acceleration: str = "gcv-spline",
) -> KineticsResult:
    """Plug-in Gait kinetics of a trial, as Nexus computes them.

    Parameters
    ----------
    trial : Trial
        With the leg bones (``LFOO``... ``RFEP``), force plates and analogs.
    plates : mapping or str, optional
        Plate number -> ``"L"``, ``"R"`` or None (invalid), or the ``"1=L,2=R,3=-"``
        string; plates not named are assigned automatically.
    body_mass : float, optional
        kg; default PROCESSING:Bodymass.
    acceleration : {"gcv-spline", "five-point", "quintic-spline"}
        How the segments' centres of mass are differentiated twice
        (:func:`gaitangles.kinetics.dynamics.solve_segment`): the default, Woltring's
        quintic smoothing spline with its smoothing chosen by GCV for each segment
        (searched as GCVSPL searches it), reproduces Nexus within the acceptance on all
        22 files, at the goal on 17 (docs/validation-kinetics.md compares the three).

    Returns
    -------
    KineticsResult

    Raises
    ------
    NoForcePlatesError
        No force plates or no analog channels.
    MissingParameterError
        No body mass, or ``body_mass`` not > 0.
    PlateSpecError
        ``plates`` malformed, empty, or naming a plate the file does not have.
    MissingMarkerError
        The bones of a leg are missing.
    NoContactError
        No plate holds a valid contact of either foot.
    """
    where = trial.source or trial.name
    from .dynamics import ACCELERATIONS

    if acceleration not in ACCELERATIONS:
        raise ValueError(f"acceleration={acceleration!r}: use one of {ACCELERATIONS}")
    if trial.fmt == "c3d" and trial.analogs is None and trial.parameters.get(
            "FORCE_PLATFORM", {}).get("USED") not in (None, 0, [0], (0,)):
        from ..io.analog import declared_channels

        if declared_channels(trial.parameters) <= 0:
            raise NoForcePlatesError(
                f"{where}: the FORCE_PLATFORM group declares force plates, but the file "
                "holds no analog channels (ANALOG:USED 0): the plates' samples were not "
                "exported; re-export the trial from Nexus with its analog data")
        raise NoForcePlatesError(
            f"{where}: the trial was read without its analog channels; read it with "
            "read_trial(path, analogs=True) to compute kinetics"
        )
    from ..io.analog import unread_plates

    unread = unread_plates(trial.parameters) if trial.fmt == "c3d" else ()
    if unread and trial.analogs is not None and not trial.force_plates:
        raise NoForcePlatesError(
            f"{where}: no force plate gaitangles can read: "
            + "; ".join(f"plate {k}: {why}" for k, why in unread)
            + " (kinetics need a plate of TYPE 1-4 with its FORCE_PLATFORM CORNERS, "
            "ORIGIN and CHANNEL: re-export the trial with its force plate set-up)"
        )
    for k, why in unread:
        warnings.warn(KineticsWarning(
            f"{where}: force plate {k} is left out ({why}): its contacts get no kinetics"),
            stacklevel=2)
    if not trial.force_plates or trial.analogs is None or trial.analog_rate <= 0:
        if trial.fmt != "c3d":
            raise NoForcePlatesError(
                f"{where}: no force plates: a {trial.fmt.upper()} file carries no analog "
                "channels; compute kinetics from the trial's C3D (with its FORCE_PLATFORM "
                "group and analogs)"
            )
        raise NoForcePlatesError(
            f"{where}: no force plates (FORCE_PLATFORM group or analog channels absent); "
            "kinetics need a trial recorded with force plates"
        )
    bm = _body_mass(trial, body_mass)
    if isinstance(plates, str):
        try:
            plates = parse_plates(plates)
        except ValueError as exc:
            raise PlateSpecError(f"plates={plates!r}: {exc}") from None
    if plates:
        numbers = [p.number for p in trial.force_plates]
        unknown = sorted(k for k in plates if int(k) not in numbers)
        if unknown:
            spec = ",".join(f"{k}={v or '-'}" for k, v in plates.items())
            left = dict(unread)
            why = (f" (plate {unknown[0]}: {left[int(unknown[0])]})"
                   if int(unknown[0]) in left else "")
            shown = (f"numbered 1-{len(numbers)}" if numbers == list(range(1, len(numbers) + 1))
                     else "numbered " + ", ".join(map(str, numbers)))
            raise PlateSpecError(
                f"{where}: plates='{spec}' names plate {unknown[0]}, but the file has "
                f"{len(numbers)} force plate(s) gaitangles reads, {shown}{why}; name those"
            )
    missing = [s + b for s in "LR" for b in _BONES if s + b not in trial.markers]
    if len(missing) == 2 * len(_BONES):
        raise MissingMarkerError(
            f"{where}: no Plug-in Gait leg bones (LFOO..RFEP); compute them from the "
            "physical markers with model='plugingait' or a static trial"
        )
    _check_zero_scales(where, trial)
    try:
        reactions = plate_reactions(trial.force_plates, trial.analogs, trial.analog_rate,
                                    trial.rate, trial.n_frames,
                                    limits=trial.analog_limits,
                                    units=trial.analog_units, where=str(where))
    except InvalidFileError as exc:
        raise InvalidFileError(f"{where}: {exc}") from None
    _check_missing_samples(where, reactions, trial.first_frame)
    _check_downward(where, reactions)
    n = trial.n_frames
    sides = [s for s in "LR" if not any(m.startswith(s) for m in missing)]
    geo = {s: leg_geometry(trial.markers, s, _model_foot_scale(trial, s)) for s in sides}
    contacts, per_side = assign_contacts(
        reactions, trial.markers, {s: geo[s]["ajc"] for s in sides}, plates,
        stand_in=_foot_stand_ins(trial))
    if not any(per_side[s] for s in sides):
        detail = ("; ".join(c.describe(trial.first_frame) for c in contacts) or (
            f"no strike: no plate is loaded above {STRIKE_FORCE:g} N on any frame (a trial "
            "with nobody on the plates, or plates that recorded nothing)"))
        raise NoContactError(
            f"{where}: no valid foot contact on any force plate ({detail}); assign the "
            "plates by hand with plates='1=L,2=R'"
        )
    for c in contacts:
        for line in c.cautions(trial.first_frame):
            warnings.warn(KineticsWarning(f"{where}: {line}"), stacklevel=2)
    _check_plate_heights(where, trial, contacts, plates or {})
    _check_manual_plates(where, contacts, reactions, plates or {})
    outputs: dict[str, NDArray[np.float64]] = {}
    # the pelvis's angular velocity and the progression direction serve both sides
    pelvis = _pelvis_frame(trial)  # computed once for both
    w_pelvis = _pelvis_omega(trial, trial.rate, pelvis)
    forward = _progression(trial, pelvis)
    # the stances detected from the markers serve where the file's events do not reach
    detected = (_detected_events(trial)
                if any(_events_reach(trial, s) is not None for s in sides) else ())
    # the six segments' accelerations together: their GCV walks share their solves
    segments = ("foot", "shank", "thigh")
    found = iter(com_accelerations([geo[s][f"c_{seg}"] for s in sides for seg in segments],
                                   trial.rate, acceleration))
    accs = {s: {seg: next(found) for seg in segments} for s in sides}
    for side in sides:
        _side_kinetics(trial, side, geo[side], per_side[side], bm, outputs, acceleration,
                       w_pelvis, forward, detected, accs[side])
    names = [side + name for side in "LR" for name in KINETIC_OUTPUTS + KINETIC_POWERS]
    outputs = {k: outputs[k] if k in outputs else np.full((n, 3), np.nan) for k in names}
    _check_lost_frames(where, trial, sides, contacts, reactions, outputs,
                       {s: geo[s]["ajc"] for s in sides})
    _check_hip_power(where, trial, sides, outputs)
    _check_body_mass(where, bm, sides, outputs)
    for side in sides:
        grf = rows_finite(outputs[side + "GroundReactionForce"])
        gone = np.flatnonzero(_detected_stances(trial, side, grf, detected))
        if gone.size:
            warnings.warn(KineticsWarning(
                f"{where}: the {'left' if side == 'L' else 'right'} foot's joint kinetics are "
                f"left empty on frame(s) {_frame_ranges(gone, trial.first_frame)}: a stance "
                "on no force plate (its ground reaction unknown) that the file's events do "
                "not cover, detected from the markers and widened by "
                f"{DETECTED_MARGIN:g} s at each end"), stacklevel=2)
    for side in "LR":
        if side in sides and not per_side[side]:
            warnings.warn(KineticsWarning(
                f"{where}: no valid {'left' if side == 'L' else 'right'} foot contact on "
                "a force plate: its ground reaction is empty and its joint kinetics hold "
                "the swing (no ground contact assumed) only, as Nexus computes them"),
                stacklevel=2)
        elif side not in sides:
            warnings.warn(KineticsWarning(
                f"{where}: the {'left' if side == 'L' else 'right'} leg's bones are "
                "missing: its kinetics are empty"), stacklevel=2)
    for r in reactions:
        if r.saturated.any():
            warnings.warn(KineticsWarning(
                f"{where}: force plate {r.plate.number} saturates on frames "
                f"{_frame_ranges(np.flatnonzero(r.saturated), trial.first_frame)} (a "
                "channel holds its converter's rail, or one value at its extreme, for "
                "consecutive samples: a clipped amplifier): those frames are left empty; "
                "lower the plate's amplifier gain for the next capture"), stacklevel=2)
    return KineticsResult(outputs=outputs, contacts=contacts, reactions=reactions,
                          frames=trial.frames, times=trial.times)


#: The feet's contacts' peak vertical forces over the body weight that a body mass can
#: give. Measured on every real file of ../shared/data with a Bodymass: the largest peak
#: 0.53-1.63 body weights, the median peak 0.50-1.63 (standing: about 0.5 a foot; walking
#: and stairs: 1-1.6). Outside, the mass is not that of whoever loads the plates (grams
#: or tenths of kilograms typed as kg, another subject's).
PLAUSIBLE_LOAD: tuple[float, float] = (0.2, 5.0)


def _check_body_mass(where: object, bm: float, sides: list[str],
                     outputs: Mapping[str, NDArray[np.float64]]) -> None:
    """Warn when the body mass is not that of the load on the plates: the feet's
    contacts' (the runs of frames with a ground reaction reaching the strike force) peak
    vertical forces outside :data:`PLAUSIBLE_LOAD` body weights, all below its lower
    bound or their median above its upper one (every kinetic output is divided by the
    mass, so all of them would be off by the same factor)."""
    from .assign import runs

    peaks = []
    for s in sides:
        vz = outputs[s + "GroundReactionForce"][:, 2]
        peaks += [float(np.max(vz[a : b + 1])) for a, b in runs(np.isfinite(vz))]
    # the runs a strike holds (a run of a few frames below the strike force is a piece
    # of a strike another foot took, or a plate's unloaded edge: no load to weigh)
    peaks = [p for p in peaks if p * bm > STRIKE_FORCE]
    if not peaks:
        return
    lo, hi = PLAUSIBLE_LOAD
    # each bound by the statistic a damaged contact cannot push past it: a mass too
    # large by the largest peak (a foot barely on a plate lowers the median), too small
    # by the median (one contact's spike raises the largest)
    top, mid = max(peaks) / GRAVITY, float(np.median(peaks)) / GRAVITY
    if top < lo:
        ratio, which = top, "the largest of"
    elif mid > hi:
        ratio, which = mid, "the median over"
    else:
        return
    warnings.warn(KineticsWarning(
        f"{where}: the body mass used, {bm:g} kg, does not fit the plates' load: a "
        f"foot's contact peaks at {ratio * bm * GRAVITY:.0f} N ({which} {len(peaks)} "
        f"contact(s)), {ratio:.3g} times its weight (standing gives about 0.5, walking "
        "1-1.6); every kinetic output is divided by the mass: check PROCESSING:Bodymass, "
        "or give the mass with body_mass=KG"), stacklevel=3)


def _foot_stand_ins(trial: Trial) -> dict[str, NDArray[np.float64]]:
    """Per foot, shape (n, 3): its ankle marker, else its heel's, else its toe's, frame by
    frame (NaN where it has none): where the foot is when its ankle centre is unknown, for
    the plate assignment's decision only (:func:`assign.assign_contacts`)."""
    out = {}
    for s in "LR":
        have = [np.asarray(trial.markers[s + m], dtype=np.float64)
                for m in ("ANK", "HEE", "TOE") if s + m in trial.markers]
        if not have:
            continue
        p = have[0].copy()
        for q in have[1:]:
            gap = ~np.isfinite(p).all(axis=1)
            p[gap] = q[gap]
        out[s] = p
    return out


def _check_hip_power(where: object, trial: Trial, sides: list[str],
                     outputs: Mapping[str, NDArray[np.float64]]) -> None:
    """Warn where a hip moment has a value and the hip power none: the power needs the
    pelvis's angular velocity (``PELO``, ``PELA``, ``PELL``, ``PELP``), missing there."""
    for side in sides:
        moment = rows_finite(outputs[side + "HipMoment"])
        lost = np.flatnonzero(moment & ~np.isfinite(outputs[side + "HipPower"][:, 2]))
        if lost.size == 0:
            continue
        bones = [f"PEL{k}" for k in "OALP" if f"PEL{k}" not in trial.markers
                 or np.isnan(np.asarray(trial.markers[f"PEL{k}"])[lost]).any()]
        cause = (f"the pelvis bones {', '.join(bones)} are missing there or beside them"
                 if bones else "the pelvis's angular velocity is unknown there")
        warnings.warn(KineticsWarning(
            f"{where}: the {'left' if side == 'L' else 'right'} hip power is empty on "
            f"frame(s) {_frame_ranges(lost, trial.first_frame)}, where the hip moment has "
            f"a value: {cause} (the power is the moment times the thigh's angular velocity "
            "relative to the pelvis's)"), stacklevel=3)


def _check_manual_plates(where: object, contacts: list[Contact],
                         reactions: list[PlateReaction],
                         manual: Mapping[int, str | None]) -> None:
    """Warn when a plate given to a foot by hand has no strike: the assignment does
    nothing (a wrong plate number, or a foot that missed the plate), and the foot's
    kinetics come from its other plates or are empty. A plate left out (its type not
    read, or its samples all NaN) has its own warning already."""
    struck = {c.plate for c in contacts}
    recorded = {r.plate.number for r in reactions if not np.isnan(r.force).all()}
    for number, side in sorted(manual.items()):
        if side and int(number) in recorded and int(number) not in struck:
            warnings.warn(KineticsWarning(
                f"{where}: plates='{number}={side}' gives plate {number} to the "
                f"{'left' if side == 'L' else 'right'} foot, but plate {number} is never "
                f"loaded above {STRIKE_FORCE:g} N (no strike): the assignment has no "
                "effect; check the plate's number (the contacts list every strike)"),
                stacklevel=3)


#: Plates whose surfaces differ in height by more than this (mm) are steps or stairs.
STEP_HEIGHT: float = 50.0


def _check_plate_heights(where: object, trial: Trial, contacts: list[Contact],
                         manual: Mapping[int, str | None]) -> None:
    """Warn when plates at different heights (stairs) were assigned automatically: the
    one stair trial of ../shared/data (pyCGM Movement_trial, treads 195 mm apart) is the
    one file whose plates the automatic rule does not choose as Nexus did (Nexus rejected
    the middle treads; no measured rule says why)."""
    heights = {fp.number: float(np.mean(np.asarray(fp.corners)[:, 2]))
               for fp in trial.force_plates}
    if not heights or max(heights.values()) - min(heights.values()) <= STEP_HEIGHT:
        return
    auto = sorted({c.plate for c in contacts if c.plate not in manual and c.side})
    if not auto:
        return
    levels = ", ".join(f"{k}: {v:.0f}" for k, v in sorted(heights.items()))
    warnings.warn(KineticsWarning(
        f"{where}: the force plates stand at different heights (surface z, mm: {levels}; "
        f"stairs or a step), and plate(s) {auto} were assigned automatically: on stairs "
        "the assignment is not Nexus's (on the one stair trial measured Nexus rejected the "
        "middle treads for a reason not found); check the contacts and set the plates by "
        "hand with plates='2=-,3=-'"), stacklevel=3)


def _frame_ranges(frames: NDArray[np.int64], first_frame: int) -> str:
    """``"292-300, 310"``: capture frame numbers of sorted 0-based indices, as runs."""
    if frames.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.concatenate([[frames[0]], frames[breaks + 1]]) + first_frame
    ends = np.concatenate([frames[breaks], [frames[-1]]]) + first_frame
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True))


def _check_lost_frames(where: object, trial: Trial, sides: list[str],
                       contacts: list[Contact], reactions: list[PlateReaction],
                       outputs: dict[str, NDArray[np.float64]],
                       ajc: Mapping[str, NDArray[np.float64]] | None = None) -> None:
    """Frames of a foot's plate window (its ground reaction is there) whose joint kinetics
    are not: warn naming the bones missing on which frames, or the derivatives' need of
    neighbouring frames (at the trial's ends, or at a gap of the bones); and frames of a
    strike the foot was given whose force is not the foot's (its ankle centre off the
    plate there) and whose joint kinetics are empty: warn naming the ankle's distance
    past the plate's edge. Raise when no joint kinetics exist on any frame of any window.

    Raises
    ------
    NoKineticsError
        Every frame of every valid contact's window is without joint kinetics.
    """
    from .assign import ANKLE_HEIGHT, outside_distance

    first = trial.first_frame
    n = trial.n_frames
    by_plate = {r.plate.number: r for r in reactions}
    any_loaded = False
    any_kinetics = False
    lost_lines: list[str] = []
    off_lines: list[str] = []
    # the derivatives need this many frames with every bone either side (docs/kinetics.md:
    # Nexus's kinetics start at the fifth frame)
    reach = 4
    for side in sides:
        mine = [c for c in contacts if c.side == side]
        if not mine:
            continue
        leg = "left" if side == "L" else "right"
        have = rows_finite(outputs[side + "AnkleMoment"])
        window = rows_finite(outputs[side + "GroundReactionForce"])
        other = "R" if side == "L" else "L"
        theirs = rows_finite(outputs[other + "GroundReactionForce"])
        # strike frames the foot was given whose force is not the foot's: with the ankle
        # centre missing they are lost frames (the bones named below), else it is off
        # the plate
        missing = np.zeros(n, dtype=bool)
        centre = None if ajc is None else ajc.get(side)
        offs = ({} if centre is None
                else _strikes_off(mine, by_plate, centre, window | theirs | have, missing))
        for k, c in enumerate(mine):
            if centre is None or k not in offs:
                continue
            r = by_plate[c.plate]
            idx = offs[k]
            past = outside_distance(centre[idx], r.plate.corners)
            surface = float(np.mean(r.plate.corners[:, 2]))
            high = centre[idx, 2] - surface
            why = []
            fin = past[np.isfinite(past)]
            if fin.size and fin.max() > 0:
                why.append(f"its ankle joint centre is past the plate's edge by up to "
                           f"{float(fin.max()):.1f} mm")
            with np.errstate(invalid="ignore"):
                if (high >= ANKLE_HEIGHT).any():
                    why.append(f"its ankle joint centre is {ANKLE_HEIGHT:.0f} mm or more "
                               "above the plate")
            off_lines.append(
                f"the {leg} foot is given plate {c.plate}'s strike of frames "
                f"{c.first + first}-{c.last + first} but not its force on frame(s) "
                f"{_frame_ranges(idx, first)}: "
                f"{' and '.join(why) or 'the foot is not over the plate'} there (a "
                "frame's force is the foot's only while its ankle centre is over the plate, "
                "as Nexus decides); its ground reaction and joint kinetics are empty there")
        if not (window | missing).any():
            continue
        any_loaded = True
        any_kinetics |= bool((have & window).any())
        lost = np.flatnonzero((window | missing) & ~have)
        if lost.size == 0:
            continue
        gone = []
        for b in _BONES:
            arr = trial.markers.get(side + b)
            if arr is None:
                continue
            bad = np.flatnonzero(np.isnan(np.asarray(arr)[lost]).any(axis=1))
            if bad.size:
                gone.append((side + b, lost[bad]))
        plates = sorted({c.plate for c in mine})
        head = (f"the {leg} foot's contact on plate(s) {plates} has no joint "
                f"kinetics on frame(s) {_frame_ranges(lost, first)}")
        named = (np.unique(np.concatenate([f for _, f in gone])) if gone
                 else np.zeros(0, dtype=np.int64))
        rest = np.setdiff1d(lost, named)
        causes = []
        if gone:
            names = ", ".join(nm for nm, _ in gone)
            causes.append(f"bones {names} missing on frames {_frame_ranges(named, first)}")
        if rest.size:
            ends = rest[(rest < reach) | (rest >= n - reach)]
            inner = np.setdiff1d(rest, ends)
            if ends.size:
                causes.append(
                    f"frames {_frame_ranges(ends, first)} lie within {reach} frames of the "
                    f"trial's ends (it has {n} frame(s)), and the derivatives of the "
                    "segments' motion need neighbouring frames with every bone")
            if inner.size:
                near = []
                for b in _BONES:
                    arr = trial.markers.get(side + b)
                    if arr is None:
                        continue
                    nan = np.isnan(np.asarray(arr)).any(axis=1)
                    lo = np.maximum(inner - reach, 0)
                    hi = np.minimum(inner + reach, n - 1)
                    cum = np.concatenate([[0], np.cumsum(nan)])
                    if (cum[hi + 1] - cum[lo] > 0).any():
                        near.append(side + b)
                causes.append(
                    f"frames {_frame_ranges(inner, first)}: the derivatives of the segments' "
                    f"motion need {reach} neighbouring frames with every bone either side"
                    + (f", and bones {', '.join(near)} have a gap there" if near else ""))
        lost_lines.append(head + ": " + "; ".join(causes))
    if any_loaded and not any_kinetics:
        invalid = [c.describe(first) for c in contacts if c.side is None]
        raise NoKineticsError(
            f"{where}: " + "; ".join(lost_lines) + "; nothing to compute: give a trial "
            "whose bones cover the contacts and the frames around them"
            + (" (the other strikes: " + "; ".join(invalid) + ")" if invalid else ""))
    for line in lost_lines:
        warnings.warn(KineticsWarning(f"{where}: {line}; those frames are left empty"),
                      stacklevel=3)
    for line in off_lines:
        warnings.warn(KineticsWarning(f"{where}: {line}"), stacklevel=3)


def _strikes_off(mine: list[Contact], by_plate: Mapping[int, PlateReaction],
                 ajc: NDArray[np.float64], covered: NDArray[np.bool_],
                 missing: NDArray[np.bool_]) -> dict[int, NDArray[np.int64]]:
    """The frames of each strike given to a foot whose force (> 5 N, not saturated) is
    neither the foot's nor the other foot's and that have no joint kinetics (``covered``
    False): those with the ankle centre missing are set in ``missing`` (lost frames);
    the others are returned, ``{position in mine: sorted 0-based frames}`` for the strikes
    that have any.

    Each strike's own frames only (a whole-trial mask per strike made this quadratic in
    the trial's length), every strike of a plate in one pass over the concatenation of
    their frames (not a pass per strike)."""
    n = missing.size
    out: dict[int, NDArray[np.int64]] = {}
    for plate in dict.fromkeys(c.plate for c in mine):
        r = by_plate.get(plate)
        if r is None:
            continue
        ks = np.array([k for k, c in enumerate(mine) if c.plate == plate], dtype=np.int64)
        starts = np.array([mine[k].first for k in ks], dtype=np.int64)
        stops = np.array([min(mine[k].last + 1, n) for k in ks], dtype=np.int64)
        lengths = np.maximum(stops - starts, 0)
        owner = np.repeat(ks, lengths)
        # the frames of every strike, one after the other
        idx = (np.arange(int(lengths.sum()), dtype=np.int64)
               + np.repeat(starts - (np.cumsum(lengths) - lengths), lengths))
        with np.errstate(invalid="ignore"):
            off: NDArray[np.bool_] = np.asarray(
                (np.linalg.norm(np.nan_to_num(r.force[idx]), axis=1) > 5.0)
                & ~r.saturated[idx], dtype=bool)
        off &= ~covered[idx]
        gap = off & np.isnan(ajc[idx]).any(axis=1)
        missing[idx[gap]] = True
        off &= ~gap
        hit, who = idx[off], owner[off]  # ``who`` ascending: each strike's frames in a run
        if hit.size:
            ks_hit, at = np.unique(who, return_index=True)
            for k, frames in zip(ks_hit.tolist(), np.split(hit, at[1:]), strict=True):
                out[k] = frames
    return out


#: A vertical ground reaction this far below zero (N) is a load read upside down: no
#: plate of ../shared/data goes below -71 N (gait-pig-nz plate 3's offset), a foot loads
#: a plate with hundreds of newtons.
DOWNWARD_FORCE: float = 200.0


def _check_zero_scales(where: object, trial: Trial) -> None:
    """Warn about plate channels whose ANALOG:SCALE x GEN_SCALE is 0: they read 0 whatever
    the plate recorded (a plate that seems never loaded, its contacts lost)."""
    from ..io.analog import channel_scales

    if trial.analogs is None:
        return
    n = trial.analogs.shape[1]
    scales = channel_scales(trial.parameters, n)
    for fp in trial.force_plates:
        zero = [c for c in fp.channels if 0 < c <= n and scales[c - 1] == 0]
        if zero:
            warnings.warn(KineticsWarning(
                f"{where}: force plate {fp.number}'s analog channel(s) {zero} have "
                "ANALOG:SCALE x ANALOG:GEN_SCALE = 0: they read 0 whatever the plate "
                "recorded, so its loads are lost; the file's analog scaling is damaged: "
                "re-export it from Nexus"), stacklevel=3)


def _check_downward(where: object, reactions: list[PlateReaction]) -> None:
    """Warn about a plate whose vertical force points down, pulling the foot into the
    floor, by more than :data:`DOWNWARD_FORCE` and more than it ever points up: its
    channels' sign (ANALOG:SCALE or GEN_SCALE negated) or the order of its CORNERS (which
    sets the plate's axes) is wrong, and its strikes (an upward force above 20 N) are
    never found: its contacts are lost."""
    for r in reactions:
        z = r.force[:, 2]
        if not np.isfinite(z).any():
            continue
        low, high = float(np.nanmin(z)), float(np.nanmax(z))
        if low < -DOWNWARD_FORCE and -low > high:
            warnings.warn(KineticsWarning(
                f"{where}: force plate {r.plate.number}'s vertical force points down, to "
                f"{low:.0f} N (up to {high:.0f} N only): a load read upside down; its "
                "strikes are not found. Check the sign of its channels (ANALOG:SCALE, "
                "GEN_SCALE) and the order of its FORCE_PLATFORM:CORNERS (corner 1 in the "
                "plate's +x +y quadrant, then -x +y, -x -y, +x -y)"), stacklevel=3)


def _check_missing_samples(where: object, reactions: list[PlateReaction],
                           first_frame: int) -> None:
    """Missing analog samples (NaN: not recorded, or deleted) of the plates' channels:
    every plate empty raises; one plate empty, or some of its frames, warns (those frames
    have no ground reaction)."""
    if not reactions:
        return
    nan = [np.isnan(r.force) for r in reactions]
    empty = [r for r, m in zip(reactions, nan, strict=True) if m.all()]
    if len(empty) == len(reactions):
        raise NoForcePlatesError(
            f"{where}: the analog channels of every force plate are empty (NaN: not "
            "recorded or deleted); kinetics need the plates' analog samples: re-export the "
            "trial from Nexus with its analog data"
        )
    for r in empty:
        warnings.warn(KineticsWarning(
            f"{where}: force plate {r.plate.number}'s analog channels are empty (NaN): the "
            "plate is left out (re-export the trial with its analog data)"), stacklevel=3)
    for r, m in zip(reactions, nan, strict=True):
        bad = m[:, 0] | m[:, 1] | m[:, 2]  # m.any(axis=1), column by column
        if r in empty or not bad.any():
            continue
        idx = np.flatnonzero(bad)
        warnings.warn(KineticsWarning(
            f"{where}: force plate {r.plate.number} has missing analog samples (NaN) on "
            f"{idx.size} frame(s), {idx[0] + first_frame}-{idx[-1] + first_frame}: their "
            "ground reaction and that foot's joint kinetics are left empty"), stacklevel=3)


def _side_kinetics(
    trial: Trial,
    side: str,
    g: dict[str, NDArray[np.float64]],
    on: list[tuple[PlateReaction, NDArray[np.bool_]]],
    bm: float,
    outputs: dict[str, NDArray[np.float64]],
    acceleration: str = "gcv-spline",
    w_pelvis: NDArray[np.float64] | None = None,
    forward: NDArray[np.float64] | None = None,
    detected: tuple[Event, ...] | None = None,
    accs: Mapping[str, NDArray[np.float64]] | None = None,
) -> None:
    n = trial.n_frames
    acc = accs or {}
    force = np.zeros((n, 3))
    moment = np.zeros((n, 3))  # about the lab origin
    defined = np.zeros(n, dtype=bool)
    by_plate: dict[int, tuple[PlateReaction, NDArray[np.bool_]]] = {}
    for r, frames in on:
        prev = by_plate.get(r.plate.number)
        by_plate[r.plate.number] = (r, frames if prev is None else prev[1] | frames)
    for r, frames in by_plate.values():
        use = frames & ~r.saturated
        # the plate's frames only: elsewhere it adds zero (a whole-trial pass per plate)
        idx = np.flatnonzero(use)
        f = np.take(r.force, idx, axis=0)  # np.take: the rows of r.force[idx], 4x faster
        force[idx] += f
        moment[idx] += (cross(np.take(r.cop, idx, axis=0), f)
                        + np.take(r.free_moment, idx, axis=0))
        defined |= use
    rate = trial.rate
    mf, _, kf = DEMPSTER["foot"]
    ms, _, ks = DEMPSTER["shank"]
    mt, _, kt = DEMPSTER["thigh"]
    fa, ma, w_foot = solve_segment(g["R_foot"], g["c_foot"], g["L_foot"], g["ajc"], mf * bm,
                                   kf, rate, force, moment, acceleration, acc.get("foot"))
    # the shank carries minus the ankle's load, about the lab origin
    fk, mk, w_shank = solve_segment(g["R_shank"], g["c_shank"], g["L_shank"], g["kjc"],
                                    ms * bm, ks, rate, -fa,
                                    -(ma + cross(g["ajc"], fa)), acceleration,
                                    acc.get("shank"))
    fh, mh, w_thigh = solve_segment(g["R_thigh"], g["c_thigh"], g["L_thigh"], g["hjc"],
                                    mt * bm, kt, rate, -fk,
                                    -(mk + cross(g["kjc"], fk)), acceleration,
                                    acc.get("thigh"))
    if w_pelvis is None:
        w_pelvis = _pelvis_omega(trial, rate)
    unknown = _stance_without_plate(trial, side, defined, detected)

    # the frames each output leaves empty, as a mask of the (n, 3) outputs' flat values
    # (found once, not per output; a flat mask is several times faster than rows)
    no_grf = np.repeat(~defined, 3)
    empty = np.repeat(unknown, 3)

    def put(name: str, value: NDArray[np.float64], flat: NDArray[np.bool_]) -> None:
        # ``value``, shape (n, 3), is a new array of the caller's, emptied in place (a view
        # or a non-contiguous array is copied first)
        v = np.asarray(value, dtype=np.float64)
        if v.base is not None or not v.flags.c_contiguous:
            v = np.array(v, order="C")
        v.reshape(-1)[flat] = np.nan
        outputs[side + name] = v

    put("GroundReactionForce", force / bm, no_grf)
    put("NormalisedGRF", _normalised_grf(trial, force, side, forward) / (bm * GRAVITY) * 100.0,
        no_grf)
    put("AnkleForce", express(g["R_foot"], fa / bm, f"{side}AnkleForce"), empty)
    put("KneeForce", express(g["R_shank"], fk / bm, f"{side}KneeForce"), empty)
    put("HipForce", express(g["R_thigh"], fh / bm, f"{side}HipForce"), empty)
    put("AnkleMoment", express(g["R_foot"], ma / bm, f"{side}AnkleMoment"), empty)
    put("KneeMoment", express(g["R_shank"], mk / bm, f"{side}KneeMoment"), empty)
    put("HipMoment", express(g["R_thigh"], mh / bm, f"{side}HipMoment"), empty)
    for name, m_lab, w_rel in (
        ("AnklePower", ma, w_foot - w_shank),
        ("KneePower", mk, w_shank - w_thigh),
        ("HipPower", mh, w_thigh - w_pelvis),
    ):
        p = np.zeros((n, 3))
        p[:, 2] = np.einsum("ni,ni->n", m_lab, w_rel) / 1000.0 / bm
        put(name, p, empty)


#: How far a stance detected from the markers is widened at each end, s: the detected
#: strikes and foot offs fall within 7 frames (100 Hz) of those Nexus left empty on the
#: biomechZoo walks whose files lost the events (HC002D06, HC030A05, HC002D25, HC030A22).
DETECTED_MARGIN: float = 0.08


def _detected_events(trial: Trial) -> tuple[Event, ...]:
    """Foot events detected from the markers (:func:`gaitangles.events.detect_events`),
    quietly: empty when they cannot be (markers missing, no walking)."""
    from ..events import detect_events

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return detect_events(trial)
    except (GaitAnglesError, ValueError, KeyError):
        return ()


def _stances(trial: Trial, side: str, events: tuple[Event, ...] | list[Event],
             ) -> NDArray[np.int64]:
    """(foot strike, next foot off) as 0-based frames, both inside the trial: shape (k, 2),
    by strike (a strike with no foot off after it inside the trial gives none).

    By binary search of each strike in the sorted foot offs: O(k log k), not a scan of
    every foot off per strike."""
    n = trial.n_frames
    context = "Left" if side == "L" else "Right"
    strikes: list[int] = []
    offs: list[int] = []
    for e in events:
        if e.context == context:
            if e.label == "Foot Strike":
                strikes.append(e.frame)
            elif e.label == "Foot Off":
                offs.append(e.frame)
    fs = np.sort(np.array(strikes, dtype=np.int64)) - trial.first_frame
    fo = np.sort(np.array(offs, dtype=np.int64)) - trial.first_frame
    j = np.searchsorted(fo, fs, side="right")  # the first foot off after each strike
    later = j < fo.size
    nxt = fo[np.minimum(j, fo.size - 1)] if fo.size else np.zeros_like(fs)
    # a stance the events do not bracket inside the trial is none
    keep = (fs >= 0) & (fs < n) & later & (nxt < n)
    return np.stack([fs[keep], nxt[keep]], axis=1).astype(np.int64)


def _spans_mask(n: int, start: NDArray[np.int64], stop: NDArray[np.int64],
                ) -> NDArray[np.bool_]:
    """Shape (n,): True on every frame of ``start[k]:stop[k]`` (0-based, stop excluded,
    ``0 <= start``, ``stop <= n``), empty spans allowed: a running count of the spans open
    at each frame, O(n + k)."""
    ok = stop > start
    edges = (np.bincount(start[ok], minlength=n + 1)
             - np.bincount(stop[ok], minlength=n + 1))
    return np.asarray(np.cumsum(edges[:n]) > 0)


def _any_between(mask: NDArray[np.bool_], start: NDArray[np.int64],
                 stop: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Whether ``mask[start[k]:stop[k]]`` holds a True, for each k (0 <= start <= stop <= n),
    from one running count of ``mask``."""
    count = np.concatenate(([0], np.cumsum(mask, dtype=np.int64)))
    return np.asarray(count[stop] > count[start])


def _stance_without_plate(trial: Trial, side: str, defined: NDArray[np.bool_],
                          detected: tuple[Event, ...] | None = None,
                          ) -> NDArray[np.bool_]:
    """Frames whose ground reaction is unknown: in a stance of ``side`` where no plate
    window gives the foot's force. Nexus leaves the joint kinetics of those frames empty.

    A stance runs from a foot strike to the next foot off. On a stance with a plate window
    the strike's frame is computed and the frames up to the window are empty (as Nexus
    does on 38 of the 39 such stances of ../shared/data: not PiGKadMed_Motion2's right
    strike at frame 166; and HC002D25's at 207, whose frame before Nexus leaves empty). On a
    stance off the plates the strike's frame is empty too: Nexus leaves it empty on 5 of
    the 21 such stances of ../shared/data and computes it on the others, PiG_Motion3_FF and
    _FF_N18 differing with the same event times, so no rule of the file decides; it is
    left empty rather than computed on a foot assumed off the ground.

    The stances are the file's events where they reach; before the side's first event and
    after its last, the stances detected from the
    markers (Zeni et al., :func:`gaitangles.events.detect_events`), widened by
    :data:`DETECTED_MARGIN` at each end, that no plate window touches (Nexus had events
    there that the biomechZoo files no longer hold: HC030A05 frames 407-469). A stance
    neither brackets inside the trial is computed, as Nexus does."""
    n = trial.n_frames
    own = _stances(trial, side, trial.events)
    fs, fo = own[:, 0], own[:, 1]
    # a stance on a plate: from the frame after the strike (Nexus computes the strike's
    # frame there); on none: from the strike's frame
    on_plate = _any_between(defined, fs, fo + 1)
    stance = _spans_mask(n, fs + on_plate, fo + 1)
    stance |= _detected_stances(trial, side, defined, detected)
    return stance & ~defined


def _events_reach(trial: Trial, side: str) -> tuple[int, int] | None:
    """The 0-based frames of the side's first and last foot event in the file (strike or
    off), or None when they reach over the whole trial (no detected stance is needed)."""
    n = trial.n_frames
    frames = [e.frame - trial.first_frame for e in trial.events
              if e.context == ("Left" if side == "L" else "Right")
              and e.label in ("Foot Strike", "Foot Off")]
    lo, hi = (min(frames), max(frames)) if frames else (n, -1)
    if frames and lo <= 0 and hi >= n - 1:
        return None
    return lo, hi


def _detected_stances(trial: Trial, side: str, defined: NDArray[np.bool_],
                      detected: tuple[Event, ...] | None = None) -> NDArray[np.bool_]:
    """The part of :func:`_stance_without_plate` that comes from the stances detected
    from the markers (outside the reach of the file's events, on no plate)."""
    n = trial.n_frames
    reach = _events_reach(trial, side)
    if reach is None:
        return np.zeros(n, dtype=bool)  # the file's events reach over the whole trial
    lo, hi = reach
    if detected is None:
        detected = _detected_events(trial)
    pad = int(round(DETECTED_MARGIN * trial.rate))
    st = _stances(trial, side, detected)
    fs, fo = st[:, 0], st[:, 1]
    # where the file's events reach, they decide
    keep = ~((lo <= fo) & (fs <= hi))
    a, b = np.maximum(fs - pad, 0), np.minimum(fo + pad, n - 1)
    keep &= ~_any_between(defined, a, b + 1)  # a stance on a plate
    return _spans_mask(n, a[keep], b[keep] + 1) & ~defined


def _model_foot_scale(trial: Trial, side: str) -> NDArray[np.float64] | None:
    """For bones of the physical-marker model (foot origin on the TOE marker), Nexus's
    foot length estimated from the heel and toe; None for Nexus's own bones."""
    from .dynamics import foot_length

    m = trial.markers
    toe, foo = m.get(f"{side}TOE"), m.get(f"{side}FOO")
    if toe is None or foo is None or f"{side}HEE" not in m:
        return None
    d = np.asarray(toe, dtype=np.float64) - np.asarray(foo, dtype=np.float64)
    dist = norm(d)
    if not np.isfinite(dist).any():  # the foot's bones or its toe marker missing throughout
        return None
    with np.errstate(invalid="ignore"):
        gap = np.nanmedian(dist)
    if not gap < 1e-6:  # Nexus's xFOO lies 10-30 mm from the toe marker
        return None
    diameter = float(trial.subject.get("MarkerDiameter", 14.0) or 14.0)
    return foot_length(m, side, diameter)


def progression_direction(trial: Trial) -> NDArray[np.float64]:
    """The trial's forward lab axis (+-X or +-Y, shape (3,)): Plug-in Gait's progression
    frame, the one the pelvis and foot progression angles use
    (:func:`gaitangles.plugin_gait.nexus.progression_axis`, from the pelvis bones when the
    trial has them)."""
    return _progression(trial, _pelvis_frame(trial))


def _pelvis_frame(trial: Trial) -> NDArray[np.float64] | None:
    """The pelvis bones' frame, shape (n, 3, 3), or None without them."""
    from .dynamics import segment_frame

    if all(f"PEL{k}" in trial.markers for k in "OALP"):
        return np.asarray(segment_frame(trial.markers, "PEL"), dtype=np.float64)
    return None


def _progression(trial: Trial, pelvis: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """:func:`progression_direction` from the pelvis frame (:func:`_pelvis_frame`)."""
    from ..plugin_gait.nexus import progression_axis

    return np.asarray(progression_axis(trial.markers, pelvis), dtype=np.float64)


def fore_aft_grf(grf: NDArray[np.float64], forward: NDArray[np.float64]) -> NDArray[np.float64]:
    """The fore-aft ground reaction in % body weight, positive forward (anterior).

    Parameters
    ----------
    grf : ndarray, shape (n, 3) or (..., 3)
        ``GroundReactionForce`` in the lab, N/kg (Nexus's unit: force / Bodymass).
    forward : ndarray, shape (3,)
        The progression direction (:func:`progression_direction`).

    Returns
    -------
    ndarray, shape (n,) or (...)
        ``100 * (grf . forward) / g``. Walking along +-X this is Nexus's
        ``NormalisedGRFX``; along +-Y Nexus's ``NormalisedGRFX`` is its negative
        (:func:`_normalised_grf`), so that column is no fore-aft force there.
    """
    f = np.asarray(forward, dtype=np.float64)
    g = np.asarray(grf, dtype=np.float64)
    return np.asarray((g[..., 0] * f[0] + g[..., 1] * f[1]) / GRAVITY * 100.0)


def _normalised_grf(trial: Trial, force: NDArray[np.float64], side: str,
                    forward: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The GRF turned about the vertical by the progression axis's angle, the left side's
    lateral component mirrored: what Nexus stores as NormalisedGRF (measured on every
    file: walking along +X it is (Fx, Fy) right and (Fx, -Fy) left, along -X both are
    negated, along +Y it is (-Fy, Fx) right - a turn by +90 deg, the inverse of the
    progression frame's own coordinates, which only shows on the +-Y walks)."""
    fwd = progression_direction(trial) if forward is None else forward
    c, s = float(fwd[0]), float(fwd[1])
    out = np.stack([c * force[:, 0] - s * force[:, 1], s * force[:, 0] + c * force[:, 1],
                    force[:, 2]], axis=1)
    if side == "L":
        out[:, 1] = -out[:, 1]
    return out


def _pelvis_omega(trial: Trial, rate: float,
                 pelvis: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The pelvis's angular velocity, shape (n, 3), rad/s (NaN without the pelvis bones);
    ``pelvis`` its frame when already computed (:func:`_pelvis_frame`)."""
    from .dynamics import angular_velocity_pig

    if pelvis is None:
        pelvis = _pelvis_frame(trial)
    if pelvis is not None:
        return angular_velocity_pig(pelvis, rate)
    return np.full((trial.n_frames, 3), np.nan)
