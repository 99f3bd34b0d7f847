//! ParaView series of an abduction study, in `paraview/`: per force-sharing method, a `.pvd`
//! collection over arm elevation (`timestep` = elevation, degrees) of
//!
//! - `glenoid_<method>.pvd` → `<method>/glenoid_<k>.vtu`: the glenoid mesh with point data
//!   `pressure_mpa` (patch-averaged contact pressure, zero off the articular surface) and
//!   `displacement_mm` (the elastic displacement under that pose's contact forces);
//! - `muscles_<method>.pvd` → `<method>/muscles_<k>.vtp`: the muscle paths as polylines with
//!   cell data `force_n` and `force_fraction` (force over maximal force).
//!
//! Everything is in the scapula frame (mm), the frame of the muscle paths: the glenoid mesh
//! (glenoid frame) is placed with the study's `GlenoidFrame`, so paths and implant line up.
//! Displacements are not kept per pose by the study: the caller gives them per pose (in
//! glenoid axes; one solve with the factorised glenoid each), and they are turned into
//! scapula axes here. Only converged poses are written; each `.pvd` lists the poses left out in a comment. Every file
//! is written whole (temporary name, then rename).

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use nalgebra::Vector3;

use super::escape::escape_markup;
use crate::contact::ArticularSurface;
use crate::mesh::GlenoidMesh;
use crate::study::abduction::{AbductionResult, PoseResult, PoseStatus};

use super::vtu::{write_vtp_polylines, write_vtu, CellField, PointField};
use crate::file_write::write_atomic;

/// Writes the series of every method into `dir` (normally `<out>/paraview`, created if
/// needed). `displacement_mm` gives a converged pose's displacement of every mesh node in
/// glenoid axes (mm). Returns the names of the `.pvd` files written (relative to `dir`).
pub fn write_paraview_series(
    dir: &Path,
    result: &AbductionResult,
    mesh: &GlenoidMesh,
    surface: &ArticularSurface,
    displacement_mm: &dyn Fn(&PoseResult) -> Vec<[f64; 3]>,
) -> io::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let nodes_scapula: Vec<[f64; 3]> = mesh.nodes_mm.iter().map(|p| result.frame.point_to_scapula(Vector3::from(*p)).into()).collect();
    let mut written = Vec::new();
    for &method in &result.methods {
        let poses: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method).collect();
        let sub = dir.join(method);
        std::fs::create_dir_all(&sub)?;
        let mut glenoid = Vec::new();
        let mut muscles = Vec::new();
        let mut skipped = Vec::new();
        for (k, pose) in poses.iter().enumerate() {
            if pose.status != PoseStatus::Converged || pose.surface_pressure_mpa.len() != surface.len() {
                skipped.push(format!("{}° ({})", pose.elevation_deg, status_name(pose.status)));
                continue;
            }
            let mut pressure = vec![0.0; mesh.nodes_mm.len()];
            for (i, &node) in surface.mesh_nodes.iter().enumerate() {
                let p = pose.surface_pressure_mpa[i];
                pressure[node] = if p.is_finite() { p } else { 0.0 };
            }
            let displacement: Vec<f64> = displacement_mm(pose)
                .into_iter()
                .flat_map(|u| <[f64; 3]>::from(result.frame.glenoid_to_scapula * Vector3::from(u)))
                .collect();
            let name = format!("glenoid_{k:03}.vtu");
            write_vtu(
                &sub.join(&name),
                &nodes_scapula,
                &mesh.tets,
                &[
                    PointField { name: "pressure_mpa", components: 1, values: &pressure },
                    PointField { name: "displacement_mm", components: 3, values: &displacement },
                ],
            )?;
            glenoid.push((pose.elevation_deg, format!("{method}/{name}")));

            let drawn: Vec<_> = pose
                .muscles
                .iter()
                .filter(|m| m.path_points_mm.len() >= 2 && m.path_points_mm.iter().flatten().all(|c| c.is_finite()) && m.force_n.is_finite())
                .collect();
            let paths: Vec<&[[f64; 3]]> = drawn.iter().map(|m| m.path_points_mm.as_slice()).collect();
            let force: Vec<f64> = drawn.iter().map(|m| m.force_n).collect();
            let fraction: Vec<f64> =
                drawn.iter().map(|m| if m.max_force_n > 0.0 && m.max_force_n.is_finite() { m.force_n / m.max_force_n } else { 0.0 }).collect();
            let name = format!("muscles_{k:03}.vtp");
            write_vtp_polylines(
                &sub.join(&name),
                &paths,
                &[
                    CellField { name: "force_n", components: 1, values: &force },
                    CellField { name: "force_fraction", components: 1, values: &fraction },
                ],
            )?;
            muscles.push((pose.elevation_deg, format!("{method}/{name}")));
        }
        for (kind, entries) in [("glenoid", &glenoid), ("muscles", &muscles)] {
            let name = format!("{kind}_{method}.pvd");
            write_atomic(&dir.join(&name), pvd(entries, &skipped).as_bytes())?;
            written.push(name);
        }
    }
    Ok(written)
}

