#!/usr/bin/env python3
"""Compare glenosim's default muscle paths with MoBL-ARMS in OpenSim at the same glenohumeral rotations.

One command, from the repository root, after `pip install opensim` (OpenSim 4.6 wheels; numpy comes with it):

    python3 validation/opensim/compare.py            [--step 10] [--plane 34.45] [--out target/opensim_compare]

What it does
1. Loads shared/reference/opensim/MoBL_ARMS_module6_7_CMC.osim with its muscles re-typed as Thelen2003Muscle
   (the original Schutte1993Muscle_Deprecated returns NaN in OpenSim 4.6; the path geometry is unaffected),
   elbow, forearm and wrist coordinates set to 0 and locked.
2. Sweeps MoBL-ARMS' humerothoracic elevation `shoulder_elv` (its own scapular rhythm, the coordinate couplers)
   in the plane `elv_angle` = --plane (default 34.45 deg, glenosim's default scapular plane), `shoulder_rot` = 0.
3. At each pose reads, from OpenSim: the humerus orientation in the scapula frame, each muscle's length, and
   its moment-arm vector about the GH centre r = (a - c) x d built from OpenSim's own current path (a = the
   last path point on the humerus or on a humerus wrap object next to a scapula/clavicle-side point,
   d = unit vector from a to that neighbour), plus OpenSim's computeMomentArm about shoulder_elv (which
   includes the moving scapula of the coupled coordinates, so it is NOT a pure GH moment arm).
4. Converts that rotation to glenosim's ISB scapula frame (R_gs = R_rest^T R_mobl, R_rest the McClure 2001
   rest orientation, see src/geometry/frames.rs), runs `cargo run --release --example muscle_table --
   --rotations`, and prints both side by side (glenosim's head centre = MoBL-ARMS' GH centre, 24 mm head).
5. Writes the full table to <out>/comparison.csv and the per-muscle summary to stdout.

Muscle pairs: DELT1-deltoid_anterior, DELT2-deltoid_middle, DELT3-deltoid_posterior, SUPSP-supraspinatus,
INFSP-infraspinatus_middle, SUBSC-subscapularis_middle, TMIN-infraspinatus_inferior.
Moment-arm components are in glenosim's scapula frame: abduction = -r_x (about the scapula's posterior axis),
internal rotation = r_y, flexion = r_z.

Why they differ (expected, see the README next to this script):
- wrap surfaces: glenosim wraps every unit over the 24 mm implant head (30 mm for the deltoid), MoBL-ARMS uses
  anatomic-head ellipsoids/cylinders/tori with quadrant restrictions;
- the module6_7 model file differs from the MoBL-ARMS 4.1 point table glenosim's data come from
  (DELT1-P3, the DELT2 moving point on the clavicle instead of the humerus);
- glenosim attaches clavicle points (DELT1 origin) to the scapula rigidly, MoBL-ARMS moves the clavicle;
- glenosim drops MoBL-ARMS' moving/conditional points and the SUBSC via point, and lifts the SUBSC insertion
  (21 mm from the centre) onto the 24 mm head.
"""
import argparse
import csv
import io
import math
import os
import subprocess
import sys

import numpy as np

try:
    import opensim as osim
except ImportError:  # pragma: no cover
    sys.exit("compare.py: OpenSim is not installed; run `pip install opensim` (OpenSim 4.6) first")

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
PAIRS = [
    ("DELT1", "deltoid_anterior"),
    ("DELT2", "deltoid_middle"),
    ("DELT3", "deltoid_posterior"),
    ("SUPSP", "supraspinatus"),
    ("INFSP", "infraspinatus_middle"),
    ("SUBSC", "subscapularis_middle"),
    ("TMIN", "infraspinatus_inferior"),
]
HUMERUS_SIDE = {"humerus"}


def find_model():
    for cand in [
        os.environ.get("MOBL_ARMS_OSIM", ""),
        os.path.join(REPO, "..", "shared", "reference", "opensim", "MoBL_ARMS_module6_7_CMC.osim"),
        "/work/shared/reference/opensim/MoBL_ARMS_module6_7_CMC.osim",
    ]:
        if cand and os.path.isfile(cand):
            return cand
    sys.exit("compare.py: MoBL_ARMS_module6_7_CMC.osim not found; set MOBL_ARMS_OSIM")


