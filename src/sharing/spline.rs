//! Natural cubic spline of a tabulated activation versus elevation angle (docs/MODEL.md §7: measured EMG at a
//! few angles, interpolated with cubic splines).
//!
//! With knots x₀ < x₁ < … < x_{n−1} (degrees), values yₖ and hₖ = x_{k+1} − xₖ, the second derivatives Mₖ
//! solve the tridiagonal system
//!
//! ```text
//!     h_{k−1} M_{k−1} + 2 (h_{k−1} + hₖ) Mₖ + hₖ M_{k+1} = 6 [(y_{k+1} − yₖ)/hₖ − (yₖ − y_{k−1})/h_{k−1}],
//!     k = 1 … n−2,   M₀ = M_{n−1} = 0 (natural end conditions),
//! ```
//!
//! and on [xₖ, x_{k+1}], with A = (x_{k+1} − x)/hₖ and B = 1 − A,
//!
//! ```text
//!     S(x) = A yₖ + B y_{k+1} + [(A³ − A) Mₖ + (B³ − B) M_{k+1}] hₖ² / 6.
//! ```
//!
//! Two knots give the straight line. **Clamping:** a cubic can overshoot between knots (below 0 near a
//! silent muscle, above 1 near maximal effort), so [`ActivationSpline::activation_at`] returns S(x)
//! clamped to [0, 1]; [`ActivationSpline::spline_value_at`] gives the raw S(x). **Outside the table** the
//! value is held at the nearest end knot (no extrapolation); the EMG table refuses sweeps it does not
//! cover (`input::emg_table::EmgTable::check_covers`).

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplineError {
    #[error("a spline needs at least 2 knots, got {0}")]
    TooFewKnots(usize),
    #[error("{x} knots but {y} values")]
    LengthMismatch { x: usize, y: usize },
    #[error("knot {index} is not finite")]
    NotFinite { index: usize },
    #[error("knots must be strictly increasing: x[{index}] = {value} follows {previous}")]
    NotIncreasing { index: usize, previous: f64, value: f64 },
}

/// Natural cubic spline of activation (fraction of MVC) versus elevation (degrees).
#[derive(Debug, Clone, PartialEq)]
pub struct ActivationSpline {
    elevation_deg: Vec<f64>,
    activation: Vec<f64>,
    /// S''(xₖ) (per degree²)
    second_derivative: Vec<f64>,
}

impl ActivationSpline {
    /// Builds the spline through (elevation_deg[k], activation[k]).
    pub fn new(elevation_deg: Vec<f64>, activation: Vec<f64>) -> Result<Self, SplineError> {
        let n = elevation_deg.len();
        if n != activation.len() {
            return Err(SplineError::LengthMismatch { x: n, y: activation.len() });
        }
        if n < 2 {
            return Err(SplineError::TooFewKnots(n));
        }
        for k in 0..n {
            if !elevation_deg[k].is_finite() || !activation[k].is_finite() {
                return Err(SplineError::NotFinite { index: k });
            }
            if k > 0 && elevation_deg[k] <= elevation_deg[k - 1] {
                return Err(SplineError::NotIncreasing {
                    index: k,
                    previous: elevation_deg[k - 1],
                    value: elevation_deg[k],
                });
            }
        }
        let second_derivative = natural_second_derivatives(&elevation_deg, &activation);
        Ok(ActivationSpline { elevation_deg, activation, second_derivative })
    }

    /// Tabulated range (first and last knot, degrees).
    pub fn range_deg(&self) -> (f64, f64) {
        (self.elevation_deg[0], *self.elevation_deg.last().unwrap())
    }

    /// S(x) without clamping; held constant outside the knots.
    pub fn spline_value_at(&self, elevation_deg: f64) -> f64 {
        let x = &self.elevation_deg;
        let n = x.len();
        if elevation_deg <= x[0] {
            return self.activation[0];
        }
        if elevation_deg >= x[n - 1] {
            return self.activation[n - 1];
        }
        // interval k with x[k] <= e < x[k+1]
        let k = x.partition_point(|&xk| xk <= elevation_deg) - 1;
        let h = x[k + 1] - x[k];
        let a = (x[k + 1] - elevation_deg) / h;
        let b = 1.0 - a;
        let (m0, m1) = (self.second_derivative[k], self.second_derivative[k + 1]);
        a * self.activation[k]
            + b * self.activation[k + 1]
            + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0
    }

    /// Interpolated activation, clamped to [0, 1].
    pub fn activation_at(&self, elevation_deg: f64) -> f64 {
        self.spline_value_at(elevation_deg).clamp(0.0, 1.0)
    }
}

