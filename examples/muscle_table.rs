//! Print the default muscle units' lengths, moment arms and force capacities as CSV.
//!
//! ```text
//! cargo run --release --example muscle_table                       # default sweep (0–150°, McClure 2001)
//! cargo run --release --example muscle_table -- --rotations R.csv  # given glenohumeral rotations
//! cargo run --release --example muscle_table -- --timing           # time all units at one pose
//! cargo run --release --example muscle_table -- --dump-rotations R.csv  # write the default sweep's GH rotations
//! options: --head-radius-mm 24  --translate-mm dx,dy,dz  --muscles FILE.toml (a set of
//!          [[muscle]] tables instead of the default units, e.g. data/muscles_mobl_arms.toml)
//! ```
//!
//! `R.csv`: header `label,r00,r01,r02,r10,r11,r12,r20,r21,r22`, one row per pose, the
//! humerus → scapula rotation in glenosim's scapula frame (row-major). Output columns:
//! label (or elevation), GH elevation, unit, length, moment arm (scapula frame x, y, z), the
//! abduction (−r_x), internal-rotation (r_y) and flexion (r_z) components, F_max, l̃, wrapped;
//! then the line of action d (unit pull on the humerus) in the scapula frame and in the
//! anatomical glenoid's axes (version = inclination = 0): `d_ap` (+ anterior), `d_si`
//! (+ superior), `compression` = −d·n (the share of the muscle's force pressing the head into
//! the glenoid; negative = pulling it away), and `angle_to_normal_deg` = ∠(d, −n) (0° = pure
//! compression, > 90° = pulls the head off the glenoid).
//! Used by validation/opensim/compare.py and validation/muscle_audit/audit.py.

use std::time::Instant;

