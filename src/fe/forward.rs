//! Forward solves with unit loads that keep only the rows they reach, and the compliance
//! entries they give (docs/MODEL.md §4).
//!
//! With the factor P K Pᵀ = L Lᵀ (P the fill-reducing ordering), the compliance between two
//! degrees of freedom is
//!
//! ```text
//! (K⁻¹)ᵢⱼ = eᵢᵀ Pᵀ L⁻ᵀ L⁻¹ P eⱼ = yᵢ · yⱼ,    yᵢ = L⁻¹ P eᵢ.
//! ```
//!
//! `yᵢ` is zero outside the rows of the supernodes on the elimination-tree path from the
//! supernode holding row `P eᵢ` to the root (a forward solve only ever moves values from a
//! supernode to its ancestors). So a few neighbouring unit loads need only the supernodes on
//! their paths, and no backward solve at all: the entries come from dot products of the `y`s
//! over the supernodes two paths share. That is far less work than a full solve, whose backward
//! half touches every row, when only entries among a few surface nodes are wanted.

use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use faer::{Accum, Mat, MatRef, Par};

/// The supernodal structure of the factor the partial solves walk.
pub(crate) struct EliminationTree {
    /// First row (column of L) of each supernode, and one past its last: `begin[s]..begin[s + 1]`.
    begin: Vec<usize>,
    /// Parent supernode of each (the one holding its first off-diagonal row); `usize::MAX` at a root.
    parent: Vec<usize>,
    /// Supernode of each permuted row.
    supernode_of_row: Vec<usize>,
    /// Permuted row of each original degree of freedom (P eᵢ = e_{row_of_dof[i]}).
    row_of_dof: Vec<usize>,
}

impl EliminationTree {
    /// The tree of a supernodal factor (`ElasticBody` always asks faer for one).
    pub(crate) fn new(symbolic: &SymbolicCholesky<usize>) -> Self {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("the factor is forced supernodal in ElasticBody::new")
        };
        let n_super = sn.n_supernodes();
        let mut begin = sn.supernode_begin().to_vec();
        begin.push(sn.nrows());
        let mut supernode_of_row = vec![0; sn.nrows()];
        for s in 0..n_super {
            supernode_of_row[begin[s]..begin[s + 1]].fill(s);
        }
        let parent = (0..n_super).map(|s| sn.supernode(s).pattern().first().map_or(usize::MAX, |&r| supernode_of_row[r])).collect();
        let row_of_dof = match symbolic.perm() {
            Some(perm) => perm.arrays().1.to_vec(),
            None => (0..sn.nrows()).collect(),
        };
        Self { begin, parent, supernode_of_row, row_of_dof }
    }

    fn n_supernodes(&self) -> usize {
        self.parent.len()
    }

    fn width(&self, s: usize) -> usize {
        self.begin[s + 1] - self.begin[s]
    }
}

/// `Y = L⁻¹ P [e_{d₁} … e_{dₖ}]` for unit loads at degrees of freedom `d`, stored on the rows of
/// the supernodes it reaches only.
pub struct ForwardSolution {
    /// The supernodes reached, ascending (children before parents).
    supernodes: Vec<usize>,
    /// Where each reached supernode's rows start in `values`, and how many there are.
    offsets: Vec<usize>,
    widths: Vec<usize>,
    /// The reached rows × k, column-major.
    values: Mat<f64>,
}

