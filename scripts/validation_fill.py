"""Generate docs/validation-fill.md: gap filling and filtering checked on real trials.

Gaps of 5, 10, 20 and 40 frames are cut into the complete physical-marker trajectories of
real 100 Hz walking trials of ../shared/data (one marker and one gap at a time, every 37
frames), filled by each method, and compared with the samples cut out. The effect on the
30 Nexus angles (10 outputs x 3) is the difference between the Plug-in Gait model run on
the filled trial and on the complete one, over the gap frames. The filters are compared
with Vicon's processed markers of c3d.org sample03 (gait-raw.c3d -> gait-pig.c3d).

    python scripts/validation_fill.py [--shared ../shared/data] [--out docs/validation-fill.md]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "src"))

from gaitangles.io import read_trial  # noqa: E402
from gaitangles.preprocess.fill import fill_markers, rigid_donors  # noqa: E402
from gaitangles.preprocess.filters import FilterSpec, filter_markers  # noqa: E402

TRIALS = (
    "gaitalytics/test_small.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
    "biomechZoo/HC030A/Straight/HC030A05.c3d",
    "biomechZoo/HC039A/Straight/HC039A17.c3d",
)
GROUPS = {
    "pelvis": ("LASI", "RASI", "LPSI", "RPSI", "SACR"),
    "thigh": ("LTHI", "LKNE", "RTHI", "RKNE"),
    "shank": ("LTIB", "LANK", "RTIB", "RANK"),
    "foot": ("LHEE", "LTOE", "RHEE", "RTOE"),
    "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
}
LENGTHS = (5, 10, 20, 40)
METHODS = ("spline", "pattern", "rigid", "auto")
STEP = 37
MARGIN = 30


def cuts(n_frames: int, length: int, step: int = STEP) -> range:
    """Start indices of the gaps cut into a trial of ``n_frames``."""
    return range(MARGIN, n_frames - MARGIN - length, step)


def gap_errors(
    markers: dict[str, np.ndarray], rate: float, label: str, length: int, method: str,
    step: int = STEP,
) -> Iterator[tuple[float, bool]]:
    """RMS 3D error (mm) of each gap of ``length`` cut into ``label`` and filled, with
    whether a rigid donor set existed for it."""
    x = markers[label]
    valid = {k: np.all(np.isfinite(v), axis=1) for k, v in markers.items()}
    for s in cuts(len(x), length, step):
        if not valid[label][s - 1 : s + length + 1].all():
            continue
        cut = dict(markers)
        y = x.copy()
        y[s : s + length] = np.nan
        cut[label] = y
        vcut = dict(valid)
        vcut[label] = np.all(np.isfinite(y), axis=1)
        rigid_ok = not rigid_donors(cut, vcut, label, s, s + length)[1]
        out, rep = fill_markers(cut, rate=rate, max_gap=max(LENGTHS), method=method,
                                labels=[label], warn=False)
        if not rep[0].filled:
            continue
        e = out[label][s : s + length] - x[s : s + length]
        yield float(np.sqrt(np.mean(np.sum(e**2, axis=1)))), rigid_ok


def marker_table(
    shared: Path, per_trial: dict[tuple[str, str, int], list[float]] | None = None,
) -> dict[tuple[str, str, int], list[tuple[float, bool]]]:
    """{(method, group, length): [(rms mm, rigid set exists), ...]} over the trials;
    ``per_trial`` (when given) gets {(trial, method, length): [rms mm]} of the gaps with a
    rigid donor set."""
    table: dict[tuple[str, str, int], list[tuple[float, bool]]] = {}
    for rel in TRIALS:
        p = shared / rel
        if not p.exists():
            continue
        t = read_trial(p)
        m = {k: np.asarray(v) for k, v in t.markers.items()}
        for group, labels in GROUPS.items():
            for lab in labels:
                if lab not in m:
                    continue
                for length in LENGTHS:
                    for method in METHODS:
                        errs = list(gap_errors(m, t.rate, lab, length, method))
                        table.setdefault((method, group, length), []).extend(errs)
                        if per_trial is not None:
                            per_trial.setdefault((rel, method, length), []).extend(
                                e for e, ok in errs if ok)
    return table


def _fill_function(how: str, lab: str, donors: tuple[str, ...]):  # type: ignore[no-untyped-def]
    """``fill(markers, valid, start, stop)`` of one method, for ``leave_out_mse``."""
    from gaitangles.preprocess import fill as F

    def fn(mm, vv, a, b):  # type: ignore[no-untyped-def]
        if how == "rigid":
            return F.rigid_fill(mm, lab, donors, a, b)
        if how == "pattern":
            return F.pattern_fill(mm[lab], mm[donors[0]], a, b)
        return F.spline_fill(mm[lab], vv[lab], a, b)

    return fn


def leave_out_quality(shared: Path, length: int = 20) -> dict[str, tuple[float, int]]:
    """How well the leave-out error (the same fill on gaps cut next to the gap) predicts
    a fill's true error: {method: (correlation of the logs, gaps)}: spline and pattern on
    the thigh, shank and foot markers, rigid on the pelvis and head."""
    from gaitangles.preprocess import fill as F

    pairs: dict[str, list[tuple[float, float]]] = {}
    for rel in TRIALS:
        p = shared / rel
        if not p.exists():
            continue
        t = read_trial(p)
        m = {k: np.asarray(v) for k, v in t.markers.items()}
        valid = {k: np.all(np.isfinite(v), axis=1) for k, v in m.items()}
        for group, labels in GROUPS.items():
            methods = ("rigid",) if group in ("pelvis", "head") else ("spline", "pattern")
            for lab in labels:
                if lab not in m:
                    continue
                for s in cuts(t.n_frames, length):
                    if not valid[lab][s - 1 : s + length + 1].all():
                        continue
                    cut = dict(m)
                    y = m[lab].copy()
                    y[s : s + length] = np.nan
                    cut[lab] = y
                    vc = dict(valid)
                    vc[lab] = np.all(np.isfinite(y), axis=1)
                    for how in methods:
                        if how == "rigid":
                            donors, why = F.rigid_donors(cut, vc, lab, s, s + length)
                            if why:
                                continue
                        elif how == "pattern":
                            donor, _ = F.pattern_donor(cut, vc, lab, s, s + length)
                            if donor is None:
                                continue
                            donors = (donor,)
                        else:
                            donors = ()
                        fn = _fill_function(how, lab, donors)
                        est = F.leave_out_mse(cut, vc, lab, s, s + length, donors, fn)
                        got = fn(cut, vc, s, s + length)
                        if isinstance(got, str) or not np.isfinite(est):
                            continue
                        err = float(np.mean(np.sum((got - m[lab][s : s + length]) ** 2,
                                                   axis=1)))
                        pairs.setdefault(how, []).append((err, est))
    out = {}
    for how, v in pairs.items():
        a = np.log(np.maximum(np.asarray(v), 1e-12))
        out[how] = (float(np.corrcoef(a[:, 0], a[:, 1])[0, 1]), len(v))
    return out


def _model(trial):  # type: ignore[no-untyped-def]
    from gaitangles.pipeline import compute_angles
    from gaitangles.plugin_gait import apply_model, calibrate_with_sources

    subject = calibrate_with_sources(dynamic=trial)
    return compute_angles(apply_model(trial, subject), "nexus")


def angle_effect(
    shared: Path, length: int, step: int = STEP, trials: tuple[str, ...] = TRIALS,
    rigid_only: bool = False,
) -> tuple[float, float, int]:
    """Auto fill's effect on the 30 Nexus angles over the gap frames of ``length``-frame
    gaps: (RMS deg, max deg, number of gaps), gaps only where a rigid set or spline applies."""
    sq: list[np.ndarray] = []
    worst = 0.0
    count = 0
    for rel in trials:
        p = shared / rel
        if not p.exists():
            continue
        t = read_trial(p)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                ref = _model(t)
            except Exception:  # noqa: BLE001 - a trial the model cannot run is skipped
                continue
            m = {k: np.asarray(v) for k, v in t.markers.items()}
            for group in ("pelvis", "thigh", "shank", "foot"):
                for lab in GROUPS[group]:
                    if lab not in m:
                        continue
                    for s in cuts(t.n_frames, length, step):
                        cut = dict(m)
                        y = m[lab].copy()
                        y[s : s + length] = np.nan
                        cut[lab] = y
                        if rigid_only:
                            vcut = {k: np.all(np.isfinite(v), axis=1) for k, v in cut.items()}
                            if rigid_donors(cut, vcut, lab, s, s + length)[1]:
                                continue
                        filled, rep = fill_markers(cut, rate=t.rate, max_gap=length,
                                                   labels=[lab], warn=False)
                        if not rep[0].filled:
                            continue
                        ang = _model(t.with_changes(markers=filled))
                        d = np.concatenate(
                            [ang[k][s : s + length] - ref[k][s : s + length] for k in ref],
                            axis=1,
                        )
                        d = d[np.all(np.isfinite(d), axis=1)]
                        if d.size:
                            sq.append(d.ravel() ** 2)
                            worst = max(worst, float(np.abs(d).max()))
                            count += 1
    rms = float(np.sqrt(np.mean(np.concatenate(sq)))) if sq else float("nan")
    return rms, worst, count


SAMPLE03_MARKERS = ("LASI", "RASI", "SACR", "LTHI", "RTHI", "LKNE", "RKNE", "LTIB", "RTIB",
                    "LANK", "RANK", "LTOE", "RTOE")


def sample03(shared: Path, spec: FilterSpec | None) -> tuple[float, float]:
    """RMS and max 3D distance (mm) of gait-raw's markers (filtered by ``spec``) to
    gait-pig's, over the samples both hold."""
    raw = read_trial(shared / "c3d.org/sample03/gait-raw.c3d")
    pig = read_trial(shared / "c3d.org/sample03/gait-pig.c3d")
    m = raw.markers if spec is None else filter_markers(
        raw.markers, spec, rate=raw.rate, labels=SAMPLE03_MARKERS)
    d = np.concatenate([np.linalg.norm(m[k] - pig.markers[k], axis=1)
                        for k in SAMPLE03_MARKERS])
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d**2))), float(d.max())


