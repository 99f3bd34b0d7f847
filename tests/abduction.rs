//! Whole-program checks of the abduction study (issue 3, docs/MODEL.md §7–§11): convergence and
//! equilibrium of every pose, agreement of the two stress algorithms, EMG fed the stress
//! activations, the exact tangent, quadratic convergence, and bad input found before solving.
//! A coarser mesh (contact size 0.6 mm) and 10° steps keep them quick; the full default
//! study is run by `default_study_converges_and_every_pose_balances`.

mod common;

use std::path::PathBuf;

use common::{glenosim_command, repo_path, scenario};

use glenosim::contact::{ContactSettings, ContactWorkspace};
use glenosim::sharing::QpAlgorithm;
use glenosim::solve::pose::{evaluate_pose, solve_pose, PoseInput, PoseProfile, PoseSharing};
use glenosim::solve::NewtonSettings;
use glenosim::study::abduction::{run_abduction_on, run_abduction_study, setup, PoseStatus};
use glenosim::study::prepare_implant;
use nalgebra::Vector3;


const COARSE: &str = "[mesh]\ncontact_size_mm = 0.6\n";
/// The stress method alone within a 25° stability cone (the default study's constraint before
/// the implant's own limit; without one the default muscle set dislocates the head at most
/// angles: see README, "The abduction study").
const CONE: &str = "[sharing]\nmethods = [\"stress\"]\nstability = { kind = \"cone\", half_angle_deg = 25.0 }\n";
/// The stress method alone, no stability limit (the muscles alone hold the head).
const STRESS_ALONE: &str = "[sharing]\nmethods = [\"stress\"]\nstability = { kind = \"none\" }\n";

/// What a tangent check found: poses with active stability facets, and with units at a positive lower
/// bound (a minimum activation or an EMG bound).
#[derive(Default, Debug)]
struct TangentCheck {
    with_facets: usize,
    with_positive_lower_bound: usize,
    /// Poses where the stability limit decides the forces (`PoseEvaluation::stability_active`).
    with_stability_active: usize,
}

/// The coupled tangent ∂r/∂c of one pose against central differences, at 30° and 90°, with the
/// scenario's `[sharing]` (stability limit, minimum activations, EMG bounds), for the stress method or
/// (`emg`) the EMG method with the scenario's EMG table.
fn check_pose_tangent(text: &str, emg: bool) -> TangentCheck {
    let loaded = scenario(text);
    let s = setup(&loaded).unwrap();
    let prepared = prepare_implant(&loaded).unwrap();
    let mut compliance = prepared.compliance();
    let settings = ContactSettings::default();
    let mut found = TangentCheck::default();
    let names: Vec<String> = s.units.iter().map(|u| u.name.clone()).collect();
    let algorithm = s.sharing.algorithm;
    for elevation in [30.0, 90.0] {
        let pose = s.kinematics.as_ref().unwrap().pose(elevation).unwrap();
        let sharing = if emg {
            let targets = s.emg.as_ref().expect("the scenario has [sharing.emg]").targets(&names, elevation);
            PoseSharing::Emg { algorithm, targets, untracked: Default::default() }
        } else {
            PoseSharing::Stress { algorithm }
        };
        let loads = glenosim::muscle::arm_load::ArmLoads::weight_and_hand(&pose, 3.75, 0.0);
        let input = PoseInput {
            units: &s.units,
            pose: &pose,
            frame: &s.frame,
            head_radius_mm: s.head_radius_mm,
            head: s.head_at(&pose),
            glenoid_radius_mm: 30.0,
            loads: &loads,
            sharing: &sharing,
            stability: s.stability,
            co_contraction: if emg { &s.co_contraction_emg } else { &s.co_contraction },
            rim_check: None,
        };
        // A head pressed 0.05 mm into the glenoid and shifted: in contact, not in equilibrium.
        // (the head's reach towards the glenoid at this pose: its radius for the sphere)
        let reach = s.head_at(&pose).support_mm(-Vector3::z());
        let c = s.frame.point_to_scapula(Vector3::new(0.2, 0.3, reach - 0.05));
        let e = evaluate_pose(&input, &mut compliance, c, &[], &settings).unwrap();
        assert!(e.contact.active.len() > 10);
        let facets = e.sharing.active_facets.iter().filter(|&&b| b).count();
        found.with_facets += (facets > 0) as usize;
        found.with_stability_active += e.stability_active as usize;
        let positive_lower =
            (0..names.len()).filter(|&i| e.sharing.active_lower[i] && e.sharing.forces_n[i] > 0.0).count();
        found.with_positive_lower_bound += (positive_lower > 0) as usize;
        // Central differences, h = 1e-5 mm: truncation O(h²·r''') ~ 1e-8 relative, round-off
        // ~1e-16·|r|/h ~ 1e-9 relative; no active set (contact nodes, muscles at bounds, cone
        // facets) changes.
        let h = 1e-5;
        let j = e.jacobian_n_per_mm;
        let mut worst = 0.0f64;
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = h;
            let p = evaluate_pose(&input, &mut compliance, c + d, &e.contact.active, &settings).unwrap();
            let m = evaluate_pose(&input, &mut compliance, c - d, &e.contact.active, &settings).unwrap();
            assert_eq!(p.contact.active, e.contact.active);
            assert_eq!(p.sharing.active_lower, e.sharing.active_lower);
            assert_eq!(p.sharing.active_upper, e.sharing.active_upper);
            assert_eq!(p.sharing.active_facets, e.sharing.active_facets);
            let fd = (p.residual_n - m.residual_n) / (2.0 * h);
            let err = (fd - j.column(k)).norm() / j.norm();
            worst = worst.max(err);
            assert!(err < 1e-5, "{elevation}°: column {k}: tangent {:?} vs FD {:?} ({err:e})", j.column(k), fd);
        }
        println!(
            "pose tangent, {:?}, emg {emg}, {elevation}°: {facets} active facets, {positive_lower} units at a positive \
             lower bound, joint force {:?}° off the normal, contact moment {:.1} N·mm, max relative FD error {worst:.2e}",
            s.stability, e.sharing.joint_force_angle_deg, e.contact.moment_on_head_nmm.norm()
        );
    }
    found
}

