//! One pose of the abduction study: muscles, force sharing and contact coupled in one
//! Newton–Raphson solve on the head-centre position c (scapula frame).
//!
//! The force equation of the humerus is the residual; every part contributes its force on
//! the humerus and that force's derivative with respect to c, and the assembler
//! ([`evaluate_pose`]) sums them:
//!
//! ```text
//! r(c)  = F_c + Σ W + Σᵢ fᵢ dᵢ                                   (N)
//! ∂r/∂c = −Qᵀ K_head Q + 0 + Σᵢ [ dᵢ (∂fᵢ/∂c)ᵀ + fᵢ ∂dᵢ/∂c ]      (N/mm)
//! ```
//!
//! - contact (`contact::ContactState::force_and_stiffness_in`): the glenoid's force on the
//!   head F_c and its stiffness, rotated from glenoid axes (Q maps scapula to glenoid axes);
//! - external loads (`muscle::arm_load::resultant`): they ride on the humerus, so their force
//!   does not change with c;
//! - each muscle, a two-node element (`muscle::MuscleState::element_force`,
//!   `element_tangent`), with its tension fᵢ = sharing + passive and ∂fᵢ/∂c from the sharing
//!   QP's KKT conditions with the active set held ([`sharing_data`](super::sharing_data)).
//!   The sharing imposes the moment equation R f + q = 0, so only the force equation is left.
//!
//! [`solve_pose`] hands this problem to the Newton driver ([`super::newton`]). The equations
//! are those of docs/MODEL.md §9.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::contact::{
    solve_contact_on_with, solve_foundation_contact_on, ContactError, ContactSettings, ContactState, ContactWorkspace, HeadPose, HeadShape,
    SurfaceCompliance,
};
use crate::geometry::frames::GlenoidFrame;
use crate::geometry::ArmPose;
use crate::muscle::arm_load::{self, ArmLoads, ExternalLoads};
use crate::muscle::{evaluate_all, MuscleState, MuscleUnit};
use crate::sharing::{ConeShape, HertzPatch, ImplantRim, SharingError, SharingSolution, StabilityLimit, DEFAULT_CONE_FACETS, SOFT_ACTIVE_REL_CHANGE};
use crate::solve::newton::{self, Evaluation, NewtonControl, NewtonError, NewtonProblem, NewtonRecord, NewtonSettings};
use crate::solve::sharing_data::{share, SharingData};

pub use crate::solve::sharing_data::{CoContraction, PoseSharing};

/// A Newton run's outcome on a pose.
type PoseSolution = newton::Solution<3, PoseEvaluation>;

/// Everything fixed at one pose.
pub struct PoseInput<'a> {
    pub units: &'a [MuscleUnit],
    pub pose: &'a ArmPose,
    pub frame: &'a GlenoidFrame,
    /// The radius of the head's equivalent sphere (`contact::HeadShape::equivalent_radius_mm`: the
    /// radius itself for a sphere): muscle wrapping and the rigid seat (docs/MODEL.md §16).
    pub head_radius_mm: f64,
    /// The head's shape and its orientation in glenoid axes at this pose (the contact).
    pub head: HeadPose<'a>,
    /// Radius of the glenoid's articular sphere, mm (for the seating predictor).
    pub glenoid_radius_mm: f64,
    /// The loads riding on the humerus at this pose (weight, hand load, a motion's inertia).
    pub loads: &'a ArmLoads,
    pub sharing: &'a PoseSharing,
    /// The glenohumeral stability choice imposed on the sharing (`sharing::StabilityLimit`): none, a cone
    /// of a chosen half-angle, the implant's rim, or the soft penalty on shear. The force the humerus
    /// pushes onto the glenoid is F = Σ fᵢdᵢ (active) + Σ W + Σ passiveᵢdᵢ.
    pub stability: StabilityLimit,
    /// Co-contraction assumptions (model parameters): minimum activations and EMG bound factors.
    pub co_contraction: &'a CoContraction,
    /// The fail-fast rim check ([`rim_check`], and on every Newton iterate); `None` skips it (a
    /// user mesh, whose rim is not an ellipse on a sphere, or `solver.fail_fast = false`).
    pub rim_check: Option<FailFast>,
}

/// What the fail-fast checks compare the muscle + load resultant with (docs/MODEL.md §9, Fail fast).
#[derive(Debug, Clone, Copy)]
pub struct FailFast {
    /// The implant's rim (glenoid axes).
    pub rim: ImplantRim,
    /// Margin past the rim allowed for edge loading, degrees.
    pub margin_deg: f64,
    /// The Hertz patch of the head in the cavity: its half-angle θ_p(|F|) at a joint force |F|.
    pub patch: HertzPatch,
}

