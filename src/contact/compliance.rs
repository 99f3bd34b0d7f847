//! Compliance of the articular surface, G = S K⁻¹ Sᵀ, built block by block when nodes come
//! into contact, and shared by every solve on one factorised glenoid: all poses, all
//! force-sharing methods, all variants of a study that use the same mesh and material.
//!
//! The column block of surface node j holds the surface displacements due to unit forces at
//! j in x, y, z: `column(j)[d·3n + 3i + k] = (Gᵢⱼ)ₖd`, n the number of surface nodes.
//!
//! # Blocks
//! The surface nodes are split once into blocks of at most [`BLOCK_NODES`] neighbouring
//! nodes (the leaves of a k-d split of their positions). When any node of a block is needed,
//! the whole block is built by one solve with 3·|block| right-hand sides: a batch reads the
//! factor once, so it costs far less per column than single solves, and neighbours of a
//! contact node are the ones that come into contact next. Because a block is always solved
//! as the same batch, sequentially, a column's value does not depend on which pose, method
//! or variant asked for it first, nor on the number of threads: results are reproducible
//! bit for bit across orderings, `--jobs` and shards.
//!
//! # Threads
//! [`ComplianceStore`] is `Sync`: each block sits in a `OnceLock`, built by the first thread
//! that needs it while others needing the same block wait; different blocks are built in
//! parallel. A block's build holds no other lock and starts no parallel work, so no thread can
//! wait on itself.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Instant;

use faer::{Mat, Par};
use nalgebra::Matrix3;
use rayon::prelude::*;

use super::ArticularSurface;
use crate::fe::ElasticBody;

/// Largest number of surface nodes in a block (3× as many right-hand sides per solve).
pub const BLOCK_NODES: usize = 32;

/// The compliance columns built so far on one factorised glenoid.
pub struct ComplianceStore {
    n_surface: usize,
    /// Surface nodes of each block.
    blocks: Vec<Vec<usize>>,
    /// (block, position in the block) of each surface node.
    slot_of_node: Vec<(usize, usize)>,
    /// Per block, once built: the column blocks of its nodes one after the other.
    columns: Vec<OnceLock<Box<[f64]>>>,
    /// Solves with the factor done for this store (3 per node of every block built).
    solves: AtomicUsize,
}

impl ComplianceStore {
    /// An empty store for `surface`, its nodes split into blocks.
    pub fn new(surface: &ArticularSurface) -> Self {
        let n = surface.len();
        let mut blocks = Vec::new();
        let points: Vec<[f64; 3]> = surface.positions_mm.iter().map(|p| [p.x, p.y, p.z]).collect();
        split_into_blocks((0..n).collect(), &points, &mut blocks);
        let mut slot_of_node = vec![(0, 0); n];
        for (b, nodes) in blocks.iter().enumerate() {
            for (p, &j) in nodes.iter().enumerate() {
                slot_of_node[j] = (b, p);
            }
        }
        let columns = (0..blocks.len()).map(|_| OnceLock::new()).collect();
        Self { n_surface: n, blocks, slot_of_node, columns, solves: AtomicUsize::new(0) }
    }

    /// Number of blocks the surface is split into.
    pub fn n_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Solves with the factor done so far for this store, by every user.
    pub fn solves(&self) -> usize {
        self.solves.load(Ordering::Relaxed)
    }

    /// The column block of surface node j, if built.
    pub fn column(&self, j: usize) -> Option<&[f64]> {
        let (b, p) = self.slot_of_node[j];
        let len = 9 * self.n_surface;
        self.columns[b].get().map(|c| &c[p * len..(p + 1) * len])
    }

    /// Builds block `b` if no thread has; returns the solves done here (0 if it was built).
    fn build(&self, body: &ElasticBody, surface: &ArticularSurface, b: usize) -> usize {
        let mut solved_here = 0;
        self.columns[b].get_or_init(|| {
            let nodes = &self.blocks[b];
            solved_here = 3 * nodes.len();
            solve_block(body, surface, nodes)
        });
        self.solves.fetch_add(solved_here, Ordering::Relaxed);
        solved_here
    }
}

/// Recursive median split along the widest coordinate until a set has at most
/// `BLOCK_NODES` nodes (ties broken by node number: deterministic).
fn split_into_blocks(mut nodes: Vec<usize>, points: &[[f64; 3]], out: &mut Vec<Vec<usize>>) {
    if nodes.len() <= BLOCK_NODES {
        if !nodes.is_empty() {
            out.push(nodes);
        }
        return;
    }
    let extent = |axis: usize| {
        let (lo, hi) = nodes.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &j| (lo.min(points[j][axis]), hi.max(points[j][axis])));
        hi - lo
    };
    let axis = (0..3).max_by(|&a, &b| extent(a).total_cmp(&extent(b))).unwrap_or(0);
    nodes.sort_by(|&a, &b| points[a][axis].total_cmp(&points[b][axis]).then(a.cmp(&b)));
    let upper = nodes.split_off(nodes.len() / 2);
    split_into_blocks(nodes, points, out);
    split_into_blocks(upper, points, out);
}

