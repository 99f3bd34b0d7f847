//! An elastic-foundation (Winkler) stand-in for the contact, used only to predict where the
//! head goes: it needs no compliance, so a Newton run on it can wander over the
//! surface for free, and the exact contact is then solved from its answer (issue 12, part 2;
//! docs/MODEL.md §9, Predictor).
//!
//! Each surface node i carries its tributary area Aᵢ on an independent spring bed of modulus
//! k (N/mm³): with the rigid gap g⁰ᵢ = ρᵢ − R (ρᵢ = |Xᵢ − c|, nᵢ = (Xᵢ − c)/ρᵢ),
//!
//! ```text
//! λᵢ = k Aᵢ max(0, −g⁰ᵢ),   E = ½ Σ k Aᵢ (g⁰ᵢ)²  (g⁰ᵢ < 0),
//! ∇E = Σ λᵢ nᵢ,   ∇²E = Σ k Aᵢ [nᵢnᵢᵀ + g⁰ᵢ (I − nᵢnᵢᵀ)/ρᵢ],   ∂λᵢ/∂c = k Aᵢ nᵢ
//! ```
//!
//! (∇ρᵢ = −nᵢ, ∇²ρᵢ = (I − nᵢnᵢᵀ)/ρᵢ). The modulus of a thin layer of thickness h bonded to a
//! rigid back is k = (1 − ν)E / ((1 + ν)(1 − 2ν)h) (Johnson 1985, *Contact Mechanics*, §9.2,
//! the elastic foundation model). Its answer is not reported: only where the exact solve starts.

use nalgebra::{Matrix3, Vector3};

use super::{contact_moment, projector, ArticularSurface, ContactState, HeadPose, HeadShape};
use crate::fe::Material;

/// The foundation modulus k of a layer of thickness `thickness_mm` bonded to a rigid back,
/// N/mm³ (module docs).
pub fn foundation_modulus_n_per_mm3(material: &Material, thickness_mm: f64) -> f64 {
    let (e, nu) = (material.young_modulus_mpa, material.poisson_ratio);
    (1.0 - nu) * e / ((1.0 + nu) * (1.0 - 2.0 * nu) * thickness_mm)
}

/// The foundation contact at head centre `c` (glenoid frame): every penetrating surface node
/// pushes back along its radial direction (module docs). Surface displacements are reported as
/// zero: only the force and stiffness on the head are meant to be used.
pub fn solve_foundation_contact(
    surface: &ArticularSurface,
    head_centre_mm: Vector3<f64>,
    head_radius_mm: f64,
    modulus_n_per_mm3: f64,
) -> ContactState {
    let mut state = ContactState {
        head_centre_mm,
        head_radius_mm,
        active: Vec::new(),
        node_force_n: Vec::new(),
        normals: Vec::new(),
        distances_mm: Vec::new(),
        displacement_mm: Vec::new(),
        energy_nmm: 0.0,
        energy_gradient_n: Vector3::zeros(),
        dforce_dcentre: Vec::new(),
        stiffness_n_per_mm: Matrix3::zeros(),
        iterations: 0,
        max_displacement_mm: 0.0,
        touches_rim: false,
        moment_on_head_nmm: Vector3::zeros(),
        moment_gradient_n: Matrix3::zeros(),
    };
    for (i, x) in surface.positions_mm.iter().enumerate() {
        let rho = (x - head_centre_mm).norm();
        let g0 = rho - head_radius_mm;
        if g0 >= 0.0 {
            continue;
        }
        let n = (x - head_centre_mm) / rho;
        press_node(&mut state, surface, i, modulus_n_per_mm3, rho, g0, n, projector(&n) * (g0 / rho));
    }
    state
}