#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    #[error("stopped on request")]
    Cancelled,
    #[error("force sharing: {0}")]
    Sharing(#[from] SharingError),
    #[error("contact: {0}")]
    Contact(#[from] ContactError),
}

/// The state of the humerus at one head centre: forces, residual and tangent.
#[derive(Debug, Clone)]
pub struct PoseEvaluation {
    pub head_centre_mm: Vector3<f64>,
    pub muscles: Vec<MuscleState>,
    pub sharing: SharingSolution,
    /// The stability limit decides the forces here: a hard row (cone or rim facet) is active, or the soft
    /// criterion's penalty changes the forces by more than `sharing::SOFT_ACTIVE_REL_CHANGE`.
    pub stability_active: bool,
    /// Total tension of each unit (active from the sharing + passive), N.
    pub forces_n: Vec<f64>,
    /// Contact state in the glenoid frame.
    pub contact: ContactState,
    /// Force of the glenoid on the humeral head, scapula frame, N (acts at the head centre).
    pub contact_force_on_head_n: Vector3<f64>,
    /// External loads (force N at point mm, couple N·mm), scapula frame.
    pub external_loads: ExternalLoads,
    /// r(c): the force imbalance of the humerus, N.
    pub residual_n: Vector3<f64>,
    /// ∂r/∂c, N/mm.
    pub jacobian_n_per_mm: Matrix3<f64>,
    /// Wall time of this evaluation's sharing QP (with its sensitivities) and of its contact
    /// solve (compliance blocks built on the way included), s.
    pub sharing_s: f64,
    pub contact_s: f64,
    /// The rim limit's margin inside the rim at this evaluation, margin + θ_p (degrees; 0 for other
    /// stability kinds).
    pub rim_margin_deg: f64,
}

/// One part's term of the humerus's force equation: its force on the humerus and the
/// derivative of that force with respect to the head centre.
#[derive(Debug, Clone, Copy)]
pub struct Contribution {
    pub force_n: Vector3<f64>,
    pub tangent_n_per_mm: Matrix3<f64>,
}

/// r = Σ forces, ∂r/∂c = Σ tangents, summed in the order given.
pub fn assemble(parts: &[Contribution]) -> (Vector3<f64>, Matrix3<f64>) {
    parts.iter().fold((Vector3::zeros(), Matrix3::zeros()), |(r, j), p| (r + p.force_n, j + p.tangent_n_per_mm))
}

/// The muscle and load side of a pose at one head centre: everything but the contact.
pub struct MuscleSide {
    pub muscles: Vec<MuscleState>,
    pub external_loads: ExternalLoads,
    pub sharing: SharingSolution,
    /// Whether a stability limit shaped the forces (a hard row on its limit, or the soft penalty
    /// moving them by more than `SOFT_ACTIVE_REL_CHANGE`).
    pub stability_active: bool,
    /// ∂fᵢ/∂c_k of the active forces (k = 0, 1, 2), the sharing's active set held.
    pub d_active: [Vec<f64>; 3],
    /// Total tension of each unit (active + passive), N.
    pub forces_n: Vec<f64>,
    /// Wall time of the sharing QP and its sensitivities, s.
    pub sharing_s: f64,
}

impl MuscleSide {
    /// Σ fᵢdᵢ + Σ W: the force of muscles and loads on the humerus, scapula frame, N.
    pub fn resultant_n(&self) -> Vector3<f64> {
        self.muscles.iter().zip(&self.forces_n).map(|(m, f)| m.element_force(*f)).sum::<Vector3<f64>>()
            + arm_load::resultant(&self.external_loads)
    }
}

/// Muscles (paths, moment arms), loads and the sharing QP at head centre `c` (scapula frame).
pub fn muscle_side(input: &PoseInput, c: Vector3<f64>) -> Result<MuscleSide, PoseError> {
    muscle_side_with(input, c, None)
}

/// [`muscle_side`] with the contact's moment about c and its gradient ∂M/∂c (scapula frame), if
/// the head is not a sphere, among what the muscles must balance.
fn muscle_side_with(input: &PoseInput, c: Vector3<f64>, contact_moment: Option<(Vector3<f64>, Matrix3<f64>)>) -> Result<MuscleSide, PoseError> {
    let muscles = evaluate_all(input.units, input.pose, c, input.head_radius_mm);
    let external_loads = input.loads.at(c);
    let t_sharing = Instant::now();
    let mut data = SharingData::new(input.units, &muscles, &external_loads, c);
    if let Some((moment, gradient)) = contact_moment {
        data.add_contact_moment(moment, gradient);
    }
    let axis = input.frame.normal().normalize();
    // The implant's rim cone is built in glenoid axes and turned into the scapula frame.
    let rim_edges: Vec<[f64; 3]> = match input.stability {
        StabilityLimit::Implant { rim, .. } => rim
            .cone_edges(input.stability.rim_margin_deg(), DEFAULT_CONE_FACETS)
            .into_iter()
            .map(|v| (input.frame.glenoid_to_scapula * Vector3::from(v)).into())
            .collect(),
        _ => Vec::new(),
    };
    let (cone, penalty) = match input.stability {
        StabilityLimit::None => (None, None),
        StabilityLimit::Cone { half_angle_deg } => {
            (Some(data.stability_cone(axis, ConeShape::Circular { half_angle_deg, facets: DEFAULT_CONE_FACETS })), None)
        }
        StabilityLimit::Implant { .. } => (Some(data.stability_cone(axis, ConeShape::Polygon { edges: &rim_edges })), None),
        StabilityLimit::Soft { shear_area_mm2 } => (None, Some(data.shear_penalty(axis, shear_area_mm2))),
    };
    let (sharing, d_active, free_forces) = share(input.sharing, &data, cone, penalty, input.co_contraction)?;
    // A hard row on its limit, or the penalty moving the forces by more than SOFT_ACTIVE_REL_CHANGE.
    let stability_active = match &free_forces {
        Some(free) => {
            let size = free.iter().map(|f| f * f).sum::<f64>().sqrt();
            let change = free.iter().zip(&sharing.forces_n).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            change > SOFT_ACTIVE_REL_CHANGE * size.max(f64::MIN_POSITIVE)
        }
        None => sharing.stability_active(),
    };
    let sharing_s = t_sharing.elapsed().as_secs_f64();
    let forces_n: Vec<f64> = (0..muscles.len()).map(|i| sharing.forces_n[i] + muscles[i].passive_force_n).collect();
    Ok(MuscleSide { muscles, external_loads, sharing, stability_active, d_active, forces_n, sharing_s })
}

/// The contact a pose's residual uses: the exact elastic contact (every reported result), or
/// the elastic foundation of [`crate::contact::solve_foundation_contact`] (the predictor only:
/// no compliance built).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactModel {
    Elastic,
    Foundation { modulus_n_per_mm3: f64 },
}

