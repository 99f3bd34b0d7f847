//! Measured motions: reading them and turning each frame into the rotations glenosim's
//! mechanics uses (docs/MODEL.md §5.1).
//!
//! Two inputs:
//! - an OpenSim `.mot`/`.sto` table of a model's coordinates ([`storage`]) together with that
//!   model's `.osim` file ([`osim`]): each frame's body poses come from the model's own joint
//!   definitions ([`joints`]), mapped to glenosim's frames by its bony landmarks
//!   ([`landmarks`], [`kinematics`]);
//! - a CSV of ISB angles ([`isb_csv`]): scapulothoracic and glenohumeral or humerothoracic
//!   angles, the thorax upright.
//!
//! Either way a [`Motion`] is a list of [`MotionFrame`]s, each holding
//!
//! ```text
//! R_ST  scapula → thorax,  R_GH  humerus → scapula,  R_HT = R_ST R_GH,
//! R_GS  scapula → ground,  ĝ_S = R_GSᵀ ĝ  gravity in the scapula frame,
//! ```
//!
//! and the ISB angles of the frame. [`FrameSelection`] keeps a time window and every N-th frame.
//! Every error ([`MotionError`]) names the file and, where it applies, the column and the row.
//!
//! This layer knows nothing of muscles, contact or scenarios: a scenario's `[motion]` table
//! (`file`, `model`, `every`, `start_s`, `end_s`) maps one to one onto [`load_motion`]'s
//! arguments.

use std::path::Path;

use nalgebra::{Rotation3, Vector3};
use thiserror::Error;

use crate::geometry::rotation::scapula_yxz_angles;
use crate::geometry::{ArmPose, ScapulaAngles};

pub mod angles;
pub mod dynamics;
pub mod isb_csv;
pub mod joints;
pub mod kinematics;
pub mod landmarks;
pub mod osim;
pub mod storage;

pub use angles::HumerusAngles;
pub use kinematics::ModelKinematics;
pub use osim::OsimModel;

/// Errors of motion input, each naming the file (or the key) and where in it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MotionError {
    /// The file as a whole: cannot be read, no header end, no rows, a missing column.
    #[error("{file}: {message}")]
    File { file: String, message: String },
    /// A line of the file (1-based).
    #[error("{file}:{line}: {message}")]
    Line { file: String, line: usize, message: String },
    /// One value: data row (1-based), its line in the file (1-based) and its column.
    #[error("{file}: row {row} (line {line}), column `{column}`: {message}")]
    Cell { file: String, line: usize, row: usize, column: String, message: String },
    /// A whole column.
    #[error("{file}: column `{column}` {message}")]
    Column { file: String, column: String, message: String },
    /// An element of a model file, by its path (`JointSet/GlenoHumeral/…`).
    #[error("{file}: {element}: {message}")]
    Model { file: String, element: String, message: String },
    /// A selection key (`motion.every`, …).
    #[error("{key}: {message}")]
    Selection { key: String, message: String },
}

/// Which frames of a motion to keep: those with `start_s ≤ t ≤ end_s` (each bound optional),
/// then every `every`-th of them, starting with the first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSelection {
    /// Keep one frame in `every` (≥ 1).
    pub every: usize,
    /// First time kept, s.
    pub start_s: Option<f64>,
    /// Last time kept, s.
    pub end_s: Option<f64>,
}

impl Default for FrameSelection {
    fn default() -> Self {
        Self { every: 1, start_s: None, end_s: None }
    }
}

impl FrameSelection {
    /// Indices of the kept frames among `times_s` (strictly increasing) of `file`.
    pub fn indices(&self, file: &str, times_s: &[f64]) -> Result<Vec<usize>, MotionError> {
        let bad = |key: &str, message: String| MotionError::Selection { key: format!("motion.{key}"), message };
        if self.every == 0 {
            return Err(bad("every", "must be at least 1".into()));
        }
        for (key, v) in [("start_s", self.start_s), ("end_s", self.end_s)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(bad(key, "is not a finite time".into()));
            }
        }
        let (lo, hi) = (self.start_s.unwrap_or(f64::NEG_INFINITY), self.end_s.unwrap_or(f64::INFINITY));
        if lo > hi {
            return Err(bad("end_s", format!("{hi} s is before start_s = {lo} s")));
        }
        let kept: Vec<usize> =
            (0..times_s.len()).filter(|&i| times_s[i] >= lo && times_s[i] <= hi).step_by(self.every).collect();
        if kept.is_empty() {
            let (Some(first), Some(last)) = (times_s.first(), times_s.last()) else {
                return Err(MotionError::File { file: file.into(), message: "the motion has no frames".into() });
            };
            return Err(bad("start_s", format!("no frame of {file} ({first} s to {last} s) lies in the window {lo} s to {hi} s")));
        }
        Ok(kept)
    }
}

