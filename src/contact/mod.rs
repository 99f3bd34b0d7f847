//! Frictionless contact of the rigid spherical head on the elastic articular surface.
//!
//! Owns the articular surface (nodes, tributary areas), its lazily built compliance, the
//! contact solve at a given head centre, and the head's contact energy, force and stiffness.
//! Knows nothing of muscles or of how the head centre is chosen (that is `solve`).
//!
//! # Formulation
//! Node i of the articular surface sits at Xᵢ (undeformed) and moves by uᵢ. With the head
//! centre c and radius R, ρᵢ = |Xᵢ − c|, nᵢ = (Xᵢ − c)/ρᵢ, the gap is linearised in the small
//! elastic displacement (exact in the head position c):
//!
//! ```text
//! gᵢ = ρᵢ − R + nᵢ·uᵢ ≥ 0,   λᵢ ≥ 0,   gᵢ λᵢ = 0,      node force on the glenoid: λᵢ nᵢ
//! ```
//!
//! Static condensation onto the surface: uᵢ = Σⱼ Gᵢⱼ nⱼ λⱼ with Gᵢⱼ = (K⁻¹)ᵢⱼ the 3×3
//! compliance blocks of the factorised glenoid. Hence g = g⁰ + D λ with the SPD Delassus
//! matrix Dᵢⱼ = nᵢᵀ Gᵢⱼ nⱼ, and the contact problem at fixed c is the strictly convex QP
//! (an LCP) `min ½ λᵀDλ + g⁰ᵀλ, λ ≥ 0`, solved exactly by a primal active-set method
//! (Lawson–Hanson): no penalty parameter enters the answer. A column Gₓⱼ costs three solves
//! with the factorised K; columns are computed only for nodes that enter the active set and
//! are kept, so re-solving a nearby pose costs dense work on the active set only. That dense
//! work reads the blocks among the candidates and the active set from a [`ContactWorkspace`]
//! the solves of a sweep share (compact copies, gathered once), not from the store's long
//! columns.
//!
//! The stored elastic energy at the solution is E(c) = ½ λᵀDλ = ½ g⁰ᵀD⁻¹g⁰ (active set A
//! fixed). The head is loaded by the glenoid with F_head = −∇E, and by the envelope theorem
//! ∇E = Σᵢ λᵢ tᵢ with tᵢ = nᵢ + Pᵢuᵢ/ρᵢ, Pᵢ = I − nᵢnᵢᵀ (tᵢ is the deformed radial direction
//! to first order, so F_head passes through c up to O(u²)). The head's contact stiffness
//! K_head = ∇²E is given in closed form by [`ContactState::stiffness_n_per_mm`].

use std::collections::HashMap;

mod compliance;
mod foundation;
mod workspace;
pub mod head_shape;
pub use compliance::{CacheError, ComplianceStore, SurfaceCompliance, BLOCK_NODES};
pub use workspace::ContactWorkspace;
use workspace::{PreviousSolve, SolveKey};
pub use foundation::{foundation_modulus_n_per_mm3, solve_foundation_contact, solve_foundation_contact_on};
pub use head_shape::{HeadPose, HeadShape, MeshHead, Projection};

use faer::Mat;
use rayon::prelude::*;
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::mesh::GlenoidMesh;

/// The articular surface of the mesh: the nodes that can touch the head.
#[derive(Debug, Clone)]
pub struct ArticularSurface {
    /// Mesh node index of each surface node (surface nodes are numbered 0..n locally).
    pub mesh_nodes: Vec<usize>,
    /// Undeformed positions, glenoid frame, mm.
    pub positions_mm: Vec<Vector3<f64>>,
    /// One third of the area of the adjacent articular triangles (mm²): the area over which a
    /// nodal force is spread when converted to a pressure (exact for linear triangles).
    pub tributary_area_mm2: Vec<f64>,
    /// Articular triangles in local surface numbering.
    pub faces: Vec<[usize; 3]>,
    /// True for nodes on the rim (the boundary of the articular surface).
    pub on_rim: Vec<bool>,
    /// Surface nodes sharing a triangle with each node (its 1-ring).
    pub neighbours: Vec<Vec<usize>>,
}

