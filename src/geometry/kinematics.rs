//! Arm kinematics: from humerothoracic elevation θ, the plane of elevation φ and the axial
//! rotation ψ, the humerus orientation relative to the scapula and gravity in the scapula frame.
//!
//!   R_ST = scapula_yxz(rhythm(θ))            scapula → thorax
//!   R_HT = humerus_yxy(φ, θ, ψ)              humerus → thorax
//!   R_GH = R_STᵀ · R_HT                      humerus → scapula (the glenohumeral rotation)
//!   g_scapula = R_STᵀ · (0, −1, 0)           the thorax is upright: its y axis is vertical
//!
//! Glenohumeral elevation is reported as the signed angle, in the scapular plane (the scapula's
//! y–z plane), from the scapula's −y axis to the projection of the humeral shaft (humerus −y),
//! positive towards lateral (abduction). With the default rhythm it is −17.5° at rest: the
//! scapula is upwardly rotated at rest while the arm hangs vertically.

use nalgebra::{Rotation3, Vector3};

use super::rhythm::{ScapulaAngles, ScapularRhythm};
use super::rotation::{humerus_yxy, scapula_yxz};
use super::GeometryError;

/// Standard gravity used for weights, m/s²: 9.81 (the conventional value 9.80665 m/s² of the
/// 3rd CGPM, 1901, rounded as in the reference model).
pub const GRAVITY_M_PER_S2: f64 = 9.81;

/// Largest number of poses a sweep may have (a guard against typos like step = 1e-9).
pub const MAX_SWEEP_POSES: usize = 100_000;

/// Everything about one arm pose that the muscles and the solver need.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPose {
    /// Humerothoracic elevation θ, degrees.
    pub elevation_deg: f64,
    /// Plane of elevation φ, degrees (0 frontal, 90 sagittal).
    pub plane_of_elevation_deg: f64,
    /// Axial rotation ψ, degrees, + internal.
    pub axial_rotation_deg: f64,
    /// Scapulothoracic angles from the rhythm.
    pub scapula_angles: ScapulaAngles,
    /// True when the rhythm table was extrapolated or held at this elevation.
    pub rhythm_extrapolated: bool,
    /// Scapula → thorax.
    pub scapula_to_thorax: Rotation3<f64>,
    /// Humerus → thorax.
    pub humerus_to_thorax: Rotation3<f64>,
    /// Humerus → scapula: maps a humerus-frame vector (relative to the head centre) into the
    /// scapula frame.
    pub humerus_to_scapula: Rotation3<f64>,
    /// Unit vector of gravity in the scapula frame.
    pub gravity_dir_scapula: Vector3<f64>,
    /// Signed glenohumeral elevation in the scapular plane, degrees (+ abduction).
    pub glenohumeral_elevation_deg: f64,
}

/// The arm pose at humerothoracic elevation `elevation_deg` in plane `plane_of_elevation_deg`
/// with axial rotation `axial_rotation_deg` (degrees), the scapula following `rhythm`.
pub fn arm_pose(
    elevation_deg: f64,
    plane_of_elevation_deg: f64,
    axial_rotation_deg: f64,
    rhythm: &ScapularRhythm,
) -> Result<ArmPose, GeometryError> {
    for (key, v) in [
        ("kinematics.plane_of_elevation_deg", plane_of_elevation_deg),
        ("kinematics.axial_rotation_deg", axial_rotation_deg),
    ] {
        if !v.is_finite() {
            return Err(GeometryError::InvalidValue { key: key.into(), message: format!("{v} is not finite") });
        }
    }
    let (a, rhythm_extrapolated) = rhythm.angles(elevation_deg)?;
    let scapula_to_thorax = scapula_yxz(a.internal_rotation_deg, a.upward_rotation_deg, a.posterior_tilt_deg);
    let humerus_to_thorax = humerus_yxy(plane_of_elevation_deg, elevation_deg, axial_rotation_deg);
    let humerus_to_scapula = scapula_to_thorax.inverse() * humerus_to_thorax;
    let gravity_dir_scapula = scapula_to_thorax.inverse() * -Vector3::y();
    let shaft = humerus_to_scapula * -Vector3::y();
    let glenohumeral_elevation_deg = shaft.z.atan2(-shaft.y).to_degrees();
    Ok(ArmPose {
        elevation_deg,
        plane_of_elevation_deg,
        axial_rotation_deg,
        scapula_angles: a,
        rhythm_extrapolated,
        scapula_to_thorax,
        humerus_to_thorax,
        humerus_to_scapula,
        gravity_dir_scapula,
        glenohumeral_elevation_deg,
    })
}

