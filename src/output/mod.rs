//! Result files: tables and JSON (written here), ParaView files (`vtu`: the VTK XML writers;
//! `paraview`: the per-pose series of an abduction study), figures (`figures`) and the HTML
//! report (`report`). Every file is written whole or not at all: to a temporary name in the
//! same directory, then renamed.

use std::path::Path;

pub use crate::file_write::write_atomic;
use crate::scenario::OutputSpec;
use crate::impingement::{first_contact, SurfaceClearance};
use crate::study::abduction::{AbductionResult, PoseImpingement, PoseResult};
use crate::study::records::method_summaries;
use crate::study::{ContactStudyResult, PreparedImplant};

pub mod compliance_cache;
pub mod escape;
pub mod figures;
pub mod motion;
pub mod paraview;
pub mod report;
pub mod study;
pub mod study_figures;
pub mod study_sweeps;
pub mod vtu;

/// Writes `summary.json` and (if asked) `pressure.vtu` of a contact study into `dir`.
pub fn write_contact_study(dir: &Path, result: &ContactStudyResult, with_vtu: bool) -> std::io::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let json = serde_json::to_string_pretty(&result.summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    written.push("summary.json".to_string());
    if with_vtu {
        let displacement: Vec<f64> = result.displacement_mm.iter().flatten().copied().collect();
        vtu::write_vtu(
            &dir.join("pressure.vtu"),
            &result.mesh.nodes_mm,
            &result.mesh.tets,
            &[
                vtu::PointField { name: "pressure_mpa", components: 1, values: &result.pressure_mpa },
                vtu::PointField { name: "displacement_mm", components: 3, values: &displacement },
            ],
        )?;
        written.push("pressure.vtu".to_string());
    }
    Ok(written)
}

/// `results.csv`: one row per pose and method.
pub fn results_csv(result: &AbductionResult) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = [
        "method", "elevation_deg", "status", "iterations", "joint_force_n", "joint_force_bw", "head_ap_mm", "head_si_mm",
        "head_normal_mm", "contact_area_mm2", "peak_pressure_mpa", "stability_active", "joint_force_angle_deg",
        "allowed_angle_deg",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let motion = result.motion.is_some();
    if motion {
        header.insert(1, "time_s".into());
    }
    header.extend(result.unit_names.iter().map(|n| format!("force_{n}_n")));
    let impingement = result.poses.iter().any(|p| p.impingement.is_some());
    if impingement {
        header.extend(IMPINGEMENT_COLUMNS.iter().map(|s| s.to_string()));
    }
    w.write_record(&header)?;
    for p in &result.poses {
        let mut row = vec![
            p.method.to_string(),
            format!("{}", p.elevation_deg),
            serde_json::to_value(p.status).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default(),
            p.record.iterations.to_string(),
            format!("{:.6}", p.joint_force_n),
            format!("{:.6}", p.joint_force_bw),
            format!("{:.6}", p.head_translation_mm[0]),
            format!("{:.6}", p.head_translation_mm[1]),
            format!("{:.6}", p.head_translation_mm[2]),
            format!("{:.6}", p.contact_area_mm2),
            format!("{:.6}", p.peak_pressure_mpa),
            p.stability_active.to_string(),
            format!("{:.6}", p.joint_force_angle_deg),
            format!("{:.6}", p.allowed_angle_deg),
        ];
        if motion {
            row.insert(1, p.time_s.map_or_else(String::new, |t| format!("{t}")));
        }
        for name in &result.unit_names {
            let f = p.muscles.iter().find(|m| &m.name == name).map(|m| m.force_n).unwrap_or(f64::NAN);
            row.push(format!("{f:.6}"));
        }
        if impingement {
            row.extend(impingement_cells(p.impingement.as_ref()));
        }
        w.write_record(&row)?;
    }
    w.into_inner().map_err(|e| csv::Error::from(std::io::Error::other(e.to_string())))
}

/// The columns `results.csv` gains with `[impingement]` (README, "Impingement and clearance").
pub const IMPINGEMENT_COLUMNS: [&str; 9] = [
    "clearance_mm",
    "clearance_surface",
    "clearance_part",
    "clearance_point_x_mm",
    "clearance_point_y_mm",
    "clearance_point_z_mm",
    "clearance_rim_mm",
    "clearance_scapula_mm",
    "units_through_scapula",
];

