//! The Newton–Raphson driver shared by every equilibrium problem of the program.
//!
//! A problem maps a state x ∈ ℝᴺ (the head centre, mm) to a residual r(x) (a force
//! imbalance, N) and its tangent J = ∂r/∂x; the residual of a problem is a sum of terms
//! (contact, muscles, loads, …), so new physics adds terms to a problem, not to this loop.
//! The driver iterates
//!
//! ```text
//! Δx = −J⁻¹ r,      x ← x + α Δx,      α ∈ {1, ½, ¼, …} the first with |r(x + αΔx)| < (1 − 10⁻⁴α)|r(x)|
//! ```
//!
//! (backtracking on |r| with the Armijo constant 10⁻⁴: the tangent jumps where an active
//! set changes, and the full step may overshoot a kink). Once |r| already meets the force
//! tolerance and only the increment is left to converge, r is at its round-off floor, where no
//! decrease can be asked: a trial is then accepted when it keeps |r| within the tolerance (the
//! full step, of size |J⁻¹r|, is itself at round-off), instead of ten halvings that cannot
//! succeed. When the problem has no usable tangent (a head out of contact), the problem's
//! fallback step is taken instead.
//!
//! It stops when
//! - converged: |r| ≤ tol_r · scale (scale from the problem: the forces acting) AND the last
//!   increment |αΔx| ≤ tol_x, or the Newton increment |J⁻¹r| the state would take next ≤ tol_x
//!   (the same test one evaluation earlier: the state is then kept, within tol_x of the one
//!   the step would reach);
//! - the line search failed twice in a row (α below 10⁻³ without a decrease): no root near;
//!   the second failed trial is not accepted;
//! - stagnation: after more than 8 residuals, the last is above half the one five iterations
//!   before (Newton near a root gains orders of magnitude in a few steps; a flipping active
//!   set that holds it gains less than a halving);
//! - the problem says no equilibrium exists near the accepted state (its physics, e.g. a
//!   force no contact there can balance): checked before every iteration, not retried;
//! - the iteration limit.
//!
//! A run that did not converge may be retried once from a start the problem proposes
//! ([`NewtonProblem::restart`]); the retry replaces the first run only if it converges.
//! A stop flag is read before every iteration. The model's statement of this method is
//! docs/MODEL.md §9.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{SMatrix, SVector};

/// Convergence controls of a Newton solve (the scenario's `[solver]` numbers).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct NewtonSettings {
    pub max_iterations: usize,
    /// |r| ≤ force_tolerance · scale (relative force residual; the problem gives the scale).
    pub force_tolerance: f64,
    /// |Δx| ≤ increment_tolerance_mm.
    pub increment_tolerance_mm: f64,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self { max_iterations: 50, force_tolerance: 1e-9, increment_tolerance_mm: 1e-9 }
    }
}

/// Armijo constant of the sufficient-decrease test: any decrease of |r| proportional to the
/// step is accepted (the textbook value, Nocedal & Wright 2006, §3.1).
const ARMIJO: f64 = 1e-4;
/// Smallest line-search fraction tried: ten halvings (α = 2⁻¹⁰ ≈ 9.8e-4).
const MIN_STEP_FRACTION: f64 = 1e-3;
/// Consecutive failed line searches that stop the iteration.
const FAILED_LINE_SEARCHES_TO_STOP: usize = 2;
/// Stagnation window: the residual must at least halve over this many iterations …
const STAGNATION_WINDOW: usize = 5;
/// … once the history holds more than this many residuals.
const STAGNATION_MIN_HISTORY: usize = 8;

/// What a problem returns at one state.
#[derive(Debug, Clone)]
pub struct Evaluation<const N: usize, D> {
    /// r(x), N.
    pub residual: SVector<f64, N>,
    /// ∂r/∂x, N/mm; `None` when the problem knows its tangent is singular at this state.
    pub tangent: Option<SMatrix<f64, N, N>>,
    /// Force scale of the relative tolerance, N (> 0).
    pub residual_scale_n: f64,
    /// Everything else the problem computed at this state (contact state, muscle forces, …).
    pub data: D,
}

/// An equilibrium problem for [`solve`].
pub trait NewtonProblem<const N: usize> {
    type Data;
    type Error;

