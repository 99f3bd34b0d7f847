//! Linear elasticity of the glenoid implant: linear tetrahedra, sparse assembly, one
//! Cholesky factorisation per mesh (faer). Knows nothing of contact or muscles.
//!
//! Small-strain isotropic elasticity, σ = λ tr(ε) I + 2μ ε with
//! λ = Eν/((1+ν)(1−2ν)), μ = E/(2(1+ν)). For a linear tetrahedron the shape-function
//! gradients ∇N_a are constant, and the element stiffness block between nodes a and b is
//!
//! ```text
//! K_ab = V [ λ ∇N_a ∇N_bᵀ + μ ∇N_b ∇N_aᵀ + μ (∇N_a·∇N_b) I ]      (3×3)
//! ```
//!
//! Nodes of the back face are bonded to rigid bone: their degrees of freedom are removed,
//! so the assembled matrix over the free DOFs is symmetric positive definite and is
//! factorised once (`K = L Lᵀ`); every later load case is two triangular solves.

use std::time::Instant;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Par, Side};
use rayon::prelude::*;

use crate::mesh::GlenoidMesh;

mod forward;
mod ordering;
pub use forward::ForwardSolution;
use forward::EliminationTree;

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Material {
    pub young_modulus_mpa: f64,
    pub poisson_ratio: f64,
}