/// Evaluates the humerus at head centre `c` (scapula frame): the parts (muscles with their
/// sharing, loads, contact from `warm_active`), then their sum.
pub fn evaluate_pose(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    head_centre_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
) -> Result<PoseEvaluation, PoseError> {
    evaluate_pose_with(input, compliance, &mut ContactWorkspace::new(), head_centre_mm, warm_active, contact_settings, ContactModel::Elastic)
}

/// [`evaluate_pose`] with the contact of `model`.
fn evaluate_pose_with(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    workspace: &mut ContactWorkspace,
    head_centre_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    model: ContactModel,
) -> Result<PoseEvaluation, PoseError> {
    let c = head_centre_mm;
    // The contact first: off a sphere its moment about c is part of what the sharing balances.
    let t_contact = Instant::now();
    let c_glenoid = input.frame.point_to_glenoid(c);
    let contact = match model {
        ContactModel::Elastic => solve_contact_on_with(compliance, workspace, c_glenoid, &input.head, warm_active, contact_settings)?,
        ContactModel::Foundation { modulus_n_per_mm3 } => {
            solve_foundation_contact_on(compliance.surface(), c_glenoid, &input.head, modulus_n_per_mm3)
        }
    };
    let (contact_force_on_head_n, k_head) = contact.force_and_stiffness_in(&input.frame.glenoid_to_scapula);
    let contact_moment = (!input.head.shape.is_sphere()).then(|| contact.moment_and_gradient_in(&input.frame.glenoid_to_scapula));
    let contact_s = t_contact.elapsed().as_secs_f64();
    let MuscleSide { muscles, external_loads, sharing, stability_active, d_active, forces_n, sharing_s } =
        muscle_side_with(input, c, contact_moment)?;

    let mut parts = vec![
        Contribution { force_n: contact_force_on_head_n, tangent_n_per_mm: -k_head },
        Contribution { force_n: arm_load::resultant(&external_loads), tangent_n_per_mm: Matrix3::zeros() },
    ];
    parts.extend(muscles.iter().enumerate().map(|(i, m)| {
        let df_dc = Vector3::new(d_active[0][i], d_active[1][i], d_active[2][i]) + m.d_passive_force_dc;
        Contribution { force_n: m.element_force(forces_n[i]), tangent_n_per_mm: m.element_tangent(forces_n[i], df_dc) }
    }));
    let (residual_n, jacobian_n_per_mm) = assemble(&parts);
    Ok(PoseEvaluation {
        head_centre_mm: c,
        muscles,
        sharing,
        stability_active,
        forces_n,
        contact,
        contact_force_on_head_n,
        external_loads,
        residual_n,
        jacobian_n_per_mm,
        sharing_s,
        contact_s,
        rim_margin_deg: input.stability.rim_margin_deg(),
    })
}

impl PoseEvaluation {
    /// Σ fᵢdᵢ + Σ W: what the glenoid must balance, scapula frame, N.
    pub fn muscle_and_load_resultant_n(&self) -> Vector3<f64> {
        self.muscles.iter().zip(&self.forces_n).map(|(m, f)| m.element_force(*f)).sum::<Vector3<f64>>()
            + arm_load::resultant(&self.external_loads)
    }

    /// Absolute force scale of the tolerance: the largest force acting on the humerus, never
    /// below 1 N.
    fn force_scale_n(&self) -> f64 {
        let muscle_max = self.forces_n.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        let load: f64 = self.external_loads.forces.iter().map(|(f, _)| f.norm()).sum();
        muscle_max.max(load).max(self.contact_force_on_head_n.norm()).max(1.0)
    }
}

/// Active sets of a pose whose changes the record counts.
const SHARING_CHANGES: &str = "sharing_active_set_changes";
const CONTACT_CHANGES: &str = "contact_active_set_changes";
pub const POSE_ACTIVE_SETS: &[&str] = &[SHARING_CHANGES, CONTACT_CHANGES];

/// Length of the step along the residual taken while the head has too little contact for a
/// tangent, mm: small against the approach (~0.1 mm) so the head enters the glenoid gently.
const POSE_FALLBACK_STEP_MM: f64 = 0.02;

/// Approach of the seated head in the predictor, mm: a light contact, a few contact nodes.
const SEATING_APPROACH_MM: f64 = 0.02;

/// Margin past the rim's angle allowed by the fail-fast check, degrees. Measured (README,
/// "Where the time goes"): on the default implant (rim 30°) no converged pose had its
/// resultant beyond 25.7°, with or without the stability cone, and the angle at the rigid
/// seat matched the converged one within 0.25°; poses at 30.8° and 31.8° did not converge.
/// One degree covers four times the seat's error and what the elastic rim edge adds.
pub const DEFAULT_RIM_MARGIN_DEG: f64 = 1.0;

/// A step between poses is large when the rigid seat of the new pose is farther than this
/// from the previous pose's head centre, mm: the `auto` predictor then starts from the seat.
/// Measured on the default study (README, "Where the time goes"): from the previous centre,
/// Newton converged directly for moves up to 0.5 mm and wandered (building compliance over
/// much of the surface) before a retry from the seat for moves of 0.85 mm and more.
pub const LARGE_STEP_MM: f64 = 0.5;

/// The largest angle a contact patch cut by the rim transmits, as θ_rim − CUT_PATCH_REACH · θ_p(|F|):
/// measured θ_rim − 0.54 θ_p (docs/MODEL.md §8.3, a fold of the contact map on the 2 kg frontal lift);
/// 0.5 errs towards letting Newton go on.
pub const CUT_PATCH_REACH: f64 = 0.5;

/// Fixed-point steps of the rigid seat ([`rigid_seat`]): the resultant's direction changes
/// by well under a degree after the first step, since it depends weakly on c.
pub const SEAT_ITERATIONS: usize = 3;