    /// Residual, tangent and data at `state`. `previous` is the last accepted evaluation (a
    /// warm start for inner solves); `None` at the start of a run.
    fn evaluate(&mut self, state: &SVector<f64, N>, previous: Option<&Self::Data>) -> Result<Evaluation<N, Self::Data>, Self::Error>;

    /// Whether an error at a line-search trial (not at an accepted iterate) only means the step
    /// went too far, so that the step is halved instead of the run stopped. None by default.
    fn trial_error_cuts_step(&self, _error: &Self::Error) -> bool {
        false
    }

    /// The step taken where the tangent is singular or not given.
    fn fallback_step(&self, at: &Evaluation<N, Self::Data>) -> SVector<f64, N>;

    /// Names of the active sets whose changes the record counts (JSON keys of the record).
    fn active_set_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// The names (from [`Self::active_set_names`]) of the active sets that differ between
    /// two accepted states.
    fn changed_active_sets(&self, _before: &Self::Data, _after: &Self::Data) -> Vec<&'static str> {
        Vec::new()
    }

    /// Why no equilibrium can exist near the accepted state `at`, when the problem can tell from
    /// its physics (e.g. a force that no contact there can balance): the run then stops at once
    /// with that reason, and is not retried. `None` (go on) by default.
    fn no_equilibrium(&self, _at: &Self::Data) -> Option<String> {
        None
    }

    /// A second start after a run that ended unconverged at `last`, or `None` for no retry.
    /// The problem may also reset its own warm starts here.
    fn restart(&mut self, _last: &Self::Data) -> Result<Option<SVector<f64, N>>, Self::Error> {
        Ok(None)
    }
}

/// Retry policy of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Retry {
    /// One run only.
    #[default]
    Never,
    /// If the run does not converge, one more from [`NewtonProblem::restart`].
    OnceFromRestart,
}

/// What the caller controls while a solve runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct NewtonControl<'a> {
    /// Set to stop (Ctrl-C): read before every iteration.
    pub cancel: Option<&'a AtomicBool>,
    pub retry: Retry,
}

/// Why a solve returned no result at all.
#[derive(Debug, thiserror::Error)]
pub enum NewtonError<E> {
    #[error("stopped on request")]
    Cancelled,
    #[error(transparent)]
    Problem(E),
}

/// What the iteration did: the solver record of the outputs and the diagnosis of failures.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NewtonRecord {
    pub converged: bool,
    pub iterations: usize,
    /// |r| at the start and after each accepted iteration (N).
    pub residual_history_n: Vec<f64>,
    /// |αΔx| of each accepted iteration (mm).
    pub increment_history_mm: Vec<f64>,
    /// Halvings taken by the line search over all iterations.
    pub line_search_cuts: usize,
    /// Per named active set of the problem: iterations in which it changed (where the
    /// tangent jumps). Written as top-level keys of the record.
    #[serde(flatten)]
    pub active_set_changes: std::collections::BTreeMap<&'static str, usize>,
    /// Why the iteration stopped without converging.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<String>,
    /// True when the run stopped because the problem found no equilibrium near an accepted
    /// state ([`NewtonProblem::no_equilibrium`]); `stop_reason` says why.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub no_equilibrium: bool,
    /// True when the reported run is the retry from the problem's restart.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub restarted: bool,
}