impl ArticularSurface {
    pub fn new(mesh: &GlenoidMesh) -> Self {
        let mesh_nodes = mesh.articular_nodes();
        let mut local = HashMap::with_capacity(mesh_nodes.len());
        for (l, &g) in mesh_nodes.iter().enumerate() {
            local.insert(g, l);
        }
        let positions_mm: Vec<Vector3<f64>> = mesh_nodes.iter().map(|&g| Vector3::from(mesh.nodes_mm[g])).collect();
        let faces: Vec<[usize; 3]> = mesh.articular_faces.iter().map(|f| f.map(|g| local[&g])).collect();
        let mut tributary_area_mm2 = vec![0.0; mesh_nodes.len()];
        for f in &faces {
            let [a, b, c] = f.map(|l| positions_mm[l]);
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            for &l in f {
                tributary_area_mm2[l] += area / 3.0;
            }
        }
        // Rim nodes: ends of edges used by exactly one articular triangle.
        let mut edge_use: HashMap<(usize, usize), u32> = HashMap::new();
        for f in &faces {
            for e in 0..3 {
                let (a, b) = (f[e], f[(e + 1) % 3]);
                *edge_use.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let mut on_rim = vec![false; mesh_nodes.len()];
        for ((a, b), uses) in edge_use {
            if uses == 1 {
                on_rim[a] = true;
                on_rim[b] = true;
            }
        }
        let mut neighbours = vec![Vec::new(); mesh_nodes.len()];
        for f in &faces {
            for e in 0..3 {
                neighbours[f[e]].push(f[(e + 1) % 3]);
                neighbours[f[e]].push(f[(e + 2) % 3]);
            }
        }
        for ring in &mut neighbours {
            ring.sort_unstable();
            ring.dedup();
        }
        Self { mesh_nodes, positions_mm, tributary_area_mm2, faces, on_rim, neighbours }
    }

    pub fn len(&self) -> usize {
        self.mesh_nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mesh_nodes.is_empty()
    }

    /// Patch-averaged contact pressure (MPa) at every surface node: the contact force on the
    /// node and its 1-ring over their tributary area, p̃ᵢ = Σⱼ λⱼ / Σⱼ Aⱼ (j ∈ {i} ∪ ring(i)).
    /// On an unstructured mesh λᵢ/Aᵢ scatters by ±10 % from node to node because a node's
    /// tributary area and its share of the load differ at O(h); the patch average removes
    /// that scatter while smoothing a Hertz peak by only O(h²/a²).
    pub fn patch_pressure_mpa(&self, node_force_n: &[f64]) -> Vec<f64> {
        (0..self.len())
            .map(|i| {
                let (mut force, mut area) = (node_force_n[i], self.tributary_area_mm2[i]);
                for &j in &self.neighbours[i] {
                    force += node_force_n[j];
                    area += self.tributary_area_mm2[j];
                }
                if force > 0.0 { force / area } else { 0.0 }
            })
            .collect()
    }

    pub fn total_area_mm2(&self) -> f64 {
        self.tributary_area_mm2.iter().sum()
    }
}

/// Settings of the contact solve.
#[derive(Debug, Clone, Copy)]
pub struct ContactSettings {
    /// Nodes whose rigid gap ρ − R is below this are candidates (mm). Must exceed the largest
    /// surface displacement; checked after the solve.
    pub candidate_margin_mm: f64,
    /// Penetration tolerated at the solution (mm).
    pub gap_tolerance_mm: f64,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self { candidate_margin_mm: 0.5, gap_tolerance_mm: 1e-10 }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ContactError {
    #[error("the contact active-set method did not terminate in {0} iterations")]
    NoConvergence(usize),
    #[error("the contact Delassus matrix is not positive definite on the active set (a node without stiffness in contact?)")]
    Singular,
}

/// The solved contact at one head centre.
#[derive(Debug, Clone)]
pub struct ContactState {
    pub head_centre_mm: Vector3<f64>,
    pub head_radius_mm: f64,
    /// Active surface nodes (local numbering) and their contact forces λ (N).
    pub active: Vec<usize>,
    pub node_force_n: Vec<f64>,
    /// Radial unit vectors nᵢ, distances ρᵢ and surface displacements uᵢ of the active nodes.
    normals: Vec<Vector3<f64>>,
    distances_mm: Vec<f64>,
    pub displacement_mm: Vec<Vector3<f64>>,
    /// Contact energy E (N·mm) and its gradient ∇E (N): the head is pushed by −∇E.
    pub energy_nmm: f64,
    pub energy_gradient_n: Vector3<f64>,
    /// ∂λ/∂c for the active nodes (rows), N/mm, with the active set held.
    dforce_dcentre: Vec<Vector3<f64>>,
    /// Σ uᵢ-terms needed by the stiffness, computed once with the state.
    stiffness_n_per_mm: Matrix3<f64>,
    /// Active-set iterations, and the largest normal surface displacement among candidates (mm):
    /// exact when above half the candidate margin, else an upper bound of it (the margin's check
    /// needs no more).
    pub iterations: usize,
    pub max_displacement_mm: f64,
    /// True when a rim node carries load (edge loading: the patch is cut by the rim).
    pub touches_rim: bool,
    /// Moment of the contact forces on the head about its centre, M = Σ (Xᵢ − c) × (−λᵢnᵢ)
    /// (N·mm, glenoid frame), and ∂M/∂c (N): zero on a sphere, whose normals pass through c
    /// (docs/MODEL.md §16).
    pub moment_on_head_nmm: Vector3<f64>,
    pub moment_gradient_n: Matrix3<f64>,
}

impl ContactState {
    /// Force of the glenoid on the head, F_head = −∇E (N, glenoid frame).
    pub fn force_on_head_n(&self) -> Vector3<f64> {
        -self.energy_gradient_n
    }

    /// Head contact stiffness K_head = ∇²E = −∂F_head/∂c (N/mm), active set held fixed.
    pub fn stiffness_n_per_mm(&self) -> Matrix3<f64> {
        self.stiffness_n_per_mm
    }

    /// Σ λᵢ nᵢ: the integrated contact force transmitted to the glenoid (N).
    pub fn integrated_force_on_glenoid_n(&self) -> Vector3<f64> {
        self.normals.iter().zip(&self.node_force_n).map(|(n, l)| n * *l).sum()
    }

    /// ∂λᵢ/∂c of active node k of `active` (N/mm).
    pub fn node_force_gradient(&self, k: usize) -> Vector3<f64> {
        self.dforce_dcentre[k]
    }

    /// Nodal forces on the glenoid as (mesh node, force N) pairs.
    pub fn nodal_forces_on_glenoid(&self, surface: &ArticularSurface) -> Vec<(usize, [f64; 3])> {
        self.active
            .iter()
            .zip(&self.node_force_n)
            .zip(&self.normals)
            .map(|((&i, &l), n)| (surface.mesh_nodes[i], (n * l).into()))
            .collect()
    }

    pub fn distance_mm(&self, k: usize) -> f64 {
        self.distances_mm[k]
    }

    /// The head's contact force and stiffness in another frame whose axes are Q times the
    /// glenoid's (`glenoid_to_frame` = Q): F′ = Q F_head, K′ = Q K_head Qᵀ. A rigid change of
    /// axes, so K′ = −∂F′/∂c′ for the head centre c′ in that frame.
    pub fn force_and_stiffness_in(&self, glenoid_to_frame: &Rotation3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let q = glenoid_to_frame.matrix();
        (glenoid_to_frame * self.force_on_head_n(), q * self.stiffness_n_per_mm() * q.transpose())
    }

    /// The contact moment about the head centre and ∂M/∂c in another frame (Q as above):
    /// M′ = Q M, ∂M′/∂c′ = Q (∂M/∂c) Qᵀ.
    pub fn moment_and_gradient_in(&self, glenoid_to_frame: &Rotation3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let q = glenoid_to_frame.matrix();
        (glenoid_to_frame * self.moment_on_head_nmm, q * self.moment_gradient_n * q.transpose())
    }
}

/// The contact moment of nodal forces λᵢ along nᵢ at xᵢ about c and its derivative (docs/MODEL.md
/// §16): M = −Σ λᵢ rᵢ × nᵢ (rᵢ = xᵢ − c), ∂M/∂c = −Σ [(rᵢ × nᵢ) Λᵢᵀ + λᵢ([nᵢ]ₓ − [rᵢ]ₓWᵢ)] with
/// Λᵢ = ∂λᵢ/∂c, ∂nᵢ/∂c = −Wᵢ and [a]ₓb = a × b.
pub(crate) fn contact_moment(
    positions: impl Iterator<Item = Vector3<f64>>,
    c: Vector3<f64>,
    lambda: &[f64],
    normals: &[Vector3<f64>],
    curvature: &[Matrix3<f64>],
    dlambda_dc: &[Vector3<f64>],
) -> (Vector3<f64>, Matrix3<f64>) {
    let (mut m, mut dm) = (Vector3::zeros(), Matrix3::zeros());
    for (k, x) in positions.enumerate() {
        let r = x - c;
        let rn = r.cross(&normals[k]);
        m -= rn * lambda[k];
        dm -= rn * dlambda_dc[k].transpose() + (normals[k].cross_matrix() - r.cross_matrix() * curvature[k]) * lambda[k];
    }
    (m, dm)
}

/// [`solve_contact`] for a head of any shape: the sphere's closed form when it is one, else the
/// projections of [`HeadPose::project`] (docs/MODEL.md §16).
pub fn solve_contact_on(
    compliance: &mut SurfaceCompliance,
    head_centre_mm: Vector3<f64>,
    head: &HeadPose,
    warm_active: &[usize],
    settings: &ContactSettings,
) -> Result<ContactState, ContactError> {
    solve_contact_on_with(compliance, &mut ContactWorkspace::new(), head_centre_mm, head, warm_active, settings)
}

/// [`solve_contact_on`] with what earlier solves of the same run (a pose's Newton iterates, a
/// sweep's poses) left in `workspace` reused and extended: the same answer, less memory traffic.
pub fn solve_contact_on_with(
    compliance: &mut SurfaceCompliance,
    workspace: &mut ContactWorkspace,
    head_centre_mm: Vector3<f64>,
    head: &HeadPose,
    warm_active: &[usize],
    settings: &ContactSettings,
) -> Result<ContactState, ContactError> {
    let key = SolveKey::new(compliance.surface, head_centre_mm, head, settings);
    if let Some(state) = workspace.repeated(&key) {
        return Ok(state);
    }
    let c = head_centre_mm;
    let state = match head.shape {
        HeadShape::Sphere { radius_mm } => {
            let find = |surface: &ArticularSurface, margin_mm| Candidates::find(surface, c, *radius_mm, margin_mm);
            solve_within_margin(compliance, workspace, find, c, *radius_mm, Geometry::Sphere, warm_active, settings)?
        }
        _ => {
            let find = |surface: &ArticularSurface, margin_mm| Candidates::find_on(surface, c, head, margin_mm);
            let geometry = Geometry::General { head, centre: c };
            solve_within_margin(compliance, workspace, find, c, head.shape.equivalent_radius_mm(), geometry, warm_active, settings)?
        }
    };
    workspace.remember(key, &state);
    Ok(state)
}

/// How the gaps' normals vary with c: the sphere's closed form (W = P/ρ), or a general head
/// whose W comes with each candidate and ∂(Wu)/∂c from [`HeadPose::curvature_derivative`].
#[derive(Clone, Copy)]
enum Geometry<'h> {
    Sphere,
    General { head: &'h HeadPose<'h>, centre: Vector3<f64> },
}

/// Solves the contact LCP at head centre `c` (glenoid frame), starting from the active set
/// `warm_active` (local surface nodes) of a neighbouring solution if given.
///
/// Each pass is the candidate search, the LCP on the candidates, then the state (forces,
/// displacements, energy, force and stiffness on the head). Nodes farther than the working
/// margin from the head are left out of the LCP; if the largest surface displacement turns out
/// to exceed half the margin, the solve is repeated with a doubled margin, so that no excluded
/// node could have come into contact. The working margin is the candidate margin of the
/// settings, narrowed to [`MARGIN_PER_PENETRATION`] times the head's deepest rigid penetration
/// when that is less ([`Candidates::working_margin_mm`]).
pub fn solve_contact(
    compliance: &mut SurfaceCompliance,
    head_centre_mm: Vector3<f64>,
    head_radius_mm: f64,
    warm_active: &[usize],
    settings: &ContactSettings,
) -> Result<ContactState, ContactError> {
    let find = |surface: &ArticularSurface, margin_mm| Candidates::find(surface, head_centre_mm, head_radius_mm, margin_mm);
    let mut workspace = ContactWorkspace::new();
    solve_within_margin(compliance, &mut workspace, find, head_centre_mm, head_radius_mm, Geometry::Sphere, warm_active, settings)
}

/// The passes of a contact solve, for either head: `find` gives the candidates below a margin,
/// the LCP is solved on those below the working margin, and the margin is doubled (searching
/// again beyond the last search) until the largest displacement is below half of it.
#[allow(clippy::too_many_arguments)]
fn solve_within_margin(
    compliance: &mut SurfaceCompliance,
    workspace: &mut ContactWorkspace,
    find: impl Fn(&ArticularSurface, f64) -> Candidates,
    head_centre_mm: Vector3<f64>,
    head_radius_mm: f64,
    geometry: Geometry,
    warm_active: &[usize],
    settings: &ContactSettings,
) -> Result<ContactState, ContactError> {
    let mut searched = find(compliance.surface, settings.candidate_margin_mm);
    let mut margin_mm = searched.working_margin_mm();
    loop {
        let cands = searched.below(margin_mm);
        let sphere_radius_mm = matches!(geometry, Geometry::Sphere).then_some(head_radius_mm);
        let mut lcp = Lcp::new(&cands, workspace, settings.gap_tolerance_mm, sphere_radius_mm);
        let solution = solve_lcp(compliance, &mut lcp, &cands.position_of, warm_active, settings.gap_tolerance_mm)?;
        lcp.record(&solution.set, &solution.lambda, &solution.gaps_mm);
        let state = assemble_state(compliance, &mut lcp, &cands, solution, head_centre_mm, head_radius_mm, geometry)?;
        if state.max_displacement_mm <= 0.5 * margin_mm {
            return Ok(state);
        }
        margin_mm *= 2.0;
        if margin_mm > searched.margin_mm {
            searched = find(compliance.surface, margin_mm);
        }
    }
}

/// The working candidate margin per unit of the head's deepest rigid penetration δ = max(−g⁰ᵢ).
/// A node rigidly penetrating by δ is pushed back by at least δ (its gap closes to ≥ 0), so the
/// largest surface displacement is at least δ and a margin below 2δ always fails the half-margin
/// check; on the default study it equals δ at every solve (the deepest node carries the largest
/// displacement), and nodes with g⁰ ≥ 2.5δ moved by at most 0.06δ. 2.5δ passes the check with a
/// quarter to spare while leaving out about half of the 0.5 mm margin's candidates.
pub const MARGIN_PER_PENETRATION: f64 = 2.5;

/// The surface nodes that may touch the head: rigid gap g⁰ = ρ − R below the margin.
struct Candidates {
    /// Surface node of each candidate.
    nodes: Vec<usize>,
    /// nᵢ = (Xᵢ − c)/ρᵢ, ρᵢ and g⁰ᵢ of each candidate.
    normals: Vec<Vector3<f64>>,
    distances_mm: Vec<f64>,
    gap0_mm: Vec<f64>,
    /// Candidate position of each surface node (`usize::MAX` if not a candidate).
    position_of: Vec<usize>,
    /// A general head's projection of each candidate (empty for the sphere).
    projections: Vec<Projection>,
    /// Every node with g⁰ below this margin is a candidate (mm).
    margin_mm: f64,
}

impl Candidates {
    /// The margin to solve with: [`MARGIN_PER_PENETRATION`] × the deepest rigid penetration δ
    /// when that is below the searched margin (and δ > 0), else the searched margin.
    fn working_margin_mm(&self) -> f64 {
        let deepest_mm = self.gap0_mm.iter().fold(0.0f64, |a, &g| a.max(-g));
        if deepest_mm > 0.0 { self.margin_mm.min(MARGIN_PER_PENETRATION * deepest_mm) } else { self.margin_mm }
    }

    /// The candidates whose g⁰ is below `margin_mm` (≤ the searched margin), in the same order.
    fn below(&self, margin_mm: f64) -> Candidates {
        let mut kept = Self::empty(self.position_of.len(), margin_mm);
        for (k, &i) in self.nodes.iter().enumerate() {
            if self.gap0_mm[k] < margin_mm {
                kept.position_of[i] = kept.nodes.len();
                kept.nodes.push(i);
                kept.normals.push(self.normals[k]);
                kept.distances_mm.push(self.distances_mm[k]);
                kept.gap0_mm.push(self.gap0_mm[k]);
                if let Some(p) = self.projections.get(k) {
                    kept.projections.push(*p);
                }
            }
        }
        kept
    }

    fn find(surface: &ArticularSurface, c: Vector3<f64>, head_radius_mm: f64, margin_mm: f64) -> Self {
        let mut cands = Self::empty(surface.len(), margin_mm);
        for (i, x) in surface.positions_mm.iter().enumerate() {
            let rho = (x - c).norm();
            let g0 = rho - head_radius_mm;
            if g0 < margin_mm {
                cands.position_of[i] = cands.nodes.len();
                cands.nodes.push(i);
                cands.normals.push((x - c) / rho);
                cands.distances_mm.push(rho);
                cands.gap0_mm.push(g0);
            }
        }
        cands
    }

    fn empty(n: usize, margin_mm: f64) -> Self {
        Self {
            nodes: Vec::new(),
            normals: Vec::new(),
            distances_mm: Vec::new(),
            gap0_mm: Vec::new(),
            position_of: vec![usize::MAX; n],
            projections: Vec::new(),
            margin_mm,
        }
    }

    /// The candidates of a general head: g⁰ = d, the signed distance of the node to the head,
    /// with n = N; nodes farther from c than the bounding radius plus the margin are skipped
    /// without a query (d ≥ |x − c| − r_bound).
    fn find_on(surface: &ArticularSurface, c: Vector3<f64>, head: &HeadPose, margin_mm: f64) -> Self {
        let mut cands = Self::empty(surface.len(), margin_mm);
        let reach = head.shape.bounding_radius_mm() + margin_mm;
        for (i, x) in surface.positions_mm.iter().enumerate() {
            let rho = (x - c).norm();
            if rho >= reach {
                continue;
            }
            let proj = head.project(*x, c);
            if proj.distance_mm < margin_mm {
                cands.position_of[i] = cands.nodes.len();
                cands.nodes.push(i);
                cands.normals.push(proj.normal);
                cands.distances_mm.push(rho);
                cands.gap0_mm.push(proj.distance_mm);
                cands.projections.push(proj);
            }
        }
        cands
    }
}

/// The solved LCP: the active set (candidate positions), λ on it, the gaps of every
/// candidate, the active-set iterations taken, and the Cholesky factor of D on the set when the
/// last step computed it (the stiffness solves with it again).
struct LcpSolution {
    set: Vec<usize>,
    lambda: Vec<f64>,
    gaps_mm: Vec<f64>,
    iterations: usize,
    factor: Option<DelassusFactor>,
}

/// The Cholesky factor L of D restricted to an active set, D_AA = LLᵀ (dense, faer, one thread:
/// on the pool's threads it measured no faster).
struct DelassusFactor {
    l: Mat<f64>,
}

impl DelassusFactor {
    fn new(mut d: Mat<f64>) -> Result<Self, ContactError> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
        let mut scratch = MemBuffer::new(cholesky_in_place_scratch::<f64>(d.nrows(), faer::Par::Seq, Default::default()));
        cholesky_in_place(d.as_mut(), Default::default(), faer::Par::Seq, MemStack::new(&mut scratch), Default::default())
            .map_err(|_| ContactError::Singular)?;
        Ok(Self { l: d })
    }

    /// x = D_AA⁻¹ b (a column or several).
    fn solve(&self, b: &Mat<f64>) -> Mat<f64> {
        use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
        let mut x = b.clone();
        let mut scratch = MemBuffer::new(StackReq::EMPTY);
        faer::linalg::cholesky::llt::solve::solve_in_place_with_conj(self.l.as_ref(), faer::Conj::No, x.as_mut(), faer::Par::Seq, MemStack::new(&mut scratch));
        x
    }
}

/// Solves the contact LCP from the warm active set (surface nodes `warm_active`; if none of
/// them is a candidate, the rigidly penetrating candidates).
///
/// Phase 1: primal–dual active set (semi-smooth Newton on min(λ, g) = 0). From a warm start
/// it settles in a few iterations; if it cycles or runs long, phase 2 (Lawson–Hanson, which
/// always terminates) takes over from the last set with λ = 0.
fn solve_lcp(
    compliance: &mut SurfaceCompliance,
    lcp: &mut Lcp,
    position_of: &[usize],
    warm_active: &[usize],
    gap_tolerance_mm: f64,
) -> Result<LcpSolution, ContactError> {
    let mut set: Vec<usize> = warm_active.iter().map(|&i| position_of[i]).filter(|&k| k != usize::MAX).collect();
    set.sort_unstable();
    set.dedup();
    if set.is_empty() {
        set = (0..lcp.gap0.len()).filter(|&k| lcp.gap0[k] < 0.0).collect();
    }
    let mut iterations = 0;
    let mut seen_sets: Vec<Vec<usize>> = Vec::new();
    for _ in 0..25 {
        iterations += 1;
        lcp.prepare(compliance, &set, position_of);
        let (z, factor) = lcp.solve_on(&set)?;
        let g = lcp.gaps(&set, &z);
        let mut next: Vec<usize> = set.iter().zip(&z).filter(|(_, &l)| l > 0.0).map(|(&k, _)| k).collect();
        next.extend(penetrating_outside(&set, &g, gap_tolerance_mm));
        next.sort_unstable();
        if next == set {
            return Ok(LcpSolution { set, lambda: z, gaps_mm: g, iterations, factor });
        }
        if seen_sets.contains(&next) {
            break;
        }
        seen_sets.push(std::mem::replace(&mut set, next));
    }
    lawson_hanson(compliance, lcp, position_of, set, iterations, gap_tolerance_mm)
}

/// Phase 2: Lawson–Hanson primal active set for min ½λᵀDλ + g⁰ᵀλ, λ ≥ 0, from λ = 0 on
/// `set`. Violators enter together for `batch_outer_limit` outer iterations, then one at a
/// time, which guarantees termination. `iterations` are those already taken by phase 1.
fn lawson_hanson(
    compliance: &mut SurfaceCompliance,
    lcp: &mut Lcp,
    position_of: &[usize],
    mut set: Vec<usize>,
    mut iterations: usize,
    gap_tolerance_mm: f64,
) -> Result<LcpSolution, ContactError> {
    let n_c = lcp.gap0.len();
    let batch_outer_limit = 50;
    let max_iterations = batch_outer_limit + 10 * n_c.max(10);
    let mut lambda = vec![0.0; set.len()];
    // The factor of the last face solved on, when its minimiser was kept whole (set unchanged since).
    let mut factor: Option<DelassusFactor>;
    let mut outer = 0;
    loop {
        outer += 1;
        iterations += 1;
        if outer > max_iterations {
            return Err(ContactError::NoConvergence(max_iterations));
        }
        lcp.prepare(compliance, &set, position_of);
        // Inner loop: move to the minimiser on the current face, keeping λ ≥ 0.
        factor = None;
        while !set.is_empty() {
            let (z, face_factor) = lcp.solve_on(&set)?;
            if z.iter().all(|&v| v > 0.0) {
                lambda = z;
                factor = face_factor;
                break;
            }
            let mut alpha = 1.0f64;
            for r in 0..set.len() {
                if z[r] <= 0.0 {
                    alpha = alpha.min(lambda[r] / (lambda[r] - z[r]));
                }
            }
            let scale = lambda.iter().fold(0.0f64, |a, &b| a.max(b)).max(1e-300);
            let (mut keep_set, mut keep_lambda) = (Vec::new(), Vec::new());
            for r in 0..set.len() {
                let l = lambda[r] + alpha * (z[r] - lambda[r]);
                if l > 1e-12 * scale {
                    keep_set.push(set[r]);
                    keep_lambda.push(l);
                }
            }
            set = keep_set;
            lambda = keep_lambda;
        }
        let g = lcp.gaps(&set, &lambda);
        let mut violators: Vec<(usize, f64)> =
            penetrating_outside(&set, &g, gap_tolerance_mm).into_iter().map(|k| (k, g[k])).collect();
        if violators.is_empty() {
            return Ok(LcpSolution { set, lambda, gaps_mm: g, iterations, factor });
        }
        violators.sort_by(|a, b| a.1.total_cmp(&b.1));
        if outer > batch_outer_limit {
            violators.truncate(1);
        }
        for (k, _) in violators {
            set.push(k);
            lambda.push(0.0);
        }
    }
}

/// The contact state from the LCP solution: displacements uᵢ = Σⱼ Gᵢⱼ nⱼ λⱼ, the energy
/// E = ½ Σ λᵢ nᵢ·uᵢ, its gradient ∇E = Σ λᵢ tᵢ, and the stiffness ∇²E ([`head_stiffness`]).
fn assemble_state(
    compliance: &SurfaceCompliance,
    lcp: &mut Lcp,
    cands: &Candidates,
    solution: LcpSolution,
    head_centre_mm: Vector3<f64>,
    head_radius_mm: f64,
    geometry: Geometry,
) -> Result<ContactState, ContactError> {
    let LcpSolution { set, lambda, gaps_mm: mut gaps_all, iterations, factor } = solution;
    // The largest normal surface displacement among the candidates, |gᵢ − g⁰ᵢ| = |nᵢ·uᵢ|, is
    // what the candidate margin must exceed.
    let max_displacement_mm = lcp.max_displacement_mm(&set, &lambda, &mut gaps_all);
    let m = set.len();
    let active: Vec<usize> = set.iter().map(|&k| cands.nodes[k]).collect();
    let normals: Vec<Vector3<f64>> = set.iter().map(|&k| cands.normals[k]).collect();
    let distances_mm: Vec<f64> = set.iter().map(|&k| cands.distances_mm[k]).collect();
    // G_AA, the 3m × 3m compliance among the active nodes (held by the workspace); then u = G_AA f
    // with f stacking the nodal forces nⱼλⱼ: uᵢ = Σⱼ Gᵢⱼ nⱼ λⱼ.
    let factor = match factor {
        Some(f) => Some(f),
        None if m > 0 => Some(lcp.factor(&set)?),
        None => None,
    };
    let g_aa = lcp.workspace.square(&active);
    // With it, in the same product, Mᵢ = Σⱼ Gᵢⱼ Wⱼλⱼ of the stiffness: G_AA [f | (Wⱼλⱼ)ⱼ], Wⱼ = Pⱼ/ρⱼ on
    // a sphere, a general head's from its projection.
    let curvature: Vec<Matrix3<f64>> = match geometry {
        Geometry::Sphere => Vec::new(),
        Geometry::General { .. } => set.iter().map(|&k| cands.projections[k].curvature_per_mm).collect(),
    };
    let weighted_w: Vec<Matrix3<f64>> = match geometry {
        Geometry::Sphere => (0..m).map(|s| projector(&normals[s]) * (lambda[s] / distances_mm[s])).collect(),
        Geometry::General { .. } => (0..m).map(|s| curvature[s] * lambda[s]).collect(),
    };
    let right = Mat::<f64>::from_fn(3 * m, 4, |i, q| match q {
        0 => normals[i / 3][i % 3] * lambda[i / 3],
        _ => weighted_w[i / 3][(i % 3, q - 1)],
    });
    let product = compliance_times(g_aa, &right);
    let displacement_mm: Vec<Vector3<f64>> =
        (0..m).map(|r| Vector3::new(product[(3 * r, 0)], product[(3 * r + 1, 0)], product[(3 * r + 2, 0)])).collect();
    let mmat: Vec<Matrix3<f64>> = (0..m).map(|r| Matrix3::from_fn(|k, q| product[(3 * r + k, q + 1)])).collect();
    let energy_nmm = 0.5 * (0..m).map(|r| lambda[r] * normals[r].dot(&displacement_mm[r])).sum::<f64>();
    // tᵢ = nᵢ + Wᵢuᵢ: the sphere's Wᵢ = Pᵢ/ρᵢ in its closed form, a general head's from its projection.
    let tangents: Vec<Vector3<f64>> = match geometry {
        Geometry::Sphere => (0..m).map(|r| normals[r] + projector(&normals[r]) * displacement_mm[r] / distances_mm[r]).collect(),
        Geometry::General { .. } => (0..m).map(|r| normals[r] + curvature[r] * displacement_mm[r]).collect(),
    };
    let energy_gradient_n: Vector3<f64> = (0..m).map(|r| tangents[r] * lambda[r]).sum();
    let curvature_change: Vec<Matrix3<f64>> = match geometry {
        Geometry::Sphere => Vec::new(),
        Geometry::General { head, centre } => (0..m)
            .map(|r| {
                let (node, k) = (active[r], set[r]);
                head.curvature_derivative(compliance.surface.positions_mm[node], centre, &cands.projections[k], displacement_mm[r])
            })
            .collect(),
    };
    let active_nodes = ActiveNodes {
        set: &set,
        normals: &normals,
        distances_mm: &distances_mm,
        lambda: &lambda,
        displacement_mm: &displacement_mm,
        tangents: &tangents,
        compliance: g_aa,
        mmat: &mmat,
        curvature: &curvature,
        curvature_change: &curvature_change,
    };
    let (dforce_dcentre, stiffness) = head_stiffness(factor.as_ref(), &active_nodes);
    let (moment_on_head_nmm, moment_gradient_n) = match geometry {
        Geometry::Sphere => (Vector3::zeros(), Matrix3::zeros()),
        Geometry::General { .. } => contact_moment(
            active.iter().map(|&i| compliance.surface.positions_mm[i]),
            head_centre_mm,
            &lambda,
            &normals,
            &curvature,
            &dforce_dcentre,
        ),
    };
    let touches_rim = active.iter().any(|&i| compliance.surface.on_rim[i]);
    Ok(ContactState {
        head_centre_mm,
        head_radius_mm,
        active,
        node_force_n: lambda,
        normals,
        distances_mm,
        displacement_mm,
        energy_nmm,
        energy_gradient_n,
        dforce_dcentre,
        stiffness_n_per_mm: stiffness,
        iterations,
        max_displacement_mm,
        touches_rim,
        moment_on_head_nmm,
        moment_gradient_n,
    })
}

/// G b for the n × n column-major G_AA and an n × q matrix b (faer; on the pool's threads when
/// G_AA is large: the product splits the rows of the result, never a sum, so the values do not
/// depend on the threads).
fn compliance_times(g: &[f64], b: &Mat<f64>) -> Mat<f64> {
    let n = b.nrows();
    let mut out = Mat::<f64>::zeros(n, b.ncols());
    let g = faer::MatRef::from_column_major_slice(g, n, n);
    faer::linalg::matmul::matmul(&mut out, faer::Accum::Replace, g, b, 1.0, pool_par(n));
    out
}

/// faer's parallelism for a dense step of the contact solve on `rows` rows of G_AA: the pool's
/// threads when large, else one.
fn pool_par(rows: usize) -> faer::Par {
    if rows >= PARALLEL_PRODUCT_ROWS { faer::Par::rayon(rayon::current_num_threads()) } else { faer::Par::Seq }
}

/// Rows of G_AA from which its products run on the pool's threads.
const PARALLEL_PRODUCT_ROWS: usize = 600;

/// The 3 × 3 block of rows 3r..3r+3 of a 3m × 3 matrix.
fn row_block(a: &Mat<f64>, r: usize) -> Matrix3<f64> {
    Matrix3::from_fn(|k, q| a[(3 * r + k, q)])
}

/// Pᵢ = I − nᵢnᵢᵀ: the projector onto the plane normal to n.
fn projector(n: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - n * n.transpose()
}

/// The active nodes' quantities the stiffness needs (all in active-set order; `compliance` the
/// 3m × 3m G_AA, column-major, block (r, s) = Gᵣₛ).
struct ActiveNodes<'a> {
    set: &'a [usize],
    normals: &'a [Vector3<f64>],
    distances_mm: &'a [f64],
    lambda: &'a [f64],
    displacement_mm: &'a [Vector3<f64>],
    tangents: &'a [Vector3<f64>],
    compliance: &'a [f64],
    /// Mᵢ = Σⱼ Gᵢⱼ Wⱼ λⱼ (computed with the displacements).
    mmat: &'a [Matrix3<f64>],
    /// A general head's Wᵢ and ∂(Wᵢuᵢ)/∂c at fixed uᵢ (both empty for the sphere, whose
    /// Wᵢ = Pᵢ/ρᵢ and ∂(Pᵢuᵢ/ρᵢ)/∂c are written out).
    curvature: &'a [Matrix3<f64>],
    curvature_change: &'a [Matrix3<f64>],
}