/// One frame of a motion, in glenosim's frames (ISB thorax and scapula; the humerus frame of the
/// muscle data; ground with y up).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFrame {
    /// Time, s.
    pub time_s: f64,
    /// Scapula → thorax.
    pub scapula_to_thorax: Rotation3<f64>,
    /// Humerus → scapula (the glenohumeral rotation R_GH).
    pub humerus_to_scapula: Rotation3<f64>,
    /// Humerus → thorax.
    pub humerus_to_thorax: Rotation3<f64>,
    /// Thorax → ground.
    pub thorax_to_ground: Rotation3<f64>,
    /// Scapula → ground.
    pub scapula_to_ground: Rotation3<f64>,
    /// Unit gravity direction in the scapula frame.
    pub gravity_dir_scapula: Vector3<f64>,
    /// Scapulothoracic ISB Y-X'-Z'' angles.
    pub scapulothoracic: ScapulaAngles,
    /// Glenohumeral ISB Y-X'-Y'' angles (of the ISB humerus axes).
    pub glenohumeral: HumerusAngles,
    /// Humerothoracic ISB Y-X'-Y'' angles (of the ISB humerus axes).
    pub humerothoracic: HumerusAngles,
}

impl MotionFrame {
    /// A frame from the thorax, scapula and humerus orientations in ground; `humerus_isb` holds
    /// the ISB humerus axes in the humerus frame (identity when they are the same).
    pub fn new(
        time_s: f64,
        thorax_to_ground: Rotation3<f64>,
        scapula_to_ground: Rotation3<f64>,
        humerus_to_ground: Rotation3<f64>,
        humerus_isb: &Rotation3<f64>,
        gravity_dir_ground: Vector3<f64>,
    ) -> Self {
        let scapula_to_thorax = thorax_to_ground.inverse() * scapula_to_ground;
        let humerus_to_scapula = scapula_to_ground.inverse() * humerus_to_ground;
        let humerus_to_thorax = thorax_to_ground.inverse() * humerus_to_ground;
        let (internal, upward, tilt) = scapula_yxz_angles(&scapula_to_thorax);
        Self {
            time_s,
            scapulothoracic: ScapulaAngles { internal_rotation_deg: internal, upward_rotation_deg: upward, posterior_tilt_deg: tilt },
            glenohumeral: angles::humerus_yxy_isb_angles(&(humerus_to_scapula * humerus_isb)),
            humerothoracic: angles::humerus_yxy_isb_angles(&(humerus_to_thorax * humerus_isb)),
            gravity_dir_scapula: scapula_to_ground.inverse() * gravity_dir_ground,
            scapula_to_thorax,
            humerus_to_scapula,
            humerus_to_thorax,
            thorax_to_ground,
            scapula_to_ground,
        }
    }

    /// The frame as an [`ArmPose`], what the muscles, loads and solver take. The humerothoracic
    /// angles are given in glenosim's convention (axial rotation ψ_g = ψ_ISB + φ, docs/MODEL.md
    /// §5) of the frame's humerus axes; the glenohumeral elevation is the signed angle in the
    /// scapular plane from the scapula's −y to the shaft, as for a sweep.
    pub fn arm_pose(&self) -> ArmPose {
        let ht = angles::humerus_yxy_isb_angles(&self.humerus_to_thorax);
        let shaft = self.humerus_to_scapula * -Vector3::y();
        ArmPose {
            elevation_deg: ht.elevation_deg,
            plane_of_elevation_deg: ht.plane_of_elevation_deg,
            axial_rotation_deg: ht.axial_rotation_deg + ht.plane_of_elevation_deg,
            scapula_angles: self.scapulothoracic,
            rhythm_extrapolated: false,
            scapula_to_thorax: self.scapula_to_thorax,
            humerus_to_thorax: self.humerus_to_thorax,
            humerus_to_scapula: self.humerus_to_scapula,
            gravity_dir_scapula: self.gravity_dir_scapula,
            glenohumeral_elevation_deg: shaft.z.atan2(-shaft.y).to_degrees(),
        }
    }
}

/// A motion ready for the mechanics.
#[derive(Debug, Clone)]
pub struct Motion {
    /// The motion file.
    pub file: String,
    /// The kept frames, in time order.
    pub frames: Vec<MotionFrame>,
    /// For a model-driven motion: the model's coordinates at the kept frames (for velocities and
    /// accelerations of the arm's segments).
    pub coordinates: Option<storage::CoordinateTable>,
}

