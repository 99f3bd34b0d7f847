//! Hard glenohumeral stability limits on the joint force, as linear rows of the sharing QP.
//!
//! With fᵢ the shared forces (for the EMG criterion fᵢ = Fᵢaᵢ) and dᵢ the unit lines of action, the
//! force the humerus pushes onto the glenoid is
//!
//! ```text
//!     F = Σᵢ fᵢ dᵢ + F_other                       (N)
//! ```
//!
//! (F_other: weight, hand load, passive tension). A limit is a convex polygonal cone around the
//! inward direction −n of the glenoid normal n; F must lie inside it: wₖ·F ≤ 0 for every facet k,
//! rows Σᵢ (wₖ·dᵢ) fᵢ ≤ −wₖ·F_other of the QP (module `qp`), held as equalities while active in the
//! KKT sensitivities. Two shapes:
//!
//! - [`ConeShape::Circular`]: a free half-angle β (the musculoskeletal-model convention: AnyBody's
//!   GHReactions, the RMR solver of Belli et al. 2023, the EPFL model), on K inscribed facets.
//! - [`ConeShape::Polygon`]: any convex cone given by its edge directions, here the cone the implant
//!   itself allows ([`ImplantRim`]).
//!
//! **The implant's own limit.** The glenoid's articular surface is a sphere of radius R and centre of
//! curvature C; a frictionless contact pressure at a surface point p pushes the glenoid along the
//! surface normal there, (p − C)/R, so the resultant of any contact patch lies in the convex cone of
//! the normals at the points of the patch. The patch cannot leave the articular surface, which ends
//! at the rim: the joint force must lie within the cone from C over the rim. The rim (module
//! `mesh::generator`) is the set of surface points whose (x, y) projection lies on the ellipse
//! (x/a)² + (y/b)² = 1, a = `rim_ap_mm`/2, b = `rim_si_mm`/2 (glenoid axes: x anterior, y superior,
//! z = n). At azimuth φ (from anterior towards superior) the rim point has projected radius
//! r(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2) and lies at polar angle θ_rim(φ) = asin(r(φ)/R) seen from C,
//! which is also the angle between its normal and −n. A joint force whose in-plane part points along
//! azimuth φ is admitted when its angle from −n is at most θ_rim(φ) − δ, δ a margin (degrees) that
//! keeps the patch centre inside the rim. On the circular default rim (a = b = 15 mm, R = 30 mm)
//! θ_rim = asin(0.5) = 30°. The polygon's edges are the rim directions at K equally spaced azimuths
//! φₖ = 2πk/K,
//!
//! ```text
//!     vₖ = sin θₖ (cos φₖ x̂ + sin φₖ ŷ) − cos θₖ n̂,     θₖ = θ_rim(φₖ) − δ
//! ```
//!
//! and its facets the planes through consecutive edges, wₖ = (vₖ × vₖ₊₁)/|vₖ × vₖ₊₁| oriented so that
//! wₖ·(−n) < 0. The edges lie on the rim cone and the facets inside it (the cone over an ellipse-bounded
//! region of less than a hemisphere is convex, checked on construction), so every admitted force
//! satisfies the exact limit; at most the sliver between the chords and the cone is lost (on the
//! default rim with K = 16: 29.5° at the facet middles instead of 30°).

use super::{bad, check_finite, check_len, SharingError};

/// Default number of facets of a polygonal stability cone.
pub const DEFAULT_CONE_FACETS: usize = 16;

/// Which stability limit the sharing imposes (built by the scenario layer; the pose solver turns it
/// into a [`StabilityCone`] at each head position).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StabilityLimit {
    /// The muscles alone hold the head: no row.
    None,
    /// A circular cone of a chosen half-angle (degrees), [`DEFAULT_CONE_FACETS`] facets.
    Cone { half_angle_deg: f64 },
    /// The implant's own rim limit ([`ImplantRim`]), every edge `margin_deg + patch_deg` inside the rim,
    /// [`DEFAULT_CONE_FACETS`] facets. With `patch` the limit keeps the whole Hertz contact patch of the
    /// joint force inside the rim: `patch_deg` is the patch half-angle θ_p(|F|) at the pose's joint force,
    /// set by the pose solver by a fixed point on |F| (`solve::pose`, docs/MODEL.md §8.3); without it
    /// `patch_deg` is 0.
    Implant { rim: ImplantRim, margin_deg: f64, patch: Option<HertzPatch>, patch_deg: f64 },
    /// No hard limit: the shear of the joint force is penalised in the cost ([`ShearPenalty`]).
    Soft { shear_area_mm2: f64 },
}