/// ∂λ/∂c of the active nodes and the stiffness K = ∇²E (see module docs). With
/// Λ = ∂λ/∂c = D⁻¹(N + H):
///   Mᵢ = Σⱼ Gᵢⱼ Pⱼ λⱼ/ρⱼ,  hᵢᵀ = (Pᵢuᵢ)ᵀ/ρᵢ + nᵢᵀMᵢ,
///   K = Σᵢ tᵢΛᵢᵀ + Σᵢ λᵢ[ −Pᵢ/ρᵢ + ((nᵢ·uᵢ)Pᵢ + nᵢ(Pᵢuᵢ)ᵀ + (Pᵢuᵢ)nᵢᵀ)/ρᵢ² + Pᵢ(Σⱼ Gᵢⱼnⱼ Λⱼᵀ − Mᵢ)/ρᵢ ].
/// A general head replaces Pᵢ/ρᵢ by Wᵢ and the ρᵢ⁻² term by ∂(Wᵢuᵢ)/∂c (docs/MODEL.md §16):
///   Mᵢ = Σⱼ Gᵢⱼ Wⱼ λⱼ,  hᵢ = Wᵢuᵢ + Mᵢᵀnᵢ,  K = Σᵢ tᵢΛᵢᵀ + Σᵢ λᵢ[ −Wᵢ + ∂(Wᵢuᵢ)/∂c + Wᵢ(Σⱼ Gᵢⱼnⱼ Λⱼᵀ − Mᵢ) ].
/// Both sums over j are dense products with the 3m × 3m G_AA: M = G_AA [Pⱼλⱼ/ρⱼ]ⱼ (or [Wⱼλⱼ]ⱼ, taken
/// with u = G_AA f in [`assemble_state`]) and [Σⱼ Gᵢⱼnⱼ Λⱼᵀ]ᵢ = G_AA [nⱼΛⱼᵀ]ⱼ, each right factor a 3m × 3
/// stack of 3 × 3 blocks. `factor` is the Cholesky factor of D_AA (none only for an empty set).
fn head_stiffness(factor: Option<&DelassusFactor>, a: &ActiveNodes) -> (Vec<Vector3<f64>>, Matrix3<f64>) {
    let m = a.set.len();
    let (normals, distances_mm, lambda, displacement_mm) = (a.normals, a.distances_mm, a.lambda, a.displacement_mm);
    let mut dforce_dcentre = vec![Vector3::zeros(); m];
    let mut stiffness = Matrix3::zeros();
    let Some(factor) = factor.filter(|_| m > 0) else {
        return (dforce_dcentre, stiffness);
    };
    let general = !a.curvature.is_empty();
    let p: Vec<Matrix3<f64>> = normals.iter().map(projector).collect();
    let mmat = a.mmat;
    let rhs = Mat::<f64>::from_fn(m, 3, |r, q| {
        let wu = if general { a.curvature[r] * displacement_mm[r] } else { (p[r] * displacement_mm[r]) / distances_mm[r] };
        let h = wu + mmat[r].transpose() * normals[r];
        normals[r][q] + h[q]
    });
    let big_lambda = factor.solve(&rhs);
    for r in 0..m {
        dforce_dcentre[r] = Vector3::new(big_lambda[(r, 0)], big_lambda[(r, 1)], big_lambda[(r, 2)]);
    }
    let stacked_n_lambda = Mat::<f64>::from_fn(3 * m, 3, |i, q| normals[i / 3][i % 3] * dforce_dcentre[i / 3][q]);
    let gn_lambda = compliance_times(a.compliance, &stacked_n_lambda);
    for r in 0..m {
        let (n, u, rho, l) = (normals[r], displacement_mm[r], distances_mm[r], lambda[r]);
        let pu = p[r] * u;
        let du_dc: Matrix3<f64> = row_block(&gn_lambda, r) - mmat[r];
        stiffness += a.tangents[r] * dforce_dcentre[r].transpose();
        if general {
            let w = a.curvature[r];
            stiffness += (-w + a.curvature_change[r] + w * du_dc) * l;
            continue;
        }
        stiffness += (-p[r] / rho
            + (p[r] * n.dot(&u) + n * pu.transpose() + pu * n.transpose()) / (rho * rho)
            + p[r] * du_dc / rho)
            * l;
    }
    (dforce_dcentre, stiffness)
}