/// The cells of [`IMPINGEMENT_COLUMNS`] at a pose; empty where the pose has no checks (not converged).
fn impingement_cells(imp: Option<&PoseImpingement>) -> Vec<String> {
    let Some(imp) = imp else { return vec![String::new(); IMPINGEMENT_COLUMNS.len()] };
    let (surface, nearest) = imp.nearest();
    let [x, y, z] = nearest.point_glenoid_mm;
    vec![
        format!("{:.6}", nearest.clearance_mm),
        surface.to_string(),
        nearest.part.name().to_string(),
        format!("{x:.6}"),
        format!("{y:.6}"),
        format!("{z:.6}"),
        format!("{:.6}", imp.rim.clearance_mm),
        imp.scapula.map_or_else(String::new, |s| format!("{:.6}", s.clearance_mm)),
        imp.units_through_scapula.join(";"),
    ]
}

/// Per method, what `[impingement]` found over the poses (`summary.json` → `impingement`): the
/// smallest clearance to each surface and where, the first elevation of contact (clearance reaching 0,
/// interpolated between poses), and how many poses each unit's path crosses the scapula.
pub fn impingement_summary(result: &AbductionResult) -> Option<serde_json::Value> {
    if !result.poses.iter().any(|p| p.impingement.is_some()) {
        return None;
    }
    let mut methods = serde_json::Map::new();
    for &method in &result.methods {
        let poses: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method && p.impingement.is_some()).collect();
        let x: Vec<f64> = poses.iter().map(|p| p.time_s.unwrap_or(p.elevation_deg)).collect();
        let surface = |pick: &dyn Fn(&PoseImpingement) -> Option<SurfaceClearance>| {
            let values: Vec<f64> = poses.iter().map(|p| p.impingement.as_ref().and_then(pick).map_or(f64::NAN, |s| s.clearance_mm)).collect();
            let smallest = poses
                .iter()
                .zip(&x)
                .filter_map(|(p, &x)| p.impingement.as_ref().and_then(pick).map(|s| (x, s)))
                .min_by(|a, b| a.1.clearance_mm.total_cmp(&b.1.clearance_mm));
            (!values.iter().all(|v| v.is_nan())).then(|| {
                serde_json::json!({
                    "first_contact": first_contact(&x, &values),
                    "smallest_clearance_mm": smallest.map(|s| s.1.clearance_mm),
                    "smallest_at": smallest.map(|s| s.0),
                    "smallest_part": smallest.map(|s| s.1.part.name()),
                    "smallest_point_glenoid_mm": smallest.map(|s| s.1.point_glenoid_mm),
                })
            })
        };
        let mut through = serde_json::Map::new();
        for name in &result.unit_names {
            let n = poses.iter().filter(|p| p.impingement.as_ref().is_some_and(|i| i.units_through_scapula.contains(name))).count();
            if n > 0 {
                through.insert(name.clone(), n.into());
            }
        }
        methods.insert(
            method.to_string(),
            serde_json::json!({
                "poses_checked": poses.len(),
                "glenoid_rim": surface(&|i| Some(i.rim)),
                "scapula": surface(&|i| i.scapula),
                "units_through_scapula_poses": through,
            }),
        );
    }
    Some(serde_json::json!({
        "about": "clearance (mm) of the humeral component (base disc, neck) to each surface: distance apart, minus the penetration depth when overlapping; first_contact: the first elevation (or time) at which it reaches 0, interpolated between poses (null: never); points in the glenoid frame",
        "methods": methods,
    }))
}

