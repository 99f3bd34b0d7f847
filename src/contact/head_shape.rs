//! The humeral head's shape: a sphere (closed form, the default), an ellipsoid, or a closed
//! triangle mesh (a CAD head) queried through parry3d's BVH; and the projection of a glenoid
//! node on it (docs/MODEL.md §16).
//!
//! Every shape answers one question about a point y (head axes, relative to the head centre):
//! the signed distance d to the surface along the outward normal N at the foot point p, and
//! the Hessian of the signed distance W = ∂N/∂y (1/mm). For a surface with the Weingarten map
//! S at p (S = P ∇²F P / |∇F| for an implicit F = 0, P = I − NNᵀ),
//!
//! ```text
//! y = p + d N,     ∇d = N,     W = ∇²d = S (I + d S)⁻¹          (sphere: W = P/(R + d) = P/ρ)
//! ```
//!
//! - the ellipsoid Σ yₖ²/aₖ² = 1: p by the Lagrange parameter t of pₖ = aₖ² yₖ/(aₖ² + t)
//!   (safeguarded Newton on Σ (aₖ yₖ/(aₖ² + t))² = 1), exact to round-off. parry has no
//!   ellipsoid shape, so this one is closed form;
//! - a mesh: parry projects y on the faceted `TriMesh` (BVH, built once per study), which picks
//!   the vertex v nearest the foot; the surface near v is the quadric height field fitted once
//!   to v's two rings of neighbours, z = h(s, t) = αs + βt + ½(a s² + 2b st + c t²) in v's normal
//!   frame (e₁, e₂, n_v), and y is projected on that smooth patch (Newton in (s, t)). Gap,
//!   normal and W are then those of a C² surface, exact for the patch; only the choice of v
//!   changes from node to node, by the fit's error (measured in docs/MODEL.md §16).

use std::sync::Arc;

use nalgebra::{Matrix2, Matrix3, Rotation3, SMatrix, SVector, Vector2, Vector3};
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::query::{PointQueryWithLocation, Ray, RayCast};
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

/// The head's shape in its own axes (those of the glenoid frame at the seated pose), mm,
/// centred on the head centre.
#[derive(Debug, Clone)]
pub enum HeadShape {
    Sphere { radius_mm: f64 },
    /// Semi-axes along the head's x (antero–posterior), y (supero–inferior) and z (the glenoid
    /// normal at the seated pose), mm.
    Ellipsoid { semi_axes_mm: [f64; 3] },
    Mesh(Arc<MeshHead>),
}

/// The head's shape and its orientation at one pose: `head_to_glenoid` maps head axes to
/// glenoid axes (identity at the seated pose).
#[derive(Debug, Clone, Copy)]
pub struct HeadPose<'a> {
    pub shape: &'a HeadShape,
    pub head_to_glenoid: Rotation3<f64>,
}

/// A point projected on the head (glenoid axes): signed distance d (mm, > 0 outside), the
/// outward normal N at the foot point, W = ∂N/∂y (1/mm), and the mesh patch that answered.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    pub distance_mm: f64,
    pub normal: Vector3<f64>,
    pub curvature_per_mm: Matrix3<f64>,
    pub patch: usize,
}

/// Step of the central differences of W that give the third-order term ∂(W u)/∂y of the
/// contact stiffness, mm: truncation h²|∂³W| ~ 1e-8/R⁴ and round-off ε|W|/h ~ 1e-13/R stay below
/// 1e-9 of |∂W| ~ 1/R² for R ≥ 10 mm.
const CURVATURE_STEP_MM: f64 = 1e-4;

impl HeadShape {
    /// The head's extent along −z from its centre (towards the glenoid at the seated pose), mm:
    /// the radius of the equivalent sphere used where the model needs one (seat, wrapping,
    /// Hertz patch, rim limit; docs/MODEL.md §16).
    pub fn equivalent_radius_mm(&self) -> f64 {
        match self {
            HeadShape::Sphere { radius_mm } => *radius_mm,
            HeadShape::Ellipsoid { semi_axes_mm } => semi_axes_mm[2],
            HeadShape::Mesh(m) => m.extent_along_mm(Vector3::new(0.0, 0.0, -1.0)),
        }
    }

