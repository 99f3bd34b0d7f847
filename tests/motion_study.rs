//! The motion-driven study (issue 10, docs/MODEL.md §5.2, §10): a measured motion run as a user
//! runs it, every frame balancing from poses.json alone with its inertial loads; the arm's
//! dynamics against cases with known answers; bad motion input refused (exit 2, file, column and
//! row named, nothing written).

mod common;

use std::path::{Path, PathBuf};

use common::{glenosim_command, repo_path};
use glenosim::motion::dynamics::filtered_motion;
use glenosim::motion::storage::{CoordinateTable, StorageTable};
use glenosim::motion::{FrameSelection, ModelKinematics, OsimModel};
use nalgebra::Vector3;

fn model_path() -> PathBuf {
    repo_path("data/thoracoscapular/TSM_subject_2kgWeight.osim")
}

fn abd21() -> String {
    std::fs::read_to_string(repo_path("data/thoracoscapular/ABD21.mot")).unwrap()
}

fn kinematics() -> ModelKinematics {
    ModelKinematics::new(OsimModel::from_file(&model_path()).unwrap()).unwrap()
}

/// The ABD21 table with every row's coordinates replaced by `q(row, time)` (model order).
fn synthetic(kin: &ModelKinematics, q: impl Fn(usize, f64) -> Vec<f64>) -> CoordinateTable {
    let table = StorageTable::parse(&abd21(), "ABD21.mot").unwrap();
    let mut all = CoordinateTable::for_model(&table, &kin.model).unwrap();
    for (i, row) in all.rows.iter_mut().enumerate() {
        *row = q(i, all.times_s[i]);
    }
    all
}

#[test]
fn an_arm_at_rest_carries_only_its_weight() {
    // every row the first frame's coordinates: a = ω = α = 0, so F = m g, M = 0 (round-off only)
    let kin = kinematics();
    let table = StorageTable::parse(&abd21(), "ABD21.mot").unwrap();
    let q0 = CoordinateTable::for_model(&table, &kin.model).unwrap().rows[0].clone();
    let all = synthetic(&kin, |_, _| q0.clone());
    let sel = FrameSelection { every: 50, ..Default::default() };
    let (motion, dynamics) = filtered_motion(&all, &kin, &sel, 6.0, 1.5).unwrap();
    let g = kin.model.gravity_m_per_s2.norm();
    for (frame, d) in motion.frames.iter().zip(&dynamics) {
        // humerus, ulna, radius, hand (2.41 kg in this model) and the 1.5 kg hand mass
        assert_eq!(d.segments.len(), 5);
        assert!((d.mass_kg() - (1.76502 + 0.86632 + 0.18309 + 2.41149 + 1.5)).abs() < 1e-4, "{}", d.mass_kg());
        for s in &d.segments {
            let weight = s.mass_kg * g * frame.gravity_dir_scapula;
            // 1e-9 N: a constant signal through the filter and differences leaves round-off of ~1e-12 m/s²
            assert!((s.force_n - weight).norm() < 1e-9, "{}: {:?} vs {weight:?}", s.name, s.force_n);
            assert!(s.couple_nmm.norm() < 1e-9, "{}: {:?}", s.name, s.couple_nmm);
        }
    }
}