#[test]
fn pose_tangent_matches_finite_differences() {
    check_pose_tangent(&format!("{COARSE}{STRESS_ALONE}"), false);
}

/// Off a sphere the contact moment about c joins the sharing's moment equation; the tangent
/// with its ∂M/∂c still matches central differences (same step and tolerance as above). The
/// ellipsoid is turned with the humerus at 30° and 90°, so its contact force misses the centre.
#[test]
fn pose_tangent_matches_finite_differences_with_an_ellipsoidal_head() {
    check_pose_tangent(&format!("{COARSE}{STRESS_ALONE}[implant]\nhead_semi_axes_mm = [23.0, 25.0, 24.0]\n"), false);
}

/// The same with a CAD head: a level-5 icosphere STL (mean edge 0.9 mm) through parry's BVH and the
/// quadric patches, stretched 5 % supero–inferiorly (radii of curvature up to 26.5 mm, inside the 30 mm cavity) so that its contact moment is not zero.
#[test]
fn pose_tangent_matches_finite_differences_with_a_mesh_head() {
    let dir = scratch("tangent_mesh");
    let (v, t) = glenosim::contact::head_shape::icosphere(24.0, 5);
    let stretched = v.into_iter().map(|p| [p[0], 1.05 * p[1], p[2]]).collect();
    let stl = dir.join("head.stl");
    glenosim::input::stl::write_stl(&stl, &glenosim::input::triangle_surface::TriangleSurface { vertices_mm: stretched, triangles: t }).unwrap();
    check_pose_tangent(&format!("{COARSE}{STRESS_ALONE}[implant]\nhead_mesh = {:?}\n", stl.display().to_string()), false);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pose_tangent_matches_finite_differences_with_the_stability_cone() {
    let found = check_pose_tangent(&format!("{COARSE}{CONE}"), false);
    assert!(found.with_facets > 0, "the cone should bind at 30° or 90°");
}

#[test]
fn pose_tangent_matches_finite_differences_with_the_implant_rim_limit() {
    // a 4° margin inside the 30° rim: the default muscles' joint force lies beyond 26° at these poses
    let found = check_pose_tangent(&format!("{COARSE}[sharing]\nmethods = [\"stress\"]\nstability = {{ kind = \"implant\", margin_deg = 4.0 }}\n"), false);
    assert!(found.with_facets > 0, "the rim limit should bind at 30° or 90°: {found:?}");
}

#[test]
fn pose_tangent_matches_finite_differences_with_the_soft_criterion() {
    // The penalty on the shear is in the QP's Hessian; its rows move with the lines of action. Both methods.
    let soft = "[sharing]\nalgorithm = \"direct\"\nstability = { kind = \"soft\", shear_area_mm2 = 300.0 }\n";
    let stress = check_pose_tangent(&format!("{COARSE}{soft}methods = [\"stress\"]\n"), false);
    // no co-contraction of the untracked units (the default's 0.2 is left out)
    let emg = "[sharing.emg]\nfile = \"../data/emg_abduction_deltoid_infraspinatus_seth2019.csv\"\noutside_range = \"hold\"\nmin_activation_by_unit = {}\n";
    let emg = check_pose_tangent(&format!("{COARSE}{soft}methods = [\"emg\"]\n{emg}"), true);
    // A_s = 300 mm² prices shear steeply: the penalty moves the forces by more than 1 % at these poses
    assert!(stress.with_stability_active == 2 && emg.with_stability_active == 2, "{stress:?} {emg:?}");
}

#[test]
fn pose_tangent_matches_finite_differences_with_active_minimum_activations() {
    // Stress: the lower bound a_min·F_max(c) moves with c through force–length.
    let found = check_pose_tangent(&format!("{COARSE}{CONE}min_activation = 0.05\n"), false);
    assert!(found.with_positive_lower_bound > 0, "some unit should sit at its minimum activation: {found:?}");
}

#[test]
fn emg_pose_tangent_matches_finite_differences_with_active_lower_bounds() {
    // EMG: minimum activations of untracked cuff units and EMG bounds [0.5, 10]·ā on the tracked ones (with [0.5, 2] the 30° pose is infeasible:
    // twice the deltoid EMG cannot lift the arm),
    // both held in the tangent.
    let text = format!(
        "{COARSE}[sharing]\nmethods = [\"emg\"]\n[sharing.min_activation_by_unit]\nsupraspinatus_anterior = 0.05\n[sharing.emg]\nfile = \"../data/emg_abduction_deltoid_infraspinatus_seth2019.csv\"\noutside_range = \"hold\"\nbounds_factor = [0.5, 10.0]\n[sharing.emg.min_activation_by_unit]\nsubscapularis_superior = 0.05\nsubscapularis_middle = 0.05\n"
    );
    let found = check_pose_tangent(&text, true);
    assert!(found.with_positive_lower_bound > 0, "some unit should sit at a positive lower bound: {found:?}");
}

#[test]
fn sweep_converges_balances_and_newton_is_quadratic() {
    let loaded = scenario(&format!("{COARSE}{CONE}[kinematics]\nelevation_deg = {{ from = 0.0, to = 150.0, step = 10.0 }}\n"));
    let (r, _) = run_abduction_study(&loaded, Default::default()).unwrap();
    let mut judged = 0;
    for p in &r.poses {
        assert_eq!(p.status, PoseStatus::Converged, "{}° {}: {:?}", p.elevation_deg, p.method, p.message);
        // Equilibrium of the humerus from the reported vectors alone (issue 3: 0.01 N, 1e-4 N·m).
        let c = Vector3::from(p.head_centre_mm);
        let mut force = Vector3::from(p.contact_force_n);
        let mut moment = Vector3::zeros();
        for m in &p.muscles {
            force += Vector3::from(m.force_vector_n);
            moment += (Vector3::from(m.application_point_mm) - c).cross(&Vector3::from(m.force_vector_n));
        }
        for l in &p.external_loads {
            force += Vector3::from(l.force_n);
            moment += (Vector3::from(l.point_mm) - c).cross(&Vector3::from(l.force_n));
        }
        assert!(force.norm() < 0.01, "{}°: force imbalance {force:?} N", p.elevation_deg);
        assert!(moment.norm() < 0.1, "{}°: moment imbalance {moment:?} N·mm", p.elevation_deg);
        // Quadratic convergence near the solution: e_{k+1} ≤ C e_k² with e the residual over
        // the joint force. Newton's constant C ≈ |J⁻¹|·|r''|/2 is of order 1–10 here; a bound
        // of 100 allows for its variation between poses while rejecting linear convergence
        // (rate ρ gives e_{k+1}/e_k² = ρ/e_k, which exceeds 100 once e_k < ρ/100).
        // Judged on the last two steps: the foundation predictor (docs/MODEL.md §9) starts a
        // pose without a converged neighbour (0°) at e ≈ 3e-3, where the contact active set
        // still changes for a step or two (e: 3.4e-3, 2.5e-3, 2.5e-3, then 1.9e-4, 1.2e-10);
        // Newton is quadratic only once it has settled, which it has by the last two steps.
        let scale = p.joint_force_n;
        let h: Vec<f64> = p.record.residual_history_n.iter().map(|v| v / scale).collect();
        for w in h.windows(2).rev().take(2) {
            if w[0] < 1e-2 && w[0] > 1e-9 && w[1] > 1e-12 {
                judged += 1;
                let c = w[1] / (w[0] * w[0]);
                assert!(c < 100.0, "{}°: e_(k+1)/e_k² = {c:.1}: not quadratic: {h:?}", p.elevation_deg);
            }
        }
    }
    assert!(judged > 0, "no Newton step near a solution to judge");
}

#[test]
fn null_space_and_direct_give_the_same_forces_at_every_pose() {
    let sweep = "[kinematics]\nelevation_deg = { from = 0.0, to = 150.0, step = 15.0 }\n";
    let (a, _) = run_abduction_study(&scenario(&format!("{COARSE}{sweep}{CONE}algorithm = \"null-space\"\n")), Default::default()).unwrap();
    let (b, _) = run_abduction_study(&scenario(&format!("{COARSE}{sweep}{CONE}algorithm = \"direct\"\n")), Default::default()).unwrap();
    for (p, q) in a.poses.iter().zip(&b.poses) {
        assert_eq!(p.status, PoseStatus::Converged);
        assert_eq!(q.status, PoseStatus::Converged);
        let scale = p.muscles.iter().map(|m| m.force_n).fold(0.0, f64::max);
        for (m, n) in p.muscles.iter().zip(&q.muscles) {
            assert!((m.force_n - n.force_n).abs() <= 1e-6 * scale, "{}° {}: {} vs {}", p.elevation_deg, m.name, m.force_n, n.force_n);
        }
    }
}

#[test]
fn emg_fed_the_stress_activations_returns_the_stress_solution() {
    let loaded = scenario(&format!("{COARSE}{CONE}[kinematics]\nelevation_deg = {{ from = 20.0, to = 100.0, step = 40.0 }}\n"));
    let (stress, _) = run_abduction_study(&loaded, Default::default()).unwrap();
    let s = setup(&loaded).unwrap();
    let prepared = prepare_implant(&loaded).unwrap();
    let mut compliance = prepared.compliance();
    let settings = ContactSettings::default();
    let newton = NewtonSettings::default();
    for st in &stress.poses {
        assert_eq!(st.status, PoseStatus::Converged, "{}°: {:?}", st.elevation_deg, st.message);
        let pose = s.kinematics.as_ref().unwrap().pose(st.elevation_deg).unwrap();
        // The stress method's own activations a = f / F_max as EMG targets for every unit.
        let targets: Vec<Option<f64>> =
            st.muscles.iter().map(|m| Some(if m.max_force_n > 0.0 { m.force_n / m.max_force_n } else { 0.0 })).collect();
        let emg = PoseSharing::Emg { algorithm: QpAlgorithm::NullSpace, targets, untracked: Default::default() };
        let loads = glenosim::muscle::arm_load::ArmLoads::weight_and_hand(&pose, 3.75, 0.0);
        let input = PoseInput {
            units: &s.units,
            pose: &pose,
            frame: &s.frame,
            head_radius_mm: s.head_radius_mm,
            head: s.head_at(&pose),
            glenoid_radius_mm: 30.0,
            loads: &loads,
            sharing: &emg,
            stability: s.stability,
            // the stress method's co-contraction (none here), not the EMG method's default cuff minimum
            co_contraction: &s.co_contraction,
            rim_check: None,
        };
        let (em, rec) = solve_pose(&input, &mut compliance, &mut ContactWorkspace::new(), Vector3::from(st.head_centre_mm), &[], &settings, &newton, Default::default(), &mut PoseProfile::default()).unwrap();
        assert!(rec.converged, "{}°: {rec:?}", st.elevation_deg);
        let scale = st.muscles.iter().map(|m| m.force_n).fold(0.0f64, f64::max);
        for (m, f) in st.muscles.iter().zip(&em.forces_n) {
            assert!((m.force_n - f).abs() <= 1e-6 * scale, "{}° {}: {} vs {f}", st.elevation_deg, m.name, m.force_n);
        }
        assert!((Vector3::from(st.head_centre_mm) - em.head_centre_mm).norm() < 1e-6);
        assert!(em.sharing.emg_driven.iter().all(|&d| d));
    }
}

#[test]
fn too_heavy_a_hand_load_is_reported_infeasible_not_solved() {
    let loaded = scenario(&format!("{COARSE}{STRESS_ALONE}[kinematics]\nelevation_deg = {{ from = 90.0, to = 90.0, step = 1.0 }}\nhand_load_n = 5000.0\n"));
    let (r, _) = run_abduction_study(&loaded, Default::default()).unwrap();
    let p = &r.poses[0];
    assert_eq!(p.status, PoseStatus::Infeasible, "{:?}", p.message);
    assert!(p.muscles.is_empty() && p.joint_force_n.is_nan(), "an infeasible pose must not report forces");
    assert!(p.message.as_deref().unwrap_or("").to_lowercase().contains("infeasible"), "{:?}", p.message);
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("abd", name)
}

/// Bad study input is an error before any solve: exit code 2, the key or file named.
#[test]
fn bad_study_input_is_an_error_before_solving() {
    let dir = scratch("bad");
    std::fs::write(dir.join("emg_bad_column.csv"), "elevation_deg,deltoid_middle,deltoid_centre\n0,0.1,0.1\n150,0.2,0.2\n").unwrap();
    std::fs::write(dir.join("emg_short.csv"), "elevation_deg,deltoid_middle\n30,0.1\n90,0.2\n").unwrap();
    std::fs::write(dir.join("rhythm.csv"), "humerothoracic_elevation_deg,internal_rotation_deg,upward_rotation_deg,posterior_tilt_deg\n20,35,20,3\n90,38,35,8\n").unwrap();
    let cases: [(&str, &[&str]); 4] = [
        ("[sharing]\nmethods = [\"emg\"]\n[sharing.emg]\nfile = \"emg_bad_column.csv\"\n", &["emg_bad_column.csv", "deltoid_centre"]),
        ("[sharing]\nmethods = [\"emg\"]\n[sharing.emg]\nfile = \"emg_short.csv\"\noutside_range = \"error\"\n", &["emg_short.csv", "outside_range"]),
        ("[muscles]\nremove = [\"supraspinatous\"]\n", &["supraspinatous", "supraspinatus"]),
        ("[kinematics.rhythm]\nkind = \"csv\"\npath = \"rhythm.csv\"\n", &["rhythm.csv"]),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        common::assert_run_refused(&dir, i, text, expected);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The default study (both methods, 0–150° by 1°), run as a user runs it; every pose
/// converges and balances from poses.json alone.
#[test]
fn default_study_converges_and_every_pose_balances() {
    let out = scratch("default");
    let o = glenosim_command()
        .arg("run")
        .arg(repo_path("scenarios/tsa_abduction.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let poses: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("poses.json")).unwrap()).unwrap();
    let poses = poses["poses"].as_array().unwrap();
    assert_eq!(poses.len(), 151 * 2);
    let v = |x: &serde_json::Value| Vector3::new(x[0].as_f64().unwrap(), x[1].as_f64().unwrap(), x[2].as_f64().unwrap());
    for p in poses {
        assert_eq!(p["status"], "converged");
        let c = v(&p["head_centre_mm"]);
        let mut force = v(&p["contact_force_n"]);
        let mut moment = Vector3::zeros();
        for m in p["muscles"].as_array().unwrap() {
            force += v(&m["force_vector_n"]);
            moment += (v(&m["application_point_mm"]) - c).cross(&v(&m["force_vector_n"]));
        }
        for l in p["external_loads"].as_array().unwrap() {
            force += v(&l["force_n"]);
            moment += (v(&l["point_mm"]) - c).cross(&v(&l["force_n"]));
        }
        assert!(force.norm() < 0.01, "{}: {force:?}", p["elevation_deg"]);
        assert!(moment.norm() < 0.1, "{}: {moment:?} N·mm", p["elevation_deg"]);
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_patch_aware_rim_limit_holds_a_2kg_frontal_lift_and_keeps_its_patch_inside_the_rim() {
    // Issue 8: 2 kg in the hand, frontal plane (scenarios/lift_2kg_frontal.toml, coarse mesh, 30° steps).
    // With the former fixed 5° margin no pose from 45–50° on converged (the patch cut by the rim); with the
    // patch-aware limit every pose must converge, and where the limit is active the joint force must sit
    // θ_p(|F|) inside the rim (docs/MODEL.md §8.3).
    let text = format!(
        "{COARSE}[kinematics]\nelevation_deg = {{ from = 0.0, to = 120.0, step = 30.0 }}\nplane_of_elevation_deg = 0.0\nhand_load_n = 19.6\n[sharing]\nstability = {{ kind = \"implant\", patch_margin = true }}\n"
    );
    let (r, _) = run_abduction_study(&scenario(&text), Default::default()).unwrap();
    let patch = glenosim::sharing::HertzPatch::new(24.0, 30.0, 500.0, 0.4);
    for p in &r.poses {
        assert_eq!(p.status, PoseStatus::Converged, "{}°: {:?}", p.elevation_deg, p.message);
        // the rim of the default implant is 30° in every direction (30 × 30 mm, R = 30 mm)
        let allowed = 30.0 - patch.half_angle_deg(p.joint_force_n);
        // 1e-4°: the fixed point's tolerance on θ_p (solve::pose, PATCH_TOLERANCE_DEG = 1e-6°) plus what the
        // Newton tolerance leaves between the joint force and the contact force θ_p was taken from (about
        // 1e-3 N here, times dθ_p/d|F| ≤ 0.01°/N at these forces: 1e-5°), with a factor of ten to spare
        assert!((p.allowed_angle_deg - allowed).abs() < 1e-4, "{}°: allowed {} vs 30° − θ_p = {allowed}", p.elevation_deg, p.allowed_angle_deg);
        // the rows are inscribed in the limit (edges on it, facets inside), so the force is within it
        assert!(p.joint_force_angle_deg <= p.allowed_angle_deg + 1e-6, "{}°: {} beyond {}", p.elevation_deg, p.joint_force_angle_deg, p.allowed_angle_deg);
        println!("{}°: {:.0} N, {:.2}° (allowed {:.2}°), active {}", p.elevation_deg, p.joint_force_n, p.joint_force_angle_deg, p.allowed_angle_deg, p.stability_active);
    }
    // the load needs the limit at 60° and above (the muscles' own joint force points 58.6° off the normal at
    // 60°, examples/pose_trace.rs): the poses held by it must say so
    assert!(r.poses.iter().filter(|p| p.elevation_deg >= 60.0).all(|p| p.stability_active));
}

#[test]
fn without_a_stability_limit_every_pose_is_held_by_the_rim_or_reported_against_it() {
    // `none`: a converged pose's joint force can only lie within the rim (the contact resultant lies in
    // the cone of the normals of the touching surface, all inside the rim); a pose the muscles cannot
    // hold says how far its joint force lies from the normal against what the rim allows.
    let text = format!(
        "{COARSE}[solver]\nmax_iterations = 10\n[kinematics]\nelevation_deg = {{ from = 30.0, to = 90.0, step = 30.0 }}\n{STRESS_ALONE}"
    );
    let (r, _) = run_abduction_study(&scenario(&text), Default::default()).unwrap();
    for p in &r.poses {
        assert!(!p.stability_active, "{}°: no limit can be active without one", p.elevation_deg);
        match p.status {
            PoseStatus::Converged => {
                // 0.5°: an allowance, not a measured bound (no pose of this sweep converges with the
                // current muscle set): the nodal contact forces act along the head's radii (x − c)/|x − c|,
                // not along the cavity's normals (x − C)/R; both agree where the joint force points at a
                // rim node, since c − C lies along it
                assert!(
                    p.joint_force_angle_deg <= p.allowed_angle_deg + 0.5,
                    "{}°: converged with the joint force {}° off the normal beyond the rim's {}°",
                    p.elevation_deg, p.joint_force_angle_deg, p.allowed_angle_deg
                );
            }
            PoseStatus::NotConverged => {
                let m = p.message.as_deref().unwrap_or("");
                // (the last iterate's joint force need not lie beyond the rim: Newton may stop, here after
                // 10 iterations, near a limit it cannot hold)
                assert!(m.contains("shear/compression") && m.contains("the rim allows"), "{}°: {m}", p.elevation_deg);
                assert!(p.joint_force_angle_deg.is_finite() && p.allowed_angle_deg.is_finite(), "{}°", p.elevation_deg);
            }
            // stopped at the rigid seat by the fail-fast rim check: the message names both angles
            PoseStatus::BeyondRim => {
                let m = p.message.as_deref().unwrap_or("");
                assert!(m.contains("shear/compression") && m.contains("the rim allows"), "{}°: {m}", p.elevation_deg);
            }
            // no forces within their bounds at the head position reached: reported by the sharing
            _ => assert!(p.message.as_deref().unwrap_or("").contains("infeasible"), "{}°: {:?}", p.elevation_deg, p.message),
        }
        println!("{}°: {:?}, joint force {:.1}° (rim {:.1}°)", p.elevation_deg, p.status, p.joint_force_angle_deg, p.allowed_angle_deg);
    }
}

#[test]
fn minimum_activations_name_unknown_units_and_the_emg_table_applies_to_the_emg_method_only() {
    for key in ["[sharing.min_activation_by_unit]", "[sharing.emg.min_activation_by_unit]"] {
        let text = format!(
            "[sharing]\nmethods = [\"stress\", \"emg\"]\n[sharing.emg]\nfile = \"../data/emg_abduction_deltoid_infraspinatus_seth2019.csv\"\noutside_range = \"hold\"\n{key}\nsupraspinatis = 0.1\n"
        );
        let e = setup(&scenario(&text)).err().expect("an unknown unit name is an error").to_string();
        assert!(e.contains("min_activation_by_unit.supraspinatis") && e.contains("no muscle unit"), "{e}");
    }
    let text = "[sharing]\nmethods = [\"stress\", \"emg\"]\nmin_activation = 0.01\n[sharing.min_activation_by_unit]\nsupraspinatus_anterior = 0.05\n[sharing.emg]\nfile = \"../data/emg_abduction_deltoid_infraspinatus_seth2019.csv\"\noutside_range = \"hold\"\n[sharing.emg.min_activation_by_unit]\nsupraspinatus_anterior = 0.2\nsubscapularis_middle = 0.005\n";
    let s = setup(&scenario(text)).unwrap();
    let at = |c: &glenosim::solve::pose::CoContraction, name: &str| c.min_activation[s.units.iter().position(|u| u.name == name).unwrap()];
    assert_eq!(at(&s.co_contraction, "supraspinatus_anterior"), 0.05);
    assert_eq!(at(&s.co_contraction_emg, "supraspinatus_anterior"), 0.2);
    // the larger of the general value and the EMG table's
    assert_eq!(at(&s.co_contraction_emg, "subscapularis_middle"), 0.01);
    assert_eq!(at(&s.co_contraction, "deltoid_middle"), 0.01);
    // The default co-contraction names units of the default set: with the MoBL-ARMS set (no
    // supraspinatus_anterior, no teres_minor) its other entries apply and the rest are left out;
    // the same name written by the user is an error.
    let mobl = setup(&scenario("[muscles]\nset = \"mobl_arms\"\n")).unwrap();
    let at_mobl = |name: &str| mobl.co_contraction_emg.min_activation[mobl.units.iter().position(|u| u.name == name).unwrap()];
    assert_eq!((at_mobl("subscapularis_middle"), at_mobl("supraspinatus")), (0.2, 0.0));
    let e = setup(&scenario("[muscles]\nset = \"mobl_arms\"\n[sharing.emg.min_activation_by_unit]\nteres_minor = 0.2\n")).err().unwrap().to_string();
    assert!(e.contains("sharing.emg.min_activation_by_unit.teres_minor") && e.contains("no muscle unit"), "{e}");
}

/// Fail fast (issue 8 part 5, docs/MODEL.md §9): on a rim 10 mm across (θ_rim = asin(5/30) =
/// 9.59° all round), the 25° stability cone holds the stress method's resultant at up to 25°
/// from the normal, beyond the rim by more than the default 1° margin: the pose is stopped
/// at the rigid seat, after the sharing alone (SEAT_ITERATIONS + 1 QPs, no contact solve and
/// no Newton iteration), with both angles in its message. The same pose on the default 30 mm
/// rim (θ_rim = 30°) passes the check and converges.
#[test]
fn a_resultant_past_the_rim_is_rejected_at_the_seat_with_its_angles() {
    use glenosim::solve::pose::{DEFAULT_RIM_MARGIN_DEG, SEAT_ITERATIONS};
    let kinematics = "[kinematics]\nelevation_deg = { from = 30.0, to = 30.0, step = 1.0 }\n";
    let narrow = scenario(&format!("{COARSE}{CONE}{kinematics}[implant]\nrim_si_mm = 10.0\nrim_ap_mm = 10.0\n"));
    let (r, _) = run_abduction_study(&narrow, Default::default()).unwrap();
    let p = &r.poses[0];
    assert_eq!(p.status, PoseStatus::BeyondRim, "{:?}", p.message);
    let check = p.rim_check.expect("the rim check ran");
    // θ_rim = asin(r/R) with r = 5 mm, R = 30 mm; 1e-9: rounding of asin and of the
    // ellipse radius at the resultant's azimuth (a circle: the same at every azimuth).
    assert!((check.rim_deg - (5.0f64 / 30.0).asin().to_degrees()).abs() < 1e-9, "{check:?}");
    // The 16-facet polygon inscribed in the 25° cone admits angles between its facet middles,
    // atan(tan 25° · cos(π/16)) = 24.58°, and its vertices at 25°; the cone binds here, so the
    // resultant lies on it (from 24.5°).
    assert!(check.angle_deg > 24.5 && check.angle_deg < 25.0 + 1e-6, "{check:?}");
    assert!(check.angle_deg > check.rim_deg + DEFAULT_RIM_MARGIN_DEG);
    let message = p.message.as_deref().unwrap();
    for angle in [check.angle_deg, check.rim_deg] {
        assert!(message.contains(&format!("{angle:.1}°")), "{message}");
    }
    assert_eq!(p.profile.evaluations, 0, "no contact evaluation before the rejection");
    assert_eq!(p.profile.sharing_qps, SEAT_ITERATIONS + 1);
    assert_eq!(p.record.iterations, 0);

    let default_rim = scenario(&format!("{COARSE}{CONE}{kinematics}"));
    let (r, _) = run_abduction_study(&default_rim, Default::default()).unwrap();
    let p = &r.poses[0];
    assert_eq!(p.status, PoseStatus::Converged, "{:?}", p.message);
    let check = p.rim_check.expect("the rim check ran");
    assert!((check.rim_deg - 30.0).abs() < 1e-9 && check.angle_deg < check.rim_deg, "{check:?}");
}

/// One source of defaults (issue 9 part 7): the default scenario writes its `[sharing]` out in full
/// (it documents the keys); its `[implant]` and `[kinematics]` with an empty `[sharing]` are the same
/// study. Compared: the sharing settings, co-contraction and EMG targets over the whole sweep, then the
/// solved poses (every field but the profile's times) on a coarse mesh at four elevations (the whole
/// sweep takes minutes; `default_study_converges_and_every_pose_balances` runs it). Exact equality:
/// the two scenarios must mean the same inputs, so the same arithmetic.
#[test]
fn the_default_scenario_s_sharing_is_what_an_empty_sharing_table_means() {
    let path = repo_path("scenarios/tsa_abduction.toml");
    let written: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    assert_eq!(written.keys().collect::<Vec<_>>(), ["implant", "kinematics", "sharing"]);
    let mut empty = written.clone();
    empty.insert("sharing".into(), toml::Table::new().into());
    let load = |t: &toml::Table| glenosim::scenario::LoadedScenario::from_str(&toml::to_string(t).unwrap(), &path).unwrap();
    let (a, b) = (setup(&load(&written)).unwrap(), setup(&load(&empty)).unwrap());
    assert_eq!(a.sharing, b.sharing);
    assert_eq!((&a.co_contraction, &a.co_contraction_emg), (&b.co_contraction, &b.co_contraction_emg));
    assert!(!a.co_contraction_emg.min_activation.is_empty(), "the default co-contraction applies");
    let names: Vec<&str> = a.units.iter().map(|u| u.name.as_str()).collect();
    let (ta, tb) = (a.emg.as_ref().unwrap(), b.emg.as_ref().unwrap());
    assert!(ta.source().ends_with("emg_abduction_deltoid_infraspinatus_seth2019.csv"), "{}", ta.source());
    assert_eq!(tb.source(), "bundled: emg_abduction_deltoid_infraspinatus_seth2019.csv");
    for &elevation in &a.kinematics.as_ref().expect("a sweep").elevations_deg {
        assert_eq!(ta.targets(&names, elevation), tb.targets(&names, elevation), "{elevation}°");
    }
    let short = |t: &toml::Table| {
        let mut t = t.clone();
        let sweep: toml::Table = "elevation_deg = { from = 0.0, to = 120.0, step = 40.0 }".parse().unwrap();
        t["kinematics"].as_table_mut().unwrap().extend(sweep);
        t.insert("mesh".into(), "contact_size_mm = 0.6".parse::<toml::Table>().unwrap().into());
        load(&t)
    };
    let (ra, _) = run_abduction_study(&short(&written), Default::default()).unwrap();
    let (rb, _) = run_abduction_study(&short(&empty), Default::default()).unwrap();
    assert_eq!(ra.methods, ["stress", "emg"]);
    assert_eq!(ra.poses.len(), 8);
    for (p, q) in ra.poses.iter().zip(&rb.poses) {
        let without_times = |p: &glenosim::study::abduction::PoseResult| {
            let mut v = serde_json::to_value(p).unwrap();
            v.as_object_mut().unwrap().remove("profile");
            v
        };
        assert_eq!(without_times(p), without_times(q), "{} {}°", p.method, p.elevation_deg);
    }
}

/// Largest head-centre difference (mm) between two runs of the same sweep, after checking that every
/// pose has the same status in both.
fn largest_centre_difference_mm(a: &[glenosim::study::abduction::PoseResult], b: &[glenosim::study::abduction::PoseResult]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst: f64 = 0.0;
    for (p, q) in a.iter().zip(b) {
        assert_eq!((p.method, p.elevation_deg, p.status), (q.method, q.elevation_deg, q.status));
        if p.status == PoseStatus::Converged {
            for k in 0..3 {
                worst = worst.max((p.head_centre_mm[k] - q.head_centre_mm[k]).abs());
            }
        }
    }
    worst
}

#[test]
fn how_a_sweep_is_sped_up_changes_no_converged_result_beyond_1e_6_mm() {
    // Issue 12: the predictor, continuation chains, a compliance cache and the thread count decide how each pose is reached,
    // not where it converges. The 2 kg frontal lift on the coarse mesh (both default methods, 0–120° in
    // 30° steps), where the patch-aware rim limit holds the head from 60° on, so its fixed point on θ_p
    // (docs/MODEL.md §8.3) is exercised.
    let text = |solver: &str| {
        format!("{COARSE}{solver}[kinematics]\nelevation_deg = {{ from = 0.0, to = 120.0, step = 30.0 }}\nplane_of_elevation_deg = 0.0\nhand_load_n = 19.6\n")
    };
    let loaded = scenario(&text(""));
    let checked = setup(&loaded).unwrap();
    let mut prepared = prepare_implant(&loaded).unwrap();
    let pool = |threads| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let reference = pool(1).install(|| run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap());
    assert!(reference.poses.iter().any(|p| p.stability_active), "the rim limit must hold some pose");
    assert!(reference.poses.iter().all(|p| p.status == PoseStatus::Converged));

    // Another start of every pose: no foundation pass (`auto`) and the previous pose's centre
    // (`previous`). 1e-6 mm: issue 12's bound; what the fixed point leaves is about 1e-7 mm (§8.3).
    for predictor in ["auto", "previous"] {
        let other = scenario(&text(&format!("[solver]\npredictor = \"{predictor}\"\n")));
        let other_checked = setup(&other).unwrap();
        prepared.clear_compliance();
        let run = pool(1).install(|| run_abduction_on(&other, &other_checked, &prepared, Default::default()).unwrap());
        let worst = largest_centre_difference_mm(&reference.poses, &run.poses);
        assert!(worst < 1e-6, "predictor {predictor}: head centres differ by {worst:e} mm");
    }

    // The sweep in continuation chains of two poses (`[solver] chain_poses`). Here the foundation
    // predicts only the first pose, and a chain starts only at a predicted pose: one chain, the
    // same bits as the reference.
    let chained = scenario(&text("[solver]\nchain_poses = 2\n"));
    let chained_checked = setup(&chained).unwrap();
    prepared.clear_compliance();
    let one_chain = pool(1).install(|| run_abduction_on(&chained, &chained_checked, &prepared, Default::default()).unwrap());
    assert_eq!(largest_centre_difference_mm(&reference.poses, &one_chain.poses), 0.0, "chains start only at predicted poses");

    // Two threads building the compliance, and a rerun on compliance read from a cache file: each
    // column is the same batch solve whoever builds it (contact::compliance), so every result is the
    // same to the last bit.
    prepared.clear_compliance();
    let two = pool(2).install(|| run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap());
    assert_eq!(largest_centre_difference_mm(&reference.poses, &two.poses), 0.0, "two threads");
    let out = scratch("compliance_cache");
    let first = glenosim::output::compliance_cache::read(&out, &prepared);
    assert!(matches!(first, glenosim::output::compliance_cache::CacheRead::Missing { .. }), "{}", first.describe());
    let (file, written) = glenosim::output::compliance_cache::write(&out, &prepared, &first).unwrap().expect("tiles were built");
    assert!(file.starts_with(&out) && written == prepared.compliance.tiles_built());
    prepared.clear_compliance();
    let read = glenosim::output::compliance_cache::read(&out, &prepared);
    assert_eq!(read.tiles(), written, "{}", read.describe());
    let cached = pool(1).install(|| run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap());
    assert_eq!(
        cached.profile.prebuild_blocks + cached.profile.totals.compliance_blocks + cached.profile.prebuild_tiles + cached.profile.totals.compliance_tiles,
        0,
        "a rerun on the cache builds nothing"
    );
    assert_eq!(largest_centre_difference_mm(&reference.poses, &cached.poses), 0.0, "cached compliance");
    // Nothing new built: the file is not rewritten.
    assert!(glenosim::output::compliance_cache::write(&out, &prepared, &read).unwrap().is_none());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn continuation_chains_change_no_converged_result_beyond_1e_6_mm_nor_any_bit_with_the_threads() {
    // Issue 12: `[solver] chain_poses` splits a sweep into chains solved side by side, each chain's
    // first pose started from the foundation's prediction instead of its neighbour. The unloaded
    // scapular-plane sweep on the coarse mesh (both default methods, 0–140° in 20° steps), where the
    // foundation predicts every pose: chains of two poses against one chain, within issue 12's
    // bound (1e-6 mm; what the patch margin's fixed point leaves is about 1e-7 mm, docs/MODEL.md
    // §8.3), and on one thread against two, bit for bit (the chains are fixed by the poses alone).
    let text = |chain_poses: usize| {
        format!("{COARSE}[solver]\nchain_poses = {chain_poses}\n[kinematics]\nelevation_deg = {{ from = 0.0, to = 140.0, step = 20.0 }}\n")
    };
    let pool = |threads| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let one = scenario(&text(0));
    let one_checked = setup(&one).unwrap();
    let mut prepared = prepare_implant(&one).unwrap();
    let reference = pool(1).install(|| run_abduction_on(&one, &one_checked, &prepared, Default::default()).unwrap());
    assert!(reference.poses.iter().all(|p| p.status == PoseStatus::Converged));
    let chained = scenario(&text(2));
    let chained_checked = setup(&chained).unwrap();
    prepared.clear_compliance();
    let on_one = pool(1).install(|| run_abduction_on(&chained, &chained_checked, &prepared, Default::default()).unwrap());
    let worst = largest_centre_difference_mm(&reference.poses, &on_one.poses);
    assert!(worst < 1e-6, "chains of two poses: head centres differ by {worst:e} mm");
    // The chains did start cold: a chain's first pose takes other Newton iterations than the
    // continued pose (at least one differs).
    assert!(reference.poses.iter().zip(&on_one.poses).any(|(a, b)| a.record.iterations != b.record.iterations), "no chain started cold");
    prepared.clear_compliance();
    let on_two = pool(2).install(|| run_abduction_on(&chained, &chained_checked, &prepared, Default::default()).unwrap());
    assert_eq!(largest_centre_difference_mm(&on_one.poses, &on_two.poses), 0.0, "chains on two threads");
}

/// Fail fast on the Newton iterates (issue 12 part 4, docs/MODEL.md §9): the frontal-plane lift of
/// a 19.6 N hand load without a stability limit (the `no_equilibrium` workload of
/// benches/cost_per_pose.rs, at 100–120°, on the coarse mesh). Where the head's contact reaches the
/// rim with the joint force past the rim or past what a patch cut by the rim transmits
/// (θ_rim − ½θ_p), the pose stops there as `beyond_rim` with the angles, instead of stagnating after
/// 51 to 93 contact solves (measured on that workload before the check: README, "Fail fast"). Bound: the pose stops at the first
/// accepted iterate that meets the test, so its contact solves are at most one per line-search
/// trial of the iterations before it (11 each: α = 1 … 2⁻¹⁰) plus the start.
#[test]
fn a_head_driven_to_the_rim_stops_at_the_iterate_that_reaches_it() {
    let text = format!(
        "{COARSE}[kinematics]\nelevation_deg = {{ from = 100.0, to = 120.0, step = 10.0 }}\nplane_of_elevation_deg = 0.0\nhand_load_n = 19.6\n[sharing]\nstability = {{ kind = \"none\" }}\n"
    );
    let (r, _) = run_abduction_study(&scenario(&text), Default::default()).unwrap();
    let mut stopped_at_the_rim = 0;
    for p in &r.poses {
        println!("{} {}°: {:?}, {} iterations, {} contact solves: {:?}", p.method, p.elevation_deg, p.status, p.record.iterations, p.profile.contact_solves, p.message);
        if p.record.no_equilibrium {
            stopped_at_the_rim += 1;
            assert_eq!(p.status, PoseStatus::BeyondRim);
            assert!(p.touches_rim && !p.record.restarted, "{}°", p.elevation_deg);
            let m = p.message.as_deref().unwrap();
            assert!(m.contains("reached the rim") && m.contains("shear/compression"), "{m}");
            assert!(p.profile.contact_solves <= 1 + 11 * p.record.iterations, "{}°: {:?}", p.elevation_deg, p.profile);
        }
    }
    assert!(stopped_at_the_rim > 0, "no pose stopped by the iterate check");
}

/// Under a hard stability limit the sharing itself keeps muscles + loads inside the cone the
/// scenario chose, so the estimate of what a patch cut by the rim transmits (θ_rim − ½θ_p) must
/// not stop a pose that has an equilibrium: on the 24-variant screening study (glenoid radius
/// 27 mm, version −10°, supraspinatus torn, rim limit with a 5° margin) it stopped the poses from
/// 40° to 90° at their first state, the resultant 28.3° from the normal against an estimate of
/// 28.2°, where they converge without it (README, "Where the time goes").
#[test]
fn a_force_the_stability_limit_allows_is_not_stopped_by_the_cut_patch_estimate() {
    let text = "[implant]\nhead_radius_mm = 24.0\nglenoid_radius_mm = 27.0\nthickness_mm = 4.0\nversion_deg = -10.0\n\
        [kinematics]\nelevation_deg = { from = 30.0, to = 50.0, step = 10.0 }\narm_mass_kg = 3.75\n\
        [muscles]\nremove = [\"supraspinatus_anterior\", \"supraspinatus_posterior\"]\n\
        [sharing]\nmethods = [\"stress\"]\nalgorithm = \"null-space\"\nstability = { kind = \"implant\", margin_deg = 5.0 }\n";
    let (r, _) = run_abduction_study(&scenario(text), Default::default()).unwrap();
    for p in &r.poses {
        println!("{} {}°: {:?}, {} iterations: {:?}", p.method, p.elevation_deg, p.status, p.record.iterations, p.message);
        assert_eq!(p.status, PoseStatus::Converged, "{}°: {:?}", p.elevation_deg, p.message);
    }
}
