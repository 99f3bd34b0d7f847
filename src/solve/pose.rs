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

use nalgebra::{Matrix3, Vector3};

use crate::contact::{solve_contact, ContactError, ContactSettings, ContactState, SurfaceCompliance};
use crate::geometry::frames::GlenoidFrame;
use crate::geometry::ArmPose;
use crate::muscle::{arm_load, evaluate_all, MuscleState, MuscleUnit};
use crate::sharing::{ConeShape, SharingError, SharingSolution, StabilityLimit, DEFAULT_CONE_FACETS, SOFT_ACTIVE_REL_CHANGE};
use crate::solve::newton::{self, Evaluation, NewtonControl, NewtonError, NewtonProblem, NewtonRecord, NewtonSettings};
use crate::solve::sharing_data::{share, SharingData};

pub use crate::solve::sharing_data::{CoContraction, PoseSharing};

/// The record of a pose's solve: the driver's record, with the pose's active-set counters.
pub type PoseRecord = NewtonRecord;

/// Everything fixed at one pose.
pub struct PoseInput<'a> {
    pub units: &'a [MuscleUnit],
    pub pose: &'a ArmPose,
    pub frame: &'a GlenoidFrame,
    pub head_radius_mm: f64,
    /// Radius of the glenoid's articular sphere, mm (for the seating predictor).
    pub glenoid_radius_mm: f64,
    pub arm_mass_kg: f64,
    pub hand_load_n: f64,
    pub sharing: &'a PoseSharing,
    /// The glenohumeral stability choice imposed on the sharing (`sharing::StabilityLimit`): none, a cone
    /// of a chosen half-angle, the implant's rim, or the soft penalty on shear. The force the humerus
    /// pushes onto the glenoid is F = Σ fᵢdᵢ (active) + Σ W + Σ passiveᵢdᵢ.
    pub stability: StabilityLimit,
    /// Co-contraction assumptions (model parameters): minimum activations and EMG bound factors.
    pub co_contraction: &'a CoContraction,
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
    /// External loads (force N, point mm), scapula frame.
    pub external_loads: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// r(c): the force imbalance of the humerus, N.
    pub residual_n: Vector3<f64>,
    /// ∂r/∂c, N/mm.
    pub jacobian_n_per_mm: Matrix3<f64>,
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

