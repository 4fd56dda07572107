"""The kinematics report: one page from one or more trials, as HTML, PDF or PNG.

:func:`kinematics_data` gathers the cycle table of several trials (events stored, detected
or from a CSV; angles from :func:`gaitangles.pipeline.compute_angles`), and
:func:`write_report` draws :func:`gaitangles.plotting.plot_kinematics` and writes it,
atomically. The HTML is a single self-contained file: the page is embedded as an inline
SVG (text as paths, no fonts, scripts or links), so it opens offline in any browser.
"""

from __future__ import annotations

import datetime as _dt
import html
import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import __version__
from .cycles import concat_tables, cycle_table, gait_cycles, summary_table
from .errors import UnsupportedFormatError
from .events import check_events, gait_events
from .io import read_trial
from .io.writers import atomic_path
from .pipeline import Definition, compute_angles
from .trial import Trial, display_text

__all__ = ["REPORT_SUFFIXES", "TrialCycles", "kinematics_data", "write_report"]

REPORT_SUFFIXES = (".html", ".pdf", ".png")


class TrialCycles:
    """What the report knows of one trial: its name, event source and cycle table.

    ``params`` holds its spatiotemporal parameters when they were asked for
    (:func:`gaitangles.gait_params.gait_parameters` with ``all_cycles=True``), else None;
    ``subject`` the subject's name (SUBJECTS:NAMES, else the label prefix) when known.
    """

    def __init__(self, name: str, source: str, table: dict[str, NDArray[np.generic]],
                 params: Mapping[str, Any] | None = None, subject: str | None = None):
        self.name = name
        self.source = source
        self.table = table
        self.params = params
        self.subject = subject

    def counts(self) -> dict[str, int]:
        side = np.asarray(self.table["side"]).astype(str)
        cyc = np.asarray(self.table["cycle"])
        return {s: len(set(cyc[side == s].tolist())) for s in "LR"}

    def gappy(self) -> list[str]:
        t = self.table
        flags = zip(t["side"], t["cycle"], t["gaps"], strict=True)
        return sorted({f"{s}{c}" for s, c, g in flags if g})


