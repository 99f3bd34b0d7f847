//! Muscles: each unit's path (via points and wrapping over the implant head), its line of
//! action, moment arm and force capacity at a pose and head centre, with their derivatives
//! with respect to the head centre; and the arm's external loads.
//!
//! Owns [`MuscleUnit`] (built from `[[muscle]]` tables), [`evaluate`] → [`MuscleState`],
//! the wrap geometry ([`wrap`]), the force–length curves ([`force_length`]) and
//! [`external_loads`]. Uses geometry and scenario types only.
//!
//! **Path.** Origin and scapula-side via points are fixed in the scapula frame; humerus-side via
//! points and the insertion are fixed in the humerus frame relative to the head centre c:
//! H = c + R_GH · h. Only the joint-crossing segment, from the last scapula point S to the
//! first humerus point H, changes with the pose; it may wrap over the implant head (sphere at
//! c, radius R_head + offset, moving with the head) or a cylinder. Humerus points lying inside
//! the head sphere (SUBSC-P1 with a 24 mm head) are lifted radially onto it.
//!
//! **The two-node element.** The muscle pulls the humerus at the application point a (where
//! the path leaves the humerus or its wrap towards S: the sphere's tangent point t, else H)
//! along the unit line of action d = (S − a)/|S − a|: nodal force f·d on the humerus, −f·d on
//! the scapula side. Moment arm about the head centre r = (a − c) × d (for a head wrap |r| is
//! the wrap radius, and r equals (insertion − c) × (direction leaving the insertion)).
//! Tangent −∂(f d)/∂c = −f ∂d/∂c − d (∂f/∂c)ᵀ; for a straight segment the first part is the
//! geometric stiffness (f/ℓ)(I − d dᵀ) with ℓ = |S − a| the free segment's length
//! ([`MuscleState::free_length_mm`]), not the whole muscle's. The part from how f changes
//! belongs to the force-sharing module.
//!
//! **Derivatives w.r.t. c.** Translating the head moves every humerus point and the head
//! sphere with it, so the crossing geometry depends on c only through s = S − c:
//! ∂/∂c = −∂/∂s. Straight and head-wrapped segments use the analytic Jacobians of
//! [`wrap::sphere_wrap`]; cylinder wraps use central differences with step
//! [`FD_STEP_MM`]. For every case ∂L/∂c = −d (virtual work of a rigid translation).
//! Derivatives are one-sided objects at the wrap/unwrap transition: d and r are continuous
//! there but ∂d/∂c jumps (the length is C¹, not C²).
//!
//! **Force capacity.** F_max = k · f_l(l̃) · PCSA with l̃ from the rigid-tendon fibre length
//! ([`force_length`]); optional passive F_p = k · f_p(l̃) · PCSA.
//!
//! **Default units** (data/muscles_default.toml): the thoracoscapular model's geometry (Seth et
//! al. 2019; Belli et al. 2023; CC BY 4.0) with its split cuff (11 units), Garner & Pandy PCSA
//! (EPFL data) shared between a muscle's parts by their TSM forces, 33 N/cm²; every unit wraps
//! the implant head (offset 0), in place of the model's head spheres, ellipsoids and scapula
//! cylinders. Audit against OpenSim and the literature: `validation/muscle_audit/`. The former
//! MoBL-ARMS set (data/muscles_mobl_arms.toml, non-commercial licence) is `[muscles] set =
//! "mobl_arms"`.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::ArmPose;

pub mod arm_load;
mod element;
pub mod force_length;
pub mod unit;
pub mod wrap;

pub use arm_load::{external_loads, moment_about, resultant};
pub use force_length::ForceLength;
pub use unit::{Bone, MuscleUnit, WrapSurface};

/// Central-difference step for derivatives without analytic form (cylinder wraps), mm.
/// Path quantities vary on length scales ≥ the wrap radius (≥ a few mm), so the truncation
/// error ~ (h/ℓ)² is ≤ 1e-9 relative, while round-off ~ ε·|x|/h ≈ 2e-16 · 500 / 1e-4 ≈ 1e-9.
pub const FD_STEP_MM: f64 = 1e-4;

/// What went unusual while building a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PathFlags {
    /// The joint-crossing segment touches its wrap surface.
    pub wrapped: bool,
    /// The humerus-side point was inside the head sphere and was lifted onto it.
    pub humerus_point_lifted: bool,
    /// The scapula-side point is inside the wrap surface (impossible anatomy, e.g. a huge
    /// head translation): the crossing segment is left straight.
    pub scapula_point_inside_wrap: bool,
}

