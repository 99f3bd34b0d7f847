//! The force sharing as a part of one pose: its data built from the muscle states at the
//! head centre c, the directions ∂(data)/∂c_k of its sensitivities, and the call that
//! returns the active muscle forces f(c) with ∂f/∂c (`sharing` holds the QP itself; the
//! method and its sensitivities: docs/MODEL.md §7, the cone: §8.1).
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

use nalgebra::Vector3;

use crate::muscle::{arm_load, MuscleState, MuscleUnit};
use crate::sharing::{
    emg_sensitivity, share_emg, share_stress, stress_sensitivity, EmgProblem, QpAlgorithm, SharingError, SharingProblem,
    SharingSolution, StabilityCone, UntrackedTreatment, DEFAULT_CONE_FACETS,
};

/// The sharing method of a pose, with its data at this pose.
#[derive(Debug, Clone)]
pub enum PoseSharing {
    Stress { algorithm: QpAlgorithm },
    Emg { algorithm: QpAlgorithm, targets: Vec<Option<f64>>, untracked: UntrackedTreatment },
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
}

/// ∂(data)/∂c_k for one direction k.
pub struct DataDerivative {
    pub moment_arms_mm: Vec<[f64; 3]>,
    pub external_moment_nmm: [f64; 3],
    pub max_force_n: Vec<f64>,
    /// Empty without a stability cone (the QP then has no line-of-action data).
    pub lines_of_action: Vec<[f64; 3]>,
    pub other_force_n: [f64; 3],
}

impl<'m> SharingData<'m> {
    /// The data of `units` evaluated as `muscles` at head centre `c`, under `external_loads`.
    pub fn new(units: &[MuscleUnit], muscles: &'m [MuscleState], external_loads: &[(Vector3<f64>, Vector3<f64>)], c: Vector3<f64>) -> Self {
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
        }
    }

    /// The stability cone of half-angle `half_angle_deg` about the unit glenoid normal `axis`.
    pub fn stability_cone(&self, axis: Vector3<f64>, half_angle_deg: f64) -> StabilityCone<'_> {
        StabilityCone {
            axis: axis.into(),
            half_angle_deg,
            facets: DEFAULT_CONE_FACETS,
            lines_of_action: &self.lines_of_action,
            other_force_n: self.other_force_n.into(),
        }
    }

    /// ∂(data)/∂c_k (module docs); the lines of action only when `with_cone`.
    pub fn derivative(&self, k: usize, with_cone: bool) -> DataDerivative {
        let ms = self.muscles;
        DataDerivative {
            moment_arms_mm: ms.iter().map(|m| m.d_moment_arm_dc.column(k).into_owned().into()).collect(),
            external_moment_nmm: ms
                .iter()
                .map(|m| m.d_moment_arm_dc.column(k) * m.passive_force_n + m.moment_arm_mm * m.d_passive_force_dc[k])
                .sum::<Vector3<f64>>()
                .into(),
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

/// The active forces of `method` on `data`, with the stability cone if given, and their
/// derivatives ∂f/∂c_k (the QP's active set held).
pub fn share(method: &PoseSharing, data: &SharingData, cone: Option<StabilityCone>) -> Result<(SharingSolution, [Vec<f64>; 3]), SharingError> {
    let with_cone = cone.is_some();
    match method {
        PoseSharing::Stress { algorithm } => {
            let p = SharingProblem {
                moment_arms_mm: &data.moment_arms_mm,
                external_moment_nmm: data.external_moment_nmm,
                pcsa_mm2: &data.pcsa_mm2,
                max_force_n: &data.max_force_n,
                stability: cone,
            };
            let sol = share_stress(&p, *algorithm)?;
            let d = per_direction(data, with_cone, |dk| {
                stress_sensitivity(&p, &sol, &dk.moment_arms_mm, dk.external_moment_nmm, &dk.max_force_n, &dk.lines_of_action, dk.other_force_n)
            })?;
            Ok((sol, d))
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
            };
            let sol = share_emg(&p, *algorithm)?;
            let d = per_direction(data, with_cone, |dk| {
                emg_sensitivity(&p, &sol, &dk.moment_arms_mm, dk.external_moment_nmm, &dk.max_force_n, &dk.lines_of_action, dk.other_force_n)
            })?;
            Ok((sol, d))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{arm_pose, reference_head_centre_mm, ScapularRhythm};
    use crate::muscle::evaluate_all;
    use crate::scenario::muscles::default_units;

    /// Every directional derivative of the data against central differences of the data,
    /// with passive tension on so that q and F_other depend on c.
    #[test]
    fn data_derivatives_match_central_differences() {
        let mut units = default_units().unwrap();
        for u in &mut units {
            u.passive_force = true;
        }
        let rhythm = ScapularRhythm::constant_ratio(2.0).unwrap();
        // 34.45°: the plane of the scapula at rest (its internal rotation, `geometry::frames`).
        let pose = arm_pose(120.0, 34.45, 0.0, &rhythm).unwrap();
        // Off the reference centre in all three axes, so that no symmetry hides an error.
        let c = reference_head_centre_mm() + Vector3::new(0.7, -0.4, 0.3);
        let at = |c: Vector3<f64>| evaluate_all(&units, &pose, c, 24.0);
        let muscles = at(c);
        assert!(muscles.iter().any(|m| m.passive_force_n > 0.0), "no passive tension to test");
        let loads = arm_load::external_loads(&pose, c, 3.75, 20.0);
        let data = SharingData::new(&units, &muscles, &loads, c);
        // h = 1e-4 mm and 1e-6 relative: as the path-derivative test of `muscle` (truncation
        // (h/ℓ)² ≤ 1e-9, round-off ~1e-9 relative).
        let h = 1e-4;
        let close = |a: &[f64], b: &[f64], what: &str| {
            let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-3);
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-6 * scale, "{what}: {a:?} vs FD {b:?}");
            }
        };
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let (mp, mm) = (at(c + e), at(c - e));
            // The loads ride on the humerus: they move with c.
            let (lp, lm) = (arm_load::external_loads(&pose, c + e, 3.75, 20.0), arm_load::external_loads(&pose, c - e, 3.75, 20.0));
            let (p, m) = (SharingData::new(&units, &mp, &lp, c + e), SharingData::new(&units, &mm, &lm, c - e));
            let fd = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| (x - y) / (2.0 * h)).collect() };
            let flat = |v: &[[f64; 3]]| -> Vec<f64> { v.iter().flatten().copied().collect() };
            let d = data.derivative(k, true);
            close(&flat(&d.moment_arms_mm), &fd(&flat(&p.moment_arms_mm), &flat(&m.moment_arms_mm)), "moment arms");
            close(&d.external_moment_nmm, &fd(&p.external_moment_nmm, &m.external_moment_nmm), "q");
            close(&d.max_force_n, &fd(&p.max_force_n, &m.max_force_n), "F_max");
            close(&flat(&d.lines_of_action), &fd(&flat(&p.lines_of_action), &flat(&m.lines_of_action)), "lines of action");
            close(&d.other_force_n, &fd(p.other_force_n.as_slice(), m.other_force_n.as_slice()), "F_other");
            assert!(data.derivative(k, false).lines_of_action.is_empty());
        }
    }
}