def kinematics_data(
    trials: Sequence[Trial | str | os.PathLike[str]],
    *,
    definition: Definition = "seed",
    detect_events: bool = False,
    events_files: Sequence[str | os.PathLike[str] | None] | None = None,
    angles: Sequence[Mapping[str, NDArray[np.float64]] | None] | None = None,
    prepare: Any = None,
    model: Mapping[str, Any] | None = None,
    skip_without_cycles: bool = False,
    gait_params: bool = False,
    found_events: Sequence[tuple[Sequence[Any], str] | None] | None = None,
    kinetics: bool = False,
    plates: Any = None,
    body_mass: float | None = None,
) -> list[TrialCycles]:
    """Cycle tables of several trials.

    Parameters
    ----------
    trials : sequence of Trial or path
    definition : str
        A registered definition, passed to :func:`~gaitangles.pipeline.compute_angles`;
        ``"nexus"`` adds the pelvis and foot progression rows.
    detect_events : bool
        Detect events from the markers instead of using the stored ones.
    events_files : sequence of path or None, optional
        One events CSV per trial (``None`` = stored / detected).
    angles : sequence of mapping or None, optional
        Angles to use instead of computing them (e.g. Vicon's stored ``trial.outputs``).
    prepare : callable, optional
        ``prepare(trial) -> trial`` applied before the angles.
    model : mapping, optional
        The keywords of :func:`gaitangles.analysis.prepare` (``model``, ``static``,
        ``subject``, ``subject_file``, ``vsk``, ``mp``): the model step of
        :func:`gaitangles.analyse`, run on each trial before its angles.
    skip_without_cycles : bool
        Leave out, with a warning, a trial that has no complete gait cycle (a static among
        walks) instead of failing; it still fails when no trial has one.
    gait_params : bool
        Also compute each trial's spatiotemporal parameters (every complete cycle, support
        times in the unit of the first trial's ANALYSIS group, else s); a trial where they
        cannot be computed gets None, with a warning.
    found_events : sequence of (events, source) or None, optional
        One per trial: the events already found (:func:`gaitangles.events.gait_events`'s
        result), used instead of ``detect_events`` / ``events_files`` (None = find them).
    kinetics : bool
        Add the cycle-normalised kinetic columns
        (:func:`gaitangles.cycles.add_kinetic_columns`). A trial without force plates, or
        a side without a valid contact, is left out of them with a warning.
    plates : str or mapping, optional
        The plate assignment of every trial (:func:`gaitangles.kinetics.compute_kinetics`).
    body_mass : float, optional
        With ``kinetics``: the body mass in kg of every trial; default each trial's
        by :func:`gaitangles.analysis.resolve_body_mass` (its PROCESSING:Bodymass, then
        ``model``'s subject files and static).

    Returns
    -------
    list of TrialCycles

    Warns
    -----
    GapWarning
        A trial left out for having no complete cycle (``skip_without_cycles``).
    KineticsWarning
        A trial or side without kinetics (``kinetics``).

    Raises
    ------
    NoForcePlatesError
        ``kinetics`` and no trial has a valid contact on any force plate.
    """
    import warnings

    from .errors import EventError, GapWarning, NoGaitWarning

    out = []
    skipped: list[EventError] = []
    support_unit: str | None = None
    for k, item in enumerate(trials):
        # a CSV holds no force plates: read without analogs, left out of the kinetics page
        # with a warning (_add_kinetics), not refused
        trial = item if isinstance(item, Trial) else read_trial(
            item, analogs=kinetics and Path(item).suffix.lower() == ".c3d")
        ev_file = events_files[k] if events_files is not None else None
        found = found_events[k] if found_events is not None else None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            events, source = (tuple(found[0]), found[1]) if found is not None else \
                gait_events(trial, detect=detect_events, events_file=ev_file)
        no_gait = [w for w in caught if issubclass(w.category, NoGaitWarning)]
        for w in caught:
            if w not in no_gait:
                warnings.warn(w.message, stacklevel=2)
        name = str(trial.source or trial.name)
        try:
            check_events(trial, events, source)
            cycles = gait_cycles(events, name=name)
            if not cycles:
                raise EventError(f"{name}: no plausible gait cycle ({source}): every cycle "
                                 "failed the event checks")
        except EventError as exc:
            if not skip_without_cycles:
                for w in no_gait:
                    warnings.warn(w.message, stacklevel=2)
                raise
            skipped.append(exc)
            # one warning per trial: why it has no cycles (a static: no walking) or the
            # cycle check's verdict
            why = str(no_gait[0].message) if no_gait else str(exc)
            warnings.warn(GapWarning(f"left out of the report: {why}"), stacklevel=2)
            continue
        given = angles[k] if angles is not None else None
        as_read = trial
        if given is None:
            if prepare is not None:
                trial = prepare(trial)
            if model is not None:
                from .analysis import prepared_trial

                trial = prepared_trial(trial, definition, **model)
            given = compute_angles(trial, definition)
        table = cycle_table(trial, given, cycles)
        if kinetics:
            from .analysis import resolve_body_mass

            # one rule for the mass whatever the model does: the trial's own PROCESSING
            # before the subject files and the static's (resolve_body_mass)
            kg = resolve_body_mass(as_read, body_mass=body_mass, required=False,
                                   **(model or {})).kg
            _add_kinetics(table, trial, cycles, plates, kg)
        params = None
        if gait_params:
            from .errors import GaitAnglesError, GaitParameterWarning
            from .gait_params import gait_parameters, stored_support_unit

            support_unit = support_unit or stored_support_unit(trial) or "s"
            try:
                params = gait_parameters(trial, events, support_unit=support_unit,
                                         all_cycles=True)
            except GaitAnglesError as exc:
                warnings.warn(GaitParameterWarning(
                    f"no spatiotemporal parameters in the report from {trial.name}: "
                    f"{' '.join(str(exc).split())}"), stacklevel=2)
        out.append(TrialCycles(trial.name, source, table, params, subject_of(trial)))
    if not out and skipped:
        raise skipped[0]
    if kinetics and not any(has_kinetics(d.table) for d in out):
        from .kinetics import NoForcePlatesError

        names = ", ".join(d.name for d in out)
        raise NoForcePlatesError(
            f"{names}: no kinetics to report (no valid foot contact on a force plate); "
            "report without kinetics, or assign the plates by hand")
    return out


