"""The standard kinematics page: joint angles over the normalised gait cycle.

Rows: pelvis (when computed), hip, knee, ankle, foot progression (when computed); columns:
sagittal, frontal, transverse. Left side in red and right in green (Vicon's colours), mean
+- 1 SD over all cycles of all trials, a vertical line at each side's mean foot off, an
optional grey normative band. matplotlib is imported only inside these functions, and no
pyplot state is used: the figure is a plain :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import registry
from .cycles import N_POINTS, summary_table
from .errors import InvalidFileError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["SIDE_COLOURS", "PANELS", "KINETIC_PANELS", "FORE_AFT_GRF", "add_fore_aft",
           "plot_kinematics", "plot_kinetics", "cycles_on_plate",
           "read_normative", "page_rows", "plot_map", "draw_spatiotemporal", "MAP_LABELS"]

#: Vicon's convention: left red, right green.
SIDE_COLOURS: dict[str, str] = {"L": "#d7191c", "R": "#1a9641"}
NORMATIVE_COLOUR = "#9e9e9e"

#: Panel per (row, plane): column name, title, (positive, negative) direction, y range.
PANELS: dict[str, tuple[tuple[str, str, tuple[str, str], tuple[float, float]] | None, ...]] = {
    "pelvis": (
        ("PelvisTilt", "Pelvic Tilt", ("Ant", "Post"), (-10.0, 40.0)),
        ("PelvisObliquity", "Pelvic Obliquity", ("Up", "Down"), (-20.0, 20.0)),
        ("PelvisRotation", "Pelvic Rotation", ("Int", "Ext"), (-30.0, 30.0)),
    ),
    "hip": (
        ("HipFlexion", "Hip Flexion", ("Flex", "Ext"), (-20.0, 60.0)),
        ("HipAdduction", "Hip Adduction", ("Add", "Abd"), (-30.0, 30.0)),
        ("HipRotation", "Hip Rotation", ("Int", "Ext"), (-30.0, 30.0)),
    ),
    "knee": (
        ("KneeFlexion", "Knee Flexion", ("Flex", "Ext"), (-15.0, 75.0)),
        ("KneeAdduction", "Knee Adduction", ("Var", "Val"), (-30.0, 30.0)),
        ("KneeRotation", "Knee Rotation", ("Int", "Ext"), (-30.0, 30.0)),
    ),
    "ankle": (
        ("AnkleFlexion", "Ankle Dorsiflexion", ("Dors", "Plan"), (-30.0, 30.0)),
        ("AnkleAdduction", "Ankle Eversion", ("Ev", "Inv"), (-30.0, 30.0)),
        ("AnkleRotation", "Ankle Rotation", ("Int", "Ext"), (-30.0, 30.0)),
    ),
    "footprogress": (
        None,
        None,
        ("FootProgressRotation", "Foot Progression", ("Int", "Ext"), (-30.0, 30.0)),
    ),
}

PLANES = ("Sagittal", "Frontal", "Transverse")

#: The kinetics page (issue 12 item 5), per row: (column, title, (positive, negative), y range,
#: unit, y step). Columns of a cycle table with ``kinetics``: moments in N.mm/kg (Nexus's
#: internal moments: the signs of the sagittal and frontal words are those of the stance
#: pattern, e.g. the ankle plantarflexor moment of push-off is positive), powers in W/kg,
#: the ground reaction in % body weight: vertical (NormalisedGRFZ) and fore-aft along the
#: progression direction, + anterior (``ForeAftGRF``, added by the report from the lab GRF:
#: Nexus's NormalisedGRFX is minus the fore-aft force for a walk along +-Y).
FORE_AFT_GRF = registry.DERIVED_KINETICS.cycle_columns()[0]
KINETIC_PANELS: dict[str, tuple[tuple[Any, ...] | None, ...]] = {
    "hip": (
        ("HipMomentX", "Hip Moment", ("Ext", "Flex"), (-1000.0, 1000.0), "N.mm/kg", 500),
        ("HipMomentY", "Hip Moment", ("Abd", "Add"), (-500.0, 1000.0), "N.mm/kg", 500),
        ("HipMomentZ", "Hip Moment", ("Int", "Ext"), (-200.0, 200.0), "N.mm/kg", 100),
        ("HipPower", "Hip Power", ("Gen", "Abs"), (-2.0, 2.0), "W/kg", 1),
    ),
    "knee": (
        ("KneeMomentX", "Knee Moment", ("Ext", "Flex"), (-500.0, 1000.0), "N.mm/kg",
         500),
        ("KneeMomentY", "Knee Moment", ("Val", "Var"), (-500.0, 500.0), "N.mm/kg", 500),
        ("KneeMomentZ", "Knee Moment", ("Int", "Ext"), (-200.0, 200.0), "N.mm/kg",
         100),
        ("KneePower", "Knee Power", ("Gen", "Abs"), (-2.0, 2.0), "W/kg", 1),
    ),
    "ankle": (
        ("AnkleMomentX", "Ankle Moment", ("Plan", "Dors"), (-500.0, 1500.0),
         "N.mm/kg", 500),
        ("AnkleMomentY", "Ankle Moment", ("Inv", "Ev"), (-200.0, 200.0), "N.mm/kg",
         100),
        ("AnkleMomentZ", "Ankle Moment", ("Int", "Ext"), (-200.0, 200.0), "N.mm/kg",
         100),
        ("AnklePower", "Ankle Power", ("Gen", "Abs"), (-2.0, 4.0), "W/kg", 1),
    ),
    "grf": (
        ("NormalisedGRFZ", "Vertical GRF", ("Up", "Down"), (0.0, 120.0), "% BW", 20),
        (FORE_AFT_GRF, "Fore-aft GRF", ("Ant", "Post"), (-30.0, 30.0), "% BW", 10),
        None,
        None,
    ),
}
KINETIC_HEADS = ("Sagittal moment", "Frontal moment", "Transverse moment", "Power")


def _has(table: Mapping[str, Any], col: str) -> bool:
    return col in table and bool(np.isfinite(np.asarray(table[col], dtype=float)).any())


def page_rows(table: Mapping[str, Any],
              panels: Mapping[str, Sequence[Any]] | None = None) -> list[str]:
    """Rows the page shows for a cycle table: pelvis and foot progression only if present
    (with other ``panels``, e.g. :data:`KINETIC_PANELS`: the rows with any value)."""
    always = ("hip", "knee", "ankle") if panels is None else ()
    rows = []
    for row, entries in (PANELS if panels is None else panels).items():
        cols = [p[0] for p in entries if p is not None]
        if row in always or any(_has(table, c) for c in cols):
            rows.append(row)
    return rows


def read_normative(path: str | os.PathLike[str]) -> dict[str, tuple[NDArray[np.float64], ...]]:
    """Read a normative band CSV.

    Format: a column ``percent`` (0..100, any number of rows, increasing) and, for any of
    the angle columns of the cycle table (``HipFlexion``, ``PelvisTilt``...), a pair
    ``<Angle>_mean`` and ``<Angle>_sd`` in degrees. The summary written by
    ``gaitangles cycles --summary`` has exactly these columns and is accepted as is: if a
    ``side`` column is present, the L and R rows are pooled (mean of the means, root mean
    of the variances).

    Returns
    -------
    dict
        ``{angle: (mean, sd)}``, each shape (101,), interpolated to 0..100 %.
    """
    p = Path(path)
    raw = p.read_bytes()
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):  # Excel's "Unicode text"
        text = raw.decode("utf-16")
    else:
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:  # Excel's "CSV (Comma delimited)": the Windows code page
            text = raw.decode("cp1252", errors="replace")
    try:
        rows = list(csv.DictReader(io.StringIO(text, newline="")))
    except csv.Error as exc:  # NUL bytes: a binary file
        raise InvalidFileError(
            f"{p}: not a CSV text file ({exc}); give the normative CSV (percent, "
            "<Angle>_mean, <Angle>_sd columns); see docs/cycles.md"
        ) from None
    if not rows or "percent" not in rows[0]:
        raise InvalidFileError(
            f"{p}: a normative CSV needs a 'percent' column and <Angle>_mean/<Angle>_sd "
            "columns (e.g. HipFlexion_mean, HipFlexion_sd); see docs/cycles.md"
        )

    def col(name: str, sel: list[dict[str, str]]) -> NDArray[np.float64]:
        try:
            return np.array([float(r[name]) if r[name] not in ("", None) else np.nan
                             for r in sel])
        except ValueError as exc:
            raise InvalidFileError(f"{p}: column '{name}' is not numeric ({exc})") from None

    groups = [rows]
    if "side" in rows[0]:
        groups = [[r for r in rows if (r["side"] or "").strip().upper() == s] for s in "LR"]
        groups = [g for g in groups if g] or [rows]
    names = [k[: -len("_mean")] for k in rows[0] if k.endswith("_mean")
             and f"{k[: -len('_mean')]}_sd" in rows[0]]
    if not names:
        raise InvalidFileError(
            f"{p}: no <Angle>_mean/<Angle>_sd column pairs found (columns: "
            f"{', '.join(rows[0])}); see docs/cycles.md"
        )
    grid = np.arange(N_POINTS, dtype=np.float64)
    out: dict[str, tuple[NDArray[np.float64], ...]] = {}
    for nm in names:
        means, variances = [], []
        for g in groups:
            pct = col("percent", g)
            order = np.argsort(pct)
            means.append(np.interp(grid, pct[order], col(f"{nm}_mean", g)[order]))
            variances.append(np.interp(grid, pct[order], col(f"{nm}_sd", g)[order]) ** 2)
        out[nm] = (np.mean(means, axis=0), np.sqrt(np.mean(variances, axis=0)))
    return out


def _nice_limits(lo: float, hi: float, data: NDArray[np.float64],
                 step: float = 10.0) -> tuple[float, float]:
    finite = data[np.isfinite(data)]
    if finite.size:
        lo = min(lo, step * np.floor(finite.min() / step))
        hi = max(hi, step * np.ceil(finite.max() / step))
    return lo, hi


def plot_kinematics(
    table: Mapping[str, Any],
    *,
    normative: Mapping[str, tuple[NDArray[np.float64], ...]] | None = None,
    axes: Any = None,
    title: str | None = "Lower-limb kinematics (Plug-in Gait)",
    subtitle: str | None = None,
    notes: Sequence[str] = (),
    spatiotemporal: Sequence[Sequence[str]] | None = None,
    scores: Any = None,
    panels: Mapping[str, Sequence[Any]] | None = None,
    column_heads: Sequence[str] = PLANES,
    footer: str = "Left red, right green (Vicon's colours). "
                  "Angles in degrees; the sign shown on each axis is positive.",
    n_cycles: Mapping[str, int] | None = None,
    cycle_words: str = "",
) -> Figure:
    """Draw the standard kinematics page (or, with other ``panels``, the kinetics page).

    Parameters
    ----------
    table : mapping or DataFrame
        A cycle table (:func:`gaitangles.cycles.cycle_table`, or several trials' stacked
        with :func:`gaitangles.cycles.concat_tables`).
    normative : mapping, optional
        ``{angle: (mean, sd)}``, each shape (101,) in degrees (:func:`read_normative`).
    axes : array of Axes, shape (n_rows, 3), optional
        Draw into these (rows as :func:`page_rows` lists them); a new figure otherwise.
    title, subtitle : str, optional
        Page heading; the default subtitle lists the trials and cycle counts.
    notes : sequence of str
        Lines printed on the page (events source, angle definition...): in the empty
        panels beside foot progression when that row is shown, else in the footer.
    spatiotemporal : sequence of rows, optional
        The spatiotemporal table (:func:`draw_spatiotemporal`): with it, or with
        ``scores``, a band below the angles holds the table (left) and the MAP (right).
    scores : gaitangles.scores.Scores, optional
        Drawn as the Movement Analysis Profile (:func:`plot_map`) in that band.
    panels : mapping, optional
        Rows of panels (default :data:`PANELS`): ``{row: (panel or None, ...)}``, a panel
        ``(column, title, (positive, negative), (y_min, y_max)[, unit[, y_step]])``; the
        unit defaults to deg and the step the y range is widened by to 10.
    column_heads : sequence of str
        The words above the columns (planes).
    footer : str
        The line at the bottom right of the page (wrapped to the page's width).
    n_cycles : mapping of str to int, optional
        The legend's cycle count per side (default the summary's ``n_cycles``: every
        cycle of the side); the kinetics page counts the cycles on a plate.
    cycle_words : str
        Words after the legend's count (``" on a plate"``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ._optional import require

    require("matplotlib", "drawing a plot")
    grid = PANELS if panels is None else panels
    rows = page_rows(table, panels)
    ncols = max(len(grid[r]) for r in rows)
    in_panel = any(p is None for p in grid[rows[-1]])  # notes go into the empty panels
    summ = summary_table(table)
    sides = [s for s in ("L", "R") if (np.asarray(summ["side"]) == s).any()]
    band = 3.3 if (axes is None and (spatiotemporal or scores is not None)) else 0.0
    head = 1.65 if (not notes or in_panel) else 1.9
    if axes is None:  # a footer of two lines gets the room of its second
        fig, ax = _new_page(len(rows), ncols, head, band,
                            0.12 * (len(_footer_lines(footer)) - 1))
    else:
        ax = np.asarray(axes, dtype=object).reshape(len(rows), ncols)
        fig = ax[0, 0].figure
    drawn: set[str] = set()
    for r, row in enumerate(rows):
        for c, panel in enumerate(grid[row]):
            if panel is None:
                ax[r, c].set_axis_off()
                continue
            drawn |= _draw_panel(ax[r, c], panel, summ, sides, normative)
            if r == len(rows) - 1 or (r == len(rows) - 2 and grid[rows[-1]][c] is None):
                ax[r, c].set_xlabel("% gait cycle", fontsize=7.5, labelpad=1)
    _column_heads(ax, [grid[r] for r in rows], column_heads[:ncols])
    if axes is None:  # the page around the panels: heading, legend, notes, band, footer
        _heading(fig, title, _trials_line(table) if subtitle is None else subtitle)
        counts = {s: int(np.asarray(summ["n_cycles"])[np.asarray(summ["side"]) == s][0])
                  for s in sides}
        if n_cycles is not None:
            counts.update({s: int(n_cycles.get(s, 0)) for s in sides})
        _legend(fig, [s for s in sides if s in drawn] or sides, counts,
                normative is not None, head, cycle_words)
        if notes and in_panel:
            empty = ax[-1, [p is None for p in grid[rows[-1]]].index(True)]
            _notes_in_panel(fig, empty, notes)
        elif notes:
            _notes_in_heading(fig, notes)
        if band:
            _draw_band(fig, fig.get_figheight(), band, spatiotemporal, scores)
        _footer(fig, footer)
    return fig


