#!/usr/bin/env python3
"""Writes data/emg_abd21_2kg_seth2019.csv: the measured EMG of the 2 kg abduction (Seth et al. 2019,
one subject, via the rmr-solver processing; CC BY 4.0) placed on the time axis of ABD21, for
`[motion] emg_validation_file` of scenarios/motion_abduction_2kg.toml.

The EMG is published per humerothoracic elevation (mean of 3 trials, raise and lower phases
apart: ../shared/reference/emg_abduction.csv, rows Seth2019_..._2kg_raise and _2kg_lower), not
over time. Each frame of ABD21 gets the value of its phase's table at the frame's elevation
(linear between the table's angles, held beyond its first and last angle): the raise table up to
the frame of peak elevation, the lower table after it. The frames' times and elevations come from
a glenosim run of ABD21 at every frame (its results.csv). This is the subject's EMG in the same
task and load, but not the recording of the ABD21 trial itself: it carries the shape of the
activation over the motion, not its trial-to-trial timing.

    python3 validation/motion/emg_abd21.py OUT/results.csv [../shared/reference/emg_abduction.csv]
"""
import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
UNITS = {  # reference muscle -> glenosim units (one infraspinatus electrode for both units)
    "anterior_deltoid": ["deltoid_anterior"],
    "middle_deltoid": ["deltoid_middle"],
    "posterior_deltoid": ["deltoid_posterior"],
    "infraspinatus": ["infraspinatus_superior", "infraspinatus_inferior"],
}


def table(reference, phase):
    rows = [r for r in csv.DictReader(open(reference)) if r["source"] == f"Seth2019_thoracoscapular_via_rmr-solver_2kg_{phase}"]
    out = {}
    for r in rows:
        out.setdefault(r["muscle"], []).append((float(r["angle_deg"]), float(r["activation_mvc"])))
    return {m: sorted(v) for m, v in out.items()}


def at(points, x):
    if x <= points[0][0]:
        return points[0][1]
    if x >= points[-1][0]:
        return points[-1][1]
    for (a, fa), (b, fb) in zip(points, points[1:]):
        if a <= x <= b:
            return fa + (fb - fa) * (x - a) / (b - a)


def main():
    results = sys.argv[1]
    reference = sys.argv[2] if len(sys.argv) > 2 else str(ROOT.parent / "shared/reference/emg_abduction.csv")
    frames = {}
    for r in csv.DictReader(open(results)):
        frames.setdefault(float(r["time_s"]), float(r["elevation_deg"]))
    times = sorted(frames)
    peak = max(times, key=lambda t: frames[t])
    raise_, lower = table(reference, "raise"), table(reference, "lower")
    columns = [u for units in UNITS.values() for u in units]
    out = ROOT / "data/emg_abd21_2kg_seth2019.csv"
    with open(out, "w") as f:
        f.write(
            "# EMG of the 2 kg abduction on the time axis of ABD21 (validation only, never an input to sharing).\n"
            "# Source: Seth et al. 2019 thoracoscapular data (one subject), via the rmr-solver processing, as compiled\n"
            "# in glenosim's reference data (shared/reference/emg_abduction.csv, rows 2kg_raise and 2kg_lower): 2 kg in\n"
            "# hand, surface EMG high-passed at 100 Hz, rectified, low-passed at 2.5 Hz, divided by the dataset's MVC\n"
            "# constants, mean of 3 trials, per humerothoracic elevation. Licence CC BY 4.0 (cite Seth et al. 2019).\n"
            f"# Placed on time by validation/motion/emg_abd21.py: each frame of ABD21 takes its phase's table (raise up to\n"
            f"# the peak elevation at {peak} s, lower after) at its elevation from glenosim's kinematics, linear between\n"
            "# the table's angles, held beyond them (raise 11.3-150 deg, lower 30-150 deg). Not the recording of the ABD21\n"
            "# trial itself: the activation's shape over the motion, not its timing within 0.1 s. Infraspinatus: one\n"
            "# surface electrode, unreliable (see data/emg_abduction_deltoid_infraspinatus_seth2019.csv), given to both units.\n"
        )
        f.write("time_s," + ",".join(columns) + "\n")
        for t in times:
            phase = raise_ if t <= peak else lower
            values = [at(phase[m], frames[t]) for m, units in UNITS.items() for _ in units]
            f.write(f"{t:g}," + ",".join(f"{v:.4f}" for v in values) + "\n")
    print(f"wrote {out.relative_to(ROOT)}: {len(times)} frames, {times[0]}-{times[-1]} s, peak elevation {frames[peak]:.1f} deg at {peak} s")


if __name__ == "__main__":
    main()
