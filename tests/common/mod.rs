//! Fixtures shared by the integration tests: paths in the repository, scratch directories,
//! the `glenosim` binary, scenarios anchored in `scenarios/`, small meshes. Each test file
//! uses a part of them (`mod common;`), hence `dead_code` is allowed here.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glenosim::mesh::generator::{generate_cap, CapGeometry, MeshControls};
use glenosim::mesh::GlenoidMesh;
use glenosim::scenario::LoadedScenario;

/// A contact study's load: 500 N straight into the glenoid.
pub const LOAD: &str = "[load]\nhead_force_n = [0.0, 0.0, -500.0]\n";

/// A file of the repository, from its path relative to the repository root.
pub fn repo_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// The shipped EMG table (Seth et al. 2019 deltoid), as an absolute path.
pub fn emg_file() -> String {
    repo_path("data/emg_abduction_deltoid_seth2019.csv").display().to_string()
}

/// A fresh, empty directory `glenosim-<suite>-<pid>-<name>` under the system temporary directory.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("glenosim-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The `glenosim` binary of this build, ready for arguments.
pub fn glenosim_command() -> Command {
    Command::new(env!("CARGO_BIN_EXE_glenosim"))
}

/// Runs `glenosim` with `args` and waits for it.
pub fn glenosim<S: AsRef<OsStr>>(args: &[S]) -> Output {
    glenosim_command().args(args).output().unwrap()
}

/// `glenosim run` of scenario `text` (written as `dir/s<case>.toml`) is refused before anything is
/// written: exit 2, no output directory, every string of `expected` in its stderr.
pub fn assert_run_refused(dir: &std::path::Path, case: usize, text: &str, expected: &[&str]) {
    let scen = dir.join(format!("s{case}.toml"));
    std::fs::write(&scen, text).unwrap();
    let out = dir.join(format!("out{case}"));
    let o = glenosim_command().arg("run").arg(&scen).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "case {case}: {stderr}");
    assert!(!out.exists(), "case {case}: output written");
    for e in expected {
        assert!(stderr.contains(e), "case {case}: `{e}` not in: {stderr}");
    }
}

/// What a run printed, stdout then stderr.
pub fn output_text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Scenario text as if it were a file in `scenarios/` (relative paths resolve from there).
pub fn scenario(text: &str) -> LoadedScenario {
    LoadedScenario::from_str(text, &repo_path("scenarios/test.toml")).unwrap()
}

/// A small generated glenoid (about 1.5 mm elements): quick to write, read and check.
pub fn small_mesh() -> GlenoidMesh {
    let controls = MeshControls { contact_size_mm: 1.5, fine_radius_mm: 3.0, growth: 1.5, max_size_mm: 3.0 };
    generate_cap(&CapGeometry::default(), &controls).unwrap()
}
