//! Compliance of the articular surface, G = S K⁻¹ Sᵀ, built where nodes come into contact,
//! and shared by every solve on one factorised glenoid: all poses, all force-sharing methods,
//! all variants of a study that use the same mesh and material.
//!
//! Gᵢⱼ (3×3) is the displacement of surface node i per unit force at surface node j. The contact
//! solve needs it only among nodes that are candidates together, never a whole column over the
//! surface, so it is computed from partial forward solves (`fe::ForwardSolution`, docs/MODEL.md
//! §4): Gᵢⱼ = Yᵢᵀ Yⱼ with Y = L⁻¹ P E the forward solve of a node's three unit loads, which lives
//! on the elimination-tree path of its rows only, and no backward solve.
//!
//! # Blocks and tiles
//! The surface nodes are split once into blocks of at most [`BLOCK_NODES`] neighbouring
//! nodes (the leaves of a k-d split of their positions). A block's forward solve is one batch
//! of 3·|block| unit loads (neighbours share most of their paths, so the batch costs little more
//! than one node's). The compliance between two blocks a ≤ b is a *tile*, Y_aᵀ Y_b over the
//! supernodes both reach, held as row-major 3×3 blocks: `tile(a, b)[9(p·|b| + q) + 3k + d] =
//! (G_{a_p, b_q})ₖd`, and
//! G_{b_q, a_p} = G_{a_p, b_q}ᵀ is read from the same tile. A tile is built when two of its nodes
//! first meet in one contact solve, from the two blocks' forward solves (built first if
//! missing). Each forward solve and each tile is always computed as the same batch, in the same
//! order, sequentially, so a value of G does not depend on which pose, method or variant asked
//! for it first, nor on the number of threads: results are reproducible bit for bit across
//! orderings, `--jobs` and shards.
//!
//! # Cache across runs
//! A store's built tiles can be written to a file and read back by a later run on the same
//! glenoid ([`ComplianceStore::write_cache`], [`ComplianceStore::read_cache`]): tiles read are set
//! as they were built, with no solve, so a rerun's results are those of the first run bit for bit. A
//! file is used only when its key is this store's ([`ComplianceStore::cache_key`]: the factor's
//! fingerprint, which covers mesh, material and ordering, the surface's nodes and blocks, the file
//! layout and glenosim's version) and its closing hash matches every word before it; anything else
//! (another glenoid, another build, a damaged or cut file) is refused whole and the tiles are built.
//!
//! # Threads
//! [`ComplianceStore`] is `Sync`: each forward solve and each tile sits in a `OnceLock`, built by
//! the first thread that needs it while others needing the same one wait; different ones are built
//! in parallel. A build holds no other lock and starts no parallel work, so no thread can wait on
//! itself.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Instant;

use nalgebra::Matrix3;
use rayon::prelude::*;

use std::io::{self, Read, Write};

use super::ArticularSurface;
use crate::fe::{hash_words, ElasticBody, ForwardSolution};

/// First bytes of a compliance cache file, and the layout's version (2: tiles of G).
const CACHE_MAGIC: &[u8; 8] = b"GLNSCMP\x02";
const CACHE_FORMAT: u64 = 2;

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

/// Surface nodes per block (one forward batch of 3 × this many unit loads).
pub const BLOCK_NODES: usize = 32;

/// Forward solves and tiles of G built so far on one factorised glenoid, shared by every
/// solve on it (see the module docs).
pub struct ComplianceStore {
    n_surface: usize,
    /// Surface nodes of each block.
    blocks: Vec<Vec<usize>>,
    /// (block, position in block) of each surface node.
    slot_of_node: Vec<(usize, usize)>,
    /// Each block's forward solve, once built.
    forwards: Vec<OnceLock<ForwardSolution>>,
    /// Tile (a, b), a ≤ b, at `a · n_blocks + b`, once built (layout in the module docs).
    tiles: Vec<OnceLock<Box<[f64]>>>,
    /// Unit loads forward-solved, over every user of the store.
    solves: AtomicUsize,
    /// Surface nodes whose G some contact solve has read (what a first run needed).
    read: Vec<AtomicBool>,
}

