"""Force-plate units, saturation without a stated rail, unread plate types, the lab's
vertical: the reviewer's cases (each a file that gave a silent wrong answer before).

Every synthetic file is gaitalytics' ``test_small.c3d`` (Nexus 2, float storage, four
AMTI plates) re-written by ezc3d with one thing changed; the oracle is the kinetics of the
unchanged file.
"""

from __future__ import annotations

import glob
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import SHARED_DATA, rewrite_c3d, shared_file

import gaitangles as ga
from gaitangles.errors import InvalidFileError, KineticsWarning, PlateSpecError
from gaitangles.io.analog import plateau_samples, saturated_samples, unread_plates
from gaitangles.kinetics import NoForcePlatesError, compute_kinetics
from gaitangles.kinetics.forceplate import check_horizontal, moment_scale

pytestmark = pytest.mark.reference

SMALL = "gaitalytics/test_small.c3d"


def _kinetics(path: Path, **kw: object) -> dict[str, np.ndarray]:
    t = ga.read_trial(path, analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return compute_kinetics(t, **kw).columns()  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def original() -> dict[str, np.ndarray]:
    return _kinetics(shared_file(SMALL))


def _rewrite(tmp: Path, name: str, edit: Callable[[Any], None]) -> Path:
    return rewrite_c3d(tmp, name, edit, SMALL)


def _moment_channels(c) -> list[int]:  # type: ignore[no-untyped-def]
    ch = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CHANNEL"]["value"])
    return [int(ch[k, q]) - 1 for q in range(ch.shape[1]) for k in (3, 4, 5)]


def _worst(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    """Largest |a - b| over the range of b, over every column; NaN cells must agree."""
    worst = 0.0
    for col, ref in b.items():
        assert np.array_equal(np.isfinite(a[col]), np.isfinite(ref)), col
        if np.isfinite(ref).any():
            rng = float(np.nanmax(ref) - np.nanmin(ref)) or 1.0
            worst = max(worst, float(np.nanmax(np.abs(a[col] - ref))) / rng)
    return worst


def test_a_file_in_metres_gives_the_kinetics_of_the_file_in_mm(tmp_path, original):
    """FORCE_PLATFORM CORNERS and ORIGIN are in POINT:UNITS; the moments in N.m."""
    def edit(c):  # type: ignore[no-untyped-def]
        p = c["data"]["points"]
        p[:3] /= 1000.0
        c["data"]["points"] = p
        c["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
        fp = c["parameters"]["FORCE_PLATFORM"]
        fp["CORNERS"]["value"] = np.asarray(fp["CORNERS"]["value"]) / 1000.0
        fp["ORIGIN"]["value"] = np.asarray(fp["ORIGIN"]["value"]) / 1000.0
        an = c["data"]["analogs"]
        units = list(c["parameters"]["ANALOG"]["UNITS"]["value"])
        for i in _moment_channels(c):
            an[0, i, :] /= 1000.0
            units[i] = "Nm"
        c["data"]["analogs"] = an
        c["parameters"]["ANALOG"]["UNITS"]["value"] = units

    path = _rewrite(tmp_path, "metres.c3d", edit)
    t = ga.read_trial(path, analogs=True)
    ref = ga.read_trial(shared_file(SMALL), analogs=True)
    for p, q in zip(t.force_plates, ref.force_plates, strict=True):
        np.testing.assert_allclose(p.corners, q.corners, atol=1e-3)  # float32 metres
        np.testing.assert_allclose(p.origin, q.origin, atol=1e-3)
    # the markers lost float32 digits in metres (0.06 mm at 1 m): 1e-3 of the range
    assert _worst(_kinetics(path), original) < 1e-3


@pytest.mark.parametrize("label, warns", [("Nm", False), ("Nmm", True)])
def test_moment_channels_in_newton_metres_are_read_as_such(tmp_path, original, label,
                                                           warns):
    """Moments 1000x smaller than N.mm are N.m whatever the label says; a label that says
    N.mm is contradicted with a warning."""
    def edit(c):  # type: ignore[no-untyped-def]
        an = c["data"]["analogs"]
        units = list(c["parameters"]["ANALOG"]["UNITS"]["value"])
        for i in _moment_channels(c):
            an[0, i, :] /= 1000.0
            units[i] = label
        c["data"]["analogs"] = an
        c["parameters"]["ANALOG"]["UNITS"]["value"] = units

    path = _rewrite(tmp_path, f"moments_{label}.c3d", edit)
    t = ga.read_trial(path, analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = compute_kinetics(t).columns()
    said = [str(w.message) for w in caught if issubclass(w.category, KineticsWarning)
            and "hold N.m" in str(w.message)]
    assert bool(said) == warns, said
    if warns:
        assert "metres.c3d" not in said[0] and f"moments_{label}.c3d" in said[0]
    assert _worst(got, original) < 1e-6


@pytest.mark.parametrize("relative", ["c3d.org/sample03/gait-pig.c3d",
                                      "c3d.org/sample23/Vicon_analysis.c3d"])
def test_workstation_files_label_their_n_mm_moments_nm(relative):
    """Vicon Workstation writes 'Nm' on moment channels that hold N.mm: Vicon's own stored
    ankle moments follow the channels read as N.mm (correlation > 0.99 in the sagittal
    plane), so the data, not the label, decide."""
    t = ga.read_trial(shared_file(relative), analogs=True)
    units = {t.analog_units[c - 1] for p in t.force_plates for c in p.channels[3:6]}
    assert units == {"Nm"}
    with warnings.catch_warnings():
        warnings.simplefilter("error", KineticsWarning)
        assert [moment_scale(p, np.asarray(t.analogs), t.analog_units)
                for p in t.force_plates] == [1.0] * len(t.force_plates)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        k = compute_kinetics(t, body_mass=70.0)
    for side in "LR":
        ours = k.outputs[f"{side}AnkleMoment"][:, 0]
        ref = np.asarray(t.outputs[f"{side}AnkleMoment"])[:, 0]
        ok = np.isfinite(ours) & np.isfinite(ref)
        assert ok.sum() > 30
        assert np.corrcoef(ours[ok], ref[ok])[0, 1] > 0.99


def _real_plate_files() -> list[str]:
    files = sorted(glob.glob(str(SHARED_DATA / "**" / "*.c3d"), recursive=True))
    if not files:
        pytest.skip("../shared/data is absent on this machine")
    return files


def test_no_real_file_saturates_or_lies_off_level_or_changes_moment_unit():
    """The new rules change nothing on real captures: no plateau at a channel's extreme
    (float and integer files), every plate level, every type 2 plate's moments N.mm."""
    seen = 0
    for f in _real_plate_files():
        try:
            t = ga.read_trial(f, analogs=True)
        except ga.GaitAnglesError:
            continue
        if not t.force_plates or t.analogs is None:
            continue
        seen += 1
        a = np.asarray(t.analogs)
        for p in t.force_plates:
            idx = [c - 1 for c in p.channels]
            assert not plateau_samples(a[:, idx], t.analog_rate).any(), (f, p.number)
            check_horizontal(p)
            with warnings.catch_warnings():
                warnings.simplefilter("error", KineticsWarning)
                assert moment_scale(p, a, t.analog_units) == 1.0, (f, p.number)
    assert seen >= 30


def test_a_float_file_clipped_below_its_rail_is_saturation(tmp_path, original):
    """Nexus float files store calibrated values (no converter rail): plate 1's Fz held
    at 70 % of its peak for 494 samples is a clipped amplifier; those frames are empty,
    every other frame is unchanged, bit for bit."""
    def edit(c):  # type: ignore[no-untyped-def]
        ch = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CHANNEL"]["value"])
        an = c["data"]["analogs"]
        i = int(ch[2, 0]) - 1
        x = an[0, i, :]
        an[0, i, :] = np.maximum(x, 0.7 * x.min())
        c["data"]["analogs"] = an

    path = _rewrite(tmp_path, "clipped.c3d", edit)
    t = ga.read_trial(path, analogs=True)
    with pytest.warns(KineticsWarning, match=r"force plate 1 saturates on frames \d+-\d+"):
        got = compute_kinetics(t).columns()
    lost = 0
    for col, ref in original.items():
        same = np.isfinite(got[col])
        assert not (same & ~np.isfinite(ref)).any(), col
        np.testing.assert_array_equal(got[col][same], ref[same])
        lost += int((np.isfinite(ref) & ~same).sum())
    assert lost > 1000


def test_plateau_rule_bounds():
    """A run shorter than the minimum (10 samples, 5 ms) or at a flat unloaded level is
    not saturation; a long one at the extreme is."""
    rate = 1000.0
    x = np.sin(np.linspace(0, 3, 1000))[:, None] * 500.0
    top = x.max()
    short = x.copy()
    short[400:409, 0] = top + 1.0  # 9 samples
    assert not plateau_samples(short, rate).any()
    long = x.copy()
    long[400:410, 0] = top + 1.0
    assert plateau_samples(long, rate)[400:410, 0].all()
    assert plateau_samples(long, rate).sum() == 10
    flat = np.zeros((1000, 1))
    flat[100:300, 0] = 5.0  # a loaded plateau 200 samples long, the rest 0
    assert plateau_samples(flat, rate)[100:300].all()
    idle = np.zeros((1000, 1))  # never loaded: no span
    assert not plateau_samples(idle, rate).any()
    # at 4 kHz the 5 ms minimum is 20 samples
    fast = x.copy()
    fast[400:415, 0] = top + 1.0
    assert not plateau_samples(fast, 4000.0).any()
    assert saturated_samples(long, None, rate).sum() == 10


def test_a_plate_of_an_unread_type_is_named_and_keeps_its_number(tmp_path):
    def type5(c):  # type: ignore[no-untyped-def]
        c["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = [5, 2, 2, 2]

    path = _rewrite(tmp_path, "type5.c3d", type5)
    t = ga.read_trial(path, analogs=True)
    assert [p.number for p in t.force_plates] == [2, 3, 4]
    assert unread_plates(t.parameters) == ((1, "TYPE 5, which gaitangles does not read "
                                                "(types 1-4 of the C3D standard)"),)
    import json
    import subprocess
    import sys

    info = subprocess.run([sys.executable, "-m", "gaitangles", "info", "--json", str(path)],
                          capture_output=True, text=True, check=True)
    assert json.loads(info.stdout)["unread_force_plates"] == [
        {"number": 1, "why": unread_plates(t.parameters)[0][1]}]
    with pytest.warns(KineticsWarning, match="force plate 1 is left out .TYPE 5"):
        compute_kinetics(t, plates="4=R")  # plate 4 is still plate 4
    with pytest.raises(PlateSpecError, match=r"numbered 2, 3, 4 \(plate 1: TYPE 5"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            compute_kinetics(t, plates="1=R")

    def type6(c):  # type: ignore[no-untyped-def]
        c["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = [6, 6, 6, 6]

    path = _rewrite(tmp_path, "type6.c3d", type6)
    with pytest.raises(NoForcePlatesError, match="no force plate gaitangles can read: "
                                                 "plate 1: TYPE 6"):
        compute_kinetics(ga.read_trial(path, analogs=True))


def test_a_y_up_lab_is_refused_naming_the_axis(tmp_path):
    """Gravity is -Z: a lab whose plates' normal is along Y would give wrong moments."""
    R = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])

    def y_up(c):  # type: ignore[no-untyped-def]
        p = c["data"]["points"]
        p[:3] = np.einsum("ij,jmn->imn", R, p[:3])
        c["data"]["points"] = p
        fp = c["parameters"]["FORCE_PLATFORM"]
        fp["CORNERS"]["value"] = np.einsum("ij,jkn->ikn", R,
                                           np.asarray(fp["CORNERS"]["value"]))

    path = _rewrite(tmp_path, "yup.c3d", y_up)
    with pytest.raises(InvalidFileError, match=r"yup.c3d: force plate 1 is not level in "
                                               r"the lab: .* \(along Y\)"):
        compute_kinetics(ga.read_trial(path, analogs=True), plates="1=R")


def test_the_cli_says_it_in_one_line(tmp_path):
    import subprocess
    import sys

    def y_up(c):  # type: ignore[no-untyped-def]
        fp = c["parameters"]["FORCE_PLATFORM"]
        cor = np.asarray(fp["CORNERS"]["value"])
        fp["CORNERS"]["value"] = cor[[0, 2, 1]]

    path = _rewrite(tmp_path, "swapped.c3d", y_up)
    run = subprocess.run([sys.executable, "-m", "gaitangles", "kinetics", str(path), "-o",
                          str(tmp_path / "k.csv")], capture_output=True, text=True)
    assert run.returncode == 1
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "not level in the lab" in lines[0], run.stderr
    assert "Traceback" not in run.stderr


def test_batch_kinetics_prints_each_trials_kinetic_warnings(tmp_path):
    """batch --kinetics printed only 'no kinetics rows' and body-mass disagreements: a
    saturated plate or a plate left out went into the dataset without a word."""
    import subprocess
    import sys

    def clip(c):  # type: ignore[no-untyped-def]
        ch = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CHANNEL"]["value"])
        an = c["data"]["analogs"]
        i = int(ch[2, 0]) - 1
        an[0, i, :] = np.maximum(an[0, i, :], 0.7 * an[0, i, :].min())
        c["data"]["analogs"] = an

    def type5(c):  # type: ignore[no-untyped-def]
        c["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = [5, 2, 2, 2]

    folder = tmp_path / "in"
    folder.mkdir()
    _rewrite(folder, "clipped.c3d", clip)
    _rewrite(folder, "type5.c3d", type5)
    run = subprocess.run([sys.executable, "-m", "gaitangles", "batch", str(folder), "-o",
                          str(tmp_path / "out"), "--kinetics", "--no-progress"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "clipped.c3d" in run.stderr and "force plate 1 saturates on frames" in run.stderr
    assert "type5.c3d" in run.stderr and "force plate 1 is left out (TYPE 5" in run.stderr


@pytest.mark.parametrize("value", [-3.0, 0.0, float("nan")])
def test_a_subject_body_mass_that_is_not_one_is_refused(value):
    """--subject Bodymass=-3 was silently replaced by the file's 63.6 kg (second review)."""
    from gaitangles.analysis import resolve_body_mass
    from gaitangles.errors import MissingParameterError

    t = ga.read_trial(shared_file(SMALL))
    with pytest.raises(MissingParameterError, match=r"is not a body mass; give a number"):
        resolve_body_mass(t, subject={"Bodymass": value})
    from gaitangles.errors import BodyMassWarning

    with pytest.warns(BodyMassWarning, match="the body mass sources disagree"):
        assert resolve_body_mass(t, subject={"Bodymass": 60.0}).kg == 60.0
