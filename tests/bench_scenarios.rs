//! The scenarios the benchmarks run parse and plan: a bench only unwraps them when it is run
//! (minutes a sample), so a key renamed in the schema would otherwise go unnoticed. Each raw
//! string `r#"…"#` of `benches/*.rs` that holds a TOML table is read as the bench reads it, and
//! so is each file of `scenarios/` a bench names (a string literal `"<name>.toml"`).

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
        // benches/*.rs: the bench targets (benches/common/ holds their shared code, no scenario)
        if path.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        let source = std::fs::read_to_string(&path).unwrap();
        for text in raw_strings(&source).into_iter().filter(|t| t.contains("\n[")) {
            let loaded = LoadedScenario::from_str(text, &path.with_extension("toml"))
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if loaded.scenario.study.is_some() {
                StudyPlan::new(&loaded).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            checked += 1;
        }
        // Every `"<name>.toml"` literal naming a file of scenarios/.
        for name in source.split('"').filter(|t| t.ends_with(".toml") && !t.contains(char::is_whitespace)) {
            let file = common::repo_path("scenarios").join(name.trim_start_matches("scenarios/"));
            if !file.is_file() {
                continue;
            }
            let loaded = LoadedScenario::from_file(&file).unwrap_or_else(|e| panic!("{} ({name}): {e}", path.display()));
            if loaded.scenario.study.is_some() {
                StudyPlan::new(&loaded).unwrap_or_else(|e| panic!("{} ({name}): {e}", path.display()));
            }
            checked += 1;
        }
    }
    // benches/study.rs (STUDY), benches/cost_per_pose.rs (tsa_abduction.toml,
    // study_screening_24.toml), benches/abduction.rs (scenarios/tsa_abduction.toml)
    assert!(checked >= 3, "{checked} bench scenarios found");
}
