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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{arm_pose, reference_head_centre_mm, ScapularRhythm};
    use crate::muscle::{default_units, evaluate};

    const HEAD_MM: f64 = 24.0;

    /// A tension that depends on c through the unit's own capacity: f(c) = 0.3 F_max(c) + 50 N,
    /// so both terms of the element tangent are exercised.
    fn tension(s: &MuscleState) -> (f64, Vector3<f64>) {
        (0.3 * s.max_force_n + 50.0, 0.3 * s.d_max_force_dc)
    }

    #[test]
    fn element_tangent_matches_central_differences_wrapped_and_straight() {
        let units = default_units().unwrap();
        let rhythm = ScapularRhythm::constant_ratio(2.0).unwrap();
        let c0 = reference_head_centre_mm();
        // Step and tolerance as in the path-derivative test of this module (`tests.rs`):
        // h = 1e-4 mm gives truncation (h/ℓ)² ≤ 1e-9 and round-off ~1e-9 relative.
        let h = 1e-4;
        let (mut wrapped, mut straight) = (0, 0);
        for elevation in [0.0, 30.0, 60.0, 90.0, 120.0, 150.0] {
            // 34.45°: the plane of the scapula at rest (its internal rotation, `geometry::frames`).
            let pose = arm_pose(elevation, 34.45, 0.0, &rhythm).unwrap();
            for dc in [Vector3::zeros(), Vector3::new(1.5, -2.0, 0.5), Vector3::new(-2.0, 2.5, -1.0)] {
                let c = c0 + dc;
                for u in &units {
                    let s = evaluate(u, &pose, c, HEAD_MM);
                    let (f, df) = tension(&s);
                    let mut fd = Matrix3::zeros();
                    let mut same_branch = true;
                    for k in 0..3 {
                        let mut e = Vector3::zeros();
                        e[k] = h;
                        let p = evaluate(u, &pose, c + e, HEAD_MM);
                        let m = evaluate(u, &pose, c - e, HEAD_MM);
                        same_branch &= p.flags.wrapped == s.flags.wrapped && m.flags.wrapped == s.flags.wrapped;
                        fd.set_column(k, &((p.element_force(tension(&p).0) - m.element_force(tension(&m).0)) / (2.0 * h)));
                    }
                    if !same_branch {
                        continue; // straddles the wrap/unwrap transition, where ∂d/∂c jumps
                    }
                    if s.flags.wrapped { wrapped += 1 } else { straight += 1 }
                    let j = s.element_tangent(f, df);
                    let err = (j - fd).norm() / fd.norm().max(1e-3);
                    assert!(err < 1e-6, "{} at {elevation}° dc={dc:?}: {j} vs FD {fd} ({err:e})", u.name);
                }
            }
        }
        assert!(wrapped > 20 && straight > 20, "both branches must be checked: {wrapped} wrapped, {straight} straight");
    }
}