/// A unit at one pose and head centre. All vectors in the scapula frame; lengths mm, forces N.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleState {
    /// Unit name.
    pub name: String,
    /// Whole path length, mm.
    pub length_mm: f64,
    /// Length of the free segment from the application point to the scapula side, mm.
    pub free_length_mm: f64,
    /// Where the muscle pulls the humerus (path leaves the humerus or its wrap), mm.
    pub application_point_mm: Vector3<f64>,
    /// Unit direction in which the muscle pulls the humerus.
    pub line_of_action: Vector3<f64>,
    /// (application point − c) × line of action, mm.
    pub moment_arm_mm: Vector3<f64>,
    /// Normalised fibre length l̃.
    pub normalised_fibre_length: f64,
    /// F_max = k · f_l(l̃) · PCSA, N.
    pub max_force_n: f64,
    /// Passive force k · f_p(l̃) · PCSA, N (0 unless enabled).
    pub passive_force_n: f64,
    /// Path for drawing (origin … insertion, arc sampled every 5°), mm.
    pub path_points_mm: Vec<Vector3<f64>>,
    /// Flags of the path construction.
    pub flags: PathFlags,
    /// π − angle(S − centre, H − centre) of the head wrap, degrees: the distance from the
    /// aligned configuration where the wrap side would be ambiguous (NaN without head wrap).
    pub wrap_side_margin_deg: f64,
    /// ∂length/∂c (= −line_of_action).
    pub d_length_dc: Vector3<f64>,
    /// ∂line_of_action/∂c; entry (i, j) = ∂d_i/∂c_j.
    pub d_line_of_action_dc: Matrix3<f64>,
    /// ∂moment_arm/∂c, mm/mm.
    pub d_moment_arm_dc: Matrix3<f64>,
    /// ∂max_force/∂c, N/mm.
    pub d_max_force_dc: Vector3<f64>,
    /// ∂passive_force/∂c, N/mm.
    pub d_passive_force_dc: Vector3<f64>,
}

/// Geometry of the joint-crossing segment, c-relative vectors.
struct Crossing {
    length: f64,
    free_length: f64,
    app_rel: Vector3<f64>,
    d: Vector3<f64>,
    arc_abs: Vec<Vector3<f64>>,
    flags: PathFlags,
    margin_deg: f64,
    /// (∂d/∂c, ∂r/∂c) when known analytically.
    jac: Option<(Matrix3<f64>, Matrix3<f64>)>,
}

