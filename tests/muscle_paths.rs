//! The muscle paths of the ten default units (built from the scenario's muscle tables): derivatives against finite differences, continuity of moment
//! arms over the sweep and over head translations, and the physics identities of the element.

use nalgebra::{Matrix3, Vector3};

use std::path::Path;

use glenosim::geometry::{arm_pose, reference_head_centre_mm, ArmPose, ScapularRhythm};
use glenosim::muscle::*;
use glenosim::scenario::kinematics::{KinematicsConfig, RhythmConfig};
use glenosim::scenario::muscles::{default_muscles, default_units, muscle_unit, Body, MuscleUnitConfig, PointFrame, WrapConfig};

const HEAD_MM: f64 = 24.0;

fn poses() -> Vec<ArmPose> {
    KinematicsConfig::default()
        .kinematics(Path::new("."))
        .unwrap()
        .poses()
        .unwrap()
}

fn translations() -> Vec<Vector3<f64>> {
    let mut v = vec![Vector3::zeros()];
    for k in 0..3 {
        for s in [-3.0, 3.0] {
            let mut e = Vector3::zeros();
            e[k] = s;
            v.push(e);
        }
    }
    v.push(Vector3::new(2.0, -2.0, 1.0));
    v.push(Vector3::new(-1.7, 1.7, -1.7));
    v
}

/// Relative difference ‖a − b‖ / max(‖b‖, floor).
fn rel(a: Matrix3<f64>, b: Matrix3<f64>, floor: f64) -> f64 {
    (a - b).norm() / b.norm().max(floor)
}

#[test]
fn default_units_build_with_the_expected_wraps() {
    // data/muscles_default.toml: every unit wraps the implant head itself (offset 0), the deltoid
    // included (validation/muscle_audit/README.md)
    let units = default_units().unwrap();
    assert_eq!(units.len(), 11);
    for u in &units {
        assert!(matches!(u.wrap, Some(WrapSurface::HumeralHead { radius_offset_mm }) if radius_offset_mm == 0.0), "{}", u.name);
        assert!(!u.scapula_points_mm.is_empty() && !u.humerus_points_mm.is_empty());
    }
    let c = reference_head_centre_mm();
    let p = &poses()[0];
    let tm = units.iter().find(|u| u.name == "teres_minor").unwrap();
    assert!(evaluate(tm, p, c, HEAD_MM).flags.humerus_point_lifted, "TeresMinor2-P2 lies 23.7 mm from the GH centre, inside the 24 mm head");
}

#[test]
fn derivatives_match_central_differences() {
    let units = default_units().unwrap();
    let all = poses();
    let c0 = reference_head_centre_mm();
    let h = 1e-4;
    let mut checked = 0;
    for pose in all.iter().step_by(15) {
        for dc in translations() {
            let c = c0 + dc;
            for u in &units {
                let s = evaluate(u, pose, c, HEAD_MM);
                let (mut jd, mut jr, mut gf, mut gl) = (Matrix3::zeros(), Matrix3::zeros(), Vector3::zeros(), Vector3::zeros());
                let mut same_branch = true;
                for k in 0..3 {
                    let mut e = Vector3::zeros();
                    e[k] = h;
                    let p = evaluate(u, pose, c + e, HEAD_MM);
                    let m = evaluate(u, pose, c - e, HEAD_MM);
                    same_branch &= p.flags.wrapped == s.flags.wrapped && m.flags.wrapped == s.flags.wrapped;
                    jd.set_column(k, &((p.line_of_action - m.line_of_action) / (2.0 * h)));
                    jr.set_column(k, &((p.moment_arm_mm - m.moment_arm_mm) / (2.0 * h)));
                    gf[k] = (p.max_force_n - m.max_force_n) / (2.0 * h);
                    gl[k] = (p.length_mm - m.length_mm) / (2.0 * h);
                }
                if !same_branch {
                    continue; // straddles the wrap/unwrap transition, where ∂d/∂c jumps
                }
                checked += 1;
                let ctx = format!("{} at {}° dc={dc:?}", u.name, pose.elevation_deg);
                assert!(rel(s.d_line_of_action_dc, jd, 1e-3) < 1e-6, "d {ctx}: {} vs {jd}", s.d_line_of_action_dc);
                assert!(rel(s.d_moment_arm_dc, jr, 1e-2) < 1e-6, "r {ctx}: {} vs {jr}", s.d_moment_arm_dc);
                assert!((s.d_length_dc - gl).norm() < 1e-6 * gl.norm().max(1.0), "L {ctx}");
                assert!((s.d_max_force_dc - gf).norm() < 1e-6 * gf.norm().max(1e-2), "F {ctx}: {} vs {gf}", s.d_max_force_dc);
            }
        }
    }
    assert!(checked > 900, "{checked}");
}

