#!/usr/bin/env python3
"""The two force-sharing methods over the default sweep, side by side.

Runs glenosim on the default scenario (and on the same scenario with the supraspinatus
removed), reads each run's `results.csv`, and draws for both methods against elevation:
joint force (% body weight), SI and AP head translation, rotator-cuff and deltoid forces.
Poses at which a stability constraint was active (`stability_active`) are drawn hollow, so a
translation held by a constraint is never read as a prediction. It writes `results.md` next
to this script: per method the poses converged and constrained, the translation ranges,
peak joint force, cuff and deltoid forces at 90°, contact area and peak pressure at 90°,
and the trends of the reference EPFL study (Terrier et al. 2007, 2010; Engelhardt et al.
2015) checked one by one with the numbers that decide them.

Usage (from the repository root, after `cargo build --release`):
    python3 validation/methods_comparison/run.py [--glenosim PATH] [--reuse]
Needs matplotlib (`pip install matplotlib`).
"""
import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
OUT = os.path.join(HERE, "out")

CUFF_PREFIXES = ("subscapularis", "supraspinatus", "infraspinatus", "teres_minor")
DELTOID_PREFIX = "deltoid"


def run_glenosim(binary, scenario, out_dir, extra_toml=None):
    """Runs one scenario (optionally with TOML appended to a copy of it) into out_dir."""
    path = scenario
    if extra_toml:
        with open(scenario) as f:
            text = f.read()
        tmp = os.path.join(os.path.dirname(scenario), ".methods_comparison_variant.toml")
        with open(tmp, "w") as f:
            f.write(extra_toml(text))
        path = tmp
    try:
        proc = subprocess.run([binary, "run", path, "--out", out_dir, "--quiet"], capture_output=True, text=True)
    finally:
        if path != scenario:
            os.remove(path)
    if proc.returncode not in (0, 3):
        sys.exit(f"glenosim failed on {scenario} (exit {proc.returncode}):\n{proc.stderr}")
    return os.path.join(out_dir, "results.csv")


def read_results(path):
    rows = list(csv.DictReader(open(path)))
    by_method = {}
    for r in rows:
        by_method.setdefault(r["method"], []).append(r)
    return by_method


def num(r, key):
    try:
        v = float(r[key])
    except (KeyError, ValueError):
        return math.nan
    return v


def constrained(r):
    return r.get("stability_active", "false").strip().lower() in ("true", "1")


def converged(r):
    return r["status"] == "converged"


def group_force(r, prefixes):
    total = 0.0
    for k, v in r.items():
        if k.startswith("force_") and k.endswith("_n") and k[len("force_"):].startswith(prefixes):
            try:
                total += float(v)
            except ValueError:
                return math.nan
    return total


def at(rows, angle):
    for r in rows:
        if abs(float(r["elevation_deg"]) - angle) < 1e-9:
            return r
    return None


def series(rows, f):
    xs, ys, hollow = [], [], []
    for r in rows:
        if not converged(r):
            continue
        xs.append(float(r["elevation_deg"]))
        ys.append(f(r))
        hollow.append(constrained(r))
    return xs, ys, hollow


def draw(runs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("joint force (% BW)", lambda r: 100.0 * num(r, "joint_force_bw")),
        ("head SI translation (mm, + superior)", lambda r: num(r, "head_si_mm")),
        ("head AP translation (mm, + anterior)", lambda r: num(r, "head_ap_mm")),
        ("rotator-cuff force, sum (N)", lambda r: group_force(r, CUFF_PREFIXES)),
        ("deltoid force, sum (N)", lambda r: group_force(r, (DELTOID_PREFIX,))),
        ("middle deltoid force (N)", lambda r: num(r, "force_deltoid_middle_n")),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 2.6 * len(panels)), sharex=True)
    colours = {"stress": "tab:blue", "emg": "tab:red"}
    styles = ["-", "--", ":"]
    for ax, (label, f) in zip(axes, panels):
        for ri, (run_name, by_method) in enumerate(runs):
            for method, rows in by_method.items():
                xs, ys, hollow = series(rows, f)
                c = colours.get(method, "k")
                ax.plot(xs, ys, styles[ri % len(styles)], color=c, lw=1.2, label=f"{method} ({run_name})")
                hx = [x for x, h in zip(xs, hollow) if h]
                hy = [y for y, h in zip(ys, hollow) if h]
                ax.plot(hx, hy, "o", mfc="none", mec=c, ms=4)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("arm elevation (°); hollow markers: a stability constraint was active")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(by_method):
    out = {}
    for method, rows in by_method.items():
        conv = [r for r in rows if converged(r)]
        free = [r for r in conv if not constrained(r)]
        s = {
            "poses": len(rows),
            "converged": len(conv),
            "constrained": sum(1 for r in conv if constrained(r)),
            "free": len(free),
        }
        for key in ("head_si_mm", "head_ap_mm"):
            vals = [num(r, key) for r in conv]
            s[key] = (min(vals), max(vals)) if vals else (math.nan, math.nan)
        jf = [(num(r, "joint_force_bw"), float(r["elevation_deg"])) for r in conv]
        s["peak_joint_force_bw"] = max(jf) if jf else (math.nan, math.nan)
        r90 = at(rows, 90.0)
        s["at90"] = r90 if r90 is not None and converged(r90) else None
        out[method] = s
    return out