    /// A radius r such that the whole head lies inside the ball |y| ≤ r (mm).
    pub fn bounding_radius_mm(&self) -> f64 {
        match self {
            HeadShape::Sphere { radius_mm } => *radius_mm,
            HeadShape::Ellipsoid { semi_axes_mm } => semi_axes_mm.iter().copied().fold(0.0, f64::max),
            HeadShape::Mesh(m) => m.bounding_radius_mm,
        }
    }

    /// The support function h(u) = max over the surface of p·u for the unit direction u (head
    /// axes), mm: how far the head reaches along u (the ellipsoid's √(Σ aₖ²uₖ²); a mesh's largest
    /// vertex projection, within the sagitta h²/8R of the smooth surface).
    pub fn support_mm(&self, u: Vector3<f64>) -> f64 {
        match self {
            HeadShape::Sphere { radius_mm } => *radius_mm,
            HeadShape::Ellipsoid { semi_axes_mm: a } => (0..3).map(|k| (a[k] * u[k]).powi(2)).sum::<f64>().sqrt(),
            HeadShape::Mesh(m) => m.patches.iter().map(|p| p.origin.dot(&u)).fold(f64::NEG_INFINITY, f64::max),
        }
    }

    pub fn is_sphere(&self) -> bool {
        matches!(self, HeadShape::Sphere { .. })
    }

    /// Projection of y (head axes) on the surface; `patch` (mesh only) forces the patch.
    pub fn project_local(&self, y: Vector3<f64>, patch: Option<usize>) -> Projection {
        match self {
            HeadShape::Sphere { radius_mm } => {
                let rho = y.norm();
                let n = y / rho;
                Projection { distance_mm: rho - radius_mm, normal: n, curvature_per_mm: (Matrix3::identity() - n * n.transpose()) / rho, patch: 0 }
            }
            HeadShape::Ellipsoid { semi_axes_mm } => project_on_ellipsoid(semi_axes_mm, y),
            HeadShape::Mesh(m) => m.project(y, patch),
        }
    }
}

impl HeadPose<'_> {
    /// The head's reach along the unit direction `u` in glenoid axes ([`HeadShape::support_mm`]).
    pub fn support_mm(&self, u: Vector3<f64>) -> f64 {
        self.shape.support_mm(self.head_to_glenoid.inverse() * u)
    }

    /// Projection of the glenoid-frame point x on the head centred at c (glenoid frame):
    /// y = Rᵀ(x − c), N = R N_y, W = R W_y Rᵀ.
    pub fn project(&self, x: Vector3<f64>, c: Vector3<f64>) -> Projection {
        let r = &self.head_to_glenoid;
        let local = self.shape.project_local(r.inverse() * (x - c), None);
        Projection {
            normal: r * local.normal,
            curvature_per_mm: r.matrix() * local.curvature_per_mm * r.matrix().transpose(),
            ..local
        }
    }

    /// ∂(W u)/∂c at fixed u for the node x (its projection `at`), glenoid frame: central
    /// differences of W in the head's axes on the same patch (step [`CURVATURE_STEP_MM`]).
    pub fn curvature_derivative(&self, x: Vector3<f64>, c: Vector3<f64>, at: &Projection, u: Vector3<f64>) -> Matrix3<f64> {
        let r = self.head_to_glenoid;
        let y = r.inverse() * (x - c);
        let u_local = r.inverse() * u;
        let mut a = Matrix3::zeros();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = CURVATURE_STEP_MM;
            let plus = self.shape.project_local(y + e, Some(at.patch)).curvature_per_mm;
            let minus = self.shape.project_local(y - e, Some(at.patch)).curvature_per_mm;
            a.set_column(k, &((plus - minus) * u_local / (2.0 * CURVATURE_STEP_MM)));
        }
        // y = Rᵀ(x − c): ∂/∂c = −(∂/∂y) Rᵀ, and the result turns back into glenoid axes.
        -(r.matrix() * a * r.matrix().transpose())
    }
}

