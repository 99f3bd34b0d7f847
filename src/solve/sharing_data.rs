//! The force sharing as a part of one pose: its data built from the muscle states at the
//! head centre c, the directions ∂(data)/∂c_k of its sensitivities, and the call that
//! returns the active muscle forces f(c) with ∂f/∂c (`sharing` holds the QP itself; the
//! method and its sensitivities: docs/MODEL.md §7, the stability limits: §8).
//!
//! The data at c: moment arms rᵢ(c), capacities F_max,i(c), lines of action dᵢ(c), and what
//! is not shared, whose moment the muscles must balance and whose force the stability cone
//! must hold:
//!
//! ```text
//! q(c)       = Σ_W (p_W − c) × W + Σᵢ rᵢ(c) pᵢ(c)        (N·mm; pᵢ the passive tension)
//! F_other(c) = Σ W + Σᵢ pᵢ(c) dᵢ(c)                       (N)
//! ```
//!
//! The loads ride on the humerus (their points move with c, their directions do not), so
//! their moment about c and their force are constant in c, and along c_k
//!
//! ```text
//! ∂q/∂c_k       = Σᵢ (∂rᵢ/∂c_k pᵢ + rᵢ ∂pᵢ/∂c_k),    ∂F_other/∂c_k = Σᵢ (∂pᵢ/∂c_k dᵢ + pᵢ ∂dᵢ/∂c_k).
//! ```
//!
//! Off a sphere the contact force does not pass through c: its moment M_c(c) about c joins q
//! (q += M_c, ∂q/∂c_k += ∂M_c/∂c_k; [`SharingData::add_contact_moment`], docs/MODEL.md §16).

use nalgebra::{Matrix3, Vector3};

use crate::muscle::arm_load::{self, ExternalLoads};
use crate::muscle::{MuscleState, MuscleUnit};
use crate::sharing::{
    emg_sensitivity, share_emg, share_stress, stress_sensitivity, ConeShape, EmgProblem, QpAlgorithm, SharingError,
    SharingProblem, SharingSolution, ShearPenalty, StabilityCone, UntrackedTreatment,
};

/// The sharing method of a pose, with its data at this pose.
#[derive(Debug, Clone)]
pub enum PoseSharing {
    Stress { algorithm: QpAlgorithm },
    Emg { algorithm: QpAlgorithm, targets: Vec<Option<f64>>, untracked: UntrackedTreatment },
}

/// Co-contraction assumptions of the sharing (model parameters, not data): a minimum activation per
/// unit (empty: none) for every method, and for the EMG method the bound factors [λ_l, λ_u] of
/// λ_l ā ≤ a ≤ λ_u ā on tracked units (None: 0 ≤ a ≤ 1 only).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoContraction {
    pub min_activation: Vec<f64>,
    pub emg_bounds_factor: Option<[f64; 2]>,
}

/// What the sharing needs at one head centre, in the arrays the `sharing` API takes.
pub struct SharingData<'m> {
    muscles: &'m [MuscleState],
    pub moment_arms_mm: Vec<[f64; 3]>,
    pub pcsa_mm2: Vec<f64>,
    pub max_force_n: Vec<f64>,
    /// q: moment of the loads and passive tension about c, N·mm.
    pub external_moment_nmm: [f64; 3],
    pub lines_of_action: Vec<[f64; 3]>,
    /// F_other: force of the loads and passive tension, N.
    pub other_force_n: Vector3<f64>,
    /// ∂M_c/∂c of the contact moment added to q (None: no contact moment, a sphere).
    contact_moment_gradient: Option<Matrix3<f64>>,
}

/// ∂(data)/∂c_k for one direction k.
pub struct DataDerivative {
    pub moment_arms_mm: Vec<[f64; 3]>,
    pub external_moment_nmm: [f64; 3],
    pub max_force_n: Vec<f64>,
    /// Empty without a stability limit (the QP then has no line-of-action data).
    pub lines_of_action: Vec<[f64; 3]>,
    pub other_force_n: [f64; 3],
}

impl<'m> SharingData<'m> {
    /// The data of `units` evaluated as `muscles` at head centre `c`, under `external_loads`.
    pub fn new(units: &[MuscleUnit], muscles: &'m [MuscleState], external_loads: &ExternalLoads, c: Vector3<f64>) -> Self {
        let passive_moment: Vector3<f64> = muscles.iter().map(|m| m.moment_arm_mm * m.passive_force_n).sum();
        let q = arm_load::moment_about(external_loads, c) + passive_moment;
        Self {
            muscles,
            moment_arms_mm: muscles.iter().map(|m| m.moment_arm_mm.into()).collect(),
            // cm² → mm²
            pcsa_mm2: units.iter().map(|u| 100.0 * u.pcsa_cm2).collect(),
            max_force_n: muscles.iter().map(|m| m.max_force_n).collect(),
            external_moment_nmm: q.into(),
            lines_of_action: muscles.iter().map(|m| m.line_of_action.into()).collect(),
            other_force_n: arm_load::resultant(external_loads)
                + muscles.iter().map(|m| m.line_of_action * m.passive_force_n).sum::<Vector3<f64>>(),
            contact_moment_gradient: None,
        }
    }

    /// Adds the contact's moment about c (N·mm) and its gradient ∂M_c/∂c (N) to what the
    /// muscles must balance (module docs).
    pub fn add_contact_moment(&mut self, moment_nmm: Vector3<f64>, gradient_n: Matrix3<f64>) {
        self.external_moment_nmm = (Vector3::from(self.external_moment_nmm) + moment_nmm).into();
        self.contact_moment_gradient = Some(gradient_n);
    }

