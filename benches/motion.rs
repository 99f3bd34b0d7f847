//! A motion frame against a sweep pose (issue 10 part 7), both in the same run, every sample from
//! scratch (mesh generated and factorised, compliance built), no figures:
//!
//! - `default_study`: scenarios/tsa_abduction.toml (151 poses × 2 methods), the baseline;
//! - `motion_abduction_2kg`: scenarios/motion_abduction_2kg.toml (ABD21 with its model's inertia,
//!   every 20th frame: 39 frames × 2 methods), reading, filtering and differentiating the motion
//!   included;
//! - the same motion at every frame (100 Hz: 772 frames × 2 methods), the workload part 7 names (a
//!   motion of about 1000 frames): one cold run only, after the samples (it takes minutes).
//!
//! Figure to read, printed at the end: each workload's time over its number of poses from one
//! cold run each, and the full motion's time per frame over the default study's time per pose (a
//! motion frame should cost no more than a sweep pose, so that 1000 frames run in about the time
//! of 1000 sweep poses). Run: `cargo bench --bench motion -- --sample-size 10 --warm-up-time 1
//! --measurement-time 5` (about 15 minutes on a shared 2-core machine).

use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::run_abduction_study;

const OUTPUT: &str = "\n[output]\nfigures = false\nreport = false\n";

/// A shipped scenario with `[output]` appended and `edit` applied to its text, read as if it
/// stood in `scenarios/`.
fn shipped(name: &str, edit: impl Fn(String) -> String) -> LoadedScenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let text = edit(std::fs::read_to_string(dir.join(name)).unwrap());
    LoadedScenario::from_str(&format!("{text}{OUTPUT}"), &dir.join(name)).unwrap()
}

/// One cold run: (seconds over poses, poses, poses converged).
fn cold_run(loaded: &LoadedScenario) -> (f64, usize, usize) {
    let t = Instant::now();
    let (r, _) = run_abduction_study(loaded, Default::default()).unwrap();
    let converged = r.poses.iter().filter(|p| p.status == glenosim::study::abduction::PoseStatus::Converged).count();
    (t.elapsed().as_secs_f64() / r.poses.len() as f64, r.poses.len(), converged)
}

fn benches(c: &mut Criterion) {
    let same = |t: String| t;
    let workloads = [("default_study", shipped("tsa_abduction.toml", same)), ("motion_abduction_2kg", shipped("motion_abduction_2kg.toml", same))];
    let mut group = c.benchmark_group("motion");
    group.sample_size(10);
    let mut per_pose = Vec::new();
    for (name, loaded) in &workloads {
        per_pose.push((name.to_string(), cold_run(loaded)));
        group.bench_function(*name, |b| b.iter(|| run_abduction_study(loaded, Default::default()).unwrap()));
    }
    group.finish();
    let every_frame = shipped("motion_abduction_2kg.toml", |t| t.replacen("\nevery = 20\n", "\nevery = 1\n", 1));
    assert_eq!(every_frame.scenario.motion.as_ref().map(|m| m.every), Some(1));
    per_pose.push(("motion_abduction_2kg every frame".to_string(), cold_run(&every_frame)));
    for (name, (s, n, converged)) in &per_pose {
        println!("{name}: {:.1} ms a pose over {n} poses ({converged} converged), {:.1} s (one cold run)", 1000.0 * s, s * *n as f64);
    }
    let (sweep, full) = (per_pose[0].1 .0, per_pose[2].1 .0);
    println!(
        "every-frame motion / default study, per pose: {:.2}; 1000 frames would take {:.0} s against {:.0} s for 1000 poses of the default study",
        full / sweep,
        1000.0 * full,
        1000.0 * sweep
    );
}

criterion_group! {
    name = motion;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(motion);
