"""glenosim's kinematics of measured motions against OpenSim 4.6 (docs/MODEL.md §5.1).

Run from the repository root (needs `pip install opensim` and numpy):

    python3 validation/motion/compare.py [--reference DIR] [--model FILE]

For each motion of the thoracoscapular model (`DIR/motion/*.mot`, DIR by default the shared
reference folder `../shared/reference/thoracoscapular`), glenosim's example
`motion_kinematics` writes its rotations per frame; OpenSim loads the same model, reads the same
file with its own `TimeSeriesTable`, sets every coordinate of every frame (constraints not
enforced: the body poses of the coordinates, as glenosim computes them), and reports every
body's pose in ground and the markers' positions in ground. From the markers this script builds
the ISB frames itself (Wu et al. 2005), independently of glenosim's code:

    thorax:  y = mid(IJ, C7) - mid(PX, T8), z normal to (IJ, C7, mid(PX, T8)) to the right, x = y x z
    scapula: z = AA - TS, x normal to (AI, AA, TS) forward, y = z x x

and compares, as the angle of R_glenosim^T R_opensim:
  st  scapula -> thorax      F_t^T F_s
  gh  humerus -> scapula     F_s^T R_G,humerus   (glenosim's humerus = the model's humerus frame)
  sg  scapula -> ground      F_s
  tg  thorax -> ground       F_t
  each body's orientation in ground, and the distance between body origins (mm).

Writes `validation/motion/results.md` (the largest errors per motion) and
`validation/motion/opensim_frames.csv` (OpenSim's st, gh, sg and gravity in the scapula frame at a
few frames of every motion, with the coordinates of those frames as the .mot gives them), which
the Rust test `tests/motion_kinematics.rs` pins glenosim to.
"""

import argparse
import glob
import math
import os
import subprocess
import sys

import numpy as np
import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def unit(v):
    return v / np.linalg.norm(v)


def thorax_axes(ij, c7, t8, px):
    lower = 0.5 * (px + t8)
    y = unit(0.5 * (ij + c7) - lower)
    z = unit(np.cross(c7 - ij, lower - ij))
    return np.column_stack([np.cross(y, z), y, z])


def scapula_axes(aa, ts, ai):
    z = unit(aa - ts)
    x = unit(np.cross(ts - ai, aa - ai))
    return np.column_stack([x, np.cross(z, x), z])


def angle_deg(a, b):
    """Angle of the rotation a^T b, degrees, from |a - b|_F = 2 sqrt(2) sin(angle / 2): exact to
    rounding for small angles, where acos of the trace would resolve only ~1e-6 degree."""
    s = np.linalg.norm(a - b) / (2.0 * math.sqrt(2.0))
    return math.degrees(2.0 * math.asin(min(1.0, s)))


def mat(r):
    return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])


def vec(v):
    return np.array([v.get(i) for i in range(3)])


def opensim_frames(model_file, mot_file):
    """Per frame: time, coordinate values as in the file, OpenSim's rotations and body poses."""
    model = osim.Model(model_file)
    state = model.initSystem()
    table = osim.TimeSeriesTable(mot_file)
    in_degrees = table.getTableMetaDataString("inDegrees") == "yes"
    labels = list(table.getColumnLabels())
    coords = model.getCoordinateSet()
    markers = model.getMarkerSet()
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    g = vec(model.getGravity())
    g = g / np.linalg.norm(g)
    times = list(table.getIndependentColumn())
    out = []
    for r, t in enumerate(times):
        row = table.getRowAtIndex(r)
        values = [row[k] for k in range(len(labels))]
        for name, v in zip(labels, values):
            c = coords.get(name)
            rotational = c.getMotionType() == osim.Coordinate.Rotational
            c.setValue(state, math.radians(v) if (rotational and in_degrees) else v, False)
        model.realizePosition(state)
        m = {n: vec(markers.get(n).getLocationInGround(state)) for n in ["ij", "c7", "t8", "px", "aa", "ts", "ai"]}
        f_t = thorax_axes(m["ij"], m["c7"], m["t8"], m["px"])
        f_s = scapula_axes(m["aa"], m["ts"], m["ai"])
        poses = {b.getName(): (mat(b.getTransformInGround(state).R()), vec(b.getTransformInGround(state).p())) for b in bodies}
        r_hum = poses["humerus"][0]
        out.append({
            "time": t,
            "values": values,
            "st": f_t.T @ f_s,
            "gh": f_s.T @ r_hum,
            "sg": f_s,
            "tg": f_t,
            "g": f_s.T @ g,
            "bodies": poses,
        })
    return labels, out


