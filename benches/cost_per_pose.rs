//! Cost per pose (issue 12 part 4, issue 8 part 5): four workloads against the default
//! study, each measured in the same run, every sample from scratch (meshes generated and
//! factorised, compliance built, nothing reused), `--jobs 1`, no figures:
//!
//! - `default_study`: scenarios/tsa_abduction.toml (151 poses × 2 methods), the baseline;
//! - `study_24_variants_10deg`: scenarios/study_screening_24.toml, glenoid radius 27, 29, 31,
//!   33 mm × version −10°, 0°, +10° × intact or torn supraspinatus, the stress method, elevation
//!   0–150° in 10° steps (issue 12's target: at most 3× `default_study`);
//! - `no_equilibrium`: the default scenario in the frontal plane (plane of elevation 0°) with a 19.6 N
//!   hand load and no stability limit (`stability = { kind = "none" }`), 0–120° in 10° steps: 22 of
//!   its 26 poses have no equilibrium (17 stopped at the rigid seat, beyond the rim; 5 at the first
//!   Newton iterate whose contact reaches the rim, where Newton used to stagnate or end infeasible
//!   after 25–93 contact solves), issue 12 part 4 (a failing pose should cost no more than a converging one);
//! - `infeasible_flexion_2kg`: forward flexion (plane of elevation 90°) with the same hand load and the
//!   default (implant) limit, 0–120° in 10° steps: 17 of 26 poses infeasible (no muscle forces within
//!   their bounds hold the arm), found by the sharing QP alone.
//!
//! The default study against one factorisation of its mesh is `benches/abduction.rs`.
//! Figures to read: the ratios of each workload's time to `default_study`.
//! Run: `cargo bench --bench cost_per_pose` (several minutes a sample on a 2-core machine;
//! `-- --quick` takes one sample of each workload that runs longer than 5 s).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::parametric::StudyPlan;
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::run_abduction_study;

mod common;

const OUTPUT: &str = "[output]\nfigures = false\nreport = false\n";

/// The text of a scenario under scenarios/ with `edit` applied to its lines and the data path made absolute.
fn scenario_text(file: &str, edit: impl Fn(&str) -> String) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios").join(file)).unwrap();
    let data = root.join("data").display().to_string();
    text.lines().map(|l| edit(&l.replace("\"../data", &format!("\"{data}")))).collect::<Vec<_>>().join("\n")
}

fn benches(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("glenosim-bench-cost-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let default = LoadedScenario::from_str(&format!("{}\n{OUTPUT}", scenario_text("tsa_abduction.toml", str::to_string)), &root.join("default.toml")).unwrap();
    let failing = |plane_deg: f64, stability: &str, name: &str| {
        let text = scenario_text("tsa_abduction.toml", |l| match l {
            l if l.starts_with("elevation_deg") => {
                format!("elevation_deg = {{ from = 0.0, to = 120.0, step = 10.0 }}\nplane_of_elevation_deg = {plane_deg:?}\nhand_load_n = 19.6")
            }
            l if l.starts_with("stability") => format!("stability = {stability}"),
            l => l.to_string(),
        });
        LoadedScenario::from_str(&format!("{text}\n{OUTPUT}"), &root.join(name)).unwrap()
    };
    let no_equilibrium = failing(0.0, "{ kind = \"none\" }", "no_equilibrium.toml");
    let infeasible = failing(90.0, "{ kind = \"implant\", patch_margin = true }", "infeasible.toml");
    let study_text = scenario_text("study_screening_24.toml", str::to_string);
    let study = LoadedScenario::from_str(&format!("{study_text}\n{OUTPUT}"), &root.join("study_24.toml")).unwrap();
    let plan = StudyPlan::new(&study).unwrap();
    assert_eq!(plan.variants.len(), 24);

    // One thread for every workload, as the study's `jobs: 1` (compliance blocks are built on
    // the pool a run is given).
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut group = c.benchmark_group("cost_per_pose");
    group.sample_size(10);
    group.bench_function("default_study", |b| b.iter(|| one_thread.install(|| run_abduction_study(&default, Default::default()).unwrap())));
    group.bench_function("no_equilibrium", |b| b.iter(|| one_thread.install(|| run_abduction_study(&no_equilibrium, Default::default()).unwrap())));
    group.bench_function("infeasible_flexion_2kg", |b| b.iter(|| one_thread.install(|| run_abduction_study(&infeasible, Default::default()).unwrap())));
    let mut sample = 0;
    group.bench_function("study_24_variants_10deg", |b| common::run_study_from_scratch(b, &plan, &root, 1, &mut sample));
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group! {
    name = cost_per_pose;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(cost_per_pose);
