//! Hill-type force capacity of a unit: F_max = k · f_l(l̃) · PCSA, and the optional passive
//! force F_p = k · f_p(l̃) · PCSA.
//!
//! Fibre length with a rigid tendon and constant-thickness pennation (the usual rigid-tendon
//! relation, as in OpenSim): the fibre's projection on the path is L − l_ts and its thickness
//! l_opt · sin α_opt stays constant, so l_f = √((L − l_ts)² + (l_opt sin α_opt)²) for
//! L > l_ts (else l_f = l_opt sin α_opt), l̃ = l_f / l_opt. F_max is not multiplied by cos α
//! (docs/MODEL.md §6: F = k · a · f_l · PCSA).
//!
//! Curves (Thelen DG 2003, Adjustment of muscle mechanics model parameters to simulate dynamic
//! contractions in older adults, J Biomech Eng 125:70–77, the curves of OpenSim's
//! Thelen2003Muscle):
//! - active f_l(l̃) = exp(−(l̃ − 1)² / γ), γ = 0.45 by default; never zero, so the sharing
//!   always has some capacity;
//! - passive f_p(l̃) = (exp(k_PE (l̃ − 1)/ε₀) − 1)/(exp(k_PE) − 1) for l̃ > 1, else 0, with
//!   k_PE = 4, ε₀ = 0.6.

use serde::{Deserialize, Serialize};

/// Thelen 2003 passive shape factor k_PE.
pub const THELEN_PASSIVE_SHAPE: f64 = 4.0;
/// Thelen 2003 passive strain at one maximal isometric force, ε₀.
pub const THELEN_PASSIVE_STRAIN: f64 = 0.6;

/// Normalised active force–length curve f_l(l̃), l̃ = fibre length / optimal fibre length; as
/// written in a `[[muscle]]` table, `force_length = { kind = "thelen2003" }` or `"constant"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ForceLength {
    /// Thelen 2003 Gaussian f_l = exp(−(l̃ − 1)² / γ) (J Biomech Eng 125:70).
    Thelen2003 {
        /// Shape factor γ (dimensionless). Default [`default_thelen_shape_factor`] = 0.45.
        #[serde(default = "default_thelen_shape_factor")]
        shape_factor: f64,
    },
    /// f_l = 1 at every length: F_max = k · PCSA.
    Constant,
}

impl Default for ForceLength {
    fn default() -> Self {
        ForceLength::Thelen2003 { shape_factor: default_thelen_shape_factor() }
    }
}

/// Default Thelen 2003 shape factor γ = 0.45 (Thelen 2003, J Biomech Eng 125:70–77; the
/// `KshapeActive` default of OpenSim's Thelen2003Muscle).
pub fn default_thelen_shape_factor() -> f64 {
    0.45
}

impl ForceLength {
    /// (f_l(l̃), df_l/dl̃).
    pub fn active(&self, l_norm: f64) -> (f64, f64) {
        match *self {
            ForceLength::Thelen2003 { shape_factor } => {
                let x = l_norm - 1.0;
                let f = (-x * x / shape_factor).exp();
                (f, -2.0 * x / shape_factor * f)
            }
            ForceLength::Constant => (1.0, 0.0),
        }
    }
}

/// (f_p(l̃), df_p/dl̃), Thelen 2003 passive curve.
pub fn thelen_passive(l_norm: f64) -> (f64, f64) {
    if l_norm <= 1.0 {
        return (0.0, 0.0);
    }
    let s = THELEN_PASSIVE_SHAPE / THELEN_PASSIVE_STRAIN;
    let den = THELEN_PASSIVE_SHAPE.exp() - 1.0;
    let e = (s * (l_norm - 1.0)).exp();
    ((e - 1.0) / den, s * e / den)
}

/// (l̃, dl̃/dL) for path length L (mm), tendon slack l_ts, optimal fibre length l_opt (mm) and
/// pennation at optimal length (degrees).
pub fn normalised_fibre_length(
    path_length_mm: f64,
    tendon_slack_length_mm: f64,
    optimal_fibre_length_mm: f64,
    pennation_deg: f64,
) -> (f64, f64) {
    let along = path_length_mm - tendon_slack_length_mm;
    let thick = optimal_fibre_length_mm * pennation_deg.to_radians().sin();
    if along <= 0.0 {
        return (thick / optimal_fibre_length_mm, 0.0);
    }
    let lf = (along * along + thick * thick).sqrt();
    (lf / optimal_fibre_length_mm, along / (lf * optimal_fibre_length_mm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_peak_at_optimal_length_and_derivatives_match() {
        let fl = ForceLength::Thelen2003 { shape_factor: 0.45 };
        assert_eq!(fl.active(1.0), (1.0, 0.0));
        for l in [0.4, 0.8, 1.1, 1.6] {
            let h = 1e-6;
            let num = (fl.active(l + h).0 - fl.active(l - h).0) / (2.0 * h);
            assert!((num - fl.active(l).1).abs() < 1e-7);
            let num = (thelen_passive(l + h).0 - thelen_passive(l - h).0) / (2.0 * h);
            if l > 1.0 {
                assert!((num - thelen_passive(l).1).abs() < 1e-6);
            }
            let num = (normalised_fibre_length(120.0 + h, 30.0, 80.0, 20.0).0
                - normalised_fibre_length(120.0 - h, 30.0, 80.0, 20.0).0)
                / (2.0 * h);
            assert!((num - normalised_fibre_length(120.0, 30.0, 80.0, 20.0).1).abs() < 1e-9);
        }
        // at ε₀ strain the passive force is one maximal isometric force
        assert!((thelen_passive(1.6).0 - 1.0).abs() < 1e-12);
        // without pennation the fibre takes the whole excess length
        assert!((normalised_fibre_length(130.0, 30.0, 100.0, 0.0).0 - 1.0).abs() < 1e-12);
    }
}
