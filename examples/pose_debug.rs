//! Debug aid for the abduction study at chosen humerothoracic elevations (default 30 60 90 120):
//! the stress-criterion muscle forces at the seated head centre, the weight moment, and the
//! muscle + weight resultant in the glenoid frame (x anterior, y superior, z outward normal),
//! with its shear/compression ratio (the default implant holds the head only below
//! tan 30° ≈ 0.58). With `--fd` it also prints the residual, the tangent and its
//! finite-difference check at a few head positions (the original purpose of this example).
//! With `--delt2-moving` (a what-if, not the default data) the middle deltoid gets the
//! module6_7 MoBL-ARMS `MovingPathPoint` (clavicle body, location a function of
//! `shoulder_elv`, taken = HT elevation as in validation/opensim/compare.py): path
//! DELT2-P4 → DELT2-P3 → moving point → (30 mm head wrap) → DELT2-P1. The clavicle point is
//! attached to the scapula with the rest transform like every glenosim clavicle point; the
//! z spline (SimmSpline through 3 knots) is replaced by the quadratic through the same knots.
//!
//!   cargo build --release --example pose_debug && ./target/release/examples/pose_debug 30 60 90 120 [--fd]
use std::path::Path;
use glenosim::contact::ContactSettings;
use glenosim::geometry::frames::clavicle_point_from_mobl;
use glenosim::muscle::moment_about;
use glenosim::scenario::LoadedScenario;
use glenosim::solve::pose::{evaluate_pose, PoseInput, PoseSharing};
use glenosim::sharing::QpAlgorithm;
use glenosim::study::{abduction, prepare_implant};
use nalgebra::Vector3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let fd = args.iter().any(|a| a == "--fd");
    let delt2_moving = args.iter().any(|a| a == "--delt2-moving");
    let mut elevations: Vec<f64> = args.iter().filter(|a| !a.starts_with("--")).map(|s| s.parse().unwrap()).collect();
    if elevations.is_empty() {
        elevations = vec![30.0, 60.0, 90.0, 120.0];
    }
    let loaded = LoadedScenario::from_str("[mesh]\ncontact_size_mm = 0.6\n", Path::new("dbg.toml")).unwrap();
    let mut setup = abduction::setup(&loaded).unwrap();
    let base_units = setup.units.clone();
    let prepared = prepare_implant(&loaded).unwrap();
    let mut compliance = prepared.compliance();
    let settings = ContactSettings::default();
    let seated = setup.frame.seated_head_centre_mm(24.0);
    let q = setup.frame.glenoid_to_scapula;
    let n = setup.frame.normal();
    println!("glenoid normal in the scapula frame {:.4?}, version {} inclination {}", n.as_slice(), setup.frame.version_deg, setup.frame.inclination_deg);
    for &elevation in &elevations {
        let pose = setup.kinematics.as_ref().unwrap().pose(elevation).unwrap();
        setup.units = base_units.clone();
        if delt2_moving {
            let mp = delt2_moving_point_clavicle_mm(elevation.to_radians());
            let u = setup.units.iter_mut().find(|u| u.name == "deltoid_middle").unwrap();
            u.scapula_points_mm.push(clavicle_point_from_mobl(mp));
            println!("\n(what-if) deltoid_middle via module6_7 moving point {:.1?} mm (clavicle frame)", mp.as_slice());
        }
        let sharing = PoseSharing::Stress { algorithm: QpAlgorithm::NullSpace };
        let input = PoseInput { units: &setup.units, pose: &pose, frame: &setup.frame, head_radius_mm: 24.0, head: setup.head_at(&pose), glenoid_radius_mm: 30.0, loads: &glenosim::muscle::arm_load::ArmLoads::weight_and_hand(&pose, 3.75, 0.0), sharing: &sharing, stability: glenosim::sharing::StabilityLimit::None, co_contraction: &Default::default(), rim_check: None };
        let c = seated + q * Vector3::new(0.0, 0.0, -0.05);
        let e = match evaluate_pose(&input, &mut compliance, c, &[], &settings) {
            Ok(e) => e,
            Err(err) => {
                println!("\n=== HT {elevation}°: {err}");
                continue;
            }
        };
        let qm = moment_about(&e.external_loads, c);
        let expect = 3.75 * 9.81 * 0.2992 * elevation.to_radians().sin() * 1000.0;
        let g = pose.gravity_dir_scapula;
        println!("\n=== HT {elevation}°  (GH elevation in the scapular plane {:.1}°)", pose.glenohumeral_elevation_deg);
        println!("gravity: scapula {:.3?}, glenoid {:.3?}", g.as_slice(), (q.inverse() * g).as_slice());
        println!(
            "weight moment q = {:.0?} N·mm (scapula), |q| = {:.0}, expected 3.75·9.81·0.299·sin θ = {:.0}; q in glenoid axes {:.0?}",
            qm.as_slice(),
            qm.norm(),
            expect,
            (q.inverse() * qm).as_slice()
        );
        println!("{:<24} {:>8} {:>8} | {:>22} | {:>22}", "unit", "f N", "fmax N", "moment arm mm (scap)", "d (glenoid)");
        for (m, f) in e.muscles.iter().zip(&e.forces_n) {
            let dg = q.inverse() * m.line_of_action;
            println!(
                "{:<24} {:>8.1} {:>8.0} | {:>6.1} {:>6.1} {:>6.1}   | {:>6.3} {:>6.3} {:>6.3}",
                m.name, f, m.max_force_n, m.moment_arm_mm.x, m.moment_arm_mm.y, m.moment_arm_mm.z, dg.x, dg.y, dg.z
            );
        }
        let muscle: Vector3<f64> = e.muscles.iter().zip(&e.forces_n).map(|(m, f)| m.line_of_action * *f).sum();
        let w: Vector3<f64> = e.external_loads.forces.iter().map(|(f, _)| *f).sum();
        let rg = q.inverse() * (muscle + w);
        let shear = (rg.x * rg.x + rg.y * rg.y).sqrt();
        let bw = 75.0 * 9.81;
        println!(
            "muscle+W (glenoid) = ({:.1}, {:.1}, {:.1}) N, |.| = {:.2} BW, shear/compression = {:.2}{}",
            rg.x,
            rg.y,
            rg.z,
            rg.norm() / bw,
            if rg.z < 0.0 { shear / -rg.z } else { f64::INFINITY },
            if rg.z < 0.0 && shear / -rg.z < (30f64).to_radians().tan() { "  (inside the 30° cone)" } else { "  (OUTSIDE the 30° cone)" }
        );
        if fd {
            for t in [[0.0, 0.0, -0.05], [0.0, 1.0, -0.05], [0.0, 2.0, 0.2], [0.0, 3.0, 0.8]] {
                let c = seated + q * Vector3::from(t);
                let e = evaluate_pose(&input, &mut compliance, c, &[], &settings).unwrap();
                println!("t_glenoid {:?}: active {}, residual_g {:?}", t, e.contact.active.len(), (q.inverse() * e.residual_n).as_slice());
                let h = 1e-5;
                let mut fdm = nalgebra::Matrix3::zeros();
                for k in 0..3 {
                    let mut d = Vector3::zeros();
                    d[k] = h;
                    let p = evaluate_pose(&input, &mut compliance, c + d, &e.contact.active, &settings).unwrap();
                    let m = evaluate_pose(&input, &mut compliance, c - d, &e.contact.active, &settings).unwrap();
                    fdm.set_column(k, &((p.residual_n - m.residual_n) / (2.0 * h)));
                }
                println!("   J  {:.3}\n   FD {:.3}", e.jacobian_n_per_mm, fdm);
            }
        }
    }
}

