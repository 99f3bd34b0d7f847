//! The thoracoscapular model's kinematics (docs/MODEL.md §5.1) pinned to OpenSim 4.6, and the
//! bad-input rules of motion files, on the model and motions shipped in `data/thoracoscapular/`.
//!
//! `validation/motion/opensim_frames.csv` holds OpenSim's orientations (scapula → thorax,
//! humerus → scapula, scapula → ground, gravity in the scapula frame, with ISB frames built from
//! the markers' positions in ground) at four frames of each of the five shared motions, and the
//! coordinates of those frames; `validation/motion/compare.py` wrote it. CI has no OpenSim, so
//! this test compares glenosim with those numbers.
//!
//! Tolerance: 1e-9° on every orientation. The CSV carries 17 significant digits, and the full
//! comparison over every frame of every motion measured at most 1.7e-13°
//! (`validation/motion/results.md`): both sides evaluate the same closed-form transforms in
//! double precision. 1e-9° leaves four orders of magnitude for another machine's libm and is
//! 10⁸ below the 0.1°, so any modelling slip (an axis order, a sign, a swapped
//! ellipsoid radius) fails it.

mod common;

use std::path::{Path, PathBuf};

use glenosim::motion::osim::CoordinateMotion;
use glenosim::motion::{load_motion, FrameSelection, ModelKinematics, MotionError, MotionFrame, OsimModel};
use nalgebra::{Matrix3, Rotation3, Vector3};

const TOLERANCE_DEG: f64 = 1e-9;

use common::{repo_path, scratch};

fn model_path() -> PathBuf {
    repo_path("data/thoracoscapular/TSM_subject_noWeight.osim")
}

fn kinematics() -> ModelKinematics {
    ModelKinematics::new(OsimModel::from_file(&model_path()).unwrap()).unwrap()
}

/// Angle of aᵀb from |a − b|_F = 2√2 sin(angle/2), degrees (exact for small angles).
fn angle_deg(a: &Rotation3<f64>, b: &Matrix3<f64>) -> f64 {
    (2.0 * ((a.matrix() - b).norm() / (2.0 * 2f64.sqrt())).min(1.0).asin()).to_degrees()
}

struct Pinned {
    motion: String,
    time_s: f64,
    /// Coordinates as in the .mot (degrees and metres), by label.
    values: Vec<(String, f64)>,
    st: Matrix3<f64>,
    gh: Matrix3<f64>,
    sg: Matrix3<f64>,
    g: Vector3<f64>,
}

fn pinned() -> Vec<Pinned> {
    let text = std::fs::read_to_string(repo_path("validation/motion/opensim_frames.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let first_rotation = col("st_r00");
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let num = |k: usize| -> f64 { cells[k].parse().unwrap() };
            let m = |p: &str| Matrix3::from_fn(|i, j| num(col(&format!("{p}_r{i}{j}"))));
            Pinned {
                motion: cells[0].to_string(),
                time_s: num(1),
                values: (2..first_rotation).map(|k| (head[k].to_string(), num(k))).collect(),
                st: m("st"),
                gh: m("gh"),
                sg: m("sg"),
                g: Vector3::new(num(col("g_x")), num(col("g_y")), num(col("g_z"))),
            }
        })
        .collect()
}

fn check(frame: &MotionFrame, p: &Pinned, what: &str) {
    for (name, ours, theirs) in
        [("scapula → thorax", &frame.scapula_to_thorax, &p.st), ("humerus → scapula", &frame.humerus_to_scapula, &p.gh), ("scapula → ground", &frame.scapula_to_ground, &p.sg)]
    {
        let e = angle_deg(ours, theirs);
        assert!(e < TOLERANCE_DEG, "{what} {} t = {} s: {name} differs from OpenSim by {e:e}°", p.motion, p.time_s);
    }
    let e = (2.0 * ((frame.gravity_dir_scapula - p.g).norm() / 2.0).asin()).to_degrees();
    assert!(e < TOLERANCE_DEG, "{what} {} t = {} s: gravity differs by {e:e}°", p.motion, p.time_s);
}

