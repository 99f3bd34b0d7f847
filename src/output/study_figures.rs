//! Figures of a parametric study, `figures/summary_<short key>.svg|png`: for each varied key,
//! the eight summary quantities of `study_summary.csv` (peak joint force in % body weight and
//! its elevation, SI and AP translation maximum and minimum, peak contact pressure, contact
//! area at ≈90°) against the key's values, one panel each (4 × 2), one line per combination
//! of the other keys' values and force-sharing method. The x axis is numeric when every
//! value of the key is a number, else categorical (the values as text, in the study's order).
//! Failed variants and missing (NaN) values are left out, lines broken there, and the caption
//! names them. Drawn with the line charts of `figures`.

use std::io;

use crate::scenario::study::{short_key, value_text};

use super::figures::{finite_range, line_width, Figure, Line, LineFigure, Panel, Plot, XAxis, COLOURS};
use crate::study::records::{MethodSummary, StudyManifest, VariantRecord, VariantStatus};

/// A figure drawn as SVG (in `figure`) and PNG bytes.
pub struct RenderedFigure {
    pub figure: Figure,
    pub png: Vec<u8>,
}

/// Draws the study's summary figures, one per varied key (nothing written).
pub fn render(manifest: &StudyManifest) -> io::Result<Vec<RenderedFigure>> {
    let left_out = LeftOut::of(manifest);
    manifest
        .keys
        .iter()
        .map(|key| {
            let (figure, plot) = summary_figure(manifest, key, &left_out);
            Ok(RenderedFigure { figure: Figure { svg: plot.svg().map_err(io::Error::other)?, ..figure }, png: plot.png().map_err(io::Error::other)? })
        })
        .collect()
}

/// A quantity drawn in a panel: its title, y axis label with units, whether its axis starts
/// at 0, and its value in a row of `T` (a method summary here, a pose in `study_sweeps`).
pub(super) struct Quantity<T> {
    pub(super) title: &'static str,
    pub(super) y_desc: &'static str,
    pub(super) from_zero: bool,
    /// Least span of the y axis: differences below it are not resolved by the solution
    /// (tolerances, mesh) and would otherwise fill the panel.
    pub(super) min_span: f64,
    pub(super) value: fn(&T) -> f64,
}

const QUANTITIES: [Quantity<MethodSummary>; 8] = [
    Quantity { title: "peak joint force", y_desc: "% body weight", from_zero: true, min_span: 1.0, value: |m| m.peak_joint_force_bw * 100.0 },
    Quantity { title: "elevation of the peak joint force", y_desc: "arm elevation (°)", from_zero: false, min_span: 4.0, value: |m| m.peak_joint_force_elevation_deg },
    Quantity { title: "SI translation, maximum", y_desc: "SI (mm, + superior)", from_zero: false, min_span: 0.1, value: |m| m.translation_si_range_mm[1] },
    Quantity { title: "SI translation, minimum", y_desc: "SI (mm, + superior)", from_zero: false, min_span: 0.1, value: |m| m.translation_si_range_mm[0] },
    Quantity { title: "AP translation, maximum", y_desc: "AP (mm, + anterior)", from_zero: false, min_span: 0.1, value: |m| m.translation_ap_range_mm[1] },
    Quantity { title: "AP translation, minimum", y_desc: "AP (mm, + anterior)", from_zero: false, min_span: 0.1, value: |m| m.translation_ap_range_mm[0] },
    Quantity { title: "peak contact pressure", y_desc: "pressure (MPa)", from_zero: true, min_span: 0.5, value: |m| m.peak_pressure_mpa },
    Quantity { title: "contact area at ≈90° elevation", y_desc: "contact area (mm²)", from_zero: true, min_span: 2.0, value: |m| m.contact_area_90_mm2() },
];

/// The smallest text of the figures (size 15 × 1.25) is about 15 px high.
const TEXT_SCALE: f64 = 1.25;

/// What the panels show, with units, for the caption.
const CAPTION_QUANTITIES: &str = "peak glenohumeral joint force (% body weight) and the arm elevation at which it occurs (°); the maximum and minimum head-centre translation, superior–inferior (mm, + superior) and anterior–posterior (mm, + anterior), glenoid frame; the peak contact pressure (MPa); and the contact area at the converged pose nearest 90° elevation (mm²), each over the converged poses of the variant";

