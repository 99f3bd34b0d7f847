//! Mesh size a CAD head needs (docs/MODEL.md §16): an ellipsoidal head (semi-axes 24, 26, 24 mm)
//! given as STL meshes of increasing fineness (icosphere levels 3–6 stretched onto the
//! ellipsoid: its vertices lie on the surface) against the closed-form ellipsoid, over the
//! default sweep's poses 0–150° in 30° steps (stress and EMG methods, the default glenoid).
//! Prints the worst head-translation difference (mm), the worst relative contact-area and
//! peak-pressure differences, and the wall time of each study.
//! Run: `cargo run --release --example head_mesh_size` (the result is in
//! validation/head_mesh/results.md).

use std::time::Instant;

use glenosim::contact::head_shape::icosphere;
use glenosim::input::stl::write_stl;
use glenosim::input::triangle_surface::TriangleSurface;
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::{run_abduction_study, AbductionResult, PoseStatus};

const AXES: [f64; 3] = [24.0, 26.0, 24.0];
const SWEEP: &str = "[kinematics]\nelevation_deg = { from = 0.0, to = 150.0, step = 30.0 }\n";

fn run(text: &str, dir: &std::path::Path) -> (AbductionResult, f64) {
    let loaded = LoadedScenario::from_str(text, &dir.join("s.toml")).unwrap();
    let t = Instant::now();
    let r = run_abduction_study(&loaded, Default::default()).unwrap().0;
    (r, t.elapsed().as_secs_f64())
}

fn main() {
    let dir = std::env::temp_dir().join(format!("glenosim-head-mesh-size-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (exact, t_exact) = run(&format!("{SWEEP}[implant]\nhead_semi_axes_mm = {AXES:?}\n"), &dir);
    println!("| mesh | triangles | mean edge mm | worst translation diff mm | area diff | peak pressure diff | poses converged | study s |");
    println!("|---|---|---|---|---|---|---|---|");
    println!("| closed-form ellipsoid | – | – | – | – | – | {} | {t_exact:.1} |", exact.poses.iter().filter(|p| p.status == PoseStatus::Converged).count());
    for level in 3..=6 {
        let (v, t) = icosphere(1.0, level);
        let vertices_mm: Vec<[f64; 3]> = v.iter().map(|p| [AXES[0] * p[0], AXES[1] * p[1], AXES[2] * p[2]]).collect();
        let surface = TriangleSurface { vertices_mm, triangles: t };
        let stl = dir.join(format!("ellipsoid{level}.stl"));
        write_stl(&stl, &surface).unwrap();
        let head = glenosim::contact::MeshHead::new(&surface.vertices_mm, &surface.triangles).unwrap();
        let (mesh, t_mesh) = run(&format!("{SWEEP}[implant]\nhead_mesh = {:?}\n", stl.display().to_string()), &dir);
        let (mut dt, mut da, mut dp, mut ok) = (0.0f64, 0.0f64, 0.0f64, 0);
        for (a, b) in exact.poses.iter().zip(&mesh.poses) {
            if !(a.status == PoseStatus::Converged && b.status == PoseStatus::Converged) {
                continue;
            }
            ok += 1;
            dt = dt.max((0..3).map(|k| (a.head_translation_mm[k] - b.head_translation_mm[k]).powi(2)).sum::<f64>().sqrt());
            da = da.max((a.contact_area_mm2 - b.contact_area_mm2).abs() / a.contact_area_mm2);
            dp = dp.max((a.peak_pressure_mpa - b.peak_pressure_mpa).abs() / a.peak_pressure_mpa);
        }
        println!(
            "| icosphere level {level} | {} | {:.2} | {dt:.2e} | {:.2} % | {:.2} % | {ok}/{} | {t_mesh:.1} |",
            surface.triangles.len(),
            head.mean_edge_mm,
            100.0 * da,
            100.0 * dp,
            mesh.poses.len()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
