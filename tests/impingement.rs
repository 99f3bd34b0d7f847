//! Impingement and clearance (`[impingement]`, `glenosim::impingement`): a first contact angle from
//! simple shapes against its closed form, the rim and bundled scapula placed where the anatomy puts
//! them, paths through a bone flagged, and bad bone files refused.

mod common;

use nalgebra::{Rotation3, Vector3};

use glenosim::geometry::{GlenoidFrame, HumeralCut};
use glenosim::impingement::{first_contact, HumeralComponent, ImpingementGeometry, Part};
use glenosim::input::triangle_surface::TriangleSurface;

/// A square of half-side `half_mm` in the plane x = `x_mm` (two triangles), facing −x.
fn wall(x_mm: f64, half_mm: f64) -> TriangleSurface {
    let h = half_mm;
    TriangleSurface {
        vertices_mm: vec![[x_mm, -h, -h], [x_mm, h, -h], [x_mm, h, h], [x_mm, -h, h]],
        triangles: vec![[0, 2, 1], [0, 3, 2]],
    }
}

/// The cut of inclination 180° and no retroversion: the head's axis n along the humerus's +y.
fn axis_up_cut() -> HumeralCut {
    let cut = HumeralCut::new(180.0, 0.0);
    assert!((cut.normal - Vector3::y()).norm() < 1e-12);
    cut
}

#[test]
fn a_neck_swinging_towards_a_wall_first_touches_it_at_the_closed_form_angle() {
    // A 24 mm head of height 1 mm: the cut δ = 23 mm above the head centre along n = +y, the base disc
    // of radius ρ = √(24² − 23²) = 6.86 mm (a 1 mm collar below the cut), a neck of radius r = 5 mm
    // and length 63 mm below the cut (from y = 23 to y = −40). The humerus turns about z by θ with
    // the head centre fixed at the origin: n goes to a = (−sin θ, cos θ, 0). A cylinder of centre
    // p·a, half-length ℓ and radius ρ reaches x_max = −p sin θ + ℓ sin θ + ρ cos θ towards the wall
    // x = D (its support in +x, θ ≥ 0): the neck (p = δ − 31.5, ℓ = 31.5) 40 sin θ + 5 cos θ, the disc
    // (p = δ − 0.5, ℓ = 0.5) −22 sin θ + 6.86 cos θ. The clearance is D − the larger, and the neck
    // first touches at θ* = asin(D/√(40² + 5²)) − atan(5/40).
    let (r, d) = (5.0, 30.0);
    let component = HumeralComponent::new(24.0, 1.0, r, 63.0, &axis_up_cut(), Vector3::zeros()).unwrap();
    let rho = component.disc_radius_mm;
    assert!((rho - 47f64.sqrt()).abs() < 1e-12);
    let frame = GlenoidFrame::new(0.0, 0.0).unwrap();
    let geometry = ImpingementGeometry::new(component, frame, (30.0, 30.0, 30.0), Some((&wall(d, 200.0), "wall"))).unwrap();
    let closed_form = ((d / (40f64 * 40.0 + r * r).sqrt()).asin() - (r / 40.0).atan()).to_degrees();
    let angles: Vec<f64> = (0..=60).map(|k| k as f64).collect();
    let mut clearance = Vec::new();
    for &deg in &angles {
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
        let c = geometry.scapula_clearance(Vector3::zeros(), &turn).unwrap();
        let t = deg.to_radians();
        let (neck, disc) = (40.0 * t.sin() + r * t.cos(), -22.0 * t.sin() + rho * t.cos());
        let gap = d - neck.max(disc);
        // apart: parry's distance (GJK, to 1e-6 mm); overlapping: minus the depth (EPA, to 1e-5 mm)
        let tol = if gap > 0.0 { 1e-6 } else { 1e-5 };
        assert!((c.clearance_mm - gap).abs() < tol, "{deg}°: parry {} mm, closed form {gap} mm", c.clearance_mm);
        assert_eq!(c.part, if neck > disc { Part::Neck } else { Part::BaseDisc }, "{deg}°");
        // the nearest point lies on the wall x = D (scapula coordinates here)
        let p = frame.point_to_scapula(Vector3::from(c.point_glenoid_mm));
        assert!((p.x - d).abs() < 1e-6, "{deg}°: {p}");
        clearance.push(c.clearance_mm);
    }
    // Linear interpolation between 1° poses: near θ* the gap g(θ) has |g''| ≤ √(40² + 5²) = 40.3 mm/rad²
    // and |g'| = 40 cos θ − 5 sin θ ≥ 26.9 mm/rad, so the interpolated zero is off by at most
    // (Δθ²/8)|g''|/|g'| = (0.01745²/8)·40.3/26.9 rad = 0.0033°: the tolerance 0.005°.
    let found = first_contact(&angles, &clearance).expect("the neck reaches the wall");
    assert!((found - closed_form).abs() < 0.005, "first contact {found}° against {closed_form}°");
    assert!(closed_form > 40.0 && closed_form < 42.0, "{closed_form}");
}