/// module6_7 DELT2 `MovingPathPoint` in the MoBL-ARMS clavicle frame, mm, at `shoulder_elv` (rad):
/// x piecewise linear (0, 2.1, 3.14) → (0.02, 0.02, 0.015) m, y piecewise linear
/// (0, 1.507, 3.14) → (−0.01, 0.025, 0.055) m, z spline (0, 1.507, 3.14) → (0.186, 0.171, 0.126) m.
fn delt2_moving_point_clavicle_mm(e: f64) -> Vector3<f64> {
    let lin = |xs: [f64; 3], ys: [f64; 3]| {
        if e <= xs[1] { ys[0] + (ys[1] - ys[0]) * (e - xs[0]) / (xs[1] - xs[0]) } else { ys[1] + (ys[2] - ys[1]) * (e - xs[1]) / (xs[2] - xs[1]) }
    };
    let (xs, ys) = ([0.0, 1.507, 3.14], [0.186, 0.171, 0.126]);
    let quad: f64 = (0..3)
        .map(|i| {
            let mut l = ys[i];
            for j in 0..3 {
                if j != i {
                    l *= (e - xs[j]) / (xs[i] - xs[j]);
                }
            }
            l
        })
        .sum();
    1000.0 * Vector3::new(lin([0.0, 2.1, 3.14], [0.02, 0.02, 0.015]), lin([0.0, 1.507, 3.14], [-0.01, 0.025, 0.055]), quad)
}