impl ComplianceStore {
    /// An empty store for a surface, its blocks laid out.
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
        let forwards = (0..blocks.len()).map(|_| OnceLock::new()).collect();
        let tiles = (0..blocks.len() * blocks.len()).map(|_| OnceLock::new()).collect();
        let read = (0..n).map(|_| AtomicBool::new(false)).collect();
        Self { n_surface: n, blocks, slot_of_node, forwards, tiles, solves: AtomicUsize::new(0), read }
    }

    /// Blocks whose forward solve has been built.
    pub fn blocks_built(&self) -> usize {
        self.forwards.iter().filter(|f| f.get().is_some()).count()
    }

    /// Tiles of G built (or read from a cache).
    pub fn tiles_built(&self) -> usize {
        self.tiles.iter().filter(|t| t.get().is_some()).count()
    }

    /// The key a cache file of this store must carry: a hash of the factor's fingerprint (mesh,
    /// material, ordering: every value of L), the surface's nodes, the blocks, the file layout and
    /// glenosim's version.
    pub fn cache_key(&self, body: &ElasticBody, surface: &ArticularSurface) -> u64 {
        let version = env!("CARGO_PKG_VERSION").bytes().map(u64::from);
        let blocks = self.blocks.iter().flat_map(|b| std::iter::once(u64::MAX - b.len() as u64).chain(b.iter().map(|&j| j as u64)));
        let head = [body.fingerprint(), self.n_surface as u64, self.blocks.len() as u64, CACHE_FORMAT];
        hash_words(head.into_iter().chain(version).chain(surface.mesh_nodes.iter().map(|&g| g as u64)).chain(blocks))
    }

    /// The words of a cache file after its magic: key, surface size, block count, tile count,
    /// then each built tile's index and values (bits of f64).
    fn cache_words(&self, key: u64) -> impl Iterator<Item = u64> + '_ {
        let built: Vec<usize> = (0..self.tiles.len()).filter(|&t| self.tiles[t].get().is_some()).collect();
        let head = [key, self.n_surface as u64, self.blocks.len() as u64, built.len() as u64];
        let body = built.into_iter().flat_map(move |t| {
            let values = self.tiles[t].get().map(|c| &c[..]).unwrap_or(&[]);
            std::iter::once(t as u64).chain(values.iter().map(|v| v.to_bits()))
        });
        head.into_iter().chain(body)
    }

    /// Writes the built tiles: magic, the words of [`Self::cache_words`], and a closing hash of
    /// those words. Returns the number of tiles written.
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
        Ok(self.tiles_built())
    }

    /// Sets the tiles a cache file holds, if the file is this store's (its key) and whole (its
    /// closing hash); otherwise sets nothing and says why. Tiles already built are kept (they are
    /// the same bits). Returns the number of tiles set.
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
        let nb = self.blocks.len();
        let mut tiles = Vec::new();
        let mut at = 4;
        for _ in 0..data[3] {
            let t = *data.get(at).ok_or_else(|| CacheError::Damaged("fewer tiles than it says".into()))? as usize;
            let (a, b) = (t / nb.max(1), t % nb.max(1));
            if t >= nb * nb || a > b {
                return Err(CacheError::Damaged(format!("tile {t} out of range")));
            }
            let size = 9 * self.blocks[a].len() * self.blocks[b].len();
            let values = data.get(at + 1..at + 1 + size).ok_or_else(|| CacheError::Damaged(format!("tile {t} cut short")))?;
            tiles.push((t, values.iter().map(|&w| f64::from_bits(w)).collect::<Box<[f64]>>()));
            at += 1 + size;
        }
        if at != data.len() {
            return Err(CacheError::Damaged("words left after its last tile".into()));
        }
        Ok(tiles.into_iter().filter_map(|(t, values)| self.tiles[t].set(values).ok()).count())
    }

    /// Surface nodes whose block has a forward solve.
    pub fn nodes_built(&self) -> usize {
        self.forwards.iter().zip(&self.blocks).filter(|(f, _)| f.get().is_some()).map(|(_, b)| b.len()).sum()
    }

    /// Surface nodes whose G some contact solve has read.
    pub fn nodes_read(&self) -> usize {
        self.read.iter().filter(|r| r.load(Ordering::Relaxed)).count()
    }

    pub fn n_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Unit loads forward-solved so far, over every user of the store.
    pub fn solves(&self) -> usize {
        self.solves.load(Ordering::Relaxed)
    }

    /// The blocks holding `nodes`, ascending, each once.
    fn blocks_of(&self, nodes: &[usize]) -> Vec<usize> {
        let mut blocks: Vec<usize> = nodes.iter().map(|&j| self.slot_of_node[j].0).collect();
        blocks.sort_unstable();
        blocks.dedup();
        blocks
    }

    fn tile_index(&self, a: usize, b: usize) -> usize {
        a.min(b) * self.blocks.len() + a.max(b)
    }

    fn tile(&self, a: usize, b: usize) -> Option<&[f64]> {
        self.tiles[self.tile_index(a, b)].get().map(|t| &t[..])
    }

    /// Block b's forward solve: unit loads in x, y, z at each of its nodes, in that order
    /// (column 3p + d). Returns the unit loads solved here (0 if another caller built it).
    fn build_forward(&self, body: &ElasticBody, surface: &ArticularSurface, b: usize) -> usize {
        let mut solved_here = 0;
        self.forwards[b].get_or_init(|| {
            let dofs: Vec<usize> = self.blocks[b]
                .iter()
                .flat_map(|&j| {
                    let dof = body.free_dof(surface.mesh_nodes[j]).expect("articular nodes are free (the back face alone is fixed)");
                    [dof, dof + 1, dof + 2]
                })
                .collect();
            solved_here = dofs.len();
            body.forward_unit_solves(&dofs)
        });
        self.solves.fetch_add(solved_here, Ordering::Relaxed);
        solved_here
    }

    /// Tile (a, b), a ≤ b: Y_aᵀ Y_b from the two forward solves, which must exist. Returns
    /// whether it was built here.
    fn build_tile(&self, a: usize, b: usize) -> bool {
        let mut built_here = false;
        self.tiles[self.tile_index(a, b)].get_or_init(|| {
            built_here = true;
            let ya = self.forwards[a].get().expect("forward solve built before its tiles");
            let yb = self.forwards[b].get().expect("forward solve built before its tiles");
            let g = ya.compliance_with(yb);
            let (na, nb) = (self.blocks[a].len(), self.blocks[b].len());
            let mut tile = vec![0.0; 9 * na * nb].into_boxed_slice();
            for p in 0..na {
                for q in 0..nb {
                    for k in 0..3 {
                        for d in 0..3 {
                            tile[9 * (p * nb + q) + 3 * k + d] = g[(3 * p + k, 3 * q + d)];
                        }
                    }
                }
            }
            tile
        });
        built_here
    }
}