/// Signed distance, normal and W from the foot point p of y on an implicit surface F = 0 with
/// gradient `grad` and Hessian `hess` of F at p (module docs).
fn from_implicit(y: Vector3<f64>, p: Vector3<f64>, grad: Vector3<f64>, hess: Matrix3<f64>, patch: usize) -> Projection {
    let g = grad.norm();
    let n = grad / g;
    let proj = Matrix3::identity() - n * n.transpose();
    let d = (y - p).dot(&n);
    let s = proj * hess * proj / g;
    let w = s * (Matrix3::identity() + s * d).try_inverse().unwrap_or_else(Matrix3::identity);
    // Symmetric in exact arithmetic (S and (I + dS)⁻¹ commute): symmetrise the round-off.
    Projection { distance_mm: d, normal: n, curvature_per_mm: 0.5 * (w + w.transpose()), patch }
}

/// The foot of y on the ellipsoid Σ yₖ²/aₖ² = 1: pₖ = aₖ² yₖ/(aₖ² + t) with t the root of
/// f(t) = Σ (aₖ yₖ/(aₖ² + t))² − 1 on (−min aₖ², ∞), where f decreases; safeguarded Newton.
fn project_on_ellipsoid(a: &[f64; 3], y: Vector3<f64>) -> Projection {
    let a2 = [a[0] * a[0], a[1] * a[1], a[2] * a[2]];
    let f = |t: f64| -> (f64, f64) {
        let mut v = -1.0;
        let mut dv = 0.0;
        for k in 0..3 {
            let q = a[k] * y[k] / (a2[k] + t);
            v += q * q;
            dv -= 2.0 * q * q / (a2[k] + t);
        }
        (v, dv)
    };
    let a2_min = a2.iter().copied().fold(f64::INFINITY, f64::min);
    let (mut lo, mut hi) = (-a2_min, a.iter().copied().fold(0.0, f64::max) * y.norm());
    let mut t = 0.0f64.clamp(lo, hi);
    for _ in 0..200 {
        let (v, dv) = f(t);
        if v > 0.0 { lo = t } else { hi = t }
        let mut next = t - v / dv;
        if !(next > lo && next < hi) || !next.is_finite() {
            next = 0.5 * (lo + hi);
        }
        if (next - t).abs() <= 1e-15 * (1.0 + t.abs()) {
            t = next;
            break;
        }
        t = next;
    }
    let p = Vector3::new(a2[0] * y[0] / (a2[0] + t), a2[1] * y[1] / (a2[1] + t), a2[2] * y[2] / (a2[2] + t));
    let grad = Vector3::new(2.0 * p[0] / a2[0], 2.0 * p[1] / a2[1], 2.0 * p[2] / a2[2]);
    let hess = Matrix3::from_diagonal(&Vector3::new(2.0 / a2[0], 2.0 / a2[1], 2.0 / a2[2]));
    from_implicit(y, p, grad, hess, 0)
}

/// A closed triangle mesh of the head (mm, head axes, origin at the head centre) with parry's
/// BVH and one smooth quadric patch per vertex (module docs).
#[derive(Debug)]
pub struct MeshHead {
    trimesh: TriMesh,
    patches: Vec<QuadricPatch>,
    bounding_radius_mm: f64,
    /// Mean edge length, mm (reported).
    pub mean_edge_mm: f64,
}

/// z = h(s, t) = αs + βt + ½(a s² + 2b st + c t²) in the frame (e₁, e₂, n) at `origin`.
#[derive(Debug, Clone, Copy)]
struct QuadricPatch {
    origin: Vector3<f64>,
    frame: Matrix3<f64>,
    /// [α, β, a, b, c]
    coef: [f64; 5],
}

