//! A motion frame against a sweep pose (issue 10 part 7), both in the same run, every sample from
//! scratch (mesh generated and factorised, compliance built), no figures:
//!
//! - `default_study`: scenarios/tsa_abduction.toml (151 poses × 2 methods), the baseline;
//! - `motion_abduction_2kg`: scenarios/motion_abduction_2kg.toml (ABD21 with its model's inertia,
//!   every 20th frame: 39 frames × 2 methods), reading, filtering and differentiating the motion
//!   included.
//!
//! Figure to read: each workload's time over its number of poses (printed after the samples); a
//! motion frame should cost no more than a sweep pose, so that 1000 frames run in about the time
//! of 1000 sweep poses. Run: `cargo bench --bench motion` (minutes a sample on a 2-core machine).

use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::run_abduction_study;

const OUTPUT: &str = "\n[output]\nfigures = false\nreport = false\n";

/// A shipped scenario with `[output]` appended, read as if it stood in `scenarios/`.
fn shipped(name: &str) -> LoadedScenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    LoadedScenario::from_str(&format!("{text}{OUTPUT}"), &dir.join(name)).unwrap()
}

fn benches(c: &mut Criterion) {
    let workloads = [("default_study", shipped("tsa_abduction.toml")), ("motion_abduction_2kg", shipped("motion_abduction_2kg.toml"))];
    let mut group = c.benchmark_group("motion");
    group.sample_size(10);
    let mut per_pose = Vec::new();
    for (name, loaded) in &workloads {
        let t = Instant::now();
        let (r, _) = run_abduction_study(loaded, Default::default()).unwrap();
        per_pose.push((name, t.elapsed().as_secs_f64() / r.poses.len() as f64, r.poses.len()));
        group.bench_function(*name, |b| b.iter(|| run_abduction_study(loaded, Default::default()).unwrap()));
    }
    group.finish();
    for (name, s, n) in &per_pose {
        println!("{name}: {:.1} ms a pose over {n} poses (one cold run)", 1000.0 * s);
    }
}

criterion_group! {
    name = motion;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(motion);
