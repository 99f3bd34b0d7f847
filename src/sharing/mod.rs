//! Force sharing: which muscle forces hold the arm at one pose. Sees only matrices and bounds (moment
//! arms, PCSA, force limits, target activations), never geometry.
//!
//! At one pose, with n muscle units, R the 3×n matrix of moment arms rᵢ (mm) about the head centre and
//! q the moment of the external loads about the same point (N·mm), every method here returns forces f
//! (N) that satisfy moment equilibrium and the bounds:
//!
//! ```text
//!     R f + q = 0,     0 ≤ fᵢ ≤ f_max,i
//! ```
//!
//! The moment equation has more unknowns than equations (n > 3); a criterion closes it.
//!
//! **Stress criterion** ([`share_stress`], docs/MODEL.md §7), the reference EPFL method:
//!
//! ```text
//!     minimise Σᵢ (fᵢ / PCSAᵢ)²   s.t.   R f = −q,   0 ≤ f ≤ f_max
//! ```
//!
//! solved either in the null space of R around the weighted pseudo-inverse solution
//! f₀ = E⁻¹Rᵀ(R E⁻¹ Rᵀ)⁻¹(−q), E = diag(1/PCSA²) ([`QpAlgorithm::NullSpace`], default), or as one QP
//! in f ([`QpAlgorithm::Direct`]). The QP forms are written out in `qp.rs`.
//!
//! **EMG criterion** ([`share_emg`]). With Fᵢ the force at full activation (N, Fᵢ = k f_l(lᵢ) PCSAᵢ,
//! computed by the caller) and ā the measured activations (some muscles only), find activations a:
//!
//! ```text
//!     minimise    Σ_tracked (aᵢ − āᵢ)²  +  Σ_untracked w (Fᵢ aᵢ / PCSAᵢ)²
//!     subject to  R (F∘a) + q = 0,   0 ≤ a ≤ 1
//! ```
//!
//! The muscles without EMG are treated as the scenario chooses ([`UntrackedTreatment`]):
//! - `StressCriterion` (default): the stress criterion with weight w = 1/σ_ref² (MPa⁻²), σ_ref a reference
//!   stress, default [`DEFAULT_REFERENCE_STRESS_MPA`] = 0.33 MPa, the specific tension k of the EPFL model.
//!   With σ_ref = k the term is (aᵢ f_l(lᵢ))², i.e. aᵢ² at optimal length: dimensionless and on the same
//!   scale as the tracking term, so neither group dominates by its units. A smaller σ_ref penalises the
//!   untracked muscles more (they take less of the load). With no EMG at all the criterion is exactly the
//!   stress criterion with f_max = F (a test).
//! - `Excluded`: aᵢ = 0, the unit carries no force.
//!
//! Outputs say which muscles were EMG-driven ([`SharingSolution::emg_driven`]).
//!
//! **Stability** (optional, both criteria), the choice of [`StabilityLimit`], on the joint force
//! F = Σ fᵢdᵢ + F_other (what the humerus pushes onto the glenoid, n its outward normal):
//! - hard limits, `stability` of [`SharingProblem`] and [`EmgProblem`] ([`StabilityCone`], module
//!   `stability`): F inside a convex polygonal cone around −n, linear rows wₖ·F ≤ 0 of the QP. The cone
//!   is either circular with a chosen half-angle β (−n·F ≥ |(I − nnᵀ)F| / tan β on K inscribed facets) or
//!   the implant's own limit, the cone of articular normals inside the elliptical rim
//!   ([`ImplantRim`]: angle θ_rim(φ) = asin(r(φ)/R) from −n along azimuth φ). Infeasibility caused by
//!   the rows rather than the bounds is reported as such; the sensitivities hold active facets fixed
//!   like active bounds and take the derivatives of dᵢ and F_other.
//! - soft, `shear_penalty` ([`ShearPenalty`]): + (|P F| / A_s)² in the stress cost (divided by σ_ref²
//!   in the EMG cost), P = I − nnᵀ; it changes the Hessian, so it needs [`QpAlgorithm::Direct`].
//!
//! [`SharingSolution::stability_active`] says whether a hard row holds with equality.
//!
//! **Lower bounds** (co-contraction assumptions, model parameters): a minimum activation a_min,i per
//! unit (`min_activation`) and, for the EMG criterion, EMG as bounds λ_l āᵢ ≤ aᵢ ≤ λ_u āᵢ
//! (`target_bounds_factor`). With lᵢ the lower bound (stress: lᵢ = a_min,i f_max,i, in N; EMG:
//! lᵢ = max(a_min,i, λ_l āᵢ), an activation) they enter the QP exactly as a shift of the box:
//!
//! ```text
//!     x = l + g,   0 ≤ g ≤ u − l,   ½ hᵢ (gᵢ − (tᵢ − lᵢ))²,   A g = b − A l,   G g ≤ ĝ − G l
//! ```
//!
//! so the same box-QP core solves it. In the sensitivities the shifted data move with l as well
//! (d t' = dt − dl, d b' = db − Σ(daᵢlᵢ + aᵢdlᵢ), ...) and dx = dl + dg; for the stress criterion
//! dlᵢ = a_min,i df_max,i (f_max depends on the head position through force–length), for the EMG
//! criterion the activation bounds are constant (the forces Fᵢaᵢ still move with Fᵢ).
//!
//! **Infeasible poses.** When no forces within the bounds balance q, the methods return
//! [`SharingError::Infeasible`] with the unbalanced moment (the closest approach within the bounds); they never
//! return forces that break equilibrium. Every returned solution is checked: |R f + q| ≤ 1e-7 (|q| + Σ|rᵢ|fᵢ)
//! and the bounds hold exactly.
//!
//! **Tangent.** [`stress_sensitivity`] and [`emg_sensitivity`] give the directional derivative of the
//! optimal forces with respect to the problem data, with the active set (which bounds are hit) held fixed,
//! from the KKT conditions on the free set. The pose solver calls them with the derivatives of R and q
//! along each head translation.
//!
//! Submodules: [`spline`] (natural cubic splines of activation vs elevation), [`settings`] (what a study's
//! sharing is: methods, algorithm, EMG treatment, stability choice), `stability` (the hard limits' facets,
//! the implant rim, the shear penalty's rows), `qp` (the solver). EMG CSV files are read by `input::emg_table`.