/// The value `key` takes in variant `v`.
fn value_of<'a>(v: &'a VariantRecord, key: &str) -> Option<&'a toml::Value> {
    v.values.iter().find(|(k, _)| k == key).map(|(_, value)| value)
}

/// A tick label of a categorical axis: arrays without brackets, the empty one as "none".
fn category_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Array(a) if a.is_empty() => "none".into(),
        toml::Value::Array(a) => a.iter().map(value_text).collect::<Vec<_>>().join(", "),
        other => value_text(other),
    }
}

/// The axis label of a key: its last part in words with its unit suffix as units
/// (`implant.glenoid_radius_mm` → `glenoid radius (mm)`), or the last part as it is.
fn key_desc(key: &str) -> String {
    const UNITS: [(&str, &str); 6] = [("_mm", "mm"), ("_deg", "°"), ("_n", "N"), ("_mpa", "MPa"), ("_kg", "kg"), ("_s", "s")];
    let short = short_key(key);
    match UNITS.iter().find(|(suffix, _)| short.len() > suffix.len() && short.ends_with(suffix)) {
        Some((suffix, unit)) => format!("{} ({unit})", short[..short.len() - suffix.len()].replace('_', " ")),
        None => short.to_string(),
    }
}

/// The x axis of `key`: the values it takes in the variants (in order of first appearance),
/// the position of each on the axis, the axis (numeric if every value is a number), and for
/// a categorical axis whose labels are too long to fit, the numbering of its values.
fn key_axis(manifest: &StudyManifest, key: &str) -> (Vec<toml::Value>, Vec<f64>, XAxis, Option<String>) {
    let mut values: Vec<toml::Value> = Vec::new();
    for v in manifest.variants.iter().filter_map(|v| value_of(v, key)) {
        if !values.contains(v) {
            values.push(v.clone());
        }
    }
    let numbers: Option<Vec<f64>> = values
        .iter()
        .map(|v| match v {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(f) if f.is_finite() => Some(*f),
            _ => None,
        })
        .collect();
    let desc = key_desc(key);
    match numbers.filter(|n| !n.is_empty()) {
        Some(xs) => {
            let (lo, hi) = finite_range(xs.iter().copied()).unwrap_or((0.0, 1.0));
            let pad = if hi > lo { 0.06 * (hi - lo) } else { 0.1 * hi.abs().max(1.0) };
            (values, xs, XAxis { desc, range: (lo - pad, hi + pad), categories: None }, None)
        }
        None => {
            let k = values.len();
            let mut categories: Vec<String> = values.iter().map(category_text).collect();
            // Labels wider than their share of the panel's axis (about 280 px, 9 px a
            // character) would overlap: number the values and give the key in the header.
            let widest = categories.iter().map(|c| c.chars().count()).max().unwrap_or(0);
            if widest * 9 * k > 280 {
                let key_text: Vec<String> = categories.iter().enumerate().map(|(i, c)| format!("{} = {c}", i + 1)).collect();
                categories = (1..=k).map(|i| i.to_string()).collect();
                return (
                    values,
                    (0..k).map(|i| i as f64).collect(),
                    XAxis { desc: format!("{desc} (see above)"), range: (-0.5, k.max(1) as f64 - 0.5), categories: Some(categories) },
                    Some(format!("{}: {}", short_key(key), key_text.join(" · "))),
                );
            }
            (values, (0..k).map(|i| i as f64).collect(), XAxis { desc, range: (-0.5, k.max(1) as f64 - 0.5), categories: Some(categories) }, None)
        }
    }
}

/// One line of a summary figure: the other keys' values and a method.
struct Series<'a> {
    others: Vec<&'a (String, toml::Value)>,
    method: &'a str,
}

impl Series<'_> {
    /// `stress`, or `stress · remove = [supraspinatus]` when other keys vary.
    fn label(&self) -> String {
        let mut s = self.method.to_string();
        if !self.others.is_empty() {
            let values: Vec<String> = self.others.iter().map(|(k, v)| format!("{} = {}", short_key(k), value_text(v))).collect();
            s.push_str(" · ");
            s.push_str(&values.join(", "));
        }
        s
    }
}

