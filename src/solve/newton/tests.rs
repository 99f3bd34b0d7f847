//! The driver on toy problems whose behaviour is known in closed form: a smooth quadratic
//! system (quadratic convergence with its theoretical constant), a residual without a root
//! (a clean stop, no hang), a piecewise-linear problem with a kink (an active set to find),
//! the retry from a restart, and cancellation.

use std::sync::atomic::AtomicBool;

use nalgebra::{Matrix2, SMatrix, SVector, Vector1, Vector2};

use super::*;

/// r(x) = (x₀² + x₁² − 4, x₀x₁ − 1): a quadratic map, so one Newton step from x leaves exactly
/// r(x + Δ) = ½ r''[Δ, Δ] = (Δ₀² + Δ₁², Δ₀Δ₁), of norm ≤ √(1 + ¼)|Δ|² ≤ 1.118 |J⁻¹|² |r(x)|².
/// Logs every state it is evaluated at.
struct Circle {
    visited: Vec<Vector2<f64>>,
}

/// √(1 + ¼): the bound |(Δ₀² + Δ₁², Δ₀Δ₁)| / |Δ|² of the circle problem (|Δ₀Δ₁| ≤ ½|Δ|²).
const CIRCLE_SECOND_DERIVATIVE_BOUND: f64 = 1.118_034;

impl NewtonProblem<2> for Circle {
    type Data = ();
    type Error = std::convert::Infallible;
    fn evaluate(&mut self, x: &Vector2<f64>, _: Option<&()>) -> Result<Evaluation<2, ()>, Self::Error> {
        self.visited.push(*x);
        Ok(Evaluation {
            residual: Vector2::new(x[0] * x[0] + x[1] * x[1] - 4.0, x[0] * x[1] - 1.0),
            tangent: Some(Matrix2::new(2.0 * x[0], 2.0 * x[1], x[1], x[0])),
            residual_scale_n: 4.0,
            data: (),
        })
    }
    fn fallback_step(&self, at: &Evaluation<2, ()>) -> Vector2<f64> {
        -at.residual
    }
}

#[test]
fn smooth_problem_converges_quadratically_with_the_theoretical_constant() {
    let mut p = Circle { visited: Vec::new() };
    let s = solve(&mut p, Vector2::new(2.4, 0.9), &NewtonSettings::default(), NewtonControl::default()).unwrap();
    let rec = &s.record;
    assert!(rec.converged, "{rec:?}");
    assert_eq!(rec.stop_reason, None);
    // The root x₀² = 2 + √3, x₁ = 1/x₀.
    let x0 = (2.0 + 3f64.sqrt()).sqrt();
    assert!((s.state - Vector2::new(x0, 1.0 / x0)).norm() < 1e-12, "{}", s.state);
    // Every step was a full Newton step, so each evaluation is an accepted iterate.
    assert_eq!(rec.line_search_cuts, 0);
    assert_eq!(p.visited.len(), rec.residual_history_n.len());
    let mut judged = 0;
    for (k, w) in rec.residual_history_n.windows(2).enumerate() {
        // Judged while r_k ≥ 1e-6: below that r_{k+1} ~ 1e-12 · C nears the round-off floor
        // of the residual (~1e-15 for terms of size 4) and the ratio measures round-off.
        if w[0] < 1e-6 {
            continue;
        }
        let x = p.visited[k];
        let j_inv = Matrix2::new(2.0 * x[0], 2.0 * x[1], x[1], x[0]).try_inverse().unwrap();
        // Frobenius norm ≥ spectral norm: a valid (slightly loose) bound.
        let bound = CIRCLE_SECOND_DERIVATIVE_BOUND * j_inv.norm_squared();
        let ratio = w[1] / (w[0] * w[0]);
        println!("k = {k}: r_k = {:.3e}, r_(k+1)/r_k² = {ratio:.4}, bound {bound:.4}", w[0]);
        assert!(ratio <= bound, "step {k}: r_(k+1)/r_k² = {ratio} above the Newton bound {bound}");
        judged += 1;
    }
    assert!(judged >= 3, "too few steps judged: {:?}", rec.residual_history_n);
}

/// r(x) = x² + 1: no real root; |r| is smallest (1) at x = 0 where the tangent 2x vanishes.
/// Right of `root_side_from` the residual is x − 12 instead (a root at 12), for the retry test.
struct NoRoot {
    root_side_from: f64,
}

impl NewtonProblem<1> for NoRoot {
    type Data = ();
    type Error = std::convert::Infallible;
    fn evaluate(&mut self, x: &Vector1<f64>, _: Option<&()>) -> Result<Evaluation<1, ()>, Self::Error> {
        let (r, j) = if x[0] >= self.root_side_from { (x[0] - 12.0, 1.0) } else { (x[0] * x[0] + 1.0, 2.0 * x[0]) };
        Ok(Evaluation { residual: Vector1::new(r), tangent: Some(SMatrix::<f64, 1, 1>::new(j)), residual_scale_n: 1.0, data: () })
    }
    fn fallback_step(&self, at: &Evaluation<1, ()>) -> Vector1<f64> {
        -0.1 * at.residual
    }
    fn restart(&mut self, _: &()) -> Result<Option<SVector<f64, 1>>, Self::Error> {
        Ok(Some(Vector1::new(11.0)))
    }
}

