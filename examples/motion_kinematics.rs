//! Writes glenosim's kinematics of a measured motion as a CSV, for the comparison with OpenSim
//! in `validation/motion/` (docs/MODEL.md §5.1).
//!
//! ```text
//! cargo run --release --example motion_kinematics -- MODEL.osim MOTION.mot OUT.csv [EVERY]
//! ```
//!
//! One row per kept frame: `time_s`; the rotations (row-major r00 … r22) `st` (scapula → thorax),
//! `gh` (humerus → scapula), `sg` (scapula → ground), `tg` (thorax → ground), all in glenosim's
//! frames; gravity in the scapula frame `g_x, g_y, g_z`; the ISB angles (degrees); then every
//! body of the model in ground as OpenSim reports it (`BODY_r00 … BODY_r22`, `BODY_x_m …`).
//! Bad input exits 2 with the message of the motion reader.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use glenosim::motion::{load_model_motion, storage::StorageTable, FrameSelection, ModelKinematics, OsimModel};
use nalgebra::Rotation3;

fn push_rotation(line: &mut String, r: &Rotation3<f64>) {
    for i in 0..3 {
        for j in 0..3 {
            write!(line, ",{}", r[(i, j)]).unwrap();
        }
    }
}

fn run(args: &[String]) -> Result<(), String> {
    let [model, motion, out, rest @ ..] = args else {
        return Err("usage: motion_kinematics MODEL.osim MOTION.mot OUT.csv [EVERY]".into());
    };
    let every = match rest.first() {
        Some(s) => s.parse().map_err(|_| format!("EVERY: `{s}` is not a count"))?,
        None => 1,
    };
    let kin = ModelKinematics::new(OsimModel::from_file(Path::new(model)).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let table = StorageTable::from_file(Path::new(motion)).map_err(|e| e.to_string())?;
    let m = load_model_motion(&table, &kin, &FrameSelection { every, ..Default::default() }).map_err(|e| e.to_string())?;
    let coords = m.coordinates.as_ref().expect("model-driven motion");

    let mut text = String::from("time_s");
    for p in ["st", "gh", "sg", "tg"] {
        for k in 0..9 {
            write!(text, ",{p}_r{}{}", k / 3, k % 3).unwrap();
        }
    }
    text.push_str(",g_x,g_y,g_z,st_internal_rotation_deg,st_upward_rotation_deg,st_posterior_tilt_deg");
    for p in ["gh", "ht"] {
        write!(text, ",{p}_plane_of_elevation_deg,{p}_elevation_deg,{p}_axial_rotation_deg").unwrap();
    }
    for b in &kin.tree.bodies {
        for k in 0..9 {
            write!(text, ",{b}_r{}{}", k / 3, k % 3).unwrap();
        }
        write!(text, ",{b}_x_m,{b}_y_m,{b}_z_m").unwrap();
    }
    text.push('\n');
    for (f, q) in m.frames.iter().zip(&coords.rows) {
        let mut line = format!("{}", f.time_s);
        for r in [&f.scapula_to_thorax, &f.humerus_to_scapula, &f.scapula_to_ground, &f.thorax_to_ground] {
            push_rotation(&mut line, r);
        }
        let g = f.gravity_dir_scapula;
        let (s, gh, ht) = (f.scapulothoracic, f.glenohumeral, f.humerothoracic);
        write!(line, ",{},{},{},{},{},{}", g.x, g.y, g.z, s.internal_rotation_deg, s.upward_rotation_deg, s.posterior_tilt_deg).unwrap();
        for a in [gh, ht] {
            write!(line, ",{},{},{}", a.plane_of_elevation_deg, a.elevation_deg, a.axial_rotation_deg).unwrap();
        }
        let poses = kin.body_poses(q);
        for x in &poses.in_ground {
            push_rotation(&mut line, &x.rotation.to_rotation_matrix());
            let p = x.translation.vector;
            write!(line, ",{},{},{}", p.x, p.y, p.z).unwrap();
        }
        text.push_str(&line);
        text.push('\n');
    }
    std::fs::write(out, text).map_err(|e| format!("{out}: {e}"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
