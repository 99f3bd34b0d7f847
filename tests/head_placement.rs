//! The head's placement on the humeral cut (`[implant] head_offset_*_mm`): the insertions stay on
//! the humerus, so the moment arms about the head centre follow; checked against hand
//! calculations, and zero offset leaves everything as it was.

use std::path::Path;

use nalgebra::Vector3;

use glenosim::geometry::{reference_head_centre_mm, HeadPlacement, HumeralCut};
use glenosim::muscle::arm_load::ArmLoads;
use glenosim::muscle::{evaluate, MuscleUnit};
use glenosim::scenario::kinematics::KinematicsConfig;
use glenosim::scenario::muscles::default_units;
use glenosim::scenario::LoadedScenario;

const HEAD_MM: f64 = 24.0;

/// Scapular-plane abduction turns the shaft (−y) towards lateral (+z): a rotation about −x of the
/// scapula frame (`geometry::kinematics`), so the abduction moment arm is −rₓ.
fn abduction_arm(r: Vector3<f64>) -> f64 {
    -r.x
}

fn lateral_offset(d_mm: f64) -> Vector3<f64> {
    HeadPlacement::new(d_mm, 0.0, 0.0).unwrap().offset_humerus_mm(&HumeralCut::standard())
}

#[test]
fn lateral_offset_changes_the_middle_deltoid_arm_as_the_wrap_geometry_says() {
    // At 0° the middle deltoid runs from the acromion (S) over the head to the deltoid tuberosity
    // (H) and wraps the head sphere (radius ρ = 24 mm, centred on the head centre c). A path wrapped
    // on a great circle leaves the sphere at a tangent point t with t ⊥ d, so its moment arm about c
    // is r = t × d, of length ρ, normal to the plane of c, S and H, turning H towards S:
    // r = ρ (h × s)/|h × s| with h = H − c, s = S − c. The head moved by o on the cut puts the
    // insertion at h = R_GH (h₀ − o) from the head centre.
    let pose = &KinematicsConfig::default().kinematics(Path::new(".")).unwrap().poses().unwrap()[0];
    assert_eq!(pose.elevation_deg, 0.0);
    let c = reference_head_centre_mm();
    let delt = default_units().unwrap().into_iter().find(|u| u.name == "deltoid_middle").unwrap();
    let hand = |d_mm: f64| {
        let h = pose.humerus_to_scapula * (delt.humerus_joint_point_mm() - lateral_offset(d_mm));
        let s = delt.scapula_joint_point_mm() - c;
        abduction_arm(HEAD_MM * h.cross(&s).normalize())
    };
    let mut arms = Vec::new();
    for d in [0.0, 4.0, 8.0] {
        let state = evaluate(&delt.with_head_offset(lateral_offset(d)), pose, c, HEAD_MM);
        assert!(state.flags.wrapped, "the middle deltoid wraps the head at 0° (offset {d} mm)");
        assert!((state.moment_arm_mm.norm() - HEAD_MM).abs() < 1e-9, "a wrapped arm is the wrap radius");
        // the code's tangent-point construction against the plane of c, S, H: same to round-off
        let code = abduction_arm(state.moment_arm_mm);
        assert!((code - hand(d)).abs() < 1e-9, "offset {d} mm: code {code} mm, hand {} mm", hand(d));
        arms.push(code);
    }
    // the change the offset makes is the hand calculation's (to round-off), and it is not nil
    assert!(((arms[2] - arms[0]) - (hand(8.0) - hand(0.0))).abs() < 1e-9);
    assert!((arms[2] - arms[0]).abs() > 1e-3, "8 mm of lateral offset moves the wrap plane: {arms:?}");
}

