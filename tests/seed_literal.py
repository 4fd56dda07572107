"""The seed's equations (1)-(39), written literally (arcsin form), as an oracle.

Typos read as in ../shared/seed/NOTES.md: (23) LFEQ -> LFEO, (25) x_LF -> x_RF.
"""

from __future__ import annotations

import numpy as np


def _u(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _d(a, b):
    return np.sum(a * b, axis=1)


def literal_seed_angles(c: dict) -> dict:
    x_pe_y = _u(c["PELL"] - c["PELO"])  # (20)
    z_pe = _u(c["PELP"] - c["PELO"])  # (21)
    y_pe = x_pe_y
    x_pe = _u(np.cross(y_pe, z_pe))  # (19)
    y_lf = _u(c["LKNE"] - c["LFEO"])  # (23) with LFEQ -> LFEO
    z_lf = _u(c["LFEP"] - c["LFEO"])  # (24)
    x_lf = _u(np.cross(y_lf, z_lf))  # (22)
    y_rf = _u(c["RFEO"] - c["RKNE"])  # (26)
    z_rf = _u(c["RFEP"] - c["RFEO"])  # (27)
    x_rf = _u(np.cross(y_rf, z_rf))  # (25) with x_LF -> x_RF
    y_lt = _u(c["LANK"] - c["LTIO"])  # (29)
    z_lt = _u(c["LFEO"] - c["LTIO"])  # (30)
    x_lt = _u(np.cross(y_lt, z_lt))  # (28)
    y_rt = _u(c["RTIO"] - c["RANK"])  # (32)
    z_rt = _u(c["RFEO"] - c["RTIO"])  # (33)
    x_rt = _u(np.cross(y_rt, z_rt))  # (31)
    x_lp = _u(c["LFOP"] - c["LFOO"])  # (34)
    y_lp = _u(c["LFOL"] - c["LFOO"])  # (35)
    z_lp = _u(np.cross(y_lp, x_lp))  # (36)
    x_rp = _u(c["RFOP"] - c["RFOO"])  # (37)
    y_rp = _u(c["RFOL"] - c["RFOO"])  # (38)
    z_rp = _u(np.cross(y_rp, x_rp))  # (39)
    asin = np.arcsin
    b_lh = asin(_d(z_lf, y_pe))  # (2)
    a_lh = -asin(_d(z_lf, x_pe) / np.cos(b_lh))  # (1)
    g_lh = -asin(_d(x_lf, y_pe) / np.cos(b_lh))  # (3)
    b_rh = -asin(_d(z_rf, y_pe))  # (5)
    a_rh = -asin(_d(z_rf, x_pe) / np.cos(b_rh))  # (4)
    g_rh = asin(_d(x_rf, y_pe) / np.cos(b_rh))  # (6)
    b_lk = asin(_d(z_lt, y_lf))  # (8)
    a_lk = asin(_d(z_lt, x_lf) / np.cos(b_lk))  # (7)
    g_lk = -asin(_d(x_lt, y_lf) / np.cos(b_lk))  # (9)
    b_rk = -asin(_d(z_rt, y_rf))  # (11)
    a_rk = asin(_d(z_rt, x_rf) / np.cos(b_rk))  # (10)
    g_rk = asin(_d(x_rt, y_rf) / np.cos(b_rk))  # (12)
    g_la = asin(_d(x_lp, y_lt))  # (15)
    a_la = -asin(_d(x_lp, z_lt) / np.cos(g_la))  # (13)
    b_la = -asin(_d(z_lp, y_lt) / np.cos(g_la))  # (14)
    g_ra = -asin(_d(x_rp, y_rt))  # (18)
    a_ra = -asin(_d(x_rp, z_rt) / np.cos(g_ra))  # (16)
    b_ra = asin(_d(z_rp, y_rt) / np.cos(g_ra))  # (17)
    deg = np.degrees
    return {
        "LHipAngles": deg(np.stack([a_lh, b_lh, g_lh], 1)),
        "LKneeAngles": deg(np.stack([a_lk, b_lk, g_lk], 1)),
        "LAnkleAngles": deg(np.stack([a_la, b_la, g_la], 1)),
        "RHipAngles": deg(np.stack([a_rh, b_rh, g_rh], 1)),
        "RKneeAngles": deg(np.stack([a_rk, b_rk, g_rk], 1)),
        "RAnkleAngles": deg(np.stack([a_ra, b_ra, g_ra], 1)),
    }
