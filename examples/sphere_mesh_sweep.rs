//! The full default study (scenarios/tsa_abduction.toml: 0–150° by 1°, stress and EMG methods)
//! with the closed-form 24 mm sphere and with an 81 920-triangle STL mesh of it (icosphere level
//! 6) through parry's BVH and the quadric patches (docs/MODEL.md §16): the worst differences of
//! head translation, contact area and peak pressure over the 302 poses (issue 11 part 5 asks
//! 0.05 mm and 2 %). `tests/head_shape.rs` checks a handful of poses; this is the whole sweep.
//! Run: `cargo run --release --example sphere_mesh_sweep` (the result is in
//! validation/head_mesh/results.md).

use std::path::Path;
use std::time::Instant;

use glenosim::contact::head_shape::icosphere;
use glenosim::input::stl::write_stl;
use glenosim::input::triangle_surface::TriangleSurface;
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::{run_abduction_study, PoseStatus};

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("glenosim-sphere-mesh-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (v, t) = icosphere(24.0, 6);
    let stl = dir.join("sphere24.stl");
    write_stl(&stl, &TriangleSurface { vertices_mm: v, triangles: t }).unwrap();
    let text = std::fs::read_to_string(root.join("scenarios/tsa_abduction.toml")).unwrap();
    let scenario = root.join("scenarios/tsa_abduction.toml");
    let mesh_text = text.replace("head_radius_mm = 24.0", &format!("head_mesh = {:?}", stl.display().to_string()));
    assert_ne!(mesh_text, text, "the default scenario names head_radius_mm = 24.0");
    let mut runs = Vec::new();
    for (name, body) in [("sphere", &text), ("mesh", &mesh_text)] {
        let loaded = LoadedScenario::from_str(body, &scenario).unwrap();
        let t0 = Instant::now();
        let r = run_abduction_study(&loaded, Default::default()).unwrap().0;
        let converged = r.poses.iter().filter(|p| p.status == PoseStatus::Converged).count();
        println!("{name}: {converged}/{} poses converged in {:.1} s", r.poses.len(), t0.elapsed().as_secs_f64());
        runs.push(r);
    }
    let (mut dt, mut da, mut dp) = (0.0f64, 0.0f64, 0.0f64);
    for (a, b) in runs[0].poses.iter().zip(&runs[1].poses) {
        assert_eq!((a.status, b.status), (PoseStatus::Converged, PoseStatus::Converged), "{} {}°", a.method, a.elevation_deg);
        dt = dt.max((0..3).map(|k| (a.head_translation_mm[k] - b.head_translation_mm[k]).powi(2)).sum::<f64>().sqrt());
        da = da.max((a.contact_area_mm2 - b.contact_area_mm2).abs() / a.contact_area_mm2);
        dp = dp.max((a.peak_pressure_mpa - b.peak_pressure_mpa).abs() / a.peak_pressure_mpa);
    }
    println!("worst over {} poses: head translation {dt:.2e} mm, contact area {:.3} %, peak pressure {:.3} %", runs[0].poses.len(), 100.0 * da, 100.0 * dp);
    let _ = std::fs::remove_dir_all(&dir);
}