/// Evaluates the humerus at head centre `c` (scapula frame): the parts (muscles with their
/// sharing, loads, contact from `warm_active`), then their sum.
pub fn evaluate_pose(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    head_centre_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
) -> Result<PoseEvaluation, PoseError> {
    let c = head_centre_mm;
    let muscles = evaluate_all(input.units, input.pose, c, input.head_radius_mm);
    let external_loads = arm_load::external_loads(input.pose, c, input.arm_mass_kg, input.hand_load_n);
    let data = SharingData::new(input.units, &muscles, &external_loads, c);
    let axis = input.frame.normal().normalize();
    // The implant's rim cone is built in glenoid axes and turned into the scapula frame.
    let rim_edges: Vec<[f64; 3]> = match input.stability {
        StabilityLimit::Implant { rim, margin_deg } => rim
            .cone_edges(margin_deg, DEFAULT_CONE_FACETS)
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
    let forces_n: Vec<f64> = (0..muscles.len()).map(|i| sharing.forces_n[i] + muscles[i].passive_force_n).collect();

    let c_glenoid = input.frame.point_to_glenoid(c);
    let contact = solve_contact(compliance, c_glenoid, input.head_radius_mm, warm_active, contact_settings)?;
    let (contact_force_on_head_n, k_head) = contact.force_and_stiffness_in(&input.frame.glenoid_to_scapula);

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
        let load: f64 = self.external_loads.iter().map(|(f, _)| f.norm()).sum();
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

/// The pose as a problem for the Newton driver.
struct PoseProblem<'a, 'c> {
    input: &'a PoseInput<'a>,
    compliance: &'a mut SurfaceCompliance<'c>,
    /// Contact active set the first evaluation of a run starts from.
    warm_active: Vec<usize>,
    contact_settings: &'a ContactSettings,
}

impl NewtonProblem<3> for PoseProblem<'_, '_> {
    type Data = PoseEvaluation;
    type Error = PoseError;

    fn evaluate(&mut self, c: &Vector3<f64>, previous: Option<&PoseEvaluation>) -> Result<Evaluation<3, PoseEvaluation>, PoseError> {
        let warm = previous.map_or(&self.warm_active, |e| &e.contact.active);
        let e = evaluate_pose(self.input, self.compliance, *c, warm, self.contact_settings)?;
        Ok(Evaluation {
            residual: e.residual_n,
            // Fewer than three contact nodes cannot hold the head in three directions.
            tangent: (e.contact.active.len() >= 3).then_some(e.jacobian_n_per_mm),
            residual_scale_n: e.force_scale_n(),
            data: e,
        })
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

    /// Newton can stall where the sharing's active set (bounds, cone facets) flips between
    /// iterates: restart from the head seated along the resultant, with a cold contact set.
    fn restart(&mut self, last: &PoseEvaluation) -> Result<Option<Vector3<f64>>, PoseError> {
        self.warm_active.clear();
        Ok(Some(seat_along_resultant(self.input, self.compliance, last.head_centre_mm, self.contact_settings)))
    }
}

/// An empty record of a pose that was not solved, with the pose's counters at zero.
pub fn unsolved_record() -> NewtonRecord {
    NewtonRecord::with_active_sets(POSE_ACTIVE_SETS)
}

/// Solves the humerus's equilibrium at one pose from the head centre `start_mm` and the
/// contact set `warm_active`. Returns the last evaluation and the record;
/// `record.converged` says whether it is a solution. `control` carries the stop flag and
/// whether to retry once from the seating predictor.
pub fn solve_pose(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    start_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    settings: &NewtonSettings,
    control: NewtonControl,
) -> Result<(PoseEvaluation, NewtonRecord), PoseError> {
    let mut problem = PoseProblem { input, compliance, warm_active: warm_active.to_vec(), contact_settings };
    match newton::solve(&mut problem, start_mm, settings, control) {
        Ok(s) => Ok((s.evaluation.data, s.record)),
        Err(NewtonError::Cancelled) => Err(PoseError::Cancelled),
        Err(NewtonError::Problem(e)) => Err(e),
    }
}

/// Predictor for a pose without a neighbour: in a sphere-in-sphere joint the contact force
/// passes through the head centre and the glenoid's centre of curvature C, so at
/// equilibrium the head sits at c = C + (R_glenoid − R_head + δ)·F̂, F̂ the direction of the
/// muscle + load resultant on the humerus (towards the glenoid) and δ a small approach
/// ([`SEATING_APPROACH_MM`]). Three fixed-point steps (the resultant depends weakly on c) put
/// Newton close to the solution. Returns `start` if the pose cannot be evaluated there.
pub fn seat_along_resultant(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    start: Vector3<f64>,
    contact_settings: &ContactSettings,
) -> Vector3<f64> {
    let glenoid_radius_mm = input.glenoid_radius_mm;
    let centre_of_curvature = input.frame.point_to_scapula(Vector3::new(0.0, 0.0, glenoid_radius_mm));
    let mut c = start;
    for _ in 0..3 {
        let Ok(e) = evaluate_pose(input, compliance, c, &[], contact_settings) else { return start };
        let f = e.muscle_and_load_resultant_n();
        // The resultant must press the head into the glenoid (against its outward normal).
        if f.norm() == 0.0 || f.dot(&input.frame.normal()) >= 0.0 {
            return c;
        }
        c = centre_of_curvature + f.normalize() * (glenoid_radius_mm - input.head_radius_mm + SEATING_APPROACH_MM);
    }
    c
}
