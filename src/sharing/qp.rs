//! The quadratic programme under every force-sharing criterion: its two algorithms (null space and
//! direct, both through clarabel), the active-set polish, the infeasibility diagnosis and the KKT
//! sensitivity. Matrices and bounds only: no muscles, no geometry, no units beyond "consistent".
//!
//! Every criterion of `sharing` is one instance of a separable, box-constrained least-distance problem
//! in n unknowns x (forces for the stress criterion, activations for the EMG criterion):
//!
//! ```text
//!     minimise    ½ Σᵢ hᵢ (xᵢ − tᵢ)²      hᵢ > 0 weights, tᵢ targets
//!     subject to  A x = b                  A is 3×n with columns aᵢ (moment equilibrium)
//!                 0 ≤ xᵢ ≤ uᵢ              (bounds; uᵢ = 0 fixes xᵢ = 0)
//!                 gₖᵀx ≤ ĝₖ                (optional general rows: the stability-cone facets)
//! ```
//!
//! **General rows.** The rows gₖᵀx ≤ ĝₖ (k = 1..p) are scaled by one common factor S (the largest
//! |gₖᵢ|X) and enter every part below: as rows (G̃N)μ ≤ ĝ − G̃x₀ of the null-space QP (x₀ is the answer
//! only if it also satisfies them), as rows of the direct QP's NonnegativeCone, as constraints of the
//! closest approach, and in the polish and the sensitivity as equalities while active: the constraint
//! columns become cᵢ = [aᵢ; gₖᵢ (k active)] and the multiplier η = [λ; −ν], ν ≥ 0 those of the active
//! rows, so every formula of the polish and the sensitivity holds with aᵢ → cᵢ, λ → η, b → [b; ĝ_active].
//! The polish drops an active row whose ν < 0 and adds an inactive row that x violates.
//!
//! **Penalty rows** (optional, the soft stability criterion): ½ w Σₖ (pₖᵀx − πₖ)² is added to the
//! objective (k = 1..2: the shear components of the joint force). The direct QP carries it in its
//! Hessian, P = diag(h) + w PᵣᵀPᵣ (Pᵣ the rows pₖ), linear term −h∘t − w Pᵣᵀπ. The polish and the
//! sensitivity keep their separable form with one auxiliary variable per row, sₖ = pₖᵀx − πₖ, free
//! (no bounds), weight w and target 0: the rows pₖᵀx − sₖ = πₖ join the equality, so the constraint
//! columns become cᵢ = [aᵢ; pₖᵢ; gₖᵢ (k active)] for x and [0; −eₖ; 0] for sₖ, and every formula below
//! holds unchanged. The null-space algorithm has no such form (its x₀ is the pseudo-inverse of a
//! diagonal cost) and refuses a problem with penalty rows.
//!
//! Variables with uᵢ = 0 are fixed at 0 and removed before the QP ("movable" variables remain).
//!
//! **Scaling.** The QP is solved in scaled variables x̃ = x/X (X = max uᵢ), with the objective divided by
//! max hᵢX² and the equality divided by M = max |aᵢ| X, so that every number clarabel sees is O(1) and its
//! absolute tolerances mean the same for every problem. Results are unscaled before they leave.
//!
//! **Rank.** From the SVD A = U Σ Vᵀ (faer, full), rank r = #{σₖ > `RANK_REL_TOL`·σ₁}. A moment direction
//! whose singular value is below 1e-9 of the largest would need forces 10⁹ times larger than the strongest
//! direction: it is treated as unreachable. With r < 3, the equality is kept on range(A) (Uᵣᵀ A x = Uᵣᵀ b)
//! and the component of b outside it shows up in the final residual check (reported as infeasible).
//!
//! **Null-space algorithm** (the EPFL reference). The bound-free optimum is
//! x₀ = t + H⁻¹Aᵀλ₀ with (A H⁻¹ Aᵀ) λ₀ = b − A t, i.e. for the stress criterion (t = 0, H = E)
//! f₀ = E⁻¹Rᵀ(R E⁻¹ Rᵀ)⁻¹(−q). λ₀ is solved on range(A): λ₀ = Uᵣ y, (Uᵣᵀ A H⁻¹ Aᵀ Uᵣ) y = Uᵣᵀ(b − A t),
//! which is the rank-revealing pseudo-inverse and equals the formula above when r = 3. If x₀ is within
//! the bounds it is the answer (no QP). Otherwise, with N = V[:, r..n] a basis of null(A), x = x₀ + Nμ and
//!
//! ```text
//!     minimise    ½ μᵀ (Nᵀ H N) μ + ((x₀ − t)ᵀ H N) μ
//!     subject to  −N μ ≤ x₀,   N μ ≤ u − x₀                 (clarabel: NonnegativeCone(2n))
//! ```
//!
//! (In exact arithmetic (x₀ − t)ᵀHN = λ₀ᵀAN = 0; it is kept as the reference writes it.)
//!
//! **Direct algorithm.** One QP in x: P = diag(h), linear term −h∘t, rows [A; I; −I] with
//! cones [ZeroCone(r), NonnegativeCone(2n)] and right-hand side [b; u; 0].
//!
//! **Polish.** The KKT conditions of the QP say that, for the multiplier λ ∈ ℝ³ of the equality,
//!
//! ```text
//!     xᵢ = clip(yᵢ, 0, uᵢ),   yᵢ = tᵢ + aᵢᵀλ / hᵢ,   and   A x = b.
//! ```
//!
//! Given which variables sit at a bound (the active set), λ solves the 3×3 system
//! G λ = b − Σ_upper aᵢuᵢ − Σ_free aᵢtᵢ with G = Σ_free aᵢaᵢᵀ/hᵢ (pseudo-inverse from the SVD of
//! [aᵢ/√hᵢ]). The polish solves it, re-reads the active set from y and repeats until the set no longer
//! changes: a semi-smooth Newton iteration on the dual. An unchanged set *is* the KKT conditions (free
//! variables within their bounds, bound multipliers of the right sign), so a converged polish is the
//! unique optimum, exact to rounding. Started from a wrong set the iteration can cycle, so it starts from
//! the interior-point duals (a bound is active when its multiplier z exceeds its slack s, as in OSQP),
//! then, if that fails, from the primal answer (within 1e-7·uᵢ of a bound).
//!
//! **Accuracy strategy.** clarabel first runs at its default tolerances (1e-8), which is enough to read
//! the active set; the polish then makes the answer exact. Only if the polish fails is the QP solved again
//! at tight tolerances (`CLARABEL_TOL`), and that answer is kept as it is if it does not polish either
//! (`polished` = false). On the random tests no QP needed the second solve.
//!
//! **Sensitivity.** With the active set held fixed, differentiating the system above gives
//!
//! ```text
//!     dG λ = Σ_free [daᵢ(aᵢᵀλ) + aᵢ(daᵢᵀλ)]/hᵢ − aᵢ(aᵢᵀλ) dhᵢ/hᵢ²
//!     d(rhs) = db − Σ_upper (daᵢuᵢ + aᵢduᵢ) − Σ_free (daᵢtᵢ + aᵢdtᵢ)
//!     dλ = G⁺ (d(rhs) − dG λ)
//!     dxᵢ = dtᵢ + (daᵢᵀλ + aᵢᵀdλ)/hᵢ − (aᵢᵀλ) dhᵢ/hᵢ²   (free),   duᵢ (upper),   0 (lower)
//! ```
//!
//! **Infeasibility.** When clarabel reports infeasibility, stops without a usable answer, or the answer
//! breaks equilibrium, the closest approach min |A x − b| s.t. 0 ≤ x ≤ u (and G x ≤ ĝ) is solved (as a
//! second-order cone programme): its residual A x − b is the unbalanced moment, reported when it is not
//! negligible. With general rows, the closest approach within the bounds alone is solved too: when that
//! one balances b, the rows are to blame (`by_rows`), and the caller says so (the stability cone).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use faer::Mat;