#: Characters of the footer's font (6.5 pt) on one line of the page's width (measured:
#: the kinetics footer, 190 characters, overran the left edge on one line).
FOOTER_WIDTH = 150


def _footer_lines(footer: str) -> list[str]:
    import textwrap

    return textwrap.wrap(footer, FOOTER_WIDTH) or [""]


def _footer(fig: Figure, footer: str) -> None:
    """The footer at the bottom right, wrapped on words into lines that fit the page."""
    fig.text(0.985, 0.06 / fig.get_figheight(), "\n".join(_footer_lines(footer)),
             fontsize=6.5, ha="right", va="bottom", color="#555555", linespacing=1.3)


def _new_page(n_rows: int, ncols: int, head: float, band: float, foot: float = 0.0
              ) -> tuple[Figure, Any]:
    """An A4-wide figure with a grid of panels: ``head`` inches above them (heading,
    legend), ``band`` below (spatiotemporal table and MAP), ``foot`` more inches for a
    footer of several lines; returns it and the Axes."""
    from matplotlib.figure import Figure

    height = 0.75 + head + 1.95 * n_rows + band + foot
    fig = Figure(figsize=(8.27, height), dpi=100)
    gs = fig.add_gridspec(n_rows, ncols, left=0.085, right=0.985, top=1.0 - head / height,
                          bottom=(0.55 + band + foot) / height, hspace=0.55, wspace=0.33)
    ax = np.array([[fig.add_subplot(gs[r, c]) for c in range(ncols)] for r in range(n_rows)])
    return fig, ax