/// Mₖ of the natural spline (Thomas algorithm on the tridiagonal system of the module doc).
fn natural_second_derivatives(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    let h: Vec<f64> = (0..n - 1).map(|k| x[k + 1] - x[k]).collect();
    // unknowns M₁ … M_{n−2}; row k: sub h_{k−1}, diag 2(h_{k−1}+hₖ), super hₖ
    let size = n - 2;
    let mut diag = vec![0.0; size];
    let mut rhs = vec![0.0; size];
    let mut sup = vec![0.0; size];
    for r in 0..size {
        let k = r + 1;
        diag[r] = 2.0 * (h[k - 1] + h[k]);
        sup[r] = h[k];
        rhs[r] = 6.0 * ((y[k + 1] - y[k]) / h[k] - (y[k] - y[k - 1]) / h[k - 1]);
    }
    for r in 1..size {
        let sub = h[r]; // h_{k−1} with k = r + 1
        let w = sub / diag[r - 1];
        diag[r] -= w * sup[r - 1];
        rhs[r] -= w * rhs[r - 1];
    }
    m[size] = rhs[size - 1] / diag[size - 1];
    for r in (0..size - 1).rev() {
        m[r + 1] = (rhs[r] - sup[r] * m[r + 2]) / diag[r];
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spline(x: &[f64], y: &[f64]) -> ActivationSpline {
        ActivationSpline::new(x.to_vec(), y.to_vec()).unwrap()
    }

    #[test]
    fn passes_through_every_knot() {
        let x = [0.0, 30.0, 60.0, 90.0, 120.0, 150.0];
        let y = [0.05, 0.2, 0.45, 0.5, 0.3, 0.6];
        let s = spline(&x, &y);
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.spline_value_at(*xi) - yi).abs() < 1e-14);
        }
    }

    #[test]
    fn two_knots_give_the_straight_line() {
        let s = spline(&[10.0, 50.0], &[0.1, 0.5]);
        assert!((s.spline_value_at(30.0) - 0.3).abs() < 1e-15);
    }

    #[test]
    fn linear_data_are_reproduced_on_uneven_knots() {
        let x = [0.0, 7.0, 30.0, 31.0, 90.0];
        let y: Vec<f64> = x.iter().map(|v| 0.1 + 0.005 * v).collect();
        let s = spline(&x, &y);
        for e in [3.0, 18.5, 30.5, 60.0] {
            assert!((s.spline_value_at(e) - (0.1 + 0.005 * e)).abs() < 1e-14);
        }
    }

    #[test]
    fn three_knots_match_the_hand_computed_natural_spline() {
        // x = 0, 1, 2; y = 0, 1, 0: M₁ = 6(−1 − 1)/4 = −3, S(0.5) = 0.5 + (0.125 − 0.5)(−3)/6 = 0.6875
        let s = spline(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]);
        assert!((s.spline_value_at(0.5) - 0.6875).abs() < 1e-15);
        assert!((s.spline_value_at(1.5) - 0.6875).abs() < 1e-15);
    }

    #[test]
    fn end_curvature_is_zero() {
        let s = spline(&[0.0, 30.0, 60.0, 90.0], &[0.0, 0.4, 0.1, 0.7]);
        let d2 = |x: f64, h: f64| {
            (s.spline_value_at(x + h) - 2.0 * s.spline_value_at(x) + s.spline_value_at(x - h)) / (h * h)
        };
        // one-sided check just inside the ends: S'' is linear in x and zero at the knot
        let inner = d2(1.0, 0.5).abs();
        let middle = d2(30.0 + 1e-3, 1e-3).abs().max(1e-12);
        assert!(inner < 0.1 * middle, "S'' near the end {inner} vs at an inner knot {middle}");
    }

    #[test]
    fn overshoot_is_clamped_to_the_unit_interval() {
        // a sharp peak makes the cubic undershoot below 0 next to it
        let s = spline(&[0.0, 10.0, 20.0, 30.0, 40.0], &[0.0, 0.0, 1.0, 0.0, 0.0]);
        let raw_min = (0..=400).map(|k| s.spline_value_at(k as f64 * 0.1)).fold(f64::INFINITY, f64::min);
        assert!(raw_min < 0.0);
        for k in 0..=400 {
            let a = s.activation_at(k as f64 * 0.1);
            assert!((0.0..=1.0).contains(&a));
        }
    }

    #[test]
    fn value_is_held_outside_the_table() {
        let s = spline(&[10.0, 20.0, 40.0], &[0.2, 0.3, 0.6]);
        assert_eq!(s.activation_at(-5.0), 0.2);
        assert_eq!(s.activation_at(90.0), 0.6);
    }

    #[test]
    fn bad_knots_are_rejected() {
        assert_eq!(ActivationSpline::new(vec![0.0], vec![0.1]), Err(SplineError::TooFewKnots(1)));
        assert!(matches!(
            ActivationSpline::new(vec![0.0, 1.0], vec![0.1]),
            Err(SplineError::LengthMismatch { .. })
        ));
        assert!(matches!(
            ActivationSpline::new(vec![0.0, 10.0, 10.0], vec![0.1, 0.2, 0.3]),
            Err(SplineError::NotIncreasing { index: 2, .. })
        ));
        assert!(matches!(
            ActivationSpline::new(vec![0.0, f64::NAN], vec![0.1, 0.2]),
            Err(SplineError::NotFinite { index: 1 })
        ));
    }
}