#[test]
fn problem_without_a_root_stops_with_a_reason() {
    let mut p = NoRoot { root_side_from: f64::INFINITY };
    let settings = NewtonSettings::default();
    let s = solve(&mut p, Vector1::new(0.5), &settings, NewtonControl::default()).unwrap();
    let rec = &s.record;
    println!("{rec:?}");
    assert!(!rec.converged);
    let reason = rec.stop_reason.as_deref().unwrap();
    assert!(reason.contains("stagnated") || reason.contains("no step reduces"), "{reason}");
    // Stopped by a criterion before the iteration limit, and never below min |r| = 1.
    assert!(rec.iterations < settings.max_iterations, "{rec:?}");
    assert!(rec.residual_history_n.iter().all(|&r| r >= 1.0));
    // With no retry asked for, the restart is not used.
    assert!(!rec.restarted);
}

#[test]
fn iteration_limit_is_a_stop_reason() {
    let mut p = NoRoot { root_side_from: f64::INFINITY };
    let settings = NewtonSettings { max_iterations: 2, ..Default::default() };
    let s = solve(&mut p, Vector1::new(0.5), &settings, NewtonControl::default()).unwrap();
    assert!(!s.record.converged);
    assert_eq!(s.record.iterations, 2);
    assert_eq!(s.record.stop_reason.as_deref(), Some("iteration limit (2) reached"));
}

#[test]
fn unconverged_run_is_retried_once_from_the_restart() {
    let mut p = NoRoot { root_side_from: 10.0 };
    let control = NewtonControl { retry: Retry::OnceFromRestart, ..Default::default() };
    let s = solve(&mut p, Vector1::new(0.5), &NewtonSettings::default(), control).unwrap();
    assert!(s.record.converged && s.record.restarted, "{:?}", s.record);
    assert!((s.state[0] - 12.0).abs() < 1e-12);
    // The retry's own history: a linear residual is solved by the first step, and the Newton
    // increment there (of length 0) meets the increment test without another evaluation.
    assert_eq!(s.record.iterations, 1);
    assert_eq!(s.record.increment_history_mm.len(), 1);
}

#[test]
fn cancelled_solve_returns_cancelled() {
    let stop = AtomicBool::new(true);
    let mut p = Circle { visited: Vec::new() };
    let control = NewtonControl { cancel: Some(&stop), ..Default::default() };
    let r = solve(&mut p, Vector2::new(2.4, 0.9), &NewtonSettings::default(), control);
    assert!(matches!(r, Err(NewtonError::Cancelled)));
    assert_eq!(p.visited.len(), 1, "only the start is evaluated");
}

/// A linear spring K x pressed against a stiff one-sided support at x₀ = 1 (stiffness k_c,
/// active when x₀ > 1), loaded by f: r(x) = f − K x − k_c max(0, x₀ − 1) e₀. Piecewise linear
/// with a kink, like contact. Data: whether the support is active.
struct Kinked;

const KINK_K: Matrix2<f64> = Matrix2::new(1.0, 0.3, 0.3, 2.0);
const KINK_SUPPORT: f64 = 100.0;
const KINK_LOAD: Vector2<f64> = Vector2::new(10.0, 1.0);

impl NewtonProblem<2> for Kinked {
    type Data = bool;
    type Error = std::convert::Infallible;
    fn evaluate(&mut self, x: &Vector2<f64>, _: Option<&bool>) -> Result<Evaluation<2, bool>, Self::Error> {
        let active = x[0] > 1.0;
        let mut r = KINK_LOAD - KINK_K * x;
        let mut j = -KINK_K;
        if active {
            r[0] -= KINK_SUPPORT * (x[0] - 1.0);
            j[(0, 0)] -= KINK_SUPPORT;
        }
        Ok(Evaluation { residual: r, tangent: Some(j), residual_scale_n: KINK_LOAD.norm(), data: active })
    }
    fn fallback_step(&self, at: &Evaluation<2, bool>) -> Vector2<f64> {
        at.residual
    }
    fn active_set_names(&self) -> &'static [&'static str] {
        &["support_active_set_changes"]
    }
    fn changed_active_sets(&self, before: &bool, after: &bool) -> Vec<&'static str> {
        if before != after { vec!["support_active_set_changes"] } else { Vec::new() }
    }
}

