//! One pose of the abduction study: muscles, force sharing and contact coupled in one
//! Newton–Raphson solve on the head-centre position c (scapula frame).
//!
//! At every iteration, from the current c: muscle paths and moment arms rᵢ(c), lines of
//! action dᵢ(c) and force limits (`muscle`); the muscle forces f(c) from the sharing method,
//! which imposes the moment equation R f + q = 0 (`sharing`); the contact force on the head
//! F_c(c) and its stiffness (`contact`, glenoid frame, rotated here). The force equation of
//! the humerus is the residual, and its tangent is exact:
//!
//! ```text
//! r(c)  = Σᵢ fᵢ dᵢ + Σ W + F_c                                   (N)
//! ∂r/∂c = Σᵢ [ dᵢ (∂fᵢ/∂c)ᵀ + fᵢ ∂dᵢ/∂c ] − Qᵀ K_head Q           (N/mm)
//! ```
//!
//! ∂f/∂c comes from the sharing QP's KKT conditions with its active set held (three
//! directional sensitivities along ∂R/∂c_k, ∂f_max/∂c_k); the external loads ride on the
//! humerus, so their moment about c does not depend on c. Each muscle is thus a two-node
//! element whose humerus node carries fᵢdᵢ and whose tangent −∂(fᵢdᵢ)/∂c has the geometric
//! part −fᵢ∂dᵢ/∂c = (fᵢ/ℓ)(I − dᵢdᵢᵀ) on a straight segment, and the part from ∂fᵢ/∂c.
//! Q maps scapula to glenoid axes.

use nalgebra::{Matrix3, Vector3};

use crate::contact::{solve_contact, ContactError, ContactSettings, ContactState, SurfaceCompliance};
use crate::geometry::frames::GlenoidFrame;
use crate::geometry::ArmPose;
use crate::muscle::{arm_load, evaluate_all, MuscleState, MuscleUnit};
use crate::sharing::{
    emg_sensitivity, share_emg, share_stress, stress_sensitivity, EmgProblem, QpAlgorithm, SharingError, SharingProblem,
    SharingSolution, StabilityCone, UntrackedTreatment, DEFAULT_CONE_FACETS,
};
use crate::solve::NewtonSettings;

/// The sharing method of a pose, with its data at this pose.
#[derive(Debug, Clone)]
pub enum PoseSharing {
    Stress { algorithm: QpAlgorithm },
    Emg { algorithm: QpAlgorithm, targets: Vec<Option<f64>>, untracked: UntrackedTreatment },
}

/// Everything fixed at one pose.
pub struct PoseInput<'a> {
    pub units: &'a [MuscleUnit],
    pub pose: &'a ArmPose,
    pub frame: &'a GlenoidFrame,
    pub head_radius_mm: f64,
    pub arm_mass_kg: f64,
    pub hand_load_n: f64,
    pub sharing: &'a PoseSharing,
    /// Half-angle (degrees) of the glenohumeral stability cone imposed on the sharing, None for no cone:
    /// the force the humerus pushes onto the glenoid, F = Σ fᵢdᵢ (active) + Σ W + Σ passiveᵢdᵢ, must point
    /// into the glenoid within this angle of its normal (`sharing::StabilityCone`, 16 facets).
    pub stability_cone_deg: Option<f64>,
    /// Set by the caller to stop (Ctrl-C): checked before every Newton iteration.
    pub cancel: Option<&'a std::sync::atomic::AtomicBool>,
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

