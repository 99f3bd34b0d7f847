//! The arm's inertia along a measured motion (docs/MODEL.md §5.2): the model's coordinates
//! low-pass filtered, every body's pose from the model's joint tree, and by differentiation of
//! the filtered kinematics the accelerations of the arm segments' centres of mass and their
//! angular velocities and accelerations; from them the loads on the free body humerus + forearm
//! + hand (the elbow's joint force is internal to it).
//!
//! ```text
//! q̃(t)   = low-pass(q(t))            2nd-order Butterworth, forward and backward (zero lag),
//!                                     cut-off `cutoff_hz` (Winter 2009: 6 Hz for arm kinematics)
//! p_b(t) = X_G,b(q̃) · com_b          centre of mass of segment b in ground, m
//! a_b    = d²p_b/dt²                  m/s²
//! ω̂_b    = Ṙ_G,b R_G,bᵀ               ω_b its axial vector (skew part), rad/s
//! α_b    = dω_b/dt                    rad/s²
//! I_b,G  = R_G,b I_b R_G,bᵀ           inertia about the centre of mass, ground axes
//! F_b    = m_b (g − a_b)              at p_b: weight and d'Alembert force, N
//! M_b    = −(I_b,G α_b + ω_b × I_b,G ω_b)   pure couple, N·m
//! ```
//!
//! A mass held in the hand (`hand_mass_kg`) is a point at the hand's centre of mass:
//! m_h (g − a_hand), no couple. Everything is then expressed in glenosim's scapula frame,
//! vectors by R_GSᵀ (R_GS the ISB scapula axes in ground), points as offsets from the
//! glenohumeral centre (the origin of the model's `GlenoHumeral` parent frame) in mm, couples in
//! N·mm: the [`ArmLoads`] the pose solve takes.
//!
//! The frames handed to the mechanics are those of the filtered coordinates, so that pose and
//! loads belong to the same kinematics.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::joints::BodyPoses;
use super::storage::CoordinateTable;
use super::{FrameSelection, ModelKinematics, Motion, MotionError, MotionFrame};
use crate::muscle::arm_load::ArmLoads;
use crate::signal::filter::{derivative, low_pass_zero_lag, second_derivative};

/// The segments of the free body the humerus carries, in the model's names.
pub const ARM_SEGMENTS: [&str; 4] = ["humerus", "ulna", "radius", "hand"];

/// Upper arm's and forearm's fractions of body mass, 0.028 and 0.016: Winter's anthropometric table
/// (Dempster's cadaver data; `reference/arm_inertia.csv`, the source of the sweep's 0.050 arm).
pub const UPPER_ARM_AND_FOREARM_MASS_FRACTION: f64 = 0.028 + 0.016;

/// The subject's body mass estimated from a model's arm, kg: (m_humerus + m_ulna + m_radius) /
/// (0.028 + 0.016) ([`UPPER_ARM_AND_FOREARM_MASS_FRACTION`]). A model of the thorax and one arm,
/// such as the thoracoscapular model, holds no whole body whose masses could be summed (its
/// bodies sum to 24.7 kg), and its scaled arm segments are the subject's; the hand is left out
/// because a load held in the hand is often added to the hand body (the 2 kg model's hand is
/// 2.411 kg). `None` when a segment is missing.
pub fn body_mass_from_arm_kg(model: &super::OsimModel) -> Option<f64> {
    let m = ["humerus", "ulna", "radius"].iter().map(|b| model.body(b).map(|b| b.mass_kg)).sum::<Option<f64>>()?;
    Some(m / UPPER_ARM_AND_FOREARM_MASS_FRACTION)
}

/// Relative spread of the sampling interval accepted by the filter (a filter assumes a constant
/// rate; IK output written with 4–6 decimals of time spreads by well under 1 %).
const SAMPLING_SPREAD: f64 = 0.01;

