#!/usr/bin/env python3
"""Write data/muscles_default.toml: glenosim's muscle units copied from the thoracoscapular model (TSM).

    python3 validation/muscle_audit/derive_tsm_units.py [--deltoid-wrap cylinder|head|none] [--out data/muscles_tsm.toml]

Needs OpenSim 4.6 (`pip install opensim`) only to place the anterior deltoid's clavicle origin on the scapula at
the model's default pose (AC point constraint assembled); every other number is read from the .osim file as is.
The model: TSM_subject_noWeight.osim (Seth et al. 2019, Front Neurorobot 13:90; as modified by Belli et al. 2023,
PLoS ONE 18:e0295003; CC BY 4.0).

Rules (each is also written next to the numbers in the TOML):
- points: the TSM path points in metres -> mm, frame = "tsm" (scapula points converted by glenosim,
  src/geometry/frames.rs; humerus points relative to the GH centre, as they are);
- wrap: glenosim allows one wrap surface on the joint-crossing segment. Cuff: the implant head (offset 0); it
  replaces the TSM humeral-head spheres hhead (25.3 mm) and hheadsupraTminor (24.2 mm) and the hheadInfra
  ellipsoid, all within 1-6 mm of the GH centre; the scapula-fixed cylinders Infra and Subscapuralis (where the
  muscle belly passes the scapular neck, on the scapula side of the path) are left out. Deltoid: the TSM wraps
  it over `deltsca`, an ellipsoid fixed to the scapula, which barely touches the path: the TSM deltoid's line
  passes 21-23 mm from the GH centre at 0-20 deg of elevation, i.e. through the humeral head. Here it wraps over
  the implant head (--deltoid-wrap head, the default, offset 0 mm), so that it cannot pass through the head: the
  moment arms stay within 3.5 mm of the TSM's (validation/muscle_audit/README.md). Alternatives for comparison:
  a scapula-fixed cylinder along the ellipsoid's longest axis, radius = mean of the other two semi-axes
  (--deltoid-wrap cylinder; it never touches the path), or a straight deltoid (none, = the TSM within 4.6 mm);
- PCSA: Garner & Pandy (EPFL data, shared reference pcsa_fmax_summary.csv) per muscle, shared between the TSM parts
  of a muscle in proportion to their TSM max_isometric_force; specific tension 33 N/cm2 (EPFL Fmax0/PCSA0);
- fibre parameters: the TSM ones (optimal fibre length, tendon slack length, pennation), consistent with the copied
  path lengths.
"""
import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
MODEL = None
for cand in [os.path.join(REPO, "..", "shared", "reference", "thoracoscapular", "TSM_subject_noWeight.osim"),
             "/work/shared/reference/thoracoscapular/TSM_subject_noWeight.osim"]:
    if os.path.isfile(cand):
        MODEL = cand
        break
if MODEL is None:
    sys.exit("derive_tsm_units.py: TSM_subject_noWeight.osim not found")

# glenosim unit, TSM muscle, Garner & Pandy muscle (PCSA cm2), TSM parts sharing it
UNITS = [
    ("subscapularis_superior", "Subscapularis_S", "SUBSC", 35.69, ["Subscapularis_S", "Subscapularis_M", "Subscapularis_I"]),
    ("subscapularis_middle", "Subscapularis_M", "SUBSC", 35.69, ["Subscapularis_S", "Subscapularis_M", "Subscapularis_I"]),
    ("subscapularis_inferior", "Subscapularis_I", "SUBSC", 35.69, ["Subscapularis_S", "Subscapularis_M", "Subscapularis_I"]),
    ("supraspinatus_anterior", "Supraspinatus_A", "SUPSP", 20.84, ["Supraspinatus_A", "Supraspinatus_P"]),
    ("supraspinatus_posterior", "Supraspinatus_P", "SUPSP", 20.84, ["Supraspinatus_A", "Supraspinatus_P"]),
    ("infraspinatus_superior", "Infraspinatus_S", "INFSP", 33.32, ["Infraspinatus_S", "Infraspinatus_I"]),
    ("infraspinatus_inferior", "Infraspinatus_I", "INFSP", 33.32, ["Infraspinatus_S", "Infraspinatus_I"]),
    ("teres_minor", "TeresMinor", "TMIN", 6.77, ["TeresMinor"]),
    ("deltoid_anterior", "DeltoideusClavicle_A", "DELT_ANT", 8.41, ["DeltoideusClavicle_A"]),
    ("deltoid_middle", "DeltoideusScapula_M", "DELT_MID", 56.38, ["DeltoideusScapula_M"]),
    ("deltoid_posterior", "DeltoideusScapula_P", "DELT_POST", 17.19, ["DeltoideusScapula_P"]),
]


