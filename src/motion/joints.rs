//! Joint kinematics of an OpenSim model: every body's pose in ground from the coordinates, by
//! the joints' own definitions (as OpenSim 4.6 / Simbody evaluate them).
//!
//! A joint moves its child offset frame M relative to its parent offset frame F; with X_PF the
//! parent frame on the parent body and X_CM the child frame on the child body,
//!
//! ```text
//! X_G,child = X_G,parent · X_PF · X_FM(q) · X_CMᵀ        (X = rigid transform, ᵀ = inverse)
//! ```
//!
//! - **CustomJoint**: R_FM = R(a₁, f₁(q)) · R(a₂, f₂(q)) · R(a₃, f₃(q)), a body-fixed sequence
//!   about the three rotation axes (each axis in the frame the previous rotations reached), and
//!   p_FM = Σ fₖ(q) tₖ along the translation axes, in F.
//! - **ScapulothoracicJoint** (Seth et al. 2016, PLoS ONE 11:e0141028; OpenSim's
//!   `ScapulothoracicJoint.cpp`): an ellipsoid mobilizer from a frame E = F · R_z(π/2) (so that
//!   abduction and elevation are positive), whose semi-axes along E's x, y, z are the file's
//!   (r_y, r_x, r_z); its moving frame has R_EM = R_x(q₁) R_y(q₂) R_z(q₃) (body-fixed, q₁
//!   abduction, q₂ elevation, q₃ upward rotation) and sits at p_EM = (s_x n_x, s_y n_y, s_z n_z),
//!   n = R_EM e_z, s the semi-axes (Simbody's `MobilizedBody::Ellipsoid`: on the surface, its
//!   normal only approximately n). The intermediate frame is B₁ = M · R_z(π/2)ᵀ; winging q₄ turns
//!   B₁ about the axis u = (−sin w, cos w, 0) through (o_x, o_y, 0) in B₁ (w, o the file's
//!   direction and origin), and the child offset frame coincides with the result.
//! - **WeldJoint**: X_FM = identity.
//!
//! Offset frames are translation t and body-fixed X-Y-Z angles (R_x R_y R_z). Lengths stay in
//! metres here; callers convert.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::osim::{JointKind, OffsetFrame, OsimModel, TransformAxis};
use super::MotionError;

/// Rotation by `angle_rad` about the unit `axis`.
fn about(axis: &nalgebra::Unit<Vector3<f64>>, angle_rad: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(axis, angle_rad)
}

/// Body-fixed X-Y-Z rotation R_x(a) R_y(b) R_z(c), radians.
pub fn body_fixed_xyz(angles_rad: &Vector3<f64>) -> Rotation3<f64> {
    about(&Vector3::x_axis(), angles_rad.x) * about(&Vector3::y_axis(), angles_rad.y) * about(&Vector3::z_axis(), angles_rad.z)
}

fn isometry(r: Rotation3<f64>, p: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p), UnitQuaternion::from_rotation_matrix(&r))
}

fn offset(f: &OffsetFrame) -> Isometry3<f64> {
    isometry(body_fixed_xyz(&f.orientation_xyz_rad), f.translation_m)
}

fn axis_amount(a: &TransformAxis, q: &[f64]) -> f64 {
    a.function.value(a.coordinate.map(|i| q[i]))
}

/// X_FM of a joint at coordinates `q` (all the model's, radians and metres).
fn across(kind: &JointKind, q: &[f64]) -> Isometry3<f64> {
    match kind {
        JointKind::Custom(st) => {
            let r = st.rotations.iter().fold(Rotation3::identity(), |r, a| r * about(&a.axis, axis_amount(a, q)));
            let p = st.translations.iter().map(|a| a.axis.into_inner() * axis_amount(a, q)).sum();
            isometry(r, p)
        }
        JointKind::Scapulothoracic { coordinates: [ab, el, up, wing], radii_m, winging_origin_m, winging_direction_rad } => {
            let quarter = about(&Vector3::z_axis(), FRAC_PI_2);
            let semi = Vector3::new(radii_m.y, radii_m.x, radii_m.z);
            let r_em = body_fixed_xyz(&Vector3::new(q[*ab], q[*el], q[*up]));
            let n = r_em * Vector3::z();
            let x_em = isometry(r_em, semi.component_mul(&n));
            let e = isometry(quarter, Vector3::zeros());
            let b1 = e * x_em * isometry(quarter.inverse(), Vector3::zeros());
            let w = *winging_direction_rad;
            let u = nalgebra::Unit::new_normalize(Vector3::new(-w.sin(), w.cos(), 0.0));
            let o = Vector3::new(winging_origin_m[0], winging_origin_m[1], 0.0);
            let r_w = about(&u, q[*wing]);
            b1 * isometry(r_w, o - r_w * o)
        }
        JointKind::Weld => Isometry3::identity(),
    }
}

/// The model's joint tree, ordered so that every parent body is placed before its children.
#[derive(Debug, Clone)]
pub struct JointTree {
    /// Joint indices in evaluation order.
    order: Vec<usize>,
    /// Body names, in the order of [`BodyPoses::in_ground`].
    pub bodies: Vec<String>,
}

/// Every body's pose in ground at one set of coordinates (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPoses {
    /// Body names.
    pub names: Vec<String>,
    /// X_G,body: maps body-frame points (m) to ground.
    pub in_ground: Vec<Isometry3<f64>>,
}

impl BodyPoses {
    /// The pose of body `name` in ground.
    pub fn get(&self, name: &str) -> Option<&Isometry3<f64>> {
        self.names.iter().position(|n| n == name).map(|i| &self.in_ground[i])
    }
}

impl JointTree {
    /// Order the joints: each body must be the child of exactly one joint, reachable from ground.
    pub fn new(model: &OsimModel) -> Result<Self, MotionError> {
        let err = |element: String, message: String| MotionError::Model { file: model.file.clone(), element, message };
        for b in &model.bodies {
            let n = model.joints.iter().filter(|j| j.child.body == b.name).count();
            if n != 1 {
                return Err(err(format!("BodySet/{}", b.name), format!("is the child of {n} joints; a tree needs exactly one")));
            }
        }
        let mut placed = vec!["ground".to_string()];
        let mut order = Vec::new();
        while order.len() < model.joints.len() {
            let next = (0..model.joints.len())
                .find(|i| !order.contains(i) && placed.contains(&model.joints[*i].parent.body));
            match next {
                Some(i) => {
                    order.push(i);
                    placed.push(model.joints[i].child.body.clone());
                }
                None => {
                    let j = (0..model.joints.len()).find(|i| !order.contains(i)).map(|i| &model.joints[i]).unwrap();
                    return Err(err(format!("JointSet/{}", j.name), format!("parent body `{}` is not connected to ground", j.parent.body)));
                }
            }
        }
        Ok(Self { order, bodies: placed[1..].to_vec() })
    }

    /// Every body's pose in ground at coordinates `q` (model order, radians and metres).
    pub fn poses(&self, model: &OsimModel, q: &[f64]) -> BodyPoses {
        let mut in_ground: Vec<Isometry3<f64>> = Vec::with_capacity(self.order.len());
        for &ji in &self.order {
            let j = &model.joints[ji];
            let parent = match j.parent.body.as_str() {
                "ground" => Isometry3::identity(),
                b => in_ground[self.bodies.iter().position(|n| n == b).expect("ordered: parent placed")],
            };
            in_ground.push(parent * offset(&j.parent) * across(&j.kind, q) * offset(&j.child).inverse());
        }
        BodyPoses { names: self.bodies.clone(), in_ground }
    }
}