def fmt(v, d=2):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}f}"


def table(name, by_method):
    s = summary(by_method)
    lines = [f"### {name}", "", "| | " + " | ".join(s) + " |", "|---|" + "---|" * len(s)]

    def row(label, f):
        lines.append(f"| {label} | " + " | ".join(f(s[m], by_method[m]) for m in s) + " |")

    row("poses converged / all", lambda x, _: f"{x['converged']} / {x['poses']}")
    row("converged poses with a stability constraint active", lambda x, _: str(x["constrained"]))
    row("SI translation range (mm)", lambda x, _: f"{fmt(x['head_si_mm'][0])} … {fmt(x['head_si_mm'][1])}")
    row("AP translation range (mm)", lambda x, _: f"{fmt(x['head_ap_mm'][0])} … {fmt(x['head_ap_mm'][1])}")
    row("peak joint force (BW) at (°)", lambda x, _: f"{fmt(x['peak_joint_force_bw'][0])} at {fmt(x['peak_joint_force_bw'][1], 0)}")
    for angle in (0, 30, 60, 90, 120, 150):
        row(
            f"SI / AP at {angle}° (mm)",
            lambda x, rows, a=angle: (
                f"{fmt(num(at(rows, a), 'head_si_mm'))} / {fmt(num(at(rows, a), 'head_ap_mm'))}"
                + (" (constrained)" if constrained(at(rows, a)) else "")
                if at(rows, a) is not None and converged(at(rows, a))
                else "n/a"
            ),
        )
    row("joint force at 90° (N)", lambda x, _: fmt(num(x["at90"], "joint_force_n"), 1) if x["at90"] else "n/a")
    row("cuff force at 90° (N)", lambda x, _: fmt(group_force(x["at90"], CUFF_PREFIXES), 1) if x["at90"] else "n/a")
    row("deltoid force at 90° (N)", lambda x, _: fmt(group_force(x["at90"], (DELTOID_PREFIX,)), 1) if x["at90"] else "n/a")
    row("middle deltoid at 90° (N)", lambda x, _: fmt(num(x["at90"], "force_deltoid_middle_n"), 1) if x["at90"] else "n/a")
    row("contact area at 90° (mm²)", lambda x, _: fmt(num(x["at90"], "contact_area_mm2"), 1) if x["at90"] else "n/a")
    row("peak pressure at 90° (MPa)", lambda x, _: fmt(num(x["at90"], "peak_pressure_mpa"), 2) if x["at90"] else "n/a")
    lines.append("")
    return "\n".join(lines), s


