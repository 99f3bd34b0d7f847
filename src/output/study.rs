//! The result files of a parametric study (`[study]`), made from its variants' files on disk,
//! so that an unsharded run and `glenosim merge` of its shards write the same bytes:
//!
//! - `variants/<id>/`: each variant's abduction-study files, its resolved `scenario.toml` and
//!   `variant.json` (a [`VariantRecord`]: values, status, per-method summary);
//! - `study.csv`: one row per variant, method and pose: the variant, its varied values, then
//!   the columns of the variant's `results.csv` (a removed muscle's column is empty);
//! - `study_summary.csv`: one row per variant and method: peak joint force and its angle,
//!   SI and AP translation range, peak pressure and its angle, contact area at 90°;
//! - `study.json`: the manifest ([`StudyManifest`]: fingerprint, keys, every variant's record);
//! - `figures/summary_<key>.svg|png`: each summary quantity against each varied key
//!   (`study_figures`); `figures/sweeps.svg|png`: every variant over the abduction
//!   (`study_sweeps`); and `report.html` with the summary table and those figures.

use std::collections::HashMap;
use std::io;
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use super::write_atomic;

/// A summary number that may be missing (no converged pose): written as `null`, read back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan_pair_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let pair = Option::<[Option<f64>; 2]>::deserialize(d)?.unwrap_or([None, None]);
    Ok([pair[0].unwrap_or(f64::NAN), pair[1].unwrap_or(f64::NAN)])
}

/// Per variant and method: the quantities a study compares.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MethodRow {
    pub method: String,
    pub poses: usize,
    pub converged: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_n: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_bw: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_elevation_deg: f64,
    /// [min, max] over converged poses, glenoid frame, mm.
    #[serde(deserialize_with = "nan_pair_if_null")]
    pub translation_si_range_mm: [f64; 2],
    #[serde(deserialize_with = "nan_pair_if_null")]
    pub translation_ap_range_mm: [f64; 2],
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_pressure_mpa: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_pressure_elevation_deg: f64,
    /// Contact area at the converged pose nearest 90° (mm²), and that pose's elevation.
    #[serde(deserialize_with = "nan_if_null")]
    pub contact_area_90_mm2: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub elevation_90_deg: f64,
}

/// How a variant ended.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VariantStatus {
    /// Every pose converged.
    Done,
    /// The sweep finished but some poses have no converged solution (see its results).
    DoneWithUnconverged,
    /// The variant could not be run (message given); the other variants are unaffected.
    Failed,
}

/// One variant of a study: `variants/<id>/variant.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct VariantRecord {
    /// `v001`, …
    pub id: String,
    /// 0-based position in the study's product of values.
    pub index: usize,
    /// `glenoid_radius_mm = 27, remove = [supraspinatus]`.
    pub label: String,
    /// (dotted key, value) of every varied key, in the study's order.
    pub values: Vec<(String, toml::Value)>,
    pub status: VariantStatus,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Empty when the variant failed.
    pub methods: Vec<MethodRow>,
    /// Wall time of the variant, s (a timing field: differs between runs).
    pub wall_s: f64,
}

/// `study.json`: what a (sharded or whole) study run holds.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StudyManifest {
    /// The study file, as given on the command line.
    pub scenario: String,
    /// `scenario::study::fingerprint` of the whole plan: equal for every shard of one study.
    pub fingerprint: String,
    /// The varied keys, in order.
    pub keys: Vec<String>,
    /// Variants in the whole study.
    pub variants_total: usize,
    /// `[I, N]` for the I-th of N shards (1-based); absent for a whole study.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<[usize; 2]>,
    /// The study file's text (shown in the report) and its `[output]` switches for the
    /// study's figures and report: what `merge` needs to write the same files.
    pub scenario_text: String,
    pub figures: bool,
    pub report: bool,
    /// The records of the variants this run holds, by index.
    pub variants: Vec<VariantRecord>,
}

impl StudyManifest {
    /// How many of the variants held here ended with `status`.
    pub fn count(&self, status: VariantStatus) -> usize {
        self.variants.iter().filter(|v| v.status == status).count()
    }
}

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
                    m.contact_area_90_mm2,
                    m.elevation_90_deg,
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
    write_atomic(&dir.join("study.json"), &serde_json::to_vec_pretty(manifest).map_err(io::Error::other)?)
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
        let mut drawn = super::study_figures::render(manifest)?;
        drawn.extend(super::study_sweeps::render(manifest, &super::study_sweeps::sweep_rows(&study)?)?);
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
        let html = super::report::study_report_html(manifest, &manifest.scenario_text, &figs);
        write_atomic(&dir.join("report.html"), html.as_bytes())?;
        written.push("report.html".to_string());
    }
    Ok(written)
}

/// The summary rows of a finished abduction study, one per method.
pub fn method_rows(result: &crate::study::abduction::AbductionResult) -> Vec<MethodRow> {
    super::method_summaries(result)
        .into_iter()
        .map(|m| MethodRow {
            method: m.method,
            poses: m.poses,
            converged: m.converged,
            peak_joint_force_n: m.peak_joint_force_n,
            peak_joint_force_bw: m.peak_joint_force_bw,
            peak_joint_force_elevation_deg: m.peak_joint_force_elevation_deg,
            translation_si_range_mm: m.translation_si_range_mm,
            translation_ap_range_mm: m.translation_ap_range_mm,
            peak_pressure_mpa: m.peak_pressure_mpa,
            peak_pressure_elevation_deg: m.peak_pressure_elevation_deg,
            contact_area_90_mm2: m.at_90_deg.as_ref().map_or(f64::NAN, |a| a.contact_area_mm2),
            elevation_90_deg: m.at_90_deg.as_ref().map_or(f64::NAN, |a| a.elevation_deg),
        })
        .collect()
}