def body_xyz(a, b, c):
    """OpenSim body-fixed x-y-z rotation."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def floats(text):
    return [float(x) for x in text.split()]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--deltoid-wrap", choices=["cylinder", "head", "none"], default="head")
    ap.add_argument("--deltoid-head-offset-mm", type=float, default=0.0,
                    help="with --deltoid-wrap head: added to the implant head radius, mm")
    ap.add_argument("--out", default=os.path.join(REPO, "data", "muscles_default.toml"))
    args = ap.parse_args()

    root = ET.parse(MODEL).getroot()
    muscles = {m.get("name"): m for m in root.iter("Millard2012EquilibriumMuscle")}
    deltsca = next(w for w in root.iter("WrapEllipsoid") if w.get("name") == "deltsca")
    e_rot = body_xyz(*floats(deltsca.find("xyz_body_rotation").text))
    e_centre = np.array(floats(deltsca.find("translation").text)) * 1000
    e_dims = np.array(floats(deltsca.find("dimensions").text)) * 1000
    long_axis = int(np.argmax(e_dims))
    others = [e_dims[k] for k in range(3) if k != long_axis]
    cyl_axis = e_rot[:, long_axis]
    cyl_radius = float(np.mean(others))

    # the clavicle origin of the anterior deltoid on the scapula, at the model's default pose
    import opensim as osim
    osim.Logger.setLevelString("error")
    model = osim.Model(MODEL)
    state = model.initSystem()
    model.assemble(state)
    clav = model.getBodySet().get("clavicle")
    scap = model.getBodySet().get("scapula")

    def clavicle_to_scapula(p_m):
        v = clav.findStationLocationInAnotherFrame(state, osim.Vec3(*p_m), scap)
        return np.array([v.get(0), v.get(1), v.get(2)]) * 1000

    fmax = {n: float(m.find("max_isometric_force").text) for n, m in muscles.items()}
    out = []
    out.append("""# glenosim muscle units copied from the thoracoscapular shoulder model (TSM): the default set.