fn skew(v: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn crossing(unit: &MuscleUnit, pose: &ArmPose, c: Vector3<f64>, head_radius_mm: f64) -> Crossing {
    let s_abs = unit.scapula_joint_point_mm();
    let h_rel = pose.humerus_to_scapula * unit.humerus_joint_point_mm();
    match &unit.wrap {
        None | Some(WrapSurface::HumeralHead { .. }) => {
            let (rho, margin) = match &unit.wrap {
                Some(WrapSurface::HumeralHead { radius_offset_mm }) => (Some(head_radius_mm + radius_offset_mm), true),
                _ => (None, false),
            };
            let s = s_abs - c;
            let mut flags = PathFlags::default();
            let mut h = h_rel;
            let w = match rho {
                Some(rho) if rho > 0.0 => {
                    if h.norm() < rho {
                        flags.humerus_point_lifted = true;
                        h = if h.norm() > 0.0 { h * (rho / h.norm()) } else { Vector3::new(0.0, 0.0, rho) };
                    }
                    wrap::sphere_wrap(s, h, rho)
                }
                _ => wrap::sphere_wrap(s, h, 0.0),
            };
            flags.wrapped = w.wrapped;
            flags.scapula_point_inside_wrap = w.end_inside && s.norm() <= rho.unwrap_or(0.0);
            let t = w.leave_point;
            let d = w.direction;
            // ∂/∂c = −∂/∂s; r = t × d, ∂r/∂s = −[d]× ∂t/∂s + [t]× ∂d/∂s
            let dd_dc = -w.d_direction_da;
            let dr_dc = -(-skew(d) * w.d_leave_point_da + skew(t) * w.d_direction_da);
            Crossing {
                length: w.length_mm,
                free_length: w.free_length_mm,
                app_rel: t,
                d,
                arc_abs: w.arc_points.iter().map(|p| p + c).collect(),
                flags,
                margin_deg: if margin { w.side_margin_rad.to_degrees() } else { f64::NAN },
                jac: Some((dd_dc, dr_dc)),
            }
        }
        Some(WrapSurface::Cylinder { bone, centre_mm, axis, radius_mm }) => {
            let h_abs = c + h_rel;
            let (centre, k) = match bone {
                Bone::Scapula => (*centre_mm, *axis),
                Bone::Humerus => (c + pose.humerus_to_scapula * centre_mm, pose.humerus_to_scapula * axis),
            };
            let w = wrap::cylinder_wrap(s_abs, h_abs, centre, k, *radius_mm);
            // application point on the humerus and the direction of the pull
            let (app, towards) = match (w.wrapped, bone) {
                (true, Bone::Humerus) => (w.tangent_a, s_abs),
                (true, Bone::Scapula) => (h_abs, w.tangent_b),
                (false, _) => (h_abs, s_abs),
            };
            let v = towards - app;
            let free = v.norm().max(1e-12);
            Crossing {
                length: w.length_mm,
                free_length: free,
                app_rel: app - c,
                d: v / free,
                arc_abs: w.arc_points,
                flags: PathFlags { wrapped: w.wrapped, scapula_point_inside_wrap: w.end_inside, ..Default::default() },
                margin_deg: f64::NAN,
                jac: None,
            }
        }
    }
}

/// Evaluate `unit` at `pose` with the head centre at `head_centre_mm` (scapula frame) and a
/// head of radius `head_radius_mm`.
pub fn evaluate(unit: &MuscleUnit, pose: &ArmPose, head_centre_mm: Vector3<f64>, head_radius_mm: f64) -> MuscleState {
    let c = head_centre_mm;
    let r_gh = pose.humerus_to_scapula;
    let cross = crossing(unit, pose, c, head_radius_mm);
    let scap = &unit.scapula_points_mm;
    let hum_abs: Vec<Vector3<f64>> = unit.humerus_points_mm.iter().map(|h| c + r_gh * h).collect();
    let side_length = |pts: &[Vector3<f64>]| pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>();
    let length = side_length(scap) + cross.length + side_length(&hum_abs);
    let d = cross.d;
    let r = cross.app_rel.cross(&d);
    let (dd_dc, dr_dc) = match cross.jac {
        Some(j) => j,
        None => {
            let (mut jd, mut jr) = (Matrix3::zeros(), Matrix3::zeros());
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = FD_STEP_MM;
                let p = crossing(unit, pose, c + e, head_radius_mm);
                let m = crossing(unit, pose, c - e, head_radius_mm);
                jd.set_column(k, &((p.d - m.d) / (2.0 * FD_STEP_MM)));
                jr.set_column(k, &((p.app_rel.cross(&p.d) - m.app_rel.cross(&m.d)) / (2.0 * FD_STEP_MM)));
            }
            (jd, jr)
        }
    };
    let d_length_dc = -d;
    let (l_norm, dl_norm_dlen) = force_length::normalised_fibre_length(
        length,
        unit.tendon_slack_length_mm,
        unit.optimal_fibre_length_mm,
        unit.pennation_deg,
    );
    let k_pcsa = unit.specific_tension_n_per_cm2 * unit.pcsa_cm2;
    let (fl, dfl) = unit.force_length.active(l_norm);
    let (fp, dfp) = if unit.passive_force { force_length::thelen_passive(l_norm) } else { (0.0, 0.0) };
    let mut path_points_mm = scap.clone();
    path_points_mm.extend(cross.arc_abs.iter().copied());
    path_points_mm.extend(hum_abs.iter().copied());
    MuscleState {
        name: unit.name.clone(),
        length_mm: length,
        free_length_mm: cross.free_length,
        application_point_mm: c + cross.app_rel,
        line_of_action: d,
        moment_arm_mm: r,
        normalised_fibre_length: l_norm,
        max_force_n: k_pcsa * fl,
        passive_force_n: k_pcsa * fp,
        path_points_mm,
        flags: cross.flags,
        wrap_side_margin_deg: cross.margin_deg,
        d_length_dc,
        d_line_of_action_dc: dd_dc,
        d_moment_arm_dc: dr_dc,
        d_max_force_dc: k_pcsa * dfl * dl_norm_dlen * d_length_dc,
        d_passive_force_dc: k_pcsa * dfp * dl_norm_dlen * d_length_dc,
    }
}

/// Evaluate every unit at one pose and head centre.
pub fn evaluate_all(units: &[MuscleUnit], pose: &ArmPose, head_centre_mm: Vector3<f64>, head_radius_mm: f64) -> Vec<MuscleState> {
    units.iter().map(|u| evaluate(u, pose, head_centre_mm, head_radius_mm)).collect()
}

