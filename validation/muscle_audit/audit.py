#!/usr/bin/env python3
"""Muscle-geometry audit: moment arms and lines of action of glenosim's muscle units against OpenSim 4.6 on
MoBL-ARMS and on the thoracoscapular model (TSM), at the same glenohumeral rotations.

One command, from the repository root, after `pip install opensim` (numpy comes with it):

    python3 validation/muscle_audit/audit.py   [--step 10] [--out validation/muscle_audit]

What it does
1. Asks glenosim for the glenohumeral (GH) rotations of its default sweep (scapular-plane abduction 0-150 deg,
   McClure 2001 rhythm): `cargo run --release --example muscle_table -- --dump-rotations`.
2. For each OpenSim model, finds at every pose the model coordinates that put the humerus in the scapula at
   exactly that rotation (Newton on the joint coordinates, OpenSim in the loop; residual < 1e-6 rad, 6e-5 deg: the couplers are assembled by OpenSim to about that accuracy):
   - MoBL-ARMS (module6_7 file, muscles re-typed Thelen2003Muscle as in validation/opensim/compare.py):
     elv_angle, shoulder_elv, shoulder_rot (the scapula/clavicle follow shoulder_elv through the couplers);
     its scapula frame is converted to glenosim's ISB frame with R_rest (src/geometry/frames.rs);
   - TSM (TSM_subject_noWeight.osim, Seth et al. 2019 / Belli et al. 2023): plane_elv, shoulder_elv, axial_rot,
     thorax/clavicle/scapula coordinates at the model defaults; its scapula frame is converted to the ISB axes
     built from its own aa/ts/ai markers (the same construction as src/geometry/frames.rs, `tsm_*`).
3. Reads from OpenSim, per muscle, the application point a on the humerus (the last path point on the humerus
   or on a humerus wrap surface, next to a scapula/clavicle-side point) and the line of action d from a to that
   neighbour; moment arm r = (a - c) x d about the GH centre c. Everything in glenosim's scapula frame.
4. Runs glenosim's units at the same rotations (`muscle_table --rotations`, default set and, if present,
   data/muscles_mobl_arms.toml), and writes one long table, `audit.csv`: per pose, model/unit, the moment arms
   (abduction = -r_x, internal rotation = r_y, flexion = r_z, mm), and the line of action split in the
   anatomical glenoid axes of glenosim (normal n of src/geometry/frames.rs): compression = -d.n, shear SI = d.y_g
   (+ superior), shear AP = d.x_g (+ anterior), angle to -n.
5. Writes `agreement.csv` (per glenosim unit vs the OpenSim muscle whose geometry it copies: mean/max moment-arm
   differences over the sweep), `opensim_pins.csv` (OpenSim's numbers at a few poses, read by the Rust test
   tests/muscle_audit.rs, which does not need OpenSim), and figures (PNG) if matplotlib is importable.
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
    sys.exit("audit.py: OpenSim is not installed; run `pip install opensim` (OpenSim 4.6) first")

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
SHARED = [os.path.join(REPO, "..", "shared", "reference"), "/work/shared/reference"]


def shared(*parts):
    for base in SHARED:
        p = os.path.join(base, *parts)
        if os.path.isfile(p):
            return p
    sys.exit(f"audit.py: {os.path.join(*parts)} not found under {SHARED}")


def rot(axis, deg):
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# McClure 2001 rest orientation and the anatomical glenoid (src/geometry/frames.rs)
REST_INTERNAL = 35.0 - 10.775 * (35.725 - 35.0) / (25.0 - 10.775)
REST_UPWARD = 17.825 - 10.775 * (18.3 - 17.825) / (25.0 - 10.775)
REST_TILT = 3.325 - 10.775 * (4.65 - 3.325) / (25.0 - 10.775)
R_REST = rot("y", REST_INTERNAL) @ rot("x", -REST_UPWARD) @ rot("z", REST_TILT)
R_ANAT = rot("y", 18.1537) @ rot("x", 3.3354)  # columns: glenoid x (anterior), y (superior), z (normal)


def mat(r):
    return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])


def vec(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def split(d):
    """Line of action d (scapula frame) in anatomical glenoid axes: compression, SI, AP, angle to -n."""
    g = R_ANAT.T @ d
    comp = -g[2]
    return comp, g[1], g[0], math.degrees(math.acos(max(-1.0, min(1.0, comp))))


def rot_log(r):
    """Rotation vector of r (small-angle safe)."""
    c = max(-1.0, min(1.0, (np.trace(r) - 1) / 2))
    th = math.acos(c)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return w * (0.5 if th < 1e-8 else th / (2 * math.sin(th)))


class Model:
    """An OpenSim model with a way to set the GH rotation and to read muscle geometry in glenosim frames."""

    def __init__(self, name, path, coords, scap_to_isb, muscles, retype=False, lock=()):
        self.name = name
        text = open(path).read()
        if retype:
            text = text.replace("<Schutte1993Muscle_Deprecated", "<Thelen2003Muscle").replace(
                "</Schutte1993Muscle_Deprecated>", "</Thelen2003Muscle>")
        tmp = os.path.join("/tmp", f"glenosim_audit_{name}.osim")
        with open(tmp, "w") as f:
            f.write(text)
        osim.Logger.setLevelString("error")
        self.model = osim.Model(tmp)
        self.state = self.model.initSystem()
        cs = self.model.getCoordinateSet()
        for c in lock:
            cs.get(c).setValue(self.state, 0.0)
            cs.get(c).setLocked(self.state, True)
        self.coords = [cs.get(c) for c in coords]
        self.scap_to_isb = scap_to_isb  # maps model-scapula vectors to ISB scapula (glenosim) axes
        self.muscles = muscles
        self.q = np.array([c.getValue(self.state) for c in self.coords])

    def set_q(self, q):
        for c, v in zip(self.coords[:-1], q[:-1]):
            c.setValue(self.state, float(v), False)
        self.coords[-1].setValue(self.state, float(q[-1]), True)
        self.model.realizePosition(self.state)

    def gh_rotation(self):
        """Humerus -> scapula rotation in glenosim axes (humerus frame as in the model)."""
        b = self.model.getBodySet()
        rs = mat(b.get("scapula").getTransformInGround(self.state).R())
        rh = mat(b.get("humerus").getTransformInGround(self.state).R())
        return self.scap_to_isb @ rs.T @ rh

    def solve(self, target):
        """Damped Gauss-Newton on the joint coordinates (the YXY-like GH chains of both models are singular at
        zero elevation, where only the sum of the two axial angles matters: the damping picks the smallest step)."""
        q = self.q.copy()
        elv = self.coords[-1]
        if abs(q[-1]) < math.radians(3.0):  # leave the singular configuration before iterating
            q[-1] = math.radians(5.0)
        for _ in range(60):
            self.set_q(q)
            res = rot_log(self.gh_rotation().T @ target)
            if np.linalg.norm(res) < 1e-10:
                break
            jac = np.zeros((3, 3))
            for k in range(3):
                dq = q.copy()
                dq[k] += 1e-6
                self.set_q(dq)
                jac[:, k] = (rot_log(self.gh_rotation().T @ target) - res) / 1e-6
            step = -np.linalg.solve(jac.T @ jac + 1e-9 * np.eye(3), jac.T @ res)
            n = np.linalg.norm(step)
            q = q + (step if n < 0.3 else step * 0.3 / n)
        self.set_q(q)
        err = np.linalg.norm(rot_log(self.gh_rotation().T @ target))
        if err > 1e-6:
            sys.exit(f"audit.py: {self.name}: GH rotation not reached (residual {err:.2e} rad, {elv.getName()})")
        self.q = q
        return q

    def muscle_rows(self):
        b = self.model.getBodySet()
        rs = mat(b.get("scapula").getTransformInGround(self.state).R())
        gh = vec(b.get("humerus").getTransformInGround(self.state).p())
        to_g = lambda v: self.scap_to_isb @ (rs.T @ v)
        rows = {}
        for m in self.muscles:
            mus = self.model.getMuscles().get(m)
            path = mus.getGeometryPath().getCurrentPath(self.state)
            pts = []
            for i in range(path.getSize()):
                p = path.get(i)
                pts.append((p.getParentFrame().getName(), vec(p.getLocationInGround(self.state))))
            app = None
            for i in range(len(pts) - 1):
                (fa, pa), (fb, pb) = pts[i], pts[i + 1]
                if (fa == "humerus") != (fb == "humerus"):
                    app = (pa, pb) if fa == "humerus" else (pb, pa)
                    break
            d = app[1] - app[0]
            d /= np.linalg.norm(d)
            r = np.cross(app[0] - gh, d)
            rows[m] = dict(length_mm=1000 * mus.getLength(self.state), r=1000 * to_g(r), d=to_g(d))
        return rows


def tsm_isb_axes(model):
    """ISB scapula axes (Wu et al. 2005) from the TSM's aa, ts, ai markers, as columns in its scapula frame."""
    ms = model.getMarkerSet()
    loc = lambda n: vec(ms.get(n).get_location())
    aa, ts, ai = loc("aa"), loc("ts"), loc("ai")
    z = (aa - ts) / np.linalg.norm(aa - ts)
    x = np.cross(ts - ai, aa - ai)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