/// Where one pose's time went: wall time and counts of its phases. The Newton iterations and
/// line-search cuts are in the pose's [`NewtonRecord`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseProfile {
    /// Wall time of the pose: predictor, rim check, Newton runs, s.
    pub wall_s: f64,
    /// Residual evaluations (each a sharing QP and a contact solve): Newton iterates and
    /// line-search trials of every run.
    pub evaluations: usize,
    /// Sharing QPs solved (evaluations + the predictor's sharing-only steps) and their time
    /// (with the KKT sensitivities), s.
    pub sharing_qps: usize,
    pub sharing_s: f64,
    /// Contact solves (one per evaluation) and their time without compliance building, s.
    pub contact_solves: usize,
    pub contact_s: f64,
    /// Compliance built during this pose: blocks forward-solved (one batch of partial forward
    /// solves each), tiles of G between two blocks, and their wall time, s.
    pub compliance_blocks: usize,
    #[serde(default)]
    pub compliance_tiles: usize,
    pub compliance_s: f64,
    /// Evaluations of the foundation predictor ([`foundation_predictor`]): each a sharing QP
    /// (counted in `sharing_qps`) and a foundation contact (in `contact_s`), no compliance.
    #[serde(default)]
    pub predictor_evaluations: usize,
}

impl PoseProfile {
    /// Adds what another pose (or sweep) spent to this one.
    pub fn add(&mut self, other: &PoseProfile) {
        self.wall_s += other.wall_s;
        self.evaluations += other.evaluations;
        self.sharing_qps += other.sharing_qps;
        self.sharing_s += other.sharing_s;
        self.contact_solves += other.contact_solves;
        self.contact_s += other.contact_s;
        self.compliance_blocks += other.compliance_blocks;
        self.compliance_tiles += other.compliance_tiles;
        self.compliance_s += other.compliance_s;
        self.predictor_evaluations += other.predictor_evaluations;
    }

    /// "compliance … s (n blocks, n tiles), contact LCPs … s (n solves), sharing QPs … s (n)": where the
    /// time of these poses went, for one-line summaries.
    pub fn describe_phases(&self) -> String {
        format!(
            "compliance {:.1} s ({} blocks, {} tiles), contact LCPs {:.1} s ({} solves), sharing QPs {:.1} s ({})",
            self.compliance_s, self.compliance_blocks, self.compliance_tiles, self.contact_s, self.contact_solves, self.sharing_s, self.sharing_qps
        )
    }
}

/// The pose as a problem for the Newton driver.
struct PoseProblem<'a, 'c> {
    input: &'a PoseInput<'a>,
    compliance: &'a mut SurfaceCompliance<'c>,
    workspace: &'a mut ContactWorkspace,
    /// Contact active set the first evaluation of a run starts from.
    warm_active: Vec<usize>,
    contact_settings: &'a ContactSettings,
    profile: &'a mut PoseProfile,
    model: ContactModel,
}

impl NewtonProblem<3> for PoseProblem<'_, '_> {
    type Data = PoseEvaluation;
    type Error = PoseError;

    fn evaluate(&mut self, c: &Vector3<f64>, previous: Option<&PoseEvaluation>) -> Result<Evaluation<3, PoseEvaluation>, PoseError> {
        let warm = previous.map_or(&self.warm_active, |e| &e.contact.active);
        let repeated_before = self.workspace.repeated_solves;
        let e = evaluate_pose_with(self.input, self.compliance, self.workspace, *c, warm, self.contact_settings, self.model)?;
        if self.model == ContactModel::Elastic {
            self.profile.evaluations += 1;
            // A contact at the head centre of the last solve is its answer again, not a solve.
            self.profile.contact_solves += usize::from(self.workspace.repeated_solves == repeated_before);
        } else {
            self.profile.predictor_evaluations += 1;
        }
        self.profile.sharing_qps += 1;
        self.profile.sharing_s += e.sharing_s;
        self.profile.contact_s += e.contact_s;
        Ok(Evaluation {
            residual: e.residual_n,
            // Fewer than three contact nodes cannot hold the head in three directions.
            tangent: (e.contact.active.len() >= 3).then_some(e.jacobian_n_per_mm),
            residual_scale_n: e.force_scale_n(),
            data: e,
        })
    }

    /// Off a sphere the contact moment enters the sharing, and a trial step that presses the head
    /// too deep can ask more moment of the muscles than they have: that trial is cut, not the pose
    /// given up (a sphere's sharing does not see the contact, so its runs are unchanged).
    fn trial_error_cuts_step(&self, error: &PoseError) -> bool {
        !self.input.head.shape.is_sphere() && matches!(error, PoseError::Sharing(SharingError::Infeasible { .. }))
    }

    /// The head is pushed by r: let it move along r into the glenoid.
    fn fallback_step(&self, at: &Evaluation<3, PoseEvaluation>) -> Vector3<f64> {
        at.residual.normalize() * POSE_FALLBACK_STEP_MM
    }

