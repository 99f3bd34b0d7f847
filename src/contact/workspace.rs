//! What a run of contact solves (a pose's Newton iterates, a sweep's poses) keeps for the next
//! solve: the compliance among its nodes gathered into compact dense columns, and the last answer.
//!
//! A contact solve needs G₍candidates, active₎: the Delassus columns Dₘₖ = nₘᵀ Gₘⱼ nₖ over every
//! candidate, and G_AA for the state and stiffness. Read from the store, each such block is a few
//! doubles out of a column as long as the whole surface, so one solve touches tens of megabytes
//! scattered through memory. The candidates and active nodes of the next Newton iterate, and of the
//! next pose of a sweep, are nearly the same nodes, so [`ContactWorkspace`] keeps the blocks among
//! them in dense columns and reads from the store ([`SurfaceCompliance::visit_blocks`]) only the rows and
//! columns it does not hold yet. The values are copies, and a solve repeated at the same head centre
//! (the patch margin's next round starts where the last one converged) is answered by the last
//! state, which the LCP's unique solution would reproduce: what a solve returns does not depend on
//! what was held before, so results do not depend on the order of solves.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;

use super::{ArticularSurface, ContactSettings, ContactState, HeadPose, HeadShape, SurfaceCompliance};

/// Held rows or columns beyond this multiple of those asked for (plus [`SLACK_NODES`]) make the
/// next gather start afresh, so that a sweep whose patch travels does not drag every node it passed.
const KEEP_FACTOR: usize = 2;
const SLACK_NODES: usize = 256;

/// A row slot whose node is no longer held: its blocks stay in memory (never read) until more
/// than half of the slots are holes, when the columns are compacted. Dropping rows this way
/// costs nothing per solve; compacting at every drop copied every held column.
const HOLE: usize = usize::MAX;

/// Column nodes per parallel task when G_AA is copied out.
const SQUARE_COLUMNS_PER_TASK: usize = 16;

/// What identifies a contact solve's answer: the surface and the head's shape (by address), the
/// head centre and orientation, and the settings (all compared bit for bit).
#[derive(Clone, PartialEq)]
pub(super) struct SolveKey {
    pub surface: usize,
    pub centre_mm: Vector3<f64>,
    pub shape: usize,
    pub radius_mm: f64,
    pub orientation: Rotation3<f64>,
    pub margin_mm: f64,
    pub gap_tolerance_mm: f64,
}

impl SolveKey {
    pub fn new(surface: &ArticularSurface, centre_mm: Vector3<f64>, head: &HeadPose, settings: &ContactSettings) -> Self {
        Self {
            surface: surface as *const ArticularSurface as usize,
            centre_mm,
            shape: head.shape as *const HeadShape as usize,
            radius_mm: head.shape.equivalent_radius_mm(),
            orientation: head.head_to_glenoid,
            margin_mm: settings.candidate_margin_mm,
            gap_tolerance_mm: settings.gap_tolerance_mm,
        }
    }
}

/// What the last contact LCP on a sphere leaves for the next solve's test of far candidates
/// (`Lcp::gaps`): the head's radius, a lower bound of each candidate's gap there (exact where it
/// was computed) and its rigid gap, each candidate's normal, and the active nodes' forces.
pub(super) struct PreviousSolve {
    pub radius_mm: f64,
    /// By surface node: the gap's lower bound and the rigid gap g⁰, mm (NaN where the node was
    /// not a candidate).
    pub gap_lower_mm: Vec<f64>,
    pub gap0_mm: Vec<f64>,
    /// By surface node: its normal nᵢ (where it was a candidate).
    pub normal: Vec<Vector3<f64>>,
    /// (surface node, λ) of the active set.
    pub forces: Vec<(usize, f64)>,
}

/// Compliance blocks G₍rows, columns₎ among surface nodes held as dense columns, and the last solve.
/// Meant for the solves on one glenoid; handed another surface, it starts afresh.
#[derive(Default)]
pub struct ContactWorkspace {
    /// Address of the surface the held blocks belong to.
    surface: usize,
    /// Surface nodes of the rows and of the columns held, in the order they came; a row slot whose
    /// node was dropped is a hole ([`HOLE`]) until the slots are compacted.
    rows: Vec<usize>,
    /// Rows held (slots that are not holes).
    live_rows: usize,
    cols: Vec<usize>,
    /// Slot of each surface node among `rows` / `cols` (`usize::MAX` if not held).
    row_of: Vec<usize>,
    col_of: Vec<usize>,
    /// Per held column node j: the blocks G_{rows[r], j} one after the other, (G_{rows[r], j})ₖd at
    /// 9r + 3d + k (a candidate's block is 9 neighbouring numbers).
    columns: Vec<Vec<f64>>,
    /// Per held column node j: the Frobenius norms ‖G_{rows[r], j}‖_F at r, rounded up to single
    /// precision, which bound |aᵀ G_{rows[r], j} b| for unit a, b (the contact solve's test of far
    /// candidates reads them at every solve: half the bytes of doubles).
    norms: Vec<Vec<f32>>,
    /// The nodes of the last [`Self::square`] and its answer (column-major): a Newton run's
    /// iterates mostly keep their active set. Copies of G, so valid whatever is held since (only
    /// another surface, [`Self::clear`], forgets them).
    square_nodes: Vec<usize>,
    square: Vec<f64>,
    /// The last solve and its answer.
    last_solve: Option<(SolveKey, ContactState)>,
    /// What the last LCP on a sphere leaves for the next one's test of far candidates.
    pub(super) previous: Option<PreviousSolve>,
    /// Solves answered by the last state (no LCP solved).
    pub repeated_solves: usize,
}