    /// A hard stability limit of the given shape about the unit glenoid normal `axis`.
    pub fn stability_cone<'s>(&'s self, axis: Vector3<f64>, shape: ConeShape<'s>) -> StabilityCone<'s> {
        StabilityCone { axis: axis.into(), shape, lines_of_action: &self.lines_of_action, other_force_n: self.other_force_n.into() }
    }

    /// The soft criterion's penalty on the shear of the joint force about the unit glenoid normal `axis`.
    pub fn shear_penalty(&self, axis: Vector3<f64>, shear_area_mm2: f64) -> ShearPenalty<'_> {
        ShearPenalty { axis: axis.into(), shear_area_mm2, lines_of_action: &self.lines_of_action, other_force_n: self.other_force_n.into() }
    }

    /// ∂(data)/∂c_k (module docs); the lines of action only when `with_cone`.
    pub fn derivative(&self, k: usize, with_cone: bool) -> DataDerivative {
        let ms = self.muscles;
        let passive: Vector3<f64> =
            ms.iter().map(|m| m.d_moment_arm_dc.column(k) * m.passive_force_n + m.moment_arm_mm * m.d_passive_force_dc[k]).sum();
        DataDerivative {
            moment_arms_mm: ms.iter().map(|m| m.d_moment_arm_dc.column(k).into_owned().into()).collect(),
            external_moment_nmm: match &self.contact_moment_gradient {
                Some(g) => (passive + g.column(k)).into(),
                None => passive.into(),
            },
            max_force_n: ms.iter().map(|m| m.d_max_force_dc[k]).collect(),
            lines_of_action: if with_cone {
                ms.iter().map(|m| m.d_line_of_action_dc.column(k).into_owned().into()).collect()
            } else {
                Vec::new()
            },
            other_force_n: ms
                .iter()
                .map(|m| m.line_of_action * m.d_passive_force_dc[k] + m.d_line_of_action_dc.column(k) * m.passive_force_n)
                .sum::<Vector3<f64>>()
                .into(),
        }
    }
}

/// ∂f/∂c_k of the active forces for k = 0, 1, 2, each from `sensitivity` along that direction.
fn per_direction(
    data: &SharingData,
    with_cone: bool,
    mut sensitivity: impl FnMut(&DataDerivative) -> Result<Vec<f64>, SharingError>,
) -> Result<[Vec<f64>; 3], SharingError> {
    Ok([sensitivity(&data.derivative(0, with_cone))?, sensitivity(&data.derivative(1, with_cone))?, sensitivity(&data.derivative(2, with_cone))?])
}

/// What [`share`] returns: the solution, ∂f/∂c_k of the active forces, and with the soft criterion the
/// forces shared at the same c without its penalty (to judge whether it is active).
pub type Shared = (SharingSolution, [Vec<f64>; 3], Option<Vec<f64>>);

/// The active forces of `method` on `data`, with the hard stability limit or the soft penalty if given
/// and the co-contraction assumptions, and their derivatives ∂f/∂c_k (the QP's active set held).
pub fn share(
    method: &PoseSharing,
    data: &SharingData,
    cone: Option<StabilityCone>,
    penalty: Option<ShearPenalty>,
    co_contraction: &CoContraction,
) -> Result<Shared, SharingError> {
    let with_cone = cone.is_some() || penalty.is_some();
    match method {
        PoseSharing::Stress { algorithm } => {
            let p = SharingProblem {
                moment_arms_mm: &data.moment_arms_mm,
                external_moment_nmm: data.external_moment_nmm,
                pcsa_mm2: &data.pcsa_mm2,
                max_force_n: &data.max_force_n,
                stability: cone,
                shear_penalty: penalty,
                min_activation: &co_contraction.min_activation,
            };
            let sol = share_stress(&p, *algorithm)?;
            let d = per_direction(data, with_cone, |dk| {
                stress_sensitivity(&p, &sol, &dk.moment_arms_mm, dk.external_moment_nmm, &dk.max_force_n, &dk.lines_of_action, dk.other_force_n)
            })?;
            let free = penalty
                .map(|_| share_stress(&SharingProblem { shear_penalty: None, ..p }, *algorithm).map(|s| s.forces_n))
                .transpose()?;
            Ok((sol, d, free))
        }
        PoseSharing::Emg { algorithm, targets, untracked } => {
            let p = EmgProblem {
                moment_arms_mm: &data.moment_arms_mm,
                external_moment_nmm: data.external_moment_nmm,
                pcsa_mm2: &data.pcsa_mm2,
                force_at_full_activation_n: &data.max_force_n,
                target_activation: targets,
                untracked: *untracked,
                stability: cone,
                shear_penalty: penalty,
                min_activation: &co_contraction.min_activation,
                target_bounds_factor: co_contraction.emg_bounds_factor,
            };
            let sol = share_emg(&p, *algorithm)?;
            let d = per_direction(data, with_cone, |dk| {
                emg_sensitivity(&p, &sol, &dk.moment_arms_mm, dk.external_moment_nmm, &dk.max_force_n, &dk.lines_of_action, dk.other_force_n)
            })?;
            let free = penalty
                .map(|_| share_emg(&EmgProblem { shear_penalty: None, ..p }, *algorithm).map(|s| s.forces_n))
                .transpose()?;
            Ok((sol, d, free))
        }
    }
}