def _draw_panel(
    a: Any,
    panel: Sequence[Any],
    summ: Mapping[str, Any],
    sides: Sequence[str],
    normative: Mapping[str, tuple[NDArray[np.float64], ...]] | None,
) -> set[str]:
    """One panel: normative band, each side's mean +- 1 SD and mean foot off, the axes.

    Returns the sides drawn (a side whose column is all NaN, e.g. no plate contact, is
    left out).
    """
    col, name, (pos, neg), (lo, hi) = panel[:4]
    unit = panel[4] if len(panel) > 4 else "deg"
    step = float(panel[5]) if len(panel) > 5 else 10.0
    pct = np.arange(N_POINTS)
    side_col = np.asarray(summ["side"])
    a.axhline(0.0, color="#555555", lw=0.6, zorder=1)
    shown: list[NDArray[np.float64]] = []
    if normative is not None and col in normative:
        m, sd = normative[col]
        a.fill_between(pct, m - sd, m + sd, color=NORMATIVE_COLOUR, alpha=0.45, lw=0,
                       zorder=0)
        shown.append(np.concatenate((m - sd, m + sd)))
    drawn = set()
    for s in sides:
        rows_s = side_col == s
        if f"{col}_mean" not in summ:
            continue
        m = np.asarray(summ[f"{col}_mean"], dtype=float)[rows_s]
        sd = np.asarray(summ[f"{col}_sd"], dtype=float)[rows_s]
        if not np.isfinite(m).any():  # a side left out (e.g. no plate contact)
            continue
        drawn.add(s)
        sdz = np.where(np.isfinite(sd), sd, 0.0)
        colour = SIDE_COLOURS[s]
        a.fill_between(pct, m - sdz, m + sdz, color=colour, alpha=0.2, lw=0, zorder=2)
        a.plot(pct, m, color=colour, lw=1.5, zorder=3)
        fo = float(np.asarray(summ["foot_off_mean"], dtype=float)[rows_s][0])
        if np.isfinite(fo):
            a.axvline(fo, color=colour, lw=1.0, zorder=2.5)
        shown.append(np.concatenate((m - sdz, m + sdz)))
    data = np.concatenate(shown) if shown else np.zeros(0)
    a.set_ylim(*_nice_limits(lo, hi, data, step))
    a.set_xlim(0, 100)
    a.set_xticks(range(0, 101, 20))
    a.set_title(name, fontsize=8.5, fontweight="bold", pad=3)
    a.set_ylabel(f"{neg} \u2212   {unit}   {pos} +", fontsize=7, labelpad=1)
    a.tick_params(labelsize=7, length=2.5, pad=1.5)
    a.grid(True, color="#e6e6e6", lw=0.5, zorder=0)
    a.set_axisbelow(True)
    for sp in ("top", "right"):
        a.spines[sp].set_visible(False)
    return drawn


