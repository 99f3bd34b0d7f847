//! The parametric-study benchmark (issue 4): one 24-variant study (4 glenoid radii × 3
//! versions × intact or torn supraspinatus; coarse mesh, 4 elevations, the stress method,
//! no figures) run whole with `--jobs 1` and with `--jobs 2`, one after the other in the same
//! run. The figure to read is the ratio jobs_1 / jobs_2 (the aim: at least 1.7 on 2 cores).
//! Every sample is a fresh study (new output directory, nothing reused, meshes factorised
//! and compliance built again), as a user's first run would be.
//! Run: `cargo bench --bench study`.

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::parametric::StudyPlan;
use glenosim::scenario::LoadedScenario;

mod common;

const STUDY: &str = r#"
[mesh]
contact_size_mm = 0.8
[kinematics]
elevation_deg = { from = 20.0, to = 110.0, step = 30.0 }
[sharing]
methods = ["stress"]
stability = { kind = "cone", half_angle_deg = 25.0 }
[output]
figures = false
report = false
[study]
vary."implant.glenoid_radius_mm" = [27.0, 28.0, 29.0, 30.0]
vary."implant.version_deg" = [-5.0, 0.0, 5.0]
vary."muscles.remove" = [[], ["supraspinatus_anterior", "supraspinatus_posterior"]]
"#;

fn benches(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("glenosim-bench-study-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let loaded = LoadedScenario::from_str(STUDY, &root.join("bench_study.toml")).unwrap();
    let plan = StudyPlan::new(&loaded).unwrap();
    assert_eq!(plan.variants.len(), 24);
    let mut group = c.benchmark_group("study_24_variants");
    group.sample_size(10);
    let mut sample = 0;
    for jobs in [1, 2] {
        group.bench_function(format!("jobs_{jobs}"), |b| common::run_study_from_scratch(b, &plan, &root, jobs, &mut sample));
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group! {
    name = study;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(study);