#[test]
fn the_rim_clearance_is_the_distance_of_the_base_disc_to_the_rim_curve() {
    // The default glenoid at version 0: its rim is the circle of radius 15 mm (30 × 30 mm rim) at
    // z_rim = 30 − √(30² − 15²) in the glenoid frame. A 24 mm head of height 4 mm has its cut δ = 20 mm
    // from the centre and a base disc of radius ρ = √(24² − 20²) = 13.27 mm < 15. With the head's axis
    // pointing at the glenoid (along −normal) and the cut 3 mm above the rim's plane, the disc's edge and
    // the rim are coaxial circles 3 mm apart in height: distance √((15 − ρ)² + 3²).
    let frame = GlenoidFrame::new(0.0, 0.0).unwrap();
    let component = HumeralComponent::new(24.0, 4.0, 5.0, 10.0, &axis_up_cut(), Vector3::zeros()).unwrap();
    let rho = component.disc_radius_mm;
    assert!((rho - 176f64.sqrt()).abs() < 1e-12);
    let geometry = ImpingementGeometry::new(component, frame, (30.0, 30.0, 30.0), None).unwrap();
    let n = frame.normal();
    let turn = Rotation3::rotation_between(&Vector3::y(), &-n).unwrap();
    let z_rim = 30.0 - (900.0f64 - 225.0).sqrt();
    // the cut at z_rim + 3, the head centre 20 mm farther out along the normal; the collar lies on the
    // cut's far side from the glenoid
    let centre = frame.point_to_scapula(Vector3::new(0.0, 0.0, z_rim + 3.0 + 20.0));
    let c = geometry.rim_clearance(centre, &turn);
    let expected = ((15.0 - rho).powi(2) + 9.0).sqrt();
    // the rim is a closed polyline of 360 chords with its vertices on the circle; a chord's middle lies
    // 15 (1 − cos 0.5°) = 5.7e-4 mm inside it, nearer the disc's edge by at most that: tolerance 1e-3 mm
    assert!((c.clearance_mm - expected).abs() < 1e-3, "parry {} mm, closed form {expected} mm", c.clearance_mm);
    assert_eq!(c.part, Part::BaseDisc);
    let [x, y, z] = c.point_glenoid_mm;
    assert!(((x * x + y * y).sqrt() - 15.0).abs() < 1e-3 && (z - z_rim).abs() < 1e-9, "a point of the rim: {:?}", c.point_glenoid_mm);
}

#[test]
fn a_path_through_a_bone_is_flagged_and_one_beside_it_is_not() {
    let frame = GlenoidFrame::new(0.0, 0.0).unwrap();
    let geometry = ImpingementGeometry::new(HumeralComponent::new(24.0, 19.0, 5.0, 10.0, &axis_up_cut(), Vector3::zeros()).unwrap(), frame, (30.0, 30.0, 30.0), Some((&wall(50.0, 20.0), "wall"))).unwrap();
    let through = [Vector3::new(40.0, 0.0, 0.0), Vector3::new(60.0, 5.0, 0.0)];
    let beside = [Vector3::new(40.0, 30.0, 0.0), Vector3::new(60.0, 30.0, 0.0)];
    let ending_on_it = [Vector3::new(40.0, 0.0, 0.0), Vector3::new(50.0 - 0.5, 0.0, 0.0)];
    assert!(geometry.crosses_scapula(&through));
    assert!(!geometry.crosses_scapula(&beside));
    assert!(!geometry.crosses_scapula(&ending_on_it), "a hit within 1 mm of a segment's end is its attachment");
}

#[test]
fn the_bundled_scapula_lies_behind_the_glenoid_where_the_model_puts_it() {
    // The thoracoscapular model's scapula, mapped as its muscle points are: the seated head centre lies
    // outside the bone and the glenoid implant's back (4 mm behind its articular centre) near its
    // glenoid fossa: the bone's nearest point to the articular centre is within a few mm of it.
    let text = std::fs::read_to_string(common::repo_path("data/bones/scapula.vtp")).unwrap();
    let s = TriangleSurface::from_vtp_str(&text, "scapula.vtp", 1000.0).unwrap();
    assert_eq!((s.vertices_mm.len(), s.triangles.len()), (770, 1550));
    let mapped: Vec<Vector3<f64>> =
        s.vertices_mm.iter().map(|&v| glenosim::geometry::frames::scapula_mesh_vertex_from_tsm(Vector3::from(v) / 1000.0)).collect();
    let frame = GlenoidFrame::new(0.0, 0.0).unwrap();
    let nearest = mapped.iter().map(|p| (p - frame.origin_mm).norm()).fold(f64::INFINITY, f64::min);
    assert!(nearest < 10.0, "the bone's nearest vertex to the articular centre is {nearest} mm away");
    // and the fossa lies behind the articular surface (negative z in the glenoid frame)
    let fossa: Vec<Vector3<f64>> = mapped.iter().map(|p| frame.point_to_glenoid(*p)).filter(|g| g.x.abs() < 8.0 && g.y.abs() < 12.0).collect();
    assert!(!fossa.is_empty() && fossa.iter().all(|g| g.z < 2.0), "{fossa:?}");
}