mod qp;
pub mod settings;
pub mod spline;
mod stability;
#[cfg(test)]
mod tests;

pub use stability::{
    ConeShape, HertzPatch, ImplantRim, ShearPenalty, StabilityCone, StabilityLimit, DEFAULT_CONE_FACETS, DEFAULT_SHEAR_AREA_MM2, SOFT_ACTIVE_REL_CHANGE,
};

use qp::{BoundState, BoxQp, BoxQpDirection, QpFailure, QpOutcome, SolveOptions, EQUILIBRIUM_REL_TOL};

/// Reference stress σ_ref (MPa) of the default treatment of muscles without EMG: the specific tension of
/// the EPFL model, 33 N/cm² (Fmax/PCSA of every muscle in its data set, see
/// `reference/pcsa_fmax_summary.csv`).
pub const DEFAULT_REFERENCE_STRESS_MPA: f64 = 0.33;

/// The stress-criterion problem at one pose.
#[derive(Clone, Copy, Debug)]
pub struct SharingProblem<'a> {
    /// Moment arm rᵢ of each muscle unit about the head centre (mm): the moment of a unit force.
    pub moment_arms_mm: &'a [[f64; 3]],
    /// Moment q of the external loads about the head centre (N·mm), same frame as the moment arms.
    pub external_moment_nmm: [f64; 3],
    /// Physiological cross-sectional area of each unit (mm², > 0).
    pub pcsa_mm2: &'a [f64],
    /// Upper bound of each force (N, ≥ 0; 0 means the unit carries no force).
    pub max_force_n: &'a [f64],
    /// Optional glenohumeral stability constraint on the joint force ([`StabilityCone`]).
    pub stability: Option<StabilityCone<'a>>,
    /// Optional soft stability criterion: a penalty on the joint force's shear ([`ShearPenalty`]); needs
    /// [`QpAlgorithm::Direct`].
    pub shear_penalty: Option<ShearPenalty<'a>>,
    /// Minimum activation a_min,i ∈ [0, 1) of each unit, a co-contraction assumption: fᵢ ≥ a_min,i f_max,i
    /// (module doc, lower bounds). Empty: 0 for every unit.
    pub min_activation: &'a [f64],
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// How the QP is solved. Both give the same forces: on 300 random 10-unit problems they differ by at
/// most 5e-8 (relative) as clarabel leaves them at tight tolerances, and by ~1e-16 after the polish.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpAlgorithm {
    /// The reference EPFL method: weighted pseudo-inverse f₀, then a QP in the null space of R
    /// (skipped when f₀ already satisfies the bounds).
    #[default]
    NullSpace,
    /// One QP in the forces with the equality R f = −q as a zero cone.
    Direct,
}

/// How the EMG criterion treats muscle units that have no target activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UntrackedTreatment {
    /// Add w (Fᵢ aᵢ / PCSAᵢ)² = (σᵢ / σ_ref)² to the objective, w = 1/σ_ref² (MPa⁻²).
    StressCriterion { reference_stress_mpa: f64 },
    /// The unit is switched off: aᵢ = 0.
    Excluded,
}

impl Default for UntrackedTreatment {
    fn default() -> Self {
        UntrackedTreatment::StressCriterion { reference_stress_mpa: DEFAULT_REFERENCE_STRESS_MPA }
    }
}

