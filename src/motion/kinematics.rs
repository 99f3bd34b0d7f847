//! The thoracoscapular model's kinematics in glenosim's frames: from the coordinates of one
//! frame of a motion to the rotations glenosim's mechanics uses (docs/MODEL.md §5.1).
//!
//! With R_G,b the orientation of body b in ground ([`super::joints`]) and A_t, A_s, A_h the fixed
//! axes of [`super::landmarks::TsmFrames`] (ISB thorax in the thorax body, ISB scapula in the
//! scapula body, ISB humerus in the humerus body):
//!
//! ```text
//! thorax → ground        R_GT = R_G,thorax · A_t
//! scapula → ground       R_GS = R_G,scapula · A_s
//! scapula → thorax       R_ST = R_GTᵀ · R_GS
//! humerus → scapula      R_GH = R_GSᵀ · R_G,humerus          (glenosim's humerus = the model's)
//! ISB humerus → scapula  R_GH · A_h                           (for the ISB angles only)
//! gravity in the scapula ĝ_S = R_GSᵀ · g/|g|                   (g the model's gravity, in ground)
//! ```

use nalgebra::{Rotation3, Vector3};

use super::joints::{BodyPoses, JointTree};
use super::landmarks::TsmFrames;
use super::osim::OsimModel;
use super::{MotionError, MotionFrame};

/// A model ready to turn coordinates into frames.
#[derive(Debug, Clone)]
pub struct ModelKinematics {
    /// The model as read.
    pub model: OsimModel,
    /// Its joints in evaluation order.
    pub tree: JointTree,
    /// Its fixed frame maps.
    pub frames: TsmFrames,
    /// Unit gravity direction in ground.
    pub gravity_dir_ground: Vector3<f64>,
}

impl ModelKinematics {
    /// Check that the model has the bodies, joints and markers the mapping needs.
    pub fn new(model: OsimModel) -> Result<Self, MotionError> {
        for body in ["thorax", "scapula", "humerus"] {
            if model.body(body).is_none() {
                return Err(MotionError::Model {
                    file: model.file.clone(),
                    element: "BodySet".into(),
                    message: format!("no body `{body}`: glenosim needs a thorax, scapula and humerus"),
                });
            }
        }
        let g = model.gravity_m_per_s2;
        if g.norm() == 0.0 {
            return Err(MotionError::Model { file: model.file.clone(), element: "Model/gravity".into(), message: "is zero: no vertical".into() });
        }
        let tree = JointTree::new(&model)?;
        let frames = TsmFrames::from_model(&model)?;
        Ok(Self { gravity_dir_ground: g.normalize(), model, tree, frames })
    }

    /// Every body's pose in ground at coordinates `q` (model order, radians and metres).
    pub fn body_poses(&self, q: &[f64]) -> BodyPoses {
        self.tree.poses(&self.model, q)
    }

    fn rotation_of(poses: &BodyPoses, body: &str) -> Rotation3<f64> {
        poses.get(body).expect("checked in new").rotation.to_rotation_matrix()
    }

    /// The frame at time `time_s` and coordinates `q`.
    pub fn frame(&self, time_s: f64, q: &[f64]) -> MotionFrame {
        let poses = self.body_poses(q);
        let thorax_to_ground = Self::rotation_of(&poses, "thorax") * self.frames.thorax_isb;
        let scapula_to_ground = Self::rotation_of(&poses, "scapula") * self.frames.scapula_isb;
        let humerus_to_ground = Self::rotation_of(&poses, "humerus");
        MotionFrame::new(
            time_s,
            thorax_to_ground,
            scapula_to_ground,
            humerus_to_ground,
            &self.frames.humerus_isb,
            self.gravity_dir_ground,
        )
    }
}
