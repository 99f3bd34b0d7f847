//! Parametric studies through the command line: shards merged give the unsharded study's
//! files, an interrupted study leaves only whole files and completes when run again, a
//! variant that fails is reported while the others finish, and bad `vary` entries stop
//! everything before it runs.
//!
//! The study is small (coarse mesh, four elevations, two methods, 2 × 2 × 2 variants) so
//! that the tests take seconds; every comparison is exact (byte for byte): compliance
//! columns are built in fixed blocks, so no result depends on the order or the number of
//! threads the variants ran on.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{emg_file, glenosim, glenosim_command, output_text};

const STUDY: &str = r#"
[mesh]
contact_size_mm = 0.8
[kinematics]
elevation_deg = { from = 20.0, to = 110.0, step = 30.0 }
[sharing]
methods = ["stress", "emg"]
stability = { kind = "cone", half_angle_deg = 25.0 }
[sharing.emg]
file = "EMG"
outside_range = "hold"
min_activation_by_unit = {}
[output]
figures = false
report = false
[study]
vary."implant.glenoid_radius_mm" = [28.0, 30.0]
vary."implant.version_deg" = [-5.0, 5.0]
vary."muscles.remove" = [[], ["supraspinatus_anterior"]]
"#;

fn scratch(name: &str) -> PathBuf {
    common::scratch("study", name)
}

fn write_study(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("study.toml");
    std::fs::write(&path, text.replace("\"EMG\"", &format!("{:?}", emg_file()))).unwrap();
    path
}

fn text(o: &Output) -> String {
    output_text(o)
}

/// The unsharded study, run once for all the tests: (its directory, its study file).
fn reference() -> &'static (PathBuf, PathBuf) {
    static REFERENCE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = scratch("reference");
        let study = write_study(&dir, STUDY);
        let out = dir.join("whole");
        let o = glenosim(&["run", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "2", "--quiet"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        (out, study)
    })
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_whole_study_has_a_row_per_variant_method_and_pose() {
    let (out, _) = reference();
    let csv = read(&out.join("study.csv"));
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("variant,implant.glenoid_radius_mm,implant.version_deg,muscles.remove,method,elevation_deg,"), "{header}");
    // 8 variants × 2 methods × 4 elevations.
    assert_eq!(lines.clone().count(), 64);
    // The tear removes the anterior supraspinatus: its force column is empty in those rows.
    let col = header.split(',').position(|h| h == "force_supraspinatus_anterior_n").unwrap();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells[3] == "[supraspinatus_anterior]", cells[col].is_empty(), "{line}");
        assert_eq!(cells[6], "converged", "{line}");
    }
    let summary = read(&out.join("study_summary.csv"));
    assert_eq!(summary.lines().count(), 1 + 16, "{summary}");
}