def has_kinetics(table: Mapping[str, Any]) -> bool:
    """Whether a cycle table holds any kinetic value."""
    from .registry import KINETICS

    return any(nm in table and bool(np.isfinite(np.asarray(table[nm], dtype=float)).any())
               for nm in KINETICS.cycle_columns())


def _add_kinetics(table: dict[str, Any], trial: Trial, cycles: Any, plates: Any,
                  body_mass: float | None = None) -> None:
    """The kinetic columns of one trial's cycle table; a side without a valid contact, and
    a trial without plates, are left out (NaN) with a warning."""
    import warnings

    from .cycles import add_kinetic_columns
    from .kinetics import KineticsWarning, NoContactError, NoForcePlatesError
    from .registry import KINETICS

    try:
        result = add_kinetic_columns(table, trial, cycles, plates, body_mass=body_mass)
    except (NoForcePlatesError, NoContactError) as exc:
        warnings.warn(KineticsWarning(
            f"left out of the kinetics page: {' '.join(str(exc).split())}"), stacklevel=3)
        return
    names = KINETICS.cycle_columns()
    valid = {c.side for c in result.contacts if c.side is not None}
    side = np.asarray(table["side"]).astype(str)
    for s in "LR":
        if s in valid or not (side == s).any():
            continue
        for nm in names:
            table[nm][side == s] = np.nan
        warnings.warn(KineticsWarning(
            f"{trial.name}: no valid {'left' if s == 'L' else 'right'} foot contact on a "
            "force plate: that side's curves are left out of the kinetics page"),
            stacklevel=3)
    _add_fore_aft(table, trial)


def _add_fore_aft(table: dict[str, Any], trial: Trial) -> None:
    """``ForeAftGRF``: the cycle-normalised ground reaction along the trial's progression
    direction, % body weight, + forward (anterior) - what the fore-aft panel plots.
    Nexus's ``NormalisedGRFX`` is that only walking along +-X (along +-Y it is its
    negative); this is the projection the kinematics page's progression frame uses."""
    from .kinetics import progression_direction
    from .plotting import add_fore_aft

    add_fore_aft(table, progression_direction(trial))


def subject_of(trial: Trial) -> str | None:
    """The subject's name: the C3D's ``SUBJECTS:NAMES`` (Nexus's subject), else the label
    prefix (``Pat01`` of ``Pat01:LKNE``); ``None`` when the trial names no one."""
    names = trial.parameters.get("SUBJECTS", {}).get("NAMES") if trial.parameters else None
    if isinstance(names, str):
        names = [names]
    found = [str(n).strip() for n in (names or []) if str(n).strip()]
    if found:
        return ", ".join(dict.fromkeys(found))
    return trial.subject_name or None


def _notes(data: Sequence[TrialCycles], definition: str, normative: str | None) -> list[str]:
    sources = sorted({d.source for d in data})
    subjects = list(dict.fromkeys(str(d.subject) for d in data if getattr(d, "subject", None)))
    return [
        *([f"Subject: {', '.join(subjects)}"] if subjects else []),
        f"Events: {'; '.join(sources)}",
        f"Angles: gaitangles {__version__}, definition '{definition}'",
        "Cycle: foot strike to next foot strike of the same side, 101 points",
        f"Normative band: {normative}" if normative else "Normative band: none",
        f"Generated {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC",
    ]