/// Writes `results.csv`, `poses.json` and `summary.json` of an abduction study into `dir`.
pub fn write_abduction_study(dir: &Path, scenario: &str, result: &AbductionResult) -> std::io::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let csv = results_csv(result).map_err(std::io::Error::other)?;
    let poses = serde_json::json!({
        "frame": "scapula (x anterior, y superior, z lateral); head translation and centre of pressure in the glenoid frame",
        "units": "mm, N, MPa, degrees",
        "equilibrium": "for each pose: sum of muscles[].force_vector_n + contact_force_n + external_loads[].force_n = 0; moments about head_centre_mm of muscles (at application_point_mm) and external loads (at point_mm) + external_couple_nmm = 0; contact_force_n acts at head_centre_mm; in a motion external_loads hold each arm segment's weight and d'Alembert force m(g - a) at its centre of mass and external_couple_nmm the segments' inertial couples -(I alpha + omega x I omega)",
        "poses": result.poses,
    });
    let mut summary = serde_json::json!({
        "study": if result.motion.is_some() { "motion" } else { "abduction" },
        "scenario": scenario,
        "motion": result.motion.as_ref().map(|m| serde_json::json!({
            "frames": m.times_s.len(),
            "time_range_s": [m.times_s.first(), m.times_s.last()],
            "phases": m.phases.iter().map(|p| serde_json::json!({"name": p.name, "start_s": p.start_s, "end_s": p.end_s})).collect::<Vec<_>>(),
            "body_mass_kg": m.body_mass_kg,
            "body_mass_source": m.body_mass_source,
        })),
        "all_converged": result.all_converged(),
        "body_weight_n": result.body_weight_n,
        "methods": method_summaries(result),
        "emg_driven_units": result.emg_units,
        "mesh": result.mesh,
        "solver": { "times_s": result.times, "sweep_s": result.sweep_s, "compliance_solves": result.compliance_solves, "total_s": result.total_s },
        "profile": result.profile,
    });
    if let Some(imp) = impingement_summary(result) {
        summary["impingement"] = imp;
    }
    let files = [
        ("results.csv", csv),
        ("poses.json", serde_json::to_vec_pretty(&poses).map_err(std::io::Error::other)?),
        ("summary.json", serde_json::to_vec_pretty(&summary).map_err(std::io::Error::other)?),
    ];
    for (name, bytes) in &files {
        write_atomic(&dir.join(name), bytes)?;
    }
    let mut written: Vec<String> = files.iter().map(|(n, _)| n.to_string()).collect();
    if let Some(m) = &result.motion {
        written.extend(motion::write_motion_tables(dir, result, m)?);
    }
    Ok(written)
}

/// Every result file of an abduction study into `dir`: `results.csv`, `poses.json` and
/// `summary.json`, then as `[output]` asks the figures (`figures/`), `report.html` and the
/// ParaView series (`paraview/`, with each pose's displacement field from the factorised
/// glenoid of `implant`). `scenario_name` names the scenario file, `scenario_toml` is its
/// resolved text (shown in the report). Returns what was written (directories summarised).
pub fn write_abduction_outputs(
    dir: &Path,
    scenario_name: &str,
    scenario_toml: &str,
    out: &OutputSpec,
    result: &AbductionResult,
    implant: &PreparedImplant,
) -> std::io::Result<Vec<String>> {
    let (mesh, surface, body) = (&implant.mesh, &implant.surface, &implant.body);
    let mut written = write_abduction_study(dir, scenario_name, result)?;
    // a sweep's maps by elevation, a motion's by time (the scenario's, or its peaks)
    let maps = match (&result.motion, &out.pressure_map_times_s) {
        (None, _) => figures::MapSelection::Elevations(out.pressure_map_angles_deg.clone()),
        (Some(_), Some(times)) => figures::MapSelection::Times(times.iter().map(|&t| (t, String::new())).collect()),
        (Some(_), None) => figures::MapSelection::Times(figures::default_map_times(result)),
    };
    let drawn = if out.figures {
        let f = figures::write_study_figures(&dir.join("figures"), result, surface, &maps)?;
        written.push(format!("figures/ ({} SVG + PNG)", f.len()));
        f
    } else if out.report {
        figures::render_study_figures(result, surface, &maps)?
    } else {
        Vec::new()
    };
    if out.report {
        written.push(report::write_report(dir, scenario_name, scenario_toml, result, &drawn)?);
    }
    if out.paraview {
        // u = K⁻¹ f for each pose's contact forces: one solve with the factorised glenoid.
        let displacement = |pose: &PoseResult| body.displacements_mm(&pose.glenoid_node_forces_n);
        let pvd = paraview::write_paraview_series(&dir.join("paraview"), result, mesh, surface, &displacement)?;
        written.push(format!("paraview/ ({})", pvd.join(", ")));
    }
    Ok(written)
}