#[test]
fn orientations_match_opensim_at_pinned_frames_of_every_shared_motion() {
    let kin = kinematics();
    let rows = pinned();
    assert_eq!(rows.len(), 20, "four frames of each of the five motions");
    for p in &rows {
        // coordinates in model order, degrees → radians for the rotational ones (the .mot says inDegrees=yes)
        let q: Vec<f64> = kin
            .model
            .coordinates
            .iter()
            .map(|c| {
                let v = p.values.iter().find(|(n, _)| *n == c.name).unwrap_or_else(|| panic!("no {}", c.name)).1;
                if c.motion == CoordinateMotion::Rotational { v.to_radians() } else { v }
            })
            .collect();
        check(&kin.frame(p.time_s, &q), p, "coordinates from the CSV:");
    }
}

#[test]
fn shipped_motions_read_through_the_reader_give_the_same_frames() {
    let rows = pinned();
    for motion in ["ABD21", "FLX21"] {
        let file = repo_path(&format!("data/thoracoscapular/{motion}.mot"));
        let m = load_motion(&file, Some(&model_path()), &FrameSelection::default()).unwrap();
        let mine: Vec<&Pinned> = rows.iter().filter(|p| p.motion == motion).collect();
        assert_eq!(mine.len(), 4);
        for p in mine {
            let f = m.frames.iter().find(|f| (f.time_s - p.time_s).abs() < 1e-9).expect("pinned time in the file");
            check(f, p, "read from the .mot:");
        }
        // every frame kept, at 100 Hz, and a decimated window keeps every 10th frame in it
        let n = m.frames.len();
        assert!(n > 700, "{n}");
        let sel = FrameSelection { every: 10, start_s: Some(1.0), end_s: Some(3.0) };
        let d = load_motion(&file, Some(&model_path()), &sel).unwrap();
        let times: Vec<f64> = d.frames.iter().map(|f| f.time_s).collect();
        assert_eq!(times.len(), 21, "{times:?}");
        assert!((times[0] - 1.0).abs() < 1e-9 && (times[20] - 3.0).abs() < 1e-9 && (times[1] - 1.1).abs() < 1e-9);
        assert_eq!(d.coordinates.as_ref().unwrap().rows.len(), 21);
    }
}

#[test]
fn glenosim_frames_follow_the_landmarks() {
    let kin = kinematics();
    // the scapula axes from the model file's markers are those the TSM muscle points are converted
    // with (geometry::frames, landmarks copied from the same file), and so is the GH centre
    let from_constants = glenosim::geometry::frames::tsm_isb_scapula_axes();
    assert!((kin.frames.scapula_isb.matrix() - from_constants.matrix()).norm() < 1e-12);
    let gh_mm = Vector3::from(glenosim::geometry::frames::TSM_GH_CENTRE_IN_TSM_SCAPULA_MM);
    assert!((1000.0 * kin.frames.gh_centre_in_scapula_m - gh_mm).norm() < 1e-12);
    // the model's humerus frame is 2.8° from its ISB humerus axes (module comment of landmarks)
    let a = kin.frames.humerus_isb.angle().to_degrees();
    assert!((a - 2.78).abs() < 0.01, "{a}");
    // and its thorax frame 7.5° from the ISB thorax
    let a = kin.frames.thorax_isb.angle().to_degrees();
    assert!((a - 7.52).abs() < 0.01, "{a}");
    // the GH centre is the GlenoHumeral joint's offset in the scapula (m)
    let c = kin.frames.gh_centre_in_scapula_m;
    assert!((c - Vector3::new(-0.008324524518691428, -0.032770446729409215, 0.00859358429549606)).norm() < 1e-15);
}

