//! What a finished study reports, as plain records: the per-method summary of an abduction
//! study ([`MethodSummary`], in `summary.json` and in each variant's `variant.json`) and the
//! records of a parametric study ([`VariantRecord`], [`StudyManifest`] in `study.json`).
//! Computed here from the study's results; `output` writes and reads them as files and
//! `parametric` fills them while it runs, so neither needs the other for its data.

use serde::{Deserialize, Deserializer, Serialize};

use super::abduction::{AbductionResult, PoseResult, PoseStatus};
use super::profile::{StudyProfile, SweepProfile};

/// A summary number that may be missing (no converged pose): written as `null`, read back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan_pair_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let pair = Option::<[Option<f64>; 2]>::deserialize(d)?.unwrap_or([None, None]);
    Ok([pair[0].unwrap_or(f64::NAN), pair[1].unwrap_or(f64::NAN)])
}

/// Per method of an abduction study: how its poses ended and the quantities a study compares.
/// A number without a converged pose to take it from is NaN (`null` in JSON, read back as NaN).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MethodSummary {
    pub method: String,
    pub poses: usize,
    pub converged: usize,
    pub not_converged: usize,
    pub infeasible: usize,
    pub failed: usize,
    /// Poses stopped by the rim check (no equilibrium near, no Newton iteration).
    #[serde(default)]
    pub beyond_rim: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_n: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_bw: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_joint_force_elevation_deg: f64,
    /// A motion: the time of the peak joint force, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_joint_force_time_s: Option<f64>,
    /// [min, max] over converged poses, glenoid frame, mm.
    #[serde(deserialize_with = "nan_pair_if_null")]
    pub translation_ap_range_mm: [f64; 2],
    #[serde(deserialize_with = "nan_pair_if_null")]
    pub translation_si_range_mm: [f64; 2],
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_pressure_mpa: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_pressure_elevation_deg: f64,
    /// The converged pose nearest 90° elevation.
    pub at_90_deg: Option<ContactAt>,
    /// Units driven by EMG in this method (empty for "stress").
    #[serde(default)]
    pub emg_driven: Vec<String>,
    /// Converged poses where the stability limit sets the forces (a hard row active, or the soft penalty
    /// moving them by more than 1 %): their translation is held by the limit, not predicted.
    #[serde(default)]
    pub stability_active: usize,
    /// Elevations (degrees) of those poses.
    #[serde(default)]
    pub stability_active_elevations_deg: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ContactAt {
    pub elevation_deg: f64,
    pub joint_force_n: f64,
    pub contact_area_mm2: f64,
    pub peak_pressure_mpa: f64,
    pub head_translation_mm: [f64; 3],
}

/// The per-method summaries of an abduction study.
pub fn method_summaries(result: &AbductionResult) -> Vec<MethodSummary> {
    result
        .methods
        .iter()
        .map(|&method| {
            let all: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method).collect();
            let ok: Vec<&&PoseResult> = all.iter().filter(|p| p.status == PoseStatus::Converged).collect();
            let count = |s: PoseStatus| all.iter().filter(|p| p.status == s).count();
            let argmax = |f: &dyn Fn(&PoseResult) -> f64| {
                ok.iter().map(|p| (f(p), p.elevation_deg)).fold((f64::NAN, f64::NAN), |a, b| if a.0.is_nan() || b.0 > a.0 { b } else { a })
            };
            let range = |k: usize| {
                ok.iter().map(|p| p.head_translation_mm[k]).fold([f64::INFINITY, f64::NEG_INFINITY], |r, v| [r[0].min(v), r[1].max(v)])
            };
            let (peak_force, peak_force_at) = argmax(&|p| p.joint_force_n);
            let (peak_pressure, peak_pressure_at) = argmax(&|p| p.peak_pressure_mpa);
            let at_90 = ok
                .iter()
                .min_by(|a, b| (a.elevation_deg - 90.0).abs().total_cmp(&(b.elevation_deg - 90.0).abs()))
                .map(|p| ContactAt {
                    elevation_deg: p.elevation_deg,
                    joint_force_n: p.joint_force_n,
                    contact_area_mm2: p.contact_area_mm2,
                    peak_pressure_mpa: p.peak_pressure_mpa,
                    head_translation_mm: p.head_translation_mm,
                });
            let emg_driven = all
                .iter()
                .find(|p| !p.muscles.is_empty())
                .map(|p| p.muscles.iter().filter(|m| m.emg_driven).map(|m| m.name.clone()).collect())
                .unwrap_or_default();
            MethodSummary {
                method: method.to_string(),
                poses: all.len(),
                converged: count(PoseStatus::Converged),
                not_converged: count(PoseStatus::NotConverged),
                infeasible: count(PoseStatus::Infeasible),
                failed: count(PoseStatus::Failed),
                beyond_rim: count(PoseStatus::BeyondRim),
                peak_joint_force_n: peak_force,
                peak_joint_force_bw: peak_force / result.body_weight_n,
                peak_joint_force_elevation_deg: peak_force_at,
                peak_joint_force_time_s: ok.iter().find(|p| p.joint_force_n == peak_force).and_then(|p| p.time_s),
                translation_ap_range_mm: range(0),
                translation_si_range_mm: range(1),
                peak_pressure_mpa: peak_pressure,
                peak_pressure_elevation_deg: peak_pressure_at,
                at_90_deg: at_90,
                emg_driven,
                stability_active: ok.iter().filter(|p| p.stability_active).count(),
                stability_active_elevations_deg: ok.iter().filter(|p| p.stability_active).map(|p| p.elevation_deg).collect(),
            }
        })
        .collect()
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
    pub methods: Vec<MethodSummary>,
    /// Wall time of the variant, s (a timing field: differs between runs).
    pub wall_s: f64,
    /// Where the variant's time went (absent for a failed variant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<SweepProfile>,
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
    /// The variants' profiles summed (written with `study.json` from `variants`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<StudyProfile>,
}

impl MethodSummary {
    /// Contact area at the converged pose nearest 90° elevation, mm² (NaN without one).
    pub fn contact_area_90_mm2(&self) -> f64 {
        self.at_90_deg.as_ref().map_or(f64::NAN, |a| a.contact_area_mm2)
    }

    /// Elevation of that pose, degrees (NaN without one).
    pub fn elevation_90_deg(&self) -> f64 {
        self.at_90_deg.as_ref().map_or(f64::NAN, |a| a.elevation_deg)
    }
}

impl StudyManifest {
    /// How many of the variants held here ended with `status`.
    pub fn count(&self, status: VariantStatus) -> usize {
        self.variants.iter().filter(|v| v.status == status).count()
    }

    /// The profiles of the variants held here, summed.
    pub fn study_profile(&self) -> StudyProfile {
        StudyProfile::new(self.variants.iter().filter_map(|v| v.profile.as_ref().map(|p| (format!("{} ({})", v.id, v.label), p))))
    }
}