/// Adds penetrating node i (distance ρ to the centre, gap g⁰ < 0, normal n) to the foundation
/// state; `curvature_times_gap` is g⁰W (g⁰Pᵢ/ρᵢ on a sphere), the second term of ∇²E.
#[allow(clippy::too_many_arguments)]
fn press_node(
    state: &mut ContactState,
    surface: &ArticularSurface,
    i: usize,
    modulus_n_per_mm3: f64,
    rho: f64,
    g0: f64,
    n: Vector3<f64>,
    curvature_times_gap: Matrix3<f64>,
) {
    let spring = modulus_n_per_mm3 * surface.tributary_area_mm2[i];
    let lambda = -spring * g0;
    state.active.push(i);
    state.node_force_n.push(lambda);
    state.normals.push(n);
    state.distances_mm.push(rho);
    state.displacement_mm.push(Vector3::zeros());
    state.energy_nmm += 0.5 * spring * g0 * g0;
    state.energy_gradient_n += n * lambda;
    state.dforce_dcentre.push(n * spring);
    state.stiffness_n_per_mm += (n * n.transpose() + curvature_times_gap) * spring;
    state.max_displacement_mm = state.max_displacement_mm.max(-g0);
    state.touches_rim |= surface.on_rim[i];
}

/// The foundation contact of a head of any shape: the sphere's closed form when it is one;
/// else with the signed distance d, normal N and W of [`HeadPose::project`],
/// λᵢ = kAᵢ max(0, −dᵢ), ∇E = Σ λᵢNᵢ, ∇²E = Σ kAᵢ(NᵢNᵢᵀ + dᵢWᵢ), and the contact moment about c
/// (docs/MODEL.md §16).
pub fn solve_foundation_contact_on(
    surface: &ArticularSurface,
    head_centre_mm: Vector3<f64>,
    head: &HeadPose,
    modulus_n_per_mm3: f64,
) -> ContactState {
    if let HeadShape::Sphere { radius_mm } = head.shape {
        return solve_foundation_contact(surface, head_centre_mm, *radius_mm, modulus_n_per_mm3);
    }
    let mut state = solve_foundation_contact(surface, head_centre_mm, 0.0, modulus_n_per_mm3);
    state.head_radius_mm = head.shape.equivalent_radius_mm();
    let mut curvature = Vec::new();
    let reach = head.shape.bounding_radius_mm();
    for (i, x) in surface.positions_mm.iter().enumerate() {
        let rho = (x - head_centre_mm).norm();
        if rho >= reach {
            continue;
        }
        let proj = head.project(*x, head_centre_mm);
        let g0 = proj.distance_mm;
        if g0 >= 0.0 {
            continue;
        }
        press_node(&mut state, surface, i, modulus_n_per_mm3, rho, g0, proj.normal, proj.curvature_per_mm * g0);
        curvature.push(proj.curvature_per_mm);
    }
    let positions = state.active.iter().map(|&i| surface.positions_mm[i]);
    (state.moment_on_head_nmm, state.moment_gradient_n) =
        contact_moment(positions, head_centre_mm, &state.node_force_n, &state.normals, &curvature, &state.dforce_dcentre);
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::tests::box_mesh;

    /// The stiffness is the derivative of −F_head: central differences on a flat box surface
    /// pressed by a sphere (step 1e-5 mm; the error of the difference is O(h²·∂³E) ≈ 1e-8 of K,
    /// so 1e-5 relative is loose and still catches a wrong term).
    #[test]
    fn foundation_stiffness_is_the_derivative_of_the_head_force() {
        let mesh = box_mesh([12, 12, 4], [6.0, 6.0, 2.0]);
        let surface = ArticularSurface::new(&mesh);
        let k = foundation_modulus_n_per_mm3(&Material { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }, 2.0);
        // ν = 0.4: (0.6 · 500) / (1.4 · 0.2 · 2) = 535.7 N/mm³.
        assert!((k - 0.6 * 500.0 / (1.4 * 0.2 * 2.0)).abs() < 1e-9);
        let c = Vector3::new(3.1, 2.9, 2.0 + 5.0 - 0.05);
        let state = solve_foundation_contact(&surface, c, 5.0, k);
        assert!(state.active.len() >= 3, "the sphere presses several nodes");
        let h = 1e-5;
        for d in 0..3 {
            let mut dc = Vector3::zeros();
            dc[d] = h;
            let plus = solve_foundation_contact(&surface, c + dc, 5.0, k).force_on_head_n();
            let minus = solve_foundation_contact(&surface, c - dc, 5.0, k).force_on_head_n();
            let column = -(plus - minus) / (2.0 * h);
            let exact = state.stiffness_n_per_mm().column(d).into_owned();
            assert!((column - exact).norm() < 1e-5 * state.stiffness_n_per_mm().norm(), "column {d}: {column} vs {exact}");
        }
    }
}