def _rms(vals: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(vals)))) if vals else float("nan")


def render(shared: Path) -> str:
    per_trial: dict[tuple[str, str, int], list[float]] = {}
    table = marker_table(shared, per_trial)
    out = [
        "# Validation: gap filling and filtering",
        "",
        "Generated by `python scripts/validation_fill.py` from the real trials of "
        "../shared/data; do not edit by hand. Method and choices: docs/preprocess.md.",
        "",
        "Trials (100 Hz walking, complete physical-marker trajectories): "
        + ", ".join(f"`{t}`" for t in TRIALS) + ".",
        f"One gap at a time is cut into one marker, every {STEP} frames from frame "
        f"{MARGIN}, filled, and compared with the samples cut out.",
        "",
        "## RMS 3D error of the filled samples (mm), per method, marker group and gap length",
        "",
        "Each cell: RMS over the gaps filled (number of gaps filled). `rigid` fills only "
        "where three other markers of the cluster are valid (pelvis with LPSI/RPSI, head).",
        "",
        "| method | group | " + " | ".join(f"{n} frames" for n in LENGTHS) + " |",
        "|---|---|" + "---|" * len(LENGTHS),
    ]
    for method in METHODS:
        for group in GROUPS:
            cells = []
            for n in LENGTHS:
                vals = [e for e, _ in table.get((method, group, n), [])]
                cells.append(f"{_rms(vals):.3f} ({len(vals)})" if vals else "-")
            out.append(f"| {method} | {group} | " + " | ".join(cells) + " |")
    out += [
        "",
        "## Acceptance",
        "",
        "| check | bound | measured | met |",
        "|---|---|---|---|",
    ]
    spline5 = [e for g in ("pelvis", "thigh", "shank", "foot")
               for e, _ in table.get(("spline", g, 5), [])]
    r = _rms(spline5)
    out.append(f"| spline, 5-frame gaps, lower-body markers (RMS) | 0.2 mm | {r:.3f} mm | "
               f"{'yes' if r <= 0.2 else 'no'} |")
    for n in (5, 10, 20):
        vals = [e for g in GROUPS for e, ok in table.get(("auto", g, n), []) if ok]
        r = _rms(vals)
        out.append(f"| auto, {n}-frame gaps with a rigid donor set (RMS, {len(vals)} gaps) "
                   f"| 1 mm | {r:.3f} mm | {'yes' if r <= 1.0 else 'no'} |")
    for n in (5, 10, 20):
        rms, worst, count = angle_effect(shared, n, rigid_only=True)
        out.append(f"| auto, {n}-frame gaps with a rigid donor set (pelvis): 30 Nexus angles "
                   f"over the gap frames (RMS; max {worst:.2f} deg; {count} gaps) | 0.5 deg | "
                   f"{rms:.3f} deg | {'yes' if rms <= 0.5 else 'no'} |")
    out += ["", "`auto` against `rigid` alone on the gaps with a rigid donor set, per trial "
            "(RMS mm; `auto` blends rigid and spline up to 20 frames, see docs/preprocess.md):",
            "", "| trial | " + " | ".join(f"{n} frames rigid / auto" for n in LENGTHS) + " |",
            "|---|" + "---|" * len(LENGTHS)]
    for rel in TRIALS:
        cells = []
        for n in LENGTHS:
            a, b = per_trial.get((rel, "rigid", n), []), per_trial.get((rel, "auto", n), [])
            cells.append(f"{_rms(a):.3f} / {_rms(b):.3f}" if a and b else "-")
        out.append(f"| `{rel}` | " + " | ".join(cells) + " |")
    out += ["", "For information, every lower-body marker (most have no rigid donor set in "
            "the standard marker set, so `auto` uses the spline or the pattern fill):", "",
            "| gap | 30 Nexus angles, RMS (deg) | max (deg) | gaps | markers, auto RMS (mm) "
            "| deg per mm |", "|---|---|---|---|---|---|"]
    for n in LENGTHS:
        rms, worst, count = angle_effect(shared, n)
        mk = _rms([e for g in ("pelvis", "thigh", "shank", "foot")
                   for e, _ in table.get(("auto", g, n), [])])
        out.append(f"| {n} frames | {rms:.3f} | {worst:.2f} | {count} | {mk:.3f} | "
                   f"{rms / mk:.3f} |")
    out += ["", "The ratio of the last column is the basis of the fill warning "
            "(`FILL_WARN_MM` = 3 mm: where the angles pass 0.5 deg).", "",
            "## Leave-out estimate of a fill's error",
            "",
            "The same fill run on 20-frame gaps cut into the marker's own samples just "
            "before and after the gap, against the fill's true error (correlation of the "
            "logs of the mean squared errors, over the gaps):", "",
            "| method (markers) | correlation | gaps |", "|---|---|---|"]
    for how, (r, count) in sorted(leave_out_quality(shared).items()):
        where = "pelvis, head" if how == "rigid" else "thigh, shank, foot"
        out.append(f"| {how} ({where}) | {r:.2f} | {count} |")
    out += [
        "",
        "## Filters against Vicon's processing: c3d.org sample03",
        "",
        "`gait-raw.c3d` holds the raw reconstructed markers (50 Hz, integer C3D), "
        "`gait-pig.c3d` the same markers after Vicon's processing (VCM era); RMS and max "
        "3D distance over the samples both hold, 13 lower-body markers.",
        "",
        "| filter | RMS (mm) | max (mm) |",
        "|---|---|---|",
    ]
    specs: list[FilterSpec | None] = [None]
    specs += [FilterSpec("woltring", v) for v in (5, 20, 40, 50, 60, 100, 200)]
    specs += [FilterSpec("butterworth", v) for v in (4, 6, 8, 10)]
    for spec in specs:
        rms, worst = sample03(shared, spec)
        out.append(f"| {spec or 'none (raw)'} | {rms:.3f} | {worst:.2f} |")
    out.append("")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--shared", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "validation-fill.md")
    args = ap.parse_args()
    text = render(args.shared)
    args.out.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