/// Splits `nodes` in two at the median of their widest coordinate until each part holds at most
/// [`BLOCK_NODES`] (a k-d split: each block is a compact patch of neighbours). Deterministic.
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

/// One solver's view of the shared store: it builds what it needs, counts its own work and time.
pub struct SurfaceCompliance<'a> {
    body: &'a ElasticBody,
    pub(crate) surface: &'a ArticularSurface,
    store: &'a ComplianceStore,
    /// Unit loads forward-solved by this view.
    pub solves: usize,
    /// Forward solves (blocks) built by this view.
    pub blocks_built: usize,
    /// Tiles built by this view.
    pub tiles_built: usize,
    /// Seconds this view spent building forward solves and tiles.
    pub solve_s: f64,
}

impl<'a> SurfaceCompliance<'a> {
    pub fn new(body: &'a ElasticBody, surface: &'a ArticularSurface, store: &'a ComplianceStore) -> Self {
        debug_assert_eq!(store.n_surface, surface.len());
        Self { body, surface, store, solves: 0, blocks_built: 0, tiles_built: 0, solve_s: 0.0 }
    }

    pub fn surface(&self) -> &'a ArticularSurface {
        self.surface
    }

    /// Makes sure Gᵢⱼ exists for every pair of the given surface nodes ([`Self::ensure_between`]).
    pub fn ensure(&mut self, nodes: &[usize]) {
        self.ensure_between(nodes, nodes);
    }

    /// Makes sure Gᵢⱼ exists for every i in `rows` and j in `cols`: the tiles between their
    /// blocks, and first the forward solves those tiles need, each set built in parallel.
    pub fn ensure_between(&mut self, rows: &[usize], cols: &[usize]) {
        let (row_blocks, col_blocks) = (self.store.blocks_of(rows), self.store.blocks_of(cols));
        let mut pairs: Vec<(usize, usize)> =
            row_blocks.iter().flat_map(|&a| col_blocks.iter().map(move |&b| (a.min(b), a.max(b)))).collect();
        self.build_pairs(&mut pairs);
    }

    /// Makes sure Gᵢⱼ exists for every pair of nodes within each group (one group per
    /// predicted contact patch, say), all groups' missing work built in one parallel pass.
    pub fn ensure_groups(&mut self, groups: &[Vec<usize>]) {
        let mut pairs = Vec::new();
        for nodes in groups {
            let b = self.store.blocks_of(nodes);
            for (k, &a) in b.iter().enumerate() {
                pairs.extend(b[k..].iter().map(|&c| (a, c)));
            }
        }
        self.build_pairs(&mut pairs);
    }

    /// Builds the missing tiles among `pairs` (a ≤ b), after the forward solves they need.
    fn build_pairs(&mut self, pairs: &mut Vec<(usize, usize)>) {
        let store = self.store;
        pairs.retain(|&(a, b)| store.tile(a, b).is_none());
        if pairs.is_empty() {
            return;
        }
        pairs.sort_unstable();
        pairs.dedup();
        let t0 = Instant::now();
        let mut need: Vec<usize> = pairs.iter().flat_map(|&(a, b)| [a, b]).filter(|&b| store.forwards[b].get().is_none()).collect();
        need.sort_unstable();
        need.dedup();
        let (body, surface) = (self.body, self.surface);
        let solved: Vec<usize> = need.par_iter().with_max_len(1).map(|&b| store.build_forward(body, surface, b)).collect();
        self.solves += solved.iter().sum::<usize>();
        self.blocks_built += solved.iter().filter(|&&s| s > 0).count();
        self.tiles_built += pairs.par_iter().with_max_len(1).filter(|&&(a, b)| store.build_tile(a, b)).count();
        self.solve_s += t0.elapsed().as_secs_f64();
    }

    /// Notes that a contact solve reads the compliance of `nodes` (the count `nodes_read` reports).
    pub fn mark_read(&self, nodes: &[usize]) {
        for &j in nodes {
            if !self.store.read[j].load(Ordering::Relaxed) {
                self.store.read[j].store(true, Ordering::Relaxed);
            }
        }
    }

    /// Whether every Gᵢⱼ among `rows` × `cols` is already built.
    pub fn has_between(&self, rows: &[usize], cols: &[usize]) -> bool {
        let (row_blocks, col_blocks) = (self.store.blocks_of(rows), self.store.blocks_of(cols));
        row_blocks.iter().all(|&a| col_blocks.iter().all(|&b| self.store.tile(a, b).is_some()))
    }

    /// Gᵢⱼ: displacement of surface node i (mm) per unit force (N) at surface node j.
    /// Panics if the pair was not ensured (an internal error).
    pub fn block(&self, i: usize, j: usize) -> Matrix3<f64> {
        let ((a, p), (b, q)) = (self.store.slot_of_node[i], self.store.slot_of_node[j]);
        let tile = self.store.tile(a, b).expect("compliance ensured before use");
        Matrix3::from_column_slice(&tile_block(tile, &self.store.blocks, (a, p), (b, q)))
    }

    /// Calls `put(r, s, G)` for every pair of `rows[r]` × `cols[s]` with its 3 × 3 block
    /// G_{rows[r], cols[s]}, column-major ((k, d) at 3d + k), read straight from the tiles (each
    /// (row block, column) pair looks its tile up once). Panics if a pair was not ensured.
    pub fn visit_blocks(&self, rows: &[usize], cols: &[usize], mut put: impl FnMut(usize, usize, &[f64; 9])) {
        let store = self.store;
        let mut by_block: Vec<(usize, usize, usize)> =
            rows.iter().enumerate().map(|(r, &i)| (store.slot_of_node[i].0, store.slot_of_node[i].1, r)).collect();
        by_block.sort_unstable();
        let groups: Vec<&[(usize, usize, usize)]> = by_block.chunk_by(|x, y| x.0 == y.0).collect();
        for (s, &j) in cols.iter().enumerate() {
            let (b, q) = store.slot_of_node[j];
            for group in &groups {
                let a = group[0].0;
                let tile = store.tile(a, b).expect("compliance ensured before use");
                for &(_, p, r) in group.iter() {
                    put(r, s, &tile_block(tile, &store.blocks, (a, p), (b, q)));
                }
            }
        }
    }
}