/// Candidates outside `set` that penetrate the head by more than `tolerance_mm` (gaps `g`).
fn penetrating_outside(set: &[usize], g: &[f64], tolerance_mm: f64) -> Vec<usize> {
    let mut in_set = vec![false; g.len()];
    for &k in set {
        in_set[k] = true;
    }
    (0..g.len()).filter(|&k| !in_set[k] && g[k] < -tolerance_mm).collect()
}

/// The contact LCP on a candidate set at one head centre: rigid gaps g⁰, normals, and the
/// Delassus columns Dₘₖ = nₘᵀ Gₘⱼ nₖ (j the node of candidate k) built as needed.
///
/// Most candidates stay open, and the solve never needs their gaps exactly, only to know that
/// they stay open: with unit normals |Dₘₖ| ≤ ‖Gₘⱼ‖_F, so
///   gₘ = g⁰ₘ + Σₖ Dₘₖ λₖ ≥ g⁰ₘ − bₘ,   bₘ = Σₖ ‖Gₘⱼ‖_F |λₖ|,
/// and a candidate with g⁰ₘ − bₘ ≥ −tolerance cannot penetrate. Delassus entries are computed
/// only in the rows of the *near* candidates (those the bound did not clear, and every node of a
/// set); the others are tested with the norms alone (one number per pair instead of nine). The
/// exact gaps of near candidates are summed as before, in the set's order, so the active sets
/// and forces are those of the full computation bit for bit.
struct Lcp<'c> {
    candidates: &'c [usize],
    normals: &'c [Vector3<f64>],
    gap0: &'c [f64],
    gap_tolerance_mm: f64,
    /// Delassus column k over the candidates, its entries valid in the rows
    /// `near_list[..filled[k]]` (others zero).
    columns: Vec<Option<Vec<f64>>>,
    filled: Vec<usize>,
    /// The last bounds computed, with the set and λ they were computed for (the largest
    /// displacement's test reuses those of the last gaps).
    last_bounds: Option<(Vec<usize>, Vec<f64>, Vec<f64>)>,
    /// The radius of a sphere (none for other heads): the test against the previous solve is
    /// made on spheres of the same radius.
    sphere_radius_mm: Option<f64>,
    /// Half the candidate margin (the largest displacement's check).
    half_margin_mm: f64,
    /// Candidate position of each surface node.
    position_of: &'c [usize],
    /// The previous solve's terms, made at the first test (after the workspace is covered).
    previous: Option<Option<PreviousTerms>>,
    /// Candidates whose gaps are computed exactly, flagged and in the order they became so.
    near: Vec<bool>,
    near_list: Vec<usize>,
    /// The workspace row slot of each candidate (its blocks at 9 × the slot).
    row_slots: Vec<usize>,
    /// G₍candidates, set₎ as workspace by this and earlier solves.
    workspace: &'c mut ContactWorkspace,
}