/// The lines of the figure of `key`, in order of first appearance in the variants.
fn series_of<'a>(manifest: &'a StudyManifest, key: &str) -> Vec<Series<'a>> {
    let mut out: Vec<Series> = Vec::new();
    for v in manifest.variants.iter().filter(|v| v.status != VariantStatus::Failed) {
        let others: Vec<&(String, toml::Value)> = v.values.iter().filter(|(k, _)| k != key).collect();
        for m in &v.methods {
            if !out.iter().any(|s| s.method == m.method && s.others == others) {
                out.push(Series { others: others.clone(), method: &m.method });
            }
        }
    }
    out
}

/// The points (position of the key's value, quantity) of one series, in axis order, broken
/// where a variant failed, is not in this run or has no value.
fn segments(manifest: &StudyManifest, key: &str, axis: (&[toml::Value], &[f64]), series: &Series, q: &Quantity<MethodSummary>) -> Vec<Vec<(f64, f64)>> {
    let (values, positions) = axis;
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| positions[a].total_cmp(&positions[b]));
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for i in order {
        let y = manifest
            .variants
            .iter()
            .filter(|v| v.status != VariantStatus::Failed && value_of(v, key) == Some(&values[i]))
            .filter(|v| v.values.iter().filter(|(k, _)| k != key).eq(series.others.iter().copied()))
            .find_map(|v| v.methods.iter().find(|m| m.method == series.method))
            .map(|m| (q.value)(m))
            .filter(|y| y.is_finite());
        match y {
            Some(y) => out.last_mut().expect("never empty").push((positions[i], y)),
            None if !out.last().expect("never empty").is_empty() => out.push(Vec::new()),
            None => {}
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// What the figures leave out: failed variants, and missing values of the others.
struct LeftOut {
    /// (id, label) of each failed variant.
    failed: Vec<(String, String)>,
    /// (variant id, method, titles of the quantities without a value).
    missing: Vec<(String, String, Vec<&'static str>)>,
    /// Ids of the variants with poses without a converged solution.
    unconverged: Vec<String>,
    /// "This shard holds …" for a shard.
    shard: Option<String>,
}

impl LeftOut {
    fn of(manifest: &StudyManifest) -> LeftOut {
        let failed = manifest.variants.iter().filter(|v| v.status == VariantStatus::Failed).map(|v| (v.id.clone(), v.label.clone())).collect();
        let mut missing = Vec::new();
        for v in manifest.variants.iter().filter(|v| v.status != VariantStatus::Failed) {
            for m in &v.methods {
                let names: Vec<&'static str> = QUANTITIES.iter().filter(|q| !(q.value)(m).is_finite()).map(|q| q.title).collect();
                if !names.is_empty() {
                    missing.push((v.id.clone(), m.method.clone(), names));
                }
            }
        }
        let unconverged = manifest.variants.iter().filter(|v| v.status == VariantStatus::DoneWithUnconverged).map(|v| v.id.clone()).collect();
        let shard = manifest
            .shard
            .map(|[i, n]| format!("Shard {i} of {n}: {} of the study's {} variants are drawn.", manifest.variants.len(), manifest.variants_total));
        LeftOut { failed, missing, unconverged, shard }
    }

    /// One short line for the figure's header.
    fn note(&self) -> String {
        let mut parts = Vec::new();
        if !self.failed.is_empty() {
            parts.push(format!("failed {}", first_of(self.failed.iter().map(|f| f.0.clone()), 8)));
        }
        if !self.missing.is_empty() {
            parts.push(format!("missing values of {}", first_of(self.missing.iter().map(|(id, m, _)| format!("{id} {m}")), 4)));
        }
        if parts.is_empty() { "Every variant and value is drawn.".into() } else { format!("Left out (lines broken there): {}.", parts.join("; ")) }
    }

    /// The sentences of the caption saying what is left out.
    fn caption(&self) -> String {
        let mut s = String::new();
        if self.failed.is_empty() {
            s.push_str("No variant failed. ");
        } else {
            let failed = self.failed.iter().map(|(id, label)| format!("{id} ({label})"));
            s.push_str(&format!("Failed variants are left out (lines broken there): {}. ", first_of(failed, 12)));
        }
        if !self.missing.is_empty() {
            let missing = self.missing.iter().map(|(id, m, names)| format!("{id} {m}: {}", names.join(", ")));
            s.push_str(&format!("Values missing (no converged pose), left out: {}. ", first_of(missing, 12)));
        }
        if !self.unconverged.is_empty() {
            s.push_str(&format!("Variants with poses without a converged solution (their summaries are over the converged poses): {}. ", first_of(self.unconverged.iter().cloned(), 12)));
        }
        if let Some(shard) = &self.shard {
            s.push_str(shard);
        }
        s.trim_end().to_string()
    }
}

/// The first `n` items joined by ", ", then how many more.
fn first_of(items: impl Iterator<Item = String>, n: usize) -> String {
    let all: Vec<String> = items.collect();
    let more = if all.len() > n { format!(", … {} more", all.len() - n) } else { String::new() };
    format!("{}{more}", all[..all.len().min(n)].join(", "))
}

/// The figure of one key (its SVG still empty) and the plot that draws it.
fn summary_figure(manifest: &StudyManifest, key: &str, left_out: &LeftOut) -> (Figure, Plot) {
    let (values, positions, x, numbering) = key_axis(manifest, key);
    let series = series_of(manifest, key);
    let colour = |i: usize| COLOURS[i % COLOURS.len()];
    let panels = QUANTITIES
        .iter()
        .map(|q| Panel {
            title: q.title.into(),
            y_desc: q.y_desc.into(),
            lines: series
                .iter()
                .enumerate()
                .map(|(i, s)| Line { colour: colour(i), width: line_width(i, series.len()), segments: segments(manifest, key, (&values, &positions), s, q), constrained: Vec::new() })
                .collect(),
            from_zero: q.from_zero,
            min_span: q.min_span,
            secondary: None,
            bars: false,
        })
        .collect();
    let others = manifest.keys.len() > 1;
    let legend_title = if others { "force-sharing method · the other varied keys" } else { "force-sharing method" };
    let axis_note = match &x.categories {
        Some(c) => format!("The x axis is categorical: the values of {key} in the study's order ({}).", c.join("; ")),
        None => format!("The x axis is {key}, on a numeric scale."),
    };
    let title = format!("Study summary against {key}");
    let caption = format!(
        "Summary quantities of each variant against {key}: {CAPTION_QUANTITIES}. One line per {}. {axis_note} {}",
        if others { "combination of the other varied keys' values and force-sharing method" } else { "force-sharing method" },
        left_out.caption()
    );
    let figure = Figure { stem: format!("summary_{}", short_key(key)), title: title.clone(), caption, svg: String::new() };
    let plot = Plot::Lines(LineFigure {
        title,
        note: match &numbering {
            Some(n) => format!("{n}. {}", left_out.note()),
            None => left_out.note(),
        },
        legend: series.iter().enumerate().map(|(i, s)| (s.label(), colour(i))).collect(),
        legend_title: legend_title.into(),
        x,
        panels,
        grid: (2, 4),
        panel_px: (375, 360),
        text_scale: TEXT_SCALE,
        no_data: "no value".into(),
    });
    (figure, plot)
}

/// A small hand-made study manifest for the tests of the study outputs: keys
/// `implant.glenoid_radius_mm` (27, 30.0, 33.5) and `muscles.remove` ([], [supraspinatus]),
/// methods `stress` and `emg`; `v005` failed (a message with markup), `v004` `stress` has
/// no peak pressure (NaN) and `v003` had unconverged poses.
#[cfg(test)]
pub(crate) mod test_data {
    use crate::study::records::{ContactAt, MethodSummary, StudyManifest, VariantRecord, VariantStatus};

    fn row(method: &str, radius: f64, removed: bool) -> MethodSummary {
        let r = radius - 30.0;
        let e = if method == "emg" { 1.0 } else { 0.0 };
        MethodSummary {
            method: method.into(),
            poses: 6,
            converged: 6,
            not_converged: 0,
            infeasible: 0,
            failed: 0,
            beyond_rim: 0,
            peak_joint_force_n: 520.0 + 6.0 * r + 25.0 * e + if removed { 60.0 } else { 0.0 },
            peak_joint_force_bw: (520.0 + 6.0 * r + 25.0 * e + if removed { 60.0 } else { 0.0 }) / 735.0,
            peak_joint_force_elevation_deg: 90.0 + if removed { 30.0 } else { 0.0 },
            peak_joint_force_time_s: None,
            translation_si_range_mm: [-0.8 - 0.02 * r, 0.9 + 0.05 * r + if removed { 0.4 } else { 0.0 }],
            translation_ap_range_mm: [-0.3 + 0.01 * r - 0.1 * e, 0.35 - 0.02 * r],
            peak_pressure_mpa: 9.0 - 0.4 * r + e,
            peak_pressure_elevation_deg: 90.0,
            at_90_deg: Some(ContactAt {
                elevation_deg: 90.0,
                joint_force_n: 500.0 + 6.0 * r,
                contact_area_mm2: 60.0 + 4.0 * r - 3.0 * e,
                peak_pressure_mpa: 9.0 - 0.4 * r + e,
                head_translation_mm: [0.1, 0.2, -0.05],
            }),
            emg_driven: Vec::new(),
            stability_active: 0,
            stability_active_elevations_deg: Vec::new(),
        }
    }

    pub fn manifest() -> StudyManifest {
        let keys = vec!["implant.glenoid_radius_mm".to_string(), "muscles.remove".to_string()];
        let radii = [toml::Value::Integer(27), toml::Value::Float(30.0), toml::Value::Float(33.5)];
        let removes = [toml::Value::Array(vec![]), toml::Value::Array(vec![toml::Value::String("supraspinatus".into())])];
        let mut variants = Vec::new();
        for radius in &radii {
            for remove in &removes {
                let index = variants.len();
                let id = format!("v{:03}", index + 1);
                let values = vec![(keys[0].clone(), radius.clone()), (keys[1].clone(), remove.clone())];
                let label = values.iter().map(|(k, v)| format!("{} = {}", crate::scenario::study::short_key(k), crate::scenario::study::value_text(v))).collect::<Vec<_>>().join(", ");
                let r = radius.as_float().or(radius.as_integer().map(|i| i as f64)).unwrap();
                let removed = remove.as_array().is_some_and(|a| !a.is_empty());
                let mut methods = vec![row("stress", r, removed), row("emg", r, removed)];
                let (status, message) = match id.as_str() {
                    "v005" => {
                        methods.clear();
                        (VariantStatus::Failed, Some("mesh <failed> & gave up".to_string()))
                    }
                    "v003" => {
                        methods[1].converged = 5;
                        methods[1].not_converged = 1;
                        (VariantStatus::DoneWithUnconverged, None)
                    }
                    "v004" => {
                        methods[0].peak_pressure_mpa = f64::NAN;
                        (VariantStatus::Done, None)
                    }
                    _ => (VariantStatus::Done, None),
                };
                variants.push(VariantRecord { id, index, label, values, status, message, methods, wall_s: 1.0, profile: None });
            }
        }
        StudyManifest {
            scenario: "study <radius>.toml".into(),
            fingerprint: "f00d".into(),
            keys,
            variants_total: 6,
            shard: None,
            scenario_text: "[study]\nvary.\"implant.glenoid_radius_mm\" = [27, 30.0, 33.5]\n".into(),
            figures: true,
            report: true,
            variants,
            profile: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_data::manifest;
    use super::*;
    use crate::output::figures::test_data::{keep_or_remove, python_xml_root, scratch_dir};

    #[test]
    fn series_break_at_failed_variants_and_missing_values() {
        let m = manifest();
        let key = "implant.glenoid_radius_mm";
        let (values, positions, x, numbering) = key_axis(&m, key);
        assert!(numbering.is_none());
        assert_eq!(positions, [27.0, 30.0, 33.5]);
        assert!(x.categories.is_none() && x.range.0 < 27.0 && x.range.1 > 33.5 && x.desc == "glenoid radius (mm)", "{:?} {}", x.range, x.desc);
        let series = series_of(&m, key);
        let labels: Vec<String> = series.iter().map(Series::label).collect();
        assert_eq!(labels, ["stress · remove = []", "emg · remove = []", "stress · remove = [supraspinatus]", "emg · remove = [supraspinatus]"]);
        let xs = |s: &Series, q: &Quantity<MethodSummary>| segments(&m, key, (&values, &positions), s, q).iter().map(|s| s.iter().map(|p| p.0).collect()).collect::<Vec<Vec<f64>>>();
        // v005 (33.5, none) failed; v004 (30, supraspinatus) has no stress peak pressure.
        assert_eq!(xs(&series[0], &QUANTITIES[0]), [vec![27.0, 30.0]]);
        assert_eq!(xs(&series[2], &QUANTITIES[6]), [vec![27.0], vec![33.5]]);
        assert_eq!(xs(&series[2], &QUANTITIES[0]), [vec![27.0, 30.0, 33.5]]);
        let (_, positions, x, numbering) = key_axis(&m, "muscles.remove");
        assert!(numbering.is_none(), "short labels fit");
        // Labels too long to sit side by side are numbered, with the key for the header.
        let mut long = m.clone();
        let tear = toml::Value::Array(["supraspinatus", "infraspinatus_superior", "infraspinatus_middle"].map(|n| toml::Value::String(n.into())).to_vec());
        for v in &mut long.variants {
            if let Some((_, value)) = v.values.iter_mut().find(|(k, value)| k == "muscles.remove" && value.as_array().is_some_and(|a| !a.is_empty())) {
                *value = tear.clone();
            }
        }
        let (_, _, long_x, long_numbering) = key_axis(&long, "muscles.remove");
        assert_eq!(long_x.categories.as_deref(), Some(&["1".to_string(), "2".to_string()][..]));
        assert_eq!(long_numbering.as_deref(), Some("remove: 1 = none · 2 = supraspinatus, infraspinatus_superior, infraspinatus_middle"));
        assert_eq!(positions, [0.0, 1.0]);
        assert_eq!(x.categories.as_deref(), Some(&["none".to_string(), "supraspinatus".to_string()][..]));
        assert_eq!(series_of(&m, "muscles.remove")[1].label(), "emg · glenoid_radius_mm = 27");
    }

    #[test]
    fn summary_figures_are_one_per_key_as_well_formed_svg_and_png() {
        let m = manifest();
        let figures = render(&m).unwrap();
        let stems: Vec<&str> = figures.iter().map(|f| f.figure.stem.as_str()).collect();
        assert_eq!(stems, ["summary_glenoid_radius_mm", "summary_remove"]);
        let dir = scratch_dir("study-figures");
        for f in &figures {
            let (svg, caption) = (&f.figure.svg, &f.figure.caption);
            assert!(caption.contains("v005 (glenoid_radius_mm = 33.5, remove = [])") && caption.contains("v004 stress: peak contact pressure"), "{caption}");
            assert!(caption.contains("(% body weight)") && caption.contains("(MPa)") && caption.contains("(mm²)"), "{caption}");
            assert!(svg.contains("<svg") && svg.contains("</svg>") && !svg.contains("NaN"), "{}", f.figure.stem);
            for label in ["% body weight", "contact area (mm²)", "SI (mm, + superior)", "AP (mm, + anterior)", "pressure (MPa)", "v005"] {
                assert!(svg.contains(label), "{}: {label}", f.figure.stem);
            }
            assert!(f.png.starts_with(b"\x89PNG\r\n\x1a\n") && f.png.len() > 10_000, "{}: {} bytes", f.figure.stem, f.png.len());
            let [svg_name, png_name] = f.figure.file_names();
            std::fs::write(dir.join(&png_name), &f.png).unwrap();
            std::fs::write(dir.join(&svg_name), svg).unwrap();
            if let Some(root) = python_xml_root(&dir.join(&svg_name)) {
                assert!(root.ends_with("svg"), "{root}");
            }
        }
        // Numeric axis: the key's name with units; categorical: the values as tick labels.
        assert!(figures[0].figure.svg.contains("glenoid radius (mm)") && figures[0].figure.svg.contains("stress · remove = [supraspinatus]"));
        assert!(figures[1].figure.svg.contains(">\nnone\n</text>") && figures[1].figure.svg.contains(">\nsupraspinatus\n</text>"));
        assert!(figures[1].figure.svg.contains("emg · glenoid_radius_mm = 33.5"));
        keep_or_remove(&dir);
    }

    #[test]
    fn a_study_without_a_finished_variant_still_draws() {
        let mut m = manifest();
        for v in &mut m.variants {
            v.status = VariantStatus::Failed;
            v.methods.clear();
        }
        m.shard = Some([2, 3]);
        let figures = render(&m).unwrap();
        assert_eq!(figures.len(), 2);
        assert!(figures.iter().all(|f| !f.figure.svg.contains("NaN") && f.figure.caption.contains("Shard 2 of 3")));
        m.keys.clear();
        assert!(render(&m).unwrap().is_empty());
    }
}
