//! Equilibrium of the humeral head: Newton–Raphson on the head-centre translation.
//!
//! The glenoid's displacements are condensed onto the articular surface (see `contact`),
//! so the unknowns left are the head centre c (3) and, inside each evaluation, the contact
//! forces. For a force F applied at the head centre the residual and its tangent are
//!
//! ```text
//! r(c) = F + F_head(c) = F − ∇E(c),      ∂r/∂c = −K_head(c),      Δc = K_head⁻¹ r
//! ```
//!
//! with a backtracking line search on |r| (the tangent jumps when the contact active set
//! changes). Convergence is declared on both the force residual and the increment.

use nalgebra::Vector3;

use crate::contact::{solve_contact, ContactError, ContactSettings, ContactState, SurfaceCompliance};

pub mod pose;

/// Convergence controls of the head Newton iteration.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct NewtonSettings {
    pub max_iterations: usize,
    /// |r| ≤ force_tolerance · |F| (relative force residual).
    pub force_tolerance: f64,
    /// |Δc| ≤ increment_tolerance_mm.
    pub increment_tolerance_mm: f64,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self { max_iterations: 50, force_tolerance: 1e-9, increment_tolerance_mm: 1e-9 }
    }
}

/// What the iteration did, for the solver record and for diagnostics of failed poses.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NewtonRecord {
    pub converged: bool,
    pub iterations: usize,
    /// |r| after each iteration (N); the first entry is the initial guess.
    pub residual_history_n: Vec<f64>,
    /// |Δc| of each iteration (mm).
    pub increment_history_mm: Vec<f64>,
    /// Number of halvings taken by the line search over all iterations.
    pub line_search_cuts: usize,
    /// Number of iterations whose active set differed from the previous one.
    pub active_set_changes: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Contact(#[from] ContactError),
}

/// Hertz approach δ = a²/R_eff for a sphere R₁ in a conforming cavity R₂ (docs/MODEL.md §11),
/// used only as the first guess of the head's approach.
pub fn hertz_approach_mm(force_n: f64, head_radius_mm: f64, glenoid_radius_mm: f64, young_mpa: f64, poisson: f64) -> f64 {
    let r_eff = if glenoid_radius_mm > head_radius_mm {
        head_radius_mm * glenoid_radius_mm / (glenoid_radius_mm - head_radius_mm)
    } else {
        1e3 * head_radius_mm
    };
    let e_star = young_mpa / (1.0 - poisson * poisson);
    let a = (3.0 * force_n * r_eff / (4.0 * e_star)).cbrt();
    a * a / r_eff
}

/// Finds the head centre where the contact force balances `applied_force_n` (applied at
/// the head centre), starting from `initial_centre_mm` and the active set `warm_active`.
/// Returns the final contact state and the iteration record; a run that does not converge
/// returns its last state with `converged = false` so the caller can report it.
pub fn solve_head_equilibrium(
    compliance: &mut SurfaceCompliance,
    head_radius_mm: f64,
    applied_force_n: Vector3<f64>,
    initial_centre_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    settings: &NewtonSettings,
) -> Result<(ContactState, NewtonRecord), SolveError> {
    let force_scale = applied_force_n.norm().max(1e-12);
    let mut record = NewtonRecord::default();
    let mut centre = initial_centre_mm;
    let mut state = solve_contact(compliance, centre, head_radius_mm, warm_active, contact_settings)?;
    let residual = |s: &ContactState| applied_force_n + s.force_on_head_n();
    let mut r = residual(&state);
    record.residual_history_n.push(r.norm());
    for _ in 0..settings.max_iterations {
        record.iterations += 1;
        let k = state.stiffness_n_per_mm();
        // Without contact (or with too few nodes) the tangent is singular: step along the load.
        let step = match k.try_inverse() {
            Some(k_inv) if state.active.len() >= 3 => k_inv * r,
            _ => applied_force_n.normalize() * 0.05,
        };
        // Backtracking line search on the residual norm.
        let mut alpha = 1.0;
        let (mut new_state, mut new_r);
        loop {
            let trial = centre + step * alpha;
            new_state = solve_contact(compliance, trial, head_radius_mm, &state.active, contact_settings)?;
            new_r = residual(&new_state);
            if new_r.norm() < (1.0 - 1e-4 * alpha) * r.norm() || alpha < 1e-3 {
                break;
            }
            alpha *= 0.5;
            record.line_search_cuts += 1;
        }
        if new_state.active != state.active {
            record.active_set_changes += 1;
        }
        let increment = (step * alpha).norm();
        centre += step * alpha;
        state = new_state;
        r = new_r;
        record.residual_history_n.push(r.norm());
        record.increment_history_mm.push(increment);
        if r.norm() <= settings.force_tolerance * force_scale && increment <= settings.increment_tolerance_mm {
            record.converged = true;
            break;
        }
    }
    Ok((state, record))
}