    fn active_set_names(&self) -> &'static [&'static str] {
        POSE_ACTIVE_SETS
    }

    fn changed_active_sets(&self, before: &PoseEvaluation, after: &PoseEvaluation) -> Vec<&'static str> {
        let mut changed = Vec::new();
        if after.sharing.active_lower != before.sharing.active_lower
            || after.sharing.active_upper != before.sharing.active_upper
            || after.sharing.active_facets != before.sharing.active_facets
        {
            changed.push(SHARING_CHANGES);
        }
        if after.contact.active != before.contact.active {
            changed.push(CONTACT_CHANGES);
        }
        changed
    }

    /// The rim check on every Newton iterate of the exact solve (docs/MODEL.md §9, Fail-fast):
    /// a head whose contact reaches the rim while muscles + loads point past the rim's angle
    /// (by more than the check's margin) cannot be held by the frictionless cap, whose contact
    /// force lies in the cone of its normals within the rim.
    fn no_equilibrium(&self, at: &PoseEvaluation) -> Option<String> {
        let fail_fast = self.input.rim_check.as_ref()?;
        if self.model != ContactModel::Elastic || !at.contact.touches_rim {
            return None;
        }
        let check = resultant_against_rim(self.input, at.muscle_and_load_resultant_n(), &fail_fast.rim, fail_fast.margin_deg);
        let reached = "the head's contact reached the rim while muscles + loads point";
        let angles = format!(
            "{:.1}° from the glenoid normal (shear/compression {:.2}) at azimuth {:.0}°",
            check.angle_deg, check.shear_over_compression, check.azimuth_deg
        );
        if check.beyond_rim() {
            return Some(format!(
                "{reached} {angles}, where the rim allows {:.1}° (+ {:.1}° for edge loading): no equilibrium, the head would dislocate",
                check.rim_deg, check.margin_deg
            ));
        }
        // Under a hard stability limit (the implant's rim or a chosen cone) the sharing itself holds
        // muscles + loads inside the cone the scenario chose: whether the contact carries such a
        // force is Newton's to find, not the estimate's below, which stopped poses 0.1° past it
        // that converge (the 24-variant screening study, README "Where the time goes").
        if matches!(self.input.stability, StabilityLimit::Implant { .. } | StabilityLimit::Cone { .. }) {
            return None;
        }
        // The patch cut by the rim (docs/MODEL.md §8.3): a contact patch of half-angle θ_p(|F|)
        // cut by the rim transmits resultants up to about θ_rim − 0.54 θ_p (measured there), and
        // no further however the head moves. |F| is the resultant's, which the contact carries at
        // an equilibrium.
        let theta_p = fail_fast.patch.half_angle_deg(at.muscle_and_load_resultant_n().norm());
        let reach_deg = check.rim_deg - CUT_PATCH_REACH * theta_p;
        (check.angle_deg > reach_deg).then(|| {
            format!(
                "{reached} {angles}, beyond the {reach_deg:.1}° a contact patch cut by the rim can transmit (the rim's {:.1}° less half the Hertz patch half-angle θ_p = {theta_p:.1}°, docs/MODEL.md §8.3): no equilibrium near, the head would ride over the rim",
                check.rim_deg
            )
        })
    }

    /// Newton can stall where the sharing's active set (bounds, cone facets) flips between
    /// iterates: restart from the head seated along the resultant, with a cold contact set.
    fn restart(&mut self, last: &PoseEvaluation) -> Result<Option<Vector3<f64>>, PoseError> {
        self.warm_active.clear();
        let start = match rigid_seat(self.input, last.head_centre_mm) {
            Ok(seat) => {
                self.profile.sharing_qps += seat.sharing_qps;
                self.profile.sharing_s += seat.sharing_s;
                seat.head_centre_mm
            }
            Err(_) => last.head_centre_mm,
        };
        Ok(Some(start))
    }
}

/// An empty record of a pose that was not solved, with the pose's counters at zero.
pub fn unsolved_record() -> NewtonRecord {
    NewtonRecord::with_active_sets(POSE_ACTIVE_SETS)
}

/// Solves the humerus's equilibrium at one pose from the head centre `start_mm` and the
/// contact set `warm_active`. Returns the last evaluation and the record;
/// `record.converged` says whether it is a solution. `control` carries the stop flag and
/// whether to retry once from the seating predictor. What the pose spent is added to
/// `profile` (its wall time included). `workspace` holds the compliance among the contact
/// nodes of earlier solves (of this pose and, if the caller keeps it, of the poses before): it
/// saves memory traffic and changes no result.
#[allow(clippy::too_many_arguments)]
pub fn solve_pose(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    workspace: &mut ContactWorkspace,
    start_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    settings: &NewtonSettings,
    control: NewtonControl,
    profile: &mut PoseProfile,
) -> Result<(PoseEvaluation, NewtonRecord), PoseError> {
    let t0 = Instant::now();
    let (blocks0, tiles0, compliance_s0) = (compliance.blocks_built, compliance.tiles_built, compliance.solve_s);
    let mut newton_run = |input: &PoseInput, start: Vector3<f64>, warm: &[usize], profile: &mut PoseProfile| {
        let mut problem = PoseProblem {
            input,
            compliance: &mut *compliance,
            workspace: &mut *workspace,
            warm_active: warm.to_vec(),
            contact_settings,
            profile,
            model: ContactModel::Elastic,
        };
        newton::solve(&mut problem, start, settings, control)
    };
    let outcome = solve_under_stability(input, start_mm, warm_active, PATCH_TOLERANCE_DEG, profile, &mut newton_run);
    let compliance_s = compliance.solve_s - compliance_s0;
    profile.compliance_blocks += compliance.blocks_built - blocks0;
    profile.compliance_tiles += compliance.tiles_built - tiles0;
    profile.compliance_s += compliance_s;
    // Compliance is built inside contact solves: count it once, under compliance.
    profile.contact_s -= compliance_s;
    profile.wall_s += t0.elapsed().as_secs_f64();
    match outcome {
        Ok(s) => Ok((s.evaluation.data, s.record)),
        Err(NewtonError::Cancelled) => Err(PoseError::Cancelled),
        Err(NewtonError::Problem(e)) => Err(e),
    }
}

/// Tolerances of the foundation predictor's Newton run: its answer only starts the exact solve,
/// so 1e-6 of the force scale and 1e-4 mm (well below the 0.01–1 mm by which the foundation's
/// equilibrium differs from the elastic one) are enough.
const PREDICTOR_FORCE_TOLERANCE: f64 = 1e-6;
const PREDICTOR_INCREMENT_TOLERANCE_MM: f64 = 1e-4;