impl Material {
    /// Lamé constants (λ, μ) in MPa.
    pub fn lame_mpa(&self) -> (f64, f64) {
        let (e, nu) = (self.young_modulus_mpa, self.poisson_ratio);
        (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FeError {
    #[error("element {element} (1-based) has non-positive volume {volume_mm3:e} mm³: the mesh is inverted or degenerate")]
    BadElement { element: usize, volume_mm3: f64 },
    #[error("the stiffness matrix could not be factorised ({0}); is the implant fixed on its back face?")]
    Factorisation(String),
    #[error("no free degree of freedom: every node is fixed")]
    NothingFree,
}

/// Timings and sizes of building the elastic body, for the solver record.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct FeStats {
    pub free_dofs: usize,
    pub stiffness_nonzeros: usize,
    pub assembly_s: f64,
    pub factorisation_s: f64,
    /// The fill-reducing ordering kept and the entries of its Cholesky factor.
    pub ordering: &'static str,
    pub factor_nonzeros: usize,
}

/// The factorised glenoid: maps nodal forces to nodal displacements, u = K⁻¹ f.
pub struct ElasticBody {
    /// First free DOF of each node (`3·k`), or `None` for a fixed node.
    free_dof_of_node: Vec<Option<usize>>,
    n_free: usize,
    /// The Cholesky factor L (K = L Lᵀ after a fill-reducing permutation): its structure and
    /// its values. Held apart (not as faer's `Llt`) so that each solve can say how parallel
    /// it may be (`solve_in_place_with`).
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    tree: EliminationTree,
    pub stats: FeStats,
}

/// A 64-bit hash of a sequence of words: FNV-1a (offset basis 0xcbf29ce484222325, prime
/// 0x100000001b3) applied to each 8-byte word whole, then one final avalanche (SplitMix64's). Stable
/// across platforms and Rust versions (unlike `std`'s `DefaultHasher`), fast on large arrays, not
/// cryptographic: it detects changed inputs and damaged files, not forgeries.
pub fn hash_words(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        h = (h ^ w).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// Shape-function gradients (mm⁻¹) and volume (mm³) of a linear tetrahedron.
/// With J = [x1−x0, x2−x0, x3−x0], the gradients of N1..N3 are the rows of J⁻¹ and
/// ∇N0 = −(∇N1 + ∇N2 + ∇N3); V = det J / 6.
pub fn tet_gradients(x: &[[f64; 3]; 4]) -> ([[f64; 3]; 4], f64) {
    let j = nalgebra::Matrix3::from_fn(|r, c| x[c + 1][r] - x[0][r]);
    let det = j.determinant();
    let inv = j.try_inverse().unwrap_or_else(nalgebra::Matrix3::zeros);
    let mut grads = [[0.0; 3]; 4];
    for a in 1..4 {
        for d in 0..3 {
            grads[a][d] = inv[(a - 1, d)];
        }
    }
    for d in 0..3 {
        grads[0][d] = -(grads[1][d] + grads[2][d] + grads[3][d]);
    }
    (grads, det / 6.0)
}

/// The 12×12 stiffness of one linear tetrahedron, node-major (row 3a+i, column 3b+j).
pub fn tet_stiffness(x: &[[f64; 3]; 4], material: &Material) -> ([[f64; 12]; 12], f64) {
    let (lambda, mu) = material.lame_mpa();
    let (g, volume) = tet_gradients(x);
    let mut k = [[0.0; 12]; 12];
    for a in 0..4 {
        for b in 0..4 {
            let dot = g[a][0] * g[b][0] + g[a][1] * g[b][1] + g[a][2] * g[b][2];
            for i in 0..3 {
                for j in 0..3 {
                    let mut v = lambda * g[a][i] * g[b][j] + mu * g[a][j] * g[b][i];
                    if i == j {
                        v += mu * dot;
                    }
                    k[3 * a + i][3 * b + j] = volume * v;
                }
            }
        }
    }
    (k, volume)
}

impl ElasticBody {
    /// Assembles the stiffness over the free DOFs (nodes not in `fixed_nodes`) and factorises it.
    pub fn new(mesh: &GlenoidMesh, material: &Material) -> Result<Self, FeError> {
        let t0 = Instant::now();
        let n_nodes = mesh.nodes_mm.len();
        let mut fixed = vec![false; n_nodes];
        for n in mesh.fixed_nodes() {
            fixed[n] = true;
        }
        let mut free_dof_of_node = vec![None; n_nodes];
        let mut n_free = 0;
        for (node, slot) in free_dof_of_node.iter_mut().enumerate() {
            if !fixed[node] {
                *slot = Some(n_free);
                n_free += 3;
            }
        }
        if n_free == 0 {
            return Err(FeError::NothingFree);
        }
        // Local element matrices in parallel, then the lower triangle scattered as triplets
        // (duplicates are summed by faer, which is the assembly sum over elements).
        let element_triplets: Result<Vec<Vec<Triplet<usize, usize, f64>>>, FeError> = mesh
            .tets
            .par_iter()
            .enumerate()
            .map(|(e, tet)| {
                let x = tet.map(|n| mesh.nodes_mm[n]);
                let (k, volume) = tet_stiffness(&x, material);
                if volume <= 0.0 || !volume.is_finite() {
                    return Err(FeError::BadElement { element: e + 1, volume_mm3: volume });
                }
                let mut out = Vec::with_capacity(78);
                for a in 0..4 {
                    let Some(ra) = free_dof_of_node[tet[a]] else { continue };
                    for b in 0..4 {
                        let Some(cb) = free_dof_of_node[tet[b]] else { continue };
                        for i in 0..3 {
                            for j in 0..3 {
                                let (row, col) = (ra + i, cb + j);
                                if row >= col {
                                    out.push(Triplet::new(row, col, k[3 * a + i][3 * b + j]));
                                }
                            }
                        }
                    }
                }
                Ok(out)
            })
            .collect();
        let triplets: Vec<_> = element_triplets?.into_iter().flatten().collect();
        let stiffness = SparseColMat::<usize, f64>::try_new_from_triplets(n_free, n_free, &triplets)
            .map_err(|e| FeError::Factorisation(format!("{e:?}")))?;
        let assembly_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        // Supernodal always, also for small meshes: the partial forward solves walk its supernodes.
        let symbolic_params =
            CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL, ..Default::default() };
        let amd = factorize_symbolic_cholesky(stiffness.symbolic(), Side::Lower, SymmetricOrdering::Amd, symbolic_params)
            .map_err(|e| FeError::Factorisation(format!("{e:?}")))?;
        // The smaller factor of two orderings: faer's approximate minimum degree, and geometric
        // nested dissection of the mesh (`ordering`), which on thin layers cuts shorter separators.
        let (forward, inverse) = ordering::nested_dissection(mesh, &free_dof_of_node, n_free);
        let dissection_perm = faer::perm::PermRef::new_checked(&forward, &inverse, n_free);
        let dissection =
            factorize_symbolic_cholesky(stiffness.symbolic(), Side::Lower, SymmetricOrdering::Custom(dissection_perm), symbolic_params)
                .map_err(|e| FeError::Factorisation(format!("{e:?}")))?;
        let (symbolic, ordering_name) =
            if dissection.len_val() < amd.len_val() { (dissection, "nested dissection") } else { (amd, "approximate minimum degree") };
        let mut l_values = vec![0.0; symbolic.len_val()];
        let par = faer::get_global_parallelism();
        let mut scratch = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|e| FeError::Factorisation(format!("{e:?}")))?;
        symbolic
            .factorize_numeric_llt::<f64>(
                &mut l_values,
                stiffness.as_ref(),
                Side::Lower,
                Default::default(),
                par,
                MemStack::new(&mut scratch),
                Default::default(),
            )
            .map_err(|e| FeError::Factorisation(format!("{e:?}")))?;
        let stats = FeStats {
            free_dofs: n_free,
            stiffness_nonzeros: stiffness.compute_nnz(),
            assembly_s,
            factorisation_s: t1.elapsed().as_secs_f64(),
            ordering: ordering_name,
            factor_nonzeros: symbolic.len_val(),
        };
        let tree = EliminationTree::new(&symbolic);
        Ok(Self { free_dof_of_node, n_free, symbolic, l_values, tree, stats })
    }

    /// A 64-bit fingerprint of the factor: its size, which DOF each node has, the factor's length and
    /// every value of L ([`hash_words`]). Everything a solve with this body returns is decided by these
    /// (with the code that solves), so two bodies with one fingerprint give the same solutions: the key
    /// of cached compliance (`contact::ComplianceStore::write_cache`).
    pub fn fingerprint(&self) -> u64 {
        let dofs = self.free_dof_of_node.iter().map(|d| d.map_or(u64::MAX, |d| d as u64));
        let sizes = [self.n_free as u64, self.free_dof_of_node.len() as u64, self.l_values.len() as u64];
        hash_words(sizes.into_iter().chain(dofs).chain(self.l_values.iter().map(|v| v.to_bits())))
    }

    pub fn n_nodes(&self) -> usize {
        self.free_dof_of_node.len()
    }

    /// First free DOF index of `node`, or `None` if the node is fixed.
    pub fn free_dof(&self, node: usize) -> Option<usize> {
        self.free_dof_of_node[node]
    }

    /// Solves K U = F for several load cases at once (columns of `loads`, length = free DOFs);
    /// the solution overwrites `loads`.
    pub fn solve_in_place(&self, loads: &mut Mat<f64>) {
        self.solve_in_place_with(loads, faer::get_global_parallelism());
    }

    /// As `solve_in_place`, with the parallelism of the triangular solves given: `Par::Seq`
    /// keeps a solve on the calling thread (and its result independent of the thread count).
    pub fn solve_in_place_with(&self, loads: &mut Mat<f64>, par: Par) {
        debug_assert_eq!(loads.nrows(), self.n_free);
        let mut scratch = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(loads.ncols(), par));
        LltRef::<'_, usize, f64>::new(&self.symbolic, &self.l_values).solve_in_place_with_conj(
            Conj::No,
            loads.as_mut(),
            par,
            MemStack::new(&mut scratch),
        );
    }

    /// Displacements of every node (mm) under point forces (node, force in N).
    /// `L⁻¹ P E` for unit loads at the free degrees of freedom `dofs`, on the rows it reaches
    /// only ([`ForwardSolution`]); one thread.
    pub fn forward_unit_solves(&self, dofs: &[usize]) -> ForwardSolution {
        ForwardSolution::of_unit_loads(&self.tree, &self.symbolic, &self.l_values, dofs)
    }

    pub fn displacements_mm(&self, nodal_forces_n: &[(usize, [f64; 3])]) -> Vec<[f64; 3]> {
        let mut rhs = Mat::<f64>::zeros(self.n_free, 1);
        for &(node, f) in nodal_forces_n {
            if let Some(d) = self.free_dof_of_node[node] {
                for k in 0..3 {
                    rhs[(d + k, 0)] += f[k];
                }
            }
        }
        self.solve_in_place(&mut rhs);
        self.free_dof_of_node
            .iter()
            .map(|slot| match slot {
                &Some(d) => [rhs[(d, 0)], rhs[(d + 1, 0)], rhs[(d + 2, 0)]],
                None => [0.0; 3],
            })
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A box [0,a]×[0,b]×[0,c] split into 6 tets per cell (Kuhn split), bottom face z=0 fixed,
    /// top face z=c listed as "articular". Used to check the FE core independently of the
    /// implant mesh generator.
    pub fn box_mesh(n: [usize; 3], size_mm: [f64; 3]) -> GlenoidMesh {
        let id = |i: usize, j: usize, k: usize| (k * (n[1] + 1) + j) * (n[0] + 1) + i;
        let mut nodes = Vec::new();
        for k in 0..=n[2] {
            for j in 0..=n[1] {
                for i in 0..=n[0] {
                    nodes.push([
                        size_mm[0] * i as f64 / n[0] as f64,
                        size_mm[1] * j as f64 / n[1] as f64,
                        size_mm[2] * k as f64 / n[2] as f64,
                    ]);
                }
            }
        }
        let mut tets = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let c = |di, dj, dk| id(i + di, j + dj, k + dk);
                    let v = [c(0, 0, 0), c(1, 0, 0), c(1, 1, 0), c(0, 1, 0), c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)];
                    // Kuhn split along the diagonal v0–v6.
                    for t in [[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6], [0, 5, 1, 6]] {
                        let mut tet = t.map(|q| v[q]);
                        let x = tet.map(|q| nodes[q]);
                        if tet_gradients(&x).1 < 0.0 {
                            tet.swap(0, 1);
                        }
                        tets.push(tet);
                    }
                }
            }
        }
        let mut back = Vec::new();
        let mut top = Vec::new();
        for j in 0..n[1] {
            for i in 0..n[0] {
                back.push([id(i, j, 0), id(i + 1, j, 0), id(i + 1, j + 1, 0)]);
                back.push([id(i, j, 0), id(i + 1, j + 1, 0), id(i, j + 1, 0)]);
                top.push([id(i, j, n[2]), id(i + 1, j, n[2]), id(i + 1, j + 1, n[2])]);
                top.push([id(i, j, n[2]), id(i + 1, j + 1, n[2]), id(i, j + 1, n[2])]);
            }
        }
        GlenoidMesh { nodes_mm: nodes, tets, articular_faces: top, back_faces: back, source: "box".into() }
    }

    #[test]
    fn element_stiffness_is_symmetric_and_annihilates_rigid_motions() {
        let x = [[0.1, 0.0, 0.0], [1.2, 0.1, 0.0], [0.2, 0.9, 0.1], [0.0, 0.3, 1.1]];
        let m = Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 };
        let (k, _) = tet_stiffness(&x, &m);
        for r in 0..12 {
            for c in 0..12 {
                assert!((k[r][c] - k[c][r]).abs() < 1e-10 * k[0][0].abs());
            }
        }
        // translation and an infinitesimal rotation about z produce no force
        let rot = |p: [f64; 3]| [-p[1], p[0], 0.0];
        for mode in 0..4 {
            let u: Vec<f64> = (0..4)
                .flat_map(|a| if mode < 3 { let mut t = [0.0; 3]; t[mode] = 1.0; t } else { rot(x[a]) })
                .collect();
            for r in 0..12 {
                let f: f64 = (0..12).map(|c| k[r][c] * u[c]).sum();
                assert!(f.abs() < 1e-9 * k[0][0].abs(), "mode {mode} row {r}: {f}");
            }
        }
    }

    /// Patch test: a block bonded at z=0 (fully fixed) and loaded by a uniform traction on top
    /// cannot be exact (the bonded face restrains Poisson contraction), but a laterally
    /// unconstrained column under uniaxial stress can: with only the bottom's normal
    /// displacement fixed we cannot remove rigid modes here, so instead check the exact
    /// one-dimensional limit ν = 0, where bonding does not matter: δ = σ c / E.
    #[test]
    fn uniaxial_column_with_zero_poisson_matches_hookes_law() {
        let mesh = box_mesh([3, 3, 6], [3.0, 3.0, 6.0]);
        let material = Material { young_modulus_mpa: 500.0, poisson_ratio: 0.0 };
        let body = ElasticBody::new(&mesh, &material).unwrap();
        // Consistent nodal loads of a uniform traction −σ on the top face.
        let sigma_mpa = 2.0;
        let mut loads = std::collections::HashMap::<usize, [f64; 3]>::new();
        for f in &mesh.articular_faces {
            let x = f.map(|n| mesh.nodes_mm[n]);
            let area = 0.5 * ((x[1][0] - x[0][0]) * (x[2][1] - x[0][1]) - (x[2][0] - x[0][0]) * (x[1][1] - x[0][1])).abs();
            for &n in f {
                loads.entry(n).or_default()[2] -= sigma_mpa * area / 3.0;
            }
        }
        let loads: Vec<_> = loads.into_iter().collect();
        let u = body.displacements_mm(&loads);
        let expected = -sigma_mpa * 6.0 / 500.0;
        for n in mesh.articular_nodes() {
            assert!((u[n][2] - expected).abs() < 1e-9, "node {n}: {} vs {expected}", u[n][2]);
        }
    }
}