/// Load a motion: `.mot`/`.sto` with its `model` (`.osim`), or `.csv` of ISB angles (no model),
/// keeping the frames `selection` asks for.
pub fn load_motion(file: &Path, model: Option<&Path>, selection: &FrameSelection) -> Result<Motion, MotionError> {
    let name = file.display().to_string();
    let ext = file.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match (ext.as_str(), model) {
        ("mot" | "sto", Some(m)) => {
            let kin = ModelKinematics::new(OsimModel::from_file(m)?)?;
            load_model_motion(&storage::StorageTable::from_file(file)?, &kin, selection)
        }
        ("mot" | "sto", None) => Err(MotionError::Selection {
            key: "motion.model".into(),
            message: format!("{name} holds a model's coordinates: give the model file (.osim) they belong to"),
        }),
        ("csv", None) => isb_csv::read(file, selection),
        ("csv", Some(m)) => Err(MotionError::Selection {
            key: "motion.model".into(),
            message: format!("{name} is a CSV of ISB angles, which needs no model; remove {}", m.display()),
        }),
        _ => Err(MotionError::File { file: name, message: "a motion must be .mot or .sto (OpenSim) or .csv (ISB angles)".into() }),
    }
}

/// A model-driven motion from a storage table already read.
pub fn load_model_motion(
    table: &storage::StorageTable,
    kin: &ModelKinematics,
    selection: &FrameSelection,
) -> Result<Motion, MotionError> {
    let all = storage::CoordinateTable::for_model(table, &kin.model)?;
    let kept = selection.indices(&all.file, &all.times_s)?;
    let coordinates = storage::CoordinateTable {
        file: all.file.clone(),
        times_s: kept.iter().map(|&i| all.times_s[i]).collect(),
        rows: kept.iter().map(|&i| all.rows[i].clone()).collect(),
        lines: kept.iter().map(|&i| all.lines[i]).collect(),
    };
    let frames = coordinates.times_s.iter().zip(&coordinates.rows).map(|(&t, q)| kin.frame(t, q)).collect();
    Ok(Motion { file: all.file, frames, coordinates: Some(coordinates) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_keeps_the_window_then_every_nth() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        let s = FrameSelection { every: 3, start_s: Some(0.15), end_s: Some(0.85) };
        assert_eq!(s.indices("m", &t).unwrap(), [2, 5, 8]);
        assert_eq!(FrameSelection::default().indices("m", &t).unwrap().len(), 10);
        let e = FrameSelection { every: 0, ..Default::default() }.indices("m", &t).unwrap_err().to_string();
        assert!(e.starts_with("motion.every"), "{e}");
        let e = FrameSelection { start_s: Some(2.0), ..Default::default() }.indices("m.mot", &t).unwrap_err().to_string();
        assert!(e.contains("m.mot") && e.contains("no frame"), "{e}");
        let e = FrameSelection::default().indices("m.mot", &[]).unwrap_err().to_string();
        assert!(e.contains("m.mot") && e.contains("no frames"), "{e}");
        let e = FrameSelection { start_s: Some(0.5), end_s: Some(0.2), ..Default::default() }.indices("m", &t).unwrap_err();
        assert!(e.to_string().starts_with("motion.end_s"), "{e}");
    }

    #[test]
    fn arm_pose_of_an_upright_frame_is_the_sweep_pose() {
        // the same scapula and humerus orientations as a sweep pose give the same ArmPose
        let rhythm = crate::geometry::ScapularRhythm::constant_ratio(2.0).unwrap();
        let sweep = crate::geometry::arm_pose(70.0, 34.45, 12.0, &rhythm).unwrap();
        let f = MotionFrame::new(
            0.0,
            Rotation3::identity(),
            sweep.scapula_to_thorax,
            sweep.humerus_to_thorax,
            &Rotation3::identity(),
            -Vector3::y(),
        );
        let p = f.arm_pose();
        assert!((p.humerus_to_scapula.matrix() - sweep.humerus_to_scapula.matrix()).norm() < 1e-12);
        assert!((p.gravity_dir_scapula - sweep.gravity_dir_scapula).norm() < 1e-12);
        for (a, b) in [
            (p.elevation_deg, sweep.elevation_deg),
            (p.plane_of_elevation_deg, sweep.plane_of_elevation_deg),
            (p.axial_rotation_deg, sweep.axial_rotation_deg),
            (p.glenohumeral_elevation_deg, sweep.glenohumeral_elevation_deg),
            (p.scapula_angles.upward_rotation_deg, sweep.scapula_angles.upward_rotation_deg),
        ] {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
}