def trends(by_method):
    """The reference study's trends, each with the numbers that decide it (stress vs emg)."""
    if "stress" not in by_method or "emg" not in by_method:
        return "(both methods are needed for the trends)\n"
    common = {}
    for m in ("stress", "emg"):
        for r in by_method[m]:
            if converged(r):
                common.setdefault(float(r["elevation_deg"]), {})[m] = r
    angles = sorted(a for a, d in common.items() if len(d) == 2)
    if not angles:
        return "(no pose converged for both methods)\n"

    def mean(f, m):
        vals = [f(common[a][m]) for a in angles]
        return sum(vals) / len(vals)

    out = [f"Over the {len(angles)} poses both methods converged at:", ""]
    checks = [
        ("rotator-cuff force, mean (N)", lambda r: group_force(r, CUFF_PREFIXES), "stress lower"),
        ("middle deltoid force, mean (N)", lambda r: num(r, "force_deltoid_middle_n"), "stress higher"),
        ("joint force, mean (% BW)", lambda r: 100 * num(r, "joint_force_bw"), "stress lower"),
        ("SI translation, mean (mm)", lambda r: num(r, "head_si_mm"), "stress higher"),
        ("|in-plane translation|, mean (mm)", lambda r: math.hypot(num(r, "head_si_mm"), num(r, "head_ap_mm")), "stress higher"),
    ]
    out.append("| quantity | stress | emg | reference trend | holds here |")
    out.append("|---|---|---|---|---|")
    for label, f, want in checks:
        s, e = mean(f, "stress"), mean(f, "emg")
        holds = (s < e) if want == "stress lower" else (s > e)
        out.append(f"| {label} | {s:.2f} | {e:.2f} | {want} | {'yes' if holds else 'no'} |")
    out.append("")
    for m in ("stress", "emg"):
        rows = [r for r in by_method[m] if converged(r)]
        if not rows:
            continue
        si = [(num(r, "head_si_mm"), float(r["elevation_deg"])) for r in rows]
        top = max(si)
        ap_mean = sum(num(r, "head_ap_mm") for r in rows) / len(rows)
        out.append(
            f"- {m}: SI starts at {si[0][0]:.2f} mm ({si[0][1]:.0f}°), highest {top[0]:.2f} mm at {top[1]:.0f}°, "
            f"ends at {si[-1][0]:.2f} mm ({si[-1][1]:.0f}°); mean AP {ap_mean:.2f} mm "
            f"({'posterior' if ap_mean < 0 else 'anterior'})."
        )
    out.append("")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--glenosim", default=os.path.join(ROOT, "target", "release", "glenosim"))
    ap.add_argument("--scenario", default=os.path.join(ROOT, "scenarios", "tsa_abduction.toml"))
    ap.add_argument("--reuse", action="store_true", help="reuse results already in out/")
    args = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)

    def tear(text):
        # Remove the supraspinatus (both parts): a [muscles] table may exist; append a remove list to it or add one.
        if "[muscles]" in text:
            return text.replace("[muscles]", '[muscles]\nremove = ["supraspinatus_anterior", "supraspinatus_posterior"]', 1)
        return text + '\n[muscles]\nremove = ["supraspinatus_anterior", "supraspinatus_posterior"]\n'

    cases = [("intact", None), ("supraspinatus torn", tear)]
    runs = []
    for name, variant in cases:
        out_dir = os.path.join(OUT, name.replace(" ", "_"))
        csv_path = os.path.join(out_dir, "results.csv")
        if not (args.reuse and os.path.exists(csv_path)):
            csv_path = run_glenosim(args.glenosim, args.scenario, out_dir, variant)
        runs.append((name, read_results(csv_path)))

    draw(runs[:1], os.path.join(HERE, "methods.png"))
    draw(runs, os.path.join(HERE, "methods_with_tear.png"))
    parts = ["# Stress and EMG-based sharing over the default sweep (generated by run.py)", ""]
    for name, by_method in runs:
        text, _ = table(name, by_method)
        parts.append(text)
    parts.append("## Trends of the reference study, intact shoulder\n")
    parts.append(trends(runs[0][1]))
    parts.append("## Supraspinatus tear against intact, per method\n")
    intact, torn = runs[0][1], runs[1][1]
    parts.append("| method | quantity | intact | torn |")
    parts.append("|---|---|---|---|")
    for m in intact:
        if m not in torn:
            continue
        si, st = summary(intact)[m], summary(torn)[m]
        for label, f in (
            ("SI range (mm)", lambda x: f"{fmt(x['head_si_mm'][0])} … {fmt(x['head_si_mm'][1])}"),
            ("AP range (mm)", lambda x: f"{fmt(x['head_ap_mm'][0])} … {fmt(x['head_ap_mm'][1])}"),
            ("deltoid at 90° (N)", lambda x: fmt(group_force(x["at90"], (DELTOID_PREFIX,)), 1) if x["at90"] else "n/a"),
            ("joint force peak (BW)", lambda x: fmt(x["peak_joint_force_bw"][0])),
            ("converged / constrained", lambda x: f"{x['converged']} / {x['constrained']}"),
        ):
            parts.append(f"| {m} | {label} | {f(si)} | {f(st)} |")
    parts.append("")
    with open(os.path.join(HERE, "results.md"), "w") as f:
        f.write("\n".join(parts))
    print("\n".join(parts))


if __name__ == "__main__":
    main()