#[test]
fn three_shards_merged_give_the_unsharded_study() {
    let (whole, study) = reference();
    let dir = scratch("shards");
    let mut shards = Vec::new();
    for i in 1..=3 {
        let out = dir.join(format!("shard{i}"));
        let o = glenosim(&["run", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--shard", &format!("{i}/3"), "--jobs", "1", "-q"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(!out.join("study.csv").exists(), "a shard writes its manifest, not the study's tables");
        shards.push(out.display().to_string());
    }
    // Two of three slices are refused, naming what is missing.
    let merged = dir.join("merged");
    let o = glenosim(&["merge", &shards[0], &shards[1], "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("missing: v003, v006"), "{}", text(&o));
    let o = glenosim(&["merge", &shards[0], &shards[1], &shards[2], "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    for file in ["study.csv", "study_summary.csv"] {
        assert_eq!(read(&merged.join(file)), read(&whole.join(file)), "{file} differs");
    }
    // study.json: equal but for the variants' wall times and profiles (timings, and compliance
    // blocks counted where each shard built them).
    let strip = |p: &Path| {
        let mut v: serde_json::Value = serde_json::from_str(&read(p)).unwrap();
        for r in v["variants"].as_array_mut().unwrap() {
            r["wall_s"] = serde_json::Value::Null;
            r["profile"] = serde_json::Value::Null;
        }
        v["profile"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&merged.join("study.json")), strip(&whole.join("study.json")));
    assert_eq!(read(&merged.join("variants/v005/results.csv")), read(&whole.join("variants/v005/results.csv")));
}

/// Every file under `dir` is whole: JSON and CSV parse, no temporary or partial entries.
fn assert_only_whole_files(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp") && !name.ends_with(".partial"), "left behind: {}", entry.path().display());
        let path = entry.path();
        if path.is_dir() {
            assert_only_whole_files(&path);
        } else if name.ends_with(".json") {
            serde_json::from_str::<serde_json::Value>(&read(&path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        } else if name.ends_with(".csv") {
            let mut r = csv::Reader::from_path(&path).unwrap();
            let width = r.headers().unwrap().len();
            for rec in r.records() {
                assert_eq!(rec.unwrap().len(), width, "{}", path.display());
            }
        }
    }
}

#[test]
fn an_interrupted_study_keeps_whole_variants_and_completes_when_run_again() {
    let (whole, study) = reference();
    let dir = scratch("interrupt");
    let out = dir.join("out");
    let mut child = glenosim_command()
        .args(["run", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "1", "-q"])
        .spawn()
        .unwrap();
    // Interrupt once the first variant is in (well before the last: eight variants, one thread).
    let started = Instant::now();
    while !out.join("variants/v001/variant.json").exists() {
        assert!(started.elapsed() < Duration::from_secs(120), "no variant finished in 2 minutes");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SIGINT, as Ctrl-C sends it (the shell's built-in `kill`: no procps needed).
    let kill = Command::new("sh").args(["-c", &format!("kill -INT {}", child.id())]).status().unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    let finished = std::fs::read_dir(out.join("variants")).unwrap().count();
    if finished < 8 {
        assert_eq!(status.code(), Some(130), "an interrupted study exits with 130");
        assert!(!out.join("study.csv").exists(), "no study table from a stopped study");
    }
    assert_only_whole_files(&out);
    let o = glenosim(&["run", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("kept from an earlier run"), "{}", text(&o));
    assert_only_whole_files(&out);
    assert_eq!(read(&out.join("study.csv")), read(&whole.join("study.csv")));
}

#[test]
fn a_failing_variant_is_reported_and_the_others_finish() {
    let dir = scratch("failing");
    let good = dir.join("good.msh");
    let coarse = write_study(&dir, "[mesh]\ncontact_size_mm = 0.8\n");
    let o = glenosim(&["mesh", coarse.to_str().unwrap(), "--output", good.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::write(dir.join("broken.msh"), "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n").unwrap();
    let study = write_study(
        &dir,
        "[kinematics]\nelevation_deg = { from = 30.0, to = 90.0, step = 60.0 }\n[sharing]\nmethods = [\"stress\"]\nstability = { kind = \"cone\", half_angle_deg = 25.0 }\n[output]\nfigures = false\nreport = false\n[study]\nvary.\"implant.mesh\" = [\"broken.msh\", \"good.msh\"]\n",
    );
    let out = dir.join("out");
    let o = glenosim(&["run", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("v001") && text(&o).contains("broken.msh"), "{}", text(&o));
    let summary = read(&out.join("study_summary.csv"));
    let rows: Vec<&str> = summary.lines().collect();
    assert!(rows[1].starts_with("v001,broken.msh,,failed,"), "{summary}");
    assert!(rows[2].starts_with("v002,good.msh,stress,done,"), "{summary}");
    assert!(out.join("variants/v002/results.csv").exists());
}

#[test]
fn a_bad_vary_entry_stops_the_study_before_it_runs() {
    for (name, vary, expected) in [
        ("unknown", "vary.\"implant.glenoid_radiusmm\" = [28.0]", "names no scenario key"),
        ("type", "vary.\"implant.thickness_mm\" = [4.0, \"thick\"]", "does not fit"),
        ("muscle", "vary.\"muscles.remove\" = [[\"supraspinatu\"]]", "supraspinatu"),
    ] {
        let dir = scratch(name);
        let study = write_study(&dir, &format!("[mesh]\ncontact_size_mm = 0.8\n[study]\n{vary}\n"));
        let out = dir.join("out");
        let o = glenosim(&["run", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        let t = text(&o);
        assert!(t.contains(expected) && t.contains("study.toml"), "{name}: {t}");
        if name != "muscle" {
            let key = vary.split('"').nth(1).unwrap();
            assert!(t.contains(&format!("study.vary.\"{key}\"")), "{name}: {t}");
        } else {
            assert!(t.contains("v001"), "{name}: the variant is named: {t}");
        }
        assert!(!out.exists(), "{name}: nothing may be written");
        assert!(!t.contains("panicked"), "{name}: {t}");
    }
}