/// Evaluates the humerus at head centre `c` (scapula frame): sharing, contact, residual, tangent.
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
    let n = muscles.len();
    let moment_arms: Vec<[f64; 3]> = muscles.iter().map(|m| m.moment_arm_mm.into()).collect();
    let pcsa_mm2: Vec<f64> = input.units.iter().map(|u| 100.0 * u.pcsa_cm2).collect();
    let max_force: Vec<f64> = muscles.iter().map(|m| m.max_force_n).collect();
    // Passive tension is known at c: its moment joins the external one.
    let passive_moment: Vector3<f64> = muscles.iter().map(|m| m.moment_arm_mm * m.passive_force_n).sum();
    let q = arm_load::moment_about(&external_loads, c) + passive_moment;
    let external_moment_nmm: [f64; 3] = q.into();

    // Directional data of the sensitivities: ∂/∂c_k of moment arms, q (passive part) and limits.
    let d_moment_arms = |k: usize| -> Vec<[f64; 3]> { muscles.iter().map(|m| m.d_moment_arm_dc.column(k).into_owned().into()).collect() };
    let d_q = |k: usize| -> [f64; 3] {
        muscles
            .iter()
            .map(|m| m.d_moment_arm_dc.column(k) * m.passive_force_n + m.moment_arm_mm * m.d_passive_force_dc[k])
            .sum::<Vector3<f64>>()
            .into()
    };
    let d_max_force = |k: usize| -> Vec<f64> { muscles.iter().map(|m| m.d_max_force_dc[k]).collect() };

    // Stability cone: axis n (glenoid normal, towards the head), lines of action dᵢ(c), and the force
    // not shared, F_other = Σ W + Σ passiveᵢ dᵢ. The loads ride on the humerus (constant in c), so
    // ∂F_other/∂c_k = Σ (∂passiveᵢ/∂c_k dᵢ + passiveᵢ ∂dᵢ/∂c_k).
    let lines_of_action: Vec<[f64; 3]> = muscles.iter().map(|m| m.line_of_action.into()).collect();
    let other_force: Vector3<f64> = external_loads.iter().map(|(f, _)| f).sum::<Vector3<f64>>()
        + muscles.iter().map(|m| m.line_of_action * m.passive_force_n).sum::<Vector3<f64>>();
    let cone = input.stability_cone_deg.map(|deg| StabilityCone {
        axis: input.frame.normal().normalize().into(),
        half_angle_deg: deg,
        facets: DEFAULT_CONE_FACETS,
        lines_of_action: &lines_of_action,
        other_force_n: other_force.into(),
    });
    let d_lines = |k: usize| -> Vec<[f64; 3]> {
        if cone.is_none() {
            return Vec::new();
        }
        muscles.iter().map(|m| m.d_line_of_action_dc.column(k).into_owned().into()).collect()
    };
    let d_other = |k: usize| -> [f64; 3] {
        muscles
            .iter()
            .map(|m| m.line_of_action * m.d_passive_force_dc[k] + m.d_line_of_action_dc.column(k) * m.passive_force_n)
            .sum::<Vector3<f64>>()
            .into()
    };

    let (sharing, d_active): (SharingSolution, [Vec<f64>; 3]) = match input.sharing {
        PoseSharing::Stress { algorithm } => {
            let p = SharingProblem {
                moment_arms_mm: &moment_arms,
                external_moment_nmm,
                pcsa_mm2: &pcsa_mm2,
                max_force_n: &max_force,
                stability: cone,
            };
            let sol = share_stress(&p, *algorithm)?;
            let mut d = [Vec::new(), Vec::new(), Vec::new()];
            for (k, dk) in d.iter_mut().enumerate() {
                *dk = stress_sensitivity(&p, &sol, &d_moment_arms(k), d_q(k), &d_max_force(k), &d_lines(k), d_other(k))?;
            }
            (sol, d)
        }
        PoseSharing::Emg { algorithm, targets, untracked } => {
            let p = EmgProblem {
                moment_arms_mm: &moment_arms,
                external_moment_nmm,
                pcsa_mm2: &pcsa_mm2,
                force_at_full_activation_n: &max_force,
                target_activation: targets,
                untracked: *untracked,
                stability: cone,
            };
            let sol = share_emg(&p, *algorithm)?;
            let mut d = [Vec::new(), Vec::new(), Vec::new()];
            for (k, dk) in d.iter_mut().enumerate() {
                *dk = emg_sensitivity(&p, &sol, &d_moment_arms(k), d_q(k), &d_max_force(k), &d_lines(k), d_other(k))?;
            }
            (sol, d)
        }
    };
    let forces_n: Vec<f64> = (0..n).map(|i| sharing.forces_n[i] + muscles[i].passive_force_n).collect();

    // Contact, in the glenoid frame.
    let q_rot = input.frame.glenoid_to_scapula;
    let c_glenoid = input.frame.point_to_glenoid(c);
    let contact = solve_contact(compliance, c_glenoid, input.head_radius_mm, warm_active, contact_settings)?;
    let contact_force_on_head_n = q_rot * contact.force_on_head_n();
    let k_head_scapula = q_rot.matrix() * contact.stiffness_n_per_mm() * q_rot.matrix().transpose();

    let mut residual = contact_force_on_head_n + external_loads.iter().map(|(f, _)| f).sum::<Vector3<f64>>();
    let mut jacobian = -k_head_scapula;
    for (i, m) in muscles.iter().enumerate() {
        residual += m.line_of_action * forces_n[i];
        let df_dc = Vector3::new(d_active[0][i], d_active[1][i], d_active[2][i]) + m.d_passive_force_dc;
        jacobian += m.line_of_action * df_dc.transpose() + m.d_line_of_action_dc * forces_n[i];
    }
    Ok(PoseEvaluation {
        head_centre_mm: c,
        muscles,
        sharing,
        forces_n,
        contact,
        contact_force_on_head_n,
        external_loads,
        residual_n: residual,
        jacobian_n_per_mm: jacobian,
    })
}

