//! The sweep figure of a parametric study, `figures/sweeps.svg|png`: how each variant goes
//! through the abduction. Rows: joint force (% body weight), SI and AP head translation
//! (mm, glenoid frame) and peak contact pressure (MPa) against arm elevation (°); one
//! column per force-sharing method; one line per variant (its varied values in the legend).
//! Drawn from the rows of `study.csv`, so a merged study draws the same figure; only
//! converged poses are drawn (lines broken elsewhere). Drawn with the line charts of `figures`.

use std::io;

use super::figures::{finite_range, line_width, Figure, Line, LineFigure, Panel, Plot, XAxis, COLOURS};
use crate::study::records::{StudyManifest, VariantStatus};
use super::study_figures::{Quantity, RenderedFigure};

/// What a sweep figure needs of one row of `study.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    pub variant: String,
    pub method: String,
    pub elevation_deg: f64,
    pub converged: bool,
    pub joint_force_bw: f64,
    pub head_si_mm: f64,
    pub head_ap_mm: f64,
    pub peak_pressure_mpa: f64,
}

/// The rows of `study.csv` (its bytes as written by `output::study::study_csv`).
pub fn sweep_rows(study_csv: &[u8]) -> io::Result<Vec<SweepRow>> {
    let mut reader = csv::Reader::from_reader(study_csv);
    let header = reader.headers().map_err(io::Error::other)?.clone();
    let column = |name: &str| header.iter().position(|h| h == name).ok_or_else(|| io::Error::other(format!("study.csv has no column {name}")));
    let (variant, method, elevation, status) = (column("variant")?, column("method")?, column("elevation_deg")?, column("status")?);
    let (force, si, ap, pressure) = (column("joint_force_bw")?, column("head_si_mm")?, column("head_ap_mm")?, column("peak_pressure_mpa")?);
    let number = |r: &csv::StringRecord, i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    reader
        .records()
        .map(|r| {
            let r = r.map_err(io::Error::other)?;
            Ok(SweepRow {
                variant: r.get(variant).unwrap_or("").to_string(),
                method: r.get(method).unwrap_or("").to_string(),
                elevation_deg: number(&r, elevation),
                converged: r.get(status) == Some("converged"),
                joint_force_bw: number(&r, force),
                head_si_mm: number(&r, si),
                head_ap_mm: number(&r, ap),
                peak_pressure_mpa: number(&r, pressure),
            })
        })
        .collect()
}

/// The rows of panels.
const QUANTITIES: [Quantity<SweepRow>; 4] = [
    Quantity { title: "joint force", y_desc: "% body weight", from_zero: true, min_span: 1.0, value: |r| 100.0 * r.joint_force_bw },
    Quantity { title: "SI head translation", y_desc: "SI (mm, + superior)", from_zero: false, min_span: 0.1, value: |r| r.head_si_mm },
    Quantity { title: "AP head translation", y_desc: "AP (mm, + anterior)", from_zero: false, min_span: 0.1, value: |r| r.head_ap_mm },
    Quantity { title: "peak contact pressure", y_desc: "pressure (MPa)", from_zero: true, min_span: 0.5, value: |r| r.peak_pressure_mpa },
];

