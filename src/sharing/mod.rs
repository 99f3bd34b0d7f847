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
//! **Stability cone** (optional, both criteria: `stability` of [`SharingProblem`] and [`EmgProblem`]).
//! The joint force F = Σ fᵢdᵢ + F_other must push into the glenoid within a cone of half-angle β around
//! its normal n: −n·F ≥ |(I − nnᵀ)F| / tan β, imposed on K inscribed facets wₖ·F ≤ 0 (linear in f, see
//! [`StabilityCone`]). Infeasibility caused by the cone rather than the bounds is reported as such; the
//! sensitivities hold active facets fixed like active bounds and take the derivatives of dᵢ and F_other.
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
//! sharing is: methods, algorithm, EMG treatment, stability cone). EMG CSV files are read by `input::emg_table`.

mod qp;
pub mod settings;
pub mod spline;
#[cfg(test)]
mod tests;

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
}

/// Default number of facets of the polygonal stability cone.
pub const DEFAULT_CONE_FACETS: usize = 16;

/// The glenohumeral stability constraint: the force the humerus pushes onto the glenoid must point into
/// the glenoid, within a cone of half-angle β around its normal (AnyBody's GHReactions; the RMR solver,
/// Belli et al. 2023; the EPFL model).
///
/// With fᵢ the shared forces (for the EMG criterion fᵢ = Fᵢaᵢ), the force pushed onto the glenoid is
///
/// ```text
///     F = Σᵢ fᵢ dᵢ + F_other                       (N)
/// ```
///
/// and the constraint is −n·F ≥ |P F| / tan β with P = I − nnᵀ. It is imposed on the inscribed polygonal
/// cone of K facets: with t₁, t₂ an orthonormal basis of the plane ⟂ n (t₁ = n × e / |n × e|, e the
/// coordinate axis least aligned with n, t₂ = n × t₁) and eₖ = cos(2πk/K) t₁ + sin(2πk/K) t₂,
///
/// ```text
///     wₖ·F ≤ 0,   wₖ = eₖ + tan β cos(π/K) n,     k = 0..K
/// ```
///
/// i.e. eₖ·F + tan β cos(π/K) (n·F) ≤ 0. The factor cos(π/K) makes the polygon inscribed in the circular
/// cone (its vertices lie on the cone, its facets inside), so every admitted F satisfies the circular
/// constraint; without it the polygon would circumscribe the cone and admit up to β' = atan(tan β / cos(π/K)).
/// The facets are linear in f: rows Σᵢ (wₖ·dᵢ) fᵢ ≤ −wₖ·F_other of the QP (module `qp`).
#[derive(Clone, Copy, Debug)]
pub struct StabilityCone<'a> {
    /// Unit outward glenoid normal n, pointing towards the head (same frame as the lines of action).
    pub axis: [f64; 3],
    /// Half-angle β of the cone (degrees, in (0, 90)).
    pub half_angle_deg: f64,
    /// Number K of sides of the polygon (≥ 3; [`DEFAULT_CONE_FACETS`] = 16).
    pub facets: usize,
    /// Unit direction dᵢ in which each unit pulls the humerus.
    pub lines_of_action: &'a [[f64; 3]],
    /// Forces on the humerus that are not shared: weight, hand load, passive muscle tension (N).
    pub other_force_n: [f64; 3],
}

impl StabilityCone<'_> {
    fn check(&self, n: usize) -> Result<(), SharingError> {
        check_len("stability.lines_of_action", self.lines_of_action.len(), n)?;
        check_finite("stability.lines_of_action", self.lines_of_action.iter().flatten().copied())?;
        check_finite("stability.other_force_n", self.other_force_n)?;
        check_finite("stability.axis", self.axis)?;
        if (norm3(self.axis) - 1.0).abs() > 1e-6 {
            return Err(bad(format!("stability.axis has length {} (must be a unit vector)", norm3(self.axis))));
        }
        if !(self.half_angle_deg > 0.0 && self.half_angle_deg < 90.0) {
            return Err(bad(format!("stability.half_angle_deg = {} must lie in (0, 90)", self.half_angle_deg)));
        }
        if self.facets < 3 {
            return Err(bad(format!("stability.facets = {} must be at least 3", self.facets)));
        }
        Ok(())
    }

    /// The facet normals wₖ = eₖ + tan β cos(π/K) n (see the type doc).
    pub fn facet_normals(&self) -> Vec<[f64; 3]> {
        let n = self.axis;
        let k = self.facets;
        // the coordinate axis least aligned with n
        let a = (0..3).min_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs())).unwrap_or(0);
        let mut e = [0.0; 3];
        e[a] = 1.0;
        let t1 = {
            let c = cross3(n, e);
            let l = norm3(c);
            c.map(|x| x / l)
        };
        let t2 = cross3(n, t1);
        let rho = self.half_angle_deg.to_radians().tan() * (std::f64::consts::PI / k as f64).cos();
        (0..k)
            .map(|i| {
                let phi = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
                let (s, c) = phi.sin_cos();
                [0, 1, 2].map(|l| c * t1[l] + s * t2[l] + rho * n[l])
            })
            .collect()
    }

    /// F = Σ fᵢdᵢ + F_other for the given forces.
    pub fn joint_force_n(&self, forces_n: &[f64]) -> [f64; 3] {
        let mut f = self.other_force_n;
        for (d, &fi) in self.lines_of_action.iter().zip(forces_n) {
            for l in 0..3 {
                f[l] += fi * d[l];
            }
        }
        f
    }

    /// Angle (degrees) between F and −n: 0 when F points straight into the glenoid.
    pub fn angle_from_axis_deg(&self, forces_n: &[f64]) -> f64 {
        let f = self.joint_force_n(forces_n);
        let along = -dot3(f, self.axis);
        let mut perp = f;
        for l in 0..3 {
            perp[l] += along * self.axis[l];
        }
        norm3(perp).atan2(along).to_degrees()
    }

    /// QP rows gₖᵢ = scaleᵢ (wₖ·dᵢ) and right-hand sides −wₖ·F_other (scaleᵢ = 1 for forces, Fᵢ for
    /// activations).
    fn rows(&self, scale: impl Fn(usize) -> f64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let w = self.facet_normals();
        let rows = w
            .iter()
            .map(|wk| self.lines_of_action.iter().enumerate().map(|(i, d)| scale(i) * dot3(*wk, *d)).collect())
            .collect();
        let rhs = w.iter().map(|wk| -dot3(*wk, self.other_force_n)).collect();
        (rows, rhs)
    }
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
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
}