/// The EMG-criterion problem at one pose.
#[derive(Clone, Copy, Debug)]
pub struct EmgProblem<'a> {
    /// Moment arm rᵢ of each muscle unit about the head centre (mm).
    pub moment_arms_mm: &'a [[f64; 3]],
    /// Moment q of the external loads about the head centre (N·mm).
    pub external_moment_nmm: [f64; 3],
    /// PCSA of each unit (mm², > 0); used by the stress treatment of untracked units.
    pub pcsa_mm2: &'a [f64],
    /// Fᵢ = k f_l(lᵢ) PCSAᵢ, the force at full activation (N, ≥ 0). fᵢ = Fᵢ aᵢ, so aᵢ ≤ 1 bounds the force.
    /// A unit with Fᵢ = 0 carries no force and is given aᵢ = 0, tracked or not.
    pub force_at_full_activation_n: &'a [f64],
    /// Target activation āᵢ ∈ [0, 1] of each unit, None for units without EMG.
    pub target_activation: &'a [Option<f64>],
    /// What happens to units without a target.
    pub untracked: UntrackedTreatment,
    /// Optional glenohumeral stability constraint on F = Σ Fᵢaᵢdᵢ + F_other ([`StabilityCone`]).
    pub stability: Option<StabilityCone<'a>>,
    /// Optional soft stability criterion ([`ShearPenalty`], weighted by 1/σ_ref² like the untracked units);
    /// needs [`QpAlgorithm::Direct`].
    pub shear_penalty: Option<ShearPenalty<'a>>,
    /// Minimum activation a_min,i ∈ [0, 1) of each unit (co-contraction assumption): aᵢ ≥ a_min,i. Empty:
    /// 0 for every unit. A unit that cannot carry force (Fᵢ = 0, or excluded) keeps aᵢ = 0.
    pub min_activation: &'a [f64],
    /// EMG as bounds: with [λ_l, λ_u], every tracked unit has λ_l āᵢ ≤ aᵢ ≤ λ_u āᵢ (within [0, 1] and
    /// above a_min,i). None: 0 ≤ aᵢ ≤ 1 only.
    pub target_bounds_factor: Option<[f64; 2]>,
}

/// Muscle forces at one pose and how they were found.
#[derive(Clone, Debug, PartialEq)]
pub struct SharingSolution {
    /// Force of each unit (N).
    pub forces_n: Vec<f64>,
    /// fᵢ / F_max,i (stress: F_max = `max_force_n`; EMG: the activations aᵢ). 0 for units with zero max force.
    pub activations: Vec<f64>,
    /// Unit at its lower bound (no force, or its minimum activation / EMG lower bound). Units with zero
    /// max force, or excluded, are reported here.
    pub active_lower: Vec<bool>,
    /// Unit at its upper bound (f = f_max, or a = 1).
    pub active_upper: Vec<bool>,
    /// Facet k of the stability cone holds with equality (empty without a cone).
    pub active_facets: Vec<bool>,
    /// Angle between the joint force F and −n (degrees), None without a cone.
    pub joint_force_angle_deg: Option<f64>,
    /// Unit driven by a measured target activation (always false for the stress criterion).
    pub emg_driven: Vec<bool>,
    /// Interior-point iterations of clarabel (0 when no QP was needed), summed over its solves.
    pub qp_iterations: u32,
    /// clarabel solves: 0 (the bound-free optimum was the answer), 1 (usual), 2 (its quick answer did not
    /// polish to a KKT point, so it was solved again at tight tolerances).
    pub qp_solves: u32,
    /// clarabel's final status ("Solved", "AlmostSolved", ...), None when no QP was needed because the
    /// bound-free optimum already satisfied the bounds.
    pub qp_status: Option<String>,
    /// The forces are the exact KKT point of their active set (to rounding): refined by the polish
    /// (module `qp`), or no QP was needed. False only when the polish failed and clarabel's tight
    /// interior-point answer was kept as it is.
    pub polished: bool,
    /// |R f + q| of the returned forces (N·mm).
    pub moment_residual_nmm: f64,
    /// Rank of the moment-arm matrix of the units that can carry force (3 unless they all lie in a plane
    /// or a line; then the moment must lie in their span).
    pub moment_arm_rank: usize,
}