fn status_name(s: PoseStatus) -> &'static str {
    match s {
        PoseStatus::Converged => "converged",
        PoseStatus::NotConverged => "not converged",
        PoseStatus::Infeasible => "infeasible",
        PoseStatus::Failed => "failed",
        PoseStatus::BeyondRim => "beyond the rim",
    }
}

/// A VTK collection file: one `DataSet` per (timestep, file).
fn pvd(entries: &[(f64, String)], skipped: &[String]) -> String {
    let mut xml = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    xml.push_str("  <!-- timestep = arm elevation, degrees; scapula frame, mm -->\n");
    if !skipped.is_empty() {
        // "--" may not appear inside an XML comment.
        let _ = writeln!(xml, "  <!-- poses without a converged solution, left out: {} -->", skipped.join(", ").replace("--", "- -"));
    }
    xml.push_str("  <Collection>\n");
    for (t, file) in entries {
        let _ = writeln!(xml, "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>", escape_markup(file));
    }
    xml.push_str("  </Collection>\n</VTKFile>\n");
    xml
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::figures::test_data::{keep_or_remove, mesh_and_surface, python_xml_root, result, scratch_dir};

    #[test]
    fn series_are_written_per_method_with_converged_poses_only_in_the_scapula_frame() {
        let (mesh, surface) = mesh_and_surface();
        let r = result(&surface);
        let dir = scratch_dir("paraview");
        // A rigid shift of 1 µm along the glenoid's x axis stands in for the elastic field.
        let written = write_paraview_series(&dir, &r, &mesh, &surface, &|_| vec![[1e-3, 0.0, 0.0]; mesh.nodes_mm.len()]).unwrap();
        assert_eq!(written, ["glenoid_stress.pvd", "muscles_stress.pvd", "glenoid_emg.pvd", "muscles_emg.pvd"]);
        let pvd = std::fs::read_to_string(dir.join("glenoid_stress.pvd")).unwrap();
        // Six poses, 90° failed: five data sets, timesteps = elevations.
        assert_eq!(pvd.matches("<DataSet").count(), 5, "{pvd}");
        assert!(pvd.contains("timestep=\"120\"") && !pvd.contains("timestep=\"90\"") && pvd.contains("90° (failed)"), "{pvd}");
        let emg = std::fs::read_to_string(dir.join("muscles_emg.pvd")).unwrap();
        assert!(!emg.contains("timestep=\"60\"") && emg.contains("60° (not converged)"), "{emg}");
        for name in &written {
            if let Some(root) = python_xml_root(&dir.join(name)) {
                assert_eq!(root, "VTKFile");
            }
        }
        // Every data set exists and parses; the glenoid sits where the frame puts it.
        for line in pvd.lines().filter(|l| l.contains("<DataSet")) {
            let file = line.split("file=\"").nth(1).unwrap().split('"').next().unwrap();
            let path = dir.join(file);
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(text.contains("Name=\"pressure_mpa\"") && text.contains(&format!("NumberOfPoints=\"{}\"", mesh.nodes_mm.len())));
            assert!(text.contains("Name=\"displacement_mm\"") && text.contains("NumberOfComponents=\"3\""), "{}", path.display());
            if let Some(root) = python_xml_root(&path) {
                assert_eq!(root, "VTKFile");
            }
        }
        let vtu = std::fs::read_to_string(dir.join("stress/glenoid_000.vtu")).unwrap();
        let first_point: Vec<f64> = vtu.split("Name=\"Points\"").nth(1).unwrap().lines().nth(1).unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect();
        let expected = r.frame.point_to_scapula(Vector3::from(mesh.nodes_mm[0]));
        assert!((Vector3::new(first_point[0], first_point[1], first_point[2]) - expected).norm() < 1e-9);
        // The displacement, in scapula axes: the glenoid's x axis turned by the frame.
        let shift: Vec<f64> =
            vtu.split("Name=\"displacement_mm\"").nth(1).unwrap().lines().nth(1).unwrap().split_whitespace().take(3).map(|v| v.parse().unwrap()).collect();
        let expected_shift = r.frame.glenoid_to_scapula * Vector3::new(1e-3, 0.0, 0.0);
        assert!((Vector3::new(shift[0], shift[1], shift[2]) - expected_shift).norm() < 1e-12, "{shift:?}");
        let vtp = std::fs::read_to_string(dir.join("emg/muscles_000.vtp")).unwrap();
        assert!(vtp.contains("NumberOfLines=\"3\"") && vtp.contains("Name=\"force_n\""), "{vtp}");
        keep_or_remove(&dir);
    }
}