/// G between node p of block a and node q of block b, column-major ((k, d) at 3d + k), from the
/// tile of the two blocks: its 3×3 block (p, q) when a ≤ b, else the transpose of block (q, p) of
/// tile (b, a). Tiles hold row-major 3×3 blocks, block (p, q) at 9(p·|b| + q).
fn tile_block(tile: &[f64], blocks: &[Vec<usize>], (a, p): (usize, usize), (b, q): (usize, usize)) -> [f64; 9] {
    if a <= b {
        let at = 9 * (p * blocks[b].len() + q);
        let t = &tile[at..at + 9];
        [t[0], t[3], t[6], t[1], t[4], t[7], t[2], t[5], t[8]]
    } else {
        let at = 9 * (q * blocks[a].len() + p);
        tile[at..at + 9].try_into().expect("nine values")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::tests::box_mesh;
    use crate::fe::Material;

    const MATERIAL: Material = Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 };

    /// A surface node in each of three blocks: two distinct blocks a < b and the first node's own.
    fn nodes_in_two_blocks(store: &ComplianceStore) -> (usize, usize, usize) {
        let (first, last) = (&store.blocks[0], &store.blocks[store.blocks.len() - 1]);
        (first[0], first[first.len() - 1], last[0])
    }

    #[test]
    fn tiles_give_the_compliance_of_direct_solves_in_every_orientation() {
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let body = ElasticBody::new(&mesh, &MATERIAL).unwrap();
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
        let (i, i2, j) = nodes_in_two_blocks(&store);
        let mut compliance = SurfaceCompliance::new(&body, &surface, &store);
        compliance.ensure(&[i, j]);
        let (a, b) = (store.slot_of_node[i].0, store.slot_of_node[j].0);
        assert_eq!(compliance.solves, 3 * (store.blocks[a].len() + store.blocks[b].len()), "one forward batch per block");
        assert_eq!(compliance.tiles_built, 3, "tiles (a, a), (a, b), (b, b)");
        // Against full solves (forward and backward) for unit forces at the loaded node: the two
        // routes differ only in summation order, so they agree to round-off of K⁻¹.
        for (row, col) in [(i, j), (j, i), (i, i2), (i2, i), (j, j)] {
            let g = compliance.block(row, col);
            for d in 0..3 {
                let mut unit = [0.0; 3];
                unit[d] = 1.0;
                let u = body.displacements_mm(&[(surface.mesh_nodes[col], unit)]);
                for k in 0..3 {
                    let exact = u[surface.mesh_nodes[row]][k];
                    assert!((g[(k, d)] - exact).abs() < 1e-12 * g.norm().max(1e-3), "G[{row},{col}]({k},{d}) {} vs {exact}", g[(k, d)]);
                }
            }
        }
        // visit_blocks hands over every pair once, with the same blocks.
        let (rows, cols) = ([j, i, i2], [i2, j]);
        let mut visits = [[0; 2]; 3];
        compliance.visit_blocks(&rows, &cols, |r, c, g| {
            visits[r][c] += 1;
            let block = compliance.block(rows[r], cols[c]);
            for k in 0..3 {
                for d in 0..3 {
                    assert_eq!(g[3 * d + k].to_bits(), block[(k, d)].to_bits());
                }
            }
        });
        assert_eq!(visits, [[1; 2]; 3]);
        // A second user of the same store builds nothing.
        let mut other = SurfaceCompliance::new(&body, &surface, &store);
        other.ensure(&[j, i]);
        assert_eq!((other.solves, other.tiles_built), (0, 0));
    }

    #[test]
    fn the_compliance_does_not_depend_on_the_order_it_was_asked_for() {
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let body = ElasticBody::new(&mesh, &MATERIAL).unwrap();
        let surface = ArticularSurface::new(&mesh);
        let (one, two) = (ComplianceStore::new(&surface), ComplianceStore::new(&surface));
        let (i, _, j) = nodes_in_two_blocks(&one);
        let middle = surface.len() / 2;
        let mut first = SurfaceCompliance::new(&body, &surface, &one);
        first.ensure(&[i, j]);
        first.ensure(&[middle, j]);
        let mut second = SurfaceCompliance::new(&body, &surface, &two);
        second.ensure_groups(&[vec![middle, j, i]]);
        for (row, col) in [(i, j), (j, i), (middle, j), (j, middle), (i, i)] {
            let (g1, g2) = (first.block(row, col), second.block(row, col));
            assert!(g1.iter().zip(g2.iter()).all(|(x, y)| x.to_bits() == y.to_bits()), "G[{row},{col}] differs");
        }
    }

    #[test]
    fn a_cache_file_gives_back_the_same_tiles_and_is_refused_whole_for_another_glenoid_or_when_damaged() {
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let body = ElasticBody::new(&mesh, &MATERIAL).unwrap();
        let surface = ArticularSurface::new(&mesh);
        let store = ComplianceStore::new(&surface);
        let nodes = [0, surface.len() / 2, surface.len() - 1];
        SurfaceCompliance::new(&body, &surface, &store).ensure(&nodes);
        let key = store.cache_key(&body, &surface);
        let mut file = Vec::new();
        assert_eq!(store.write_cache(key, &mut file).unwrap(), store.tiles_built());

        // Read back into a fresh store: the same tiles bit for bit, and nothing to build.
        let fresh = ComplianceStore::new(&surface);
        assert_eq!(fresh.read_cache(key, &mut &file[..]).unwrap(), store.tiles_built());
        for t in 0..store.tiles.len() {
            match (store.tiles[t].get(), fresh.tiles[t].get()) {
                (Some(a), Some(b)) => assert!(a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits()), "tile {t}"),
                (None, None) => {}
                _ => panic!("tile {t}: built in one store only"),
            }
        }
        let mut rerun = SurfaceCompliance::new(&body, &surface, &fresh);
        rerun.ensure(&nodes);
        assert_eq!((rerun.solves, rerun.tiles_built, fresh.solves()), (0, 0, 0), "a rerun on the cache solves nothing");

        // Another material: another factor, another key; the file is refused and nothing is set.
        let softer = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 400.0, ..MATERIAL }).unwrap();
        let other = ComplianceStore::new(&surface);
        let other_key = other.cache_key(&softer, &surface);
        assert_ne!(other_key, key);
        assert!(matches!(other.read_cache(other_key, &mut &file[..]), Err(CacheError::OtherKey { .. })));
        assert_eq!(other.tiles_built(), 0);

        // One bit flipped in a tile, or the file cut short: refused whole.
        let mut damaged = file.clone();
        let at = damaged.len() / 2;
        damaged[at] ^= 1;
        assert!(matches!(ComplianceStore::new(&surface).read_cache(key, &mut &damaged[..]), Err(CacheError::Damaged(_))));
        let cut = &file[..file.len() - 16];
        let store_cut = ComplianceStore::new(&surface);
        assert!(matches!(store_cut.read_cache(key, &mut &cut[..]), Err(CacheError::Damaged(_))));
        assert_eq!(store_cut.tiles_built(), 0);
        assert!(matches!(ComplianceStore::new(&surface).read_cache(key, &mut &b"not a cache"[..]), Err(CacheError::NotACache)));
    }
}