#[test]
fn bad_bone_files_are_refused_with_the_file_named_and_nothing_written() {
    let dir = common::scratch("impingement", "bad-bone");
    for (name, bone, expected) in [
        ("absent", None, vec!["impingement.scapula", "missing.vtp", "does not exist"]),
        ("garbled", Some("<VTKFile type=\"PolyData\"><PolyData><Piece><Points><DataArray format=\"ascii\">0 0 x</DataArray></Points></Piece></PolyData></VTKFile>"), vec!["impingement.scapula", "bone.vtp", "\"x\" is not a number"]),
    ] {
        let bone_file = match bone {
            Some(text) => {
                std::fs::write(dir.join("bone.vtp"), text).unwrap();
                "bone.vtp"
            }
            None => "missing.vtp",
        };
        let scenario = dir.join(format!("{name}.toml"));
        std::fs::write(&scenario, format!("[kinematics]\nelevation_deg = {{ from = 0.0, to = 10.0, step = 5.0 }}\n[impingement]\nscapula = \"{bone_file}\"\n")).unwrap();
        let out = dir.join(format!("out-{name}"));
        let o = common::glenosim_command().arg("run").arg(&scenario).arg("--out").arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists(), "{name}: nothing is written");
        for e in expected {
            assert!(stderr.contains(e), "{name}: stderr lacks `{e}`: {stderr}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The three-pose stress sweep on a coarse mesh that the end-to-end tests run.
const SHORT_SWEEP: &str =
    "[mesh]\ncontact_size_mm = 0.6\n[kinematics]\nelevation_deg = { from = 0.0, to = 120.0, step = 60.0 }\n[sharing]\nmethods = [\"stress\"]\n";

/// Runs `SHORT_SWEEP` followed by `extra` as `DIR/NAME.toml` into `DIR/out-NAME` (it must succeed)
/// and returns the output directory and `results.csv`'s header and rows.
fn run_short_sweep(dir: &std::path::Path, name: &str, extra: &str) -> (std::path::PathBuf, Vec<String>, Vec<Vec<String>>) {
    let scenario = dir.join(format!("{name}.toml"));
    std::fs::write(&scenario, format!("{SHORT_SWEEP}{extra}")).unwrap();
    let out = dir.join(format!("out-{name}"));
    let o = common::glenosim_command().arg("run").arg(&scenario).arg("--out").arg(&out).arg("--quiet").output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (out, header, rows)
}

#[test]
fn a_study_with_impingement_writes_its_columns_summary_and_figure_and_one_without_does_not() {
    // Coarse mesh, three poses, the stress method: the files a user reads. The clearance columns
    // hold the smaller of the two surfaces' clearances, and the summary's smallest clearance is the
    // smallest of the table's.
    let dir = common::scratch("impingement", "e2e");
    for (name, extra) in [("with", "[impingement]\n"), ("without", "")] {
        let (out, header, rows) = run_short_sweep(&dir, name, extra);
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        if name == "without" {
            assert!(!header.iter().any(|h| h == "clearance_mm") && summary.get("impingement").is_none());
            assert!(!out.join("figures/clearance.png").exists());
            continue;
        }
        let col = |k: &str| header.iter().position(|h| *h == k).unwrap_or_else(|| panic!("no column {k}"));
        assert_eq!(rows.len(), 3);
        let mut smallest_rim = f64::INFINITY;
        for r in &rows {
            let (c, rim, scap): (f64, f64, f64) =
                (r[col("clearance_mm")].parse().unwrap(), r[col("clearance_rim_mm")].parse().unwrap(), r[col("clearance_scapula_mm")].parse().unwrap());
            assert_eq!(c, rim.min(scap));
            assert_eq!(r[col("clearance_surface")], if rim <= scap { "glenoid_rim" } else { "scapula" });
            // the default component keeps clear of both over this sweep (README's measurement: ≥ 0.24 mm)
            assert!(c > 0.0 && c < 20.0, "{c}");
            smallest_rim = smallest_rim.min(rim);
        }
        let stress = &summary["impingement"]["methods"]["stress"];
        assert_eq!(stress["poses_checked"], 3);
        assert!((stress["glenoid_rim"]["smallest_clearance_mm"].as_f64().unwrap() - smallest_rim).abs() < 1e-6);
        assert!(stress["glenoid_rim"]["first_contact"].is_null());
        assert!(out.join("figures/clearance.png").exists() && out.join("figures/clearance.svg").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn impingement_keys_are_checked_by_name() {
    use glenosim::scenario::LoadedScenario;
    let p = std::path::Path::new("s.toml");
    let ok = LoadedScenario::from_str("[impingement]\n", p).unwrap();
    let spec = ok.scenario.impingement.as_ref().unwrap();
    assert_eq!((spec.head_height_mm, spec.neck_radius_mm, spec.neck_length_mm, spec.scapula.as_str()), (19.0, 12.0, 20.0, "bundled"));
    assert!(ok.resolved_toml().contains("[impingement]") && ok.resolved_toml().contains("head_height_mm = 19.0"), "glenosim check prints the defaults");
    for (text, key) in [
        ("[impingement]\nneck_radius_mm = -1.0\n", "impingement.neck_radius_mm"),
        ("[impingement]\nhead_height_mm = 0.0\n", "impingement.head_height_mm"),
        ("[impingement]\nscapula = \"nowhere.vtp\"\n", "impingement.scapula"),
        ("[impingement]\nneck_width_mm = 3.0\n", "neck_width_mm"),
        ("[impingement]\n[load]\nhead_force_n = [0.0, 0.0, -500.0]\n", "impingement"),
    ] {
        let e = LoadedScenario::from_str(text, p).unwrap_err().to_string();
        assert!(e.contains(key), "{text}: {e}");
    }
}

#[test]
fn a_user_stl_scapula_gives_the_bundled_surface_s_clearances_and_a_garbled_one_is_refused() {
    // The bundled scapula mapped into the glenosim scapula frame (mm) and written as a binary STL:
    // the same surface, so the same clearances, up to the STL's f32 coordinates (about 1e-5 mm at
    // 100 mm from the origin; 1e-4 mm allowed).
    let dir = common::scratch("impingement", "stl-bone");
    let text = std::fs::read_to_string(common::repo_path("data/bones/scapula.vtp")).unwrap();
    let bundled = TriangleSurface::from_vtp_str(&text, "scapula.vtp", 1000.0).unwrap();
    let in_glenosim = TriangleSurface {
        vertices_mm: bundled
            .vertices_mm
            .iter()
            .map(|&v| glenosim::geometry::frames::scapula_mesh_vertex_from_tsm(Vector3::from(v) / 1000.0).into())
            .collect(),
        triangles: bundled.triangles.clone(),
    };
    glenosim::input::stl::write_stl(&dir.join("scapula.stl"), &in_glenosim).unwrap();
    let clearances = |name: &str, impingement: &str| -> Vec<f64> {
        let (_, header, rows) = run_short_sweep(&dir, name, impingement);
        let col = header.iter().position(|h| h == "clearance_scapula_mm").unwrap();
        rows.iter().map(|r| r[col].parse().unwrap()).collect()
    };
    let from_bundled = clearances("bundled", "[impingement]\n");
    let from_stl = clearances("stl", "[impingement]\nscapula = \"scapula.stl\"\nscapula_frame = \"glenosim\"\n");
    assert_eq!(from_bundled.len(), 3);
    for (a, b) in from_bundled.iter().zip(&from_stl) {
        assert!((a - b).abs() < 1e-4, "bundled {a} mm, STL {b} mm");
    }
    std::fs::write(dir.join("garbled.stl"), "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 oops\n").unwrap();
    let scenario = dir.join("garbled.toml");
    std::fs::write(&scenario, format!("{SHORT_SWEEP}[impingement]\nscapula = \"garbled.stl\"\n")).unwrap();
    let out = dir.join("out-garbled");
    let o = common::glenosim_command().arg("run").arg(&scenario).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("impingement.scapula") && stderr.contains("garbled.stl") && !stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn impingement_is_refused_with_a_head_that_is_not_a_sphere() {
    // The component's base disc is where the head sphere meets the cut: defined for a sphere only.
    use glenosim::scenario::LoadedScenario;
    let text = "[implant]\nhead_radius_mm = 24.0\n[impingement]\n";
    assert!(LoadedScenario::from_str(text, std::path::Path::new("s.toml")).is_ok());
    let text = "[implant]\nhead_semi_axes_mm = [24.0, 26.0, 24.0]\n[impingement]\n";
    let e = LoadedScenario::from_str(text, std::path::Path::new("s.toml")).unwrap_err().to_string();
    assert!(e.contains("impingement") && e.contains("spherical head"), "{e}");
}