/// One segment's state at one frame, glenosim's scapula frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentState {
    /// Segment (`humerus`, `ulna`, `radius`, `hand`, or `hand_mass`).
    pub name: String,
    pub mass_kg: f64,
    /// Centre of mass relative to the glenohumeral centre, mm.
    pub com_offset_mm: Vector3<f64>,
    /// Acceleration of the centre of mass, m/s².
    pub acceleration_m_per_s2: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity_rad_per_s: Vector3<f64>,
    /// Angular acceleration, rad/s².
    pub angular_acceleration_rad_per_s2: Vector3<f64>,
    /// Weight and d'Alembert force m (g − a), N.
    pub force_n: Vector3<f64>,
    /// Inertial couple −(I α + ω × I ω), N·mm.
    pub couple_nmm: Vector3<f64>,
}

/// The arm's segments at one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmDynamics {
    pub segments: Vec<SegmentState>,
}

impl ArmDynamics {
    /// The loads on the humerus: each segment's force at its centre of mass, the sum of the couples.
    pub fn loads(&self) -> ArmLoads {
        ArmLoads {
            forces: self.segments.iter().map(|s| (s.force_n, s.com_offset_mm)).collect(),
            couple_nmm: self.segments.iter().map(|s| s.couple_nmm).sum(),
        }
    }

    /// Σ m: the mass the humerus carries, kg.
    pub fn mass_kg(&self) -> f64 {
        self.segments.iter().map(|s| s.mass_kg).sum()
    }
}

