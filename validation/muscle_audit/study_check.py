#!/usr/bin/env python3
"""Summarise an abduction study's output directory: per method, converged poses, head SI/AP range, and on how many
poses the stability cone holds the joint force (its angle to the glenoid normal is at the cone's polygon).

    python3 validation/muscle_audit/study_check.py OUT_DIR [--cone-deg 25] [--facets 16]

Reads OUT_DIR/poses.json only. The cone is a polygon of `facets` planes inscribed in the cone of half-angle
`cone-deg`: a joint force held by it lies between the facets' mid-angle atan(tan(cone) cos(pi/facets)) and the cone
angle, so a pose counts as held when the force's angle to the normal is at least that mid-angle minus 0.05 deg
(the QP meets its constraints to far better than that). Needs only the standard library.
"""
import argparse
import json
import math
import os

# anatomical glenoid normal in the scapula frame (src/geometry/frames.rs), version = inclination = 0
NORMAL = (0.31104, -0.05818, 0.94861)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--cone-deg", type=float, default=25.0)
    ap.add_argument("--facets", type=int, default=16)
    args = ap.parse_args()
    poses = json.load(open(os.path.join(args.out, "poses.json")))["poses"]
    mid = math.degrees(math.atan(math.tan(math.radians(args.cone_deg)) * math.cos(math.pi / args.facets)))
    n = NORMAL
    by_method = {}
    for p in poses:
        by_method.setdefault(p["method"], []).append(p)
    for method, ps in by_method.items():
        conv = [p for p in ps if p["status"] == "converged"]
        held, rim = 0, 0
        angles = []
        for p in conv:
            f = p["contact_force_n"]  # on the head, = minus the muscles + weight resultant
            fn = math.sqrt(sum(x * x for x in f))
            cosang = sum(a * b for a, b in zip(f, n)) / fn if fn > 0 else 1.0
            ang = math.degrees(math.acos(max(-1.0, min(1.0, cosang))))
            angles.append(ang)
            if ang >= mid - 0.05:
                held += 1
            if p.get("touches_rim"):
                rim += 1
        si = [p["head_translation_mm"][1] for p in conv]
        apr = [p["head_translation_mm"][0] for p in conv]
        print(f"{method}: {len(conv)}/{len(ps)} converged; head SI {min(si):+.2f} .. {max(si):+.2f} mm, "
              f"AP {min(apr):+.2f} .. {max(apr):+.2f} mm; joint force {min(angles):.1f} .. {max(angles):.1f} deg off "
              f"the normal; at the {args.cone_deg:g} deg cone on {held} poses; contact touches the rim on {rim}")


if __name__ == "__main__":
    main()