use super::QpAlgorithm;

/// Singular values below this fraction of the largest count as zero (rank of A, pseudo-inverses).
pub(crate) const RANK_REL_TOL: f64 = 1e-9;
/// Accepted equilibrium residual |A x − b| relative to |b| + Σ|aᵢ|xᵢ (the size of the moments involved).
pub(crate) const EQUILIBRIUM_REL_TOL: f64 = 1e-7;
/// Tight interior-point tolerances (scaled problem): duality gap (absolute and relative) and feasibility.
/// clarabel's defaults are 1e-8. Where a unit sits at a bound with a near-zero multiplier (common: a
/// muscle that barely switches off), interior-point forces converge only like √(gap): on the random
/// tests, 1e-8 left errors up to ~2e-3, 1e-10 up to ~3e-5, 1e-13 up to ~5e-8 (raw null-space vs direct),
/// at 11 iterations against 8–9. clarabel 0.11.1 has no polish of its own (no `polish` setting).
const CLARABEL_TOL: f64 = 1e-13;
const CLARABEL_MAX_ITER: u32 = 200;
/// In the polish, a variable within this fraction of uᵢ outside its bounds keeps its current state
/// (hysteresis against cycling on degenerate points); the clipping changes the residual by ≤ 1e-10·|aᵢ|uᵢ.
const POLISH_BOUND_TOL: f64 = 1e-10;
const POLISH_MAX_ITER: usize = 20;
/// Reading the active set from an interior-point answer: within this fraction of uᵢ of a bound counts as on it.
const ACTIVE_REL_TOL: f64 = 1e-7;

/// Where a variable sits in a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BoundState {
    Free,
    Lower,
    Upper,
}

/// min ½ Σ hᵢ(xᵢ − tᵢ)² s.t. Σ aᵢ xᵢ = b, 0 ≤ xᵢ ≤ uᵢ, G x ≤ g (unscaled, in the caller's units).
#[derive(Clone, Debug)]
pub(crate) struct BoxQp {
    pub cols: Vec<[f64; 3]>,
    pub b: [f64; 3],
    pub h: Vec<f64>,
    pub t: Vec<f64>,
    pub u: Vec<f64>,
    /// Rows gₖ (n entries each) of the general inequalities gₖᵀx ≤ ĝₖ (the stability-cone facets); empty
    /// for a pure box QP.
    pub rows: Vec<Vec<f64>>,
    /// Right-hand sides ĝₖ of `rows`.
    pub rows_rhs: Vec<f64>,
    /// Rows pₖ (n entries each) of the penalty ½ w Σₖ (pₖᵀx − πₖ)²; empty for none.
    pub penalty_rows: Vec<Vec<f64>>,
    /// πₖ of `penalty_rows`.
    pub penalty_rhs: Vec<f64>,
    /// w of the penalty (≥ 0, in the objective's units per square of the rows' units).
    pub penalty_weight: f64,
}

/// Derivative of the data of a [`BoxQp`] along one direction.
pub(crate) struct BoxQpDirection {
    pub d_cols: Vec<[f64; 3]>,
    pub d_b: [f64; 3],
    pub d_h: Vec<f64>,
    pub d_t: Vec<f64>,
    pub d_u: Vec<f64>,
    /// d gₖ and d ĝₖ (same shapes as `rows`, `rows_rhs`).
    pub d_rows: Vec<Vec<f64>>,
    pub d_rows_rhs: Vec<f64>,
    /// d pₖ and d πₖ of the penalty rows (w is constant).
    pub d_penalty_rows: Vec<Vec<f64>>,
    pub d_penalty_rhs: Vec<f64>,
}

#[derive(Clone, Debug)]
pub(crate) struct QpOutcome {
    pub x: Vec<f64>,
    pub state: Vec<BoundState>,
    /// Which general inequality rows hold with equality (one per row of `BoxQp::rows`).
    pub row_active: Vec<bool>,
    /// Interior-point iterations (0 when the bound-free optimum was the answer), summed over solves.
    pub iterations: u32,
    /// Interior-point solves: 0 (no QP), 1, or 2 (the quick one did not polish; a tight one followed).
    pub solves: u32,
    /// clarabel's final status, None when no QP was solved.
    pub status: Option<String>,
    pub polished: bool,
    /// Rank of A (movable columns).
    pub rank: usize,
}

#[derive(Clone, Debug)]
pub(crate) enum QpFailure {
    /// No x within the bounds (and the general rows) satisfies A x = b; `unbalanced` = A x − b at the
    /// least-squares best x. `by_rows`: the bounds alone could balance b, the general rows make it
    /// infeasible (then `unbalanced` is the closest approach with the rows, or, when no x within the
    /// bounds satisfies the rows at all, the closest approach within the bounds alone).
    Infeasible { unbalanced: [f64; 3], by_rows: bool },
    Solver(String),
}

pub(crate) struct SolveOptions {
    pub polish: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions { polish: true }
    }
}