/// Three solves per node of the block with the factorised K (one batch, on this thread):
/// unit forces at each node in x, y, z; the surface part of each solution is kept.
fn solve_block(body: &ElasticBody, surface: &ArticularSurface, nodes: &[usize]) -> Box<[f64]> {
    let n_surf = surface.len();
    let mut rhs = Mat::<f64>::zeros(body.stats.free_dofs, 3 * nodes.len());
    for (c, &j) in nodes.iter().enumerate() {
        if let Some(dof) = body.free_dof(surface.mesh_nodes[j]) {
            for d in 0..3 {
                rhs[(dof + d, 3 * c + d)] = 1.0;
            }
        }
    }
    body.solve_in_place_with(&mut rhs, Par::Seq);
    let len = 9 * n_surf;
    let mut out = vec![0.0; len * nodes.len()].into_boxed_slice();
    for c in 0..nodes.len() {
        let block = &mut out[c * len..(c + 1) * len];
        for d in 0..3 {
            for (i, &g) in surface.mesh_nodes.iter().enumerate() {
                if let Some(dof) = body.free_dof(g) {
                    for k in 0..3 {
                        block[d * 3 * n_surf + 3 * i + k] = rhs[(dof + k, 3 * c + d)];
                    }
                }
            }
        }
    }
    out
}

/// One user's view of the compliance: the glenoid, its surface, the shared store, and what
/// this user has spent building columns (for its timings).
pub struct SurfaceCompliance<'a> {
    body: &'a ElasticBody,
    pub(crate) surface: &'a ArticularSurface,
    store: &'a ComplianceStore,
    /// Solves with the factorised stiffness done by this user (3 per surface node built).
    pub solves: usize,
    /// Blocks of up to [`BLOCK_NODES`] surface nodes this user built (one batch solve each).
    pub blocks_built: usize,
    /// Wall time this user spent building (or waiting for) columns, s.
    pub solve_s: f64,
}

impl<'a> SurfaceCompliance<'a> {
    /// `store` must have been made for `surface`, and used only with `body`.
    pub fn new(body: &'a ElasticBody, surface: &'a ArticularSurface, store: &'a ComplianceStore) -> Self {
        debug_assert_eq!(store.n_surface, surface.len());
        Self { body, surface, store, solves: 0, blocks_built: 0, solve_s: 0.0 }
    }

    pub fn surface(&self) -> &'a ArticularSurface {
        self.surface
    }

    /// Makes sure the compliance columns of the given surface nodes exist: the blocks
    /// holding them are built, in parallel when several are missing.
    pub fn ensure(&mut self, nodes: &[usize]) {
        let mut missing: Vec<usize> =
            nodes.iter().filter(|&&j| self.store.column(j).is_none()).map(|&j| self.store.slot_of_node[j].0).collect();
        if missing.is_empty() {
            return;
        }
        missing.sort_unstable();
        missing.dedup();
        let t0 = Instant::now();
        let (body, surface, store) = (self.body, self.surface, self.store);
        let solved: Vec<usize> = missing.par_iter().with_max_len(1).map(|&b| store.build(body, surface, b)).collect();
        self.solves += solved.iter().sum::<usize>();
        self.blocks_built += solved.iter().filter(|&&s| s > 0).count();
        self.solve_s += t0.elapsed().as_secs_f64();
    }

    pub fn has_column(&self, j: usize) -> bool {
        self.store.column(j).is_some()
    }

    /// The column block of surface node j (layout in the module doc). Panics if it was not
    /// ensured (an internal error).
    pub fn column(&self, j: usize) -> &'a [f64] {
        self.store.column(j).expect("compliance column ensured before use")
    }

    /// Gᵢⱼ: displacement of surface node i (mm) per unit force (N) at surface node j.
    /// Panics if the column of j was not ensured (an internal error).
    pub fn block(&self, i: usize, j: usize) -> Matrix3<f64> {
        let col = self.column(j);
        let n3 = 3 * self.surface.len();
        Matrix3::from_fn(|k, d| col[d * n3 + 3 * i + k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::tests::box_mesh;
    use crate::fe::Material;

    #[test]
    fn blocks_cover_every_surface_node_once_and_columns_match_single_solves() {
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let body = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }).unwrap();
        let surface = ArticularSurface::new(&mesh);
        let store = ComplianceStore::new(&surface);
        let mut seen = vec![0; surface.len()];
        for block in &store.blocks {
            assert!(!block.is_empty() && block.len() <= BLOCK_NODES);
            for &j in block {
                seen[j] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "every node in exactly one block");
        let mut compliance = SurfaceCompliance::new(&body, &surface, &store);
        let j = surface.len() / 2;
        compliance.ensure(&[j]);
        let (b, _) = store.slot_of_node[j];
        assert_eq!(compliance.solves, 3 * store.blocks[b].len());
        // Against a direct solve for a unit x-force at node j (the batch changes nothing
        // but the summation order: agreement to round-off of K⁻¹).
        let u = body.displacements_mm(&[(surface.mesh_nodes[j], [1.0, 0.0, 0.0])]);
        for (i, &g) in surface.mesh_nodes.iter().enumerate() {
            let gij = compliance.block(i, j);
            for k in 0..3 {
                assert!((gij[(k, 0)] - u[g][k]).abs() < 1e-12 * gij.norm().max(1e-3), "G[{i},{j}]");
            }
        }
        // A second user of the same store builds nothing.
        let mut other = SurfaceCompliance::new(&body, &surface, &store);
        other.ensure(&[j]);
        assert_eq!(other.solves, 0);
    }
}
