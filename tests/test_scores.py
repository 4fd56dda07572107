"""Gait scores (GVS, GPS, GDI*) and normative sets, against an independent implementation."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.cycles import cycle_table, split_cycles, summary_table
from gaitangles.errors import InvalidFileError
from gaitangles.io import read_trial
from gaitangles.io.writers import write_table
from gaitangles.pipeline import compute_angles
from gaitangles.plotting import read_normative
from gaitangles.scores import gait_scores

CONTROLS = (
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
)
PATIENTS = ("gaitalytics/test_small.c3d", "c3d.org/sample03/gait-pig-nz.c3d")
NINE = ("PelvisTilt", "PelvisObliquity", "PelvisRotation", "HipFlexion", "HipAdduction",
        "HipRotation", "KneeFlexion", "AnkleFlexion", "FootProgressRotation")


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def norm_csv(tmp_path_factory) -> Path:
    paths = [str(shared_file(p)) for p in CONTROLS]
    out = tmp_path_factory.mktemp("norm") / "norm.csv"
    res = run_cli("normative", *paths, "-o", str(out))
    assert res.returncode == 0, res.stderr
    return out


# ---- an independent implementation of Baker's formulas, from the CSV files alone ----

def _read_rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def _norm_means(path: Path) -> dict[str, list[float]]:
    """Pooled normative mean per variable at percent 0..100: mean of the L and R means."""
    by: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in _read_rows(path.read_text()):
        for v in NINE:
            by[v][int(r["percent"])].append(float(r[f"{v}_mean"]))
    return {v: [sum(by[v][p]) / len(by[v][p]) for p in range(101)] for v in NINE}


def _independent_scores(cycle_csvs: list[str], norm: dict[str, list[float]],
                        gdi: tuple[float, float] | None = None) -> dict:
    curves: dict[tuple[str, str, str], dict[str, dict[int, float]]] = {}
    for k, text in enumerate(cycle_csvs):
        for r in _read_rows(text):
            key = (str(k), r["side"], r["cycle"])
            c = curves.setdefault(key, {v: {} for v in NINE})
            for v in NINE:
                c[v][int(r["percent"])] = float(r[v])
    per_side: dict[str, list[dict[str, float]]] = {"L": [], "R": []}
    for (_, side, _), c in curves.items():
        gvs = {}
        for v in NINE:
            sq = [(c[v][p] - norm[v][p]) ** 2 for p in range(0, 101, 2)]
            gvs[v] = math.sqrt(sum(sq) / len(sq))
        per_side[side].append(gvs)
    out: dict = {"GVS": {}, "GPS": {}, "GDI*": {}}
    six = {}
    for side, name in (("L", "Left"), ("R", "Right")):
        cyc = per_side[side]
        out["GVS"][name] = {v: sum(g[v] for g in cyc) / len(cyc) for v in NINE}
        gps = [math.sqrt(sum(g[v] ** 2 for v in NINE) / 9) for g in cyc]
        out["GPS"][name] = sum(gps) / len(gps)
        six[name] = sum(math.sqrt(sum(g[v] ** 2 for v in NINE[3:]) / 6) for g in cyc) / len(cyc)
        if gdi is not None:
            out["GDI*"][name] = sum(100 - 10 * (math.log(x) - gdi[0]) / gdi[1]
                                    for x in gps) / len(gps)
    out["GPS"]["Overall"] = math.sqrt((9 * out["GPS"]["Left"] ** 2
                                       + 6 * six["Right"] ** 2) / 15)
    return out


@pytest.fixture(scope="module")
def cycles_text(tmp_path_factory) -> dict[str, str]:
    out = {}
    d = tmp_path_factory.mktemp("cyc")
    for rel in PATIENTS:
        p = shared_file(rel)
        dst = d / (p.stem + ".csv")
        res = run_cli("cycles", str(p), "--definition", "nexus", "-o", str(dst))
        assert res.returncode == 0, res.stderr
        out[rel] = dst.read_text()
    return out


def test_scores_equal_an_independent_implementation(norm_csv, cycles_text) -> None:
    norm = _norm_means(norm_csv)
    for rel in PATIENTS:
        res = run_cli("scores", str(shared_file(rel)), "--normative", str(norm_csv), "--json",
                      "--gdi-constants", "1.677,0.263")
        assert res.returncode == 0, res.stderr
        got = json.loads(res.stdout)
        assert {"GPS", "GVS", "GDI*"} <= set(got)
        assert set(got["GPS"]) == {"Left", "Right", "Overall"}
        assert set(got["GVS"]["Left"]) == set(NINE) and set(got["GDI*"]) == {"Left", "Right"}
        want = _independent_scores([cycles_text[rel]], norm, gdi=(1.677, 0.263))
        for side in ("Left", "Right"):
            for v in NINE:
                assert got["GVS"][side][v] == pytest.approx(want["GVS"][side][v], rel=1e-7)
            assert got["GDI*"][side] == pytest.approx(want["GDI*"][side], rel=1e-9)
        for k in ("Left", "Right", "Overall"):
            assert got["GPS"][k] == pytest.approx(want["GPS"][k], rel=1e-7)
    # two trials pooled: every cycle of both
    res = run_cli("scores", *[str(shared_file(r)) for r in PATIENTS], "--normative",
                  str(norm_csv), "--json")
    got = json.loads(res.stdout)
    want = _independent_scores([cycles_text[r] for r in PATIENTS], norm)
    assert got["GPS"]["Overall"] == pytest.approx(want["GPS"]["Overall"], rel=1e-7)
    assert got["n_cycles"] == {"Left": 3, "Right": 3}


def test_scores_do_not_depend_on_the_order_of_trials(norm_csv) -> None:
    a, b = (str(shared_file(r)) for r in PATIENTS)
    one = run_cli("scores", a, b, "--normative", str(norm_csv), "--json")
    two = run_cli("scores", b, a, "--normative", str(norm_csv), "--json")
    assert one.returncode == 0, one.stderr
    assert json.loads(one.stdout) == json.loads(two.stdout)


def test_gvs_is_zero_against_the_same_cycles(tmp_path) -> None:
    trial = read_trial(shared_file("gaitalytics/test_small.c3d"))
    table = cycle_table(trial, compute_angles(trial, "nexus"), split_cycles(trial.events))
    one = {k: np.asarray(v)[(np.asarray(table["side"]) == "L")
                            & (np.asarray(table["cycle"]) == 1)] for k, v in table.items()}
    summ = summary_table(one)
    exact = {v: (np.asarray(summ[f"{v}_mean"]), np.asarray(summ[f"{v}_sd"])) for v in NINE}
    s = gait_scores(one, exact)
    assert s.n_cycles == {"Left": 1, "Right": 0}
    assert max(s.gvs["Left"].values()) == 0.0
    assert s.gps["Left"] == 0.0 and s.gps["Right"] is None and s.gps["Overall"] is None
    # through the file: its 9 significant digits (about 5e-8 deg on 50 deg) are the floor
    write_table(summ, tmp_path / "n.csv")
    s = gait_scores(one, read_normative(tmp_path / "n.csv"))
    assert max(s.gvs["Left"].values()) < 1e-7


def test_normative_of_one_trial_equals_cycles_summary(tmp_path) -> None:
    p = shared_file("gaitalytics/test_small.c3d")
    res = run_cli("cycles", str(p), "--definition", "nexus", "-o", str(tmp_path / "c.csv"),
                  "--summary", str(tmp_path / "s.csv"))
    assert res.returncode == 0, res.stderr
    res = run_cli("normative", str(p), "-o", str(tmp_path / "n.csv"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "n.csv").read_text() == (tmp_path / "s.csv").read_text()
    meta = json.loads((tmp_path / "n.json").read_text())
    assert meta["n_trials"] == 1 and meta["n_cycles"] == {"Left": 2, "Right": 2}
    assert meta["n_subjects"] == 1  # the labels' subject prefix
    # GDI* constants: mean and SD of ln GPS of the 4 control cycles against their own mean
    norm = _norm_means(tmp_path / "n.csv")
    logs = []
    text = (tmp_path / "c.csv").read_text()
    rows = _read_rows(text)
    for side in "LR":
        for cyc in {r["cycle"] for r in rows if r["side"] == side}:
            sel = {int(r["percent"]): r for r in rows if r["side"] == side and r["cycle"] == cyc}
            gvs2 = [sum((float(sel[q][v]) - norm[v][q]) ** 2 for q in range(0, 101, 2)) / 51
                    for v in NINE]
            logs.append(math.log(math.sqrt(sum(gvs2) / 9)))
    a = sum(logs) / len(logs)
    b = math.sqrt(sum((x - a) ** 2 for x in logs) / (len(logs) - 1))
    # (the CSV's 9 significant digits limit the agreement)
    assert meta["gdi_constants"]["A"] == pytest.approx(a, rel=1e-8)
    assert meta["gdi_constants"]["B"] == pytest.approx(b, rel=1e-7)
    # the spatiotemporal means: cadence over the 4 cycles (gait-params --all-cycles)
    gp = run_cli("gait-params", str(p), "--all-cycles", "--json")
    data = json.loads(gp.stdout)
    cad = [*data["Left"]["Cadence"]["cycles"].values(),
           *data["Right"]["Cadence"]["cycles"].values()]
    entry = next(e for e in meta["gait_params"] if e["parameter"] == "Cadence")
    assert entry["n"] == 4 and entry["mean"] == pytest.approx(np.mean(cad), rel=1e-12)
    units = {(e["parameter"], e["unit"]) for e in meta["gait_params"]}
    assert ("Single Support", "s") in units and ("Single Support", "%") in units


def test_gdi_constants_from_the_sidecar(norm_csv) -> None:
    meta = json.loads(norm_csv.with_suffix(".json").read_text())
    a, b = meta["gdi_constants"]["A"], meta["gdi_constants"]["B"]
    p = str(shared_file("gaitalytics/test_small.c3d"))
    got = json.loads(run_cli("scores", p, "--normative", str(norm_csv), "--json").stdout)
    given = json.loads(run_cli("scores", p, "--normative", str(norm_csv), "--json",
                               "--gdi-constants", f"{a!r},{b!r}").stdout)
    assert got == given
    # a control cycle scores around 100 against its own set
    ctl = json.loads(run_cli("scores", *[str(shared_file(c)) for c in CONTROLS],
                             "--normative", str(norm_csv), "--json").stdout)
    assert 90 < ctl["GDI*"]["Left"] < 110 and 90 < ctl["GDI*"]["Right"] < 110


def test_bad_normative_and_inputs(tmp_path, norm_csv) -> None:
    p = shared_file("gaitalytics/test_small.c3d")
    res = run_cli("cycles", str(p), "-o", str(tmp_path / "c.csv"), "--summary",
                  str(tmp_path / "seed.csv"), "--definition", "seed")  # no pelvis / foot prog.
    assert res.returncode == 0
    res = run_cli("scores", str(p), "--normative", str(tmp_path / "seed.csv"))
    assert res.returncode == 1 and res.stderr.count("\n") == 1
    assert "PelvisTilt" in res.stderr and "FootProgressRotation" in res.stderr
    # the hint names the command that exists (normative has no --definition option)
    assert "build one with 'gaitangles normative TRIALS... -o norm.csv'" in res.stderr
    assert "--definition" not in res.stderr
    res = run_cli("scores", str(p), "--normative", str(tmp_path / "nope.csv"))
    assert res.returncode == 1 and "not found" in res.stderr
    res = run_cli("scores", str(p), "--normative", str(norm_csv), "--gdi-constants", "1,x")
    assert res.returncode == 2
    static = shared_file("BTKData/PiG/PiG_Calibration2-NoOption.c3d")
    res = run_cli("scores", str(static), "--normative", str(norm_csv))
    assert res.returncode == 1 and res.stderr.count("\n") == 1
    res = run_cli("normative", str(static), "-o", str(tmp_path / "n.csv"))
    assert res.returncode == 1 and not (tmp_path / "n.csv").exists()
    with pytest.raises(InvalidFileError, match="HipRotation"):
        gait_scores({"side": np.array(["L"]), "cycle": np.array([1]),
                     "percent": np.array([0])}, {"HipFlexion": (np.zeros(101),) * 2})


def test_normative_without_sidecar_warns_and_skips_gdi(tmp_path, norm_csv) -> None:
    bare = tmp_path / "bare.csv"  # the report's plain format: no side column, no sidecar
    rows = _read_rows(norm_csv.read_text())
    cols = ["percent"] + [f"{v}_{k}" for v in NINE for k in ("mean", "sd")]
    left = [r for r in rows if r["side"] == "L"]
    bare.write_text(",".join(cols) + "\n" + "".join(
        ",".join(r[c] for c in cols) + "\n" for r in left))
    p = str(shared_file("gaitalytics/test_small.c3d"))
    res = run_cli("scores", p, "--normative", str(bare), "--json")
    assert res.returncode == 0, res.stderr
    assert "no GDI* scaling constants" in res.stderr and res.stderr.count("\n") == 1
    got = json.loads(res.stdout)
    assert got["GDI*"] == {"Left": None, "Right": None}
    # the left means alone: the independent implementation with that normative curve
    norm = {v: [float(r[f"{v}_mean"]) for r in left] for v in NINE}
    cyc = tmp_path / "c.csv"
    assert run_cli("cycles", p, "--definition", "nexus", "-o", str(cyc)).returncode == 0
    want = _independent_scores([cyc.read_text()], norm)
    assert got["GPS"]["Overall"] == pytest.approx(want["GPS"]["Overall"], rel=1e-7)


def test_scores_warn_on_a_turning_trial(norm_csv) -> None:
    turn = str(shared_file("biomechZoo/HC030A/Turn/HC030A22.c3d"))
    out = run_cli("scores", turn, "--detect-events", "--normative", str(norm_csv), "--json")
    assert out.returncode == 0, out.stderr
    assert ("HC030A22.c3d: the walking direction changes by more than 20 deg" in out.stderr
            and "Right cycle 4 94 deg from Left cycle 1" in out.stderr), out.stderr


def test_normative_and_scores_pool_only_complete_gait_cycles(tmp_path) -> None:
    # a static with detected events: split_cycles finds 3 "cycles" (two foot strikes
    # each), none holds the events of a gait cycle in order
    walk = str(shared_file("gaitalytics/test_small.c3d"))
    static = str(shared_file("pyCGM/Test_Files/Static_trial.c3d"))
    alone, both = tmp_path / "alone.csv", tmp_path / "both.csv"
    res = run_cli("normative", walk, "--detect-events", "-o", str(alone))
    assert res.returncode == 0, res.stderr
    res = run_cli("normative", walk, static, "--detect-events", "-o", str(both))
    assert res.returncode == 0, res.stderr
    assert "left out: " in res.stderr and "Static_trial.c3d: no complete gait cycle" in \
        res.stderr
    assert both.read_text() == alone.read_text()
    a = json.loads(alone.with_suffix(".json").read_text())
    b = json.loads(both.with_suffix(".json").read_text())
    assert b["n_cycles"] == a["n_cycles"] and b["trials"] == ["test_small.c3d"]
    assert b["gait_params"] == a["gait_params"] and b["gdi_constants"] == a["gdi_constants"]
    # the MAP and the spatiotemporal table count the same cycles
    n_stride = next(e["n"] for e in b["gait_params"] if e["parameter"] == "Stride Time")
    assert n_stride == sum(b["n_cycles"].values())
    s1 = run_cli("scores", walk, "--detect-events", "--normative", str(alone), "--json")
    s2 = run_cli("scores", walk, static, "--detect-events", "--normative", str(alone),
                 "--json")
    assert s1.returncode == 0 and s2.returncode == 0, s2.stderr
    assert json.loads(s1.stdout) == json.loads(s2.stdout)
    only = run_cli("scores", static, "--detect-events", "--normative", str(alone))
    assert only.returncode == 1 and "no complete gait cycle" in only.stderr
    # one warning (the subject does not walk: no events detected), then the error
    assert only.stderr.count("\n") == 2 and "does not walk" in only.stderr, only.stderr


def test_stale_or_unrelated_sidecar_is_ignored_with_a_warning(tmp_path, norm_csv) -> None:
    import hashlib
    import shutil

    meta = json.loads(norm_csv.with_suffix(".json").read_text())
    assert meta["normative_sha256"] == hashlib.sha256(norm_csv.read_bytes()).hexdigest()
    p = str(shared_file("gaitalytics/test_small.c3d"))
    # the CSV edited after the sidecar was written (one mean changed): the sidecar's
    # constants no longer describe it
    stale = tmp_path / "stale.csv"
    lines = norm_csv.read_text().splitlines(keepends=True)
    head = lines[0].rstrip("\n").split(",")
    col = head.index("KneeFlexion_mean")
    row = lines[1].rstrip("\n").split(",")
    row[col] = repr(float(row[col]) + 5.0)
    stale.write_text(lines[0] + ",".join(row) + "\n" + "".join(lines[2:]))
    shutil.copy(norm_csv.with_suffix(".json"), stale.with_suffix(".json"))
    res = run_cli("scores", p, "--normative", str(stale), "--json")
    assert res.returncode == 0, res.stderr
    assert "stale.json: sidecar ignored: it was written for another stale.csv" in res.stderr
    assert json.loads(res.stdout)["GDI*"] == {"Left": None, "Right": None}
    # the same bytes under another name: still its own sidecar
    same = tmp_path / "same.csv"
    shutil.copy(norm_csv, same)
    shutil.copy(norm_csv.with_suffix(".json"), same.with_suffix(".json"))
    res = run_cli("scores", p, "--normative", str(same), "--json")
    assert res.returncode == 0 and "sidecar ignored" not in res.stderr, res.stderr
    assert json.loads(res.stdout)["GDI*"]["Left"] is not None
    # a sidecar without a hash (hand-made, or from an older build) is not trusted either
    meta.pop("normative_sha256")
    same.with_suffix(".json").write_text(json.dumps(meta))
    from gaitangles.errors import GaitParameterWarning
    from gaitangles.scores import read_normative_meta

    with pytest.warns(GaitParameterWarning, match="holds no normative_sha256"):
        assert read_normative_meta(same) == {}


def _constant_table(offsets: dict[tuple[str, int], tuple[float, float]]) -> dict:
    """A one-trial cycle table: cycle (side, n) = normative mean + pelvis / other offset."""
    rows: dict[str, list] = defaultdict(list)
    for (side, cyc), (pelvis, other) in offsets.items():
        for pct in range(101):
            rows["side"].append(side)
            rows["cycle"].append(cyc)
            rows["percent"].append(pct)
            rows["trial"].append("t")
            for j, v in enumerate(NINE):
                rows[v].append(pelvis if j < 3 else other)
    return {k: np.array(v, dtype=object if k in ("side", "trial") else np.float64)
            for k, v in rows.items()}


def test_overall_gps_two_cycles_by_hand() -> None:
    # normative mean 0 everywhere; every curve constant, so each GVS is its offset
    norm = {v: (np.zeros(101), np.ones(101)) for v in NINE}
    table = _constant_table({("L", 1): (1.0, 1.0), ("L", 2): (3.0, 3.0),
                             ("R", 1): (10.0, 2.0), ("R", 2): (10.0, 4.0)})
    sc = gait_scores(table, norm)
    # per cycle, then averaged: GPS_L = (1 + 3) / 2 = 2; right six non-pelvic GVS RMS:
    # (2 + 4) / 2 = 3 (the right pelvis, 10 deg, is not counted: the pelvis comes from the
    # left); overall = sqrt((9 * 2^2 + 6 * 3^2) / 15) = sqrt(90 / 15) = sqrt(6)
    assert sc.gps["Left"] == pytest.approx(2.0, rel=1e-12)
    assert sc.gps["Overall"] == pytest.approx(math.sqrt(6.0), rel=1e-12)
    # the right side's own GPS does count its pelvis: cycles sqrt((3*100 + 6*4)/9) = 6 and
    # sqrt((3*100 + 6*16)/9) = sqrt(44)
    assert sc.gps["Right"] == pytest.approx((6.0 + math.sqrt(44.0)) / 2, rel=1e-12)


def test_gdi_of_the_controls_is_100_pm_10(norm_csv) -> None:
    # the per-cycle GDI* of the very cycles that built the normative set (the normative
    # command's CSV and sidecar constants): by definition (A, B the mean and SD of their
    # ln GPS) mean 100 and SD (ddof 1) 10, to rounding
    from gaitangles.cycles import concat_tables
    from gaitangles.events import trial_events
    from gaitangles.gait_params import complete_cycles
    from gaitangles.report import kinematics_data
    from gaitangles.scores import read_normative_meta, select_cycles

    trials = [read_trial(shared_file(p)) for p in CONTROLS]
    data = kinematics_data(trials, definition="nexus")
    tables = []
    for d, t in zip(data, trials, strict=True):
        keep = [(c.side, c.index) for s in "LR" for c in complete_cycles(trial_events(t), s)]
        tables.append(select_cycles(d.table, keep))
    table = concat_tables(tables)
    c = read_normative_meta(norm_csv)["gdi_constants"]
    sc = gait_scores(table, read_normative(norm_csv), gdi=(c["A"], c["B"]))
    g = np.array([r["GDI*"] for r in sc.per_cycle])
    assert g.size == sum(sc.n_cycles.values()) >= 8
    assert g.mean() == pytest.approx(100.0, abs=1e-9)
    assert g.std(ddof=1) == pytest.approx(10.0, abs=1e-9)


def test_gdi_constants_from_few_cycles_warn() -> None:
    from gaitangles.errors import GaitParameterWarning
    from gaitangles.scores import gdi_constants

    norm = {v: (np.zeros(101), np.ones(101)) for v in NINE}
    few = _constant_table({("L", k): (float(k), float(k)) for k in range(1, 5)})
    with pytest.warns(GaitParameterWarning, match="from 4 control cycles only"):
        a, b = gdi_constants(few, norm)
    logs = np.log(np.arange(1, 5.0))  # each cycle's GPS is its offset
    assert (a, b) == pytest.approx((logs.mean(), logs.std(ddof=1)), rel=1e-12)
    many = _constant_table({(s, k): (float(k), float(k)) for s in "LR" for k in range(1, 6)})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gdi_constants(many, norm)  # 10 cycles: no warning
