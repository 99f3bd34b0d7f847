//! ISB anatomical frames from a model's bony landmarks (Wu et al. 2005, J Biomech 38:981), and
//! the map from the thoracoscapular model's body frames to glenosim's frames.
//!
//! Each function returns the ISB axes as the columns of a rotation, expressed in the frame the
//! landmarks are given in (so it maps ISB coordinates to that frame):
//!
//! - **thorax**: y from the midpoint of PX and T8 to the midpoint of IJ and C7 (upward); z normal
//!   to the plane (IJ, C7, midpoint PX–T8), pointing right; x = y × z (forward);
//! - **scapula**: z from TS to AA (lateral); x normal to the plane (AI, AA, TS), pointing
//!   forward; y = z × x (upward);
//! - **humerus** (option 1): y from the midpoint of EL and EM to GH (up the shaft); x normal to
//!   the plane (EL, EM, GH), pointing forward; z = x × y (lateral).
//!
//! **glenosim's frames for the thoracoscapular model (TSM).** Scapula: the ISB axes above from
//! the markers `aa`, `ts`, `ai` (the same function as the TSM conversion of muscle points,
//! `geometry::frames::tsm_isb_scapula_axes`, here on the markers of the model file read;
//! docs/MODEL.md §5.1). Thorax: the ISB thorax from `ij`, `c7`, `t8`, `px`; the model's thorax
//! body frame is 7.5° from it. Humerus: the model's humerus body frame itself (origin at the GH
//! centre, y up the shaft), because humerus points of the muscle data are used in it as they
//! are; it is 2.8° from the ISB humerus axes built from `EpL`, `EpM` and the GH centre, which
//! are used for the ISB angles reported beside each frame. Ground: OpenSim's ground, y up
//! (gravity −y).

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::osim::OsimModel;
use super::MotionError;

fn axes(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// ISB thorax axes from IJ, C7, T8, PX.
pub fn isb_thorax_axes(ij: Vector3<f64>, c7: Vector3<f64>, t8: Vector3<f64>, px: Vector3<f64>) -> Rotation3<f64> {
    let lower = 0.5 * (px + t8);
    let y = (0.5 * (ij + c7) - lower).normalize();
    let z = (c7 - ij).cross(&(lower - ij)).normalize();
    let x = y.cross(&z);
    axes(x, y, z)
}

/// ISB scapula axes from AA, TS, AI: the construction of the TSM conversion of muscle points.
pub use crate::geometry::frames::isb_scapula_axes;

/// ISB humerus axes (option 1) from the GH centre and the lateral and medial epicondyles.
pub fn isb_humerus_axes(gh: Vector3<f64>, el: Vector3<f64>, em: Vector3<f64>) -> Rotation3<f64> {
    let y = (gh - 0.5 * (el + em)).normalize();
    let x = y.cross(&(el - em)).normalize();
    let z = x.cross(&y);
    axes(x, y, z)
}

/// The fixed rotations between the TSM's body frames and glenosim's and the ISB frames.
#[derive(Debug, Clone, PartialEq)]
pub struct TsmFrames {
    /// ISB thorax axes in the TSM thorax frame (glenosim's thorax).
    pub thorax_isb: Rotation3<f64>,
    /// ISB scapula axes in the TSM scapula frame (glenosim's scapula).
    pub scapula_isb: Rotation3<f64>,
    /// ISB humerus axes in the TSM humerus frame (for the ISB angles only).
    pub humerus_isb: Rotation3<f64>,
    /// GH centre in the TSM scapula frame, m (origin of the `GlenoHumeral` parent frame).
    pub gh_centre_in_scapula_m: Vector3<f64>,
}

impl TsmFrames {
    /// From the model's markers (`ij`, `c7`, `t8`, `px` on the thorax; `aa`, `ts`, `ai` on the
    /// scapula; `EpL`, `EpM` on the humerus) and its glenohumeral joint.
    pub fn from_model(model: &OsimModel) -> Result<Self, MotionError> {
        let on = |name: &str, body: &str, what: &str| -> Result<Vector3<f64>, MotionError> {
            let m = model.marker(name, what)?;
            if m.body != body {
                return Err(MotionError::Model {
                    file: model.file.clone(),
                    element: format!("MarkerSet/{name}"),
                    message: format!("is on `{}`, expected on `{body}` for {what}", m.body),
                });
            }
            Ok(m.location_m)
        };
        let gh = model.joint_to("humerus").filter(|j| j.parent.body == "scapula").ok_or_else(|| MotionError::Model {
            file: model.file.clone(),
            element: "JointSet".into(),
            message: "no joint from the scapula to the humerus (the glenohumeral joint)".into(),
        })?;
        let (t, s, h) = ("the ISB thorax frame", "the ISB scapula frame", "the ISB humerus frame");
        let gh_in_humerus = gh.child.translation_m;
        Ok(Self {
            thorax_isb: isb_thorax_axes(on("ij", "thorax", t)?, on("c7", "thorax", t)?, on("t8", "thorax", t)?, on("px", "thorax", t)?),
            scapula_isb: isb_scapula_axes(on("aa", "scapula", s)?, on("ts", "scapula", s)?, on("ai", "scapula", s)?),
            humerus_isb: isb_humerus_axes(gh_in_humerus, on("EpL", "humerus", h)?, on("EpM", "humerus", h)?),
            gh_centre_in_scapula_m: gh.parent.translation_m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isb_axes_are_proper_rotations_with_the_documented_directions() {
        // an idealised upright right side: thorax landmarks in thorax axes, scapula in a frame
        // where TS → AA is +z and AI lies below TS, humerus hanging along −y
        let t = isb_thorax_axes(
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(-0.1, 0.05, 0.0),
            Vector3::new(-0.12, -0.2, 0.0),
            Vector3::new(0.05, -0.2, 0.0),
        );
        let s = isb_scapula_axes(Vector3::new(0.0, 0.0, 0.1), Vector3::zeros(), Vector3::new(0.0, -0.12, 0.01));
        let h = isb_humerus_axes(Vector3::zeros(), Vector3::new(0.0, -0.3, 0.03), Vector3::new(0.0, -0.3, -0.03));
        for r in [t, s, h] {
            let m = r.matrix();
            assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-12);
            assert!((m.determinant() - 1.0).abs() < 1e-12);
        }
        // thorax: y up, z right (the plane of these landmarks is z = 0)
        assert!((t * Vector3::z() - Vector3::z()).norm() < 1e-12);
        assert!((t * Vector3::y()).y > 0.99);
        // scapula: z lateral along TS → AA, x forward (normal to its plane, here the y–z plane)
        assert!((s * Vector3::z() - Vector3::z()).norm() < 1e-12);
        assert!((s * Vector3::x()).x > 0.99);
        // humerus: y up the shaft, z lateral (EL − EM), x forward
        assert!((h.matrix() - Matrix3::identity()).norm() < 1e-12);
    }
}