impl ContactWorkspace {
    pub fn new() -> Self {
        Self::default()
    }

    fn clear(&mut self, n_surface: usize) {
        self.last_solve = None;
        self.previous = None;
        self.rows.clear();
        self.live_rows = 0;
        self.cols.clear();
        self.columns.clear();
        self.norms.clear();
        self.square_nodes.clear();
        self.square.clear();
        self.row_of = vec![usize::MAX; n_surface];
        self.col_of = vec![usize::MAX; n_surface];
    }

    /// The last answer if the solve `key` is the last one again.
    pub(super) fn repeated(&mut self, key: &SolveKey) -> Option<ContactState> {
        let state = self.last_solve.as_ref().filter(|(last, _)| last == key).map(|(_, state)| state.clone());
        self.repeated_solves += usize::from(state.is_some());
        state
    }

    pub(super) fn remember(&mut self, key: SolveKey, state: &ContactState) {
        self.last_solve = Some((key, state.clone()));
    }

    /// Makes sure G₍rows, cols₎ is held, building in `compliance` what the held rows and columns
    /// need of it beyond what the caller ensured (new rows against columns held from earlier solves).
    pub(super) fn cover(&mut self, compliance: &mut SurfaceCompliance, rows: &[usize], cols: &[usize]) {
        let n_surface = compliance.surface().len();
        let surface = compliance.surface() as *const ArticularSurface as usize;
        if self.surface != surface || self.row_of.len() != n_surface {
            self.clear(n_surface);
            self.surface = surface;
        }
        let missing = |of: &[usize], nodes: &[usize]| -> Vec<usize> {
            let mut m: Vec<usize> = nodes.iter().copied().filter(|&j| of[j] == usize::MAX).collect();
            m.sort_unstable();
            m.dedup();
            m
        };
        let (mut new_rows, mut new_cols) = (missing(&self.row_of, rows), missing(&self.col_of, cols));
        if new_rows.is_empty() && new_cols.is_empty() {
            return;
        }
        if self.live_rows + new_rows.len() > KEEP_FACTOR * rows.len() + SLACK_NODES
            || self.cols.len() + new_cols.len() > KEEP_FACTOR * cols.len() + SLACK_NODES
        {
            self.clear(n_surface);
            (new_rows, new_cols) = (missing(&self.row_of, rows), missing(&self.col_of, cols));
        }
        if !new_rows.is_empty() {
            // Held columns this solve does not ask for are dropped rather than extended to the new
            // rows: extending them would build compliance between nodes no solve has put together.
            self.keep_columns(cols);
        }
        if !new_rows.is_empty() && !self.cols.is_empty() {
            compliance.ensure_between(&new_rows, &self.cols);
            let first = self.rows.len();
            for (column, norms) in self.columns.iter_mut().zip(&mut self.norms) {
                column.resize(9 * (first + new_rows.len()), 0.0);
                norms.resize(first + new_rows.len(), 0.0);
            }
            let (columns, norms) = (&mut self.columns, &mut self.norms);
            compliance.visit_blocks(&new_rows, &self.cols, |r, s, g| write_block(&mut columns[s], &mut norms[s], first + r, g));
        }
        for &i in &new_rows {
            self.row_of[i] = self.rows.len();
            self.rows.push(i);
        }
        self.live_rows += new_rows.len();
        if !new_cols.is_empty() {
            // Likewise held rows this solve does not ask for are dropped before the new columns.
            self.keep_rows(rows);
            let live: Vec<(usize, usize)> = self.rows.iter().enumerate().filter(|&(_, &i)| i != HOLE).map(|(r, &i)| (r, i)).collect();
            let live_nodes: Vec<usize> = live.iter().map(|&(_, i)| i).collect();
            compliance.ensure_between(&live_nodes, &new_cols);
            let first = self.cols.len();
            for &j in &new_cols {
                self.col_of[j] = self.cols.len();
                self.cols.push(j);
                self.columns.push(vec![0.0; 9 * self.rows.len()]);
                self.norms.push(vec![0.0f32; self.rows.len()]);
            }
            let (columns, norms) = (&mut self.columns[first..], &mut self.norms[first..]);
            compliance.visit_blocks(&live_nodes, &new_cols, |r, s, g| write_block(&mut columns[s], &mut norms[s], live[r].0, g));
        }
    }

