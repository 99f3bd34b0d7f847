#!/usr/bin/env python3
"""Hertz check of glenosim's contact engine (docs/MODEL.md section 11).

A rigid sphere (R1 = 24 mm) in a conforming spherical cavity (R2 = 30 or 34 mm: radial
mismatch 6 or 10 mm) of a thick polyethylene implant (E = 500 MPa, nu = 0.4), three axial
loads each. Hertz, for a half-space:

    R_eff = R1 R2 / (R2 - R1),  E* = E / (1 - nu^2),
    a = (3 F R_eff / (4 E*))^(1/3),  p0 = 3 F / (2 pi a^2),  delta = a^2 / R_eff

The implant is a cone-cut spherical layer 150 mm thick (more than 25 contact radii) meshed by
Gmsh (thick_implant.geo: linear tets, graded from h_contact at the contact to 15 mm far
away), its back bonded to rigid bone. A half-space has no back: the rigid back removes the
half-space's displacement at the depth t of the back face, which by Boussinesq's point-load
solution is u_z(t) = F (1 + nu)(3 - 2 nu) / (2 pi E t) (about 2 % of delta here). The table
shows the approach against delta and against delta - u_z(t).

Contact radius from glenosim's contact area: a = sqrt(area / pi).

Usage: python3 validation/hertz/run.py [--h-contact 0.3] [--glenosim PATH]
Needs gmsh on the PATH (Debian package `gmsh`) and a release build of glenosim.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

E_MPA, NU, R_HEAD = 500.0, 0.4, 24.0
THICKNESS, RIM_HALF = 150.0, 24.0
LOADS_N = [250.0, 500.0, 1000.0]
GLENOID_RADII = [30.0, 34.0]


def hertz(force_n, r_head, r_glenoid):
    r_eff = r_head * r_glenoid / (r_glenoid - r_head)
    e_star = E_MPA / (1 - NU**2)
    a = (3 * force_n * r_eff / (4 * e_star)) ** (1 / 3)
    return a, 3 * force_n / (2 * math.pi * a * a), a * a / r_eff


def boussinesq_uz(force_n, depth_mm):
    return force_n * (1 + NU) * (3 - 2 * NU) / (2 * math.pi * E_MPA * depth_mm)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--h-contact", type=float, default=0.3, help="element size at the contact (mm)")
    ap.add_argument("--glenosim", default=os.path.join(ROOT, "target", "release", "glenosim"))
    args = ap.parse_args()
    if shutil.which("gmsh") is None:
        print("gmsh not found: install it (apt-get install gmsh); skipping the Hertz check")
        return 0
    if not os.path.exists(args.glenosim):
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    work = tempfile.mkdtemp(prefix="glenosim-hertz-")
    rows = []
    for r_glenoid in GLENOID_RADII:
        a_max = hertz(max(LOADS_N), R_HEAD, r_glenoid)[0]
        msh = os.path.join(work, f"thick_R{r_glenoid:g}.msh")
        t0 = time.time()
        subprocess.run(
            ["gmsh", "-3", os.path.join(HERE, "thick_implant.geo"), "-format", "msh41", "-o", msh, "-nt", "2",
             "-setnumber", "R", str(r_glenoid), "-setnumber", "t", str(THICKNESS), "-setnumber", "rim", str(RIM_HALF),
             "-setnumber", "h_contact", str(args.h_contact), "-setnumber", "r_fine", str(1.4 * a_max),
             "-setnumber", "h_far", "15"],
            check=True, stdout=subprocess.DEVNULL)
        mesh_s = time.time() - t0
        for load in LOADS_N:
            scen = os.path.join(work, f"hertz_R{r_glenoid:g}_F{load:g}.toml")
            with open(scen, "w") as f:
                f.write(f"[implant]\nhead_radius_mm = {R_HEAD}\nglenoid_radius_mm = {r_glenoid}\n"
                        f"thickness_mm = {THICKNESS}\nrim_si_mm = {2*RIM_HALF}\nrim_ap_mm = {2*RIM_HALF}\n"
                        f"mesh = \"{msh}\"\n[material]\nyoung_modulus_mpa = {E_MPA}\npoisson_ratio = {NU}\n"
                        f"[load]\nhead_force_n = [0.0, 0.0, {-load}]\n[output]\nvtu = false\n")
            out = os.path.join(work, f"out_R{r_glenoid:g}_F{load:g}")
            t0 = time.time()
            subprocess.run([args.glenosim, "run", scen, "--out", out, "--quiet"], check=True)
            wall = time.time() - t0
            s = json.load(open(os.path.join(out, "summary.json")))
            a_h, p0_h, d_h = hertz(load, R_HEAD, r_glenoid)
            a = math.sqrt(s["contact"]["area_mm2"] / math.pi)
            p = s["contact"]["peak_pressure_mpa"]
            d = s["contact"]["approach_mm"]
            d_back = d_h - boussinesq_uz(load, THICKNESS)
            rows.append((r_glenoid - R_HEAD, load, a_h, a, p0_h, p, d_h, d_back, d, s["mesh"]["nodes"], wall))
        print(f"# mesh R2 = {r_glenoid} mm: {s['mesh']['nodes']} nodes, Gmsh {mesh_s:.1f} s", file=sys.stderr)
    print(f"Hertz check, h_contact = {args.h_contact} mm, implant {THICKNESS:g} mm thick, E = {E_MPA:g} MPa, nu = {NU}")
    hdr = ("mismatch_mm", "load_n", "a_hertz_mm", "a_mm", "err_a_%", "p0_hertz_mpa", "p_peak_mpa", "err_p_%",
           "delta_hertz_mm", "delta_bonded_back_mm", "approach_mm", "err_delta_%", "err_delta_back_%", "nodes", "wall_s")
    print(" | ".join(hdr))
    worst = 0.0
    for (mm, load, a_h, a, p0_h, p, d_h, d_back, d, nodes, wall) in rows:
        ea, ep, ed, edb = (100 * (a / a_h - 1), 100 * (p / p0_h - 1), 100 * (d / d_h - 1), 100 * (d / d_back - 1))
        worst = max(worst, abs(ea), abs(ep), abs(edb))
        print(f"{mm:g} | {load:g} | {a_h:.3f} | {a:.3f} | {ea:+.1f} | {p0_h:.2f} | {p:.2f} | {ep:+.1f} | "
              f"{d_h:.4f} | {d_back:.4f} | {d:.4f} | {ed:+.1f} | {edb:+.1f} | {nodes} | {wall:.1f}")
    print(f"largest error (a, p0, approach with the bonded-back correction): {worst:.1f} %")
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