MOBL_MUSCLES = ["DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN"]
TSM_MUSCLES = ["DeltoideusClavicle_A", "DeltoideusScapula_M", "DeltoideusScapula_P", "Supraspinatus_A",
               "Supraspinatus_P", "Infraspinatus_S", "Infraspinatus_I", "TeresMinor", "Subscapularis_S",
               "Subscapularis_M", "Subscapularis_I"]
# glenosim unit -> (model, muscle) whose geometry it copies, per unit set
COPIES = {
    "mobl_arms": {"deltoid_anterior": "DELT1", "deltoid_middle": "DELT2", "deltoid_posterior": "DELT3",
                  "supraspinatus": "SUPSP", "infraspinatus_middle": "INFSP", "subscapularis_middle": "SUBSC",
                  "infraspinatus_inferior": "TMIN"},
    "tsm": {"deltoid_anterior": "DeltoideusClavicle_A", "deltoid_middle": "DeltoideusScapula_M",
            "deltoid_posterior": "DeltoideusScapula_P", "supraspinatus_anterior": "Supraspinatus_A",
            "supraspinatus_posterior": "Supraspinatus_P", "infraspinatus_superior": "Infraspinatus_S",
            "infraspinatus_inferior": "Infraspinatus_I", "teres_minor": "TeresMinor",
            "subscapularis_superior": "Subscapularis_S", "subscapularis_middle": "Subscapularis_M",
            "subscapularis_inferior": "Subscapularis_I"},
}
SET_FILES = {"mobl_arms": "data/muscles_mobl_arms.toml"}