impl SharingSolution {
    /// A hard stability row (a facet of the cone or of the implant's rim limit) holds with equality:
    /// the joint force sits on the limit, so the forces (and the head position they produce) are set by
    /// the limit, not by the criterion alone.
    pub fn stability_active(&self) -> bool {
        self.active_facets.iter().any(|&a| a)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SharingError {
    /// No forces within their bounds balance the external moment.
    #[error("force sharing infeasible: {message}")]
    Infeasible {
        message: String,
        /// R f + q at the forces (within bounds) that come closest to equilibrium (N·mm).
        unbalanced_moment_nmm: [f64; 3],
    },
    /// The QP solver failed on a problem that has a solution.
    #[error("force-sharing solver failed: {message}")]
    Solver { message: String },
    /// Inconsistent or non-physical input.
    #[error("bad force-sharing input: {message}")]
    BadInput { message: String },
}

fn bad(message: String) -> SharingError {
    SharingError::BadInput { message }
}

fn check_len(name: &str, len: usize, n: usize) -> Result<(), SharingError> {
    if len != n {
        return Err(bad(format!("{name} has {len} entries for {n} muscle units")));
    }
    Ok(())
}

fn check_finite(name: &str, values: impl IntoIterator<Item = f64>) -> Result<(), SharingError> {
    for (i, v) in values.into_iter().enumerate() {
        if !v.is_finite() {
            return Err(bad(format!("{name}[{i}] is not finite ({v})")));
        }
    }
    Ok(())
}

fn check_common(
    moment_arms_mm: &[[f64; 3]],
    external_moment_nmm: [f64; 3],
    pcsa_mm2: &[f64],
    limit_name: &str,
    limit: &[f64],
) -> Result<usize, SharingError> {
    let n = moment_arms_mm.len();
    check_len("pcsa_mm2", pcsa_mm2.len(), n)?;
    check_len(limit_name, limit.len(), n)?;
    check_finite("moment_arms_mm", moment_arms_mm.iter().flatten().copied())?;
    check_finite("external_moment_nmm", external_moment_nmm)?;
    check_finite("pcsa_mm2", pcsa_mm2.iter().copied())?;
    check_finite(limit_name, limit.iter().copied())?;
    if let Some(i) = pcsa_mm2.iter().position(|&a| a <= 0.0) {
        return Err(bad(format!("pcsa_mm2[{i}] = {} must be positive", pcsa_mm2[i])));
    }
    if let Some(i) = limit.iter().position(|&f| f < 0.0) {
        return Err(bad(format!("{limit_name}[{i}] = {} must not be negative", limit[i])));
    }
    Ok(n)
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// |R f + q| recomputed from the caller's data.
fn moment_residual_nmm(moment_arms_mm: &[[f64; 3]], forces_n: &[f64], q: [f64; 3]) -> f64 {
    let mut r = q;
    for (arm, &f) in moment_arms_mm.iter().zip(forces_n) {
        for k in 0..3 {
            r[k] += arm[k] * f;
        }
    }
    norm3(r)
}

fn map_failure(f: QpFailure, q: [f64; 3], cone: Option<&StabilityCone>) -> SharingError {
    match f {
        QpFailure::Infeasible { unbalanced, by_rows } => {
            let size = norm3(unbalanced);
            let q_size = norm3(q);
            let dir = if size > 0.0 { unbalanced.map(|c| c / size) } else { [0.0; 3] };
            let closest = format!(
                "the closest they come leaves an unbalanced moment R f + q of {size:.4} N·mm ({:.2} % of |q|) \
                 along ({:.4}, {:.4}, {:.4}) in the frame of the moment arms",
                100.0 * size / q_size.max(f64::MIN_POSITIVE),
                dir[0],
                dir[1],
                dir[2]
            );
            let message = match (by_rows, cone) {
                (true, Some(c)) if size > EQUILIBRIUM_REL_TOL * q_size => format!(
                    "{} makes the problem infeasible: \
                     muscle forces within their bounds can balance the external moment (|q| = {q_size:.4} N·mm), \
                     but not with the joint force inside the cone; with the cone {closest}",
                    c.describe()
                ),
                (true, Some(c)) => format!(
                    "{} makes the problem infeasible: \
                     muscle forces within their bounds can balance the external moment (|q| = {q_size:.4} N·mm), \
                     but no forces within their bounds bring the joint force into the cone at all (the forces \
                     not shared, |F_other| = {:.1} N, push it out)",
                    c.describe(), norm3(c.other_force_n)
                ),
                _ => format!(
                    "no muscle forces within their bounds balance the external moment (|q| = {q_size:.4} N·mm); {closest}"
                ),
            };
            SharingError::Infeasible { message, unbalanced_moment_nmm: unbalanced }
        }
        QpFailure::Solver(message) => SharingError::Solver { message },
    }
}

fn stress_qp(p: &SharingProblem) -> BoxQp {
    let (rows, rows_rhs) = p.stability.map(|c| c.rows(|_| 1.0)).unwrap_or_default();
    let (penalty_rows, penalty_rhs) = p.shear_penalty.map(|s| s.rows(|_| 1.0)).unwrap_or_default();
    BoxQp {
        cols: p.moment_arms_mm.to_vec(),
        b: p.external_moment_nmm.map(|c| -c),
        h: p.pcsa_mm2.iter().map(|a| 1.0 / (a * a)).collect(),
        t: vec![0.0; p.pcsa_mm2.len()],
        u: p.max_force_n.to_vec(),
        rows,
        rows_rhs,
        penalty_rows,
        penalty_rhs,
        penalty_weight: p.shear_penalty.map_or(0.0, |s| 1.0 / (s.shear_area_mm2 * s.shear_area_mm2)),
    }
}

fn check_stress(p: &SharingProblem) -> Result<usize, SharingError> {
    let n = check_common(p.moment_arms_mm, p.external_moment_nmm, p.pcsa_mm2, "max_force_n", p.max_force_n)?;
    check_min_activation(p.min_activation, n)?;
    if let Some(c) = &p.stability {
        c.check(n)?;
    }
    if let Some(s) = &p.shear_penalty {
        s.check(n)?;
    }
    Ok(n)
}

/// Stress solve with explicit options (the tests turn the polish off to measure raw agreement).
fn share_stress_with(
    p: &SharingProblem,
    algorithm: QpAlgorithm,
    opts: &SolveOptions,
) -> Result<SharingSolution, SharingError> {
    let n = check_stress(p)?;
    needs_direct(p.shear_penalty.is_some(), algorithm)?;
    let lower = stress_lower_bounds(p);
    let out = solve_shifted(&stress_qp(p), &lower, algorithm, opts)
        .map_err(|f| map_failure(f, p.external_moment_nmm, p.stability.as_ref()))?;
    let activations =
        (0..n).map(|i| if p.max_force_n[i] > 0.0 { out.x[i] / p.max_force_n[i] } else { 0.0 }).collect();
    finish(p.moment_arms_mm, p.external_moment_nmm, p.stability.as_ref(), out.x.clone(), activations, vec![false; n], &out)
}

fn finish(
    moment_arms_mm: &[[f64; 3]],
    q: [f64; 3],
    cone: Option<&StabilityCone>,
    forces_n: Vec<f64>,
    activations: Vec<f64>,
    emg_driven: Vec<bool>,
    out: &QpOutcome,
) -> Result<SharingSolution, SharingError> {
    let moment_residual_nmm = moment_residual_nmm(moment_arms_mm, &forces_n, q);
    Ok(SharingSolution {
        active_lower: out.state.iter().map(|&s| s == BoundState::Lower).collect(),
        active_upper: out.state.iter().map(|&s| s == BoundState::Upper).collect(),
        active_facets: out.row_active.clone(),
        joint_force_angle_deg: cone.map(|c| c.angle_from_axis_deg(&forces_n)),
        forces_n,
        activations,
        emg_driven,
        qp_iterations: out.iterations,
        qp_solves: out.solves,
        qp_status: out.status.clone(),
        polished: out.polished,
        moment_residual_nmm,
        moment_arm_rank: out.rank,
    })
}

/// Minimum-stress forces: min Σ (fᵢ/PCSAᵢ)² s.t. R f + q = 0, 0 ≤ f ≤ f_max, and the stability cone
/// when given.
pub fn share_stress(p: &SharingProblem, algorithm: QpAlgorithm) -> Result<SharingSolution, SharingError> {
    share_stress_with(p, algorithm, &SolveOptions::default())
}

fn check_emg(p: &EmgProblem) -> Result<usize, SharingError> {
    let n = check_common(
        p.moment_arms_mm,
        p.external_moment_nmm,
        p.pcsa_mm2,
        "force_at_full_activation_n",
        p.force_at_full_activation_n,
    )?;
    check_len("target_activation", p.target_activation.len(), n)?;
    for (i, t) in p.target_activation.iter().enumerate() {
        if let Some(a) = *t {
            if !(0.0..=1.0).contains(&a) {
                return Err(bad(format!("target_activation[{i}] = {a} is outside [0, 1]")));
            }
        }
    }
    check_min_activation(p.min_activation, n)?;
    if let Some([lo, hi]) = p.target_bounds_factor {
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            return Err(bad(format!("target_bounds_factor = [{lo}, {hi}] must satisfy 0 ≤ λ_l ≤ λ_u")));
        }
    }
    if let UntrackedTreatment::StressCriterion { reference_stress_mpa } = p.untracked {
        if !(reference_stress_mpa.is_finite() && reference_stress_mpa > 0.0) {
            return Err(bad(format!("reference_stress_mpa = {reference_stress_mpa} must be positive and finite")));
        }
    }
    if let Some(c) = &p.stability {
        c.check(n)?;
    }
    if let Some(s) = &p.shear_penalty {
        s.check(n)?;
    }
    Ok(n)
}

/// The EMG problem as a BoxQp in the activations (x = a, aᵢ column Fᵢ rᵢ; cone rows Fᵢ wₖ·dᵢ).
fn emg_qp(p: &EmgProblem) -> BoxQp {
    let n = p.moment_arms_mm.len();
    let (rows, rows_rhs) =
        p.stability.map(|c| c.rows(|i| p.force_at_full_activation_n[i])).unwrap_or_default();
    let (penalty_rows, penalty_rhs) =
        p.shear_penalty.map(|s| s.rows(|i| p.force_at_full_activation_n[i])).unwrap_or_default();
    let sigma_ref = match p.untracked {
        UntrackedTreatment::StressCriterion { reference_stress_mpa } => reference_stress_mpa,
        UntrackedTreatment::Excluded => DEFAULT_REFERENCE_STRESS_MPA,
    };
    let mut qp = BoxQp {
        cols: (0..n).map(|i| p.moment_arms_mm[i].map(|c| c * p.force_at_full_activation_n[i])).collect(),
        b: p.external_moment_nmm.map(|c| -c),
        h: vec![1.0; n],
        t: vec![0.0; n],
        u: vec![1.0; n],
        rows,
        rows_rhs,
        penalty_rows,
        penalty_rhs,
        penalty_weight: p.shear_penalty.map_or(0.0, |s| 1.0 / (s.shear_area_mm2 * sigma_ref).powi(2)),
    };
    for i in 0..n {
        let f_full = p.force_at_full_activation_n[i];
        match (p.target_activation[i], p.untracked) {
            _ if f_full == 0.0 => qp.u[i] = 0.0, // cannot produce force: a = 0
            (Some(target), _) => qp.t[i] = target,
            (None, UntrackedTreatment::StressCriterion { reference_stress_mpa }) => {
                let s = f_full / (p.pcsa_mm2[i] * reference_stress_mpa);
                // ½ hᵢ aᵢ² in the QP is half of w (Fᵢaᵢ/PCSAᵢ)²; the tracking terms carry the same ½
                qp.h[i] = s * s;
            }
            (None, UntrackedTreatment::Excluded) => qp.u[i] = 0.0,
        }
    }
    qp
}

/// The EMG QP with its activation bounds: lᵢ = max(a_min,i, λ_l āᵢ), uᵢ = min(1, λ_u āᵢ) for tracked
/// units with bound factors, lᵢ = a_min,i otherwise; a unit that cannot carry force (uᵢ = 0) keeps
/// lᵢ = 0. An lᵢ above uᵢ is an error naming the unit: the assumptions contradict each other.
fn emg_qp_and_lower(p: &EmgProblem) -> Result<(BoxQp, Vec<f64>), SharingError> {
    let mut qp = emg_qp(p);
    let n = qp.u.len();
    let mut lower = vec![0.0; n];
    for i in 0..n {
        if qp.u[i] == 0.0 {
            continue;
        }
        lower[i] = min_activation_of(p.min_activation, i);
        if let (Some([lo, hi]), Some(target)) = (p.target_bounds_factor, p.target_activation[i]) {
            lower[i] = lower[i].max(lo * target);
            qp.u[i] = qp.u[i].min(hi * target);
        }
        if lower[i] > qp.u[i] {
            return Err(bad(format!(
                "unit {i}: its lower activation bound {:.4} (minimum activation, or λ_l times its EMG) exceeds \
                 its upper bound {:.4} (λ_u times its EMG, or 1)",
                lower[i], qp.u[i]
            )));
        }
    }
    Ok((qp, lower))
}

/// The soft criterion changes the Hessian, which only the direct algorithm carries (module `qp`).
fn needs_direct(penalty: bool, algorithm: QpAlgorithm) -> Result<(), SharingError> {
    if penalty && algorithm == QpAlgorithm::NullSpace {
        return Err(bad(
            "the soft stability criterion (a penalty on the joint force's shear) needs the direct algorithm: the \
             null-space algorithm is the pseudo-inverse of a diagonal cost"
                .into(),
        ));
    }
    Ok(())
}

/// a_min,i, 0 when the slice is empty.
fn min_activation_of(min_activation: &[f64], i: usize) -> f64 {
    min_activation.get(i).copied().unwrap_or(0.0)
}

fn check_min_activation(min_activation: &[f64], n: usize) -> Result<(), SharingError> {
    if min_activation.is_empty() {
        return Ok(());
    }
    check_len("min_activation", min_activation.len(), n)?;
    if let Some(i) = min_activation.iter().position(|a| !(0.0..1.0).contains(a)) {
        return Err(bad(format!("min_activation[{i}] = {} must lie in [0, 1)", min_activation[i])));
    }
    Ok(())
}

/// Lower force bounds of the stress criterion, lᵢ = a_min,i f_max,i.
fn stress_lower_bounds(p: &SharingProblem) -> Vec<f64> {
    (0..p.max_force_n.len()).map(|i| min_activation_of(p.min_activation, i) * p.max_force_n[i]).collect()
}

/// The QP with lower bounds l ≤ x ≤ u as the box QP in g = x − l ≥ 0 (module doc, lower bounds).
fn shift_box(qp: &BoxQp, lower: &[f64]) -> BoxQp {
    let mut s = qp.clone();
    for (i, &l) in lower.iter().enumerate() {
        if l == 0.0 {
            continue;
        }
        s.t[i] -= l;
        s.u[i] -= l;
        for k in 0..3 {
            s.b[k] -= qp.cols[i][k] * l;
        }
        for (rhs, row) in s.rows_rhs.iter_mut().zip(&qp.rows) {
            *rhs -= row[i] * l;
        }
        for (rhs, row) in s.penalty_rhs.iter_mut().zip(&qp.penalty_rows) {
            *rhs -= row[i] * l;
        }
    }
    s
}

/// Solves the QP with lower bounds `lower` exactly, through the shifted box QP; x = l + g.
fn solve_shifted(qp: &BoxQp, lower: &[f64], algorithm: QpAlgorithm, opts: &SolveOptions) -> Result<QpOutcome, QpFailure> {
    if lower.iter().all(|&l| l == 0.0) {
        return qp::solve(qp, algorithm, opts);
    }
    let mut out = qp::solve(&shift_box(qp, lower), algorithm, opts)?;
    for (i, x) in out.x.iter_mut().enumerate() {
        // a unit at its upper bound gets uᵢ exactly, as without the shift
        *x = if out.state[i] == BoundState::Upper { qp.u[i] } else { *x + lower[i] };
    }
    Ok(out)
}

/// Sensitivity of the QP with lower bounds: the shifted QP's data move with l too, d t' = dt − dl,
/// d u' = du − dl, d b' = db − Σ (daᵢ lᵢ + aᵢ dlᵢ), d ĝ' = dĝ − Σ (d gₖᵢ lᵢ + gₖᵢ dlᵢ), and dx = dl + dg.
fn sensitivity_shifted(
    qp: &BoxQp,
    lower: &[f64],
    d_lower: &[f64],
    state: &[BoundState],
    row_active: &[bool],
    dir: &BoxQpDirection,
) -> Result<Vec<f64>, SharingError> {
    let mut d = BoxQpDirection {
        d_cols: dir.d_cols.clone(),
        d_b: dir.d_b,
        d_h: dir.d_h.clone(),
        d_t: dir.d_t.clone(),
        d_u: dir.d_u.clone(),
        d_rows: dir.d_rows.clone(),
        d_rows_rhs: dir.d_rows_rhs.clone(),
        d_penalty_rows: dir.d_penalty_rows.clone(),
        d_penalty_rhs: dir.d_penalty_rhs.clone(),
    };
    for i in 0..lower.len() {
        let (l, dl) = (lower[i], d_lower[i]);
        if l == 0.0 && dl == 0.0 {
            continue;
        }
        d.d_t[i] -= dl;
        d.d_u[i] -= dl;
        for k in 0..3 {
            d.d_b[k] -= dir.d_cols[i][k] * l + qp.cols[i][k] * dl;
        }
        for (k, rhs) in d.d_rows_rhs.iter_mut().enumerate() {
            *rhs -= dir.d_rows[k][i] * l + qp.rows[k][i] * dl;
        }
        for (k, rhs) in d.d_penalty_rhs.iter_mut().enumerate() {
            *rhs -= dir.d_penalty_rows[k][i] * l + qp.penalty_rows[k][i] * dl;
        }
    }
    let dg = qp::sensitivity(&shift_box(qp, lower), state, row_active, &d)
        .map_err(|message| SharingError::Solver { message })?;
    Ok(dg.iter().zip(d_lower).map(|(g, l)| g + l).collect())
}

fn share_emg_with(p: &EmgProblem, algorithm: QpAlgorithm, opts: &SolveOptions) -> Result<SharingSolution, SharingError> {
    let n = check_emg(p)?;
    needs_direct(p.shear_penalty.is_some(), algorithm)?;
    let (qp, lower) = emg_qp_and_lower(p)?;
    let out = solve_shifted(&qp, &lower, algorithm, opts)
        .map_err(|f| map_failure(f, p.external_moment_nmm, p.stability.as_ref()))?;
    let forces: Vec<f64> = (0..n).map(|i| p.force_at_full_activation_n[i] * out.x[i]).collect();
    let emg_driven = p.target_activation.iter().map(|t| t.is_some()).collect();
    finish(p.moment_arms_mm, p.external_moment_nmm, p.stability.as_ref(), forces, out.x.clone(), emg_driven, &out)
}

/// EMG-driven activations and forces (module doc for the objective). `solution.activations` are the aᵢ.
pub fn share_emg(p: &EmgProblem, algorithm: QpAlgorithm) -> Result<SharingSolution, SharingError> {
    share_emg_with(p, algorithm, &SolveOptions::default())
}

fn state_of(solution: &SharingSolution, n: usize) -> Result<Vec<BoundState>, SharingError> {
    check_len("solution.active_lower", solution.active_lower.len(), n)?;
    check_len("solution.active_upper", solution.active_upper.len(), n)?;
    Ok((0..n)
        .map(|i| {
            if solution.active_upper[i] {
                BoundState::Upper
            } else if solution.active_lower[i] {
                BoundState::Lower
            } else {
                BoundState::Free
            }
        })
        .collect())
}

/// Active facets of `solution` (checked against the cone of the problem) and the derivative of the cone
/// rows along the direction: d gₖᵢ = d(scaleᵢ) wₖ·dᵢ + scaleᵢ wₖ·d(dᵢ), d ĝₖ = −wₖ·d F_other (the axis n
/// is fixed).
#[allow(clippy::type_complexity)]
fn cone_direction(
    cone: Option<&StabilityCone>,
    solution: &SharingSolution,
    n: usize,
    d_lines_of_action: &[[f64; 3]],
    d_other_force_n: [f64; 3],
    scale: impl Fn(usize) -> f64,
    d_scale: impl Fn(usize) -> f64,
) -> Result<(Vec<bool>, Vec<Vec<f64>>, Vec<f64>), SharingError> {
    let Some(c) = cone else {
        return Ok((vec![], vec![], vec![]));
    };
    check_len("d_lines_of_action", d_lines_of_action.len(), n)?;
    check_finite("d_lines_of_action", d_lines_of_action.iter().flatten().copied())?;
    if solution.active_facets.len() != c.facets() {
        return Err(bad(format!(
            "solution has {} facet flags for a cone of {} facets",
            solution.active_facets.len(),
            c.facets()
        )));
    }
    let w = c.facet_normals();
    let d_rows = w
        .iter()
        .map(|wk| {
            (0..n)
                .map(|i| d_scale(i) * dot3(*wk, c.lines_of_action[i]) + scale(i) * dot3(*wk, d_lines_of_action[i]))
                .collect()
        })
        .collect();
    let d_rhs = w.iter().map(|wk| -dot3(*wk, d_other_force_n)).collect();
    Ok((solution.active_facets.clone(), d_rows, d_rhs))
}

/// Derivative of the penalty rows along the direction (empty without a penalty).
#[allow(clippy::type_complexity)]
fn penalty_direction(
    penalty: Option<&ShearPenalty>,
    n: usize,
    d_lines_of_action: &[[f64; 3]],
    d_other_force_n: [f64; 3],
    scale: impl Fn(usize) -> f64,
    d_scale: impl Fn(usize) -> f64,
) -> Result<(Vec<Vec<f64>>, Vec<f64>), SharingError> {
    let Some(s) = penalty else {
        return Ok((vec![], vec![]));
    };
    check_len("d_lines_of_action", d_lines_of_action.len(), n)?;
    check_finite("d_lines_of_action", d_lines_of_action.iter().flatten().copied())?;
    Ok(s.d_rows(d_lines_of_action, d_other_force_n, scale, d_scale))
}

/// ∂f along one direction of the stress-problem data, with the active set of `solution` held fixed:
/// R → R + ε dR, q → q + ε dq, f_max → f_max + ε df_max and, with a stability cone, dᵢ → dᵢ + ε d(dᵢ),
/// F_other → F_other + ε dF_other gives f → f + ε df + O(ε²).
///
/// Units at their lower bound get df = 0, at their upper bound df = df_max; active cone facets are held
/// as equalities wₖ·F = 0 (their multipliers join λ in the KKT system, module `qp`). Valid where the
/// active set does not change; where the free units' constraint columns lose rank the pseudo-inverse is
/// used (min-norm). Without a cone `d_lines_of_action` may be empty and `d_other_force_n` is ignored.
pub fn stress_sensitivity(
    p: &SharingProblem,
    solution: &SharingSolution,
    d_moment_arms_mm: &[[f64; 3]],
    d_external_moment_nmm: [f64; 3],
    d_max_force_n: &[f64],
    d_lines_of_action: &[[f64; 3]],
    d_other_force_n: [f64; 3],
) -> Result<Vec<f64>, SharingError> {
    let n = check_stress(p)?;
    check_len("d_moment_arms_mm", d_moment_arms_mm.len(), n)?;
    check_len("d_max_force_n", d_max_force_n.len(), n)?;
    let state = state_of(solution, n)?;
    let (row_active, d_rows, d_rows_rhs) =
        cone_direction(p.stability.as_ref(), solution, n, d_lines_of_action, d_other_force_n, |_| 1.0, |_| 0.0)?;
    let (d_penalty_rows, d_penalty_rhs) =
        penalty_direction(p.shear_penalty.as_ref(), n, d_lines_of_action, d_other_force_n, |_| 1.0, |_| 0.0)?;
    let dir = BoxQpDirection {
        d_cols: d_moment_arms_mm.to_vec(),
        d_b: d_external_moment_nmm.map(|c| -c),
        d_h: vec![0.0; n],
        d_t: vec![0.0; n],
        d_u: d_max_force_n.to_vec(),
        d_rows,
        d_rows_rhs,
        d_penalty_rows,
        d_penalty_rhs,
    };
    // l = a_min f_max moves with f_max: dl = a_min df_max
    let lower = stress_lower_bounds(p);
    let d_lower: Vec<f64> = (0..n).map(|i| min_activation_of(p.min_activation, i) * d_max_force_n[i]).collect();
    sensitivity_shifted(&stress_qp(p), &lower, &d_lower, &state, &row_active, &dir)
}

/// ∂f along one direction of the EMG-problem data (R, q and F, the force at full activation, and with a
/// cone the lines of action dᵢ and F_other), with the active set (bounds and cone facets) held fixed.
/// fᵢ = Fᵢaᵢ, so dfᵢ = dFᵢ aᵢ + Fᵢ daᵢ; the stress weight of untracked units, (Fᵢ/(PCSAᵢσ_ref))², moves
/// with Fᵢ as well, and so do the cone rows Fᵢ wₖ·dᵢ. Targets ā do not depend on the head translation.
#[allow(clippy::too_many_arguments)]
pub fn emg_sensitivity(
    p: &EmgProblem,
    solution: &SharingSolution,
    d_moment_arms_mm: &[[f64; 3]],
    d_external_moment_nmm: [f64; 3],
    d_force_at_full_activation_n: &[f64],
    d_lines_of_action: &[[f64; 3]],
    d_other_force_n: [f64; 3],
) -> Result<Vec<f64>, SharingError> {
    let n = check_emg(p)?;
    check_len("d_moment_arms_mm", d_moment_arms_mm.len(), n)?;
    check_len("d_force_at_full_activation_n", d_force_at_full_activation_n.len(), n)?;
    check_len("solution.activations", solution.activations.len(), n)?;
    let state = state_of(solution, n)?;
    let (qp, lower) = emg_qp_and_lower(p)?;
    let f_full = p.force_at_full_activation_n;
    let d_f_full = d_force_at_full_activation_n;
    let (row_active, d_rows, d_rows_rhs) = cone_direction(
        p.stability.as_ref(),
        solution,
        n,
        d_lines_of_action,
        d_other_force_n,
        |i| f_full[i],
        |i| d_f_full[i],
    )?;
    let (d_penalty_rows, d_penalty_rhs) =
        penalty_direction(p.shear_penalty.as_ref(), n, d_lines_of_action, d_other_force_n, |i| f_full[i], |i| d_f_full[i])?;
    let mut d_h = vec![0.0; n];
    if let UntrackedTreatment::StressCriterion { reference_stress_mpa } = p.untracked {
        for i in 0..n {
            if p.target_activation[i].is_none() && f_full[i] != 0.0 {
                let c = p.pcsa_mm2[i] * reference_stress_mpa;
                d_h[i] = 2.0 * f_full[i] * d_f_full[i] / (c * c);
            }
        }
    }
    let dir = BoxQpDirection {
        d_cols: (0..n)
            .map(|i| {
                let (r, dr) = (p.moment_arms_mm[i], d_moment_arms_mm[i]);
                [0, 1, 2].map(|k| d_f_full[i] * r[k] + f_full[i] * dr[k])
            })
            .collect(),
        d_b: d_external_moment_nmm.map(|c| -c),
        d_h,
        d_t: vec![0.0; n],
        d_u: vec![0.0; n],
        d_rows,
        d_rows_rhs,
        d_penalty_rows,
        d_penalty_rhs,
    };
    // the activation bounds do not depend on the data (dl = 0); the forces' do, through Fᵢ
    let d_a = sensitivity_shifted(&qp, &lower, &vec![0.0; n], &state, &row_active, &dir)?;
    Ok((0..n).map(|i| d_f_full[i] * solution.activations[i] + f_full[i] * d_a[i]).collect())
}