/// Max |Δr| between neighbouring poses of the default sweep, per unit, at head centre c.
fn sweep_jumps(units: &[MuscleUnit], poses: &[ArmPose], dc: Vector3<f64>) -> Vec<f64> {
    let c = reference_head_centre_mm() + dc;
    units
        .iter()
        .map(|u| {
            let r: Vec<Vector3<f64>> = poses.iter().map(|p| evaluate(u, p, c, HEAD_MM).moment_arm_mm).collect();
            r.windows(2).map(|w| (w[1] - w[0]).norm()).fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn moment_arms_are_continuous_over_the_sweep_and_head_translations() {
    let units = default_units().unwrap();
    let all = poses();
    let mut worst = vec![0.0f64; units.len()];
    for dc in translations() {
        for (w, j) in worst.iter_mut().zip(sweep_jumps(&units, &all, dc)) {
            *w = w.max(j);
        }
    }
    for (u, w) in units.iter().zip(&worst) {
        eprintln!("max |Δr| between 1° poses, {:<24} {w:.3} mm", u.name);
        assert!(*w < 2.0, "{}: {w}", u.name);
    }
    // translations at fixed poses: 0.1 mm steps from −3 to +3 mm along each axis
    let c0 = reference_head_centre_mm();
    for pose in all.iter().step_by(10) {
        for u in &units {
            for k in 0..3 {
                let mut prev: Option<Vector3<f64>> = None;
                for i in -30..=30 {
                    let mut e = Vector3::zeros();
                    e[k] = 0.1 * i as f64;
                    let r = evaluate(u, pose, c0 + e, HEAD_MM).moment_arm_mm;
                    if let Some(p) = prev {
                        assert!((r - p).norm() < 0.25, "{} at {}°: jump {}", u.name, pose.elevation_deg, (r - p).norm());
                    }
                    prev = Some(r);
                }
            }
        }
    }
}

#[test]
fn wrap_side_stays_far_from_ambiguous() {
    let units = default_units().unwrap();
    let c0 = reference_head_centre_mm();
    for u in &units {
        let mut m = f64::INFINITY;
        for pose in &poses() {
            for dc in translations() {
                m = m.min(evaluate(u, pose, c0 + dc, HEAD_MM).wrap_side_margin_deg);
            }
        }
        eprintln!("smallest wrap side margin {:<24} {m:.1}°", u.name);
        assert!(m > 15.0, "{}: {m}", u.name);
    }
}

#[test]
fn element_identities_hold() {
    let units = default_units().unwrap();
    let c = reference_head_centre_mm() + Vector3::new(0.5, -1.0, 0.3);
    for pose in poses().iter().step_by(7) {
        for u in &units {
            let s = evaluate(u, pose, c, HEAD_MM);
            assert!((s.line_of_action.norm() - 1.0).abs() < 1e-12);
            // r = (a − c) × d, and it equals the moment of the tension at the insertion side
            assert!((s.moment_arm_mm - (s.application_point_mm - c).cross(&s.line_of_action)).norm() < 1e-9);
            if s.flags.wrapped {
                let rho = HEAD_MM + match u.wrap { Some(WrapSurface::HumeralHead { radius_offset_mm }) => radius_offset_mm, _ => 0.0 };
                assert!((s.moment_arm_mm.norm() - rho).abs() < 1e-9, "{}", u.name);
            } else {
                // straight: geometric tangent is (f/ℓ)(I − d dᵀ)
                let d = s.line_of_action;
                let k = 100.0 / s.free_length_mm * (Matrix3::identity() - d * d.transpose());
                assert!((s.geometric_tangent(100.0) - k).norm() < 1e-9 * k.norm(), "{}", u.name);
            }
            assert!(s.max_force_n > 0.0 && s.max_force_n <= u.peak_force_n() + 1e-9);
            assert_eq!(s.passive_force_n, 0.0);
            assert!(s.path_points_mm.len() >= 2);
        }
    }
}

#[test]
fn moment_arm_matches_virtual_work_of_a_rotation() {
    // r · k = −dL/dφ for a small rotation φ of the humerus about axis k through c
    let units = default_units().unwrap();
    let c = reference_head_centre_mm();
    let base = poses()[60].clone();
    for u in &units {
        let s = evaluate(u, &base, c, HEAD_MM);
        for k in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
            let eps = 1e-6;
            let mut p = base.clone();
            let mut m = base.clone();
            p.humerus_to_scapula = nalgebra::Rotation3::from_axis_angle(&k, eps) * base.humerus_to_scapula;
            m.humerus_to_scapula = nalgebra::Rotation3::from_axis_angle(&k, -eps) * base.humerus_to_scapula;
            let dl = (evaluate(u, &p, c, HEAD_MM).length_mm - evaluate(u, &m, c, HEAD_MM).length_mm) / (2.0 * eps);
            assert!((s.moment_arm_mm.dot(&k) + dl).abs() < 1e-5 * s.moment_arm_mm.norm().max(1.0), "{}: {} vs {} {:?} {}", u.name, s.moment_arm_mm.dot(&k), -dl, s.flags, s.moment_arm_mm.norm());
        }
    }
}

#[test]
fn abduction_moment_arms_have_the_expected_signs() {
    let units = default_units().unwrap();
    let c = reference_head_centre_mm();
    let p = &poses()[60];
    let abd = |name: &str| -> f64 {
        let u = units.iter().find(|u| u.name == name).unwrap();
        -evaluate(u, p, c, HEAD_MM).moment_arm_mm.x // abduction = rotation about −x (scapula frame)
    };
    assert!(abd("deltoid_middle") > 20.0);
    assert!(abd("supraspinatus_anterior") > 10.0);
}

#[test]
fn passive_force_and_cylinder_wraps_work() {
    let mut cfg: MuscleUnitConfig = default_muscles().unwrap().into_iter().find(|u| u.name == "deltoid_middle").unwrap();
    cfg.name = "cyl".into();
    cfg.wrap = vec![WrapConfig::Cylinder {
        body: Body::Humerus,
        centre_mm: [0.0, -20.0, 0.0],
        axis: [1.0, 0.0, 0.0],
        radius_mm: 30.0,
        frame: PointFrame::Glenosim,
    }];
    let u = muscle_unit(&cfg, true).unwrap();
    let c = reference_head_centre_mm();
    let all = poses();
    let mut wrapped = 0;
    let mut prev: Option<Vector3<f64>> = None;
    for pose in &all {
        let s = evaluate(&u, pose, c, HEAD_MM);
        wrapped += s.flags.wrapped as usize;
        if let Some(p) = prev {
            assert!((s.moment_arm_mm - p).norm() < 2.0);
        }
        prev = Some(s.moment_arm_mm);
        // FD derivative (step 1e-4) against a coarser independent difference (step 1e-3)
        let h = 1e-3;
        let mut jd = Matrix3::zeros();
        let mut same = true;
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let a = evaluate(&u, pose, c + e, HEAD_MM);
            let b = evaluate(&u, pose, c - e, HEAD_MM);
            same &= a.flags.wrapped == s.flags.wrapped && b.flags.wrapped == s.flags.wrapped;
            jd.set_column(k, &((a.line_of_action - b.line_of_action) / (2.0 * h)));
        }
        if same {
            assert!(rel(s.d_line_of_action_dc, jd, 1e-3) < 1e-5, "{}°", pose.elevation_deg);
        }
        assert!(s.passive_force_n >= 0.0);
    }
    assert!(wrapped > 0);
}

#[test]
fn moment_arms_are_continuous_with_inman_ratio_rhythm_too() {
    let cfg = KinematicsConfig {
        rhythm: RhythmConfig::Ratio { gh_to_st_ratio: 2.0 },
        ..KinematicsConfig::default()
    };
    let all = cfg.kinematics(Path::new(".")).unwrap().poses().unwrap();
    let units = default_units().unwrap();
    for dc in translations() {
        for (u, j) in units.iter().zip(sweep_jumps(&units, &all, dc)) {
            assert!(j < 2.0, "{}: {j}", u.name);
        }
    }
}

// The muscle element (`muscle::element`): its force fd and tangent against central differences.
/// A tension that depends on c through the unit's own capacity: f(c) = 0.3 F_max(c) + 50 N,
/// so both terms of the element tangent are exercised.
fn element_tension(s: &MuscleState) -> (f64, Vector3<f64>) {
    (0.3 * s.max_force_n + 50.0, 0.3 * s.d_max_force_dc)
}

#[test]
fn element_tangent_matches_central_differences_wrapped_and_straight() {
    let units = default_units().unwrap();
    let rhythm = ScapularRhythm::constant_ratio(2.0).unwrap();
    let c0 = reference_head_centre_mm();
    // Step and tolerance as in `derivatives_match_central_differences` above:
    // h = 1e-4 mm gives truncation (h/ℓ)² ≤ 1e-9 and round-off ~1e-9 relative.
    let h = 1e-4;
    let (mut wrapped, mut straight) = (0, 0);
    for elevation in [0.0, 30.0, 60.0, 90.0, 120.0, 150.0] {
        // 34.45°: the plane of the scapula at rest (its internal rotation, `geometry::frames`).
        let pose = arm_pose(elevation, 34.45, 0.0, &rhythm).unwrap();
        for dc in [Vector3::zeros(), Vector3::new(1.5, -2.0, 0.5), Vector3::new(-2.0, 2.5, -1.0)] {
            let c = c0 + dc;
            for u in &units {
                let s = evaluate(u, &pose, c, HEAD_MM);
                let (f, df) = element_tension(&s);
                let mut fd = Matrix3::zeros();
                let mut same_branch = true;
                for k in 0..3 {
                    let mut e = Vector3::zeros();
                    e[k] = h;
                    let p = evaluate(u, &pose, c + e, HEAD_MM);
                    let m = evaluate(u, &pose, c - e, HEAD_MM);
                    same_branch &= p.flags.wrapped == s.flags.wrapped && m.flags.wrapped == s.flags.wrapped;
                    fd.set_column(k, &((p.element_force(element_tension(&p).0) - m.element_force(element_tension(&m).0)) / (2.0 * h)));
                }
                if !same_branch {
                    continue; // straddles the wrap/unwrap transition, where ∂d/∂c jumps
                }
                if s.flags.wrapped { wrapped += 1 } else { straight += 1 }
                let j = s.element_tangent(f, df);
                let err = (j - fd).norm() / fd.norm().max(1e-3);
                assert!(err < 1e-6, "{} at {elevation}° dc={dc:?}: {j} vs FD {fd} ({err:e})", u.name);
            }
        }
    }
    assert!(wrapped > 20 && straight > 20, "both branches must be checked: {wrapped} wrapped, {straight} straight");
}
