//! Diagnosis of one pose of a scenario's abduction study (issue 8): is there an equilibrium, and
//! if so why does Newton not find it?
//!
//! For the scenario's pose at elevation E and method M it prints
//! 1. the sharing at the rigid seat without any stability limit (what the muscles alone ask of
//!    the glenoid: the joint force's angle from the normal against the rim's) and the smallest
//!    cone half-angle within which the muscles can still hold the moment (bisection on a
//!    chosen cone; the capacity of the compressors), each unit's force, F_max, and its line of
//!    action's compressive and shear parts;
//! 2. a Newton trace with the scenario's stability limit, every evaluation: |r|, the joint
//!    force (size, angle), the contact force's angle, the active facets, the contact nodes
//!    (all, on the rim), the head translation and the line-search fraction.
//!
//!   cargo run --release --example pose_trace -- scenarios/lift_2kg_frontal.toml stress 60 [--iters N] [--from E0]
//!
//! `--from E0` first walks the sweep from E0 to E in the scenario's steps with the study's
//! solver (continuation), as the study does, and traces the pose E from the last converged one.
use std::path::Path;

use glenosim::contact::{ContactSettings, ContactWorkspace};
use glenosim::scenario::LoadedScenario;
use glenosim::sharing::settings::SharingMethod;
use glenosim::sharing::StabilityLimit;
use glenosim::solve::newton::Retry;
use glenosim::solve::pose::{evaluate_pose, muscle_side, rigid_seat, solve_pose, PoseEvaluation, PoseInput, PoseSharing};
use glenosim::solve::{NewtonControl, NewtonSettings};
use glenosim::study::{abduction, prepare_implant};
use nalgebra::Vector3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| args.iter().position(|a| a == name).map(|i| args[i + 1].parse::<f64>().unwrap());
    let path = Path::new(&args[0]);
    let method = match args[1].as_str() {
        "stress" => SharingMethod::Stress,
        _ => SharingMethod::Emg,
    };
    let elevation: f64 = args[2].parse().unwrap();
    let iters = flag("--iters").unwrap_or(30.0) as usize;
    let from = flag("--from");
    let loaded = LoadedScenario::from_file(path).unwrap();
    let setup = abduction::setup(&loaded).unwrap();
    let prepared = prepare_implant(&loaded).unwrap();
    let mut compliance = prepared.compliance();
    let s = &loaded.scenario;
    let settings = ContactSettings { candidate_margin_mm: s.solver.candidate_margin_mm, ..Default::default() };
    let newton = NewtonSettings { max_iterations: s.solver.max_iterations, force_tolerance: s.solver.force_tolerance, increment_tolerance_mm: s.solver.increment_tolerance_mm };
    let head_r = s.implant.head_radius_mm;
    let names: Vec<String> = setup.units.iter().map(|u| u.name.clone()).collect();
    let frame = setup.frame;
    let bw = s.kinematics.arm_mass_kg / abduction::ARM_MASS_FRACTION * 9.81;
    let sharing_at = |elev: f64| match method {
        SharingMethod::Stress => PoseSharing::Stress { algorithm: setup.sharing.algorithm },
        SharingMethod::Emg => {
            let t = setup.emg.as_ref().unwrap();
            let (lo, hi) = t.elevation_range_deg();
            PoseSharing::Emg { algorithm: setup.sharing.algorithm, targets: t.targets(&names, elev.clamp(lo, hi)), untracked: setup.sharing.emg.untracked }
        }
    };
    let cc = if method == SharingMethod::Emg { &setup.co_contraction_emg } else { &setup.co_contraction };
    let kin = setup.kinematics.as_ref().expect("a sweep scenario");
    macro_rules! input_for {
        ($pose:expr, $sharing:expr, $stability:expr) => {
            PoseInput {
                units: &setup.units,
                pose: $pose,
                frame: &setup.frame,
                head_radius_mm: head_r,
                head: setup.head_at($pose),
                glenoid_radius_mm: s.implant.glenoid_radius_mm,
                loads: &glenosim::muscle::arm_load::ArmLoads::weight_and_hand($pose, kin.arm_mass_kg, kin.hand_load_n),
                sharing: $sharing,
                stability: $stability,
                co_contraction: cc,
                rim_check: None,
            }
        };
    }
    let angle = |g: Vector3<f64>| setup.rim.angle_and_rim_deg(g.into());
    let mut start = frame.seated_head_centre_mm(head_r) - frame.normal() * 0.02;
    let mut warm: Vec<usize> = Vec::new();
    if let Some(e0) = from {
        for pose in setup.poses.iter().map(|p| &p.pose).filter(|p| p.elevation_deg >= e0 - 1e-9 && p.elevation_deg < elevation - 1e-9) {
            let sh = sharing_at(pose.elevation_deg);
            let input = input_for!(pose, &sh, setup.stability);
            let p0 = if warm.is_empty() { rigid_seat(&input, start).unwrap().head_centre_mm } else { start };
            let (e, rec) = solve_pose(&input, &mut compliance, &mut ContactWorkspace::new(), p0, &warm, &settings, &newton, NewtonControl { cancel: None, retry: Retry::OnceFromRestart }, &mut Default::default()).unwrap();
            println!("walk {:5.1}°: converged {} in {} it, |F| {:.0} N, angle {:.1}°", pose.elevation_deg, rec.converged, rec.iterations, e.contact_force_on_head_n.norm(), angle(frame.vector_to_glenoid(e.muscle_and_load_resultant_n())).0);
            if rec.converged {
                start = e.head_centre_mm;
                warm = e.contact.active.clone();
            }
        }
    }
    let pose = kin.pose(elevation).unwrap();
    let sh = sharing_at(elevation);
    println!("=== {} at {elevation}° (GH elevation {:.1}°, plane {:.1}°), hand {} N, limit {:?}", args[1], pose.glenohumeral_elevation_deg, s.kinematics.plane_of_elevation_deg, s.kinematics.hand_load_n, setup.stability);

    // 1. The muscles alone, at their rigid seat.
    let free = input_for!(&pose, &sh, StabilityLimit::None);
    match rigid_seat(&free, start) {
        Ok(seat) => {
            let side = muscle_side(&free, seat.head_centre_mm).unwrap();
            let g = frame.vector_to_glenoid(seat.resultant_n);
            let (a, rim) = angle(g);
            println!("no limit, rigid seat: |F| {:.0} N = {:.2} BW, angle {a:.1}° vs rim {rim:.1}° (azimuth {:.0}°)", g.norm(), g.norm() / bw, g.y.atan2(g.x).to_degrees());
            println!("{:<24} {:>7} {:>7} {:>6} {:>7} {:>7} {:>7}", "unit", "f N", "Fmax N", "a", "comp", "sh_AP", "sh_SI");
            for (m, f) in side.muscles.iter().zip(&side.forces_n) {
                let d = frame.vector_to_glenoid(m.line_of_action);
                println!("{:<24} {:>7.1} {:>7.0} {:>6.3} {:>7.3} {:>7.3} {:>7.3}", m.name, f, m.max_force_n, f / m.max_force_n.max(1e-9), -d.z, d.x, d.y);
            }
            // Smallest cone the muscles can hold: bisection on a chosen cone's half-angle.
            let (mut lo, mut hi) = (0.5, 60.0);
            for _ in 0..30 {
                let mid: f64 = 0.5 * (lo + hi);
                let inp = input_for!(&pose, &sh, StabilityLimit::Cone { half_angle_deg: mid });
                if muscle_side(&inp, seat.head_centre_mm).is_ok() { hi = mid } else { lo = mid }
            }
            let inp = input_for!(&pose, &sh, StabilityLimit::Cone { half_angle_deg: hi });
            let side = muscle_side(&inp, seat.head_centre_mm).unwrap();
            let g = frame.vector_to_glenoid(side.resultant_n());
            println!("smallest feasible cone: {hi:.2}° (|F| there {:.0} N, {} units at F_max)", g.norm(), side.sharing.active_upper.iter().filter(|&&u| u).count());
        }
        Err(e) => println!("no limit: {e}"),
    }

    // 2. Newton with the scenario's limit, every evaluation printed.
    let input = input_for!(&pose, &sh, setup.stability);
    let mut c = if warm.is_empty() { rigid_seat(&input, start).unwrap().head_centre_mm } else { start };
    let print = |tag: &str, e: &PoseEvaluation, alpha: f64| {
        let g = frame.vector_to_glenoid(e.muscle_and_load_resultant_n());
        let gc = frame.vector_to_glenoid(-e.contact_force_on_head_n);
        let rim_nodes = e.contact.active.iter().filter(|&&i| prepared.surface.on_rim[i]).count();
        let t = frame.head_translation_mm(e.head_centre_mm, head_r);
        let facets: Vec<usize> = e.sharing.active_facets.iter().enumerate().filter(|(_, &a)| a).map(|(k, _)| k).collect();
        let upper: Vec<&str> = e.sharing.active_upper.iter().zip(&names).filter(|(&a, _)| a).map(|(_, n)| n.as_str()).collect();
        println!(
            "{tag} α {alpha:.3} |r| {:9.3} N | F {:6.0} N {:5.2}° | contact {:6.0} N {:5.2}° | facets {:?} | nodes {:3} rim {:2} | t AP {:6.2} SI {:6.2} N {:6.2} | fmax {:?}",
            e.residual_n.norm(), g.norm(), angle(g).0, gc.norm(), angle(gc).0, facets, e.contact.active.len(), rim_nodes, t.x, t.y, t.z, upper
        );
    };
    let mut e = evaluate_pose(&input, &mut compliance, c, &warm, &settings).unwrap();
    print("start", &e, 0.0);
    for it in 0..iters {
        let step = match (e.contact.active.len() >= 3).then(|| e.jacobian_n_per_mm.try_inverse()).flatten() {
            Some(j) => -(j * e.residual_n),
            None => e.residual_n.normalize() * 0.02,
        };
        let mut alpha = 1.0;
        let trial = loop {
            let t = evaluate_pose(&input, &mut compliance, c + step * alpha, &e.contact.active, &settings).unwrap();
            if t.residual_n.norm() < (1.0 - 1e-4 * alpha) * e.residual_n.norm() || alpha < 1e-3 {
                break t;
            }
            alpha *= 0.5;
        };
        c += step * alpha;
        e = trial;
        print(&format!("it {it:2}"), &e, alpha);
        if e.residual_n.norm() < 1e-6 {
            break;
        }
    }
}