def _column_heads(ax: Any, grid_rows: Sequence[Sequence[Any]], heads: Sequence[str]) -> None:
    """Each column's plane above its first panel."""
    for c, plane in enumerate(heads):
        for r, row in enumerate(grid_rows):
            if row[c] is not None:
                ax[r, c].annotate(plane, xy=(0.5, 1.0), xycoords="axes fraction",
                                  xytext=(0, 16), textcoords="offset points", ha="center",
                                  fontsize=9, color="#333333", style="italic")
                break


def _heading(fig: Figure, title: str | None, subtitle: str | None) -> None:
    """The page's title and the line under it (the trials)."""
    height = fig.get_figheight()
    if title:
        fig.text(0.085, 1.0 - 0.28 / height, title, fontsize=13, fontweight="bold",
                 va="top")
    if subtitle:
        fig.text(0.085, 1.0 - 0.58 / height, subtitle, fontsize=7.5, va="top",
                 color="#333333", wrap=True)


def _legend(fig: Figure, sides: Sequence[str], n_cycles: Mapping[str, int],
            normative: bool, head: float, cycle_words: str = "") -> None:
    """One legend row under the heading: sides and cycle counts, SD, foot off, norms."""
    from matplotlib.legend_handler import HandlerTuple
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    side_name = {"L": "Left (red)", "R": "Right (green)"}
    handles: list[Any] = [Line2D([], [], color=SIDE_COLOURS[s], lw=2) for s in sides]
    labels = [f"{side_name[s]}, {n_cycles[s]} cycle{'s' if n_cycles[s] != 1 else ''}"
              f"{cycle_words}" for s in sides]
    handles.append(tuple(Patch(color=SIDE_COLOURS[s], alpha=0.25, lw=0) for s in sides))
    labels.append("mean \u00b1 1 SD")
    handles.append(Line2D([], [], color="#444444", lw=1))
    labels.append("vertical line: mean foot off")
    if normative:
        handles.append(Patch(color=NORMATIVE_COLOUR, alpha=0.45, lw=0))
        labels.append("normative \u00b1 1 SD")
    height = fig.get_figheight()
    fig.legend(handles, labels, handler_map={tuple: HandlerTuple(ndivide=None, pad=0)},
               loc="upper left", ncol=len(handles), fontsize=7.5,
               frameon=False, bbox_to_anchor=(0.075, 1.0 - (head - 0.65) / height),
               handlelength=1.8, columnspacing=1.4)


