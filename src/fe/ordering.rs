//! A fill-reducing ordering of the free nodes by geometric nested dissection (docs/MODEL.md §3).
//!
//! The node set is split by a plane normal to a coordinate axis; the nodes above it that share an
//! element with a node below form the separator. Both halves are ordered first
//! (recursively), then the separator, so that eliminating one half never fills the other:
//! fill is confined to each half and to the separator. Sets of at most [`LEAF_NODES`] nodes
//! keep their order. A node's three degrees of freedom stay together. On the thin glenoid
//! layer the separators are short cuts across it, shorter than the dense top of an approximate
//! minimum degree ordering; `ElasticBody::new` keeps whichever of the two gives the smaller factor.

use crate::mesh::GlenoidMesh;

/// Node sets this small are not split further.
const LEAF_NODES: usize = 48;

/// The ordering as (forward, inverse) arrays over the free DOFs: `forward[k]` is the DOF in
/// position k, `inverse[dof]` its position (faer's `Perm` convention).
pub(crate) fn nested_dissection(mesh: &GlenoidMesh, free_dof_of_node: &[Option<usize>], n_free: usize) -> (Vec<usize>, Vec<usize>) {
    let n = mesh.nodes_mm.len();
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    for tet in &mesh.tets {
        for &a in tet {
            for &b in tet {
                if a != b && free_dof_of_node[a].is_some() && free_dof_of_node[b].is_some() {
                    neighbours[a].push(b);
                }
            }
        }
    }
    for list in neighbours.iter_mut() {
        list.sort_unstable();
        list.dedup();
    }
    let free: Vec<usize> = (0..n).filter(|&i| free_dof_of_node[i].is_some()).collect();
    let mut order = Vec::with_capacity(free.len());
    let mut side = vec![Side::Out; n];
    dissect(free, &mesh.nodes_mm, &neighbours, &mut side, &mut order);
    let mut forward = Vec::with_capacity(n_free);
    for &node in &order {
        let dof = free_dof_of_node[node].expect("only free nodes are ordered");
        forward.extend([dof, dof + 1, dof + 2]);
    }
    let mut inverse = vec![0; n_free];
    for (k, &dof) in forward.iter().enumerate() {
        inverse[dof] = k;
    }
    (forward, inverse)
}

#[derive(Clone, Copy, PartialEq)]
enum Side {
    Out,
    Lower,
    Upper,
}

/// Appends `set` to `order`: lower half, upper half, then the separator. Of the cuts at the 30,
/// 40, 50, 60 and 70 % quantiles of each coordinate, the one with the smallest separator is
/// taken (on a graded mesh the median cut of the widest axis runs through the finest zone).
fn dissect(set: Vec<usize>, points: &[[f64; 3]], neighbours: &[Vec<usize>], side: &mut [Side], order: &mut Vec<usize>) {
    if set.len() <= LEAF_NODES {
        order.extend(set);
        return;
    }
    let mut best: Option<(Vec<usize>, Vec<usize>, Vec<usize>)> = None;
    for axis in 0..3 {
        let mut values: Vec<f64> = set.iter().map(|&j| points[j][axis]).collect();
        values.sort_by(f64::total_cmp);
        for quantile in [0.5, 0.4, 0.6, 0.3, 0.7] {
            let cut = values[((values.len() as f64) * quantile) as usize];
            let (lower, upper, separator) = split(&set, points, neighbours, side, axis, cut);
            if lower.is_empty() || upper.is_empty() {
                continue;
            }
            if best.as_ref().is_none_or(|b| separator.len() < b.2.len()) {
                best = Some((lower, upper, separator));
            }
        }
    }
    match best {
        Some((lower, upper, separator)) => {
            dissect(lower, points, neighbours, side, order);
            dissect(upper, points, neighbours, side, order);
            order.extend(separator);
        }
        // No coordinate splits the set (its nodes coincide along every axis): keep it whole.
        None => order.extend(set),
    }
}

/// The nodes of `set` below `cut` along `axis`, those above it, and the separator: the nodes
/// above it that share an element with a node below.
fn split(set: &[usize], points: &[[f64; 3]], neighbours: &[Vec<usize>], side: &mut [Side], axis: usize, cut: f64) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    for &j in set {
        side[j] = if points[j][axis] < cut { Side::Lower } else { Side::Upper };
    }
    let (mut lower, mut upper, mut separator) = (Vec::new(), Vec::new(), Vec::new());
    for &j in set {
        if side[j] == Side::Lower {
            lower.push(j);
        } else if neighbours[j].iter().any(|&k| side[k] == Side::Lower) {
            separator.push(j);
        } else {
            upper.push(j);
        }
    }
    for &j in set {
        side[j] = Side::Out;
    }
    (lower, upper, separator)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::tests::box_mesh;
    use crate::fe::{ElasticBody, Material};

    #[test]
    fn nested_dissection_is_a_permutation_keeping_each_nodes_dofs_together_and_solves_alike() {
        let mesh = box_mesh([14, 10, 3], [7.0, 5.0, 1.5]);
        let body = ElasticBody::new(&mesh, &Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }).unwrap();
        let free: Vec<Option<usize>> = (0..mesh.nodes_mm.len()).map(|i| body.free_dof(i)).collect();
        let n_free = body.stats.free_dofs;
        let (forward, inverse) = nested_dissection(&mesh, &free, n_free);
        assert_eq!(forward.len(), n_free);
        for (k, &dof) in forward.iter().enumerate() {
            assert_eq!(inverse[dof], k);
            if k % 3 == 0 {
                assert_eq!((dof % 3, forward[k + 1], forward[k + 2]), (0, dof + 1, dof + 2), "a node's DOFs stay together");
            }
        }
        // Whichever ordering the body kept, its K⁻¹ is symmetric (Maxwell–Betti reciprocity):
        // u_a under a unit force at b equals u_b under a unit force at a, to round-off.
        let (a, b) = (mesh.nodes_mm.len() - 1, mesh.nodes_mm.len() / 2);
        let ua = body.displacements_mm(&[(b, [0.0, 0.0, 1.0])])[a][2];
        let ub = body.displacements_mm(&[(a, [0.0, 0.0, 1.0])])[b][2];
        assert!((ua - ub).abs() < 1e-12 * ua.abs().max(ub.abs()), "{ua} vs {ub}");
    }
}
