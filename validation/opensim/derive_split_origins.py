#!/usr/bin/env python3
"""Derive the split origins of the three-part muscles in data/muscles_mobl_arms.toml.

Rule (documented in data/muscles_mobl_arms.toml and src/muscle/mod.rs):
  the middle part keeps the MoBL-ARMS centroid origin; the superior (inferior) part is moved
  along the scapula's superior axis y_s (ISB, in the scapular plane) by half the height between
  the centroid and the superior (inferior) end of the attachment zone, heights measured along y_s.
  Zone ends (MoBL-ARMS attachment centroids used as landmarks):
    subscapularis: superior end = SUPSP-P3 (supraspinatus origin), inferior end = TMAJ-P3 (teres major
                   origin, at the inferior angle);
    infraspinatus: superior end = DELT3-P1 (posterior deltoid origin, on the scapular spine); the inferior
                   part takes the teres minor path (TMIN) instead.
y_s in MoBL-ARMS scapula coordinates is R_rest * (0,1,0), R_rest = Ry(34.4508) Rx(-17.4652) Rz(2.3214) (deg),
the McClure et al. 2001 rest orientation (see src/geometry/frames.rs). Numbers in mm, MoBL-ARMS scapula frame.
Needs only numpy and the reference CSV. Run: python3 validation/opensim/derive_split_origins.py
"""
import csv, os
import numpy as np

REF = os.environ.get("GLENOSIM_REFERENCE", os.path.join(os.path.dirname(__file__), "../../../shared/reference"))
if not os.path.isdir(REF):
    REF = "/work/shared/reference"

def rot(axis, deg):
    a = np.radians(deg); c, s = np.cos(a), np.sin(a)
    if axis == "x": return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y": return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

internal = 35.0 - 10.775 * (35.725 - 35.0) / (25.0 - 10.775)
upward = 17.825 - 10.775 * (18.3 - 17.825) / (25.0 - 10.775)
tilt = 3.325 - 10.775 * (4.65 - 3.325) / (25.0 - 10.775)
R_rest = rot("y", internal) @ rot("x", -upward) @ rot("z", tilt)
y_s = R_rest @ np.array([0.0, 1.0, 0.0])

pts = {}
with open(os.path.join(REF, "muscles_MoBL_ARMS_41.csv")) as f:
    for r in csv.DictReader(f):
        if r["x_m"]:
            pts[r["point"]] = np.array([float(r["x_m"]), float(r["y_m"]), float(r["z_m"])]) * 1000.0

def half_way(centroid, end):
    h = (pts[end] - pts[centroid]) @ y_s
    return pts[centroid] + 0.5 * h * y_s, h

print(f"rest angles (deg): internal {internal:.6f} upward {upward:.6f} tilt {tilt:.6f}")
print(f"y_s in MoBL scapula axes: {y_s}")
for name, c, e in [("subscapularis_superior", "SUBSC-P3", "SUPSP-P3"),
                   ("subscapularis_inferior", "SUBSC-P3", "TMAJ-P3"),
                   ("infraspinatus_superior", "INFSP-P2", "DELT3-P1")]:
    p, h = half_way(c, e)
    print(f"{name}: {c} + 0.5*({h:.3f} mm)*y_s = [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] mm")