impl NewtonRecord {
    /// An empty record counting changes of the active sets `names`.
    pub fn with_active_sets(names: &[&'static str]) -> Self {
        Self { active_set_changes: names.iter().map(|&n| (n, 0)).collect(), ..Default::default() }
    }

    /// Changes counted for the active set `name` (0 if the problem has none of that name).
    pub fn changes_of(&self, name: &str) -> usize {
        self.active_set_changes.get(name).copied().unwrap_or(0)
    }
}

/// The last accepted state of a run.
#[derive(Debug, Clone)]
pub struct Solution<const N: usize, D> {
    pub state: SVector<f64, N>,
    pub evaluation: Evaluation<N, D>,
    pub record: NewtonRecord,
}

/// Solves r(x) = 0 from `start` (see the module docs), with the retry policy of `control`.
/// An unconverged run is returned with `record.converged = false` and its stop reason.
pub fn solve<const N: usize, P: NewtonProblem<N>>(
    problem: &mut P,
    start: SVector<f64, N>,
    settings: &NewtonSettings,
    control: NewtonControl,
) -> Result<Solution<N, P::Data>, NewtonError<P::Error>> {
    let first = run(problem, start, settings, control.cancel)?;
    if first.record.converged || first.record.no_equilibrium || control.retry == Retry::Never {
        return Ok(first);
    }
    let Some(restart) = problem.restart(&first.evaluation.data).map_err(NewtonError::Problem)? else {
        return Ok(first);
    };
    match run(problem, restart, settings, control.cancel) {
        Ok(mut retry) if retry.record.converged => {
            retry.record.restarted = true;
            Ok(retry)
        }
        Err(NewtonError::Cancelled) => Err(NewtonError::Cancelled),
        _ => Ok(first),
    }
}

/// The Newton direction −J⁻¹r, or the problem's fallback where J is missing or singular.
fn newton_step<const N: usize, P: NewtonProblem<N>>(problem: &P, at: &Evaluation<N, P::Data>) -> SVector<f64, N> {
    match at.tangent.and_then(|j| j.try_inverse()) {
        Some(j_inv) => -(j_inv * at.residual),
        None => problem.fallback_step(at),
    }
}

/// One Newton run from `start`, without retry.
fn run<const N: usize, P: NewtonProblem<N>>(
    problem: &mut P,
    start: SVector<f64, N>,
    settings: &NewtonSettings,
    cancel: Option<&AtomicBool>,
) -> Result<Solution<N, P::Data>, NewtonError<P::Error>> {
    let mut record = NewtonRecord::with_active_sets(problem.active_set_names());
    let mut x = start;
    let mut current = problem.evaluate(&x, None).map_err(NewtonError::Problem)?;
    record.residual_history_n.push(current.residual.norm());
    let mut failed_line_searches = 0;
    for _ in 0..settings.max_iterations {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(NewtonError::Cancelled);
        }
        let r_norm = current.residual.norm();
        let residual_met = |e: &Evaluation<N, P::Data>| e.residual.norm() <= settings.force_tolerance * e.residual_scale_n;
        let only_increment_left = residual_met(&current);
        let step = newton_step(problem, &current);
        if only_increment_left && current.tangent.is_some() && step.norm() <= settings.increment_tolerance_mm {
            record.converged = true;
            break;
        }
        if let Some(reason) = problem.no_equilibrium(&current.data) {
            record.stop_reason = Some(reason);
            record.no_equilibrium = true;
            break;
        }
        record.iterations += 1;
        let mut alpha = 1.0;
        let mut trial;
        loop {
            trial = match problem.evaluate(&(x + step * alpha), Some(&current.data)) {
                Ok(t) => t,
                Err(e) if alpha >= MIN_STEP_FRACTION && problem.trial_error_cuts_step(&e) => {
                    alpha *= 0.5;
                    record.line_search_cuts += 1;
                    continue;
                }
                Err(e) => return Err(NewtonError::Problem(e)),
            };
            if trial.residual.norm() < (1.0 - ARMIJO * alpha) * r_norm || (only_increment_left && residual_met(&trial)) {
                failed_line_searches = 0;
                break;
            }
            if alpha < MIN_STEP_FRACTION {
                failed_line_searches += 1;
                break;
            }
            alpha *= 0.5;
            record.line_search_cuts += 1;
        }
        if failed_line_searches >= FAILED_LINE_SEARCHES_TO_STOP {
            record.stop_reason = Some(format!(
                "no step reduces the force imbalance ({r_norm:.3} N) any more: no equilibrium near this state"
            ));
            break;
        }
        for name in problem.changed_active_sets(&current.data, &trial.data) {
            *record.active_set_changes.entry(name).or_default() += 1;
        }
        let increment = (step * alpha).norm();
        x += step * alpha;
        current = trial;
        record.residual_history_n.push(current.residual.norm());
        record.increment_history_mm.push(increment);
        if residual_met(&current) && increment <= settings.increment_tolerance_mm {
            record.converged = true;
            break;
        }
        let h = &record.residual_history_n;
        if h.len() > STAGNATION_MIN_HISTORY && h[h.len() - 1] > 0.5 * h[h.len() - 1 - STAGNATION_WINDOW] {
            record.stop_reason = Some(format!("stagnated at {:.3} N of force imbalance", current.residual.norm()));
            break;
        }
    }
    if !record.converged && record.stop_reason.is_none() {
        record.stop_reason = Some(format!("iteration limit ({}) reached", settings.max_iterations));
    }
    Ok(Solution { state: x, evaluation: current, record })
}

#[cfg(test)]
mod tests;