#[test]
fn the_model_gives_the_arm_segments_and_the_2kg_variant_adds_2kg_to_the_hand() {
    // numbers of TSM_subject_noWeight.osim / TSM_subject_2kgWeight.osim (BodySet), read back
    let light = OsimModel::from_file(&model_path()).unwrap();
    let heavy = OsimModel::from_file(&repo_path("data/thoracoscapular/TSM_subject_2kgWeight.osim")).unwrap();
    let humerus = light.body("humerus").unwrap();
    assert_eq!(humerus.mass_kg, 1.7650184258291826);
    assert_eq!(humerus.mass_center_m, Vector3::new(0.021950117736946696, -0.11878719323199137, -0.013136206000296318));
    assert_eq!(humerus.inertia_kg_m2[(0, 1)], -0.0002890983558994051);
    assert_eq!(humerus.inertia_kg_m2[(1, 0)], humerus.inertia_kg_m2[(0, 1)]);
    for b in ["humerus", "ulna", "radius"] {
        assert_eq!(light.body(b), heavy.body(b), "{b}");
    }
    let (h0, h2) = (light.body("hand").unwrap(), heavy.body("hand").unwrap());
    assert!((h2.mass_kg - h0.mass_kg - 2.0).abs() < 1e-12);
    assert_eq!(h0.mass_center_m, h2.mass_center_m);
    assert_eq!(h2.inertia_kg_m2[(0, 0)], 0.003);
    // the model's gravity is standard gravity, −y in ground (the file writes 9.8066499999999994)
    assert_eq!(light.gravity_m_per_s2, Vector3::new(0.0, -9.80665, 0.0));
}

/// A copy of ABD21.mot with `edit` applied to its text, in a scratch directory.
fn edited_motion(tag: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo_path("data/thoracoscapular/ABD21.mot")).unwrap();
    let file = scratch("motion", tag).join("bad.mot");
    std::fs::write(&file, edit(&text)).unwrap();
    file
}

fn load_err(file: &Path) -> (MotionError, String) {
    let e = load_motion(file, Some(&model_path()), &FrameSelection::default()).unwrap_err();
    let s = e.to_string();
    std::fs::remove_dir_all(file.parent().unwrap()).unwrap();
    (e, s)
}

/// Replace field `column` (0-based, 0 = time) of data row `row` (1-based).
fn set_field(text: &str, row: usize, column: usize, value: &str) -> String {
    let end = text.find("endheader").unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header_lines = text[..end].lines().count();
    let i = header_lines + 1 + row; // endheader, labels, then rows
    let mut fields: Vec<String> = lines[i].split_whitespace().map(str::to_string).collect();
    fields[column] = value.to_string();
    lines[i] = fields.join("\t");
    lines.join("\n")
}

#[test]
fn bad_motions_name_file_column_and_row() {
    // shoulder_elv (column 14) beyond the model's range (−0.78 to 2.53 rad = −44.6907° to 144.9583°) in row 5, line 16
    let f = edited_motion("range", |t| set_field(t, 5, 14, "150.0"));
    let (e, s) = load_err(&f);
    assert!(matches!(e, MotionError::Cell { row: 5, .. }), "{e:?}");
    assert!(s.contains("bad.mot") && s.contains("`shoulder_elv`") && s.contains("row 5 (line 16)") && s.contains("144.9583"), "{s}");
    // NaN in scapula_winging (column 12), row 7
    let f = edited_motion("nan", |t| set_field(t, 7, 12, "NaN"));
    let s = load_err(&f).1;
    assert!(s.contains("`scapula_winging`") && s.contains("row 7") && s.contains("finite"), "{s}");
    // time not increasing in row 3
    let f = edited_motion("time", |t| set_field(t, 3, 0, "0.01000000"));
    let s = load_err(&f).1;
    assert!(s.contains("`time`") && s.contains("row 3") && s.contains("does not increase"), "{s}");
    // a column naming no coordinate of the model
    let f = edited_motion("unknown", |t| t.replacen("\tpro_sup", "\tpronation", 1));
    let s = load_err(&f).1;
    assert!(s.contains("column `pronation`") && s.contains("not a coordinate of the model"), "{s}");
    // a coordinate of the model missing from the file (drop the last column everywhere)
    let f = edited_motion("missing", |t| {
        let end = t.find("endheader").unwrap();
        let (head, body) = t.split_at(end);
        let body: Vec<String> = body
            .lines()
            .map(|l| match l.rfind('\t') {
                Some(k) if l != "endheader" => l[..k].to_string(),
                _ => l.to_string(),
            })
            .collect();
        format!("{}{}", head.replace("nColumns=18", "nColumns=17"), body.join("\n"))
    });
    let s = load_err(&f).1;
    assert!(s.contains("no column for coordinate `pro_sup`"), "{s}");
    // a .mot without its model, and a file of another kind
    let e = load_motion(&repo_path("data/thoracoscapular/ABD21.mot"), None, &FrameSelection::default()).unwrap_err();
    assert!(e.to_string().starts_with("motion.model"), "{e}");
    let e = load_motion(&model_path(), None, &FrameSelection::default()).unwrap_err();
    assert!(e.to_string().contains(".mot or .sto"), "{e}");
}

