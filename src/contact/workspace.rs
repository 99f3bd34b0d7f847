//! What a run of contact solves (a pose's Newton iterates, a sweep's poses) keeps for the next
//! solve: the compliance among its nodes gathered into compact dense columns, and the last answer.
//!
//! A contact solve needs G₍candidates, active₎: the Delassus columns Dₘₖ = nₘᵀ Gₘⱼ nₖ over every
//! candidate, and G_AA for the state and stiffness. Read from the store, each such block is a few
//! doubles out of a column as long as the whole surface, so one solve touches tens of megabytes
//! scattered through memory. The candidates and active nodes of the next Newton iterate, and of the
//! next pose of a sweep, are nearly the same nodes, so [`ContactWorkspace`] keeps the blocks among
//! them in dense columns and gathers from the store ([`SurfaceCompliance::gather`]) only the rows and
//! columns it does not hold yet. The values are copies, and a solve repeated at the same head centre
//! (the patch margin's next round starts where the last one converged) is answered by the last
//! state, which the LCP's unique solution would reproduce: what a solve returns does not depend on
//! what was held before, so results do not depend on the order of solves.

use nalgebra::{Rotation3, Vector3};

use super::{ArticularSurface, ContactSettings, ContactState, HeadPose, HeadShape, SurfaceCompliance};

/// Held rows or columns beyond this multiple of those asked for (plus [`SLACK_NODES`]) make the
/// next gather start afresh, so that a sweep whose patch travels does not drag every node it passed.
const KEEP_FACTOR: usize = 2;
const SLACK_NODES: usize = 256;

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

/// Compliance blocks G₍rows, columns₎ among surface nodes held as dense columns, and the last solve.
/// Meant for the solves on one glenoid; handed another surface, it starts afresh.
#[derive(Default)]
pub struct ContactWorkspace {
    /// Address of the surface the held blocks belong to.
    surface: usize,
    /// Surface nodes of the rows and of the columns held, in the order they came.
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// Slot of each surface node among `rows` / `cols` (`usize::MAX` if not held).
    row_of: Vec<usize>,
    col_of: Vec<usize>,
    /// Per held column node j: the blocks G_{rows[r], j} one after the other, (G_{rows[r], j})ₖd at
    /// 9r + 3d + k (a candidate's block is 9 neighbouring numbers).
    columns: Vec<Vec<f64>>,
    /// The nodes of the last [`Self::square`] and its answer (column-major): a Newton run's
    /// iterates mostly keep their active set.
    square_nodes: Vec<usize>,
    square: Vec<f64>,
    /// The last solve and its answer.
    last_solve: Option<(SolveKey, ContactState)>,
    /// Solves answered by the last state (no LCP solved).
    pub repeated_solves: usize,
}

impl ContactWorkspace {
    pub fn new() -> Self {
        Self::default()
    }

    fn clear(&mut self, n_surface: usize) {
        self.last_solve = None;
        self.rows.clear();
        self.cols.clear();
        self.columns.clear();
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
        if self.rows.len() + new_rows.len() > KEEP_FACTOR * rows.len() + SLACK_NODES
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
            let g = compliance.gather(&new_rows, &self.cols);
            for (s, column) in self.columns.iter_mut().enumerate() {
                append_blocks(column, &g, s, new_rows.len());
            }
        }
        for &i in &new_rows {
            self.row_of[i] = self.rows.len();
            self.rows.push(i);
        }
        if !new_cols.is_empty() {
            // Likewise held rows this solve does not ask for are dropped before the new columns.
            self.keep_rows(rows);
            compliance.ensure_between(&self.rows, &new_cols);
            let g = compliance.gather(&self.rows, &new_cols);
            for (s, &j) in new_cols.iter().enumerate() {
                self.col_of[j] = self.cols.len();
                self.cols.push(j);
                let mut column = Vec::with_capacity(9 * self.rows.len());
                append_blocks(&mut column, &g, s, self.rows.len());
                self.columns.push(column);
            }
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
        for (j, column) in held.into_iter().zip(columns) {
            if wanted[j] {
                self.col_of[j] = self.cols.len();
                self.cols.push(j);
                self.columns.push(column);
            } else {
                self.col_of[j] = usize::MAX;
            }
        }
        self.square_nodes.clear();
    }

    /// Keeps only the held rows of `rows` (in their order) in every held column.
    fn keep_rows(&mut self, rows: &[usize]) {
        let mut wanted = vec![false; self.row_of.len()];
        for &i in rows {
            wanted[i] = true;
        }
        if self.rows.iter().all(|&i| wanted[i]) {
            return;
        }
        let kept: Vec<usize> = (0..self.rows.len()).filter(|&r| wanted[self.rows[r]]).collect();
        for column in self.columns.iter_mut() {
            *column = kept.iter().flat_map(|&r| column[9 * r..9 * r + 9].iter().copied()).collect();
        }
        for &i in &self.rows {
            self.row_of[i] = usize::MAX;
        }
        self.rows = kept.iter().map(|&r| self.rows[r]).collect();
        for (r, &i) in self.rows.iter().enumerate() {
            self.row_of[i] = r;
        }
        self.square_nodes.clear();
    }

    /// Slot of surface node i among the held rows (`cover` must have held it).
    pub(super) fn row(&self, i: usize) -> usize {
        self.row_of[i]
    }

    /// The blocks G_{rows[r], j} of column node j over the held rows ((G)ₖd at 9r + 3d + k).
    pub(super) fn blocks_of(&self, j: usize) -> &[f64] {
        &self.columns[self.col_of[j]]
    }

    /// G among `nodes` (held as rows and columns) as one 3m × 3m column-major matrix, block
    /// (r, s) = G_{nodes[r], nodes[s]}: entry (3r + k, 3s + d) at (3s + d)·3m + 3r + k.
    pub(super) fn square(&mut self, nodes: &[usize]) -> &[f64] {
        if self.square_nodes != nodes {
            self.square_nodes = nodes.to_vec();
            let slots: Vec<usize> = nodes.iter().map(|&i| 9 * self.row_of[i]).collect();
            self.square.clear();
            for &j in nodes {
                let column = &self.columns[self.col_of[j]];
                for d in 0..3 {
                    for &slot in &slots {
                        self.square.extend_from_slice(&column[slot + 3 * d..slot + 3 * d + 3]);
                    }
                }
            }
        }
        &self.square
    }
}

/// Appends the blocks of column s of a gathered 3r × 3c matrix `g` (its `rows` rows) to `column`,
/// block after block: (G)ₖd of row r at 9r + 3d + k.
fn append_blocks(column: &mut Vec<f64>, g: &faer::Mat<f64>, s: usize, rows: usize) {
    let parts: [&[f64]; 3] = std::array::from_fn(|d| g.col_as_slice(3 * s + d));
    for r in 0..rows {
        for part in parts {
            column.extend_from_slice(&part[3 * r..3 * r + 3]);
        }
    }
}