def write_report(
    data: Sequence[TrialCycles] | Sequence[Trial | str | os.PathLike[str]],
    output: str | os.PathLike[str],
    *,
    normative: str | os.PathLike[str] | Mapping[str, tuple[NDArray[np.float64], ...]]
    | None = None,
    definition: Definition = "seed",
    detect_events: bool = False,
    events_files: Sequence[str | os.PathLike[str] | None] | None = None,
    title: str = "Lower-limb kinematics (Plug-in Gait)",
    dpi: int = 150,
    spatiotemporal: bool = True,
    kinetics: bool = False,
) -> Path:
    """Write the kinematics page of one or more trials.

    Parameters
    ----------
    data : sequence of TrialCycles, Trial or path
        Trials (read and cut into cycles with :func:`kinematics_data`) or their result.
    output : path-like
        ``.html`` (one self-contained file), ``.pdf`` or ``.png``; written atomically.
    normative : path-like or mapping, optional
        A normative CSV (:func:`gaitangles.plotting.read_normative`) or its result.
    definition, detect_events, events_files
        See :func:`kinematics_data`.
    title : str
    dpi : int
        Resolution of the PNG.
    spatiotemporal : bool
        Show the spatiotemporal table (left, right and, from the normative file's sidecar,
        normative mean +- SD) and the Movement Analysis Profile (GVS per variable and
        side, GPS, GDI*: when the normative set holds the nine GPS variables and the
        definition is nexus) in a band under the angles. Needs the trials' parameters
        (computed here when ``data`` are trials; ``TrialCycles.params`` otherwise).
    kinetics : bool
        Add the kinetics page (:func:`gaitangles.plotting.plot_kinetics`): the PDF's
        second page, a second section of the HTML, and a second PNG,
        :func:`kinetics_png_path` beside the first. Needs the kinetic columns in the
        tables (computed here when ``data`` are trials).

    Returns
    -------
    Path
        The file written.
    """
    from ._optional import require

    require("matplotlib", "drawing a report")
    from .plotting import plot_kinematics, read_normative

    out = Path(output)
    suffix = out.suffix.lower()
    if suffix not in REPORT_SUFFIXES:
        raise UnsupportedFormatError(
            f"{out}: unsupported report type '{out.suffix}'; use .html, .pdf or .png"
        )
    if data and not isinstance(data[0], TrialCycles):
        data = kinematics_data(data, definition=definition,  # type: ignore[arg-type]
                               detect_events=detect_events, events_files=events_files,
                               gait_params=spatiotemporal, kinetics=kinetics)
    items: list[TrialCycles] = list(data)  # type: ignore[arg-type]
    norm_name = None
    meta: dict[str, Any] = {}
    if normative is not None and not isinstance(normative, Mapping):
        from .scores import read_normative_meta

        norm_name = display_text(Path(normative).name)
        meta = read_normative_meta(normative)
        normative = read_normative(normative)
    elif normative is not None:
        norm_name = "given"
    table = concat_tables([d.table for d in items])
    st_rows = spatiotemporal_rows(items, meta.get("gait_params")) if spatiotemporal else None
    # the MAP scores the cycles the spatiotemporal table uses (all events, in order)
    scored = concat_tables([_complete(d) for d in items]) if spatiotemporal else table
    scores = _scores(scored, normative, meta) if spatiotemporal else None  # type: ignore[arg-type]
    band = bool(st_rows) or scores is not None
    # without scores, the MAP panel says what is missing
    shown = scores if scores is not None or not band else \
        _map_missing(table, normative)  # type: ignore[arg-type]
    fig = plot_kinematics(table, normative=normative, title=title,  # type: ignore[arg-type]
                          notes=_notes(items, definition, norm_name),
                          spatiotemporal=st_rows if band else None, scores=shown)
    meta_title = f"{title}: {', '.join(d.name for d in items)}"
    kfig = None
    if kinetics:
        from .plotting import plot_kinetics

        if not has_kinetics(table):
            from .kinetics import NoForcePlatesError

            raise NoForcePlatesError(
                f"{', '.join(d.name for d in items)}: no kinetics to report (no valid foot "
                "contact on a force plate); report without kinetics")
        kfig = plot_kinetics(table, notes=[
            *_notes(items, definition, None)[:-2],
            "Stance values: the cycles whose stance is on a force plate"])
    if kfig is not None and suffix == ".png":
        with atomic_path(kinetics_png_path(out)) as tmp:
            kfig.savefig(tmp, format="png", dpi=dpi, metadata={
                "Title": f"Lower-limb kinetics: {', '.join(d.name for d in items)}",
                "Software": f"gaitangles {__version__}"})
    with atomic_path(out) as tmp:
        if suffix == ".png":
            fig.savefig(tmp, format="png", dpi=dpi,
                        metadata={"Title": meta_title, "Software": f"gaitangles {__version__}"})
        elif suffix == ".pdf":
            from matplotlib.backends.backend_pdf import PdfPages

            with PdfPages(tmp, metadata={"Title": meta_title,
                                         "Creator": f"gaitangles {__version__}"}) as pdf:
                pdf.savefig(fig)
                if kfig is not None:
                    pdf.savefig(kfig)
        else:
            tmp.write_text(_html(fig, items, table, meta_title, norm_name, definition,
                                 st_rows, scores, kfig), encoding="utf-8")
    return out