/// The previous solve seen from this one: per candidate the previous gap's lower bound (NaN if
/// it was not a candidate), the change of its rigid gap g⁰ₘ − g⁰′ₘ and |nₘ − n′ₘ|; the previous
/// active nodes as (candidate position, |λ′|, |nₖ − n′ₖ|).
struct PreviousTerms {
    gap_lower_mm: Vec<f64>,
    rigid_change_mm: Vec<f64>,
    normal_change: Vec<f64>,
    forces: Vec<(usize, f64, f64)>,
}

/// Dₘₖ = nₘᵀ Gₘⱼ nₖ from the 3 × 3 block Gₘⱼ stored column by column ((G)ₖd at 3d + k).
fn delassus_entry(block: &[f64], nm: &Vector3<f64>, nk: &Vector3<f64>) -> f64 {
    let b: &[f64; 9] = block.try_into().expect("a 3 × 3 block");
    let w = |q: usize| 0.0 + b[q] * nk[0] + b[3 + q] * nk[1] + b[6 + q] * nk[2];
    nm[0] * w(0) + nm[1] * w(1) + nm[2] * w(2)
}

/// Relative and absolute slack on the far-candidate bound, beyond the round-off of the exact
/// gap's sum (a few ulps of bₘ), so that a candidate the exact sum would call penetrating is
/// never cleared by the bound.
const BOUND_SLACK: f64 = 1e-9;
const BOUND_SLACK_MM: f64 = 1e-15;
/// Absolute slack of the previous-solve bound: above the round-off of the rigid gaps it takes
/// the difference of (ρ − R at ρ ≈ 30 mm: about 1e-14 mm).
const PREVIOUS_SLACK_MM: f64 = 1e-12;

/// Work per parallel task in the contact solve's dense passes (enough that a task outweighs its
/// scheduling: a few tens of microseconds).
const FILL_COLUMNS_PER_TASK: usize = 16;
const BOUND_ROWS_PER_TASK: usize = 512;
const GAP_ROWS_PER_TASK: usize = 128;

impl<'c> Lcp<'c> {
    fn new(cands: &'c Candidates, workspace: &'c mut ContactWorkspace, gap_tolerance_mm: f64, sphere_radius_mm: Option<f64>) -> Self {
        let n = cands.nodes.len();
        Lcp {
            candidates: &cands.nodes,
            normals: &cands.normals,
            gap0: &cands.gap0_mm,
            gap_tolerance_mm,
            columns: vec![None; n],
            filled: vec![0; n],
            last_bounds: None,
            sphere_radius_mm,
            half_margin_mm: 0.5 * cands.margin_mm,
            position_of: &cands.position_of,
            previous: None,
            near: vec![false; n],
            near_list: Vec::new(),
            row_slots: Vec::new(),
            workspace,
        }
    }

    /// Ensures the compliance between the candidates and `set`, and the Delassus columns of
    /// `set` in the near rows. When some of that compliance is missing, the 1-ring of the set
    /// comes with it (where the patch grows next), built in the same parallel pass. The new
    /// columns come from G₍candidates, set₎ held in [`ContactWorkspace`]:
    /// wₘ = Σ_d (Gₘⱼ)₍·d₎ nₖ,d at each near candidate m, then Dₘₖ = nₘ · wₘ.
    fn prepare(&mut self, compliance: &mut SurfaceCompliance, set: &[usize], pos_of: &[usize]) {
        let surface = compliance.surface;
        let set_nodes: Vec<usize> = set.iter().map(|&k| self.candidates[k]).collect();
        let mut need = set_nodes.clone();
        if !compliance.has_between(self.candidates, &need) {
            let ring: Vec<usize> =
                need.iter().flat_map(|&j| surface.neighbours[j].iter().copied()).filter(|&j| pos_of[j] != usize::MAX).collect();
            need.extend(ring);
            compliance.ensure_between(self.candidates, &need);
        }
        compliance.mark_read(&need);
        self.workspace.cover(compliance, self.candidates, &set_nodes);
        self.row_slots = self.candidates.iter().map(|&i| self.workspace.row(i)).collect();
        self.make_near(set, set);
    }

    /// Computes the Delassus entries of the columns of `set` in the near rows they lack, the
    /// columns in parallel (each entry is computed alone, so the values do not depend on the
    /// threads).
    fn fill(&mut self, set: &[usize]) {
        let n = self.candidates.len();
        let rows_now = self.near_list.len();
        let mut todo: Vec<(usize, Vec<f64>)> = set
            .iter()
            .filter(|&&k| self.filled[k] < rows_now)
            .map(|&k| (k, self.columns[k].take().unwrap_or_else(|| vec![0.0; n])))
            .collect();
        let (filled, near_list, row_slots, normals, candidates) = (&self.filled, &self.near_list, &self.row_slots, self.normals, self.candidates);
        let workspace: &ContactWorkspace = self.workspace;
        todo.par_iter_mut().with_min_len(FILL_COLUMNS_PER_TASK).for_each(|(k, column)| {
            let nk = normals[*k];
            let blocks = workspace.blocks_of(candidates[*k]);
            for &m in &near_list[filled[*k]..] {
                let at = 9 * row_slots[m];
                column[m] = delassus_entry(&blocks[at..at + 9], &normals[m], &nk);
            }
        });
        for (k, column) in todo {
            self.columns[k] = Some(column);
            self.filled[k] = rows_now;
        }
    }

    /// Cholesky factor of D restricted to `set` (dense, faer).
    fn factor(&self, set: &[usize]) -> Result<DelassusFactor, ContactError> {
        let m = set.len();
        DelassusFactor::new(Mat::<f64>::from_fn(m, m, |r, s| self.columns[set[s]].as_ref().expect("prepared")[set[r]]))
    }

    /// λ on `set` with every node of the set closed: D_AA λ = −g⁰_A, and the factor of D_AA
    /// (none for an empty set).
    fn solve_on(&self, set: &[usize]) -> Result<(Vec<f64>, Option<DelassusFactor>), ContactError> {
        if set.is_empty() {
            return Ok((Vec::new(), None));
        }
        let rhs = Mat::<f64>::from_fn(set.len(), 1, |r, _| -self.gap0[set[r]]);
        let factor = self.factor(set)?;
        let z = factor.solve(&rhs);
        Ok(((0..set.len()).map(|r| z[(r, 0)]).collect(), Some(factor)))
    }

    /// bₘ = Σₖ ‖Gₘⱼ‖_F |λₖ| over the set, with its slack: |gₘ − g⁰ₘ| ≤ bₘ at every candidate
    /// (rows in parallel chunks, each row summed in the set's order).
    fn displacement_bounds(&mut self, set: &[usize], lambda: &[f64]) -> Vec<f64> {
        if let Some((last_set, last_lambda, bound)) = &self.last_bounds {
            if last_set == set && last_lambda == lambda {
                return bound.clone();
            }
        }
        let columns: Vec<(&[f32], [f64; 1])> = set.iter().zip(lambda).map(|(&k, &l)| (self.workspace.norms_of(self.candidates[k]), [l.abs()])).collect();
        let sums = self.norm_sums(&columns);
        self.keep_bounds(set, lambda, sums.iter().map(|sum| sum[0]))
    }

    /// Σₖ ‖Gₘⱼ‖_F wₖ at every candidate m for each of K weights of the given columns (norms of a
    /// held column, its K weights), columns in the given order. Summed over the workspace's row
    /// slots, which hold the candidates among others, in parallel chunks of slots, one contiguous
    /// sum per weight so that the inner loop runs on vector lanes; each slot's sum takes the
    /// columns in the same order whatever the chunks, so the values do not depend on the threads.
    fn norm_sums<const K: usize>(&self, columns: &[(&[f32], [f64; K])]) -> Vec<[f64; K]> {
        let slots = self.workspace.row_slots();
        let mut by_slot = vec![[0.0; K]; slots];
        by_slot.par_chunks_mut(BOUND_ROWS_PER_TASK).enumerate().for_each(|(chunk, out)| {
            let first = chunk * BOUND_ROWS_PER_TASK;
            let mut sums = [(); K].map(|_| vec![0.0f64; out.len()]);
            for (norms, weights) in columns {
                let norms = &norms[first..first + out.len()];
                for (sum, &w) in sums.iter_mut().zip(weights) {
                    for (s, &nm) in sum.iter_mut().zip(norms) {
                        *s += f64::from(nm) * w;
                    }
                }
            }
            for (r, slot) in out.iter_mut().enumerate() {
                *slot = std::array::from_fn(|k| sums[k][r]);
            }
        });
        self.row_slots.iter().map(|&r| by_slot[r]).collect()
    }

    /// The bounds bₘ from their sums Σₖ ‖Gₘⱼ‖_F |λₖ| with the slack, kept for the set and λ.
    fn keep_bounds(&mut self, set: &[usize], lambda: &[f64], sums: impl Iterator<Item = f64>) -> Vec<f64> {
        let bound: Vec<f64> = sums.map(|sum| sum * (1.0 + BOUND_SLACK) + BOUND_SLACK_MM).collect();
        self.last_bounds = Some((set.to_vec(), lambda.to_vec(), bound.clone()));
        bound
    }

    /// Makes the candidates `rows` near and computes their entries in the columns of `set`.
    fn make_near(&mut self, rows: &[usize], set: &[usize]) {
        for &m in rows {
            if !self.near[m] {
                self.near[m] = true;
                self.near_list.push(m);
            }
        }
        self.fill(set);
    }

