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
//! # Cache across runs
//! A store's built blocks can be written to a file and read back by a later run on the same
//! glenoid ([`ComplianceStore::write_cache`], [`ComplianceStore::read_cache`]): blocks read are set
//! as they were built, with no solve, so a rerun's results are those of the first run bit for bit. A
//! file is used only when its key is this store's ([`ComplianceStore::cache_key`]: the factor's
//! fingerprint, which covers mesh, material and ordering, the surface's nodes and blocks, the file
//! layout and glenosim's version) and its closing hash matches every word before it; anything else
//! (another glenoid, another build, a damaged or cut file) is refused whole and the blocks are built.
//!
//! # Threads
//! [`ComplianceStore`] is `Sync`: each block sits in a `OnceLock`, built by the first thread
//! that needs it while others needing the same block wait; different blocks are built in
//! parallel. A block's build holds no other lock and starts no parallel work, so no thread can
//! wait on itself.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Instant;

use faer::{Mat, Par};
use nalgebra::Matrix3;
use rayon::prelude::*;

use std::io::{self, Read, Write};

use super::ArticularSurface;
use crate::fe::{hash_words, ElasticBody};

/// The first eight bytes of a compliance cache file, and the version of its layout (in the key).
const CACHE_MAGIC: &[u8; 8] = b"GLNSCMP\x01";
const CACHE_FORMAT: u64 = 1;