/// Converged poses of one variant and method as points (elevation, value), broken elsewhere.
fn segments(rows: &[SweepRow], variant: &str, method: &str, q: &Quantity<SweepRow>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for r in rows.iter().filter(|r| r.variant == variant && r.method == method) {
        let y = (q.value)(r);
        if r.converged && y.is_finite() && r.elevation_deg.is_finite() {
            out.last_mut().expect("never empty").push((r.elevation_deg, y));
        } else if !out.last().expect("never empty").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// The sweep figure (empty when no variant finished).
pub fn render(manifest: &StudyManifest, rows: &[SweepRow]) -> io::Result<Vec<RenderedFigure>> {
    let variants: Vec<_> = manifest.variants.iter().filter(|v| v.status != VariantStatus::Failed).collect();
    let mut methods: Vec<&str> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    if variants.is_empty() || methods.is_empty() {
        return Ok(Vec::new());
    }
    let colour = |i: usize| COLOURS[i % COLOURS.len()];
    let mut panels = Vec::new();
    for q in &QUANTITIES {
        for &method in &methods {
            let lines = variants
                .iter()
                .enumerate()
                .map(|(i, v)| Line { colour: colour(i), width: line_width(i, variants.len()), segments: segments(rows, &v.id, method, q), constrained: Vec::new() })
                .collect();
            panels.push(Panel {
                title: format!("{}, {method}", q.title),
                y_desc: q.y_desc.into(),
                lines,
                from_zero: q.from_zero,
                min_span: q.min_span,
                secondary: None,
                bars: false,
            });
        }
    }
    let (lo, hi) = finite_range(rows.iter().map(|r| r.elevation_deg)).unwrap_or((0.0, 1.0));
    let x = XAxis { desc: "arm elevation (°)".into(), range: if hi > lo { (lo, hi) } else { (lo - 1.0, hi + 1.0) }, categories: None };
    let failed: Vec<&str> = manifest.variants.iter().filter(|v| v.status == VariantStatus::Failed).map(|v| v.id.as_str()).collect();
    let left_out = if failed.is_empty() { "Every variant is drawn.".to_string() } else { format!("Failed variants, not drawn: {}.", failed.join(", ")) };
    let caption = format!(
        "Each variant over the abduction sweep: glenohumeral joint force (% body weight), head-centre translation from the seated position, superior–inferior (mm, + superior) and anterior–posterior (mm, + anterior, glenoid frame), and peak contact pressure (MPa), against arm elevation (°); one column per force-sharing method, one line per variant (legend: its varied values). Only converged poses are drawn; lines are broken at the others. {left_out}"
    );
    let title = "Every variant over the sweep".to_string();
    let plot = Plot::Lines(LineFigure {
        title: title.clone(),
        note: left_out,
        legend: variants.iter().enumerate().map(|(i, v)| (format!("{}: {}", v.id, v.label), colour(i))).collect(),
        legend_title: "variant".into(),
        x,
        panels,
        grid: (QUANTITIES.len(), methods.len()),
        panel_px: (if methods.len() == 1 { 1000 } else { 750 }, 330),
        text_scale: 1.25,
        no_data: "no converged pose".into(),
    });
    let figure = Figure { stem: "sweeps".into(), title, caption, svg: plot.svg().map_err(io::Error::other)? };
    Ok(vec![RenderedFigure { png: plot.png().map_err(io::Error::other)?, figure }])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::figures::test_data::{keep_or_remove, scratch_dir};
    use crate::output::study_figures::test_data::manifest;

    #[test]
    fn sweep_rows_are_read_from_study_csv_and_drawn_per_variant_and_method() {
        let m = manifest();
        // study.csv rows for every finished variant, two methods, three elevations; v001's
        // stress pose at 60° did not converge.
        let mut csv = String::from("variant,implant.glenoid_radius_mm,muscles.remove,method,elevation_deg,status,iterations,joint_force_n,joint_force_bw,head_ap_mm,head_si_mm,head_normal_mm,contact_area_mm2,peak_pressure_mpa\n");
        for v in m.variants.iter().filter(|v| v.status != VariantStatus::Failed) {
            for method in ["stress", "emg"] {
                for (k, e) in [30.0, 60.0, 90.0].iter().enumerate() {
                    let status = if v.id == "v001" && method == "stress" && k == 1 { "not_converged" } else { "converged" };
                    let f = 0.3 + 0.001 * e + 0.01 * v.index as f64;
                    csv.push_str(&format!("{},x,y,{method},{e},{status},4,1,{f},0.1,{},0.2,30,{}\n", v.id, 0.01 * e, 10.0 + k as f64));
                }
            }
        }
        let rows = sweep_rows(csv.as_bytes()).unwrap();
        assert_eq!(rows.len(), 5 * 2 * 3);
        assert!(!rows[1].converged && rows[1].elevation_deg == 60.0 && rows[1].variant == "v001");
        assert_eq!(segments(&rows, "v001", "stress", &QUANTITIES[0]).len(), 2, "broken at the unconverged pose");
        assert_eq!(segments(&rows, "v002", "emg", &QUANTITIES[1]), [vec![(30.0, 0.3), (60.0, 0.6), (90.0, 0.9)]]);
        let figures = render(&m, &rows).unwrap();
        assert_eq!(figures.len(), 1);
        let f = &figures[0];
        assert!(f.figure.svg.contains("<svg") && f.figure.svg.contains("v002") && f.figure.caption.contains("v005"), "{}", f.figure.caption);
        assert_eq!(&f.png[..8], b"\x89PNG\r\n\x1a\n");
        let dir = scratch_dir("study-sweeps");
        std::fs::write(dir.join("sweeps.png"), &f.png).unwrap();
        keep_or_remove(&dir);
    }
}
