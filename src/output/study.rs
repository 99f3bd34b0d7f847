//! The result files of a parametric study (`[study]`), made from its variants' files on disk,
//! so that an unsharded run and `glenosim merge` of its shards write the same bytes:
//!
//! - `variants/<id>/`: each variant's abduction-study files, its resolved `scenario.toml` and
//!   `variant.json` (a `study::records::VariantRecord`: values, status, per-method summary);
//! - `study.csv`: one row per variant, method and pose: the variant, its varied values, then
//!   the columns of the variant's `results.csv` (a removed muscle's column is empty);
//! - `study_summary.csv`: one row per variant and method: peak joint force and its angle,
//!   SI and AP translation range, peak pressure and its angle, contact area at 90°;
//! - `study.json`: the manifest (`study::records::StudyManifest`: fingerprint, keys, every variant's record);
//! - `figures/summary_<key>.svg|png`: each summary quantity against each varied key
//!   (`study_figures`); `figures/sweeps.svg|png`: every variant over the abduction
//!   (`study_sweeps`); and `report.html` with the summary table and those figures.

use std::collections::HashMap;
use std::io;
use std::path::Path;

use crate::file_write::write_atomic;
use crate::study::records::{StudyManifest, VariantRecord, VariantStatus};

/// `study.csv` from the variants' `results.csv` files under `dir/variants/`.
pub fn study_csv(dir: &Path, manifest: &StudyManifest) -> io::Result<Vec<u8>> {
    // Columns: variant, the varied keys, then the union of the results columns in order of
    // first appearance (variants without a muscle lack its force column).
    let mut tables: Vec<(&VariantRecord, Vec<String>, Vec<csv::StringRecord>)> = Vec::new();
    let mut columns: Vec<String> = Vec::new();
    for v in manifest.variants.iter().filter(|v| v.status != VariantStatus::Failed) {
        let path = dir.join("variants").join(&v.id).join("results.csv");
        let mut reader = csv::Reader::from_path(&path).map_err(|e| io::Error::other(format!("{}: {e}", path.display())))?;
        let header: Vec<String> = reader.headers().map_err(io::Error::other)?.iter().map(str::to_string).collect();
        for h in &header {
            if !columns.contains(h) {
                columns.push(h.clone());
            }
        }
        let rows = reader.records().collect::<Result<Vec<_>, _>>().map_err(|e| io::Error::other(format!("{}: {e}", path.display())))?;
        tables.push((v, header, rows));
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head = vec!["variant".to_string()];
    head.extend(manifest.keys.iter().cloned());
    head.extend(columns.iter().cloned());
    w.write_record(&head).map_err(io::Error::other)?;
    for (v, header, rows) in &tables {
        let position: HashMap<&str, usize> = header.iter().enumerate().map(|(i, h)| (h.as_str(), i)).collect();
        for row in rows {
            let mut out = vec![v.id.clone()];
            out.extend(v.values.iter().map(|(_, value)| crate::scenario::study::value_text(value)));
            out.extend(columns.iter().map(|c| position.get(c.as_str()).and_then(|&i| row.get(i)).unwrap_or("").to_string()));
            w.write_record(&out).map_err(io::Error::other)?;
        }
    }
    w.into_inner().map_err(|e| io::Error::other(e.to_string()))
}

fn number(v: f64) -> String {
    if v.is_finite() { format!("{v:.6}") } else { String::new() }
}

/// `study_summary.csv`: one row per variant and method (one row with the message for a
/// variant that failed).
pub fn summary_csv(manifest: &StudyManifest) -> io::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["variant".into()];
    head.extend(manifest.keys.iter().cloned());
    head.extend(
        [
            "method", "status", "poses", "converged", "peak_joint_force_n", "peak_joint_force_bw", "peak_joint_force_elevation_deg",
            "si_min_mm", "si_max_mm", "ap_min_mm", "ap_max_mm", "peak_pressure_mpa", "peak_pressure_elevation_deg",
            "contact_area_90_mm2", "elevation_90_deg", "message",
        ]
        .map(String::from),
    );
    w.write_record(&head).map_err(io::Error::other)?;
    for v in &manifest.variants {
        let mut lead = vec![v.id.clone()];
        lead.extend(v.values.iter().map(|(_, value)| crate::scenario::study::value_text(value)));
        let status = serde_json::to_value(v.status).ok().and_then(|s| s.as_str().map(str::to_string)).unwrap_or_default();
        if v.methods.is_empty() {
            let mut row = lead.clone();
            row.extend(["".into(), status.clone()]);
            row.extend(std::iter::repeat_n(String::new(), 13));
            row.push(v.message.clone().unwrap_or_default());
            w.write_record(&row).map_err(io::Error::other)?;
        }
        for m in &v.methods {
            let mut row = lead.clone();
            row.extend([m.method.clone(), status.clone(), m.poses.to_string(), m.converged.to_string()]);
            row.extend(
                [
                    m.peak_joint_force_n,
                    m.peak_joint_force_bw,
                    m.peak_joint_force_elevation_deg,
                    m.translation_si_range_mm[0],
                    m.translation_si_range_mm[1],
                    m.translation_ap_range_mm[0],
                    m.translation_ap_range_mm[1],
                    m.peak_pressure_mpa,
                    m.peak_pressure_elevation_deg,
                    m.contact_area_90_mm2(),
                    m.elevation_90_deg(),
                ]
                .map(number),
            );
            row.push(v.message.clone().unwrap_or_default());
            w.write_record(&row).map_err(io::Error::other)?;
        }
    }
    w.into_inner().map_err(|e| io::Error::other(e.to_string()))
}