def rot(axis, deg):
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# McClure 2001 rest orientation (src/geometry/frames.rs)
REST_INTERNAL = 35.0 - 10.775 * (35.725 - 35.0) / (25.0 - 10.775)
REST_UPWARD = 17.825 - 10.775 * (18.3 - 17.825) / (25.0 - 10.775)
REST_TILT = 3.325 - 10.775 * (4.65 - 3.325) / (25.0 - 10.775)
R_REST = rot("y", REST_INTERNAL) @ rot("x", -REST_UPWARD) @ rot("z", REST_TILT)


def mat(r):  # SimTK Rotation -> numpy
    return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])


def vec(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def load_model(path, tmpdir):
    text = open(path).read()
    text = text.replace("<Schutte1993Muscle_Deprecated", "<Thelen2003Muscle").replace(
        "</Schutte1993Muscle_Deprecated>", "</Thelen2003Muscle>"
    )
    os.makedirs(tmpdir, exist_ok=True)
    retyped = os.path.join(tmpdir, "mobl_thelen.osim")
    with open(retyped, "w") as f:
        f.write(text)
    osim.Logger.setLevelString("error")
    model = osim.Model(retyped)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    for name in ["elbow_flexion", "pro_sup", "deviation", "flexion"]:
        c = cs.get(name)
        c.setValue(state, 0.0)
        c.setLocked(state, True)
    return model, state


def frame_of_path_point(pp):
    return pp.getParentFrame().getName()


def opensim_pose(model, state, elv_deg, plane_deg):
    cs = model.getCoordinateSet()
    cs.get("shoulder_rot").setValue(state, 0.0, False)
    cs.get("elv_angle").setValue(state, math.radians(plane_deg), False)
    cs.get("shoulder_elv").setValue(state, math.radians(elv_deg), True)  # assembles the couplers
    model.realizePosition(state)
    scap = model.getBodySet().get("scapula").getTransformInGround(state)
    hum = model.getBodySet().get("humerus").getTransformInGround(state)
    r_s, r_h = mat(scap.R()), mat(hum.R())
    gh = vec(hum.p())
    r_mobl = r_s.T @ r_h
    r_glenosim = R_REST.T @ r_mobl
    rows = {}
    elv_coord = cs.get("shoulder_elv")
    for mname, _ in PAIRS:
        mus = model.getMuscles().get(mname)
        length = mus.getLength(state)
        path = mus.getGeometryPath().getCurrentPath(state)
        pts = [(frame_of_path_point(path.get(i)), vec(path.get(i).getLocationInGround(state))) for i in range(path.getSize())]
        # application point: a humerus-side point next to a non-humerus point
        app = None
        for i in range(len(pts) - 1):
            a, b = pts[i], pts[i + 1]
            if (a[0] in HUMERUS_SIDE) != (b[0] in HUMERUS_SIDE):
                hum_pt, other = (a, b) if a[0] in HUMERUS_SIDE else (b, a)
                app = (hum_pt[1], other[1])
                break
        if app is None:
            r_vec = np.full(3, np.nan)
        else:
            d = app[1] - app[0]
            d /= np.linalg.norm(d)
            r_ground = np.cross(app[0] - gh, d)
            r_vec = R_REST.T @ (r_s.T @ r_ground)
        ma_elv = mus.computeMomentArm(state, elv_coord)
        rows[mname] = dict(length_mm=1000 * length, r_mm=1000 * r_vec, ma_elv_mm=1000 * ma_elv,
                           path=[p[0] for p in pts])
    shaft = r_glenosim @ np.array([0.0, -1.0, 0.0])
    gh_elev = math.degrees(math.atan2(shaft[2], -shaft[1]))
    return r_glenosim, gh_elev, rows


def run_glenosim(rotations_csv):
    # the MoBL-ARMS unit set (no longer the default: validation/muscle_audit/README.md)
    cmd = ["cargo", "run", "--release", "--quiet", "--example", "muscle_table", "--", "--rotations", rotations_csv,
           "--muscles", "data/muscles_mobl_arms.toml"]
    out = subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True).stdout
    table = {}
    for row in csv.DictReader(io.StringIO(out)):
        table[(row["label"], row["unit"])] = row
    return table


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--step", type=float, default=10.0, help="shoulder_elv step, deg (0..150)")
    ap.add_argument("--plane", type=float, default=REST_INTERNAL, help="elv_angle, deg")
    ap.add_argument("--out", default=os.path.join(REPO, "target", "opensim_compare"))
    args = ap.parse_args()

    model, state = load_model(find_model(), args.out)
    angles = np.arange(0.0, 150.0 + 1e-9, args.step)
    poses = []
    for elv in angles:
        poses.append((elv,) + opensim_pose(model, state, elv, args.plane))
    rot_csv = os.path.join(args.out, "gh_rotations.csv")
    with open(rot_csv, "w") as f:
        f.write("label,r00,r01,r02,r10,r11,r12,r20,r21,r22\n")
        for elv, r, _, _ in poses:
            f.write(f"{elv:g}," + ",".join(f"{x:.12f}" for x in r.flatten()) + "\n")
    ours = run_glenosim(rot_csv)

    out_csv = os.path.join(args.out, "comparison.csv")
    header = ["shoulder_elv_deg", "gh_elevation_deg", "opensim_muscle", "glenosim_unit",
              "length_opensim_mm", "length_glenosim_mm",
              "abd_opensim_mm", "abd_glenosim_mm", "introt_opensim_mm", "introt_glenosim_mm",
              "flex_opensim_mm", "flex_glenosim_mm", "opensim_ma_shoulder_elv_mm", "glenosim_wrapped"]
    lines = []
    for elv, _, gh_elev, rows in poses:
        for mname, uname in PAIRS:
            o, g = rows[mname], ours[(f"{elv:g}", uname)]
            lines.append([elv, gh_elev, mname, uname, o["length_mm"], float(g["length_mm"]),
                          -o["r_mm"][0], float(g["abduction_mm"]), o["r_mm"][1], float(g["internal_rotation_mm"]),
                          o["r_mm"][2], float(g["flexion_mm"]), o["ma_elv_mm"], g["wrapped"]])
    with open(out_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for l in lines:
            w.writerow([f"{x:.3f}" if isinstance(x, float) else x for x in l])

    print(f"OpenSim {osim.GetVersion()}, model {os.path.basename(find_model())} (muscles re-typed Thelen2003Muscle),")
    print(f"elv_angle = {args.plane:.2f} deg; lengths and moment arms in mm; moment-arm components in glenosim's scapula frame")
    print("(abd = -r_x abduction, rot = r_y internal rotation); OpenSim's values from its own path points.\n")
    fmt = "{:>5} {:>6} {:<6} {:>7} {:>7} {:>6} | {:>6} {:>6} | {:>6} {:>6} | {:>7}"
    print(fmt.format("elv", "GH", "muscle", "L_osim", "L_glen", "dL", "abd_o", "abd_g", "rot_o", "rot_g", "osimMA"))
    for l in lines:
        if int(round(l[0])) % 30 == 0:
            print(fmt.format(f"{l[0]:.0f}", f"{l[1]:.1f}", l[2], f"{l[4]:.1f}", f"{l[5]:.1f}", f"{l[5]-l[4]:+.1f}",
                             f"{l[6]:.1f}", f"{l[7]:.1f}", f"{l[8]:.1f}", f"{l[9]:.1f}", f"{l[12]:.1f}"))
    print("\nsummary over the sweep (glenosim - OpenSim): mean and max |difference|")
    print("{:<7} {:>12} {:>12} {:>14} {:>14}".format("muscle", "dL mean", "dL max", "d_abd mean", "d_abd max"))
    for mname, _ in PAIRS:
        sel = [l for l in lines if l[2] == mname]
        dl = np.array([l[5] - l[4] for l in sel])
        da = np.array([l[7] - l[6] for l in sel])
        print("{:<7} {:>12.1f} {:>12.1f} {:>14.1f} {:>14.1f}".format(mname, dl.mean(), np.abs(dl).max(), da.mean(), np.abs(da).max()))
    print(f"\nfull table: {out_csv}")


if __name__ == "__main__":
    main()
