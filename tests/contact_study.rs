//! Whole-program checks of the contact study (docs/MODEL.md §11): equilibrium, symmetry, the
//! response to a tilted load and the convergence of Newton. A coarser mesh than the default
//! keeps these quick; the accuracy against Hertz and CalculiX is in `validation/`.

mod common;

use glenosim::study::{run_contact_study, ContactStudyResult};

fn run(load: [f64; 3]) -> ContactStudyResult {
    let text = format!(
        "[mesh]\ncontact_size_mm = 0.6\nfine_radius_mm = 9.0\n[load]\nhead_force_n = [{}, {}, {}]\n",
        load[0], load[1], load[2]
    );
    run_contact_study(&common::scenario(&text)).unwrap()
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn integrated_contact_force_balances_the_applied_load_axial_and_tilted() {
    let tilt = 20f64.to_radians();
    for load in [[0.0, 0.0, -500.0], [0.0, 500.0 * tilt.sin(), -500.0 * tilt.cos()]] {
        let r = run(load);
        assert!(r.converged);
        let f = r.summary.contact.force_n;
        let err = norm([f[0] - load[0], f[1] - load[1], f[2] - load[2]]) / norm(load);
        // docs/MODEL.md §11 / issue 2 target: 0.1 %. The integrated Σλn differs from the head force −∇E
        // only by the O(u/R) rotation of the nodal normals, far below that.
        assert!(err < 1e-3, "load {load:?}: integrated {f:?}, relative error {err:e}");
    }
}

#[test]
fn axial_load_on_symmetric_implant_gives_a_centred_pressure_field() {
    let r = run([0.0, 0.0, -500.0]);
    let cop = r.summary.contact.centre_of_pressure_mm;
    let t = r.summary.head.translation_mm;
    let contact_radius = (r.summary.contact.area_mm2 / std::f64::consts::PI).sqrt();
    // The ring mesh is symmetric up to its discretisation; allow 1 % of the contact radius.
    assert!(cop[0].abs() < 0.01 * contact_radius && cop[1].abs() < 0.01 * contact_radius, "centre of pressure {cop:?}");
    // Laterally the head is held only by the conformity of the joint: a lateral offset t
    // tilts the contact force by t/(R_glenoid − R_head), i.e. a restoring force F·t/6 mm.
    // Require the offset caused by the mesh's asymmetry to be worth less than 0.1 % of F.
    let lateral = (t[0] * t[0] + t[1] * t[1]).sqrt();
    assert!(lateral < 1e-3 * (30.0 - 24.0), "head translation {t:?}");
    // Isotropy of the pressure field: second moments about x and y agree within 2 %, the
    // scatter of a ring mesh whose node count changes from ring to ring.
    let mut mxx = 0.0;
    let mut myy = 0.0;
    for (n, p) in r.mesh.nodes_mm.iter().zip(&r.pressure_mpa) {
        mxx += p * n[0] * n[0];
        myy += p * n[1] * n[1];
    }
    assert!((mxx - myy).abs() < 0.02 * (mxx + myy) / 2.0, "second moments {mxx} vs {myy}");
}

#[test]
fn tilted_load_moves_the_head_and_the_centre_of_pressure_towards_the_tilt() {
    let tilt = 20f64.to_radians();
    let r = run([0.0, 500.0 * tilt.sin(), -500.0 * tilt.cos()]);
    let cop = r.summary.contact.centre_of_pressure_mm;
    let t = r.summary.head.translation_mm;
    assert!(cop[1] > 1.0, "centre of pressure {cop:?} should move superiorly");
    assert!(t[1] > 0.5, "head translation {t:?} should be superior");
    // In a sphere-in-sphere joint the contact force passes through the head centre, so the
    // centre of pressure lies on the load line through it: its direction from the head
    // centre is the load direction (to the accuracy of the faceted surface).
    let c = r.summary.head.centre_mm;
    let d = [cop[0] - c[0], cop[1] - c[1], cop[2] - c[2]];
    let f = [0.0, tilt.sin(), -tilt.cos()];
    let cos = (d[0] * f[0] + d[1] * f[1] + d[2] * f[2]) / norm(d);
    assert!(cos > 0.999, "centre of pressure off the load line: cos = {cos}");
}

#[test]
fn newton_converges_quadratically_near_the_solution() {
    let load = [0.0, 100.0, -480.0];
    let r = run(load);
    let h: Vec<f64> = r.summary.solver.newton.residual_history_n.iter().map(|v| v / norm(load)).collect();
    assert!(r.converged, "{h:?}");
    // Near the solution (relative residual below 0.1) and above round-off (1e-12, that is
    // 1e-14 N·mm of energy noise over N-sized forces) quadratic convergence means
    // log e_{k+1} ≈ 2 log e_k + log C; require an order of at least 1.8 on every such pair.
    let pairs: Vec<(f64, f64)> =
        h.windows(2).map(|w| (w[0], w[1])).filter(|&(a, b)| a < 0.1 && b > 1e-12).collect();
    assert!(!pairs.is_empty(), "no Newton step near the solution to judge: {h:?}");
    for (a, b) in pairs {
        let order = b.ln() / a.ln();
        assert!(order >= 1.8, "convergence order {order:.2} from {a:e} to {b:e}; history {h:?}");
    }
}
