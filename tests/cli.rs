//! The command line on bad input: a message naming the file and the key (or line), exit
//! code 2, no panic and nothing written. And `check` printing the resolved defaults.

mod common;

use std::path::{Path, PathBuf};

use common::{glenosim, glenosim_command, output_text, small_mesh, LOAD};
use glenosim::mesh::msh_writer::write_msh;

fn scratch(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

/// Runs `glenosim run` on `text`; returns (exit code, stderr, whether the output dir exists).
fn run_scenario(dir: &Path, text: &str) -> (i32, String, bool) {
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let o = glenosim_command().arg("run").arg(&scenario).arg("--out").arg(&out).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned(), out.exists())
}

fn assert_bad_input(name: &str, text: &str, expected: &[&str]) {
    let dir = scratch(name);
    let (code, stderr, wrote) = run_scenario(&dir, text);
    assert_eq!(code, 2, "{name}: exit code {code}, stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert!(!wrote, "{name}: an output directory was written");
    for e in expected {
        assert!(stderr.contains(e), "{name}: stderr lacks `{e}`: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_scenarios_are_rejected_with_the_key_named() {
    assert_bad_input("unknown", &format!("[material]\npoisson = 0.3\n{LOAD}"), &["scenario.toml", "unknown field `poisson`", "line 2"]);
    assert_bad_input("missing", "[load]\n", &["scenario.toml", "missing field `head_force_n`"]);
    assert_bad_input("thickness", &format!("[implant]\nthickness_mm = -2.0\n{LOAD}"), &["scenario.toml", "implant.thickness_mm", "positive"]);
    assert_bad_input("poisson", &format!("[material]\npoisson_ratio = 0.5\n{LOAD}"), &["material.poisson_ratio", "0.5"]);
    assert_bad_input("head", &format!("[implant]\nhead_radius_mm = 32.0\n{LOAD}"), &["implant.head_radius_mm", "glenoid_radius_mm"]);
    assert_bad_input("nomesh", &format!("[implant]\nmesh = \"absent.msh\"\n{LOAD}"), &["implant.mesh", "absent.msh", "does not exist"]);
    assert_bad_input("type", &format!("[implant]\nthickness_mm = \"thick\"\n{LOAD}"), &["scenario.toml", "thickness_mm", "expected"]);
}

#[test]
fn an_empty_scenario_file_is_refused_by_run_and_check() {
    for (name, text) in [("empty", ""), ("blank", " \n\n\t\n"), ("comments", "# a scenario to fill in\n\n# [load]\n")] {
        assert_bad_input(name, text, &["scenario.toml", "the scenario file is empty"]);
    }
    let dir = scratch("check-empty");
    let scenario = dir.join("empty.toml");
    std::fs::write(&scenario, "# nothing yet\n").unwrap();
    let o = glenosim(&[Path::new("check"), &scenario]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("empty.toml") && stderr.contains("the scenario file is empty"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_meshes_are_rejected_with_the_file_named() {
    let dir = scratch("meshes");
    let mut no_back = small_mesh();
    no_back.back_faces.clear();
    write_msh(&no_back, &dir.join("no_back.msh")).unwrap();
    let mut inverted = small_mesh();
    inverted.tets[0].swap(0, 1);
    write_msh(&inverted, &dir.join("inverted.msh")).unwrap();
    let no_back_path = dir.join("no_back.msh").display().to_string();
    let inverted_path = dir.join("inverted.msh").display().to_string();
    assert_bad_input("no_back", &format!("[implant]\nmesh = \"{no_back_path}\"\n{LOAD}"), &["no_back.msh", "back"]);
    assert_bad_input("inverted", &format!("[implant]\nmesh = \"{inverted_path}\"\n{LOAD}"), &["inverted.msh", "inverted", "tetrahedron 1 "]);
    std::fs::write(dir.join("garbage.msh"), "this is not a mesh\n").unwrap();
    let garbage = dir.join("garbage.msh").display().to_string();
    assert_bad_input("garbage", &format!("[implant]\nmesh = \"{garbage}\"\n{LOAD}"), &["garbage.msh"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_prints_every_default() {
    let dir = scratch("check");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, LOAD).unwrap();
    let o = glenosim(&[Path::new("check"), &scenario]);
    assert_eq!(o.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for key in ["head_radius_mm = 24.0", "young_modulus_mpa = 500.0", "poisson_ratio = 0.4", "contact_size_mm = 0.4", "force_tolerance"] {
        assert!(stdout.contains(key), "check output lacks `{key}`:\n{stdout}");
    }
    // An abduction study with nothing said about the sharing, checked from another directory: the
    // default study's sharing, the bundled EMG table named as such.
    std::fs::write(&scenario, "[kinematics]\n").unwrap();
    let o = glenosim_command().arg("check").arg(&scenario).current_dir(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", output_text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for key in [
        "methods = [\n    \"stress\",\n    \"emg\",\n]",
        "file = \"bundled: emg_abduction_deltoid_infraspinatus_seth2019.csv\"",
        "outside_range = \"hold\"",
        "teres_minor = 0.2",
        "kind = \"implant\"\nmargin_deg = 0.0\npatch_margin = true",
        "#   sharing.emg.file = bundled: emg_abduction_deltoid_infraspinatus_seth2019.csv",
    ] {
        assert!(stdout.contains(key), "check output lacks `{key}`:\n{stdout}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