/// Reads `variants/<id>/variant.json`.
pub fn read_variant_record(variant_dir: &Path) -> io::Result<VariantRecord> {
    let path = variant_dir.join("variant.json");
    let text = std::fs::read_to_string(&path)?;
    serde_json::from_str(&text).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display())))
}

/// Reads `study.json` of a study (or shard) directory.
pub fn read_manifest(dir: &Path) -> io::Result<StudyManifest> {
    let path = dir.join("study.json");
    let text = std::fs::read_to_string(&path).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display())))
}

/// Writes `study.json` only (a shard, or a study interrupted before its tables).
pub fn write_manifest(dir: &Path, manifest: &StudyManifest) -> io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let manifest = StudyManifest { profile: Some(manifest.study_profile()), ..manifest.clone() };
    write_atomic(&dir.join("study.json"), &serde_json::to_vec_pretty(&manifest).map_err(io::Error::other)?)
}

/// Writes the study files of a whole study into `dir` (its variants already under
/// `dir/variants/`): `study.csv`, `study_summary.csv`, `study.json`, and, as the manifest's
/// `[output]` switches ask, the summary figures and `report.html`. Returns the names written.
pub fn write_study_outputs(dir: &Path, manifest: &StudyManifest) -> io::Result<Vec<String>> {
    let (figures, report) = (manifest.figures, manifest.report);
    let mut written = Vec::new();
    let study = study_csv(dir, manifest)?;
    write_atomic(&dir.join("study.csv"), &study)?;
    written.push("study.csv".to_string());
    write_atomic(&dir.join("study_summary.csv"), &summary_csv(manifest)?)?;
    written.push("study_summary.csv".to_string());
    write_manifest(dir, manifest)?;
    written.push("study.json".to_string());
    let rendered = if figures || report {
        let mut drawn = crate::output::study_figures::render(manifest)?;
        drawn.extend(crate::output::study_sweeps::render(manifest, &crate::output::study_sweeps::sweep_rows(&study)?)?);
        drawn
    } else {
        Vec::new()
    };
    if figures {
        let fig_dir = dir.join("figures");
        std::fs::create_dir_all(&fig_dir)?;
        for f in &rendered {
            write_atomic(&fig_dir.join(format!("{}.svg", f.figure.stem)), f.figure.svg.as_bytes())?;
            write_atomic(&fig_dir.join(format!("{}.png", f.figure.stem)), &f.png)?;
        }
        written.push(format!("figures/ ({} SVG + PNG)", rendered.len()));
    }
    if report {
        let figs: Vec<_> = rendered.iter().map(|f| f.figure.clone()).collect();
        let html = crate::output::report::study_report_html(manifest, &manifest.scenario_text, &figs);
        write_atomic(&dir.join("report.html"), html.as_bytes())?;
        written.push("report.html".to_string());
    }
    Ok(written)
}