    /// Keeps only the held columns of `cols` (in their order), forgetting the others.
    fn keep_columns(&mut self, cols: &[usize]) {
        let mut wanted = vec![false; self.col_of.len()];
        for &j in cols {
            wanted[j] = true;
        }
        let held = std::mem::take(&mut self.cols);
        let columns = std::mem::take(&mut self.columns);
        let norms = std::mem::take(&mut self.norms);
        for ((j, column), norm) in held.into_iter().zip(columns).zip(norms) {
            if wanted[j] {
                self.col_of[j] = self.cols.len();
                self.cols.push(j);
                self.columns.push(column);
                self.norms.push(norm);
            } else {
                self.col_of[j] = usize::MAX;
            }
        }
    }

    /// Keeps only the held rows of `rows`: the others become holes, and the columns are compacted
    /// (rows kept in their order) once holes are more than half of the slots.
    fn keep_rows(&mut self, rows: &[usize]) {
        let mut wanted = vec![false; self.row_of.len()];
        for &i in rows {
            wanted[i] = true;
        }
        for slot in self.rows.iter_mut() {
            if *slot != HOLE && !wanted[*slot] {
                self.row_of[*slot] = usize::MAX;
                *slot = HOLE;
                self.live_rows -= 1;
            }
        }
        if 2 * self.live_rows >= self.rows.len() {
            return;
        }
        let kept: Vec<usize> = (0..self.rows.len()).filter(|&r| self.rows[r] != HOLE).collect();
        for (column, norms) in self.columns.iter_mut().zip(&mut self.norms) {
            for (to, &r) in kept.iter().enumerate() {
                column.copy_within(9 * r..9 * r + 9, 9 * to);
                norms[to] = norms[r];
            }
            column.truncate(9 * kept.len());
            norms.truncate(kept.len());
        }
        self.rows = kept.iter().map(|&r| self.rows[r]).collect();
        for (r, &i) in self.rows.iter().enumerate() {
            self.row_of[i] = r;
        }
    }

    /// Row slots of the held columns (held rows and holes): each column's blocks and norms run
    /// over these.
    pub(super) fn row_slots(&self) -> usize {
        self.rows.len()
    }

    /// Whether the column of surface node j is held.
    pub(super) fn holds_column(&self, j: usize) -> bool {
        self.col_of.get(j).is_some_and(|&c| c != usize::MAX)
    }

    /// Slot of surface node i among the held rows (`cover` must have held it).
    pub(super) fn row(&self, i: usize) -> usize {
        self.row_of[i]
    }

    /// The blocks G_{rows[r], j} of column node j over the held rows ((G)ₖd at 9r + 3d + k).
    pub(super) fn blocks_of(&self, j: usize) -> &[f64] {
        &self.columns[self.col_of[j]]
    }

    /// ‖G_{rows[r], j}‖_F of column node j over the held rows (at r).
    pub(super) fn norms_of(&self, j: usize) -> &[f32] {
        &self.norms[self.col_of[j]]
    }

    /// G among `nodes` (held as rows and columns) as one 3m × 3m column-major matrix, block
    /// (r, s) = G_{nodes[r], nodes[s]}: entry (3r + k, 3s + d) at (3s + d)·3m + 3r + k.
    pub(super) fn square(&mut self, nodes: &[usize]) -> &[f64] {
        if self.square_nodes != nodes {
            self.square_nodes = nodes.to_vec();
            let slots: Vec<usize> = nodes.iter().map(|&i| 9 * self.row_of[i]).collect();
            let n = 3 * nodes.len();
            // Every entry is written below: only a longer answer than the last needs new memory.
            self.square.truncate(n * n);
            self.square.resize(n * n, 0.0);
            if n == 0 {
                return &self.square;
            }
            // Column node s fills columns 3s..3s + 3 (copies: any split over threads gives the same).
            let (columns, col_of) = (&self.columns, &self.col_of);
            self.square.par_chunks_mut(3 * n).zip(nodes).with_min_len(SQUARE_COLUMNS_PER_TASK).for_each(|(out, &j)| {
                let column = &columns[col_of[j]];
                for d in 0..3 {
                    for (r, &slot) in slots.iter().enumerate() {
                        out[d * n + 3 * r..d * n + 3 * r + 3].copy_from_slice(&column[slot + 3 * d..slot + 3 * d + 3]);
                    }
                }
            });
        }
        &self.square
    }
}

/// The smallest single-precision number not below `value` (≥ 0).
pub(super) fn round_up_to_f32(value: f64) -> f32 {
    let rounded = value as f32;
    if f64::from(rounded) < value { rounded.next_up() } else { rounded }
}

/// Writes the block G (column-major, (k, d) at 3d + k) at row slot `slot` of a held column
/// ((G)ₖd at 9·slot + 3d + k) and its Frobenius norm, rounded up to single precision, to `norms`.
fn write_block(column: &mut [f64], norms: &mut [f32], slot: usize, g: &[f64; 9]) {
    column[9 * slot..9 * slot + 9].copy_from_slice(g);
    norms[slot] = round_up_to_f32(Matrix3::from_column_slice(g).norm());
}