#[test]
fn a_steady_elevation_turns_the_humerus_at_its_rate() {
    // shoulder_elv ramped at 0.5 rad/s, everything else held: the humerus turns about one fixed
    // axis at 0.5 rad/s with α = 0, away from the filter's ends (the zero-lag filter passes a ramp)
    let kin = kinematics();
    let table = StorageTable::parse(&abd21(), "ABD21.mot").unwrap();
    let q0 = CoordinateTable::for_model(&table, &kin.model).unwrap().rows[0].clone();
    let k = kin.model.coordinate_index("shoulder_elv").unwrap();
    let rate = 0.5;
    let all = synthetic(&kin, |_, t| {
        let mut q = q0.clone();
        q[k] = 0.2 + rate * t;
        q
    });
    let sel = FrameSelection { every: 1, start_s: Some(1.0), end_s: Some(3.0) };
    let (_, dynamics) = filtered_motion(&all, &kin, &sel, 6.0, 0.0).unwrap();
    for d in &dynamics {
        let h = &d.segments[0];
        assert_eq!(h.name, "humerus");
        // 1e-6 rad/s: central differences of a rotation at constant rate are exact up to
        // O((ω dt)²/6) ≈ 4e-6 relative in |Ṙ|, but ω̂ = ṘRᵀ's skew part cancels that term's direction
        // error; the bound leaves room for it
        assert!((h.angular_velocity_rad_per_s.norm() - rate).abs() < 1e-5 * rate, "{:?}", h.angular_velocity_rad_per_s);
        assert!(h.angular_acceleration_rad_per_s2.norm() < 1e-6, "{:?}", h.angular_acceleration_rad_per_s2);
        // the couple is then −ω × Iω (gyroscopic) only
        assert!(h.couple_nmm.norm() < 1000.0 * 0.011 * rate * rate, "{:?}", h.couple_nmm);
    }
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("motion", name)
}

/// A motion scenario over `mot` (a path) with the 2 kg model; `extra` appended to `[motion]`.
fn motion_scenario(mot: &Path, extra: &str) -> String {
    format!(
        "[mesh]\ncontact_size_mm = 0.6\n[motion]\nfile = {:?}\nmodel = {:?}\n{extra}\n[sharing]\nmethods = [\"stress\"]\nstability = {{ kind = \"implant\", margin_deg = 5.0 }}\n",
        mot.display().to_string(),
        model_path().display().to_string()
    )
}

fn run(dir: &Path, text: &str) -> (i32, String, PathBuf) {
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let o = glenosim_command().arg("run").arg(&scenario).arg("--out").arg(&out).arg("--quiet").output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned(), out)
}