#[test]
fn kinked_problem_finds_its_active_set_and_converges() {
    let mut p = Kinked;
    let s = solve(&mut p, Vector2::zeros(), &NewtonSettings::default(), NewtonControl::default()).unwrap();
    let rec = &s.record;
    println!("{rec:?}");
    assert!(rec.converged, "{rec:?}");
    assert!(s.evaluation.data, "the support carries load at the solution");
    assert!(rec.changes_of("support_active_set_changes") >= 1);
    // The solution of the active branch: (K + k_c e₀e₀ᵀ) x = f + k_c e₀.
    let mut k = KINK_K;
    k[(0, 0)] += KINK_SUPPORT;
    let x = k.try_inverse().unwrap() * (KINK_LOAD + Vector2::new(KINK_SUPPORT, 0.0));
    assert!((s.state - x).norm() < 1e-12, "{} vs {x}", s.state);
    // Piecewise linear: once on the right branch a full step is exact; the kink costs line-search cuts only.
    assert!(rec.iterations <= 6, "{rec:?}");
    let json = serde_json::to_value(rec).unwrap();
    assert_eq!(json["support_active_set_changes"], rec.changes_of("support_active_set_changes"));
}

/// r(x) = x − 1, except within 10⁻¹⁰ of the root, where it stays at a floor of 10⁻¹¹ (a
/// residual at its round-off floor: no step can reduce it). The tolerance 10⁻⁹ · scale 1 is met
/// there, so the driver must stop on the tiny Newton increment, not halve it.
struct RoundOffFloor;

impl NewtonProblem<1> for RoundOffFloor {
    type Data = ();
    type Error = std::convert::Infallible;
    fn evaluate(&mut self, x: &Vector1<f64>, _: Option<&()>) -> Result<Evaluation<1, ()>, Self::Error> {
        let d = x[0] - 1.0;
        let r = if d.abs() < 1e-10 { 1e-11 } else { d };
        Ok(Evaluation { residual: Vector1::new(r), tangent: Some(SMatrix::identity()), residual_scale_n: 1.0, data: () })
    }
    fn fallback_step(&self, at: &Evaluation<1, ()>) -> Vector1<f64> {
        -at.residual
    }
}

#[test]
fn a_residual_at_its_floor_within_tolerance_stops_on_the_newton_increment_without_halvings() {
    let s = solve(&mut RoundOffFloor, Vector1::new(1.5), &NewtonSettings::default(), NewtonControl::default()).unwrap();
    let rec = &s.record;
    // Step 1 lands on x = 1 (r = 1e-11, within tolerance, increment 0.5); the Newton increment
    // there, 1e-11, meets the increment tolerance: converged without a halving.
    assert!(rec.converged, "{rec:?}");
    assert_eq!(rec.iterations, 1, "{rec:?}");
    assert_eq!(rec.line_search_cuts, 0, "{rec:?}");
}

/// x² + 1 = 0 again (no root), with a problem that can tell: at |x| ≥ 2 it says there is no
/// equilibrium. From x = 4 the first state already meets the test: the run stops before any
/// iteration, with the problem's reason, and the restart (from 11, on the side of the root at 12
/// with `root_side_from = 10`, where a retry would converge) is not tried.
struct KnowsNoRoot(NoRoot);

impl NewtonProblem<1> for KnowsNoRoot {
    type Data = f64;
    type Error = std::convert::Infallible;
    fn evaluate(&mut self, x: &Vector1<f64>, _: Option<&f64>) -> Result<Evaluation<1, f64>, Self::Error> {
        let e = self.0.evaluate(x, None)?;
        Ok(Evaluation { residual: e.residual, tangent: e.tangent, residual_scale_n: e.residual_scale_n, data: x[0] })
    }
    fn fallback_step(&self, at: &Evaluation<1, f64>) -> Vector1<f64> {
        -0.1 * at.residual
    }
    fn no_equilibrium(&self, x: &f64) -> Option<String> {
        (x.abs() >= 2.0).then(|| format!("|x| = {x} ≥ 2"))
    }
    fn restart(&mut self, _: &f64) -> Result<Option<SVector<f64, 1>>, Self::Error> {
        Ok(Some(Vector1::new(11.0)))
    }
}

#[test]
fn a_problem_that_sees_no_equilibrium_stops_the_run_without_retry() {
    let mut p = KnowsNoRoot(NoRoot { root_side_from: 10.0 });
    let control = NewtonControl { cancel: None, retry: Retry::OnceFromRestart };
    let s = solve(&mut p, Vector1::new(4.0), &NewtonSettings::default(), control).unwrap();
    let rec = &s.record;
    assert!(!rec.converged && rec.no_equilibrium && !rec.restarted, "{rec:?}");
    assert_eq!(rec.iterations, 0);
    assert_eq!(rec.stop_reason.as_deref(), Some("|x| = 4 ≥ 2"));
    // From x = 0.5 (without the root side) the accepted iterates keep |r| = x² + 1 below its
    // start 1.25, so |x| < 0.5: the test never fires, and the run stops as the plain problem's does.
    let mut p = KnowsNoRoot(NoRoot { root_side_from: f64::INFINITY });
    let s = solve(&mut p, Vector1::new(0.5), &NewtonSettings::default(), NewtonControl::default()).unwrap();
    let reason = s.record.stop_reason.as_deref().unwrap();
    assert!(!s.record.no_equilibrium && (reason.contains("stagnated") || reason.contains("no step reduces")), "{:?}", s.record);
}
