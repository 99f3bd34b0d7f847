//! The scenarios the benchmarks run parse and plan: a bench only unwraps them when it is run
//! (minutes a sample), so a key renamed in the schema would otherwise go unnoticed. Each raw
//! string `r#"…"#` of `benches/*.rs` that holds a TOML table is read as the bench reads it.

mod common;

use glenosim::parametric::StudyPlan;
use glenosim::scenario::LoadedScenario;

/// The raw-string literals of a source file.
fn raw_strings(source: &str) -> Vec<&str> {
    source.split("r#\"").skip(1).filter_map(|rest| rest.split_once("\"#").map(|(s, _)| s)).collect()
}

#[test]
fn every_bench_scenario_parses_and_its_study_plans() {
    let mut checked = 0;
    for entry in std::fs::read_dir(common::repo_path("benches")).unwrap() {
        let path = entry.unwrap().path();
        let source = std::fs::read_to_string(&path).unwrap();
        for text in raw_strings(&source).into_iter().filter(|t| t.contains("\n[")) {
            let loaded = LoadedScenario::from_str(text, &path.with_extension("toml"))
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if loaded.scenario.study.is_some() {
                StudyPlan::new(&loaded).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            checked += 1;
        }
    }
    // benches/cost_per_pose.rs (STUDY_24) and benches/study.rs (STUDY)
    assert!(checked >= 2, "{checked} bench scenarios found");
}
