//! Equilibrium of the humeral head: Newton–Raphson on the head-centre translation.
//!
//! The glenoid's displacements are condensed onto the articular surface (see `contact`),
//! so the unknowns left are the head centre c (3) and, inside each evaluation, the contact
//! forces. Every equilibrium problem is solved by one driver ([`newton`]); this module
//! gives it two problems:
//!
//! - a force F applied at the head centre (a contact study, [`solve_head_equilibrium`]):
//!
//!   ```text
//!   r(c) = F + F_head(c) = F − ∇E(c),      ∂r/∂c = −K_head(c)
//!   ```
//!
//! - a pose of the arm, coupling muscles, force sharing and contact ([`pose`]).

use nalgebra::{Rotation3, Vector3};

use crate::contact::{solve_contact_on_with, ContactError, ContactSettings, ContactState, ContactWorkspace, HeadPose, HeadShape, SurfaceCompliance};

pub mod newton;
pub mod pose;
pub mod sharing_data;

pub use newton::{NewtonControl, NewtonRecord, NewtonSettings};
use newton::{Evaluation, NewtonError, NewtonProblem};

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

/// Length of the step along the load taken while the head has too little contact for a
/// tangent, mm: a tenth of the order of a typical approach (~0.1–0.5 mm), so the head enters
/// the glenoid without jumping through it.
const HEAD_FALLBACK_STEP_MM: f64 = 0.05;

/// The head under a force applied at its centre: r(c) = F − ∇E(c) (glenoid frame).
struct HeadProblem<'a, 'c> {
    compliance: &'a mut SurfaceCompliance<'c>,
    /// The compliance among the nodes of earlier evaluations, reused by the next.
    workspace: ContactWorkspace,
    head: &'a HeadPose<'a>,
    applied_force_n: Vector3<f64>,
    warm_active: &'a [usize],
    contact_settings: &'a ContactSettings,
}

impl NewtonProblem<3> for HeadProblem<'_, '_> {
    type Data = ContactState;
    type Error = ContactError;

    fn evaluate(&mut self, c: &Vector3<f64>, previous: Option<&ContactState>) -> Result<Evaluation<3, ContactState>, ContactError> {
        let warm = previous.map_or(self.warm_active, |s| &s.active);
        let state = solve_contact_on_with(self.compliance, &mut self.workspace, *c, self.head, warm, self.contact_settings)?;
        Ok(Evaluation {
            residual: self.applied_force_n + state.force_on_head_n(),
            // Fewer than three contact nodes cannot hold the head in three directions.
            tangent: (state.active.len() >= 3).then(|| -state.stiffness_n_per_mm()),
            residual_scale_n: self.applied_force_n.norm().max(1e-12),
            data: state,
        })
    }

    /// Along the load, into the glenoid.
    fn fallback_step(&self, _: &Evaluation<3, ContactState>) -> Vector3<f64> {
        self.applied_force_n.normalize() * HEAD_FALLBACK_STEP_MM
    }

    fn active_set_names(&self) -> &'static [&'static str] {
        &["active_set_changes"]
    }

    fn changed_active_sets(&self, before: &ContactState, after: &ContactState) -> Vec<&'static str> {
        if before.active != after.active { vec!["active_set_changes"] } else { Vec::new() }
    }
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
    let sphere = HeadShape::Sphere { radius_mm: head_radius_mm };
    let head = HeadPose { shape: &sphere, head_to_glenoid: Rotation3::identity() };
    solve_head_equilibrium_on(compliance, &head, applied_force_n, initial_centre_mm, warm_active, contact_settings, settings)
}

/// [`solve_head_equilibrium`] for a head of any shape held in its orientation `head` (the force
/// balance only: a contact moment about the centre is carried by whatever holds the head).
pub fn solve_head_equilibrium_on(
    compliance: &mut SurfaceCompliance,
    head: &HeadPose,
    applied_force_n: Vector3<f64>,
    initial_centre_mm: Vector3<f64>,
    warm_active: &[usize],
    contact_settings: &ContactSettings,
    settings: &NewtonSettings,
) -> Result<(ContactState, NewtonRecord), SolveError> {
    let mut problem = HeadProblem { compliance, workspace: ContactWorkspace::new(), head, applied_force_n, warm_active, contact_settings };
    match newton::solve(&mut problem, initial_centre_mm, settings, NewtonControl::default()) {
        Ok(s) => Ok((s.evaluation.data, s.record)),
        Err(NewtonError::Problem(e)) => Err(e.into()),
        Err(NewtonError::Cancelled) => unreachable!("no stop flag is given"),
    }
}