def kinetics_png_path(output: str | os.PathLike[str]) -> Path:
    """Where a PNG report's kinetics page goes: ``<stem>_kinetics.png`` beside it."""
    out = Path(output)
    return out.with_name(f"{out.stem}_kinetics{out.suffix}")


_DECIMALS = {"steps/min": 1, "m/s": 2, "s": 2, "%": 1, "m": 3}


def _pm(mean: float | None, sd: float | None, unit: str) -> str:
    if mean is None or not np.isfinite(mean):
        return "\u2013"
    d = _DECIMALS.get(unit, 2)
    if sd is None or not np.isfinite(sd):
        return f"{mean:.{d}f}"
    return f"{mean:.{d}f} \u00b1 {sd:.{d}f}"


def spatiotemporal_rows(
    items: Sequence[TrialCycles], normative: Sequence[Mapping[str, Any]] | None = None
) -> list[tuple[str, str, str, str, str]]:
    """The report's spatiotemporal table: mean +- SD over every cycle of every trial.

    Parameters
    ----------
    items : sequence of TrialCycles
        Their ``params`` (trials without are skipped).
    normative : sequence of mapping, optional
        The ``gait_params`` entries of a normative sidecar (``parameter``, ``unit``,
        ``mean``, ``sd``), matched on parameter and unit.

    Returns
    -------
    list of (parameter, unit, left, right, normative)
        Formatted strings; empty when no trial has parameters.
    """
    from .gait_params import PARAMETERS, parameters_summary

    pooled: dict[str, list[Any]] = {"Left": [], "Right": []}
    for d in items:
        for side, cycles in (d.params or {}).items():
            pooled[side] += list(cycles)
    if not pooled["Left"] and not pooled["Right"]:
        return []
    summ = {side: parameters_summary(c) for side, c in pooled.items()}
    norm = {(e.get("parameter"), e.get("unit")): e for e in (normative or [])}
    rows = []
    for name, _ in PARAMETERS:
        unit = next((summ[s][name]["unit"] for s in summ if name in summ[s]), "")
        cells = []
        for side in ("Left", "Right"):
            e = summ[side].get(name)
            cells.append(_pm(e["mean"], e["sd"], unit) if e else "\u2013")
        n = norm.get((name, unit))
        cells.append(_pm(n.get("mean"), n.get("sd"), unit) if n else "")
        rows.append((name, unit, cells[0], cells[1], cells[2]))
    return rows


def _scores(table: Mapping[str, Any],
            normative: Mapping[str, tuple[NDArray[np.float64], ...]] | None,
            meta: Mapping[str, Any]) -> Any:
    """The gait scores of the report's cycles, or None when they cannot be computed."""
    from .scores import GPS_VARIABLES, gait_scores

    if normative is None or not all(v in normative for v in GPS_VARIABLES) or \
            not all(v in table for v in GPS_VARIABLES):
        return None
    c = meta.get("gdi_constants") or {}
    gdi = (float(c["A"]), float(c["B"])) if c.get("A") is not None and c.get("B") else None
    scores = gait_scores(table, normative, gdi=gdi)
    return scores if any(scores.n_cycles.values()) else None


def _complete(item: TrialCycles) -> dict[str, NDArray[np.generic]]:
    """The rows of a trial's cycles that have spatiotemporal parameters (all of them when
    the parameters are unknown)."""
    from .scores import select_cycles

    if item.params is None:
        return dict(item.table)
    keep = [(side[0], c.cycle) for side, cycles in item.params.items() for c in cycles]
    return select_cycles(item.table, keep)