#[derive(Debug, thiserror::Error)]
pub enum MeshHeadError {
    #[error("parry could not build the head mesh: {0}")]
    Build(String),
    #[error("vertex {vertex} has {count} neighbours within two rings; a quadric patch needs at least 5 (is the mesh closed and connected?)")]
    TooFewNeighbours { vertex: usize, count: usize },
}

impl MeshHead {
    /// Builds the BVH and the patches of a closed, outward-oriented mesh (checked by the reader).
    pub fn new(vertices_mm: &[[f64; 3]], triangles: &[[u32; 3]]) -> Result<Self, MeshHeadError> {
        let verts: Vec<Vector3<f64>> = vertices_mm.iter().map(|v| Vector3::from(*v)).collect();
        let trimesh = TriMesh::with_flags(
            verts.iter().map(|v| PVector::new(v.x, v.y, v.z)).collect(),
            triangles.to_vec(),
            TriMeshFlags::ORIENTED | TriMeshFlags::HALF_EDGE_TOPOLOGY,
        )
        .map_err(|e| MeshHeadError::Build(format!("{e:?}")))?;
        let n = verts.len();
        let mut ring: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut normal = vec![Vector3::zeros(); n];
        let (mut edge_sum, mut edges) = (0.0, 0usize);
        for t in triangles {
            let [a, b, c] = t.map(|i| i as usize);
            let area_normal = (verts[b] - verts[a]).cross(&(verts[c] - verts[a]));
            for (i, j) in [(a, b), (b, c), (c, a)] {
                ring[i].push(j);
                ring[j].push(i);
                edge_sum += (verts[i] - verts[j]).norm();
                edges += 1;
            }
            for v in [a, b, c] {
                normal[v] += area_normal;
            }
        }
        for r in &mut ring {
            r.sort_unstable();
            r.dedup();
        }
        let mut patches = Vec::with_capacity(n);
        for v in 0..n {
            let mut near: Vec<usize> = ring[v].iter().flat_map(|&j| ring[j].iter().copied().chain([j])).filter(|&j| j != v).collect();
            near.sort_unstable();
            near.dedup();
            if near.len() < 5 {
                return Err(MeshHeadError::TooFewNeighbours { vertex: v, count: near.len() });
            }
            patches.push(QuadricPatch::fit(verts[v], normal[v].normalize(), near.iter().map(|&j| verts[j])));
        }
        let bounding_radius_mm = verts.iter().map(|v| v.norm()).fold(0.0, f64::max);
        Ok(Self { trimesh, patches, bounding_radius_mm, mean_edge_mm: edge_sum / edges as f64 })
    }

    pub fn vertex_count(&self) -> usize {
        self.patches.len()
    }

    /// Distance from the centre to the smooth surface along the unit direction `dir`, mm: parry's
    /// ray cast hits the facets at t, and the patch there lies d beyond (t − d, d < 0 inside).
    pub fn extent_along_mm(&self, dir: Vector3<f64>) -> f64 {
        let ray = Ray::new(PVector::ZERO, PVector::new(dir.x, dir.y, dir.z));
        let t = self.trimesh.cast_local_ray(&ray, f64::MAX, false).unwrap_or(0.0);
        t - self.project(dir * t, None).distance_mm
    }

    fn project(&self, y: Vector3<f64>, patch: Option<usize>) -> Projection {
        let v = patch.unwrap_or_else(|| {
            let (proj, (tri, _)) = self.trimesh.project_local_point_and_get_location(PVector::new(y.x, y.y, y.z), false);
            let foot = Vector3::new(proj.point.x, proj.point.y, proj.point.z);
            let idx = self.trimesh.indices()[tri as usize];
            let dist = |i: u32| (self.patches[i as usize].origin - foot).norm_squared();
            idx.into_iter().min_by(|&i, &j| dist(i).total_cmp(&dist(j))).expect("a triangle has vertices") as usize
        });
        self.patches[v].project(y, v)
    }
}