def read_glenosim(csv_file):
    with open(csv_file) as f:
        header = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    col = {h: i for i, h in enumerate(header)}

    def rot(row, p):
        return np.array([[row[col[f"{p}_r{i}{j}"]] for j in range(3)] for i in range(3)])

    return col, rows, rot


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", default=os.path.join(ROOT, "..", "shared", "reference", "thoracoscapular"))
    ap.add_argument("--model", default=os.path.join(ROOT, "data", "thoracoscapular", "TSM_subject_noWeight.osim"))
    args = ap.parse_args()
    motions = sorted(glob.glob(os.path.join(args.reference, "motion", "*.mot")))
    if not motions:
        sys.exit(f"no .mot files in {args.reference}/motion")
    subprocess.run(["cargo", "build", "--release", "--quiet", "--example", "motion_kinematics"], cwd=ROOT, check=True)
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    exe = os.path.join(target, "release", "examples", "motion_kinematics")
    tmp = os.path.join(target, "motion_compare")
    os.makedirs(tmp, exist_ok=True)

    lines = [
        "# glenosim against OpenSim 4.6: kinematics of the thoracoscapular model's motions",
        "",
        f"`python3 validation/motion/compare.py` (OpenSim {osim.__version__}), model `data/thoracoscapular/"
        f"{os.path.basename(args.model)}`. Largest error over all frames, as the angle of R_glenosimᵀ R_OpenSim "
        "(degrees) and the distance between body origins (mm). st: scapula → thorax; gh: humerus → scapula; "
        "sg: scapula → ground; tg: thorax → ground; bodies: the largest over thorax, clavicle, scapula, humerus, "
        "ulna, radius and hand in ground; g: gravity in the scapula frame (angle, degrees).",
        "",
        "| motion | frames | st (°) | gh (°) | sg (°) | tg (°) | bodies (°) | origins (mm) | g (°) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    pinned = []
    worst = 0.0
    for mot in motions:
        name = os.path.splitext(os.path.basename(mot))[0]
        out_csv = os.path.join(tmp, f"{name}.csv")
        subprocess.run([exe, args.model, mot, out_csv], check=True)
        col, rows, rot = read_glenosim(out_csv)
        labels, ref = opensim_frames(args.model, mot)
        assert len(rows) == len(ref), f"{name}: {len(rows)} frames from glenosim, {len(ref)} from OpenSim"
        err = {k: 0.0 for k in ["st", "gh", "sg", "tg", "bodies", "origins", "g"]}
        for row, o in zip(rows, ref):
            assert abs(row[col["time_s"]] - o["time"]) < 1e-9
            for k in ["st", "gh", "sg", "tg"]:
                err[k] = max(err[k], angle_deg(rot(row, k), o[k]))
            g = np.array([row[col["g_x"]], row[col["g_y"]], row[col["g_z"]]])
            err["g"] = max(err["g"], math.degrees(2.0 * math.asin(min(1.0, np.linalg.norm(g - o["g"]) / 2.0))))
            for b, (r_b, p_b) in o["bodies"].items():
                err["bodies"] = max(err["bodies"], angle_deg(rot(row, b), r_b))
                p = np.array([row[col[f"{b}_{a}_m"]] for a in "xyz"])
                err["origins"] = max(err["origins"], 1000.0 * np.linalg.norm(p - p_b))
        worst = max(worst, max(err[k] for k in ["st", "gh", "sg", "tg", "bodies", "g"]))
        lines.append(
            f"| {name} | {len(rows)} | {err['st']:.1e} | {err['gh']:.1e} | {err['sg']:.1e} | {err['tg']:.1e} "
            f"| {err['bodies']:.1e} | {err['origins']:.1e} | {err['g']:.1e} |"
        )
        elv = labels.index("shoulder_elv")
        peak = max(range(len(ref)), key=lambda i: ref[i]["values"][elv])
        for i in sorted({0, len(ref) // 3, peak, len(ref) - 1}):
            pinned.append((name, labels, ref[i]))
        print(name, {k: f"{v:.2e}" for k, v in err.items()})

    lines += [
        "",
        f"Largest orientation error over every motion and frame: {worst:.1e}° (the issue's limit: 0.1°). "
        "Both sides evaluate the same closed-form joint transforms in double precision, so what is left is rounding.",
        "",
    ]
    with open(os.path.join(HERE, "results.md"), "w") as f:
        f.write("\n".join(lines))

    labels = pinned[0][1]
    with open(os.path.join(HERE, "opensim_frames.csv"), "w") as f:
        f.write("# OpenSim 4.6 orientations at pinned frames of the thoracoscapular motions (shared reference data,\n")
        f.write("# Seth et al. 2019 / Belli et al. 2023, CC BY 4.0), written by validation/motion/compare.py.\n")
        f.write("# Coordinates as in the .mot (degrees, metres); st, gh, sg row-major; g = gravity in the scapula frame.\n")
        head = ["motion", "time_s"] + labels
        for k in ["st", "gh", "sg"]:
            head += [f"{k}_r{i}{j}" for i in range(3) for j in range(3)]
        head += ["g_x", "g_y", "g_z"]
        f.write(",".join(head) + "\n")
        for name, lab, o in pinned:
            assert lab == labels
            cells = [name, repr(o["time"])] + [repr(v) for v in o["values"]]
            for k in ["st", "gh", "sg"]:
                cells += [repr(float(x)) for x in o[k].flatten()]
            cells += [repr(float(x)) for x in o["g"]]
            f.write(",".join(cells) + "\n")
    print(f"worst orientation error {worst:.2e} deg")
    if worst > 0.1:
        sys.exit("FAILED: above 0.1 degree")


if __name__ == "__main__":
    main()