def _map_missing(table: Mapping[str, Any],
                 normative: Mapping[str, tuple[NDArray[np.float64], ...]] | None) -> str:
    """What the MAP lacks, in the library's words (no options: the caller may be any)."""
    from .scores import GPS_VARIABLES

    need = []
    if not all(v in table for v in GPS_VARIABLES):
        need.append("the pelvis and foot progression angles (the nexus definition)")
    if normative is None:
        need.append("a normative set")
    else:
        lack = [v for v in GPS_VARIABLES if v not in normative]
        if lack:
            need.append(f"a normative set with the nine GPS variables (this one lacks "
                        f"{', '.join(lack)})")
    return " and ".join(need) or "a cycle with all nine GPS variables"


def _svg(fig: Any) -> str:
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "path", "svg.hashsalt": "gaitangles"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    start = text.index("<svg")
    return text[start:]


def _html_extras(st_rows: Sequence[Sequence[str]] | None, scores: Any) -> str:
    """The spatiotemporal table and the scores as HTML tables (also drawn on the page)."""
    out = []
    if st_rows:
        norm = any(r[4] for r in st_rows)
        head = "<tr><th>parameter</th><th>left</th><th>right</th>" + \
            ("<th>normative</th>" if norm else "") + "</tr>"
        body = "".join(
            f"<tr><td>{html.escape(r[0])} ({html.escape(r[1])})</td>"
            f"<td class=L>{html.escape(r[2])}</td><td class=R>{html.escape(r[3])}</td>"
            + (f"<td>{html.escape(r[4])}</td>" if norm else "") + "</tr>" for r in st_rows)
        out.append(f"<table class=st>{head}{body}</table>")
    if scores is not None:
        from .plotting import MAP_LABELS

        head = "<tr><th>score (deg)</th><th>left</th><th>right</th></tr>"
        rows = []
        for v, label in MAP_LABELS.items():
            cells = [scores.gvs.get(s, {}).get(v) for s in ("Left", "Right")]
            rows.append(f"<tr><td>GVS {html.escape(label)}</td>" + "".join(
                f"<td class={c}>{_fmt(x) if x is not None else '&ndash;'}</td>"
                for c, x in zip("LR", cells, strict=True)) + "</tr>")
        for name, d in (("GPS", scores.gps), ("GDI*", scores.gdi)):
            rows.append(f"<tr><td>{name}</td>" + "".join(
                f"<td class={c}>{_fmt(d[s]) if d.get(s) is not None else '&ndash;'}</td>"
                for c, s in (("L", "Left"), ("R", "Right"))) + "</tr>")
        overall = scores.gps.get("Overall")
        rows.append(f"<tr><td>GPS overall</td><td colspan=2>"
                    f"{_fmt(overall) if overall is not None else '&ndash;'}</td></tr>")
        out.append(f"<table class=scores>{head}{''.join(rows)}</table>")
    return "\n".join(out)


def _fmt(x: float) -> str:
    return f"{x:.1f}" if np.isfinite(x) else "&ndash;"


