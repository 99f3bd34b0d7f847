//! The data the pose problem hands to the force sharing (`solve::sharing_data`), on the ten
//! default units (built from the scenario's muscle tables, hence a test outside the library).

use glenosim::geometry::{arm_pose, reference_head_centre_mm, ScapularRhythm};
use glenosim::muscle::{arm_load, evaluate_all};
use glenosim::scenario::muscles::default_units;
use glenosim::solve::sharing_data::SharingData;
use nalgebra::Vector3;

/// Every directional derivative of the data against central differences of the data,
/// with passive tension on so that q and F_other depend on c.
#[test]
fn data_derivatives_match_central_differences() {
    let mut units = default_units().unwrap();
    for u in &mut units {
        u.passive_force = true;
    }
    let rhythm = ScapularRhythm::constant_ratio(2.0).unwrap();
    // 34.45°: the plane of the scapula at rest (its internal rotation, `geometry::frames`).
    let pose = arm_pose(120.0, 34.45, 0.0, &rhythm).unwrap();
    // Off the reference centre in all three axes, so that no symmetry hides an error.
    let c = reference_head_centre_mm() + Vector3::new(0.7, -0.4, 0.3);
    let at = |c: Vector3<f64>| evaluate_all(&units, &pose, c, 24.0);
    let muscles = at(c);
    assert!(muscles.iter().any(|m| m.passive_force_n > 0.0), "no passive tension to test");
    let loads = arm_load::external_loads(&pose, c, 3.75, 20.0);
    let data = SharingData::new(&units, &muscles, &loads, c);
    // h = 1e-4 mm and 1e-6 relative: as the path-derivative test of the muscles (`tests/muscle_paths.rs`) (truncation
    // (h/ℓ)² ≤ 1e-9, round-off ~1e-9 relative).
    let h = 1e-4;
    let close = |a: &[f64], b: &[f64], what: &str| {
        let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-3);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-6 * scale, "{what}: {a:?} vs FD {b:?}");
        }
    };
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = h;
        let (mp, mm) = (at(c + e), at(c - e));
        // The loads ride on the humerus: they move with c.
        let (lp, lm) = (arm_load::external_loads(&pose, c + e, 3.75, 20.0), arm_load::external_loads(&pose, c - e, 3.75, 20.0));
        let (p, m) = (SharingData::new(&units, &mp, &lp, c + e), SharingData::new(&units, &mm, &lm, c - e));
        let fd = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| (x - y) / (2.0 * h)).collect() };
        let flat = |v: &[[f64; 3]]| -> Vec<f64> { v.iter().flatten().copied().collect() };
        let d = data.derivative(k, true);
        close(&flat(&d.moment_arms_mm), &fd(&flat(&p.moment_arms_mm), &flat(&m.moment_arms_mm)), "moment arms");
        close(&d.external_moment_nmm, &fd(&p.external_moment_nmm, &m.external_moment_nmm), "q");
        close(&d.max_force_n, &fd(&p.max_force_n, &m.max_force_n), "F_max");
        close(&flat(&d.lines_of_action), &fd(&flat(&p.lines_of_action), &flat(&m.lines_of_action)), "lines of action");
        close(&d.other_force_n, &fd(p.other_force_n.as_slice(), m.other_force_n.as_slice()), "F_other");
        assert!(data.derivative(k, false).lines_of_action.is_empty());
    }
}