/// The angles of the inclusive sweep `from_deg, from_deg + step_deg, …, to_deg` (the last
/// included when the steps land on it within 1e-9 of a step), degrees.
pub fn sweep_angles_deg(from_deg: f64, to_deg: f64, step_deg: f64) -> Result<Vec<f64>, GeometryError> {
    let bad = |m: String| GeometryError::InvalidValue { key: "kinematics.elevation_deg".into(), message: m };
    if !(from_deg.is_finite() && to_deg.is_finite() && step_deg.is_finite()) {
        return Err(bad("from, to and step must be finite".into()));
    }
    if step_deg <= 0.0 {
        return Err(bad(format!("step = {step_deg} must be > 0")));
    }
    if to_deg < from_deg {
        return Err(bad(format!("to = {to_deg} is below from = {from_deg}")));
    }
    let n = ((to_deg - from_deg) / step_deg + 1e-9).floor();
    if n + 1.0 > MAX_SWEEP_POSES as f64 {
        return Err(bad(format!("{} poses exceed the limit of {MAX_SWEEP_POSES}", n + 1.0)));
    }
    Ok((0..=n as usize).map(|i| from_deg + i as f64 * step_deg).collect())
}

/// The kinematics of a study: sweep, plane, rotation and rhythm, ready to give poses.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// Humerothoracic elevations, degrees.
    pub elevations_deg: Vec<f64>,
    /// Plane of elevation, degrees.
    pub plane_of_elevation_deg: f64,
    /// Axial rotation, degrees.
    pub axial_rotation_deg: f64,
    /// Scapular rhythm.
    pub rhythm: ScapularRhythm,
    /// Arm mass, kg.
    pub arm_mass_kg: f64,
    /// Hand load, N.
    pub hand_load_n: f64,
}

impl Kinematics {
    /// Checks the arm's mass (finite, ≥ 0) and hand load (finite) and holds the rest.
    pub fn new(
        elevations_deg: Vec<f64>,
        plane_of_elevation_deg: f64,
        axial_rotation_deg: f64,
        rhythm: ScapularRhythm,
        arm_mass_kg: f64,
        hand_load_n: f64,
    ) -> Result<Self, GeometryError> {
        if !(arm_mass_kg.is_finite() && arm_mass_kg >= 0.0) {
            return Err(GeometryError::InvalidValue {
                key: "kinematics.arm_mass_kg".into(),
                message: format!("{arm_mass_kg} must be a finite mass ≥ 0"),
            });
        }
        if !hand_load_n.is_finite() {
            return Err(GeometryError::InvalidValue { key: "kinematics.hand_load_n".into(), message: format!("{hand_load_n} is not finite") });
        }
        Ok(Self { elevations_deg, plane_of_elevation_deg, axial_rotation_deg, rhythm, arm_mass_kg, hand_load_n })
    }

    /// The pose at one elevation (degrees).
    pub fn pose(&self, elevation_deg: f64) -> Result<ArmPose, GeometryError> {
        arm_pose(elevation_deg, self.plane_of_elevation_deg, self.axial_rotation_deg, &self.rhythm)
    }

    /// All poses of the sweep, in order. Fails on the first pose the rhythm refuses.
    pub fn poses(&self) -> Result<Vec<ArmPose>, GeometryError> {
        self.elevations_deg.iter().map(|&t| self.pose(t)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_is_inclusive_and_validated() {
        let a = sweep_angles_deg(0.0, 150.0, 1.0).unwrap();
        assert_eq!(a.len(), 151);
        assert_eq!(*a.last().unwrap(), 150.0);
        assert_eq!(sweep_angles_deg(0.0, 1.0, 0.3).unwrap().len(), 4);
        assert!(sweep_angles_deg(0.0, 1.0, 0.0).is_err());
        assert!(sweep_angles_deg(2.0, 1.0, 1.0).is_err());
        assert!(sweep_angles_deg(0.0, 1.0, 1e-9).is_err());
    }
}
