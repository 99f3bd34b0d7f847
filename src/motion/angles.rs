//! The ISB humerus Euler sequence Y-X'-Y'' (Wu et al. 2005, J Biomech 38:981), both ways.
//!
//! The humerus relative to the scapula (glenohumeral) or to the thorax (humerothoracic) is
//!
//! ```text
//! R = R_y(φ) · R_x(−θ) · R_y(ψ)
//! ```
//!
//! φ the plane of elevation (0 = abduction in the parent's y–z plane, the frontal plane of the
//! thorax, 90° = forward flexion), θ the elevation (a negative rotation about x' raises the arm), ψ the axial
//! rotation (+ internal), the ISB's third angle. glenosim's `[kinematics]` axial rotation ψ_g
//! (docs/MODEL.md §5) is measured from the neutral of the hanging arm instead: ψ_g = ψ + φ.

use nalgebra::Rotation3;

use crate::geometry::rotation::{rot_x, rot_y};

/// ISB Y-X'-Y'' angles of a humerus, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumerusAngles {
    /// Plane of elevation φ.
    pub plane_of_elevation_deg: f64,
    /// Elevation θ, in [0°, 180°].
    pub elevation_deg: f64,
    /// Axial rotation ψ (ISB's third angle), + internal.
    pub axial_rotation_deg: f64,
}

/// R = R_y(φ) · R_x(−θ) · R_y(ψ): maps humerus coordinates to the parent frame's.
pub fn humerus_yxy_isb(a: &HumerusAngles) -> Rotation3<f64> {
    rot_y(a.plane_of_elevation_deg) * rot_x(-a.elevation_deg) * rot_y(a.axial_rotation_deg)
}

/// The inverse of [`humerus_yxy_isb`], θ ∈ [0°, 180°]. With b = −θ, R has m₁₁ = cos b,
/// (m₀₁, m₂₁) = sin b (sin φ, cos φ) and (m₁₀, m₁₂) = sin b (sin ψ, −cos ψ). At θ = 0 or 180°
/// (gimbal lock) only φ ± ψ is defined: φ = 0 is taken and ψ carries the whole turn.
pub fn humerus_yxy_isb_angles(r: &Rotation3<f64>) -> HumerusAngles {
    let m = r.matrix();
    let theta = m[(1, 1)].clamp(-1.0, 1.0).acos();
    let (phi, psi) = if theta.sin() > 1e-9 {
        // sin b = −sin θ < 0
        ((-m[(0, 1)]).atan2(-m[(2, 1)]), (-m[(1, 0)]).atan2(m[(1, 2)]))
    } else {
        // with φ = 0, R = R_x(−θ) R_y(ψ) and θ ∈ {0, π}: m₀₀ = cos ψ, m₀₂ = sin ψ
        (0.0, m[(0, 2)].atan2(m[(0, 0)]))
    };
    HumerusAngles { plane_of_elevation_deg: phi.to_degrees(), elevation_deg: theta.to_degrees(), axial_rotation_deg: psi.to_degrees() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn isb_humerus_angles_round_trip() {
        for &(p, e, a) in &[(34.4, 90.0, 0.0), (-30.0, 15.0, 48.0), (70.0, 99.0, -35.0), (170.0, 150.0, 120.0)] {
            let angles = HumerusAngles { plane_of_elevation_deg: p, elevation_deg: e, axial_rotation_deg: a };
            let back = humerus_yxy_isb_angles(&humerus_yxy_isb(&angles));
            assert!((back.plane_of_elevation_deg - p).abs() < 1e-9, "{back:?}");
            assert!((back.elevation_deg - e).abs() < 1e-9, "{back:?}");
            assert!((back.axial_rotation_deg - a).abs() < 1e-9, "{back:?}");
        }
        // gimbal lock: the rotation is still reproduced
        for e in [0.0, 180.0] {
            let r = humerus_yxy_isb(&HumerusAngles { plane_of_elevation_deg: 20.0, elevation_deg: e, axial_rotation_deg: 15.0 });
            let back = humerus_yxy_isb(&humerus_yxy_isb_angles(&r));
            assert!((back.matrix() - r.matrix()).norm() < 1e-9);
        }
    }

    #[test]
    fn relation_to_glenosim_axial_rotation() {
        // glenosim's humerus_yxy(φ, θ, ψ_g) is the ISB sequence with ψ = ψ_g − φ
        let (p, e, g) = (40.0, 75.0, 10.0);
        let glenosim = crate::geometry::rotation::humerus_yxy(p, e, g);
        let isb = humerus_yxy_isb(&HumerusAngles { plane_of_elevation_deg: p, elevation_deg: e, axial_rotation_deg: g - p });
        assert!((glenosim.matrix() - isb.matrix()).norm() < 1e-12);
        // elevation in the frontal plane lifts the arm (−y) laterally (+z)
        let arm = humerus_yxy_isb(&HumerusAngles { plane_of_elevation_deg: 0.0, elevation_deg: 90.0, axial_rotation_deg: 0.0 }) * -Vector3::y();
        assert!((arm - Vector3::z()).norm() < 1e-12);
    }
}