def glenosim_table(rot_csv, muscles_file=None):
    cmd = ["cargo", "run", "--release", "--quiet", "--example", "muscle_table", "--", "--rotations", rot_csv]
    if muscles_file:
        cmd += ["--muscles", muscles_file]
    out = subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True).stdout
    return list(csv.DictReader(io.StringIO(out)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--step", type=float, default=10.0, help="elevation step of the audit, deg (0..150)")
    ap.add_argument("--out", default=HERE)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)

    all_rot = os.path.join("/tmp", "glenosim_audit_rotations_all.csv")
    subprocess.run(["cargo", "run", "--release", "--quiet", "--example", "muscle_table", "--", "--dump-rotations",
                    all_rot], cwd=REPO, check=True)
    poses = []
    for row in csv.DictReader(open(all_rot)):
        elev = float(row["label"])
        if abs(elev / args.step - round(elev / args.step)) < 1e-9:
            poses.append((elev, np.array([float(row[f"r{i}{j}"]) for i in range(3) for j in range(3)]).reshape(3, 3)))
    rot_csv = os.path.join(args.out, "gh_rotations.csv")
    with open(rot_csv, "w") as f:
        f.write("label,r00,r01,r02,r10,r11,r12,r20,r21,r22\n")
        for elev, r in poses:
            f.write(f"{elev:g}," + ",".join(f"{x:.12f}" for x in r.flatten()) + "\n")

    mobl = Model("mobl_arms", shared("opensim", "MoBL_ARMS_module6_7_CMC.osim"),
                 ["elv_angle", "shoulder_rot", "shoulder_elv"], R_REST.T, MOBL_MUSCLES, retype=True,
                 lock=["elbow_flexion", "pro_sup", "deviation", "flexion"])
    tsm_path = shared("thoracoscapular", "TSM_subject_noWeight.osim")
    probe = osim.Model(tsm_path)
    r_isb = tsm_isb_axes(probe)
    tsm = Model("tsm", tsm_path, ["plane_elv", "axial_rot", "shoulder_elv"], r_isb.T, TSM_MUSCLES)

    lines = []  # pose, source, set, unit/muscle, length, abd, rot, flex, comp, si, ap, angle
    for model, to_model in [(mobl, lambda r: r), (tsm, lambda r: r)]:
        for elev, r in poses:
            model.solve(to_model(r))
            for m, row in model.muscle_rows().items():
                c, si, apc, ang = split(row["d"])
                lines.append([elev, f"opensim_{model.name}", model.name, m, row["length_mm"], -row["r"][0],
                              row["r"][1], row["r"][2], c, si, apc, ang])

    sets = [("default", None)] + [(k, v) for k, v in SET_FILES.items() if os.path.isfile(os.path.join(REPO, v))]
    for set_name, path in sets:
        for row in glenosim_table(rot_csv, path):
            d = np.array([float(row["d_x"]), float(row["d_y"]), float(row["d_z"])])
            c, si, apc, ang = split(d)
            lines.append([float(row["label"]), "glenosim", set_name, row["unit"], float(row["length_mm"]),
                          float(row["abduction_mm"]), float(row["internal_rotation_mm"]), float(row["flexion_mm"]),
                          c, si, apc, ang])

    header = ["elevation_deg", "source", "set", "muscle", "length_mm", "abduction_mm", "internal_rotation_mm",
              "flexion_mm", "compression", "shear_si", "shear_ap", "angle_to_normal_deg"]
    with open(os.path.join(args.out, "audit.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for l in lines:
            w.writerow([f"{x:.4f}" if isinstance(x, float) else x for x in l])

    # agreement of every glenosim unit with the OpenSim muscle whose geometry it copies
    index = {(l[0], l[1], l[2], l[3]): l for l in lines}
    agree = []
    for set_name, _ in sets:
        base = set_name if set_name != "default" else DEFAULT_SET
        for unit, m in COPIES[base].items():
            diffs = []
            for elev, _ in poses:
                g = index.get((elev, "glenosim", set_name, unit))
                o = index.get((elev, f"opensim_{base}", base, m))
                if g is None or o is None:
                    continue
                diffs.append([g[k] - o[k] for k in (5, 6, 7)] + [g[11] - o[11]])
            if not diffs:
                continue
            d = np.array(diffs)
            agree.append([set_name, unit, f"{base}:{m}"] + [f"{v:.2f}" for v in
                         (np.abs(d[:, 0]).mean(), np.abs(d[:, 0]).max(), np.abs(d[:, 1]).mean(), np.abs(d[:, 1]).max(),
                          np.abs(d[:, 2]).mean(), np.abs(d[:, 2]).max(), np.abs(d[:, 3]).mean(), np.abs(d[:, 3]).max())])
    with open(os.path.join(args.out, "agreement.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["set", "unit", "copies", "abd_mean_abs_mm", "abd_max_abs_mm", "rot_mean_abs_mm", "rot_max_abs_mm",
                    "flex_mean_abs_mm", "flex_max_abs_mm", "angle_mean_abs_deg", "angle_max_abs_deg"])
        w.writerows(agree)

    # OpenSim's numbers at a few poses, for the Rust test (no OpenSim at CI time)
    with open(os.path.join(args.out, "opensim_pins.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["elevation_deg", "model", "muscle", "abduction_mm", "internal_rotation_mm", "flexion_mm",
                    "compression", "shear_si", "shear_ap"])
        for l in lines:
            if l[1].startswith("opensim") and int(round(l[0])) in (0, 30, 60, 90, 120, 150):
                w.writerow([f"{l[0]:g}", l[2], l[3]] + [f"{x:.4f}" for x in (l[5], l[6], l[7], l[8], l[9], l[10])])

    print(f"OpenSim {osim.GetVersion()}; {len(poses)} poses; tables in {args.out}")
    fmt = "{:<10} {:<26} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}"
    for elev in (0, 30, 60, 90, 120):
        print(f"\n--- elevation {elev} deg: abd rot flex (mm) | compression shear_si shear_ap angle")
        for l in lines:
            if int(round(l[0])) == elev:
                print(fmt.format(l[2], l[3], *(f"{x:.1f}" for x in l[5:8]), *(f"{x:+.2f}" for x in l[8:11]),
                                 f"{l[11]:.0f}"))
    print("\nagreement (|glenosim - OpenSim| over the sweep, mean/max):")
    for a in agree:
        print("  ", " ".join(a))
    try:
        figures(lines, args.out)
    except ImportError:
        print("matplotlib not installed: no figures (pip install matplotlib)")


DEFAULT_SET = "tsm" if os.path.isfile(os.path.join(REPO, "data", "muscles_default.toml")) and \
    "frame = \"tsm\"" in open(os.path.join(REPO, "data", "muscles_default.toml")).read() else "mobl_arms"


def figures(lines, out):
    """One PNG per quantity: rows = unit sets (default vs OpenSim TSM, MoBL-ARMS set vs OpenSim MoBL-ARMS), columns =
    deltoid, posterior cuff, subscapularis; each glenosim unit (solid) in the colour of the muscle it copies (dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = {}
    for l in lines:
        series.setdefault((l[1], l[2], l[3]), []).append(l)
    families = [("deltoid", ("deltoid",)), ("supraspinatus, infraspinatus, teres minor", ("supra", "infra", "teres")),
                ("subscapularis", ("subscap",))]
    rows = [("default", DEFAULT_SET), ("mobl_arms", "mobl_arms")]
    for qty, col, unit in [("abduction moment arm", 5, "mm"), ("compression share (-d.n)", 8, ""),
                           ("superior shear share (d.y_g)", 9, ""), ("anterior shear share (d.x_g)", 10, "")]:
        fig, axes = plt.subplots(len(rows), 3, figsize=(15, 8), sharex=True)
        for i, (set_name, base) in enumerate(rows):
            for j, (title, keys) in enumerate(families):
                ax = axes[i][j]
                pairs = [(u, m) for u, m in COPIES[base].items() if any(k in u for k in keys)]
                for k, (u, m) in enumerate(pairs):
                    colour = f"C{k}"
                    g = series.get(("glenosim", set_name, u), [])
                    o = series.get((f"opensim_{base}", base, m), [])
                    ax.plot([l[0] for l in g], [l[col] for l in g], "-", color=colour, lw=1.4, label=f"glenosim {u}")
                    ax.plot([l[0] for l in o], [l[col] for l in o], "--", color=colour, lw=1.2, label=f"OpenSim {m}")
                ax.set_title(f"{title}: {set_name} set vs OpenSim {base}", fontsize=9)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=5.5)
                if i == len(rows) - 1:
                    ax.set_xlabel("humerothoracic elevation (deg)")
            axes[i][0].set_ylabel(f"{qty} {unit}")
        fig.tight_layout()
        fname = qty.split(" (")[0].replace(" ", "_") + ".png"
        fig.savefig(os.path.join(out, fname), dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main()
