#!/usr/bin/env python3
"""Compare two runs of the same abduction study pose by pose (issue 12: the speed work must
change no converged result by more than 1e-6 mm).

Usage: compare_results.py BEFORE_DIR AFTER_DIR [--tolerance-mm 1e-6]

Reads each directory's poses.json (full precision; results.csv rounds to 1e-6) and, for every
(method, elevation) converged in both, the largest difference of the head centre (mm, scapula
frame), of the head translation (mm, glenoid frame) and of any muscle force (N). Poses whose
status differs are listed. Exit 1 if a status differs or a head difference exceeds the
tolerance.
"""
import json
import sys


def poses(directory):
    with open(f"{directory}/poses.json") as f:
        return {(p["method"], p["elevation_deg"]): p for p in json.load(f)["poses"]}


def main():
    args = sys.argv[1:]
    tol = 1e-6
    if "--tolerance-mm" in args:
        i = args.index("--tolerance-mm")
        tol = float(args[i + 1])
        del args[i:i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    before, after = poses(args[0]), poses(args[1])
    if before.keys() != after.keys():
        print("the runs have different poses")
        sys.exit(1)
    worst_centre = worst_translation = worst_force = 0.0
    where = None
    changed = []
    for key, b in before.items():
        a = after[key]
        if a["status"] != b["status"]:
            changed.append((key, b["status"], a["status"]))
            continue
        if b["status"] != "converged":
            continue
        dc = max(abs(x - y) for x, y in zip(a["head_centre_mm"], b["head_centre_mm"]))
        dt = max(abs(x - y) for x, y in zip(a["head_translation_mm"], b["head_translation_mm"]))
        df = max((abs(ma["force_n"] - mb["force_n"]) for ma, mb in zip(a["muscles"], b["muscles"])), default=0.0)
        if dc > worst_centre:
            worst_centre, where = dc, key
        worst_translation = max(worst_translation, dt)
        worst_force = max(worst_force, df)
    converged = sum(1 for p in before.values() if p["status"] == "converged")
    print(f"{len(before)} poses, {converged} converged before; status changed at {len(changed)}")
    for key, s0, s1 in changed:
        print(f"  {key[0]} {key[1]}°: {s0} -> {s1}")
    print(f"largest head-centre difference {worst_centre:.3e} mm (at {where}), "
          f"head translation {worst_translation:.3e} mm, muscle force {worst_force:.3e} N")
    ok = not changed and worst_centre <= tol and worst_translation <= tol
    print("within" if ok else "NOT within", f"{tol:g} mm")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