/// The soft criterion counts as active at a pose when its penalty moves the muscle forces by more than
/// this fraction of their size, |f_soft − f_free| / |f_free|, f_free the forces shared at the same head
/// position without the penalty. 1 %: far above the solver's accuracy (~1e-7), and about the smallest
/// change a figure of the forces shows.
pub const SOFT_ACTIVE_REL_CHANGE: f64 = 0.01;

/// The shape of a hard stability limit around the axis.
#[derive(Clone, Copy, Debug)]
pub enum ConeShape<'a> {
    /// The circular cone of half-angle β (degrees, in (0, 90)), imposed on K ≥ 3 inscribed facets
    /// (see [`StabilityCone`]).
    Circular { half_angle_deg: f64, facets: usize },
    /// A convex polygonal cone given by its edge directions vₖ (unit vectors, in order around −n, at
    /// least 3): facets through consecutive edges (module doc). [`ImplantRim::cone_edges`] builds them.
    Polygon { edges: &'a [[f64; 3]] },
}

/// A hard glenohumeral stability limit: the force F the humerus pushes onto the glenoid must point into
/// the glenoid within a convex cone around its inward normal −n (module doc).
///
/// For the circular shape the constraint is −n·F ≥ |P F| / tan β with P = I − nnᵀ, imposed on the
/// inscribed polygon of K facets: with t₁, t₂ an orthonormal basis of the plane ⟂ n (t₁ = n × e / |n × e|,
/// e the coordinate axis least aligned with n, t₂ = n × t₁) and eₖ = cos(2πk/K) t₁ + sin(2πk/K) t₂,
///
/// ```text
///     wₖ·F ≤ 0,   wₖ = eₖ + tan β cos(π/K) n,     k = 0..K
/// ```
///
/// i.e. eₖ·F + tan β cos(π/K) (n·F) ≤ 0. The factor cos(π/K) makes the polygon inscribed in the circular
/// cone (its vertices lie on the cone, its facets inside), so every admitted F satisfies the circular
/// constraint; without it the polygon would circumscribe the cone and admit up to β' = atan(tan β / cos(π/K)).
#[derive(Clone, Copy, Debug)]
pub struct StabilityCone<'a> {
    /// Unit outward glenoid normal n, pointing towards the head (same frame as the lines of action).
    pub axis: [f64; 3],
    pub shape: ConeShape<'a>,
    /// Unit direction dᵢ in which each unit pulls the humerus.
    pub lines_of_action: &'a [[f64; 3]],
    /// Forces on the humerus that are not shared: weight, hand load, passive muscle tension (N).
    pub other_force_n: [f64; 3],
}

