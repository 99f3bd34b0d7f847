//! The humeral cut and where the head sits on it.
//!
//! **Cut frame** (humerus frame, mm; the humerus frame is the one muscle insertions are written
//! in: origin at the anatomical glenohumeral centre, y up the shaft, x anterior, z lateral with
//! the arm hanging in neutral rotation, `frames`). The cut is the plane of the anatomical neck,
//! perpendicular to the head's axis n, which points from the cut into the head:
//!
//!   n = (−sin(180° − α) sin β, cos(180° − α), −sin(180° − α) cos β)
//!
//! with the neck–shaft inclination α = [`HEAD_INCLINATION_DEG`] (the angle between n and the
//! shaft's distal direction −y) and the retroversion β = [`HEAD_RETROVERSION_DEG`] (n turned
//! from medial, −z, towards posterior, −x). In the plane of the cut:
//!
//!   e_ant = (n × y)/|n × y|   anterior on the cut (the humerus's +x when β = 0),
//!   e_lat = e_ant × n         lateral on the cut: up the inclined cut towards the greater
//!                             tuberosity (superolateral; −e_lat points to the calcar),
//!
//! so (e_lat, e_ant, n) is right-handed. A head placed on the cut with offsets (ml, ap, height)
//! has its centre at o = ml·e_lat + ap·e_ant + height·n from the anatomical centre; the bone,
//! and every muscle insertion and load point on it, then lies at −o from the head centre
//! (`MuscleUnit::with_head_offset`, `ArmLoads::with_head_offset`).

use nalgebra::Vector3;

use super::GeometryError;

/// Neck–shaft inclination of the humeral component, degrees: 135°, the Aequalis component
/// (Vopat et al. 2017, Orthop Rev 9:7168, measured 135.4 ± 5.1° after arthroplasty).
pub const HEAD_INCLINATION_DEG: f64 = 135.0;
/// Retroversion of the head's axis from the transepicondylar axis, degrees: 21.4° (Roberts et
/// al. 1991, J Bone Joint Surg Br 73:647, 29 cadaveric humeri).
pub const HEAD_RETROVERSION_DEG: f64 = 21.4;
/// Largest head offset accepted along any axis of the cut, mm (eccentric heads offer a few mm;
/// beyond this the head leaves its cut).
pub const MAX_HEAD_OFFSET_MM: f64 = 15.0;

/// The axes of the humeral cut in the humerus frame (unit vectors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumeralCut {
    /// Lateral on the cut (superolateral, towards the greater tuberosity).
    pub lateral: Vector3<f64>,
    /// Anterior on the cut.
    pub anterior: Vector3<f64>,
    /// The head's axis, normal to the cut, from the cut into the head.
    pub normal: Vector3<f64>,
}

impl HumeralCut {
    /// The cut of inclination `inclination_deg` and retroversion `retroversion_deg` (module comment).
    pub fn new(inclination_deg: f64, retroversion_deg: f64) -> Self {
        let tilt = (180.0 - inclination_deg).to_radians();
        let beta = retroversion_deg.to_radians();
        let normal = Vector3::new(-tilt.sin() * beta.sin(), tilt.cos(), -tilt.sin() * beta.cos());
        let anterior = normal.cross(&Vector3::y()).normalize();
        let lateral = anterior.cross(&normal);
        Self { lateral, anterior, normal }
    }

    /// The cut of the default component: [`HEAD_INCLINATION_DEG`], [`HEAD_RETROVERSION_DEG`].
    pub fn standard() -> Self {
        Self::new(HEAD_INCLINATION_DEG, HEAD_RETROVERSION_DEG)
    }
}

/// Where the head centre sits on the cut, relative to the anatomical glenohumeral centre, mm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadPlacement {
    /// Along the cut's lateral axis (+ superolateral).
    pub ml_mm: f64,
    /// Along the cut's anterior axis (+ anterior).
    pub ap_mm: f64,
    /// Along the head's axis (+ away from the cut: a taller head).
    pub height_mm: f64,
}

impl HeadPlacement {
    /// Checks each offset (finite, within ±[`MAX_HEAD_OFFSET_MM`]); errors name the scenario key.
    pub fn new(ml_mm: f64, ap_mm: f64, height_mm: f64) -> Result<Self, GeometryError> {
        for (key, v) in [
            ("implant.head_offset_ml_mm", ml_mm),
            ("implant.head_offset_ap_mm", ap_mm),
            ("implant.head_offset_height_mm", height_mm),
        ] {
            if !(v.is_finite() && v.abs() <= MAX_HEAD_OFFSET_MM) {
                return Err(GeometryError::InvalidValue {
                    key: key.into(),
                    message: format!("{v} is not a finite offset within ±{MAX_HEAD_OFFSET_MM} mm"),
                });
            }
        }
        Ok(Self { ml_mm, ap_mm, height_mm })
    }

    /// o = ml·e_lat + ap·e_ant + height·n: the head centre from the anatomical centre, humerus frame, mm.
    pub fn offset_humerus_mm(&self, cut: &HumeralCut) -> Vector3<f64> {
        self.ml_mm * cut.lateral + self.ap_mm * cut.anterior + self.height_mm * cut.normal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cut_axes_are_orthonormal_and_point_where_the_anatomy_says() {
        let c = HumeralCut::standard();
        for (a, b) in [(c.lateral, c.anterior), (c.anterior, c.normal), (c.normal, c.lateral)] {
            assert!(a.dot(&b).abs() < 1e-12);
        }
        assert!((c.lateral.cross(&c.anterior) - c.normal).norm() < 1e-12);
        // the head faces up (45° from the shaft), medially and a little posteriorly
        assert!((c.normal.y - 45f64.to_radians().cos()).abs() < 1e-12);
        assert!(c.normal.z < 0.0 && c.normal.x < 0.0);
        // lateral on the cut rises towards the greater tuberosity; anterior has no vertical part
        assert!(c.lateral.y > 0.0 && c.lateral.z > 0.0);
        assert!(c.anterior.y.abs() < 1e-12 && c.anterior.x > 0.0);
        // without retroversion the anterior axis is the humerus's x
        let c0 = HumeralCut::new(135.0, 0.0);
        assert!((c0.anterior - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn offsets_are_checked_and_compose() {
        let cut = HumeralCut::standard();
        let p = HeadPlacement::new(2.0, -1.0, 3.0).unwrap();
        let o = p.offset_humerus_mm(&cut);
        assert!((o.dot(&cut.lateral) - 2.0).abs() < 1e-12 && (o.dot(&cut.anterior) + 1.0).abs() < 1e-12);
        assert!((o.dot(&cut.normal) - 3.0).abs() < 1e-12);
        assert_eq!(HeadPlacement::default().offset_humerus_mm(&cut), Vector3::zeros());
        let e = HeadPlacement::new(0.0, f64::NAN, 0.0).unwrap_err();
        assert!(e.to_string().contains("implant.head_offset_ap_mm"));
        assert!(HeadPlacement::new(0.0, 0.0, 20.0).unwrap_err().to_string().contains("height"));
    }
}