#[test]
fn every_frame_of_a_motion_balances_from_poses_json_with_its_inertia() {
    let dir = scratch("balance");
    let mot = repo_path("data/thoracoscapular/FLX21.mot");
    // a synthetic EMG over the window (validation only: it must not change the forces)
    let emg = dir.join("emg.csv");
    let rows: String = (0..=40).map(|i| { let t = 1.0 + 0.075 * i as f64; format!("{t},{}\n", 0.3 + 0.2 * (2.0 * t).sin()) }).collect();
    std::fs::write(&emg, format!("time_s,deltoid_middle\n{rows}")).unwrap();
    let extra = format!("every = 25\nstart_s = 1.0\nend_s = 4.0\nemg_validation_file = {:?}\n", emg.display().to_string());
    let text = format!("{}[output]\npressure_map_times_s = [2.0]\n", motion_scenario(&mot, &extra));
    let (code, stderr, out) = run(&dir, &text);
    assert!(code == 0 || code == 3, "{stderr}");
    let poses: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("poses.json")).unwrap()).unwrap();
    let poses = poses["poses"].as_array().unwrap();
    assert!(poses.len() >= 10, "{}", poses.len());
    let v = |x: &serde_json::Value| Vector3::new(x[0].as_f64().unwrap(), x[1].as_f64().unwrap(), x[2].as_f64().unwrap());
    let mut checked = 0;
    let mut largest_couple: f64 = 0.0;
    for p in poses {
        assert!(p["time_s"].is_number());
        if p["status"] != "converged" {
            assert!(p["message"].is_string());
            continue;
        }
        let c = v(&p["head_centre_mm"]);
        let mut force = v(&p["contact_force_n"]);
        let mut moment = v(&p["external_couple_nmm"]);
        largest_couple = largest_couple.max(moment.norm());
        for m in p["muscles"].as_array().unwrap() {
            force += v(&m["force_vector_n"]);
            moment += (v(&m["application_point_mm"]) - c).cross(&v(&m["force_vector_n"]));
        }
        // the four segments' forces m(g − a) at their centres of mass
        assert_eq!(p["external_loads"].as_array().unwrap().len(), 4);
        for l in p["external_loads"].as_array().unwrap() {
            force += v(&l["force_n"]);
            moment += (v(&l["point_mm"]) - c).cross(&v(&l["force_n"]));
        }
        // the limits (0.01 N, 0.1 N·mm); the solve's tolerance is 1e-9 relative
        assert!(force.norm() < 0.01, "{}: {force:?}", p["time_s"]);
        assert!(moment.norm() < 0.1, "{}: {moment:?} N·mm", p["time_s"]);
        checked += 1;
    }
    assert!(checked > 0, "no frame converged: {stderr}");
    // a real motion's inertia: the couple is not zero (a sweep's is)
    assert!(largest_couple > 1.0, "{largest_couple}");
    for f in ["results.csv", "work.csv", "forces_stress.sto", "activations_stress.sto", "joint_reaction_stress.sto", "head_translation_stress.sto", "power_stress.sto"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("method,time_s,elevation_deg"), "{}", &csv[..80]);
    let agreement = std::fs::read_to_string(out.join("emg_agreement.csv")).unwrap();
    let row: Vec<&str> = agreement.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(&row[..2], ["stress", "deltoid_middle"], "{agreement}");
    if row[6] == "\"\"" {
        let (r, r_max): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
        // r_max is the largest over lags that include 0
        assert!(r.abs() <= 1.0 && r_max >= r - 1e-12 && r_max <= 1.0, "{agreement}");
    }
    // joint force in BW: the subject's mass from the model's humerus, ulna and radius (Winter's 2.8 % + 1.6 %),
    // not the arm with its 2 kg load over 5 %
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let model = OsimModel::from_file(&model_path()).unwrap();
    let arm: f64 = ["humerus", "ulna", "radius"].iter().map(|b| model.body(b).unwrap().mass_kg).sum();
    let bw = summary["body_weight_n"].as_f64().unwrap();
    assert!((bw - arm / 0.044 * glenosim::geometry::GRAVITY_M_PER_S2).abs() < 1e-9 * bw, "{bw} N");
    assert!(summary["motion"]["body_mass_source"].as_str().unwrap().contains("humerus, ulna and radius"), "{}", summary["motion"]);
    // the pressure map at the time asked for, titled by time and elevation
    let svg = std::fs::read_to_string(out.join("figures/glenoid_pressure.svg")).unwrap();
    assert!(svg.contains("stress, t = 2.00 s,"), "no map at 2.0 s");
    let sto = std::fs::read_to_string(out.join("forces_stress.sto")).unwrap();
    assert!(sto.starts_with("forces_stress\nversion=1\nnRows="), "{}", &sto[..60]);
    let _ = std::fs::remove_dir_all(&dir);
}