impl StabilityCone<'_> {
    pub(super) fn check(&self, n: usize) -> Result<(), SharingError> {
        check_len("stability.lines_of_action", self.lines_of_action.len(), n)?;
        check_finite("stability.lines_of_action", self.lines_of_action.iter().flatten().copied())?;
        check_finite("stability.other_force_n", self.other_force_n)?;
        check_finite("stability.axis", self.axis)?;
        if (norm3(self.axis) - 1.0).abs() > 1e-6 {
            return Err(bad(format!("stability.axis has length {} (must be a unit vector)", norm3(self.axis))));
        }
        match self.shape {
            ConeShape::Circular { half_angle_deg, facets } => {
                if !(half_angle_deg > 0.0 && half_angle_deg < 90.0) {
                    return Err(bad(format!("stability.half_angle_deg = {half_angle_deg} must lie in (0, 90)")));
                }
                if facets < 3 {
                    return Err(bad(format!("stability.facets = {facets} must be at least 3")));
                }
            }
            ConeShape::Polygon { edges } => {
                if edges.len() < 3 {
                    return Err(bad(format!("stability polygon has {} edges (at least 3)", edges.len())));
                }
                check_finite("stability.edges", edges.iter().flatten().copied())?;
                let inward = self.axis.map(|c| -c);
                for (k, w) in self.facet_normals().iter().enumerate() {
                    // −n strictly inside, every edge on or inside every facet: a convex cone around −n
                    if !(dot3(*w, inward) < 0.0) || edges.iter().any(|v| dot3(*w, *v) > 1e-9) {
                        return Err(bad(format!(
                            "stability polygon is not a convex cone around the inward normal (facet {k})"
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// Number of facets (rows of the QP).
    pub fn facets(&self) -> usize {
        match self.shape {
            ConeShape::Circular { facets, .. } => facets,
            ConeShape::Polygon { edges } => edges.len(),
        }
    }

    /// The facet normals wₖ (circular: the type doc; polygon: the module doc).
    pub fn facet_normals(&self) -> Vec<[f64; 3]> {
        match self.shape {
            ConeShape::Circular { half_angle_deg, facets } => circular_facets(self.axis, half_angle_deg, facets),
            ConeShape::Polygon { edges } => polygon_facets(self.axis, edges),
        }
    }

    /// What the limit is, for messages.
    pub fn describe(&self) -> String {
        match self.shape {
            ConeShape::Circular { half_angle_deg, facets } => {
                format!("the glenohumeral stability cone (half-angle {half_angle_deg:.1}°, {facets} facets)")
            }
            ConeShape::Polygon { edges } => {
                format!("the implant's rim limit on the joint force ({} facets)", edges.len())
            }
        }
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
    pub(super) fn rows(&self, scale: impl Fn(usize) -> f64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let w = self.facet_normals();
        let rows = w
            .iter()
            .map(|wk| self.lines_of_action.iter().enumerate().map(|(i, d)| scale(i) * dot3(*wk, *d)).collect())
            .collect();
        let rhs = w.iter().map(|wk| -dot3(*wk, self.other_force_n)).collect();
        (rows, rhs)
    }
}

fn circular_facets(n: [f64; 3], half_angle_deg: f64, k: usize) -> Vec<[f64; 3]> {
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
    let rho = half_angle_deg.to_radians().tan() * (std::f64::consts::PI / k as f64).cos();
    (0..k)
        .map(|i| {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
            let (s, c) = phi.sin_cos();
            [0, 1, 2].map(|l| c * t1[l] + s * t2[l] + rho * n[l])
        })
        .collect()
}

/// wₖ = ±(vₖ × vₖ₊₁)/|vₖ × vₖ₊₁|, the sign taken once (from the first facet) so that w·(−n) < 0; a
/// polygon whose edges turn the other way somewhere then fails the check of [`StabilityCone::check`].
fn polygon_facets(n: [f64; 3], edges: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let k = edges.len();
    let raw: Vec<[f64; 3]> = (0..k)
        .map(|i| {
            let c = cross3(edges[i], edges[(i + 1) % k]);
            let l = norm3(c);
            if l > 0.0 { c.map(|x| x / l) } else { c }
        })
        .collect();
    let sign = if raw.first().is_some_and(|w| dot3(*w, n) < 0.0) { -1.0 } else { 1.0 };
    // w·(−n) < 0 ⇔ w·n > 0
    raw.into_iter().map(|w| w.map(|x| sign * x)).collect()
}

impl StabilityLimit {
    /// The rim limit's total margin inside the rim, δ = margin + θ_p (degrees); 0 for other kinds.
    pub fn rim_margin_deg(&self) -> f64 {
        match self {
            StabilityLimit::Implant { margin_deg, patch_deg, .. } => margin_deg + patch_deg,
            _ => 0.0,
        }
    }

    /// θ_p at a joint force of `force_n` (N) for the patch-aware rim limit, degrees; 0 for every other limit.
    pub fn patch_deg_at(&self, force_n: f64) -> f64 {
        match self {
            StabilityLimit::Implant { patch: Some(p), .. } => p.half_angle_deg(force_n),
            _ => 0.0,
        }
    }

    /// The same limit with the patch half-angle θ_p set to `patch_deg` (only the patch-aware rim limit
    /// has one; every other limit is returned unchanged).
    pub fn with_patch_deg(self, patch_deg: f64) -> Self {
        match self {
            StabilityLimit::Implant { rim, margin_deg, patch: Some(p), .. } => {
                StabilityLimit::Implant { rim, margin_deg, patch: Some(p), patch_deg }
            }
            other => other,
        }
    }
}

/// The Hertz contact patch of a rigid sphere (radius R_h) in a conforming elastic cavity (radius R_g >
/// R_h), which sets how far inside the rim a joint force must point for its whole patch to stay on the
/// articular surface (docs/MODEL.md §8.3). Hertz (Johnson 1985, Contact Mechanics, §4.2):
///
/// ```text
///     a(F) = (3 F R* / (4 E*))^(1/3),   R* = R_h R_g / (R_g − R_h),   E* = E / (1 − ν²)   (rigid head)
///     θ_p(F) = asin(min(a / R_g, 1))                                                      (patch half-angle)
/// ```
///
/// On the default implant (R_h = 24, R_g = 30 mm, E = 500 MPa, ν = 0.4: R* = 120 mm, E* = 595 MPa)
/// θ_p is 7.5° at 400 N and 10.2° at 1000 N. validation/hertz finds the contact radius of the FE model
/// within 1.5 % of this formula on a thick implant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HertzPatch {
    /// R* (mm).
    pub effective_radius_mm: f64,
    /// E* (MPa).
    pub effective_modulus_mpa: f64,
    /// R_g (mm).
    pub glenoid_radius_mm: f64,
}

impl HertzPatch {
    /// The patch of a rigid head of radius `head_radius_mm` in a glenoid of radius `glenoid_radius_mm`
    /// (larger) of Young's modulus `young_mpa` and Poisson ratio `poisson`.
    pub fn new(head_radius_mm: f64, glenoid_radius_mm: f64, young_mpa: f64, poisson: f64) -> Self {
        Self {
            effective_radius_mm: head_radius_mm * glenoid_radius_mm / (glenoid_radius_mm - head_radius_mm),
            effective_modulus_mpa: young_mpa / (1.0 - poisson * poisson),
            glenoid_radius_mm,
        }
    }

    /// θ_p(F): the half-angle of the patch at a joint force of `force_n` (N), seen from the glenoid's
    /// centre of curvature, degrees.
    pub fn half_angle_deg(&self, force_n: f64) -> f64 {
        let a = (3.0 * force_n.max(0.0) * self.effective_radius_mm / (4.0 * self.effective_modulus_mpa)).cbrt();
        (a / self.glenoid_radius_mm).min(1.0).asin().to_degrees()
    }
}

/// The elliptical rim of a spherical glenoid (module doc): what joint force directions it admits.
/// Glenoid axes throughout: x anterior, y superior, z the outward normal at the articular centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImplantRim {
    /// Articular radius R (mm).
    pub glenoid_radius_mm: f64,
    /// Superior–inferior extent of the rim's (x, y) projection, 2b (mm).
    pub rim_si_mm: f64,
    /// Antero–posterior extent of the rim's (x, y) projection, 2a (mm).
    pub rim_ap_mm: f64,
}

impl ImplantRim {
    /// θ_rim(φ) = asin(r(φ)/R), r(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2) (radians): the angle from −n of the
    /// surface normal at the rim, along azimuth φ (radians, from anterior towards superior).
    pub fn polar_angle_rad(&self, azimuth_rad: f64) -> f64 {
        crate::mesh::generator::rim_polar_angle_rad(self.glenoid_radius_mm, self.rim_ap_mm, self.rim_si_mm, azimuth_rad)
    }

    /// The smallest rim angle over all azimuths (degrees): min(asin(a/R), asin(b/R)).
    pub fn min_polar_angle_deg(&self) -> f64 {
        (self.rim_ap_mm.min(self.rim_si_mm) / 2.0 / self.glenoid_radius_mm).min(1.0).asin().to_degrees()
    }

    /// Edge directions vₖ of the inscribed polygonal rim cone in glenoid axes (module doc), K = `facets`,
    /// every edge `margin_deg` inside the rim.
    pub fn cone_edges(&self, margin_deg: f64, facets: usize) -> Vec<[f64; 3]> {
        (0..facets)
            .map(|k| {
                let phi = 2.0 * std::f64::consts::PI * k as f64 / facets as f64;
                let theta = self.polar_angle_rad(phi) - margin_deg.to_radians();
                let (st, ct) = theta.sin_cos();
                let (sp, cp) = phi.sin_cos();
                [st * cp, st * sp, -ct]
            })
            .collect()
    }

    /// For a force F pushed onto the glenoid (glenoid axes, N): its angle from −n and the rim's angle
    /// θ_rim at its azimuth (both degrees). F lies beyond the rim when the first exceeds the second.
    pub fn angle_and_rim_deg(&self, force_glenoid_n: [f64; 3]) -> (f64, f64) {
        crate::mesh::generator::force_angle_and_rim_deg(self.glenoid_radius_mm, self.rim_ap_mm, self.rim_si_mm, force_glenoid_n)
    }
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn norm3(v: [f64; 3]) -> f64 {
    dot3(v, v).sqrt()
}

/// The soft stability criterion: instead of a hard limit, the shear part of the joint force is
/// penalised in the sharing cost. With P = I − nnᵀ and F = Σ fᵢdᵢ + F_other,
///
/// ```text
///     stress:  J = Σᵢ (fᵢ/PCSAᵢ)² + (|P F| / A_s)²                       (MPa²)
///     EMG:     J = Σ_tracked (aᵢ − āᵢ)² + Σ_untracked (σᵢ/σ_ref)² + (|P F| / (A_s σ_ref))²
/// ```
///
/// A_s (mm², `shear_area_mm2`) prices shear like muscle force: a shear S costs what a unit of PCSA A_s
/// carrying S costs in the stress criterion (and, divided by σ_ref as the untracked units are, in the EMG
/// criterion). The smaller A_s, the harder shear is pushed down; A_s → ∞ is no criterion at all. |P F|² =
/// (t₁·F)² + (t₂·F)² with t₁, t₂ an orthonormal basis of the plane ⟂ n, so the penalty enters the QP as
/// two penalty rows pₖᵢ = scaleᵢ tₖ·dᵢ, πₖ = −tₖ·F_other (module `qp`; scaleᵢ = 1 for forces, Fᵢ for
/// activations). It changes the QP's Hessian, which the null-space algorithm cannot carry: the direct
/// algorithm is required.
#[derive(Clone, Copy, Debug)]
pub struct ShearPenalty<'a> {
    /// Unit outward glenoid normal n.
    pub axis: [f64; 3],
    /// A_s (mm², > 0).
    pub shear_area_mm2: f64,
    /// Unit direction dᵢ in which each unit pulls the humerus.
    pub lines_of_action: &'a [[f64; 3]],
    /// Forces on the humerus that are not shared (N).
    pub other_force_n: [f64; 3],
}

/// Default A_s of the soft criterion, mm²: 10 cm², the order of one rotator-cuff muscle's PCSA (the
/// default units' cuff PCSAs lie between about 3 and 14 cm², `data/muscles_default.toml`). An
/// order-of-magnitude scale, not a measured value: sweep it.
pub const DEFAULT_SHEAR_AREA_MM2: f64 = 1000.0;

impl ShearPenalty<'_> {
    pub(super) fn check(&self, n: usize) -> Result<(), SharingError> {
        check_len("shear_penalty.lines_of_action", self.lines_of_action.len(), n)?;
        check_finite("shear_penalty.lines_of_action", self.lines_of_action.iter().flatten().copied())?;
        check_finite("shear_penalty.other_force_n", self.other_force_n)?;
        if (norm3(self.axis) - 1.0).abs() > 1e-6 {
            return Err(bad(format!("shear_penalty.axis has length {} (must be a unit vector)", norm3(self.axis))));
        }
        if !(self.shear_area_mm2.is_finite() && self.shear_area_mm2 > 0.0) {
            return Err(bad(format!("shear_penalty.shear_area_mm2 = {} must be positive", self.shear_area_mm2)));
        }
        Ok(())
    }

    /// t₁, t₂: an orthonormal basis of the plane ⟂ n.
    pub fn tangents(&self) -> [[f64; 3]; 2] {
        let n = self.axis;
        let a = (0..3).min_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs())).unwrap_or(0);
        let mut e = [0.0; 3];
        e[a] = 1.0;
        let c = cross3(n, e);
        let l = norm3(c);
        let t1 = c.map(|x| x / l);
        [t1, cross3(n, t1)]
    }

    /// |P F| (N) for the given forces.
    pub fn shear_n(&self, forces_n: &[f64]) -> f64 {
        let mut f = self.other_force_n;
        for (d, &fi) in self.lines_of_action.iter().zip(forces_n) {
            for l in 0..3 {
                f[l] += fi * d[l];
            }
        }
        let [t1, t2] = self.tangents();
        dot3(t1, f).hypot(dot3(t2, f))
    }

    /// Penalty rows pₖᵢ = scaleᵢ tₖ·dᵢ and πₖ = −tₖ·F_other.
    pub(super) fn rows(&self, scale: impl Fn(usize) -> f64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let t = self.tangents();
        let rows = t
            .iter()
            .map(|tk| self.lines_of_action.iter().enumerate().map(|(i, d)| scale(i) * dot3(*tk, *d)).collect())
            .collect();
        (rows, t.iter().map(|tk| -dot3(*tk, self.other_force_n)).collect())
    }

    /// d pₖᵢ = d(scaleᵢ) tₖ·dᵢ + scaleᵢ tₖ·d(dᵢ), d πₖ = −tₖ·d F_other (n fixed).
    pub(super) fn d_rows(
        &self,
        d_lines_of_action: &[[f64; 3]],
        d_other_force_n: [f64; 3],
        scale: impl Fn(usize) -> f64,
        d_scale: impl Fn(usize) -> f64,
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let t = self.tangents();
        let rows = t
            .iter()
            .map(|tk| {
                (0..self.lines_of_action.len())
                    .map(|i| d_scale(i) * dot3(*tk, self.lines_of_action[i]) + scale(i) * dot3(*tk, d_lines_of_action[i]))
                    .collect()
            })
            .collect();
        (rows, t.iter().map(|tk| -dot3(*tk, d_other_force_n)).collect())
    }
}