def _notes_in_panel(fig: Figure, empty: Any, notes: Sequence[str]) -> None:
    """The notes, one a line, in the empty panels (beside foot progression)."""
    box = empty.get_position()
    fig.text(box.x0, box.y1, "\n".join(notes), fontsize=7.5, va="top", color="#333333",
             linespacing=1.7)


def _notes_in_heading(fig: Figure, notes: Sequence[str]) -> None:
    """The notes under the legend, whole notes packed into two lines of ~150 characters."""
    lines: list[str] = []
    for note in notes:
        if lines and len(lines[-1]) + len(note) < 150:
            lines[-1] += "   ·   " + note
        else:
            lines.append(note)
    fig.text(0.085, 1.0 - 0.78 / fig.get_figheight(), "\n".join(lines[:2]), fontsize=7,
             va="top", color="#555555", linespacing=1.5)


def add_fore_aft(table: dict[str, Any], forward: Any) -> None:
    """Add :data:`FORE_AFT_GRF` to a cycle table with the kinetic columns: the ground
    reaction along ``forward`` (the trial's progression direction, (3,),
    :func:`gaitangles.kinetics.progression_direction`) in % body weight, + anterior
    (:func:`gaitangles.kinetics.fore_aft_grf` of ``GroundReactionForceX/Y/Z``)."""
    from .kinetics import fore_aft_grf

    if "GroundReactionForceX" not in table:
        return
    grf = np.stack([np.asarray(table[f"GroundReactionForce{c}"], dtype=float)
                    for c in "XYZ"], axis=-1)
    table[FORE_AFT_GRF] = fore_aft_grf(grf, np.asarray(forward, dtype=float))


