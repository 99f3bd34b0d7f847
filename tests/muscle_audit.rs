//! The muscle units' moment arms agree with OpenSim 4.6 on the model whose geometry they copy,
//! at six poses of the default sweep, from numbers exported by `validation/muscle_audit/audit.py`
//! into `validation/muscle_audit/opensim_pins.csv` (OpenSim is not needed here). The GH rotations
//! are the ones handed to OpenSim (`gh_rotations.csv`, written by the same run).
//!
//! Tolerance: 5 mm on each moment-arm component (abduction, internal rotation, flexion). Where
//! it comes from: glenosim wraps the cuff over one sphere, the implant head (24 mm, centred on
//! the GH centre), where the models use their own head surfaces: the TSM's spheres `hhead`
//! (25.3 mm, centre 6.1 mm from the GH centre) and `hheadsupraTminor` (24.2 mm, 4.8 mm off) and
//! the `hheadInfra` ellipsoid; moving a wrap sphere by e changes a wrapped moment arm by up to |e|,
//! so ~5–6 mm. The deltoid wraps the implant head where the TSM's line passes through the humeral
//! head (its `deltsca` ellipsoid is fixed to the scapula); measured ≤ 3.4 mm. Exceptions, each with its measured size (audit README) and cause:
//! - TSM `supraspinatus_posterior` at 0° and 30°: 9.6 and 5.7 mm. TSM's off-centre sphere lets
//!   the path leave the head where glenosim's centred one still wraps it. 10 mm.
//! - MoBL-ARMS `deltoid_middle`: up to 23.9 mm. glenosim leaves out the module6_7 file's clavicle
//!   `MovingPathPoint` (validation/opensim/README.md). 25 mm: pinned as a known disagreement.
//! - MoBL-ARMS `subscapularis_middle`: up to 13.4 mm (flexion). glenosim drops the SUBSC-P2 via
//!   point and lifts the insertion onto the head (data/muscles_mobl_arms.toml). 14 mm, same.

use std::collections::HashMap;
use std::path::Path;

use glenosim::geometry::{reference_head_centre_mm, GlenoidFrame};
use glenosim::muscle::{evaluate, MuscleUnit};
use glenosim::scenario::kinematics::KinematicsConfig;
use glenosim::scenario::muscles::{muscle_units, MuscleSet, MusclesConfig};
use nalgebra::{Matrix3, Rotation3};

const HEAD_MM: f64 = 24.0;

/// (model, OpenSim muscle) → glenosim unit of the set that copies it (validation/muscle_audit/audit.py, COPIES).
const COPIES: [(&str, &str, &str); 18] = [
    ("tsm", "DeltoideusClavicle_A", "deltoid_anterior"),
    ("tsm", "DeltoideusScapula_M", "deltoid_middle"),
    ("tsm", "DeltoideusScapula_P", "deltoid_posterior"),
    ("tsm", "Supraspinatus_A", "supraspinatus_anterior"),
    ("tsm", "Supraspinatus_P", "supraspinatus_posterior"),
    ("tsm", "Infraspinatus_S", "infraspinatus_superior"),
    ("tsm", "Infraspinatus_I", "infraspinatus_inferior"),
    ("tsm", "TeresMinor", "teres_minor"),
    ("tsm", "Subscapularis_S", "subscapularis_superior"),
    ("tsm", "Subscapularis_M", "subscapularis_middle"),
    ("tsm", "Subscapularis_I", "subscapularis_inferior"),
    ("mobl_arms", "DELT1", "deltoid_anterior"),
    ("mobl_arms", "DELT2", "deltoid_middle"),
    ("mobl_arms", "DELT3", "deltoid_posterior"),
    ("mobl_arms", "SUPSP", "supraspinatus"),
    ("mobl_arms", "INFSP", "infraspinatus_middle"),
    ("mobl_arms", "SUBSC", "subscapularis_middle"),
    ("mobl_arms", "TMIN", "infraspinatus_inferior"),
];

/// Tolerance per component, mm (module comment).
fn tolerance_mm(model: &str, unit: &str, elevation_deg: f64) -> f64 {
    match (model, unit) {
        ("tsm", "supraspinatus_posterior") if elevation_deg <= 30.0 => 10.0,
        ("mobl_arms", "deltoid_middle") => 25.0,
        ("mobl_arms", "subscapularis_middle") => 14.0,
        _ => 5.0,
    }
}