/// Muscle forces at one pose and how they were found.
#[derive(Clone, Debug, PartialEq)]
pub struct SharingSolution {
    /// Force of each unit (N).
    pub forces_n: Vec<f64>,
    /// fᵢ / F_max,i (stress: F_max = `max_force_n`; EMG: the activations aᵢ). 0 for units with zero max force.
    pub activations: Vec<f64>,
    /// Unit at its lower bound (no force). Units with zero max force, or excluded, are reported here.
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
                    "the glenohumeral stability cone (half-angle {:.1}°, {} facets) makes the problem infeasible: \
                     muscle forces within their bounds can balance the external moment (|q| = {q_size:.4} N·mm), \
                     but not with the joint force inside the cone; with the cone {closest}",
                    c.half_angle_deg, c.facets
                ),
                (true, Some(c)) => format!(
                    "the glenohumeral stability cone (half-angle {:.1}°, {} facets) makes the problem infeasible: \
                     muscle forces within their bounds can balance the external moment (|q| = {q_size:.4} N·mm), \
                     but no forces within their bounds bring the joint force into the cone at all (the forces \
                     not shared, |F_other| = {:.1} N, push it out)",
                    c.half_angle_deg, c.facets, norm3(c.other_force_n)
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
    BoxQp {
        cols: p.moment_arms_mm.to_vec(),
        b: p.external_moment_nmm.map(|c| -c),
        h: p.pcsa_mm2.iter().map(|a| 1.0 / (a * a)).collect(),
        t: vec![0.0; p.pcsa_mm2.len()],
        u: p.max_force_n.to_vec(),
        rows,
        rows_rhs,
    }
}

fn check_stress(p: &SharingProblem) -> Result<usize, SharingError> {
    let n = check_common(p.moment_arms_mm, p.external_moment_nmm, p.pcsa_mm2, "max_force_n", p.max_force_n)?;
    if let Some(c) = &p.stability {
        c.check(n)?;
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
    let out = qp::solve(&stress_qp(p), algorithm, opts)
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
    if let UntrackedTreatment::StressCriterion { reference_stress_mpa } = p.untracked {
        if !(reference_stress_mpa.is_finite() && reference_stress_mpa > 0.0) {
            return Err(bad(format!("reference_stress_mpa = {reference_stress_mpa} must be positive and finite")));
        }
    }
    if let Some(c) = &p.stability {
        c.check(n)?;
    }
    Ok(n)
}

/// The EMG problem as a BoxQp in the activations (x = a, aᵢ column Fᵢ rᵢ; cone rows Fᵢ wₖ·dᵢ).
fn emg_qp(p: &EmgProblem) -> BoxQp {
    let n = p.moment_arms_mm.len();
    let (rows, rows_rhs) =
        p.stability.map(|c| c.rows(|i| p.force_at_full_activation_n[i])).unwrap_or_default();
    let mut qp = BoxQp {
        cols: (0..n).map(|i| p.moment_arms_mm[i].map(|c| c * p.force_at_full_activation_n[i])).collect(),
        b: p.external_moment_nmm.map(|c| -c),
        h: vec![1.0; n],
        t: vec![0.0; n],
        u: vec![1.0; n],
        rows,
        rows_rhs,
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

fn share_emg_with(p: &EmgProblem, algorithm: QpAlgorithm, opts: &SolveOptions) -> Result<SharingSolution, SharingError> {
    let n = check_emg(p)?;
    let out = qp::solve(&emg_qp(p), algorithm, opts)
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
    if solution.active_facets.len() != c.facets {
        return Err(bad(format!(
            "solution has {} facet flags for a cone of {} facets",
            solution.active_facets.len(),
            c.facets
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
    let dir = BoxQpDirection {
        d_cols: d_moment_arms_mm.to_vec(),
        d_b: d_external_moment_nmm.map(|c| -c),
        d_h: vec![0.0; n],
        d_t: vec![0.0; n],
        d_u: d_max_force_n.to_vec(),
        d_rows,
        d_rows_rhs,
    };
    qp::sensitivity(&stress_qp(p), &state, &row_active, &dir).map_err(|message| SharingError::Solver { message })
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
    let qp = emg_qp(p);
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
    };
    let d_a = qp::sensitivity(&qp, &state, &row_active, &dir).map_err(|message| SharingError::Solver { message })?;
    Ok((0..n).map(|i| d_f_full[i] * solution.activations[i] + f_full[i] * d_a[i]).collect())
}