def plot_kinetics(table: Mapping[str, Any], *,
                  title: str | None = "Lower-limb kinetics (Plug-in Gait)",
                  notes: Sequence[str] = (), forward: Any = None) -> Figure:
    """Draw the standard kinetics page: :func:`plot_kinematics` with :data:`KINETIC_PANELS`.

    Parameters
    ----------
    table : mapping or DataFrame
        A cycle table with the kinetic columns
        (:func:`gaitangles.cycles.add_kinetic_columns`) and :data:`FORE_AFT_GRF`
        (:func:`gaitangles.report.kinematics_data` adds it per trial).
    title : str, optional
    notes : sequence of str
        Lines printed in the empty panels beside the ground reaction.
    forward : array_like, shape (3,), optional
        The progression direction, for a table without :data:`FORE_AFT_GRF` (one trial's
        ``cycles --kinetics`` table): the fore-aft panel is computed with it. Without
        either, the fore-aft panel is empty.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if FORE_AFT_GRF not in table and forward is not None:
        table = dict(table)
        add_fore_aft(table, forward)
    return plot_kinematics(
        table, title=title, notes=notes, panels=KINETIC_PANELS, column_heads=KINETIC_HEADS,
        footer="Left red, right green (Vicon's colours). Internal moments N.mm/kg, powers "
        "W/kg, GRF % body weight (fore-aft along the walking direction); the sign shown on "
        "each axis is positive.", n_cycles=cycles_on_plate(table), cycle_words=" on a plate")


def cycles_on_plate(table: Mapping[str, Any]) -> dict[str, int]:
    """Per side, the cycles whose stance is on a force plate: the vertical ground
    reaction (``GroundReactionForceZ``) has a value on at least half of the stance's
    points (0 % to the cycle's foot off). A cycle whose plate holds only the end of the
    previous step's contact (a sample or two) does not count."""
    side = np.asarray(table["side"]).astype(str)
    if "GroundReactionForceZ" not in table:
        return {s: 0 for s in "LR"}
    grf = np.isfinite(np.asarray(table["GroundReactionForceZ"], dtype=float))
    pct = np.asarray(table["percent"], dtype=float)
    fo = np.asarray(table["foot_off"], dtype=float)
    stance = pct <= np.where(np.isfinite(fo), fo, 60.0)  # Nexus's usual 60 % without one
    trial = (np.asarray(table["trial"]).astype(str) if "trial" in table
             else np.full(side.shape, ""))
    cyc = np.asarray(table["cycle"])
    out = {}
    for s in "LR":
        n = 0
        for key in dict.fromkeys(zip(trial[side == s].tolist(), cyc[side == s].tolist(),
                                     strict=True)):
            rows = (side == s) & (trial == key[0]) & (cyc == key[1]) & stance
            n += int(rows.any() and grf[rows].mean() >= 0.5)
        out[s] = n
    return out


def _trials_line(table: Mapping[str, Any]) -> str:
    trial = np.asarray(table["trial"]).astype(str)
    side = np.asarray(table["side"]).astype(str)
    cyc = np.asarray(table["cycle"])
    parts = []
    for name in dict.fromkeys(trial.tolist()):
        sel = trial == name
        counts = {s: len(set(cyc[sel & (side == s)].tolist())) for s in "LR"}
        parts.append(f"{name} (L {counts['L']}, R {counts['R']})")
    text = "Trials: " + ", ".join(parts)
    return text if len(text) < 160 else text[:157] + "..."



#: Axis labels of the MAP, per cycle-table variable.
MAP_LABELS: dict[str, str] = {
    "PelvisTilt": "Pelvic Tilt", "PelvisObliquity": "Pelvic Obliquity",
    "PelvisRotation": "Pelvic Rotation", "HipFlexion": "Hip Flexion",
    "HipAdduction": "Hip Adduction", "HipRotation": "Hip Rotation",
    "KneeFlexion": "Knee Flexion", "AnkleFlexion": "Ankle Dorsiflexion",
    "FootProgressRotation": "Foot Progression",
}


#: How the MAP's scores are computed, printed under it.
MAP_CONVENTION = ("GVS: RMS over 51 points (0, 2, .. 100 %) per cycle; GPS: RMS of the 9 GVS; "
                  "both averaged over the side's cycles.\nOverall GPS: "
                  "sqrt((9 GPS_L\u00b2 + 6 GPS_R6\u00b2) / 15), pelvis counted once (left), "
                  "GPS_R6 the RMS of the right's 6 non-pelvic GVS.")


def _draw_band(fig: Any, height: float, band: float,
               spatiotemporal: Sequence[Sequence[str]] | None, scores: Any) -> None:
    """The band under the angle panels: spatiotemporal table (left), MAP (right)."""
    bottom = 0.6 / height
    h = (band - 0.75) / height
    tab_ax = fig.add_axes((0.025, bottom, 0.5, h))
    map_ax = fig.add_axes((0.615, bottom + 0.55 / height, 0.37, h - 0.72 / height))
    draw_spatiotemporal(tab_ax, spatiotemporal or ())
    if scores is not None and not isinstance(scores, str):
        plot_map(scores, ax=map_ax)
    else:
        # ``scores`` may be the reason the MAP is missing, in the library's words
        import textwrap

        why = scores or "the nine GPS variables in the angles and in a normative set"
        map_ax.set_axis_off()
        map_ax.text(0.5, 0.5, textwrap.fill(f"Movement Analysis Profile: needs {why}", 60),
                    ha="center", va="center", fontsize=7.5, color="#555555",
                    transform=map_ax.transAxes)


def draw_spatiotemporal(ax: Any, rows: Sequence[Sequence[str]]) -> None:
    """Draw the spatiotemporal table into ``ax`` (its frame is hidden).

    Parameters
    ----------
    ax : matplotlib Axes
    rows : sequence of (parameter, unit, left, right[, normative]) strings
        One row per parameter, values already formatted (``"1.18 ± 0.02"``); a fifth
        column is shown when any row has one.
    """
    ax.set_axis_off()
    if not rows:
        ax.text(0.5, 0.5, "Spatiotemporal parameters: no complete gait cycle",
                ha="center", va="center", fontsize=7.5, color="#555555",
                transform=ax.transAxes)
        return
    with_norm = any(len(r) > 4 and r[4] for r in rows)
    header = ["Parameter", "Left", "Right"] + (["Normative"] if with_norm else [])
    cells = [[f"{r[0]} ({r[1]})", r[2], r[3]] + ([r[4] if len(r) > 4 else ""]
                                                   if with_norm else []) for r in rows]
    widths = [0.37, 0.21, 0.21, 0.21] if with_norm else [0.44, 0.28, 0.28]
    table = ax.table(cellText=cells, colLabels=header, colWidths=widths, loc="upper left",
                     cellLoc="right", colLoc="center", bbox=(0.0, 0.0, 1.0, 0.93))
    table.auto_set_font_size(False)
    table.set_fontsize(6.8)
    for (r, c), cell in table.get_celld().items():
        cell.set_edgecolor("#cccccc")
        cell.set_linewidth(0.5)
        if r == 0:
            cell.set_facecolor("#f2f2f2")
            cell.get_text().set_fontweight("bold")
        if c == 0 and r > 0:
            cell.get_text().set_horizontalalignment("left")
            cell.PAD = 0.03
        if r > 0 and c in (1, 2):
            cell.get_text().set_color(SIDE_COLOURS["L" if c == 1 else "R"])
    ax.set_title("Spatiotemporal parameters (mean \u00b1 SD over cycles)", fontsize=8.5,
                 fontweight="bold", pad=2, loc="left")


def plot_map(scores: Any, *, ax: Any = None) -> Figure:
    """The Movement Analysis Profile: GVS bars per variable and side, then the GPS.

    Parameters
    ----------
    scores : gaitangles.scores.Scores
    ax : matplotlib Axes, optional
        Draw into it; a new figure otherwise.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ._optional import require

    require("matplotlib", "drawing a plot")
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(6.0, 3.4), dpi=100)
        ax = fig.add_axes((0.1, 0.33, 0.87, 0.55))
    else:
        fig = ax.figure
    names = list(MAP_LABELS)
    labels = [MAP_LABELS[v] for v in names] + ["GPS"]
    x = np.arange(len(labels), dtype=float)
    width = 0.38
    top = 0.0
    for k, (side, letter) in enumerate((("Left", "L"), ("Right", "R"))):
        gvs = scores.gvs.get(side)
        if not gvs:
            continue
        vals = [gvs[v] for v in names] + [scores.gps.get(side) or np.nan]
        xs = x + (k - 0.5) * width
        n = scores.n_cycles[side]
        ax.bar(xs, vals, width=width, color=SIDE_COLOURS[letter], alpha=0.85, zorder=2,
               label=f"{side} ({n} cycle{'' if n == 1 else 's'})")
        top = max(top, float(np.nanmax(vals)))
    overall = scores.gps.get("Overall")
    facts = []
    if overall is not None:
        facts.append(f"Overall GPS {overall:.1f}\u00b0")
    gdi = [f"{s[0]} {v:.0f}" for s, v in scores.gdi.items() if v is not None]
    if gdi:
        facts.append("GDI* " + ", ".join(gdi))
    ax.axvline(len(names) - 0.5, color="#888888", lw=0.6, zorder=1)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=40, ha="right", fontsize=6.8)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    # headroom for the legend above the tallest bar
    ax.set_ylim(0, max(10.0, 1.25 * top))
    ax.set_ylabel("deg", fontsize=7, labelpad=1)
    ax.tick_params(axis="y", labelsize=7, length=2.5, pad=1.5)
    ax.tick_params(axis="x", length=0, pad=1.5)
    ax.grid(True, axis="y", color="#e6e6e6", lw=0.5, zorder=0)
    ax.set_axisbelow(True)
    for sp in ("top", "right"):
        ax.spines[sp].set_visible(False)
    ax.set_title("Movement Analysis Profile (GVS, GPS)", fontsize=8.0, fontweight="bold",
                 pad=13 if facts else 3, loc="left")
    if facts:  # above the axes, under the title: clear of the bars and the separator
        ax.annotate("   ".join(facts), xy=(0.0, 1.0), xycoords="axes fraction",
                    xytext=(0, 2.5), textcoords="offset points", ha="left", va="bottom",
                    fontsize=7.5, color="#222222")
    ax.legend(fontsize=6.5, frameon=False, loc="upper left", ncol=2,
              bbox_to_anchor=(0.0, 1.0))
    # the convention, under the tick labels (docs/gait-params.md section 2)
    box = ax.get_position()
    fig.text(box.x1, box.y0 - 0.66 / fig.get_figheight(), MAP_CONVENTION, ha="right",
             va="top", fontsize=5.6, color="#555555", linespacing=1.3)
    return fig