fn audit_file(name: &str) -> csv::Reader<std::fs::File> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/muscle_audit").join(name);
    csv::Reader::from_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn rotations() -> HashMap<String, Rotation3<f64>> {
    audit_file("gh_rotations.csv")
        .records()
        .map(|r| {
            let r = r.unwrap();
            let v: Vec<f64> = (1..10).map(|j| r[j].parse().unwrap()).collect();
            (r[0].to_string(), Rotation3::from_matrix(&Matrix3::from_row_slice(&v)))
        })
        .collect()
}

fn set_units(set: MuscleSet) -> Vec<MuscleUnit> {
    muscle_units(&MusclesConfig { set, ..Default::default() }, &[]).unwrap()
}

#[test]
fn moment_arms_agree_with_opensim_on_the_model_they_copy() {
    let rot = rotations();
    let base = KinematicsConfig::default().kinematics(Path::new(".")).unwrap().pose(0.0).unwrap();
    let tsm = set_units(MuscleSet::Tsm);
    let mobl = set_units(MuscleSet::MoblArms);
    let c = reference_head_centre_mm();
    let mut checked = 0;
    let mut worst: HashMap<String, f64> = HashMap::new();
    for rec in audit_file("opensim_pins.csv").records() {
        let rec = rec.unwrap();
        let (elev, model, muscle) = (&rec[0], &rec[1], &rec[2]);
        let unit_name = COPIES.iter().find(|(m, o, _)| *m == model && *o == muscle).map(|c| c.2).unwrap();
        let units = if model == "tsm" { &tsm } else { &mobl };
        let unit = units.iter().find(|u| u.name == unit_name).unwrap();
        let mut pose = base.clone();
        pose.humerus_to_scapula = rot[elev];
        let r = evaluate(unit, &pose, c, HEAD_MM).moment_arm_mm;
        let ours = [-r.x, r.y, r.z]; // abduction, internal rotation, flexion (muscle_table's columns)
        let elevation_deg: f64 = elev.parse().unwrap();
        let tol = tolerance_mm(model, unit_name, elevation_deg);
        for (k, name) in ["abduction", "internal rotation", "flexion"].iter().enumerate() {
            let theirs: f64 = rec[3 + k].parse().unwrap();
            let diff = (ours[k] - theirs).abs();
            let w = worst.entry(format!("{model} {unit_name}")).or_insert(0.0);
            *w = w.max(diff);
            assert!(diff <= tol, "{model} {muscle} / {unit_name} at {elev}°: {name} {:.2} vs OpenSim {theirs:.2} mm (tolerance {tol})", ours[k]);
        }
        checked += 1;
    }
    let mut w: Vec<_> = worst.into_iter().collect();
    w.sort_by(|a, b| a.0.cmp(&b.0));
    for (k, v) in &w {
        eprintln!("largest moment-arm difference {k:<36} {v:.2} mm");
    }
    // six poses × (11 TSM + 7 MoBL-ARMS muscles)
    assert_eq!(checked, 6 * 18);
}

#[test]
fn supraspinatus_of_the_default_set_compresses_the_joint_as_in_the_tsm() {
    // The audit's main finding: the TSM supraspinatus parts run within ~15° of the glenoid normal
    // (compression share −d·n > 0.96 at every pinned pose, opensim_pins.csv), as Ackland & Pandy
    // 2009 (J Anat 215:184) find for the anterior supraspinatus; the MoBL-ARMS one runs 50–80° off.
    let rot = rotations();
    let base = KinematicsConfig::default().kinematics(Path::new(".")).unwrap().pose(0.0).unwrap();
    let n = GlenoidFrame::new(0.0, 0.0).unwrap().normal();
    let c = reference_head_centre_mm();
    let tsm = set_units(MuscleSet::Tsm);
    for rec in audit_file("opensim_pins.csv").records() {
        let rec = rec.unwrap();
        if !(&rec[1] == "tsm" && rec[2].starts_with("Supraspinatus")) {
            continue;
        }
        let theirs: f64 = rec[6].parse().unwrap();
        assert!(theirs > 0.96, "{rec:?}");
        let unit = tsm.iter().find(|u| u.name == if &rec[2] == "Supraspinatus_A" { "supraspinatus_anterior" } else { "supraspinatus_posterior" }).unwrap();
        let mut pose = base.clone();
        pose.humerus_to_scapula = rot[&rec[0]];
        let ours = -evaluate(unit, &pose, c, HEAD_MM).line_of_action.dot(&n);
        // 0.05: the largest angle difference of these units over the sweep is 3.0° (agreement.csv),
        // and cos 12° − cos 15° ≈ 0.012 near these angles, so 0.05 is ample
        assert!((ours - theirs).abs() < 0.05, "{} at {}°: {ours:.3} vs {theirs:.3}", unit.name, &rec[0]);
    }
}