    /// Gaps of the candidates, g = g⁰ + D λ (λ on `set`): exact in the near rows, after making
    /// near every candidate the bound does not clear; elsewhere the lower bound g⁰ₘ − bₘ, which
    /// is at least −tolerance (those candidates cannot penetrate).
    fn gaps(&mut self, set: &[usize], lambda: &[f64]) -> Vec<f64> {
        let (bound, since_previous) = match self.lower_bounds_from_previous(set, lambda) {
            Some((bound, lower)) => (bound, Some(lower)),
            None => (self.displacement_bounds(set, lambda), None),
        };
        let mut g: Vec<f64> = self.gap0.iter().zip(&bound).map(|(g0, b)| g0 - b).collect();
        if let Some(lower) = &since_previous {
            for (gm, &l) in g.iter_mut().zip(lower) {
                *gm = gm.max(l);
            }
        }
        let uncleared: Vec<usize> = (0..self.candidates.len()).filter(|&m| !self.near[m] && g[m] < -self.gap_tolerance_mm).collect();
        self.make_near(&uncleared, set);
        self.exact_gaps_into(&self.near_list, set, lambda, &mut g);
        g
    }

    /// gₘ = g⁰ₘ + Σₖ Dₘₖ λₖ written into `gaps` at the near candidates `rows`, each summed in
    /// the set's order (chunks of rows in parallel).
    fn exact_gaps_into(&self, rows: &[usize], set: &[usize], lambda: &[f64], gaps: &mut [f64]) {
        let columns: Vec<(&[f64], f64)> = set.iter().zip(lambda).map(|(&k, &l)| (&self.columns[k].as_ref().expect("prepared")[..], l)).collect();
        let exact: Vec<f64> = rows
            .par_chunks(GAP_ROWS_PER_TASK)
            .flat_map_iter(|rows| {
                let mut sums: Vec<f64> = rows.iter().map(|&m| self.gap0[m]).collect();
                for (col, l) in &columns {
                    for (sum, &m) in sums.iter_mut().zip(rows) {
                        *sum += col[m] * l;
                    }
                }
                sums
            })
            .collect();
        for (&m, value) in rows.iter().zip(exact) {
            gaps[m] = value;
        }
    }

    /// The previous solve's terms for this one, if the workspace holds a previous solve on a
    /// sphere of the same radius whose active nodes are all candidates here.
    fn previous_terms(&self) -> Option<PreviousTerms> {
        let radius = self.sphere_radius_mm?;
        let previous = self.workspace.previous.as_ref().filter(|p| p.radius_mm == radius)?;
        let n_surface = previous.gap_lower_mm.len();
        if self.position_of.len() != n_surface {
            return None;
        }
        let normal_change: Vec<f64> = self
            .candidates
            .iter()
            .zip(self.normals)
            .map(|(&i, n)| if previous.gap_lower_mm[i].is_nan() { 0.0 } else { (n - previous.normal[i]).norm() })
            .collect();
        let mut forces = Vec::with_capacity(previous.forces.len());
        for &(node, force) in &previous.forces {
            let k = self.position_of[node];
            if k == usize::MAX {
                return None;
            }
            forces.push((k, force.abs(), normal_change[k]));
        }
        Some(PreviousTerms {
            gap_lower_mm: self.candidates.iter().map(|&i| previous.gap_lower_mm[i]).collect(),
            rigid_change_mm: self.candidates.iter().zip(self.gap0).map(|(&i, g0)| g0 - previous.gap0_mm[i]).collect(),
            normal_change,
            forces,
        })
    }

    /// Lower bounds of the gaps from the previous solve (none without one). With λ, n and g here
    /// and λ′, n′ and a lower bound L′ ≤ g′ there (λ zero off each set):
    ///   gₘ − g′ₘ = (g⁰ₘ − g⁰′ₘ) + Σₖ Dₘₖ(λₖ − λ′ₖ) + Σₖ (Dₘₖ − D′ₘₖ) λ′ₖ,
    /// with the rigid gaps' change known exactly, |Dₘₖ| ≤ ‖Gₘⱼ‖_F and
    /// |Dₘₖ − D′ₘₖ| ≤ ‖Gₘⱼ‖_F (|nₘ − n′ₘ| + |nₖ − n′ₖ|), so
    ///   gₘ ≥ L′ₘ + (g⁰ₘ − g⁰′ₘ) − Σₖ ‖Gₘⱼ‖_F (|λₖ − λ′ₖ| + λ′ₖ|nₖ − n′ₖ|) − |nₘ − n′ₘ| Σₖ ‖Gₘⱼ‖_F λ′ₖ.
    /// Between the Newton iterates of one pose the head moves by micrometres and the forces
    /// barely change, so this clears the open candidates inside the rigid overlap, where
    /// g⁰ₘ − bₘ cannot. Needs every previous active node's column held (else none). Returns
    /// the bounds bₘ too ([`Self::displacement_bounds`], the same numbers), from the same pass.
    fn lower_bounds_from_previous(&mut self, set: &[usize], lambda: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        if self.previous.is_none() {
            self.previous = Some(self.previous_terms());
        }
        let terms = self.previous.as_ref()?.as_ref()?;
        if terms.forces.iter().any(|&(k, _, _)| !self.workspace.holds_column(self.candidates[k])) {
            return None;
        }
        // The union of both sets: (candidate, λ here, λ′, |nₖ − n′ₖ|), this set's nodes first.
        let mut union: Vec<(usize, f64, f64, f64)> = set.iter().zip(lambda).map(|(&k, &l)| (k, l, 0.0, 0.0)).collect();
        let slot_of: std::collections::HashMap<usize, usize> = set.iter().enumerate().map(|(w, &k)| (k, w)).collect();
        for &(k, force, change) in &terms.forces {
            match slot_of.get(&k) {
                Some(&w) => (union[w].2, union[w].3) = (force, change),
                None => union.push((k, 0.0, force, change)),
            }
        }
        // Per column its weights: |λ| (the bounds bₘ), w₁ = |λ − λ′| + λ′|Δn| and w₂ = λ′; the
        // set's columns first, in the set's order, so that bₘ is summed as in
        // `displacement_bounds` (the others add zeros to it).
        let columns: Vec<(&[f32], [f64; 3])> = union
            .iter()
            .map(|&(k, now, before, change)| (self.workspace.norms_of(self.candidates[k]), [now.abs(), (now - before).abs() + before * change, before]))
            .collect();
        let sums = self.norm_sums(&columns);
        let lower = (0..self.candidates.len())
            .map(|m| {
                let before = terms.gap_lower_mm[m];
                if before.is_nan() {
                    return f64::NEG_INFINITY;
                }
                let rigid = terms.rigid_change_mm[m];
                let change = sums[m][1] + terms.normal_change[m] * sums[m][2];
                before + rigid - change * (1.0 + BOUND_SLACK) - BOUND_SLACK * (before.abs() + rigid.abs()) - PREVIOUS_SLACK_MM
            })
            .collect();
        Some((self.keep_bounds(set, lambda, sums.iter().map(|sum| sum[0])), lower))
    }

    /// Leaves this solve in the workspace for the next one's test of far candidates (spheres).
    fn record(&mut self, set: &[usize], lambda: &[f64], gaps: &[f64]) {
        let Some(radius) = self.sphere_radius_mm else {
            self.workspace.previous = None;
            return;
        };
        let n_surface = self.position_of.len();
        let mut gap_lower_mm = vec![f64::NAN; n_surface];
        let mut gap0_mm = vec![f64::NAN; n_surface];
        let mut normal = vec![Vector3::zeros(); n_surface];
        for (m, &i) in self.candidates.iter().enumerate() {
            gap_lower_mm[i] = gaps[m];
            gap0_mm[i] = self.gap0[m];
            normal[i] = self.normals[m];
        }
        let forces = set.iter().zip(lambda).map(|(&k, &l)| (self.candidates[k], l)).collect();
        self.workspace.previous = Some(PreviousSolve { radius_mm: radius, gap_lower_mm, gap0_mm, normal, forces });
    }

    /// The largest normal surface displacement among the candidates, maxₘ |gₘ − g⁰ₘ| = |nₘ·uₘ|,
    /// for the half-margin check: exact over the near candidates, and a far candidate counts with
    /// its bound bₘ unless that exceeds half the margin, when its exact value is computed. So the
    /// answer is an upper bound, exact whenever it exceeds half the margin, and the check decides
    /// as the exact maximum would.
    fn max_displacement_mm(&mut self, set: &[usize], lambda: &[f64], gaps: &mut [f64]) -> f64 {
        let exact_max = |lcp: &Self, gaps: &[f64]| lcp.near_list.iter().map(|&m| (gaps[m] - lcp.gap0[m]).abs()).fold(0.0, f64::max);
        let bound = self.displacement_bounds(set, lambda);
        let rows: Vec<usize> = (0..self.candidates.len()).filter(|&m| !self.near[m] && bound[m] > self.half_margin_mm).collect();
        if !rows.is_empty() {
            let first_new = self.near_list.len();
            self.make_near(&rows, set);
            self.exact_gaps_into(&self.near_list[first_new..], set, lambda, gaps);
        }
        let far_max = (0..self.candidates.len()).filter(|&m| !self.near[m]).map(|m| bound[m]).fold(0.0, f64::max);
        exact_max(self, gaps).max(far_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::tests::box_mesh;
    use crate::fe::{ElasticBody, Material};

    const MATERIAL: Material = Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 };

    /// An 8 × 8 × 3 mm block of 16 × 16 × 6 cells of the test material, factorised, with its
    /// top as the articular surface.
    struct Block {
        body: ElasticBody,
        surface: ArticularSurface,
        store: ComplianceStore,
    }

    impl Block {
        fn new() -> Self {
            let mesh = box_mesh([16, 16, 6], [8.0, 8.0, 3.0]);
            let body = ElasticBody::new(&mesh, &MATERIAL).unwrap();
            let surface = ArticularSurface::new(&mesh);
            let store = ComplianceStore::new(&surface);
            Self { body, surface, store }
        }

        fn compliance(&self) -> SurfaceCompliance<'_> {
            SurfaceCompliance::new(&self.body, &self.surface, &self.store)
        }
    }

    /// A sphere of radius 40 mm pressed 0.05 mm into the flat top of a block, off-centre so no
    /// symmetry hides an error in the lateral terms.
    fn pressed_state(compliance: &mut SurfaceCompliance, centre: Vector3<f64>) -> ContactState {
        solve_contact(compliance, centre, 40.0, &[], &ContactSettings::default()).unwrap()
    }