impl QuadricPatch {
    /// Least-squares fit of h to the neighbours' heights over v's tangent plane (normal `n`).
    fn fit(origin: Vector3<f64>, n: Vector3<f64>, near: impl Iterator<Item = Vector3<f64>>) -> Self {
        let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let e1 = n.cross(&helper).normalize();
        let e2 = n.cross(&e1);
        let frame = Matrix3::from_columns(&[e1, e2, n]);
        let mut ata = SMatrix::<f64, 5, 5>::zeros();
        let mut atb = SVector::<f64, 5>::zeros();
        for x in near {
            let q = frame.transpose() * (x - origin);
            let row = SVector::<f64, 5>::from([q.x, q.y, 0.5 * q.x * q.x, q.x * q.y, 0.5 * q.y * q.y]);
            ata += row * row.transpose();
            atb += row * q.z;
        }
        let coef = ata.lu().solve(&atb).unwrap_or_else(SVector::zeros);
        Self { origin, frame, coef: [coef[0], coef[1], coef[2], coef[3], coef[4]] }
    }

    /// h and its first and second derivatives at (s, t).
    fn height(&self, s: f64, t: f64) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let [al, be, a, b, c] = self.coef;
        let h = al * s + be * t + 0.5 * (a * s * s + 2.0 * b * s * t + c * t * t);
        (h, Vector2::new(al + a * s + b * t, be + b * s + c * t), Matrix2::new(a, b, b, c))
    }

    /// The foot of y on the patch: (s, t) stationary for |q − (s, t, h(s, t))|², Newton from
    /// the tangent-plane projection; then the implicit F = z − h(s, t).
    fn project(&self, y: Vector3<f64>, id: usize) -> Projection {
        let q = self.frame.transpose() * (y - self.origin);
        let mut st = Vector2::new(q.x, q.y);
        for _ in 0..20 {
            let (h, dh, ddh) = self.height(st.x, st.y);
            let gap = q.z - h;
            let g = Vector2::new(q.x - st.x, q.y - st.y) + dh * gap;
            let jac = -Matrix2::identity() - dh * dh.transpose() + ddh * gap;
            let Some(step) = jac.try_inverse().map(|j| j * g) else { break };
            st -= step;
            if step.norm() < 1e-14 * (1.0 + st.norm()) {
                break;
            }
        }
        let (h, dh, ddh) = self.height(st.x, st.y);
        let p_local = Vector3::new(st.x, st.y, h);
        let grad_local = Vector3::new(-dh.x, -dh.y, 1.0);
        let mut hess_local = Matrix3::zeros();
        hess_local.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-ddh));
        let f = &self.frame;
        from_implicit(y, self.origin + f * p_local, f * grad_local, f * hess_local * f.transpose(), id)
    }
}