/// The pose solved with the elastic-foundation contact (docs/MODEL.md §9, Predictor) from
/// `start_mm`: its head centre (scapula frame) and the surface nodes it presses, or `None` if
/// that Newton run does not converge, also on its retry from the rigid seat. It builds no compliance, so wandering on the way to it
/// costs sharing QPs only; what it spent is added to `profile` (`predictor_evaluations`).
pub fn foundation_predictor(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    start_mm: Vector3<f64>,
    modulus_n_per_mm3: f64,
    settings: &NewtonSettings,
    cancel: Option<&std::sync::atomic::AtomicBool>,
    profile: &mut PoseProfile,
) -> Option<(Vector3<f64>, Vec<usize>)> {
    let contact_settings = ContactSettings::default();
    let settings = NewtonSettings {
        max_iterations: settings.max_iterations,
        force_tolerance: PREDICTOR_FORCE_TOLERANCE,
        increment_tolerance_mm: PREDICTOR_INCREMENT_TOLERANCE_MM,
    };
    // Retried once from the rigid seat, as the exact solve is: foundation evaluations are cheap.
    let control = NewtonControl { cancel, retry: newton::Retry::OnceFromRestart };
    // The foundation needs no compliance: its workspace stays empty.
    let mut unused_workspace = ContactWorkspace::new();
    let mut newton_run = |input: &PoseInput, start: Vector3<f64>, warm: &[usize], profile: &mut PoseProfile| {
        let mut problem = PoseProblem {
            input,
            compliance: &mut *compliance,
            workspace: &mut unused_workspace,
            warm_active: warm.to_vec(),
            contact_settings: &contact_settings,
            profile,
            model: ContactModel::Foundation { modulus_n_per_mm3 },
        };
        newton::solve(&mut problem, start, &settings, control)
    };
    // Under the same stability rows as the exact solve (the patch margin's fixed point included):
    // a prediction made under a looser limit starts the exact solve far from its answer.
    let solution = solve_under_stability(input, start_mm, &[], PREDICTOR_PATCH_TOLERANCE_DEG, profile, &mut newton_run).ok()?;
    solution.record.converged.then(|| (solution.evaluation.data.head_centre_mm, solution.evaluation.data.contact.active))
}

/// One Newton solve of a pose, under its stability limit: a plain `newton_run` from `start_mm`, or,
/// for the patch-aware rim limit, the fixed point of its patch margin around Newton
/// ([`solve_with_patch_margin`]). Shared by the exact solve and the foundation predictor.
fn solve_under_stability(
    input: &PoseInput,
    start_mm: Vector3<f64>,
    warm_active: &[usize],
    patch_tolerance_deg: f64,
    profile: &mut PoseProfile,
    newton_run: &mut dyn FnMut(&PoseInput, Vector3<f64>, &[usize], &mut PoseProfile) -> Result<PoseSolution, NewtonError<PoseError>>,
) -> Result<PoseSolution, NewtonError<PoseError>> {
    match input.stability {
        StabilityLimit::Implant { patch: Some(patch), patch_deg, .. } => {
            solve_with_patch_margin(input, &patch, patch_deg, start_mm, warm_active, patch_tolerance_deg, profile, newton_run)
        }
        _ => newton_run(input, start_mm, warm_active, profile),
    }
}

/// Outer iterations of the patch margin's fixed point θ_p = θ_p(|F|) (at most), and the change of θ_p
/// below which it has settled, degrees. The map contracts: a larger margin asks more of the cuff and a
/// larger |F|, but θ_p grows only as |F|^(1/3) (measured on the 2 kg frontal lift: dθ_p/d|F| ≈ 0.0034 °/N
/// at 1000 N, d|F|/dδ ≈ 80 N/°, a factor 0.27 per step). The tolerance bounds what the fixed point leaves
/// in the head centre: a head centre moves by at most about 0.1 mm per degree of margin (a tolerance of
/// 0.01° left differences of up to 8e-4 mm between two starts of the default study), so 1e-6° leaves
/// about 1e-7 mm, below the 1e-6 mm by which a change of start or of the order of work may move a
/// converged result (issue 12). The rounds after the first two are secant steps on θ − θ_p(|F(θ)|),
/// which reach it in one or two rounds more than the plain iteration needs for 0.01°.
const PATCH_ITERATIONS: usize = 12;
const PATCH_TOLERANCE_DEG: f64 = 1e-6;
/// The foundation predictor's tolerance on θ_p: at about 0.1 mm of head centre per degree it leaves
/// 1e-4 mm, the predictor's own increment tolerance ([`PREDICTOR_INCREMENT_TOLERANCE_MM`]).
const PREDICTOR_PATCH_TOLERANCE_DEG: f64 = 1e-3;
/// The sharing-only estimate of θ_p at the start centre only starts the rounds: 0.01° is enough.
const PATCH_START_TOLERANCE_DEG: f64 = 0.01;

/// The next margin of the fixed point θ = T(θ), T(θ) = θ_p(|F(θ)|): the plain step T(θₖ) from the first
/// round, then the secant step on f(θ) = T(θ) − θ through the last two rounds, θₖ + f(θₖ)/(1 − s) with
/// s = (T(θₖ) − T(θₖ₋₁))/(θₖ − θₖ₋₁) the map's measured slope, used only while it says the map contracts
/// (|s| < 0.9; otherwise the plain step, which converges wherever the map contracts).
fn next_patch_margin(theta: f64, mapped: f64, previous: Option<(f64, f64)>) -> f64 {
    if let Some((theta_prev, mapped_prev)) = previous {
        let d_theta = theta - theta_prev;
        if d_theta.abs() > 0.0 {
            let slope = (mapped - mapped_prev) / d_theta;
            if slope.is_finite() && slope.abs() < 0.9 {
                return theta + (mapped - theta) / (1.0 - slope);
            }
        }
    }
    mapped
}

