//! The muscle as a two-node element: its force on the humerus node and that force's
//! derivative with respect to the head centre c, the part of the humerus's residual r(c)
//! and tangent ∂r/∂c that this unit contributes.
//!
//! ```text
//! force on the humerus:   fᵢ dᵢ
//! ∂(fᵢ dᵢ)/∂c = dᵢ (∂fᵢ/∂c)ᵀ + fᵢ ∂dᵢ/∂c        (N/mm)
//! ```
//!
//! The second term is the geometric part (−(fᵢ/ℓ)(I − dᵢdᵢᵀ) on a straight free segment of
//! length ℓ, the wrap Jacobians otherwise); the first carries how the tension changes with c,
//! which the caller supplies (force sharing and passive tension). See docs/MODEL.md §6 and §9.

use nalgebra::{Matrix3, Vector3};

use super::MuscleState;

impl MuscleState {
    /// Force of the element on the humerus node at tension `force_n`: f d, N (the scapula
    /// side gets −f d).
    pub fn element_force(&self, force_n: f64) -> Vector3<f64> {
        self.line_of_action * force_n
    }

    /// ∂(f d)/∂c = d (∂f/∂c)ᵀ + f ∂d/∂c at tension `force_n` changing by `d_force_dc` (N/mm):
    /// this element's term of the humerus's tangent ∂r/∂c, N/mm.
    pub fn element_tangent(&self, force_n: f64, d_force_dc: Vector3<f64>) -> Matrix3<f64> {
        self.line_of_action * d_force_dc.transpose() + self.d_line_of_action_dc * force_n
    }

    /// Geometric stiffness at fixed tension: −f ∂d/∂c, N/mm (= (f/ℓ)(I − d dᵀ) when straight).
    pub fn geometric_tangent(&self, force_n: f64) -> Matrix3<f64> {
        -force_n * self.d_line_of_action_dc
    }
}
