//! Cost of a warm pose with a mesh head against the sphere (issue 11 part 7): the same poses of
//! the default sweep (stress method, the implant's rim limit), each solved from the converged
//! centre and contact set of the pose 1° before it (the default sweep's step), the glenoid's
//! compliance already built (a warm pose of a sweep: five timed poses, 61–65°), with the closed-form 24 mm sphere and with a fine mesh of it (a
//! level-6 icosphere STL, 81 920 triangles, mean edge 0.47 mm, through parry's BVH and the quadric
//! patches; docs/MODEL.md §16). Both in one run; the figure to read is mesh / sphere (the issue
//! asks at most 2). The BVH and patches are built once, outside the timed loop, as in a study.
//! Run: `cargo bench --bench head_shape -- --sample-size 10 --warm-up-time 1 --measurement-time 5`.

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::contact::head_shape::icosphere;
use glenosim::contact::{ContactSettings, ContactWorkspace};
use glenosim::input::stl::write_stl;
use glenosim::input::triangle_surface::TriangleSurface;
use glenosim::scenario::LoadedScenario;
use glenosim::solve::pose::{rigid_seat, solve_pose, PoseInput, PoseProfile, PoseSharing};
use glenosim::solve::NewtonSettings;
use glenosim::study::abduction::{setup, AbductionSetup};
use glenosim::study::{prepare_implant, PreparedImplant};
use nalgebra::Vector3;

/// Six poses 1° apart, the default sweep's step: the last five are timed, each warm from the one before.
const ELEVATIONS_DEG: [f64; 6] = [60.0, 61.0, 62.0, 63.0, 64.0, 65.0];

struct Case {
    setup: AbductionSetup,
    prepared: PreparedImplant,
}

fn case(text: &str, dir: &std::path::Path) -> Case {
    let loaded = LoadedScenario::from_str(text, &dir.join("bench.toml")).unwrap();
    Case { setup: setup(&loaded).unwrap(), prepared: prepare_implant(&loaded).unwrap() }
}

/// Solves `ELEVATIONS_DEG` in order, each from the previous one's answer (the first from the
/// rigid seat), returning each pose's converged centre and contact set.
fn sweep(case: &Case, compliance: &mut glenosim::contact::SurfaceCompliance, starts: Option<&[(Vector3<f64>, Vec<usize>)]>) -> Vec<(Vector3<f64>, Vec<usize>)> {
    let s = &case.setup;
    let kin = s.kinematics.as_ref().unwrap();
    let sharing = PoseSharing::Stress { algorithm: s.sharing.algorithm };
    let (settings, newton) = (ContactSettings::default(), NewtonSettings::default());
    let mut out: Vec<(Vector3<f64>, Vec<usize>)> = Vec::new();
    for (i, &elevation) in ELEVATIONS_DEG.iter().enumerate() {
        // Timed runs solve the poses after the first, each warm from the one before.
        if let (Some(st), 0) = (starts, i) {
            out.push(st[0].clone());
            continue;
        }
        let pose = kin.pose(elevation).unwrap();
        let loads = glenosim::muscle::arm_load::ArmLoads::weight_and_hand(&pose, kin.arm_mass_kg, kin.hand_load_n);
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
            co_contraction: &s.co_contraction,
            rim_check: None,
        };
        // The first pose from the rigid seat, as a study starts a pose without a predictor.
        let seated = (rigid_seat(&input, s.frame.seated_head_centre_mm(s.head_radius_mm)).unwrap().head_centre_mm, Vec::new());
        let (start, warm) = match (starts, i) {
            (Some(st), i) if i > 0 => &st[i - 1],
            (None, i) if i > 0 => &out[i - 1],
            _ => &seated,
        };
        let (e, rec) = solve_pose(&input, compliance, &mut ContactWorkspace::new(), *start, warm, &settings, &newton, Default::default(), &mut PoseProfile::default()).unwrap();
        assert!(rec.converged, "{elevation}°: {rec:?}");
        out.push((e.head_centre_mm, e.contact.active.clone()));
    }
    out
}

fn benches(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("glenosim-bench-head-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (v, t) = icosphere(24.0, 6);
    write_stl(&dir.join("sphere.stl"), &TriangleSurface { vertices_mm: v, triangles: t }).unwrap();
    let sphere = case("[sharing]\nmethods = [\"stress\"]\n", &dir);
    let mesh = case("[sharing]\nmethods = [\"stress\"]\n[implant]\nhead_mesh = \"sphere.stl\"\n", &dir);
    let mut group = c.benchmark_group("head_shape_warm_pose");
    for (name, case) in [("sphere", &sphere), ("sphere_mesh_81920", &mesh)] {
        let mut compliance = case.prepared.compliance();
        // A first pass builds the compliance and gives every pose its warm start.
        let solved = sweep(case, &mut compliance, None);
        group.bench_function(name, |b| b.iter(|| sweep(case, &mut compliance, Some(&solved))));
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group! {
    name = head_shape;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(head_shape);