/// The pose solved under the patch-aware rim limit (docs/MODEL.md §8.3): the rim's rows are those of the
/// margin δ = margin + θ_p, θ_p the Hertz patch half-angle at the joint force |F|. θ_p depends on the
/// forces the limit itself shapes, so it is found by a fixed point around Newton: θ_p from the sharing
/// alone at the start centre (from `patch_deg`, or from 0 if that margin admits no forces), a Newton solve
/// with θ_p held (so its tangent is exact), θ_p recomputed from the converged contact force, again from the
/// converged state (secant steps from the third round, [`next_patch_margin`]) until θ_p changes by less than
/// `patch_tolerance_deg` ([`PATCH_TOLERANCE_DEG`] for the exact solve). The record sums every run's
/// iterations; it is converged only if the last run converged and θ_p settled.
/// `newton_run` is one Newton solve of a pose input from a start centre and contact set.
#[allow(clippy::too_many_arguments)]
fn solve_with_patch_margin(
    input: &PoseInput,
    patch: &HertzPatch,
    patch_deg: f64,
    start_mm: Vector3<f64>,
    warm_active: &[usize],
    patch_tolerance_deg: f64,
    profile: &mut PoseProfile,
    newton_run: &mut dyn FnMut(&PoseInput, Vector3<f64>, &[usize], &mut PoseProfile) -> Result<PoseSolution, NewtonError<PoseError>>,
) -> Result<PoseSolution, NewtonError<PoseError>> {
    let with = |theta: f64| PoseInput { stability: input.stability.with_patch_deg(theta), ..*input };
    // θ_p at the start centre from the sharing alone: a monotone fixed point from below.
    let mut theta = patch_deg;
    if muscle_side(&with(theta), start_mm).is_err() {
        theta = 0.0;
    }
    for _ in 0..PATCH_ITERATIONS {
        let side = muscle_side(&with(theta), start_mm).map_err(NewtonError::Problem)?;
        profile.sharing_qps += 1;
        profile.sharing_s += side.sharing_s;
        let next = patch.half_angle_deg(side.resultant_n().norm());
        let settled = (next - theta).abs() < PATCH_START_TOLERANCE_DEG;
        theta = next;
        if settled {
            break;
        }
    }
    let (mut start, mut warm) = (start_mm, warm_active.to_vec());
    let mut total = NewtonRecord::with_active_sets(POSE_ACTIVE_SETS);
    let mut previous_round: Option<(f64, f64)> = None;
    for round in 0..PATCH_ITERATIONS {
        let mut solution = newton_run(&with(theta), start, &warm, profile)?;
        let r = &solution.record;
        total.iterations += r.iterations;
        total.line_search_cuts += r.line_search_cuts;
        total.residual_history_n.extend(&r.residual_history_n);
        total.increment_history_mm.extend(&r.increment_history_mm);
        for (name, n) in &r.active_set_changes {
            *total.active_set_changes.entry(name).or_default() += n;
        }
        total.restarted |= r.restarted;
        if !r.converged {
            total.stop_reason = r.stop_reason.clone();
            solution.record = total;
            return Ok(solution);
        }
        let next = patch.half_angle_deg(solution.evaluation.data.contact_force_on_head_n.norm());
        if (next - theta).abs() < patch_tolerance_deg {
            total.converged = true;
            solution.record = total;
            return Ok(solution);
        }
        // No row on its limit at θ, and none at θ_p(|F|) either (one sharing QP at the converged centre):
        // the forces, hence |F|, are those of no limit at both margins, so this state is also the solution
        // at margin θ_p(|F|), which is then the fixed point itself. No further Newton round is needed.
        if !solution.evaluation.data.stability_active {
            let c = solution.evaluation.data.head_centre_mm;
            if let Ok(side) = muscle_side(&with(next), c) {
                profile.sharing_qps += 1;
                profile.sharing_s += side.sharing_s;
                if !side.stability_active {
                    solution.evaluation.data.rim_margin_deg = with(next).stability.rim_margin_deg();
                    total.converged = true;
                    solution.record = total;
                    return Ok(solution);
                }
            }
        }
        if round + 1 == PATCH_ITERATIONS {
            total.stop_reason = Some(format!(
                "the rim limit's patch margin did not settle in {PATCH_ITERATIONS} rounds (θ_p {theta:.7}° → {next:.7}°)"
            ));
            solution.record = total;
            return Ok(solution);
        }
        let stepped = next_patch_margin(theta, next, previous_round);
        previous_round = Some((theta, next));
        theta = stepped;
        start = solution.evaluation.data.head_centre_mm;
        warm = solution.evaluation.data.contact.active.clone();
    }
    unreachable!("the loop returns in its last round")
}

/// The head seated rigidly along the resultant: c and the muscle + load resultant there.
#[derive(Debug, Clone, Copy)]
pub struct RigidSeat {
    /// Head centre, scapula frame, mm.
    pub head_centre_mm: Vector3<f64>,
    /// Σ fᵢdᵢ + Σ W at that centre, scapula frame, N.
    pub resultant_n: Vector3<f64>,
    /// False when the resultant pulls the head out of the glenoid (F·n ≥ 0): the iteration
    /// stopped there, at the last centre.
    pub presses_in: bool,
    /// Sharing QPs solved and their time, s.
    pub sharing_qps: usize,
    pub sharing_s: f64,
}

