"""Analog channels and force plates read from C3D, checked against ezc3d and the C3D standard."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.io import read_trial
from gaitangles.io.analog import scale_analogs

FP_FILES = [
    "gaitalytics/test_small.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d",
    "BTKData/PiG/PiG_Motion3_noFF.c3d",
    "BTKData/others/FunctionalWalk.c3d",
    "BTKData/others/FunctionalStatic.c3d",
    "biomechZoo/HC002D/Straight/HC002D06.c3d",
    "biomechZoo/HC030A/Turn/HC030A22.c3d",
    "c3d.org/sample03/gait-pig.c3d",
    "c3d.org/sample03/gait-pig-nz.c3d",
    "c3d.org/sample09/PlugInC3D.c3d",
    "c3d.org/sample23/Vicon_analysis.c3d",
    "openma-data/plugingait/PiGKadMed_Motion2.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
    "pyCGM/Test_Files/Movement_trial.c3d",
]


def _all_fp_files() -> list[str]:
    return FP_FILES


@pytest.mark.parametrize("rel", _all_fp_files())
def test_analogs_and_plates_equal_ezc3d(rel: str) -> None:
    import ezc3d

    path = shared_file(rel)
    t = read_trial(path, analogs=True)
    c = ezc3d.c3d(str(path), extract_forceplat_data=True)
    ref = np.asarray(c["data"]["analogs"])[0].T
    assert t.analogs is not None
    np.testing.assert_array_equal(t.analogs, ref[: t.analogs.shape[0]])
    assert t.analogs.shape[0] == t.n_frames * round(t.analog_rate / t.rate)
    assert t.analog_rate == pytest.approx(float(c["header"]["analogs"]["frame_rate"]))
    labels = [s.strip() for s in c["parameters"]["ANALOG"]["LABELS"]["value"]]
    assert list(t.analog_labels) == labels
    assert not t.analogs.flags.writeable
    plates = c["data"]["platform"]
    assert len(t.force_plates) == len(plates)
    for p, ref_p in zip(t.force_plates, plates, strict=True):
        assert p.type == 2
        np.testing.assert_allclose(p.corners, np.asarray(ref_p["corners"]).T, atol=1e-9)
        # ezc3d stores ORIGIN with z made negative (BTK's rule); we keep it as stored
        o = np.asarray(ref_p["origin"])
        np.testing.assert_allclose(np.abs(p.origin), np.abs(o), atol=1e-6)
        assert len(p.channels) == 6


def test_scale_formula_literal() -> None:
    raw = np.array([[2048, 100], [0, -3]], dtype=np.int16)
    out = scale_analogs(raw, [2048, 0], [0.5, -2.0], 3.0)
    np.testing.assert_allclose(out, [[0.0, -600.0], [-3072.0, 18.0]])
    # short parameter lists pad with offset 0, scale 1
    np.testing.assert_allclose(scale_analogs(raw, [], [], 1.0), raw.astype(float))
    # the offset's magnitude: -32768 stands for 32768 (it does not fit a signed word)
    words = np.array([[0], [32768], [65535]], dtype=np.uint16)
    np.testing.assert_array_equal(scale_analogs(words, [-32768], [0.5], 2.0),
                                  [[-32768.0], [0.0], [32767.0]])
    # the difference in float32 then the products in float64, as ezc3d does
    f = np.array([[0.1]], dtype=np.float32)
    expected = np.float64(np.float32(0.1) - np.float32(3)) * np.float64(np.float32(0.3)) * 2.5
    assert scale_analogs(f, [3], [np.float32(0.3)], 2.5)[0, 0] == expected


def test_integer_file_scaled_as_the_standard_says() -> None:
    """gait-pig.c3d stores 16-bit analog words: decode them ourselves, scale with the
    standard's formula, and get ezc3d's values."""
    path = shared_file("c3d.org/sample03/gait-pig.c3d")
    t = read_trial(path, analogs=True)
    raw_bytes = path.read_bytes()
    data_block = int.from_bytes(raw_bytes[16:18], "little")
    n_points = int.from_bytes(raw_bytes[2:4], "little")
    n_analog = int.from_bytes(raw_bytes[4:6], "little")
    words = np.frombuffer(raw_bytes, dtype="<i2", offset=(data_block - 1) * 512,
                          count=t.n_frames * (4 * n_points + n_analog))
    frames = words.reshape(t.n_frames, 4 * n_points + n_analog)[:, 4 * n_points:]
    n_ch = len(t.analog_labels)
    raw = frames.reshape(-1, n_ch)
    a = t.parameters["ANALOG"]
    fmt_v = np.ravel(a.get("FORMAT", []))
    fmt = str(fmt_v[0]) if fmt_v.size else "SIGNED"
    if fmt.strip().upper() == "UNSIGNED":
        raw = raw.view(np.uint16)
    ours = scale_analogs(raw, np.ravel(a["OFFSET"]), np.ravel(a["SCALE"]),
                         float(np.ravel(a["GEN_SCALE"])[0]))
    assert t.analogs is not None
    np.testing.assert_allclose(ours, t.analogs, rtol=1e-6, atol=1e-6)


def test_no_analogs() -> None:
    t = read_trial(shared_file("pyCGM/Sample_2/RoboStatic.c3d"), analogs=True)
    assert t.analogs is None and t.force_plates == ()