#[test]
fn bad_models_name_the_element() {
    let text = std::fs::read_to_string(model_path()).unwrap();
    let e = OsimModel::parse(&text.replacen("<LinearFunction name=\"function\">", "<SimmSpline name=\"function\">", 1).replacen("</LinearFunction>", "</SimmSpline>", 1), "m.osim")
        .unwrap_err()
        .to_string();
    assert!(e.contains("m.osim") && e.contains("JointSet/ground_thorax/SpatialTransform/rotation1") && e.contains("SimmSpline"), "{e}");
    let e = ModelKinematics::new(OsimModel::parse(&text.replace("<Marker name=\"ts\">", "<Marker name=\"ts_moved\">"), "m.osim").unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("MarkerSet/ts") && e.contains("ISB scapula"), "{e}");
    let e = OsimModel::parse("<OpenSimDocument><Model>", "m.osim").unwrap_err().to_string();
    assert!(e.starts_with("m.osim: not an XML model file"), "{e}");
}

#[test]
fn an_isb_angle_csv_loads_without_a_model_and_refuses_one() {
    let dir = scratch("motion", "csv");
    let file = dir.join("isb.csv");
    let rows: String = (0..=20)
        .map(|i| format!("{},34,{},3,0,{},0\n", i as f64 * 0.05, 17.0 + i as f64, 10.0 + 4.0 * i as f64))
        .collect();
    std::fs::write(&file, format!("# scapular-plane raise, made up for this test\ntime_s,st_internal_rotation_deg,st_upward_rotation_deg,st_posterior_tilt_deg,ht_plane_of_elevation_deg,ht_elevation_deg,ht_axial_rotation_deg\n{rows}")).unwrap();
    let m = load_motion(&file, None, &FrameSelection { every: 5, ..Default::default() }).unwrap();
    assert_eq!(m.frames.len(), 5);
    assert!(m.coordinates.is_none());
    let last = &m.frames[4];
    assert!((last.time_s - 1.0).abs() < 1e-12);
    assert!((last.humerothoracic.elevation_deg - 90.0).abs() < 1e-9, "{:?}", last.humerothoracic);
    assert!((last.scapulothoracic.upward_rotation_deg - 37.0).abs() < 1e-9);
    // the humerothoracic rotation is the scapulothoracic one times the glenohumeral one
    let rebuilt = last.scapula_to_thorax * last.humerus_to_scapula;
    assert!((rebuilt.matrix() - last.humerus_to_thorax.matrix()).norm() < 1e-12);
    let e = load_motion(&file, Some(&model_path()), &FrameSelection::default()).unwrap_err();
    assert!(e.to_string().starts_with("motion.model") && e.to_string().contains("needs no model"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