/// Record of one pose's Newton iteration.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct PoseRecord {
    pub converged: bool,
    pub iterations: usize,
    pub residual_history_n: Vec<f64>,
    pub increment_history_mm: Vec<f64>,
    pub line_search_cuts: usize,
    /// Iterations in which the muscles at their bounds or the contact nodes changed: where
    /// the tangent jumps.
    pub sharing_active_set_changes: usize,
    pub contact_active_set_changes: usize,
    /// Why the iteration stopped without converging, if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<String>,
}

impl PoseEvaluation {
    /// Σ fᵢdᵢ + Σ W: what the glenoid must balance, scapula frame, N.
    pub fn muscle_and_load_resultant_n(&self) -> Vector3<f64> {
        self.muscles.iter().zip(&self.forces_n).map(|(m, f)| m.line_of_action * *f).sum::<Vector3<f64>>()
            + self.external_loads.iter().map(|(f, _)| f).sum::<Vector3<f64>>()
    }
}

/// Absolute force tolerance of a pose: the relative tolerance times the largest force
/// acting on the humerus, never below 1e-9 N.
fn force_scale(e: &PoseEvaluation) -> f64 {
    let muscle_max = e.forces_n.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let load: f64 = e.external_loads.iter().map(|(f, _)| f.norm()).sum();
    muscle_max.max(load).max(e.contact_force_on_head_n.norm()).max(1.0)
}

/// Solves the humerus's equilibrium at one pose from the head centre `start_mm`.
/// Returns the last evaluation and the record; `record.converged` says whether it is a solution.
pub fn solve_pose(
    input: &PoseInput,
    compliance: &mut SurfaceCompliance,
    start_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    settings: &NewtonSettings,
) -> Result<(PoseEvaluation, PoseRecord), PoseError> {
    let mut record = PoseRecord::default();
    let mut current = evaluate_pose(input, compliance, start_mm, warm_active, contact_settings)?;
    record.residual_history_n.push(current.residual_n.norm());
    let mut failed_line_searches = 0;
    for _ in 0..settings.max_iterations {
        if input.cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
            return Err(PoseError::Cancelled);
        }
        record.iterations += 1;
        let r = current.residual_n;
        // Without enough contact the tangent is singular: the head is pushed by r, so let it
        // move along r into the glenoid by a small step.
        let step = match current.jacobian_n_per_mm.try_inverse() {
            Some(j_inv) if current.contact.active.len() >= 3 => -(j_inv * r),
            _ => r.normalize() * 0.02,
        };
        let mut alpha = 1.0;
        let mut trial;
        loop {
            trial = evaluate_pose(input, compliance, current.head_centre_mm + step * alpha, &current.contact.active, contact_settings)?;
            if trial.residual_n.norm() < (1.0 - 1e-4 * alpha) * r.norm() {
                failed_line_searches = 0;
                break;
            }
            if alpha < 1e-3 {
                failed_line_searches += 1;
                break;
            }
            alpha *= 0.5;
            record.line_search_cuts += 1;
        }
        // Twice in a row no step along the Newton direction reduces the imbalance: there is
        // no equilibrium nearby (typically the muscles push the head out of the cavity).
        if failed_line_searches >= 2 {
            record.stop_reason = Some(format!(
                "no step reduces the force imbalance ({:.3} N) any more: no equilibrium near this head position",
                current.residual_n.norm()
            ));
            break;
        }
        if trial.contact.active != current.contact.active {
            record.contact_active_set_changes += 1;
        }
        if trial.sharing.active_lower != current.sharing.active_lower
            || trial.sharing.active_upper != current.sharing.active_upper
            || trial.sharing.active_facets != current.sharing.active_facets
        {
            record.sharing_active_set_changes += 1;
        }
        let increment = (step * alpha).norm();
        current = trial;
        record.residual_history_n.push(current.residual_n.norm());
        record.increment_history_mm.push(increment);
        if current.residual_n.norm() <= settings.force_tolerance * force_scale(&current)
            && increment <= settings.increment_tolerance_mm
        {
            record.converged = true;
            break;
        }
        // Stagnation: Newton near a solution gains orders of magnitude in a few steps; less
        // than a halving over five iterations means a kink (an active set flipping) holds it.
        let h = &record.residual_history_n;
        if h.len() > 8 && h[h.len() - 1] > 0.5 * h[h.len() - 6] {
            record.stop_reason = Some(format!("stagnated at {:.3} N of force imbalance", current.residual_n.norm()));
            break;
        }
    }
    Ok((current, record))
}