    #[test]
    fn contact_solution_is_complementary_and_penetration_free() {
        let block = Block::new();
        let (body, surface) = (&block.body, &block.surface);
        let mut compliance = block.compliance();
        let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05);
        let state = pressed_state(&mut compliance, centre);
        assert!(state.active.len() > 5);
        assert!(state.node_force_n.iter().all(|&l| l > 0.0));
        // Gap of every surface node with the full displacement field: ≥ −tolerance, and zero
        // on the active set (complementarity).
        let u = body.displacements_mm(&state.nodal_forces_on_glenoid(&surface));
        for (i, &g) in surface.mesh_nodes.iter().enumerate() {
            let x = surface.positions_mm[i];
            let n = (x - centre).normalize();
            let gap = (x - centre).norm() - 40.0 + n.dot(&Vector3::from(u[g]));
            assert!(gap > -1e-9, "node {i} penetrates by {gap}");
            if state.active.contains(&i) {
                assert!(gap.abs() < 1e-9, "active node {i} has gap {gap}");
            }
        }
    }

    #[test]
    fn head_force_and_stiffness_match_finite_differences_of_the_energy() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05);
        let state = pressed_state(&mut compliance, centre);
        // Central differences with h = 1e-6 mm: small enough that no node changes status
        // (checked), large enough that round-off (~1e-16·E/h) stays below 1e-8 relative.
        let h = 1e-6;
        let grad = state.energy_gradient_n;
        let k = state.stiffness_n_per_mm();
        for q in 0..3 {
            let mut e = Vector3::zeros();
            e[q] = h;
            let plus = pressed_state(&mut compliance, centre + e);
            let minus = pressed_state(&mut compliance, centre - e);
            assert_eq!(plus.active, state.active);
            assert_eq!(minus.active, state.active);
            let fd_grad = (plus.energy_nmm - minus.energy_nmm) / (2.0 * h);
            assert!((fd_grad - grad[q]).abs() < 1e-6 * grad.norm(), "∇E[{q}] {} vs FD {fd_grad}", grad[q]);
            let fd_k = (plus.energy_gradient_n - minus.energy_gradient_n) / (2.0 * h);
            for p in 0..3 {
                assert!((fd_k[p] - k[(p, q)]).abs() < 1e-5 * k.norm(), "K[{p},{q}] {} vs FD {}", k[(p, q)], fd_k[p]);
            }
        }
        assert!((k - k.transpose()).norm() < 1e-8 * k.norm(), "stiffness not symmetric: {k}");
    }

    /// A head of any shape at `centre` with `orientation`, and its state.
    fn general_state(compliance: &mut SurfaceCompliance, shape: &HeadShape, orientation: Rotation3<f64>, centre: Vector3<f64>) -> ContactState {
        let head = HeadPose { shape, head_to_glenoid: orientation };
        solve_contact_on(compliance, centre, &head, &[], &ContactSettings::default()).unwrap()
    }

    /// The centre that puts the lowest point of the rotated ellipsoid `depth_mm` below the top of
    /// the block at (x, y): its support function along −z, h(u) = √(uᵀ R diag(a²) Rᵀ u).
    fn ellipsoid_centre(a: [f64; 3], r: &Rotation3<f64>, x: f64, y: f64, depth_mm: f64) -> (Vector3<f64>, Vector3<f64>) {
        let u = r.inverse() * Vector3::new(0.0, 0.0, -1.0);
        let a2 = Vector3::new(a[0] * a[0], a[1] * a[1], a[2] * a[2]);
        let h = u.component_mul(&a2).dot(&u).sqrt();
        let centre = Vector3::new(x, y, 3.0 + h - depth_mm);
        // The support point, where the normal is −z: s = diag(a²) u / h (head axes).
        (centre, centre + r * (u.component_mul(&a2) / h))
    }

    /// Force, stiffness and contact moment of a rotated ellipsoid and of a sphere mesh match
    /// central differences (h = 1e-6 mm, as for the sphere above; no node changes status,
    /// checked; the stiffness tolerance 1e-5 as there, the moment gradient's 1e-5 of |∂M/∂c|).
    #[test]
    fn general_heads_force_stiffness_and_moment_match_finite_differences() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)), 0.7);
        let axes = [36.0, 44.0, 40.0];
        let (ell_centre, _) = ellipsoid_centre(axes, &r, 4.1, 3.9, 0.05);
        let (v, t) = head_shape::icosphere(40.0, 6);
        let mesh = HeadShape::Mesh(std::sync::Arc::new(MeshHead::new(&v, &t).unwrap()));
        let cases = [
            (HeadShape::Ellipsoid { semi_axes_mm: axes }, r, ell_centre),
            (mesh, r, Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05)),
        ];
        for (shape, orientation, centre) in &cases {
            let state = general_state(&mut compliance, shape, *orientation, *centre);
            assert!(state.active.len() > 5);
            let (k, dm) = (state.stiffness_n_per_mm(), state.moment_gradient_n);
            let h = 1e-6;
            for q in 0..3 {
                let mut e = Vector3::zeros();
                e[q] = h;
                let plus = general_state(&mut compliance, shape, *orientation, centre + e);
                let minus = general_state(&mut compliance, shape, *orientation, centre - e);
                assert_eq!(plus.active, state.active);
                assert_eq!(minus.active, state.active);
                let fd_grad = (plus.energy_nmm - minus.energy_nmm) / (2.0 * h);
                let grad = state.energy_gradient_n;
                assert!((fd_grad - grad[q]).abs() < 1e-6 * grad.norm(), "{shape:?}: ∇E[{q}] {} vs FD {fd_grad}", grad[q]);
                let fd_k = (plus.energy_gradient_n - minus.energy_gradient_n) / (2.0 * h);
                let err = (fd_k - k.column(q)).norm() / k.norm();
                assert!(err < 1e-5, "K column {q}: {} vs FD {fd_k} ({err:e})", k.column(q));
                let fd_m = (plus.moment_on_head_nmm - minus.moment_on_head_nmm) / (2.0 * h);
                let err = (fd_m - dm.column(q)).norm() / dm.norm();
                assert!(err < 1e-5, "∂M/∂c column {q}: {} vs FD {fd_m} ({err:e})", dm.column(q));
            }
        }
    }

    /// An ellipsoid with equal semi-axes is the sphere through the general path: same active
    /// set, forces to 1e-9 relative (round-off of the projection), no moment.
    #[test]
    fn ellipsoid_with_equal_axes_reproduces_the_sphere_contact() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05);
        let sphere = pressed_state(&mut compliance, centre);
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)), 0.7);
        let ell = general_state(&mut compliance, &HeadShape::Ellipsoid { semi_axes_mm: [40.0; 3] }, r, centre);
        assert_eq!(ell.active, sphere.active);
        let scale = sphere.node_force_n.iter().copied().fold(0.0, f64::max);
        for (a, b) in ell.node_force_n.iter().zip(&sphere.node_force_n) {
            assert!((a - b).abs() < 1e-9 * scale, "{a} vs {b}");
        }
        assert!((ell.stiffness_n_per_mm() - sphere.stiffness_n_per_mm()).norm() < 1e-8 * sphere.stiffness_n_per_mm().norm());
        assert!(ell.moment_on_head_nmm.norm() < 1e-9 * scale * 40.0);
    }

    /// An ellipsoid pressed off its axes onto the flat block: the contact force passes through
    /// the support point p (where the normal is −z), so its moment about the centre is
    /// (p − c) × F_head, computed by hand from the support function. The patch (radius ≈ 1.5 mm)
    /// is not a point: its centre of pressure lies off p by O(a²·∂κ) ~ 0.1 % of the arm; 1 %.
    #[test]
    fn off_axis_ellipsoid_moment_is_r_cross_f() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let axes = [30.0, 40.0, 45.0];
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 30f64.to_radians());
        // Centre placed so that the support point, off the centre by several mm, is at (4, 4).
        let (c0, s0) = ellipsoid_centre(axes, &r, 4.0, 4.0, 0.05);
        let shift = Vector3::new(s0.x - 4.0, s0.y - 4.0, 0.0);
        let (centre, support) = (c0 - shift, s0 - shift);
        let state = general_state(&mut compliance, &HeadShape::Ellipsoid { semi_axes_mm: axes }, r, centre);
        let expected = (support - centre).cross(&state.force_on_head_n());
        let arm = (support - centre).xy().norm();
        assert!(arm > 5.0, "the force should pass well off the centre: {arm} mm");
        let err = (state.moment_on_head_nmm - expected).norm() / expected.norm();
        assert!(err < 0.01, "moment {} vs (p − c) × F {} ({err:e})", state.moment_on_head_nmm, expected);
    }

    /// A sphere mesh (level-6 icosphere, R 40 mm, mean edge 0.8 mm) through parry and the quadric
    /// patches reproduces the closed-form sphere: contact force and peak node force within 0.5 %
    /// (the issue asks 2 %), the same contact nodes give the area.
    #[test]
    fn sphere_mesh_reproduces_the_sphere_contact() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05);
        let sphere = pressed_state(&mut compliance, centre);
        let (v, t) = head_shape::icosphere(40.0, 6);
        let mesh = HeadShape::Mesh(std::sync::Arc::new(MeshHead::new(&v, &t).unwrap()));
        let m = general_state(&mut compliance, &mesh, Rotation3::identity(), centre);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let peak = |s: &ContactState| s.node_force_n.iter().copied().fold(0.0, f64::max);
        let area = |s: &ContactState| s.active.iter().map(|&i| block.surface.tributary_area_mm2[i]).sum::<f64>();
        assert!(rel(m.force_on_head_n().norm(), sphere.force_on_head_n().norm()) < 0.005);
        assert!(rel(peak(&m), peak(&sphere)) < 0.005, "peak {} vs {}", peak(&m), peak(&sphere));
        assert!(rel(area(&m), area(&sphere)) < 0.02, "area {} vs {}", area(&m), area(&sphere));
    }

    /// The state of the LCP on every candidate within `margin_mm`, without the working margin.
    fn state_on_all_candidates(compliance: &mut SurfaceCompliance, centre: Vector3<f64>, margin_mm: f64) -> ContactState {
        let cands = Candidates::find(compliance.surface, centre, 40.0, margin_mm);
        let mut workspace = ContactWorkspace::new();
        let mut lcp = Lcp::new(&cands, &mut workspace, 1e-10, Some(40.0));
        let solution = solve_lcp(compliance, &mut lcp, &cands.position_of, &[], 1e-10).unwrap();
        assemble_state(compliance, &mut lcp, &cands, solution, centre, 40.0, Geometry::Sphere).unwrap()
    }

    /// The working margin (2.5 × the deepest rigid penetration) leaves out only nodes that stay
    /// open: the same active set as the LCP on every node within the 0.5 mm margin, and forces and
    /// stiffness equal to round-off (1e-12 relative: the same linear system on the same set, the
    /// Delassus entries computed the same way).
    #[test]
    fn the_working_margin_changes_no_contact() {
        let block = Block::new();
        let mut compliance = block.compliance();
        for depth in [0.01, 0.05, 0.12] {
            let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - depth);
            let narrowed = pressed_state(&mut compliance, centre);
            let full = state_on_all_candidates(&mut compliance, centre, 0.5);
            assert_eq!(narrowed.active, full.active, "depth {depth}");
            let scale = full.node_force_n.iter().copied().fold(0.0, f64::max);
            for (a, b) in narrowed.node_force_n.iter().zip(&full.node_force_n) {
                assert!((a - b).abs() <= 1e-12 * scale, "depth {depth}: {a} vs {b}");
            }
            let k = full.stiffness_n_per_mm();
            assert!((narrowed.stiffness_n_per_mm() - k).norm() <= 1e-12 * k.norm(), "depth {depth}");
        }
    }

    /// Solves through one workspace (compliance held from earlier solves, a repeated centre answered
    /// by the last state) give what a fresh solve gives, bit for bit: the held values are copies.
    #[test]
    fn a_workspace_changes_no_bit_of_a_solve() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let mut workspace = ContactWorkspace::new();
        let head = HeadShape::Sphere { radius_mm: 40.0 };
        let pose = HeadPose { shape: &head, head_to_glenoid: Rotation3::identity() };
        let settings = ContactSettings::default();
        let centres = [(4.1, 3.9, 0.05), (4.3, 3.8, 0.06), (4.3, 3.8, 0.06), (3.2, 4.6, 0.04), (4.1, 3.9, 0.05)];
        let mut warm = Vec::new();
        for (x, y, depth) in centres {
            let centre = Vector3::new(x, y, 3.0 + 40.0 - depth);
            let reused = solve_contact_on_with(&mut compliance, &mut workspace, centre, &pose, &warm, &settings).unwrap();
            let fresh = pressed_state(&mut compliance, centre);
            assert_eq!(reused.active, fresh.active);
            assert_eq!(reused.node_force_n, fresh.node_force_n);
            assert_eq!(reused.stiffness_n_per_mm(), fresh.stiffness_n_per_mm());
            assert_eq!(reused.energy_gradient_n, fresh.energy_gradient_n);
            warm = reused.active.clone();
        }
        assert_eq!(workspace.repeated_solves, 1, "the third centre repeats the second");
    }

    /// Exact gaps of every candidate from the store's blocks: gₘ = g⁰ₘ + nₘ·Σₖ Gₘⱼ nₖ λₖ.
    fn exact_gaps(compliance: &SurfaceCompliance, cands: &Candidates, set: &[usize], lambda: &[f64]) -> Vec<f64> {
        (0..cands.nodes.len())
            .map(|m| {
                let u: Vector3<f64> =
                    set.iter().zip(lambda).map(|(&k, &l)| compliance.block(cands.nodes[m], cands.nodes[k]) * cands.normals[k] * l).sum();
                cands.gap0_mm[m] + cands.normals[m].dot(&u)
            })
            .collect()
    }

    /// The far candidates the bounds clear (no Delassus entries computed) are open by the exact
    /// gap, which lies above the reported lower bound; the near ones carry the exact gap; and the
    /// largest displacement is an upper bound of the exact one that decides the half-margin check
    /// as the exact one does (round-off: 1e-12 of the largest displacement).
    #[test]
    fn the_far_candidate_bound_clears_only_open_nodes() {
        let block = Block::new();
        let mut compliance = block.compliance();
        for depth in [0.02, 0.08] {
            let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - depth);
            let cands = Candidates::find(compliance.surface, centre, 40.0, 0.5);
            let mut workspace = ContactWorkspace::new();
            let mut lcp = Lcp::new(&cands, &mut workspace, 1e-10, Some(40.0));
            let solution = solve_lcp(&mut compliance, &mut lcp, &cands.position_of, &[], 1e-10).unwrap();
            let exact = exact_gaps(&compliance, &cands, &solution.set, &solution.lambda);
            let largest = (0..exact.len()).map(|m| (exact[m] - cands.gap0_mm[m]).abs()).fold(0.0, f64::max);
            let tolerance = 1e-12 * largest;
            let cleared = (0..exact.len()).filter(|&m| !lcp.near[m]).count();
            assert!(cleared > 0, "depth {depth}: the bound cleared no candidate");
            for m in 0..exact.len() {
                if lcp.near[m] {
                    assert!((solution.gaps_mm[m] - exact[m]).abs() <= tolerance, "depth {depth}: near gap");
                } else {
                    assert!(exact[m] >= -1e-10 && solution.gaps_mm[m] <= exact[m] + tolerance, "depth {depth}: cleared gap");
                }
            }
            let mut gaps = solution.gaps_mm.clone();
            let reported = lcp.max_displacement_mm(&solution.set, &solution.lambda, &mut gaps);
            assert!(reported >= largest - tolerance, "depth {depth}: {reported} below {largest}");
            assert_eq!(reported <= 0.25, largest <= 0.25, "depth {depth}: the half-margin check decides otherwise");
            if reported > 0.25 {
                assert!((reported - largest).abs() <= tolerance, "depth {depth}: above half the margin it is exact");
            }
        }
    }

    /// The bound from the previous solve (a neighbouring Newton iterate through the same
    /// workspace) clears candidates the norm bound alone leaves near, and every candidate it
    /// clears is open by the exact gap; the forces are those of a fresh solve bit for bit.
    #[test]
    fn the_previous_solve_clears_more_far_candidates_and_only_open_ones() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let first = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.06);
        let mut workspace = ContactWorkspace::new();
        let settings = ContactSettings::default();
        let head = HeadShape::Sphere { radius_mm: 40.0 };
        let pose = HeadPose { shape: &head, head_to_glenoid: Rotation3::identity() };
        let before = solve_contact_on_with(&mut compliance, &mut workspace, first, &pose, &[], &settings).unwrap();
        assert!(workspace.previous.is_some(), "a sphere's solve is kept for the next");
        for step in [1e-4, 1e-3] {
            let centre = first + Vector3::new(step, -0.5 * step, step);
            let cands = Candidates::find(compliance.surface, centre, 40.0, 0.5).below(0.15);
            let near_rows = |workspace: &mut ContactWorkspace, compliance: &mut SurfaceCompliance| {
                let mut lcp = Lcp::new(&cands, workspace, 1e-10, Some(40.0));
                let solution = solve_lcp(compliance, &mut lcp, &cands.position_of, &before.active, 1e-10).unwrap();
                let near: Vec<bool> = lcp.near.clone();
                (solution, near)
            };
            let (alone, near_alone) = near_rows(&mut ContactWorkspace::new(), &mut compliance);
            let mut held = ContactWorkspace::new();
            solve_contact_on_with(&mut compliance, &mut held, first, &pose, &[], &settings).unwrap();
            let (with_previous, near_with) = near_rows(&mut held, &mut compliance);
            assert_eq!(alone.set, with_previous.set, "step {step}");
            assert_eq!(alone.lambda, with_previous.lambda, "step {step}");
            let count = |near: &[bool]| near.iter().filter(|&&n| n).count();
            assert!(count(&near_with) < count(&near_alone), "step {step}: {} near rows, {} without the previous solve", count(&near_with), count(&near_alone));
            let exact = exact_gaps(&compliance, &cands, &with_previous.set, &with_previous.lambda);
            for m in 0..exact.len() {
                if !near_with[m] {
                    assert!(exact[m] >= -1e-10 && with_previous.gaps_mm[m] <= exact[m] + 1e-12, "step {step}: cleared gap");
                }
            }
        }
    }

    /// Rows dropped from the workspace (holes), columns added while they are out, and the rows
    /// asked for again: every held block and norm is the store's, bit for bit.
    #[test]
    fn workspace_rows_dropped_and_taken_back_hold_the_stores_blocks() {
        let block = Block::new();
        let mut compliance = block.compliance();
        let mut workspace = ContactWorkspace::new();
        let all: Vec<usize> = (0..compliance.surface.len()).step_by(4).take(60).collect();
        assert_eq!(all.len(), 60);
        let check = |workspace: &ContactWorkspace, compliance: &SurfaceCompliance, rows: &[usize], cols: &[usize]| {
            for &j in cols {
                let (blocks, norms) = (workspace.blocks_of(j), workspace.norms_of(j));
                for &i in rows {
                    let r = workspace.row(i);
                    let g = compliance.block(i, j);
                    assert_eq!(&blocks[9 * r..9 * r + 9], g.as_slice());
                    assert_eq!(norms[r], workspace::round_up_to_f32(g.norm()));
                    assert!(f64::from(norms[r]) >= g.norm());
                }
            }
        };
        // Holes without compaction (step 2), rows taken back (3), more than half dropped: compacted (5).
        let steps: [(&[usize], &[usize]); 6] = [
            (&all[..40], &all[..10]),
            (&all[20..40], &all[5..20]),
            (&all[..50], &all[..20]),
            (&all, &all[10..30]),
            (&all[45..50], &all[25..35]),
            (&all, &all[30..40]),
        ];
        for (rows, cols) in steps {
            compliance.ensure_between(rows, cols);
            workspace.cover(&mut compliance, rows, cols);
            check(&workspace, &compliance, rows, cols);
        }
        // G_AA of a set, then of an empty set (a head out of contact after one in contact: this
        // panicked on a sweep of the 2 kg frontal lift started at 60°), then of the set again.
        let set = &all[30..40];
        let square = workspace.square(set).to_vec();
        assert_eq!(square.len(), 9 * set.len() * set.len());
        assert!(workspace.square(&[]).is_empty());
        assert_eq!(workspace.square(set), &square[..]);
    }

    #[test]
    fn force_and_stiffness_in_a_rotated_frame_match_finite_differences() {
        let block = Block::new();
        let mut compliance = block.compliance();
        // Q: glenoid axes → another frame, a rotation about a skew axis; c′ = Q c in that frame.
        let q = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)), 0.7);
        let centre = Vector3::new(4.1, 3.9, 3.0 + 40.0 - 0.05);
        let state = pressed_state(&mut compliance, centre);
        let (force, stiffness) = state.force_and_stiffness_in(&q);
        assert!((force - q * state.force_on_head_n()).norm() < 1e-12 * force.norm());
        // Central differences of F′(c′) = Q F_head(Qᵀ c′) along the axes of the rotated frame;
        // h = 1e-6 mm and the tolerance 1e-5 as in the unrotated stiffness test above (no node
        // changes status, checked).
        let h = 1e-6;
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let plus = pressed_state(&mut compliance, centre + q.inverse() * e);
            let minus = pressed_state(&mut compliance, centre - q.inverse() * e);
            assert_eq!(plus.active, state.active);
            assert_eq!(minus.active, state.active);
            let fd = -(plus.force_and_stiffness_in(&q).0 - minus.force_and_stiffness_in(&q).0) / (2.0 * h);
            let err = (fd - stiffness.column(k)).norm() / stiffness.norm();
            assert!(err < 1e-5, "column {k}: K′ {:?} vs FD {fd:?} ({err:e})", stiffness.column(k));
        }
    }
}