use glenosim::geometry::{reference_head_centre_mm, ArmPose, GlenoidFrame};
use glenosim::muscle::{evaluate, evaluate_all, MuscleUnit};
use glenosim::scenario::kinematics::KinematicsConfig;
use glenosim::scenario::muscles::{default_units, muscle_unit, parse_muscle_tables};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn fail(msg: String) -> ! {
    eprintln!("muscle_table: {msg}");
    std::process::exit(2)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut rotations: Option<String> = None;
    let mut timing = false;
    let mut head_radius_mm = 24.0;
    let mut translate = Vector3::zeros();
    let mut muscles: Option<String> = None;
    let mut dump: Option<String> = None;
    let mut i = 0;
    while i < args.len() {
        let next = |i: usize| args.get(i + 1).cloned().unwrap_or_else(|| fail(format!("{} needs a value", args[i])));
        match args[i].as_str() {
            "--rotations" => {
                rotations = Some(next(i));
                i += 1;
            }
            "--timing" => timing = true,
            "--dump-rotations" => {
                dump = Some(next(i));
                i += 1;
            }
            "--muscles" => {
                muscles = Some(next(i));
                i += 1;
            }
            "--head-radius-mm" => {
                head_radius_mm = next(i).parse().unwrap_or_else(|e| fail(format!("--head-radius-mm: {e}")));
                i += 1;
            }
            "--translate-mm" => {
                let v: Vec<f64> = next(i)
                    .split(',')
                    .map(|s| s.trim().parse().unwrap_or_else(|e| fail(format!("--translate-mm: {e}"))))
                    .collect();
                if v.len() != 3 {
                    fail("--translate-mm needs dx,dy,dz".into());
                }
                translate = Vector3::new(v[0], v[1], v[2]);
                i += 1;
            }
            other => fail(format!("unknown argument {other}")),
        }
        i += 1;
    }
    let units: Vec<MuscleUnit> = match &muscles {
        None => default_units().unwrap_or_else(|e| fail(e.to_string())),
        Some(path) => {
            let text = std::fs::read_to_string(path).unwrap_or_else(|e| fail(format!("{path}: {e}")));
            parse_muscle_tables(&text, path)
                .unwrap_or_else(|e| fail(e.to_string()))
                .iter()
                .map(|c| muscle_unit(c, false).unwrap_or_else(|e| fail(format!("{path}: {e}"))))
                .collect()
        }
    };
    let glenoid = GlenoidFrame::new(0.0, 0.0).unwrap_or_else(|e| fail(e.to_string()));
    let normal = glenoid.normal();
    let kin = KinematicsConfig::default().kinematics(std::path::Path::new("."))
        .unwrap_or_else(|e| fail(e.to_string()));
    let c = reference_head_centre_mm() + translate;

    if timing {
        let pose = kin.pose(90.0).unwrap_or_else(|e| fail(e.to_string()));
        let n = 20_000;
        let mut sink = 0.0;
        let t0 = Instant::now();
        for k in 0..n {
            let dc = Vector3::new(1e-6 * (k % 7) as f64, 0.0, 0.0);
            sink += evaluate_all(&units, &pose, c + dc, head_radius_mm)[0].length_mm;
        }
        let per = t0.elapsed().as_secs_f64() / n as f64;
        println!("all {} units at one pose (with derivatives): {:.2} µs per call (checksum {sink:.3})", units.len(), per * 1e6);
        return;
    }

    if let Some(path) = &dump {
        let mut text = String::from("label,r00,r01,r02,r10,r11,r12,r20,r21,r22\n");
        for p in kin.poses().unwrap_or_else(|e| fail(e.to_string())) {
            let m = p.humerus_to_scapula.matrix();
            let row: Vec<String> = (0..9).map(|k| format!("{:.12}", m[(k / 3, k % 3)])).collect();
            text.push_str(&format!("{},{}\n", p.elevation_deg, row.join(",")));
        }
        std::fs::write(path, text).unwrap_or_else(|e| fail(format!("{path}: {e}")));
        return;
    }

    let poses: Vec<(String, ArmPose)> = match &rotations {
        None => kin
            .poses()
            .unwrap_or_else(|e| fail(e.to_string()))
            .into_iter()
            .map(|p| (format!("{}", p.elevation_deg), p))
            .collect(),
        Some(path) => {
            let base = kin.pose(0.0).unwrap_or_else(|e| fail(e.to_string()));
            let mut rdr = csv::Reader::from_path(path).unwrap_or_else(|e| fail(format!("{path}: {e}")));
            let mut out = Vec::new();
            for (n, rec) in rdr.records().enumerate() {
                let rec = rec.unwrap_or_else(|e| fail(format!("{path}: {e}")));
                let v: Vec<f64> = (1..10)
                    .map(|j| {
                        rec.get(j)
                            .and_then(|s| s.trim().parse().ok())
                            .unwrap_or_else(|| fail(format!("{path}: row {} column {} is not a number", n + 2, j + 1)))
                    })
                    .collect();
                let m = Matrix3::from_row_slice(&v);
                let mut p = base.clone();
                p.humerus_to_scapula = Rotation3::from_matrix(&m);
                let shaft = p.humerus_to_scapula * -Vector3::y();
                p.glenohumeral_elevation_deg = shaft.z.atan2(-shaft.y).to_degrees();
                out.push((rec.get(0).unwrap_or("").to_string(), p));
            }
            out
        }
    };
    println!(
        "label,gh_elevation_deg,unit,length_mm,r_x_mm,r_y_mm,r_z_mm,abduction_mm,internal_rotation_mm,flexion_mm,\
         max_force_n,normalised_fibre_length,wrapped,d_x,d_y,d_z,d_ap,d_si,compression,angle_to_normal_deg"
    );
    for (label, pose) in &poses {
        for u in &units {
            let s = evaluate(u, pose, c, head_radius_mm);
            let r = s.moment_arm_mm;
            let d = s.line_of_action;
            // glenoid axes: x anterior, y superior, z = n outward (towards the head)
            let dg = glenoid.vector_to_glenoid(d);
            let compression = -d.dot(&normal);
            let angle_deg = compression.clamp(-1.0, 1.0).acos().to_degrees();
            println!(
                "{label},{:.3},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.2},{:.4},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.2}",
                pose.glenohumeral_elevation_deg, s.name, s.length_mm, r.x, r.y, r.z, -r.x, r.y, r.z, s.max_force_n,
                s.normalised_fibre_length, s.flags.wrapped, d.x, d.y, d.z, dg.x, dg.y, compression, angle_deg
            );
        }
    }
}