/// An icosphere of radius `radius_mm`: the icosahedron with each triangle split in four
/// `levels` times, vertices pushed onto the sphere; triangles counter-clockwise seen from
/// outside. Level 5 has 20 480 triangles, mean edge ≈ 0.037 R (0.9 mm at R = 24 mm).
pub fn icosphere(radius_mm: f64, levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<Vector3<f64>> = [
        [-1.0, phi, 0.0], [1.0, phi, 0.0], [-1.0, -phi, 0.0], [1.0, -phi, 0.0],
        [0.0, -1.0, phi], [0.0, 1.0, phi], [0.0, -1.0, -phi], [0.0, 1.0, -phi],
        [phi, 0.0, -1.0], [phi, 0.0, 1.0], [-phi, 0.0, -1.0], [-phi, 0.0, 1.0],
    ]
    .iter()
    .map(|v| Vector3::from(*v).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, verts: &mut Vec<Vector3<f64>>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                verts.push(((verts[a as usize] + verts[b as usize]) / 2.0).normalize());
                (verts.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let (ab, bc, ca) = (midpoint(a, b, &mut verts), midpoint(b, c, &mut verts), midpoint(c, a, &mut verts));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    (verts.iter().map(|v| (v * radius_mm).into()).collect(), tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ellipsoid with equal semi-axes is the sphere: distance, normal and W agree with the
    /// closed form to round-off (1e-12).
    #[test]
    fn ellipsoid_with_equal_axes_is_the_sphere() {
        let sphere = HeadShape::Sphere { radius_mm: 24.0 };
        let ell = HeadShape::Ellipsoid { semi_axes_mm: [24.0; 3] };
        for y in [Vector3::new(1.0, 2.0, -24.3), Vector3::new(-5.0, 3.0, -23.0), Vector3::new(10.0, -12.0, -18.0)] {
            let (a, b) = (sphere.project_local(y, None), ell.project_local(y, None));
            assert!((a.distance_mm - b.distance_mm).abs() < 1e-12, "{} vs {}", a.distance_mm, b.distance_mm);
            assert!((a.normal - b.normal).norm() < 1e-12);
            assert!((a.curvature_per_mm - b.curvature_per_mm).norm() < 1e-12);
        }
    }

    /// W is the derivative of the normal, and N the derivative of the distance (central
    /// differences, step 1e-5 mm: error O(h²/R³) ~ 1e-14, tolerance 1e-7 for the round-off
    /// ε/h ~ 1e-11 of the differenced quantity).
    #[test]
    fn normal_and_curvature_are_derivatives_of_the_distance() {
        let ell = HeadShape::Ellipsoid { semi_axes_mm: [22.0, 27.0, 24.0] };
        let (v, t) = icosphere(24.0, 5);
        let mesh = HeadShape::Mesh(Arc::new(MeshHead::new(&v, &t).unwrap()));
        let y = Vector3::new(3.0, -4.0, -24.2);
        for shape in [&ell, &mesh] {
            let at = shape.project_local(y, None);
            let h = 1e-5;
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = h;
                let p = shape.project_local(y + e, Some(at.patch));
                let m = shape.project_local(y - e, Some(at.patch));
                let dd = (p.distance_mm - m.distance_mm) / (2.0 * h);
                assert!((dd - at.normal[k]).abs() < 1e-7, "∂d/∂y{k} {dd} vs {}", at.normal[k]);
                let dn = (p.normal - m.normal) / (2.0 * h);
                assert!((dn - at.curvature_per_mm.column(k)).norm() < 1e-7, "∂N/∂y{k} {dn} vs {}", at.curvature_per_mm.column(k));
            }
        }
    }

    /// The mesh of a sphere through the quadric patches reproduces the sphere: at edge 0.9 mm
    /// (level 5, R 24) the patch error is O(h⁴/R³) ~ 5e-5 mm; tolerance 2e-4 mm on the distance,
    /// 1 % on the curvature.
    #[test]
    fn sphere_mesh_patches_reproduce_the_sphere() {
        let (v, t) = icosphere(24.0, 5);
        let head = MeshHead::new(&v, &t).unwrap();
        assert!(head.mean_edge_mm < 1.0, "{}", head.mean_edge_mm);
        let mesh = HeadShape::Mesh(Arc::new(head));
        let sphere = HeadShape::Sphere { radius_mm: 24.0 };
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..200 {
            let th = 0.3 + 2.5 * (i as f64 / 200.0);
            let ph = 7.0 * i as f64;
            let y = (24.0 + 0.3 * ((i % 7) as f64 / 7.0 - 0.5)) * Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), -th.cos());
            let (a, b) = (sphere.project_local(y, None), mesh.project_local(y, None));
            worst.0 = worst.0.max((a.distance_mm - b.distance_mm).abs());
            worst.1 = worst.1.max((a.curvature_per_mm - b.curvature_per_mm).norm() / a.curvature_per_mm.norm());
        }
        assert!(worst.0 < 2e-4 && worst.1 < 0.01, "distance error {:e} mm, curvature error {:e}", worst.0, worst.1);
        assert!((mesh.equivalent_radius_mm() - 24.0).abs() < 2e-4, "{}", mesh.equivalent_radius_mm());
    }
}