/// A model-driven motion with its arm dynamics: the coordinates of `all` (every row of the file)
/// filtered at `cutoff_hz`, frames and dynamics at the rows `selection` keeps.
pub fn filtered_motion(
    all: &CoordinateTable,
    kin: &ModelKinematics,
    selection: &FrameSelection,
    cutoff_hz: f64,
    hand_mass_kg: f64,
) -> Result<(Motion, Vec<ArmDynamics>), MotionError> {
    let file = all.file.clone();
    let kept = selection.indices(&file, &all.times_s)?;
    let t = &all.times_s;
    let n = t.len();
    let too_short = || MotionError::File { file: file.clone(), message: format!("{n} rows: filtering and differentiating need at least 10") };
    if n < 10 {
        return Err(too_short());
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    for i in 1..n {
        let step = t[i] - t[i - 1];
        if (step - dt).abs() > SAMPLING_SPREAD * dt {
            return Err(MotionError::Cell {
                file,
                line: all.lines[i],
                row: i + 1,
                column: "time".into(),
                message: format!(
                    "a time step of {step} s where the motion's mean is {dt} s: filtering needs a constant sampling rate (within {} %)",
                    100.0 * SAMPLING_SPREAD
                ),
            });
        }
    }
    let rate_hz = 1.0 / dt;
    if !(cutoff_hz > 0.0 && cutoff_hz < 0.5 * rate_hz) {
        return Err(MotionError::Selection {
            key: "motion.filter_cutoff_hz".into(),
            message: format!("{cutoff_hz} Hz must lie between 0 and half the sampling rate of {file} ({:.1} Hz)", 0.5 * rate_hz),
        });
    }
    let signal_err = |what: &str, e: crate::signal::SignalError| MotionError::File { file: file.clone(), message: format!("{what}: {e}") };
    // filter every coordinate over the whole file (the window's edges then carry no filter transient)
    let n_coord = kin.model.coordinates.len();
    let mut q = vec![vec![0.0; n_coord]; n];
    for j in 0..n_coord {
        let column: Vec<f64> = all.rows.iter().map(|r| r[j]).collect();
        let smooth = low_pass_zero_lag(&column, rate_hz, cutoff_hz)
            .map_err(|e| signal_err(&format!("filtering `{}`", kin.model.coordinates[j].name), e))?;
        for (row, v) in q.iter_mut().zip(smooth) {
            row[j] = v;
        }
    }
    let poses: Vec<BodyPoses> = q.iter().map(|row| kin.body_poses(row)).collect();
    let mut segments = Vec::new();
    for name in ARM_SEGMENTS {
        let body = kin.model.body(name).ok_or_else(|| MotionError::Model {
            file: kin.model.file.clone(),
            element: format!("BodySet/{name}"),
            message: "missing: the arm's inertia needs the humerus, ulna, radius and hand".into(),
        })?;
        segments.push((name, body.mass_kg, body.mass_center_m, body.inertia_kg_m2, None));
    }
    if hand_mass_kg > 0.0 {
        let hand = kin.model.body("hand").expect("checked above");
        segments.push(("hand_mass", hand_mass_kg, hand.mass_center_m, Matrix3::zeros(), Some("hand")));
    }
    // per segment: centre of mass in ground and orientation over every row, then their derivatives
    let mut states: Vec<Vec<SegmentState>> = vec![Vec::new(); kept.len()];
    let g_ground = kin.model.gravity_m_per_s2;
    let scapula_to_ground: Vec<Rotation3<f64>> = kept
        .iter()
        .map(|&i| poses[i].get("scapula").expect("checked in ModelKinematics::new").rotation.to_rotation_matrix() * kin.frames.scapula_isb)
        .collect();
    let gh_centre: Vec<Vector3<f64>> = kept
        .iter()
        .map(|&i| (poses[i].get("scapula").expect("checked") * nalgebra::Point3::from(kin.frames.gh_centre_in_scapula_m)).coords)
        .collect();
    for (name, mass_kg, com, inertia, carrier) in segments {
        let body = carrier.unwrap_or(name);
        let iso = |i: usize| poses[i].get(body).expect("checked above");
        let p: Vec<Vector3<f64>> = (0..n).map(|i| (iso(i) * nalgebra::Point3::from(com)).coords).collect();
        let r: Vec<Matrix3<f64>> = (0..n).map(|i| *iso(i).rotation.to_rotation_matrix().matrix()).collect();
        let mut a = vec![Vector3::zeros(); n];
        for k in 0..3 {
            let pk: Vec<f64> = p.iter().map(|v| v[k]).collect();
            for (ai, v) in a.iter_mut().zip(second_derivative(t, &pk).map_err(|e| signal_err("acceleration", e))?) {
                ai[k] = v;
            }
        }
        // Ṙ entry by entry, then ω̂ = Ṙ Rᵀ (its skew part: Ṙ Rᵀ is skew up to the differencing error)
        let mut r_dot = vec![Matrix3::zeros(); n];
        for (row, col) in (0..3).flat_map(|a| (0..3).map(move |b| (a, b))) {
            let entry: Vec<f64> = r.iter().map(|m| m[(row, col)]).collect();
            for (d, v) in r_dot.iter_mut().zip(derivative(t, &entry).map_err(|e| signal_err("angular velocity", e))?) {
                d[(row, col)] = v;
            }
        }
        let omega: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                let w = r_dot[i] * r[i].transpose();
                let s = 0.5 * (w - w.transpose());
                Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
            })
            .collect();
        let mut alpha = vec![Vector3::zeros(); n];
        for k in 0..3 {
            let wk: Vec<f64> = omega.iter().map(|v| v[k]).collect();
            for (ai, v) in alpha.iter_mut().zip(derivative(t, &wk).map_err(|e| signal_err("angular acceleration", e))?) {
                ai[k] = v;
            }
        }
        for (f, &i) in kept.iter().enumerate() {
            let to_s = scapula_to_ground[f].inverse();
            let i_ground = r[i] * inertia * r[i].transpose();
            let couple_ground = -(i_ground * alpha[i] + omega[i].cross(&(i_ground * omega[i])));
            states[f].push(SegmentState {
                name: name.to_string(),
                mass_kg,
                com_offset_mm: to_s * (p[i] - gh_centre[f]) * 1000.0,
                acceleration_m_per_s2: to_s * a[i],
                angular_velocity_rad_per_s: to_s * omega[i],
                angular_acceleration_rad_per_s2: to_s * alpha[i],
                force_n: to_s * ((g_ground - a[i]) * mass_kg),
                couple_nmm: to_s * couple_ground * 1000.0,
            });
        }
    }
    let frames: Vec<MotionFrame> = kept.iter().map(|&i| kin.frame(t[i], &q[i])).collect();
    let coordinates = CoordinateTable {
        file: file.clone(),
        times_s: kept.iter().map(|&i| t[i]).collect(),
        rows: kept.iter().map(|&i| q[i].clone()).collect(),
        lines: kept.iter().map(|&i| all.lines[i]).collect(),
    };
    let dynamics = states.into_iter().map(|segments| ArmDynamics { segments }).collect();
    Ok((Motion { file, frames, coordinates: Some(coordinates) }, dynamics))
}