fn assert_bad(name: &str, text: &str, mot: Option<&str>, expected: &[&str]) {
    let dir = scratch(name);
    let path = dir.join("bad.mot");
    if let Some(m) = mot {
        std::fs::write(&path, m).unwrap();
    }
    let text = text.replace("\"MOT\"", &format!("{:?}", path.display().to_string()));
    let (code, stderr, out) = run(&dir, &text);
    assert_eq!(code, 2, "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert!(!out.exists(), "{name}: an output directory was written");
    for e in expected {
        assert!(stderr.contains(e), "{name}: stderr lacks `{e}`: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// ABD21 with one cell replaced: data row `row` (1-based), column `col` (0 = time).
fn with_cell(row: usize, col: usize, value: &str) -> String {
    let text = abd21();
    let labels = text.lines().position(|l| l.starts_with("time")).unwrap() + 1;
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == labels + row {
                let mut cells: Vec<String> = l.split_whitespace().map(String::from).collect();
                cells[col] = value.into();
                cells.join("\t") + "\n"
            } else {
                l.to_string() + "\n"
            }
        })
        .collect()
}

#[test]
fn bad_motions_are_refused_naming_file_column_and_row() {
    let base = motion_scenario(Path::new("MOT"), "every = 10");
    let text = abd21();
    let header = text.lines().find(|l| l.starts_with("time")).unwrap();
    // a column the model does not have
    let renamed = text.replacen(header, &header.replacen("clav_prot", "clav_protraction", 1), 1);
    assert_bad("column", &base, Some(&renamed), &["bad.mot", "clav_protraction", "not a coordinate"]);
    // NaN in the 5th data row
    assert_bad("nan", &base, Some(&with_cell(5, 3, "NaN")), &["bad.mot", "row 5"]);
    // time going back at the 7th data row
    assert_bad("time", &base, Some(&with_cell(7, 0, "0.01")), &["bad.mot", "row 7", "time"]);
    // shoulder elevation beyond the model's range (−44.7° to 145°) in the 3rd data row
    let col = header.split_whitespace().position(|c| c == "shoulder_elv").unwrap();
    assert_bad("range", &base, Some(&with_cell(3, col, "170.0")), &["bad.mot", "row 3", "shoulder_elv"]);
    // an EMG table that does not cover the motion's frames
    let dir = scratch("emg-file");
    let emg = dir.join("short_emg.csv");
    std::fs::write(&emg, "time_s,deltoid_middle\n0.0,0.1\n1.0,0.2\n").unwrap();
    let short = base.replacen("every = 10", &format!("every = 10\nemg_validation_file = {:?}", emg.display().to_string()), 1);
    assert_bad("emg", &short, Some(&abd21()), &["motion.emg_validation_file", "short_emg.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
    // [kinematics] and [motion] together
    let both = format!("{base}[kinematics]\narm_mass_kg = 3.0\n");
    assert_bad("both", &both, Some(&abd21()), &["scenario.toml", "[kinematics]", "[motion]"]);
    // a .mot without its model
    let no_model = base.lines().filter(|l| !l.starts_with("model")).collect::<Vec<_>>().join("\n");
    assert_bad("model", &no_model, Some(&abd21()), &["motion.model", "bad.mot"]);
    // a filter cut-off above the Nyquist frequency of the 100 Hz file
    let cutoff = base.replace("every = 10", "every = 10\nfilter_cutoff_hz = 80.0");
    assert_bad("cutoff", &cutoff, Some(&abd21()), &["motion.filter_cutoff_hz", "bad.mot"]);
    // a phase outside the frames kept
    let phase = format!("{base}[[motion.phase]]\nname = \"late\"\nstart_s = 5.0\nend_s = 50.0\n");
    assert_bad("phase", &phase, Some(&abd21()), &["motion.phase[0]", "late"]);
    // a pressure map at a time outside the frames kept
    let late_map = format!("{base}[output]\npressure_map_times_s = [1.0, 50.0]\n");
    assert_bad("map-time", &late_map, Some(&abd21()), &["output.pressure_map_times_s", "50 s", "outside"]);
}

#[test]
fn body_weight_of_a_motion_is_the_given_mass_or_the_estimate_from_the_model_arm() {
    let mot = repo_path("data/thoracoscapular/ABD21.mot");
    let dir = scratch("body-mass");
    let scenario = dir.join("scenario.toml");
    let bw = |extra: &str| {
        let text = motion_scenario(&mot, &format!("every = 50\n{extra}"));
        let loaded = glenosim::scenario::LoadedScenario::from_str(&text, &scenario).unwrap();
        let setup = glenosim::study::abduction::setup(&loaded).unwrap();
        (setup.body_weight_n, setup.motion.unwrap().body_mass_source)
    };
    let g = glenosim::geometry::GRAVITY_M_PER_S2;
    let (given, source) = bw("body_mass_kg = 70.0");
    assert!((given - 70.0 * g).abs() < 1e-9, "{given}");
    assert_eq!(source, "[motion] body_mass_kg");
    // the shared model's humerus 1.765 kg, ulna 0.866 kg, radius 0.183 kg over Winter's 0.028 + 0.016:
    // 63.96 kg, whatever the 2 kg in its hand body
    let (estimated, source) = bw("");
    assert!((estimated / g - 63.964).abs() < 1e-3, "{} kg", estimated / g);
    assert!(source.contains("humerus, ulna and radius"), "{source}");
    let _ = std::fs::remove_dir_all(&dir);
}