impl ForwardSolution {
    /// The forward solve L Y = P E for unit loads E at `dofs`, restricted to the reach.
    ///
    /// Supernode by supernode, in ascending order: `Y_s ← L_ss⁻¹ Y_s` (its dense lower triangle),
    /// then `Y_r −= L_rs Y_s` on the rows r below it, which all lie in ancestors, hence in the reach.
    pub(crate) fn of_unit_loads(tree: &EliminationTree, symbolic: &SymbolicCholesky<usize>, l_values: &[f64], dofs: &[usize]) -> Self {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("the factor is forced supernodal in ElasticBody::new")
        };
        let mut slot = vec![usize::MAX; tree.n_supernodes()];
        let mut supernodes = Vec::new();
        for &d in dofs {
            let mut s = tree.supernode_of_row[tree.row_of_dof[d]];
            while s != usize::MAX && slot[s] == usize::MAX {
                slot[s] = 0;
                supernodes.push(s);
                s = tree.parent[s];
            }
        }
        supernodes.sort_unstable();
        let widths: Vec<usize> = supernodes.iter().map(|&s| tree.width(s)).collect();
        let mut offsets = Vec::with_capacity(supernodes.len());
        let mut rows = 0;
        for (k, &s) in supernodes.iter().enumerate() {
            slot[s] = k;
            offsets.push(rows);
            rows += widths[k];
        }
        let compact_row = |row: usize| {
            let s = tree.supernode_of_row[row];
            offsets[slot[s]] + row - tree.begin[s]
        };
        let mut values = Mat::<f64>::zeros(rows, dofs.len());
        for (c, &d) in dofs.iter().enumerate() {
            values[(compact_row(tree.row_of_dof[d]), c)] = 1.0;
        }
        let col_ptr = sn.col_ptr_for_val();
        let mut update = Mat::<f64>::zeros(0, 0);
        for (k, &s) in supernodes.iter().enumerate() {
            let (pattern, width) = (sn.supernode(s).pattern(), widths[k]);
            let l_s = MatRef::from_column_major_slice(&l_values[col_ptr[s]..col_ptr[s + 1]], width + pattern.len(), width);
            let (l_top, l_below) = l_s.split_at_row(width);
            let mut y_s = values.as_mut().subrows_mut(offsets[k], width);
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(l_top, y_s.as_mut(), Par::Seq);
            if pattern.is_empty() {
                continue;
            }
            update.resize_with(pattern.len(), dofs.len(), |_, _| 0.0);
            faer::linalg::matmul::matmul(update.as_mut(), Accum::Replace, l_below, y_s.as_ref(), 1.0, Par::Seq);
            let target: Vec<usize> = pattern.iter().map(|&row| compact_row(row)).collect();
            for c in 0..dofs.len() {
                for (p, &r) in target.iter().enumerate() {
                    values[(r, c)] -= update[(p, c)];
                }
            }
        }
        Self { supernodes, offsets, widths, values }
    }

    /// Number of unit loads (columns).
    pub fn ncols(&self) -> usize {
        self.values.ncols()
    }

    /// Rows kept (the reach).
    pub fn nrows(&self) -> usize {
        self.values.nrows()
    }

    /// `Aᵀ B` = the compliance between the loads of `self` (rows) and of `other` (columns): the
    /// dot products over the supernodes both reach. Shared supernodes that sit next to each other
    /// in both (the common path up to the root, mostly) form one run of rows, one product each.
    pub fn compliance_with(&self, other: &ForwardSolution) -> Mat<f64> {
        let (mut i, mut j) = (0, 0);
        // Runs of shared rows: (start in self, start in other, length).
        let mut runs: Vec<(usize, usize, usize)> = Vec::new();
        while i < self.supernodes.len() && j < other.supernodes.len() {
            match self.supernodes[i].cmp(&other.supernodes[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    let (oa, ob, w) = (self.offsets[i], other.offsets[j], self.widths[i]);
                    match runs.last_mut() {
                        Some(run) if run.0 + run.2 == oa && run.1 + run.2 == ob => run.2 += w,
                        _ => runs.push((oa, ob, w)),
                    }
                    i += 1;
                    j += 1;
                }
            }
        }
        let mut out = Mat::<f64>::zeros(self.ncols(), other.ncols());
        for &(oa, ob, w) in &runs {
            let (a, b) = (self.values.as_ref().subrows(oa, w), other.values.as_ref().subrows(ob, w));
            faer::linalg::matmul::matmul(out.as_mut(), Accum::Add, a.transpose(), b, 1.0, Par::Seq);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::fe::tests::box_mesh;
    use crate::fe::{ElasticBody, Material};
    use faer::Mat;

    #[test]
    fn dot_products_of_partial_forward_solves_are_the_entries_of_the_inverse() {
        let mesh = box_mesh([10, 8, 3], [5.0, 4.0, 1.5]);
        let body = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }).unwrap();
        let n = body.stats.free_dofs;
        let (a_dofs, b_dofs) = ([0, 1, 2, n / 2], [n - 1, n / 3, 5]);
        let (ya, yb) = (body.forward_unit_solves(&a_dofs), body.forward_unit_solves(&b_dofs));
        assert!(ya.nrows() < n, "a partial solve keeps fewer rows ({}) than the system has ({n})", ya.nrows());
        let g = ya.compliance_with(&yb);
        // Against full solves K x = e_j: (K⁻¹)ᵢⱼ = x_i; agreement to round-off.
        let mut x = Mat::<f64>::zeros(n, b_dofs.len());
        for (c, &d) in b_dofs.iter().enumerate() {
            x[(d, c)] = 1.0;
        }
        body.solve_in_place(&mut x);
        let scale = (0..b_dofs.len()).map(|c| x[(b_dofs[c], c)].abs()).fold(0.0, f64::max);
        for (r, &i) in a_dofs.iter().enumerate() {
            for c in 0..b_dofs.len() {
                assert!((g[(r, c)] - x[(i, c)]).abs() < 1e-12 * scale, "({i}, {}) {} vs {}", b_dofs[c], g[(r, c)], x[(i, c)]);
            }
        }
    }
}