#
# ---------------------------------------------------------------------------------------------
# Geometry and fibre parameters: TSM_subject_noWeight.osim, the thoracoscapular shoulder model of
# Seth A, Dong M, Matias R, Delp SL. Front Neurorobot 2019;13:90, as modified and distributed by
# Belli I, Joshi S, Prendergast JM, Beck I, Della Santina C, Peternel L, Seth A. PLoS ONE
# 2023;18(11):e0295003 (rmr-solver repository), licensed CC BY 4.0. Cite both wherever these
# numbers are used. PCSA: Garner & Pandy as used in the EPFL shoulder model data (numbers only;
# shared reference pcsa_fmax_summary.csv); specific tension 33 N/cm2 (its Fmax0/PCSA0).
# ---------------------------------------------------------------------------------------------
#
# Written by validation/muscle_audit/derive_tsm_units.py (rules in its header); why this set is
# the default and how it compares with OpenSim: validation/muscle_audit/README.md.
# Frames: frame = "tsm". Scapula points: TSM scapula frame (m in the model, mm here), converted by
# glenosim to its ISB scapula frame from the model's aa/ts/ai markers with the TSM GH centre on
# the seated head centre (src/geometry/frames.rs). Humerus points: TSM humerus frame, relative
# to the GH centre, used as they are.
# Wraps: one surface per unit. Cuff: the implant head (offset 0) in place of the TSM head spheres
# hhead (25.3 mm) / hheadsupraTminor (24.2 mm) and the hheadInfra ellipsoid; the scapula-fixed
# cylinders Infra and Subscapuralis are left out. Deltoid: see each unit.
# PCSA of a TSM part: the muscle's Garner & Pandy PCSA times the part's share of the TSM
# max_isometric_force of that muscle's parts.
""")
    for unit, tsm_name, gp, pcsa, parts in UNITS:
        m = muscles[tsm_name]
        pts = []
        for pp in m.iter("PathPoint"):
            frame = pp.find("socket_parent_frame").text.split("/")[-1]
            loc = floats(pp.find("location").text)
            pts.append((pp.get("name"), frame, loc))
        for bad in ("MovingPathPoint", "ConditionalPathPoint"):
            if any(True for _ in m.iter(bad)):
                sys.exit(f"{tsm_name}: has a {bad}; not handled")
        share = fmax[tsm_name] / sum(fmax[p] for p in parts)
        lines = [f"\n[[muscle]]", f'name = "{unit}"']

        def point(name, frame, loc):
            if frame == "clavicle":
                p = clavicle_to_scapula(loc)
                note = (f"# {name} clavicle ({loc[0]:.5f}, {loc[1]:.5f}, {loc[2]:.5f}) m, placed on the scapula at the "
                        "TSM default pose (AC constraint assembled; glenosim has no clavicle)")
                return note, "scapula", p
            return f"# {name} {frame} ({loc[0]:.5f}, {loc[1]:.5f}, {loc[2]:.5f}) m", frame, np.array(loc) * 1000

        fmt = lambda body, p: f'{{ body = "{body}", frame = "tsm", position_mm = [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] }}'
        note, body, p = point(*pts[0])
        lines += [note, f"origin = {fmt(body, p)}"]
        if len(pts) > 2:
            lines.append("via = [")
            for v in pts[1:-1]:
                note, body, p = point(*v)
                lines += [f"  {note}", f"  {fmt(body, p)},"]
            lines.append("]")
        note, body, p = point(*pts[-1])
        lines += [note, f"insertion = {fmt(body, p)}"]
        wraps = [w.find("wrap_object").text for w in m.iter("PathWrap")]
        if unit.startswith("deltoid"):
            if args.deltoid_wrap == "cylinder":
                c, a = e_centre, cyl_axis
                lines.append(f"# TSM wraps over the scapula-fixed ellipsoid deltsca (semi-axes {e_dims[0]:.1f}, "
                             f"{e_dims[1]:.1f}, {e_dims[2]:.1f} mm): here a scapula-fixed cylinder along its longest "
                             f"axis, radius = mean of the other two semi-axes")
                lines.append(f'wrap = [{{ kind = "cylinder", body = "scapula", frame = "tsm", centre_mm = [{c[0]:.3f}, '
                             f'{c[1]:.3f}, {c[2]:.3f}], axis = [{a[0]:.5f}, {a[1]:.5f}, {a[2]:.5f}], '
                             f'radius_mm = {cyl_radius:.3f} }}]')
            elif args.deltoid_wrap == "head":
                off = args.deltoid_head_offset_mm
                lines.append(f"# TSM wraps over the scapula-fixed ellipsoid deltsca, which barely touches the path (its line then")
                lines.append(f"# passes through the humeral head at 0-20 deg); here the implant head + {off:g} mm, which it cannot")
                lines.append("# pass through (moment arms within 3.5 mm of the TSM's: validation/muscle_audit/README.md)")
                lines.append(f'wrap = [{{ kind = "humeral_head", radius_offset_mm = {off:.1f} }}]')
            else:
                lines.append("# TSM wraps over the scapula-fixed ellipsoid deltsca; here no wrap (straight)")
        else:
            lines.append(f"# TSM wraps: {', '.join(wraps)}; here the implant head")
            lines.append('wrap = [{ kind = "humeral_head", radius_offset_mm = 0.0 }]')
        part = pcsa * share
        share_note = "" if len(parts) == 1 else f" x {share:.4f} (TSM Fmax {fmax[tsm_name]:.1f} N of {sum(fmax[p] for p in parts):.1f} N)"
        lines.append(f"pcsa_cm2 = {part:.3f}                 # {gp} PCSA {pcsa} cm2 (Garner & Pandy via EPFL){share_note}")
        lines.append("specific_tension_n_per_cm2 = 33.0    # EPFL Fmax0/PCSA0")
        lopt = float(m.find("optimal_fiber_length").text) * 1000
        lts = float(m.find("tendon_slack_length").text) * 1000
        pen = math.degrees(float(m.find("pennation_angle_at_optimal").text))
        lines.append(f"optimal_fibre_length_mm = {lopt:.2f}     # TSM {tsm_name} optimal_fiber_length {lopt / 1000:.5f} m")
        lines.append(f"tendon_slack_length_mm = {lts:.2f}      # TSM {tsm_name} tendon_slack_length {lts / 1000:.5f} m")
        lines.append(f"pennation_deg = {pen:.2f}                 # TSM {tsm_name} pennation_angle_at_optimal")
        lines.append('force_length = { kind = "thelen2003" }')
        out.append("\n".join(lines) + "\n")
    with open(args.out, "w") as f:
        f.write("".join(out))
    print(f"wrote {args.out} (deltoid wrap: {args.deltoid_wrap})")


if __name__ == "__main__":
    main()