/// Predictor from the sharing alone (no contact solve): in a sphere-in-sphere joint the
/// contact force passes through the head centre and the glenoid's centre of curvature C, so
/// at equilibrium the head sits at
///
/// ```text
/// c = C + (R_glenoid − R_head + δ)·F̂(c)
/// ```
///
/// F̂ the direction of the muscle + load resultant on the humerus (towards the glenoid) and δ
/// a small approach ([`SEATING_APPROACH_MM`]). [`SEAT_ITERATIONS`] fixed-point steps from
/// `start`; the resultant is returned at the final centre (docs/MODEL.md §9, Predictor).
pub fn rigid_seat(input: &PoseInput, start: Vector3<f64>) -> Result<RigidSeat, PoseError> {
    let glenoid_radius_mm = input.glenoid_radius_mm;
    let centre_of_curvature = input.frame.point_to_scapula(Vector3::new(0.0, 0.0, glenoid_radius_mm));
    let mut seat = RigidSeat { head_centre_mm: start, resultant_n: Vector3::zeros(), presses_in: false, sharing_qps: 0, sharing_s: 0.0 };
    let at = |seat: &mut RigidSeat| -> Result<(), PoseError> {
        let side = muscle_side(input, seat.head_centre_mm)?;
        seat.sharing_qps += 1;
        seat.sharing_s += side.sharing_s;
        seat.resultant_n = side.resultant_n();
        // The resultant must press the head into the glenoid (against its outward normal).
        seat.presses_in = seat.resultant_n.norm() > 0.0 && seat.resultant_n.dot(&input.frame.normal()) < 0.0;
        Ok(())
    };
    at(&mut seat)?;
    for _ in 0..SEAT_ITERATIONS {
        if !seat.presses_in {
            break;
        }
        // The head's reach along the resultant: its radius for a sphere, else the support
        // function of the turned head (docs/MODEL.md §16).
        let direction = seat.resultant_n.normalize();
        let reach_mm = match input.head.shape {
            HeadShape::Sphere { .. } => input.head_radius_mm,
            _ => input.head.support_mm(input.frame.vector_to_glenoid(direction)),
        };
        seat.head_centre_mm = centre_of_curvature + direction * (glenoid_radius_mm - reach_mm + SEATING_APPROACH_MM);
        at(&mut seat)?;
    }
    Ok(seat)
}

/// The resultant at the rigid seat against the rim (glenoid axes, degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimCheck {
    /// Angle of the resultant from the glenoid's inward normal −n, degrees (> 90 when it pulls
    /// the head out).
    pub angle_deg: f64,
    /// The rim's polar angle θ_rim at the resultant's azimuth, degrees.
    pub rim_deg: f64,
    /// The resultant's azimuth in the glenoid plane (from anterior towards superior), degrees.
    pub azimuth_deg: f64,
    /// Shear over compression of the resultant in glenoid axes (tan of `angle_deg`).
    pub shear_over_compression: f64,
    /// Margin past the rim allowed for edge loading, degrees.
    pub margin_deg: f64,
}

impl RimCheck {
    /// True when the resultant points past the rim by more than the margin.
    pub fn beyond_rim(&self) -> bool {
        self.angle_deg > self.rim_deg + self.margin_deg
    }
}

impl std::fmt::Display for RimCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "muscles + loads at the rigidly seated head point {:.1}° from the glenoid normal (shear/compression {:.2}) at azimuth {:.0}°, where the rim allows {:.1}° (+ {:.1}° for edge loading): no equilibrium, the head would dislocate",
            self.angle_deg, self.shear_over_compression, self.azimuth_deg, self.rim_deg, self.margin_deg
        )
    }
}

/// The resultant of [`rigid_seat`] against the rim cone of `rim` (docs/MODEL.md §8): a
/// frictionless sphere in a spherical cavity feels nodal forces along the cavity's normals,
/// so the contact resultant lies in the cone of surface normals within the rim, and a muscle
/// + load resultant outside it (by more than `margin_deg`, what the elastic rim edge lets the
/// force tilt past the rim normal) has no equilibrium near the seat.
pub fn rim_check(input: &PoseInput, seat: &RigidSeat, rim: &ImplantRim, margin_deg: f64) -> RimCheck {
    resultant_against_rim(input, seat.resultant_n, rim, margin_deg)
}

/// The muscle + load resultant `resultant_n` (scapula frame) against the rim cone of `rim`.
fn resultant_against_rim(input: &PoseInput, resultant_n: Vector3<f64>, rim: &ImplantRim, margin_deg: f64) -> RimCheck {
    let g = input.frame.vector_to_glenoid(resultant_n);
    let (angle_deg, rim_deg) = rim.angle_and_rim_deg(g.into());
    let shear = (g.x * g.x + g.y * g.y).sqrt();
    RimCheck {
        angle_deg,
        rim_deg,
        azimuth_deg: g.y.atan2(g.x).to_degrees(),
        shear_over_compression: if -g.z > 0.0 { shear / -g.z } else { f64::INFINITY },
        margin_deg,
    }
}

#[cfg(test)]
mod tests {
    use super::next_patch_margin;

    #[test]
    fn the_secant_step_lands_on_the_fixed_point_of_a_linear_contraction() {
        // T(θ) = 2 + 0.27 θ (the contraction measured on the 2 kg lift): fixed point θ* = 2 / 0.73.
        let map = |theta: f64| 2.0 + 0.27 * theta;
        let exact = 2.0 / 0.73;
        // First round: no slope yet, the plain step.
        assert_eq!(next_patch_margin(0.0, map(0.0), None), map(0.0));
        // From two rounds the secant is exact for a linear map (to round-off, 1e-15 relative).
        let (t0, t1) = (0.0, map(0.0));
        let t2 = next_patch_margin(t1, map(t1), Some((t0, map(t0))));
        assert!((t2 - exact).abs() < 1e-14 * exact, "{t2} vs {exact}");
        // A measured slope that says the map does not contract falls back to the plain step.
        let steep = |theta: f64| 1.0 + 1.5 * theta;
        assert_eq!(next_patch_margin(1.0, steep(1.0), Some((0.0, steep(0.0)))), steep(1.0));
    }
}