// ---------------------------------------------------------------------------------------------
// small 3-vector helpers

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm3(a: [f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}
fn axpy3(y: &mut [f64; 3], alpha: f64, x: [f64; 3]) {
    for k in 0..3 {
        y[k] += alpha * x[k];
    }
}

/// A x − b and the size of the moments involved, |b| + Σ |aᵢ| |xᵢ|.
pub(crate) fn residual_and_scale(cols: &[[f64; 3]], x: &[f64], b: [f64; 3]) -> ([f64; 3], f64) {
    let mut r = [-b[0], -b[1], -b[2]];
    let mut scale = norm3(b);
    for (a, &xi) in cols.iter().zip(x) {
        axpy3(&mut r, xi, *a);
        scale += norm3(*a) * xi.abs();
    }
    (r, scale)
}

fn equilibrium_holds(cols: &[[f64; 3]], x: &[f64], b: [f64; 3], rel_tol: f64) -> bool {
    let (r, scale) = residual_and_scale(cols, x, b);
    norm3(r) <= rel_tol * scale
}

// ---------------------------------------------------------------------------------------------
// scaling

/// The movable part of a BoxQp, scaled so that every entry is O(1).
struct Scaled {
    /// index in the original problem of each movable variable
    idx: Vec<usize>,
    a: Vec<[f64; 3]>,
    b: [f64; 3],
    h: Vec<f64>,
    t: Vec<f64>,
    u: Vec<f64>,
    /// general rows on the movable variables, scaled: g̃ₖⱼ = gₖ,idx[j] X / S, rhs ĝₖ / S
    g: Vec<Vec<f64>>,
    g_rhs: Vec<f64>,
    /// penalty rows scaled like the general rows: p̃ₖⱼ = pₖ,idx[j] X / S_p, π̃ₖ = πₖ / S_p, and weight
    /// w̃ = w S_p² / (max hᵢX²), so that ½ w̃ (p̃ᵀx̃ − π̃)² is the penalty over the objective's scale
    pen: Vec<Vec<f64>>,
    pen_rhs: Vec<f64>,
    pen_weight: f64,
    x_scale: f64,
    moment_scale: f64,
}

impl Scaled {
    fn new(qp: &BoxQp) -> Scaled {
        let idx: Vec<usize> = (0..qp.u.len()).filter(|&i| qp.u[i] > 0.0).collect();
        let x_scale = idx.iter().map(|&i| qp.u[i]).fold(0.0, f64::max);
        let mut moment_scale = idx.iter().map(|&i| norm3(qp.cols[i]) * x_scale).fold(0.0, f64::max);
        if moment_scale == 0.0 {
            moment_scale = norm3(qp.b).max(1.0);
        }
        let h_scale = idx.iter().map(|&i| qp.h[i] * x_scale * x_scale).fold(0.0, f64::max);
        let ax = x_scale / moment_scale;
        // one scale S for all general rows: the largest |gₖᵢ| X, else the largest |ĝₖ|, else 1
        let mut row_scale = qp.rows.iter().flat_map(|r| idx.iter().map(|&i| r[i].abs() * x_scale)).fold(0.0, f64::max);
        if row_scale == 0.0 {
            row_scale = qp.rows_rhs.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        }
        if row_scale == 0.0 {
            row_scale = 1.0;
        }
        let mut pen_scale = qp.penalty_rows.iter().flat_map(|r| idx.iter().map(|&i| r[i].abs() * x_scale)).fold(0.0, f64::max);
        if pen_scale == 0.0 {
            pen_scale = 1.0;
        }
        Scaled {
            pen: qp.penalty_rows.iter().map(|r| idx.iter().map(|&i| r[i] * x_scale / pen_scale).collect()).collect(),
            pen_rhs: qp.penalty_rhs.iter().map(|v| v / pen_scale).collect(),
            pen_weight: qp.penalty_weight * pen_scale * pen_scale / h_scale,
            g: qp.rows.iter().map(|r| idx.iter().map(|&i| r[i] * x_scale / row_scale).collect()).collect(),
            g_rhs: qp.rows_rhs.iter().map(|v| v / row_scale).collect(),
            a: idx.iter().map(|&i| qp.cols[i].map(|c| c * ax)).collect(),
            b: qp.b.map(|c| c / moment_scale),
            h: idx.iter().map(|&i| qp.h[i] * x_scale * x_scale / h_scale).collect(),
            t: idx.iter().map(|&i| qp.t[i] / x_scale).collect(),
            u: idx.iter().map(|&i| qp.u[i] / x_scale).collect(),
            idx,
            x_scale,
            moment_scale,
        }
    }

    fn m(&self) -> usize {
        self.idx.len()
    }

    /// Number of general rows.
    fn p(&self) -> usize {
        self.g.len()
    }

    /// ĝₖ − g̃ₖᵀx (≥ 0 when the row holds) and the size of the terms, |ĝₖ| + Σ |g̃ₖⱼ xⱼ|.
    fn row_slack(&self, k: usize, x: &[f64]) -> (f64, f64) {
        let mut slack = self.g_rhs[k];
        let mut scale = self.g_rhs[k].abs();
        for (gj, xj) in self.g[k].iter().zip(x) {
            slack -= gj * xj;
            scale += (gj * xj).abs();
        }
        (slack, scale)
    }

    /// Every general row holds to `rel_tol` of the size of its terms.
    fn rows_hold(&self, x: &[f64], rel_tol: f64) -> bool {
        (0..self.p()).all(|k| {
            let (slack, scale) = self.row_slack(k, x);
            slack >= -rel_tol * scale.max(1e-300)
        })
    }

    fn rows_from_x(&self, x: &[f64]) -> Vec<bool> {
        (0..self.p())
            .map(|k| {
                let (slack, scale) = self.row_slack(k, x);
                slack <= ACTIVE_REL_TOL * scale.max(1e-300)
            })
            .collect()
    }

    fn a_mat(&self) -> Mat<f64> {
        Mat::from_fn(3, self.m(), |k, j| self.a[j][k])
    }

    /// Full-length unscaled x from scaled movable values (fixed variables are 0), clamped to the bounds
    /// (x̃·X can exceed u in the last bit). Polished upper-bound variables get uᵢ exactly.
    fn unscale(&self, qp: &BoxQp, x_scaled: &[f64], polished_state: Option<&[BoundState]>) -> Vec<f64> {
        let mut x = vec![0.0; qp.u.len()];
        for (j, &i) in self.idx.iter().enumerate() {
            x[i] = match polished_state.map(|s| s[j]) {
                Some(BoundState::Upper) => qp.u[i],
                _ => (x_scaled[j] * self.x_scale).clamp(0.0, qp.u[i]),
            };
        }
        x
    }

    fn clip(&self, x: &mut [f64]) {
        for (xi, &ui) in x.iter_mut().zip(&self.u) {
            *xi = xi.clamp(0.0, ui);
        }
    }

    fn state_from_x(&self, x: &[f64]) -> Vec<BoundState> {
        x.iter()
            .zip(&self.u)
            .map(|(&xi, &ui)| {
                if xi <= ACTIVE_REL_TOL * ui {
                    BoundState::Lower
                } else if xi >= ui * (1.0 - ACTIVE_REL_TOL) {
                    BoundState::Upper
                } else {
                    BoundState::Free
                }
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// linear algebra on the free set

/// The constraint columns of an active set: cⱼ = [aⱼ; p_kⱼ for the penalty rows; g_kⱼ for the active
/// rows k] (3 + #penalty + #active entries), then one column [0; −eₖ; 0] per penalty row (its auxiliary
/// variable, module doc) when `with_aux`; and the matching right-hand side [b; πₖ; ĝₖ].
fn extended_cols(a: &[[f64; 3]], pen: &[Vec<f64>], g: &[Vec<f64>], row_active: &[bool], with_aux: bool) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = (0..a.len())
        .map(|j| {
            let mut c = a[j].to_vec();
            c.extend(pen.iter().map(|p| p[j]));
            c.extend((0..g.len()).filter(|&k| row_active[k]).map(|k| g[k][j]));
            c
        })
        .collect();
    if with_aux {
        let dim = 3 + pen.len() + row_active.iter().filter(|&&r| r).count();
        for k in 0..pen.len() {
            let mut c = vec![0.0; dim];
            c[3 + k] = -1.0;
            cols.push(c);
        }
    }
    cols
}

fn extended_rhs(b: [f64; 3], pen_rhs: &[f64], g_rhs: &[f64], row_active: &[bool]) -> Vec<f64> {
    let mut r = b.to_vec();
    r.extend_from_slice(pen_rhs);
    r.extend((0..g_rhs.len()).filter(|&k| row_active[k]).map(|k| g_rhs[k]));
    r
}

/// h, t, u and the state of the variables extended by the penalty's auxiliary variables (weight w, target
/// 0, unbounded, always free).
fn extended_vars(h: &[f64], t: &[f64], u: &[f64], state: &[BoundState], np: usize, w: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<BoundState>) {
    let ext = |v: &[f64], x: f64| v.iter().copied().chain(std::iter::repeat_n(x, np)).collect::<Vec<f64>>();
    let st = state.iter().copied().chain(std::iter::repeat_n(BoundState::Free, np)).collect();
    (ext(h, w), ext(t, 0.0), ext(u, f64::INFINITY), st)
}

fn dotv(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
fn axpyv(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// G⁺ for G = Σ_free cᵢcᵢᵀ/hᵢ, from the thin SVD of B = [cᵢ/√hᵢ]: G⁺ = Σₖ uₖuₖᵀ/σₖ² (σₖ > tol).
/// cᵢ are the extended constraint columns (moment rows, then the active general rows).
struct FreeSetGram {
    basis: Vec<Vec<f64>>,
    inv_sigma_sq: Vec<f64>,
    dim: usize,
}

impl FreeSetGram {
    fn new(cols: &[Vec<f64>], h: &[f64], free: impl Fn(usize) -> bool) -> Option<FreeSetGram> {
        let dim = cols.first().map_or(3, |c| c.len());
        let free_idx: Vec<usize> = (0..cols.len()).filter(|&i| free(i)).collect();
        let mut gram = FreeSetGram { basis: vec![], inv_sigma_sq: vec![], dim };
        if free_idx.is_empty() {
            return Some(gram);
        }
        let bmat = Mat::from_fn(dim, free_idx.len(), |k, j| {
            let i = free_idx[j];
            cols[i][k] / h[i].sqrt()
        });
        let svd = bmat.thin_svd().ok()?;
        let s = svd.S().column_vector();
        let u = svd.U();
        let s_max = if s.nrows() > 0 { s[0] } else { 0.0 };
        for k in 0..s.nrows() {
            if s[k] > RANK_REL_TOL * s_max && s[k] > 0.0 {
                gram.basis.push((0..dim).map(|l| u[(l, k)]).collect());
                gram.inv_sigma_sq.push(1.0 / (s[k] * s[k]));
            }
        }
        Some(gram)
    }

    fn apply_pinv(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim];
        for (uk, &w) in self.basis.iter().zip(&self.inv_sigma_sq) {
            axpyv(&mut out, w * dotv(uk, v), uk);
        }
        out
    }
}

/// η for a given active set: G η = rhs − Σ_upper cᵢuᵢ − Σ_free cᵢtᵢ (pseudo-inverse), with cᵢ the
/// extended columns and rhs the extended right-hand side. η = [λ; −ν], ν ≥ 0 the multipliers of the
/// active general rows.
fn multiplier_on_set(
    cols: &[Vec<f64>],
    rhs: &[f64],
    h: &[f64],
    t: &[f64],
    u: &[f64],
    state: &[BoundState],
) -> Option<(FreeSetGram, Vec<f64>)> {
    let gram = FreeSetGram::new(cols, h, |i| state[i] == BoundState::Free)?;
    let mut rhs = rhs.to_vec();
    for i in 0..cols.len() {
        match state[i] {
            BoundState::Upper => axpyv(&mut rhs, -u[i], &cols[i]),
            BoundState::Free => axpyv(&mut rhs, -t[i], &cols[i]),
            BoundState::Lower => {}
        }
    }
    let eta = gram.apply_pinv(&rhs);
    Some((gram, eta))
}

// ---------------------------------------------------------------------------------------------
// clarabel

/// How hard clarabel works: `Quick` is its default tolerances (1e-8) without iterative refinement of the
/// KKT solves, enough to identify the active set for the polish; `Tight` is `CLARABEL_TOL` with
/// refinement, accurate on its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Accuracy {
    Quick,
    Tight,
}

fn clarabel_settings(accuracy: Accuracy) -> DefaultSettings<f64> {
    let mut b = DefaultSettingsBuilder::default();
    b.verbose(false).max_iter(CLARABEL_MAX_ITER);
    match accuracy {
        // the polish recomputes the answer exactly: skip the KKT iterative refinement (~25 % of the time)
        Accuracy::Quick => b.iterative_refinement_enable(false),
        Accuracy::Tight => b.tol_gap_abs(CLARABEL_TOL).tol_gap_rel(CLARABEL_TOL).tol_feas(CLARABEL_TOL),
    };
    b.build().expect("clarabel settings are valid")
}

/// Upper triangle of a dense symmetric k×k matrix as CSC.
fn dense_sym_upper(k: usize, entry: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(k + 1);
    let mut rowval = Vec::with_capacity(k * (k + 1) / 2);
    let mut nzval = Vec::with_capacity(k * (k + 1) / 2);
    colptr.push(0);
    for j in 0..k {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(entry(i, j));
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(k, k, colptr, rowval, nzval)
}

struct ClarabelAnswer {
    x: Vec<f64>,
    /// clarabel's slacks s and duals z of all rows, in row order
    s: Vec<f64>,
    z: Vec<f64>,
    status: SolverStatus,
    iterations: u32,
}

fn run_clarabel(
    p: &CscMatrix<f64>,
    c: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    accuracy: Accuracy,
) -> Result<ClarabelAnswer, String> {
    let mut solver = DefaultSolver::new(p, c, a, b, cones, clarabel_settings(accuracy))
        .map_err(|e| format!("clarabel setup failed: {e}"))?;
    solver.solve();
    Ok(ClarabelAnswer {
        x: solver.solution.x.clone(),
        s: solver.solution.s.clone(),
        z: solver.solution.z.clone(),
        status: solver.solution.status,
        iterations: solver.solution.iterations,
    })
}

fn status_is_solved(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}
fn status_is_primal_infeasible(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible)
}

// ---------------------------------------------------------------------------------------------
// the solve

/// Rank-revealing SVD of the scaled A.
struct RangeBasis {
    rank: usize,
    /// Uᵣ, columns of U for σ > tol
    u_r: Vec<[f64; 3]>,
    /// full V (m×m), for the null space
    v: Mat<f64>,
}

fn range_basis(s: &Scaled) -> Result<RangeBasis, String> {
    let m = s.m();
    let svd = s.a_mat().svd().map_err(|e| format!("SVD of the moment-arm matrix failed: {e:?}"))?;
    let sv = svd.S().column_vector();
    let s_max = if sv.nrows() > 0 { sv[0] } else { 0.0 };
    let rank = (0..sv.nrows()).filter(|&k| sv[k] > 0.0 && sv[k] > RANK_REL_TOL * s_max).count();
    let u = svd.U();
    let u_r = (0..rank).map(|k| [u[(0, k)], u[(1, k)], u[(2, k)]]).collect();
    let v = svd.V().to_owned();
    debug_assert_eq!(v.nrows(), m);
    Ok(RangeBasis { rank, u_r, v })
}

/// Bound-free optimum x₀ = t + H⁻¹Aᵀλ₀ with λ₀ from (Uᵣᵀ G Uᵣ) y = Uᵣᵀ(b − A t), λ₀ = Uᵣ y.
fn bound_free_optimum(s: &Scaled, basis: &RangeBasis) -> Result<Vec<f64>, String> {
    let r = basis.rank;
    let m = s.m();
    let mut rhs = s.b;
    for j in 0..m {
        axpy3(&mut rhs, -s.t[j], s.a[j]);
    }
    // projected columns cⱼ = Uᵣᵀ aⱼ (r entries)
    let proj: Vec<[f64; 3]> = (0..m)
        .map(|j| {
            let mut c = [0.0; 3];
            for k in 0..r {
                c[k] = dot3(basis.u_r[k], s.a[j]);
            }
            c
        })
        .collect();
    let mut g = [[0.0f64; 3]; 3];
    for j in 0..m {
        for k in 0..r {
            for l in 0..r {
                g[k][l] += proj[j][k] * proj[j][l] / s.h[j];
            }
        }
    }
    let mut y = [0.0; 3];
    for k in 0..r {
        y[k] = dot3(basis.u_r[k], rhs);
    }
    cholesky_solve_in_place(&mut g, &mut y, r)
        .ok_or_else(|| "weighted moment-arm matrix R E⁻¹ Rᵀ is not positive definite".to_string())?;
    let mut lambda = [0.0; 3];
    for k in 0..r {
        axpy3(&mut lambda, y[k], basis.u_r[k]);
    }
    Ok((0..m).map(|j| s.t[j] + dot3(s.a[j], lambda) / s.h[j]).collect())
}

/// Solves g y = rhs for the leading r×r block of a symmetric positive definite g (r ≤ 3).
fn cholesky_solve_in_place(g: &mut [[f64; 3]; 3], y: &mut [f64; 3], r: usize) -> Option<()> {
    // g = L Lᵀ, L stored in the lower triangle of g
    for j in 0..r {
        let mut d = g[j][j];
        for k in 0..j {
            d -= g[j][k] * g[j][k];
        }
        if !(d > 0.0) {
            return None;
        }
        let ljj = d.sqrt();
        g[j][j] = ljj;
        for i in j + 1..r {
            let mut v = g[i][j];
            for k in 0..j {
                v -= g[i][k] * g[j][k];
            }
            g[i][j] = v / ljj;
        }
    }
    for i in 0..r {
        let mut v = y[i];
        for k in 0..i {
            v -= g[i][k] * y[k];
        }
        y[i] = v / g[i][i];
    }
    for i in (0..r).rev() {
        let mut v = y[i];
        for k in i + 1..r {
            v -= g[k][i] * y[k];
        }
        y[i] = v / g[i][i];
    }
    Some(())
}

fn within_bounds(x: &[f64], u: &[f64]) -> bool {
    x.iter().zip(u).all(|(&xi, &ui)| xi >= 0.0 && xi <= ui)
}

/// Null-space QP in μ; returns the scaled x = x₀ + Nμ.
fn solve_null_space_qp(
    s: &Scaled,
    basis: &RangeBasis,
    x0: &[f64],
    accuracy: Accuracy,
) -> Result<ClarabelAnswer, String> {
    let m = s.m();
    let r = basis.rank;
    let k = m - r;
    let n_col = |l: usize, j: usize| basis.v[(l, r + j)];
    let p = dense_sym_upper(k, |i, j| (0..m).map(|l| n_col(l, i) * s.h[l] * n_col(l, j)).sum());
    let c: Vec<f64> =
        (0..k).map(|j| (0..m).map(|l| (x0[l] - s.t[l]) * s.h[l] * n_col(l, j)).sum()).collect();
    // rows 0..m: −N μ ≤ x₀ ; rows m..2m: N μ ≤ u − x₀ ; rows 2m..2m+p: (G̃N) μ ≤ ĝ − G̃x₀
    let np = s.p();
    let mut colptr = vec![0];
    let mut rowval = Vec::with_capacity((2 * m + np) * k);
    let mut nzval = Vec::with_capacity((2 * m + np) * k);
    for j in 0..k {
        for l in 0..m {
            rowval.push(l);
            nzval.push(-n_col(l, j));
        }
        for l in 0..m {
            rowval.push(m + l);
            nzval.push(n_col(l, j));
        }
        for (q, gq) in s.g.iter().enumerate() {
            rowval.push(2 * m + q);
            nzval.push((0..m).map(|l| gq[l] * n_col(l, j)).sum());
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(2 * m + np, k, colptr, rowval, nzval);
    let b: Vec<f64> = x0
        .iter()
        .copied()
        .chain((0..m).map(|l| s.u[l] - x0[l]))
        .chain((0..np).map(|q| s.row_slack(q, x0).0))
        .collect();
    let mut ans = run_clarabel(&p, &c, &a, &b, &[SupportedConeT::NonnegativeConeT(2 * m + np)], accuracy)?;
    let mu = std::mem::take(&mut ans.x);
    ans.x = (0..m).map(|l| x0[l] + (0..k).map(|j| n_col(l, j) * mu[j]).sum::<f64>()).collect();
    Ok(ans)
}

/// Direct QP in x with the equality as a ZeroCone.
fn solve_direct_qp(s: &Scaled, basis: &RangeBasis, accuracy: Accuracy) -> Result<ClarabelAnswer, String> {
    let m = s.m();
    let r = basis.rank;
    // equality rows: A itself when r = 3, else its projection Uᵣᵀ A on the range
    let eq_row = |k: usize, j: usize| -> f64 {
        if r == 3 {
            s.a[j][k]
        } else {
            dot3(basis.u_r[k], s.a[j])
        }
    };
    let eq_rhs: Vec<f64> =
        (0..r).map(|k| if r == 3 { s.b[k] } else { dot3(basis.u_r[k], s.b) }).collect();
    // P = diag(h̃) + w̃ P̃ᵀP̃, c = −h̃∘t̃ − w̃ P̃ᵀπ̃ (the penalty rows, module doc)
    let p = if s.pen.is_empty() {
        CscMatrix::new(m, m, (0..=m).collect(), (0..m).collect(), s.h.clone())
    } else {
        dense_sym_upper(m, |i, j| {
            let diag = if i == j { s.h[i] } else { 0.0 };
            diag + s.pen_weight * s.pen.iter().map(|pk| pk[i] * pk[j]).sum::<f64>()
        })
    };
    let c: Vec<f64> = (0..m)
        .map(|j| -s.h[j] * s.t[j] - s.pen_weight * s.pen.iter().zip(&s.pen_rhs).map(|(pk, r)| pk[j] * r).sum::<f64>())
        .collect();
    let np = s.p();
    let mut colptr = vec![0];
    let mut rowval = Vec::with_capacity((r + 2 + np) * m);
    let mut nzval = Vec::with_capacity((r + 2 + np) * m);
    for j in 0..m {
        for k in 0..r {
            rowval.push(k);
            nzval.push(eq_row(k, j));
        }
        rowval.push(r + j); // x ≤ u
        nzval.push(1.0);
        rowval.push(r + m + j); // −x ≤ 0
        nzval.push(-1.0);
        for (q, gq) in s.g.iter().enumerate() {
            rowval.push(r + 2 * m + q); // G̃ x ≤ ĝ
            nzval.push(gq[j]);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(r + 2 * m + np, m, colptr, rowval, nzval);
    let b: Vec<f64> = eq_rhs
        .into_iter()
        .chain(s.u.iter().copied())
        .chain(std::iter::repeat_n(0.0, m))
        .chain(s.g_rhs.iter().copied())
        .collect();
    let mut cones = Vec::with_capacity(2);
    if r > 0 {
        cones.push(SupportedConeT::ZeroConeT(r));
    }
    cones.push(SupportedConeT::NonnegativeConeT(2 * m + np));
    run_clarabel(&p, &c, &a, &b, &cones, accuracy)
}

/// Active set read from the interior-point slacks and duals of the bound rows (the rule of OSQP's
/// polish): a bound is active when its multiplier exceeds its slack. `lower_rows`/`upper_rows` give the
/// row of each variable's lower and upper bound.
fn state_from_duals(ans: &ClarabelAnswer, lower_rows: impl Fn(usize) -> usize, upper_rows: impl Fn(usize) -> usize, m: usize) -> Vec<BoundState> {
    (0..m)
        .map(|j| {
            let (lo, up) = (lower_rows(j), upper_rows(j));
            let lower_margin = ans.z[lo] - ans.s[lo];
            let upper_margin = ans.z[up] - ans.s[up];
            if lower_margin > 0.0 && lower_margin >= upper_margin {
                BoundState::Lower
            } else if upper_margin > 0.0 {
                BoundState::Upper
            } else {
                BoundState::Free
            }
        })
        .collect()
}

/// A starting active set of the polish: bounds, and which general rows hold with equality.
type Start = (Vec<BoundState>, Vec<bool>);

/// Semi-smooth active-set iteration (see the module doc), tried from each starting set in turn.
/// Returns the exact KKT point, or None when no start converges.
fn polish(s: &Scaled, starts: &[Start]) -> Option<(Vec<f64>, Vec<BoundState>, Vec<bool>)> {
    starts.iter().find_map(|(st, rows)| polish_from(s, st.clone(), rows.clone()))
}

fn polish_from(
    s: &Scaled,
    mut state: Vec<BoundState>,
    mut row_active: Vec<bool>,
) -> Option<(Vec<f64>, Vec<BoundState>, Vec<bool>)> {
    let m = s.m();
    let np = s.p();
    for _ in 0..POLISH_MAX_ITER {
        let npen = s.pen.len();
        let cols = extended_cols(&s.a, &s.pen, &s.g, &row_active, true);
        let rhs = extended_rhs(s.b, &s.pen_rhs, &s.g_rhs, &row_active);
        let (h, t, u, st) = extended_vars(&s.h, &s.t, &s.u, &state, npen, s.pen_weight);
        let (_, eta) = multiplier_on_set(&cols, &rhs, &h, &t, &u, &st)?;
        let y: Vec<f64> = (0..m).map(|j| s.t[j] + dotv(&cols[j], &eta) / s.h[j]).collect();
        // x of the current set (before any change), for the row checks
        let x: Vec<f64> = (0..m)
            .map(|j| match state[j] {
                BoundState::Free => y[j].clamp(0.0, s.u[j]),
                BoundState::Lower => 0.0,
                BoundState::Upper => s.u[j],
            })
            .collect();
        let mut changed = false;
        for j in 0..m {
            let (yj, uj) = (y[j], s.u[j]);
            let eps = POLISH_BOUND_TOL * uj;
            let classify = || {
                if yj < 0.0 {
                    BoundState::Lower
                } else if yj > uj {
                    BoundState::Upper
                } else {
                    BoundState::Free
                }
            };
            // unchanged states are exactly the KKT conditions: free within bounds, lower with
            // multiplier −hᵢyᵢ ≥ 0, upper with multiplier hᵢ(yᵢ − uᵢ) ≥ 0 (to the tolerance)
            let new = match state[j] {
                BoundState::Free if yj < -eps || yj > uj + eps => classify(),
                BoundState::Lower if yj > eps => classify(),
                BoundState::Upper if yj < uj - eps => classify(),
                keep => keep,
            };
            if new != state[j] {
                state[j] = new;
                changed = true;
            }
        }
        // general rows: an active row keeps a multiplier ν = −η ≥ 0; an inactive one must hold
        let eta_scale = eta.iter().fold(1.0f64, |a, &v| a.max(v.abs()));
        let mut pos = 3 + npen;
        for k in 0..np {
            if row_active[k] {
                if eta[pos] > POLISH_BOUND_TOL * eta_scale {
                    row_active[k] = false;
                    changed = true;
                }
                pos += 1;
            } else {
                let (slack, scale) = s.row_slack(k, &x);
                if slack < -POLISH_BOUND_TOL * scale.max(1.0) {
                    row_active[k] = true;
                    changed = true;
                }
            }
        }
        if !changed {
            return if equilibrium_holds(&s.a, &x, s.b, 1e-9) && s.rows_hold(&x, 1e-9) {
                Some((x, state, row_active))
            } else {
                None
            };
        }
    }
    None
}

/// min |Ã x̃ − b̃| s.t. 0 ≤ x̃ ≤ ũ (and G̃ x̃ ≤ ĝ when `with_rows`), as the second-order-cone programme
/// min τ s.t. |Ã x̃ − b̃| ≤ τ. Returns the residual Ã x̃ − b̃ (scaled), or None when no x̃ satisfies the
/// constraints at all (only possible with the rows).
fn closest_approach(s: &Scaled, with_rows: bool) -> Result<Option<[f64; 3]>, String> {
    let m = s.m();
    let np = if with_rows { s.p() } else { 0 };
    if m == 0 {
        return Ok(Some(s.b.map(|c| -c)));
    }
    // variables (x̃, τ); rows: [x̃ ≤ ũ] (m), [−x̃ ≤ 0] (m), [G̃ x̃ ≤ ĝ] (np), then (τ, b̃ − Ãx̃) ∈ SOC(4)
    let soc = 2 * m + np;
    let mut colptr = vec![0];
    let mut rowval = Vec::with_capacity((5 + np) * m + 1);
    let mut nzval = Vec::with_capacity((5 + np) * m + 1);
    for j in 0..m {
        rowval.extend([j, m + j]);
        nzval.extend([1.0, -1.0]);
        for q in 0..np {
            rowval.push(2 * m + q);
            nzval.push(s.g[q][j]);
        }
        rowval.extend([soc + 1, soc + 2, soc + 3]);
        nzval.extend([s.a[j][0], s.a[j][1], s.a[j][2]]);
        colptr.push(rowval.len());
    }
    rowval.push(soc);
    nzval.push(-1.0);
    colptr.push(rowval.len());
    let a = CscMatrix::new(soc + 4, m + 1, colptr, rowval, nzval);
    let b: Vec<f64> = s
        .u
        .iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, m))
        .chain(s.g_rhs[..np].iter().copied())
        .chain(std::iter::once(0.0))
        .chain(s.b)
        .collect();
    let p = CscMatrix::new(m + 1, m + 1, vec![0; m + 2], vec![], vec![]);
    let mut c = vec![0.0; m + 1];
    c[m] = 1.0;
    let cones = [SupportedConeT::NonnegativeConeT(soc), SupportedConeT::SecondOrderConeT(4)];
    let mut ans = run_clarabel(&p, &c, &a, &b, &cones, Accuracy::Tight)?;
    if with_rows && status_is_primal_infeasible(ans.status) {
        return Ok(None);
    }
    if !status_is_solved(ans.status) {
        return Err(format!("closest-approach problem ended with status {:?}", ans.status));
    }
    ans.x.truncate(m);
    s.clip(&mut ans.x);
    Ok(Some(residual_and_scale(&s.a, &ans.x, s.b).0))
}

/// Closest approach to equilibrium within the constraints (see [`closest_approach`]). Decides between
/// "infeasible" and "solver trouble", and, with general rows, whether the rows or the bounds are to blame.
fn diagnose(s: &Scaled, solver_message: String) -> QpFailure {
    // a feasible problem has a zero residual here (to the interior-point accuracy)
    let negligible = |r: &[f64; 3]| norm3(*r) <= EQUILIBRIUM_REL_TOL * norm3(s.b).max(f64::MIN_POSITIVE);
    let unscale = |r: [f64; 3]| r.map(|c| c * s.moment_scale);
    let with_rows = match closest_approach(s, true) {
        Ok(r) => r,
        Err(e) => return QpFailure::Solver(format!("{solver_message}; diagnosis failed: {e}")),
    };
    match with_rows {
        Some(r) if negligible(&r) => QpFailure::Solver(format!(
            "{solver_message} (yet the problem is feasible: the muscles can balance the moment)"
        )),
        Some(r) if s.p() == 0 => QpFailure::Infeasible { unbalanced: unscale(r), by_rows: false },
        _ => match closest_approach(s, false) {
            Ok(Some(r0)) => {
                let by_rows = negligible(&r0);
                QpFailure::Infeasible { unbalanced: unscale(with_rows.unwrap_or(r0)), by_rows }
            }
            Ok(None) => unreachable!("the bounds alone always admit x = 0"),
            Err(e) => QpFailure::Solver(format!("{solver_message}; diagnosis failed: {e}")),
        },
    }
}

/// Solves the BoxQp with the chosen method. Fixed variables (uᵢ = 0) come back as 0 / Lower.
pub(crate) fn solve(qp: &BoxQp, method: QpAlgorithm, opts: &SolveOptions) -> Result<QpOutcome, QpFailure> {
    let n = qp.u.len();
    let s = Scaled::new(qp);
    let m = s.m();
    let full_state = |state_m: &[BoundState]| -> Vec<BoundState> {
        let mut st = vec![BoundState::Lower; n];
        for (j, &i) in s.idx.iter().enumerate() {
            st[i] = state_m[j];
        }
        st
    };

    if m == 0 {
        // nothing can move: feasible only if there is nothing to balance and x = 0 satisfies the rows
        let rows_hold = qp.rows_rhs.iter().all(|&g| g >= 0.0);
        if norm3(qp.b) == 0.0 && rows_hold {
            return Ok(QpOutcome {
                x: vec![0.0; n],
                state: vec![BoundState::Lower; n],
                row_active: qp.rows_rhs.iter().map(|&g| g == 0.0).collect(),
                iterations: 0,
                solves: 0,
                status: None,
                polished: true,
                rank: 0,
            });
        }
        return Err(QpFailure::Infeasible { unbalanced: qp.b.map(|c| -c), by_rows: norm3(qp.b) == 0.0 });
    }

    if method == QpAlgorithm::NullSpace && !s.pen.is_empty() {
        return Err(QpFailure::Solver(
            "the null-space algorithm cannot carry a penalty on the joint force (use the direct algorithm)".into(),
        ));
    }
    let basis = range_basis(&s).map_err(QpFailure::Solver)?;
    let rank = basis.rank;

    let mut iterations = 0;
    let mut solves = 0;
    let mut status = None;
    let mut x_scaled: Vec<f64>;
    let mut state_m: Option<Vec<BoundState>> = None;
    let mut rows_m: Option<Vec<bool>> = None;
    let np = s.p();

    let x0 = if method == QpAlgorithm::NullSpace {
        Some(bound_free_optimum(&s, &basis).map_err(QpFailure::Solver)?)
    } else {
        None
    };
    match x0 {
        Some(x0) if (within_bounds(&x0, &s.u) && s.rows_hold(&x0, 0.0)) || rank == m => {
            // bound-free optimum within bounds and rows (or the equality leaves no freedom): no QP
            x_scaled = x0;
            if within_bounds(&x_scaled, &s.u) && s.rows_hold(&x_scaled, 0.0) {
                state_m = Some(vec![BoundState::Free; m]);
                rows_m = Some(vec![false; np]);
            } else {
                return Err(diagnose(
                    &s,
                    "the moment equation has a unique solution and it breaks the bounds or the rows".into(),
                ));
            }
        }
        _ => {
            // With the polish: a quick interior point first; only if its active set does not polish
            // to a KKT point, a tight one. Without the polish: the tight one alone.
            let attempts: &[Accuracy] =
                if opts.polish { &[Accuracy::Quick, Accuracy::Tight] } else { &[Accuracy::Tight] };
            x_scaled = Vec::new();
            for (k, &accuracy) in attempts.iter().enumerate() {
                let last = k + 1 == attempts.len();
                let ans = match method {
                    QpAlgorithm::NullSpace => solve_null_space_qp(&s, &basis, x0.as_deref().unwrap(), accuracy),
                    QpAlgorithm::Direct => solve_direct_qp(&s, &basis, accuracy),
                }
                .map_err(QpFailure::Solver)?;
                // rows of the bounds: null space [lower 0..m, upper m..2m, general 2m..];
                // direct [eq 0..r, upper, lower, general]
                let (dual_state, general_base) = match method {
                    QpAlgorithm::NullSpace => (state_from_duals(&ans, |j| j, |j| m + j, m), 2 * m),
                    QpAlgorithm::Direct => (state_from_duals(&ans, |j| rank + m + j, |j| rank + j, m), rank + 2 * m),
                };
                let dual_rows: Vec<bool> =
                    (0..np).map(|q| ans.z[general_base + q] > ans.s[general_base + q]).collect();
                iterations += ans.iterations;
                solves += 1;
                status = Some(format!("{:?}", ans.status));
                if status_is_primal_infeasible(ans.status) {
                    match diagnose(&s, format!("clarabel reported {:?}", ans.status)) {
                        // a quick solve that wrongly claims infeasibility gets the tight one
                        QpFailure::Solver(_) if !last => continue,
                        failure => return Err(failure),
                    }
                }
                x_scaled = ans.x;
                s.clip(&mut x_scaled);
                if opts.polish {
                    let starts = [(dual_state, dual_rows), (s.state_from_x(&x_scaled), s.rows_from_x(&x_scaled))];
                    if let Some((xp, st, rows)) = polish(&s, &starts) {
                        x_scaled = xp;
                        state_m = Some(st);
                        rows_m = Some(rows);
                        break;
                    }
                }
                // an unconverged interior point is accepted only when the polish certified its KKT point
                if last && !status_is_solved(ans.status) {
                    return Err(diagnose(&s, format!("clarabel stopped with status {:?}", ans.status)));
                }
            }
        }
    }

    if !s.rows_hold(&x_scaled, EQUILIBRIUM_REL_TOL) {
        return Err(diagnose(&s, "the QP answer breaks the general inequality rows".into()));
    }
    if !equilibrium_holds(&s.a, &x_scaled, s.b, EQUILIBRIUM_REL_TOL) {
        let (r, _) = residual_and_scale(&s.a, &x_scaled, s.b);
        return Err(diagnose(
            &s,
            format!(
                "the QP answer breaks equilibrium (residual {:.3e} N·mm)",
                norm3(r) * s.moment_scale
            ),
        ));
    }
    let polished = state_m.is_some();
    let x = s.unscale(qp, &x_scaled, state_m.as_deref());
    let state_m = state_m.unwrap_or_else(|| s.state_from_x(&x_scaled));
    let row_active = rows_m.unwrap_or_else(|| s.rows_from_x(&x_scaled));
    Ok(QpOutcome {
        x,
        state: full_state(&state_m),
        row_active,
        iterations,
        solves,
        status,
        polished,
        rank,
    })
}

/// Directional derivative of the optimal x with the active set (`state`, and the general rows
/// `row_active`) held fixed (module doc). Active rows are held as equalities: their columns extend the
/// moment columns, cᵢ = [aᵢ; gₖᵢ], their right-hand sides extend b.
pub(crate) fn sensitivity(
    qp: &BoxQp,
    state: &[BoundState],
    row_active: &[bool],
    d: &BoxQpDirection,
) -> Result<Vec<f64>, String> {
    let n = qp.u.len();
    let npen = qp.penalty_rows.len();
    let cols = extended_cols(&qp.cols, &qp.penalty_rows, &qp.rows, row_active, true);
    let d_cols = extended_cols(&d.d_cols, &d.d_penalty_rows, &d.d_rows, row_active, true)
        .into_iter()
        .enumerate()
        .map(|(i, c)| if i < n { c } else { vec![0.0; c.len()] }) // the auxiliary columns are constant
        .collect::<Vec<_>>();
    let rhs = extended_rhs(qp.b, &qp.penalty_rhs, &qp.rows_rhs, row_active);
    let (h, t, u, state) = extended_vars(&qp.h, &qp.t, &qp.u, state, npen, qp.penalty_weight);
    let zeros = vec![0.0; npen];
    let d_h: Vec<f64> = d.d_h.iter().chain(&zeros).copied().collect();
    let d_t: Vec<f64> = d.d_t.iter().chain(&zeros).copied().collect();
    let d_u: Vec<f64> = d.d_u.iter().chain(&zeros).copied().collect();
    let (gram, lambda) = multiplier_on_set(&cols, &rhs, &h, &t, &u, &state)
        .ok_or_else(|| "SVD of the free-set constraint matrix failed".to_string())?;
    let mut v = extended_rhs(d.d_b, &d.d_penalty_rhs, &d.d_rows_rhs, row_active); // d(rhs) − dG λ
    for i in 0..n + npen {
        match state[i] {
            BoundState::Upper => {
                axpyv(&mut v, -u[i], &d_cols[i]);
                axpyv(&mut v, -d_u[i], &cols[i]);
            }
            BoundState::Free => {
                axpyv(&mut v, -t[i], &d_cols[i]);
                axpyv(&mut v, -d_t[i], &cols[i]);
                let a_l = dotv(&cols[i], &lambda);
                let da_l = dotv(&d_cols[i], &lambda);
                axpyv(&mut v, -a_l / h[i], &d_cols[i]);
                axpyv(&mut v, -da_l / h[i], &cols[i]);
                axpyv(&mut v, a_l * d_h[i] / (h[i] * h[i]), &cols[i]);
            }
            BoundState::Lower => {}
        }
    }
    let d_lambda = gram.apply_pinv(&v);
    Ok((0..n)
        .map(|i| match state[i] {
            BoundState::Free => {
                let a_l = dotv(&cols[i], &lambda);
                d_t[i] + (dotv(&d_cols[i], &lambda) + dotv(&cols[i], &d_lambda)) / h[i] - a_l * d_h[i] / (h[i] * h[i])
            }
            BoundState::Upper => d.d_u[i],
            BoundState::Lower => 0.0,
        })
        .collect())
}