#[test]
fn a_straight_unit_s_arm_changes_by_the_offset_along_a_vertical_line() {
    // A unit with no wrap pulling straight up from an insertion 30 mm lateral of the head centre,
    // 50 mm below it (the arm hanging with R_GH = I, so humerus and scapula axes agree). Its abduction
    // arm about c is the lateral distance of its line from c: 30 mm. The head moved d mm laterally
    // (+z; set directly, not through the inclined cut) puts the insertion 30 − d mm lateral of the
    // head centre. S lies 1e6 mm above, so the line tilts by d/1e6 rad and the arm is 30 − d plus
    // 50 mm · d/1e6 ≤ 5e-4 mm at d = 10 mm: the tolerance 1e-3 mm.
    let mut pose = KinematicsConfig::default().kinematics(Path::new(".")).unwrap().poses().unwrap()[0].clone();
    pose.humerus_to_scapula = nalgebra::Rotation3::identity();
    let c = Vector3::new(0.0, 0.0, 0.0);
    let unit = MuscleUnit {
        name: "straight".into(),
        scapula_points_mm: vec![Vector3::new(0.0, 1e6, 30.0)],
        humerus_points_mm: vec![Vector3::new(0.0, -50.0, 30.0)],
        wrap: None,
        pcsa_cm2: 10.0,
        specific_tension_n_per_cm2: 33.0,
        optimal_fibre_length_mm: 100.0,
        tendon_slack_length_mm: 1e6 - 20.0,
        pennation_deg: 0.0,
        force_length: Default::default(),
        passive_force: false,
    };
    for d in [0.0, 4.0, 10.0] {
        let moved = unit.with_head_offset(Vector3::new(0.0, 0.0, d));
        let r = evaluate(&moved, &pose, c, HEAD_MM).moment_arm_mm;
        // r = (H − c) × d̂ with d̂ ≈ +y: r ≈ (30 − d) ẑ × ŷ = −(30 − d) x̂, an abduction arm of 30 − d
        assert!((abduction_arm(r) - (30.0 - d)).abs() < 1e-3, "offset {d}: arm {}", abduction_arm(r));
    }
}

#[test]
fn zero_offset_leaves_units_and_loads_bit_for_bit() {
    let pose = &KinematicsConfig::default().kinematics(Path::new(".")).unwrap().poses().unwrap()[40];
    let zero = HeadPlacement::default().offset_humerus_mm(&HumeralCut::standard());
    for u in default_units().unwrap() {
        assert_eq!(u.with_head_offset(zero), u);
    }
    let loads = ArmLoads::weight_and_hand(pose, 3.75, 19.6);
    assert_eq!(loads.clone().with_head_offset(pose, zero), loads);
    // a nonzero offset moves every load point by −R_GH o and no force
    let o = lateral_offset(5.0);
    let moved = loads.clone().with_head_offset(pose, o);
    for ((f0, r0), (f1, r1)) in loads.forces.iter().zip(&moved.forces) {
        assert_eq!(f0, f1);
        assert!((r1 - (r0 - pose.humerus_to_scapula * o)).norm() < 1e-12);
    }
}

#[test]
fn offsets_are_scenario_keys_checked_by_name() {
    let ok = LoadedScenario::from_str("[implant]\nhead_offset_ml_mm = 4.0\nhead_offset_height_mm = -2.0\n", Path::new("s.toml")).unwrap();
    let p = ok.scenario.implant.head_placement().unwrap();
    assert_eq!((p.ml_mm, p.ap_mm, p.height_mm), (4.0, 0.0, -2.0));
    assert!(ok.resolved_toml().contains("head_offset_ap_mm = 0.0"), "glenosim check prints the default");
    let e = LoadedScenario::from_str("[implant]\nhead_offset_ap_mm = 40.0\n", Path::new("s.toml")).unwrap_err().to_string();
    assert!(e.contains("implant.head_offset_ap_mm") && e.contains("15"), "{e}");
    let e = LoadedScenario::from_str("[implant]\nhead_offset_lateral_mm = 4.0\n", Path::new("s.toml")).unwrap_err().to_string();
    assert!(e.contains("head_offset_lateral_mm"), "unknown keys are errors: {e}");
}
