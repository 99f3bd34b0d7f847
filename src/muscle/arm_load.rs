//! External loads on the humerus at a pose: the arm's weight at its centre of mass and an
//! optional load held in the hand, as (force N, point mm) pairs in the scapula frame, plus a
//! pure couple (a motion's inertial moments; zero in a sweep).
//!
//!   W = m · g · ĝ at  c + R_GH · r_com,   H = h · ĝ at  c + R_GH · r_hand,
//!
//! with ĝ the unit gravity in the scapula frame, g = 9.81 m/s², R_GH the humerus → scapula
//! rotation and r_com, r_hand in the humerus frame relative to the head centre.
//!
//! - r_com = (19.8, −298.6, 3.3) mm: centre of mass of the straight arm (humerus, ulna, radius,
//!   hand with every elbow/forearm/wrist coordinate at 0: elbow extended, forearm neutral) of
//!   MoBL-ARMS 4.1, derived from its body masses and joint offsets
//!   (`shared/reference/arm_inertia.csv`). The mass is the scenario's (3.75 kg by default),
//!   not MoBL-ARMS' 3.92 kg: only the position is taken from the model.
//! - r_hand = (25.48, −601.46, 33.90) mm: the MoBL-ARMS hand's centre of mass in the same
//!   straight-arm pose, the sum of the joint offsets elbow (6.1, −290.4, −12.3) + radioulnar
//!   (0.4, −11.503, 19.999) + radiocarpal (18, −242, 25) + wrist_hand (3.992, −15.054, 2.327)
//!   and the hand's mass centre (−3.013, −42.499, −1.122) mm (`joints_MoBL_ARMS_41.csv`,
//!   `bodies_MoBL_ARMS_41.csv`).

use nalgebra::Vector3;

use crate::geometry::{ArmPose, GRAVITY_M_PER_S2};

/// Straight-arm centre of mass, humerus frame relative to the head centre, mm (MoBL-ARMS 4.1).
pub const ARM_COM_HUMERUS_MM: [f64; 3] = [19.8, -298.6, 3.3];
/// Hand centre of mass with the arm straight, humerus frame relative to the head centre, mm.
pub const HAND_POINT_HUMERUS_MM: [f64; 3] = [25.479, -601.456, 33.904];

/// Loads that ride on the humerus at one pose, fixed in the scapula frame: forces (N) each
/// with its point of application as an offset from the head centre (mm), and a pure couple
/// (N·mm). A sweep has the arm's weight and the hand load ([`ArmLoads::weight_and_hand`]); a
/// measured motion adds the arm segments' d'Alembert forces −m·a at their centres of mass and
/// their inertial couples −(I·α + ω × I·ω) (`motion::dynamics`, docs/MODEL.md §5.2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmLoads {
    /// (force N, offset of its point from the head centre mm), scapula frame.
    pub forces: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Σ of the pure couples on the humerus, scapula frame, N·mm.
    pub couple_nmm: Vector3<f64>,
}

impl ArmLoads {
    /// The arm's weight (always) and the hand load (when `hand_load_n` ≠ 0), no couple.
    pub fn weight_and_hand(pose: &ArmPose, arm_mass_kg: f64, hand_load_n: f64) -> Self {
        let g = pose.gravity_dir_scapula;
        let offset = |r: [f64; 3]| pose.humerus_to_scapula * Vector3::from(r);
        let mut forces = vec![(arm_mass_kg * GRAVITY_M_PER_S2 * g, offset(ARM_COM_HUMERUS_MM))];
        if hand_load_n != 0.0 {
            forces.push((hand_load_n * g, offset(HAND_POINT_HUMERUS_MM)));
        }
        Self { forces, couple_nmm: Vector3::zeros() }
    }

    /// The loads on a head whose centre sits at `offset_humerus_mm` from the anatomical centre
    /// (humerus frame; `geometry::HeadPlacement`): every point of the arm, held relative to the
    /// head centre, moves by −R_GH·o; the forces and the couple are unchanged.
    pub fn with_head_offset(mut self, pose: &ArmPose, offset_humerus_mm: Vector3<f64>) -> Self {
        let shift = pose.humerus_to_scapula * offset_humerus_mm;
        for (_, r) in &mut self.forces {
            *r -= shift;
        }
        self
    }

    /// The loads with the head centre at `head_centre_mm`: each force at c + offset.
    pub fn at(&self, head_centre_mm: Vector3<f64>) -> ExternalLoads {
        ExternalLoads {
            forces: self.forces.iter().map(|(f, r)| (*f, head_centre_mm + r)).collect(),
            couple_nmm: self.couple_nmm,
        }
    }
}

/// The external loads on the humerus with the head at a given centre: forces at their points
/// (N, mm) and a pure couple (N·mm), scapula frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExternalLoads {
    /// (force N, point of application mm), scapula frame.
    pub forces: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Pure couple, N·mm.
    pub couple_nmm: Vector3<f64>,
}

/// The arm's weight (always) and the hand load (when `hand_load_n` ≠ 0), each as
/// (force N, point of application mm), scapula frame.
pub fn external_loads(pose: &ArmPose, head_centre_mm: Vector3<f64>, arm_mass_kg: f64, hand_load_n: f64) -> ExternalLoads {
    ArmLoads::weight_and_hand(pose, arm_mass_kg, hand_load_n).at(head_centre_mm)
}

/// Σ force, N: the resultant of the loads, their term of the humerus's force equation. The
/// loads ride on the humerus and keep their direction, so it does not depend on the head
/// centre (their moment about it does not either, see [`moment_about`]).
pub fn resultant(loads: &ExternalLoads) -> Vector3<f64> {
    loads.forces.iter().map(|(f, _)| f).sum()
}

/// Σ (point − c) × force + couple, N·mm: the moment of the loads about the head centre c.
pub fn moment_about(loads: &ExternalLoads, head_centre_mm: Vector3<f64>) -> Vector3<f64> {
    loads.forces.iter().map(|(f, p)| (p - head_centre_mm).cross(f)).sum::<Vector3<f64>>() + loads.couple_nmm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{arm_pose, ScapularRhythm};

    #[test]
    fn weight_points_down_and_its_moment_peaks_near_horizontal_arm() {
        // The weight's moment about the head centre depends on the humerus against gravity
        // (humerothoracic elevation) only, not on the scapula: any rhythm will do (Inman's 2:1).
        let r = ScapularRhythm::constant_ratio(2.0).unwrap();
        let c = Vector3::new(1.0, 2.0, 3.0);
        let mut best = (0.0, 0.0);
        for t in (0..=150).step_by(5) {
            let p = arm_pose(t as f64, 34.45, 0.0, &r).unwrap();
            let loads = external_loads(&p, c, 3.75, 0.0);
            assert_eq!(loads.forces.len(), 1);
            let f = loads.forces[0].0;
            assert!((f.norm() - 3.75 * 9.81).abs() < 1e-9);
            assert!((p.scapula_to_thorax * f / f.norm() + Vector3::y()).norm() < 1e-12);
            let m = moment_about(&loads, c).norm();
            if m > best.1 {
                best = (t as f64, m);
            }
        }
        assert!((best.0 - 90.0).abs() <= 10.0, "{best:?}");
        assert!((best.1 - 3.75 * 9.81 * 299.2).abs() < 0.02 * best.1);
        let p = arm_pose(90.0, 34.45, 0.0, &r).unwrap();
        assert_eq!(external_loads(&p, c, 3.75, 20.0).forces.len(), 2);
    }
}