def _html(fig: Any, items: Sequence[TrialCycles], table: Mapping[str, Any], title: str,
          norm_name: str | None, definition: str,
          st_rows: Sequence[Sequence[str]] | None = None, scores: Any = None,
          kfig: Any = None) -> str:
    summ = summary_table(table)
    side = np.asarray(summ["side"]).astype(str)
    rows = []
    for d in items:
        c = d.counts()
        fo = {}
        for s in "LR":
            t = d.table
            sel = np.asarray(t["side"]).astype(str) == s
            vals = np.unique(np.asarray(t["foot_off"], dtype=float)[sel])
            vals = vals[np.isfinite(vals)]
            fo[s] = float(vals.mean()) if vals.size else float("nan")
        gaps = ", ".join(d.gappy()) or "none"
        rows.append(
            f"<tr><td>{html.escape(d.name)}</td><td>{html.escape(d.source)}</td>"
            f"<td class=L>{c['L']}</td><td class=R>{c['R']}</td>"
            f"<td class=L>{_fmt(fo['L'])}</td><td class=R>{_fmt(fo['R'])}</td>"
            f"<td>{html.escape(gaps)}</td></tr>"
        )
    tot = {s: int(np.asarray(summ["n_cycles"])[side == s][0]) if (side == s).any() else 0
           for s in "LR"}
    fom = {s: float(np.asarray(summ["foot_off_mean"], dtype=float)[side == s][0])
           if (side == s).any() else float("nan") for s in "LR"}
    fos = {s: float(np.asarray(summ["foot_off_sd"], dtype=float)[side == s][0])
           if (side == s).any() else float("nan") for s in "LR"}
    svg = _svg(fig)
    kin = "" if kfig is None else f"""
<h2 id="kinetics">Lower-limb kinetics (Plug-in Gait)</h2>
<div class="page kinetics">
{_svg(kfig)}
</div>
<div class="notes">
<p>Internal joint moments in N.mm/kg and powers in W/kg (generation +), the ground reaction
in % body weight along the walking direction (vertical up +, fore-aft anterior +); mean
&plusmn; 1 SD over the cycles that have a value; a side without a valid force-plate contact
is left out.</p>
</div>"""
    subjects = list(dict.fromkeys(d.subject for d in items if getattr(d, "subject", None)))
    subj = (f"\n&middot; subject: <b>{html.escape(', '.join(map(str, subjects)))}</b>"
            if subjects else "")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="gaitangles {__version__}">
<title>{html.escape(title)}</title>
<style>
body {{ font-family: "DejaVu Sans", Arial, Helvetica, sans-serif; color: #222;
       margin: 24px auto; max-width: 1120px; padding: 0 16px; }}
h1 {{ font-size: 20px; margin: 0 0 4px 0; }}
h2 {{ font-size: 17px; margin: 24px 0 4px 0; page-break-before: always; }}
p.meta {{ color: #555; font-size: 13px; margin: 0 0 12px 0; }}
table {{ border-collapse: collapse; font-size: 13px; margin: 8px 0 16px 0; }}
th, td {{ border: 1px solid #ccc; padding: 3px 8px; text-align: left; }}
th {{ background: #f2f2f2; }}
td.L {{ color: #b2161a; font-weight: bold; text-align: right; }}
td.R {{ color: #137a35; font-weight: bold; text-align: right; }}
.page svg {{ width: 100%; height: auto; display: block; }}
.notes {{ font-size: 12px; color: #444; }}
@media print {{ body {{ margin: 0; max-width: none; }} }}
</style>
</head>
<body>
<h1>{html.escape(title)}</h1>
<p class="meta">gaitangles {__version__} &middot; definition '{html.escape(definition)}'
&middot; left <b style="color:#b2161a">red</b>, right <b style="color:#137a35">green</b>
(Vicon's colours) &middot; normative band: {html.escape(norm_name or 'none')}{subj}</p>
<table>
<tr><th>trial</th><th>events</th><th>left cycles</th><th>right cycles</th>
<th>left foot off (%)</th><th>right foot off (%)</th><th>cycles with gaps</th></tr>
{''.join(rows)}
<tr><th colspan=2>all trials</th><td class=L>{tot['L']}</td><td class=R>{tot['R']}</td>
<td class=L>{_fmt(fom['L'])} &plusmn; {_fmt(fos['L'])}</td>
<td class=R>{_fmt(fom['R'])} &plusmn; {_fmt(fos['R'])}</td><td></td></tr>
</table>
{_html_extras(st_rows, scores)}
<div class="page">
{svg}
</div>
<div class="notes">
<p>Each curve is the mean over all cycles of all trials listed, the band &plusmn; 1 SD
(sample SD); the vertical line marks the mean foot off of that side. A cycle runs from a foot
strike to the next foot strike of the same side, time-normalised to 101 points by linear
interpolation on the frame times. Angles are in degrees; the word on each axis with "+" is
the positive direction (e.g. Flex +, Add +, Int +, Dors +), Vicon's Plug-in Gait
conventions.</p>
</div>{kin}
</body>
</html>
"""