/// Why a cache file was not used.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("not a glenosim compliance cache")]
    NotACache,
    #[error("made for another glenoid, mesh, material or glenosim build (key {found:016x}, this run's {expected:016x})")]
    OtherKey { found: u64, expected: u64 },
    #[error("damaged or cut short: {0}")]
    Damaged(String),
    #[error(transparent)]
    Io(#[from] io::Error),
}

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
    /// Per surface node: its column was read by a contact solve (what the formulation needed, against
    /// what the blocks built: `nodes_read` and `nodes_built`).
    read: Vec<AtomicBool>,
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
        let read = (0..n).map(|_| AtomicBool::new(false)).collect();
        Self { n_surface: n, blocks, slot_of_node, columns, solves: AtomicUsize::new(0), read }
    }

    /// Blocks built so far (or read from a cache file).
    pub fn blocks_built(&self) -> usize {
        self.columns.iter().filter(|c| c.get().is_some()).count()
    }

    /// The key of this store's columns on `body` in a cache file: a hash of the factor's fingerprint
    /// ([`ElasticBody::fingerprint`]), the surface's mesh nodes, the blocks, the file layout and
    /// glenosim's version.
    pub fn cache_key(&self, body: &ElasticBody, surface: &ArticularSurface) -> u64 {
        let version = env!("CARGO_PKG_VERSION").bytes().map(u64::from);
        let blocks = self.blocks.iter().flat_map(|b| std::iter::once(u64::MAX - b.len() as u64).chain(b.iter().map(|&j| j as u64)));
        let head = [body.fingerprint(), self.n_surface as u64, self.blocks.len() as u64, CACHE_FORMAT];
        hash_words(head.into_iter().chain(version).chain(surface.mesh_nodes.iter().map(|&g| g as u64)).chain(blocks))
    }

    /// The words of a cache file after its magic: key, surface nodes, blocks, number of blocks
    /// stored, then each built block's index and its columns (f64 bits).
    fn cache_words(&self, key: u64) -> impl Iterator<Item = u64> + '_ {
        let built: Vec<usize> = (0..self.blocks.len()).filter(|&b| self.columns[b].get().is_some()).collect();
        let head = [key, self.n_surface as u64, self.blocks.len() as u64, built.len() as u64];
        let body = built.into_iter().flat_map(move |b| {
            let columns = self.columns[b].get().map(|c| &c[..]).unwrap_or(&[]);
            std::iter::once(b as u64).chain(columns.iter().map(|v| v.to_bits()))
        });
        head.into_iter().chain(body)
    }

    /// Writes every built block to `out` (little-endian words after [`CACHE_MAGIC`], closed by
    /// [`hash_words`] of them all); returns the blocks written.
    pub fn write_cache(&self, key: u64, out: &mut impl Write) -> io::Result<usize> {
        out.write_all(CACHE_MAGIC)?;
        let mut buffer = Vec::with_capacity(1 << 16);
        for w in self.cache_words(key) {
            buffer.extend_from_slice(&w.to_le_bytes());
            if buffer.len() >= 1 << 16 {
                out.write_all(&buffer)?;
                buffer.clear();
            }
        }
        buffer.extend_from_slice(&hash_words(self.cache_words(key)).to_le_bytes());
        out.write_all(&buffer)?;
        Ok(self.blocks_built())
    }

    /// Reads a file written by [`Self::write_cache`] for the same `key`: every block in it that is
    /// not built yet is set as read, with no solve. Nothing is set unless the whole file is sound
    /// (magic, key, sizes, closing hash). Returns the blocks set.
    pub fn read_cache(&self, key: u64, input: &mut impl Read) -> Result<usize, CacheError> {
        let mut bytes = Vec::new();
        input.read_to_end(&mut bytes)?;
        if bytes.len() < 8 || &bytes[..8] != CACHE_MAGIC {
            return Err(CacheError::NotACache);
        }
        if (bytes.len() - 8) % 8 != 0 || bytes.len() < 8 + 8 * 5 {
            return Err(CacheError::Damaged(format!("{} bytes is not a whole number of words", bytes.len())));
        }
        let words: Vec<u64> = bytes[8..].chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        drop(bytes);
        if words[0] != key {
            return Err(CacheError::OtherKey { found: words[0], expected: key });
        }
        let (data, closing) = words.split_at(words.len() - 1);
        if hash_words(data.iter().copied()) != closing[0] {
            return Err(CacheError::Damaged("its closing hash does not match its contents".into()));
        }
        if data[1] != self.n_surface as u64 || data[2] != self.blocks.len() as u64 {
            return Err(CacheError::Damaged("its surface or blocks differ from this glenoid's".into()));
        }
        let len = 9 * self.n_surface;
        let mut blocks = Vec::new();
        let mut at = 4;
        for _ in 0..data[3] {
            let b = *data.get(at).ok_or_else(|| CacheError::Damaged("fewer blocks than it says".into()))? as usize;
            let size = self.blocks.get(b).map(|nodes| nodes.len() * len).ok_or_else(|| CacheError::Damaged(format!("block {b} out of range")))?;
            let columns = data.get(at + 1..at + 1 + size).ok_or_else(|| CacheError::Damaged(format!("block {b} cut short")))?;
            blocks.push((b, columns.iter().map(|&w| f64::from_bits(w)).collect::<Box<[f64]>>()));
            at += 1 + size;
        }
        if at != data.len() {
            return Err(CacheError::Damaged("words left after its last block".into()));
        }
        Ok(blocks.into_iter().filter_map(|(b, columns)| self.columns[b].set(columns).ok()).count())
    }

    /// Surface nodes whose compliance columns are built (every node of every built block).
    pub fn nodes_built(&self) -> usize {
        self.columns.iter().zip(&self.blocks).filter(|(c, _)| c.get().is_some()).map(|(_, b)| b.len()).sum()
    }

    /// Surface nodes whose columns some contact solve has read: the part of `nodes_built` the
    /// contact problems needed.
    pub fn nodes_read(&self) -> usize {
        self.read.iter().filter(|r| r.load(Ordering::Relaxed)).count()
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
        if !self.store.read[j].load(Ordering::Relaxed) {
            self.store.read[j].store(true, Ordering::Relaxed);
        }
        self.store.column(j).expect("compliance column ensured before use")
    }

    /// Gᵢⱼ: displacement of surface node i (mm) per unit force (N) at surface node j.
    /// Panics if the column of j was not ensured (an internal error).
    pub fn block(&self, i: usize, j: usize) -> Matrix3<f64> {
        let col = self.column(j);
        let n3 = 3 * self.surface.len();
        Matrix3::from_fn(|k, d| col[d * n3 + 3 * i + k])
    }

    /// The compliance among two lists of surface nodes as one dense 3|rows| × 3|cols| matrix,
    /// entry (3r + k, 3s + d) = (G_{rows[r], cols[s]})ₖd: the displacements at `rows` due to unit
    /// forces at `cols`, ready for dense products. Panics if a column of `cols` was not ensured.
    pub fn gather(&self, rows: &[usize], cols: &[usize]) -> Mat<f64> {
        let n3 = 3 * self.surface.len();
        let mut out = Mat::<f64>::zeros(3 * rows.len(), 3 * cols.len());
        for (s, &j) in cols.iter().enumerate() {
            let col = self.column(j);
            for d in 0..3 {
                let source = &col[d * n3..(d + 1) * n3];
                let target = out.col_as_slice_mut(3 * s + d);
                for (r, &i) in rows.iter().enumerate() {
                    target[3 * r..3 * r + 3].copy_from_slice(&source[3 * i..3 * i + 3]);
                }
            }
        }
        out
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

    /// `gather` lays out the same blocks as `block`: entry (3r + k, 3s + d) = (G_{rows[r], cols[s]})ₖd.
    #[test]
    fn gather_holds_the_blocks_of_its_rows_and_columns() {
        let mesh = box_mesh([8, 8, 3], [4.0, 4.0, 1.5]);
        let body = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }).unwrap();
        let surface = ArticularSurface::new(&mesh);
        let store = ComplianceStore::new(&surface);
        let mut compliance = SurfaceCompliance::new(&body, &surface, &store);
        let (rows, cols) = ([5, 0, surface.len() - 1, 17], [surface.len() / 2, 3]);
        compliance.ensure(&cols);
        let g = compliance.gather(&rows, &cols);
        assert_eq!((g.nrows(), g.ncols()), (12, 6));
        for (r, &i) in rows.iter().enumerate() {
            for (s, &j) in cols.iter().enumerate() {
                let block = compliance.block(i, j);
                for (k, d) in (0..3).flat_map(|k| (0..3).map(move |d| (k, d))) {
                    assert_eq!(g[(3 * r + k, 3 * s + d)], block[(k, d)]);
                }
            }
        }
    }

    #[test]
    fn a_cache_file_gives_back_the_same_columns_and_is_refused_whole_for_another_glenoid_or_when_damaged() {
        let material = Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 };
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let body = ElasticBody::new(&mesh, &material).unwrap();
        let surface = ArticularSurface::new(&mesh);
        let store = ComplianceStore::new(&surface);
        let nodes = [0, surface.len() / 2, surface.len() - 1];
        SurfaceCompliance::new(&body, &surface, &store).ensure(&nodes);
        let key = store.cache_key(&body, &surface);
        let mut file = Vec::new();
        assert_eq!(store.write_cache(key, &mut file).unwrap(), store.blocks_built());

        // Read back into a fresh store: the same blocks, every column bit for bit, and no solve.
        let fresh = ComplianceStore::new(&surface);
        assert_eq!(fresh.read_cache(key, &mut &file[..]).unwrap(), store.blocks_built());
        assert_eq!(fresh.solves(), 0);
        for j in 0..surface.len() {
            match (store.column(j), fresh.column(j)) {
                (Some(a), Some(b)) => assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "node {j}"),
                (None, None) => {}
                _ => panic!("node {j}: built in one store only"),
            }
        }

        // Another material: another factor, another key; the file is refused and nothing is set.
        let softer = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 400.0, ..material }).unwrap();
        let other = ComplianceStore::new(&surface);
        let other_key = other.cache_key(&softer, &surface);
        assert_ne!(other_key, key);
        assert!(matches!(other.read_cache(other_key, &mut &file[..]), Err(CacheError::OtherKey { .. })));
        assert_eq!(other.blocks_built(), 0);

        // One bit flipped in a column, or the file cut short: refused whole.
        let mut damaged = file.clone();
        let at = damaged.len() / 2;
        damaged[at] ^= 1;
        assert!(matches!(fresh_store(&surface).read_cache(key, &mut &damaged[..]), Err(CacheError::Damaged(_))));
        let cut = &file[..file.len() - 16];
        let store_cut = fresh_store(&surface);
        assert!(matches!(store_cut.read_cache(key, &mut &cut[..]), Err(CacheError::Damaged(_))));
        assert_eq!(store_cut.blocks_built(), 0);
        assert!(matches!(fresh_store(&surface).read_cache(key, &mut &b"not a cache"[..]), Err(CacheError::NotACache)));
    }

    fn fresh_store(surface: &ArticularSurface) -> ComplianceStore {
        ComplianceStore::new(surface)
    }
}
