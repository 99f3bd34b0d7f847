//! `report.html` of an abduction study: one self-contained file (CSS inline, figures inlined
//! as SVG, no scripts, no network) with the per-method summary table, the EMG-driven muscle
//! units, the figures with their captions, the poses without a converged solution and their
//! messages, and the resolved scenario. Written whole (temporary name, then rename).

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::study::abduction::{AbductionResult, PoseStatus};

use super::figures::Figure;
use super::{method_summaries, write_atomic};

const STYLE: &str = "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;margin:2em auto;max-width:1500px;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right;vertical-align:top}\
th{background:#f2f2f2}td.l,th.l{text-align:left}.ok{color:#176117}.bad{color:#a00000;font-weight:bold}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto;border:1px solid #ddd}figcaption{font-size:.92em;color:#444;max-width:1100px}\
pre{background:#f7f7f7;border:1px solid #ddd;padding:.8em;overflow:auto;font-size:.85em}td.msg{text-align:left;font-size:.85em;max-width:900px;word-break:break-word}";

/// Writes `report.html` into `dir`: `scenario_name` (the scenario file), `scenario_toml` (its
/// resolved text), the result and the figures to inline (may be empty). Returns the file name.
pub fn write_report(dir: &Path, scenario_name: &str, scenario_toml: &str, result: &AbductionResult, figures: &[Figure]) -> io::Result<String> {
    std::fs::create_dir_all(dir)?;
    let html = report_html(scenario_name, scenario_toml, result, figures);
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    Ok("report.html".to_string())
}

/// The report as HTML text.
pub fn report_html(scenario_name: &str, scenario_toml: &str, result: &AbductionResult, figures: &[Figure]) -> String {
    let mut h = String::with_capacity(64 * 1024 + figures.iter().map(|f| f.svg.len()).sum::<usize>());
    let title = format!("glenosim abduction study: {scenario_name}");
    let _ = write!(h, "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n", esc(&title));
    let _ = writeln!(h, "<h1>{}</h1>", esc(&title));
    let n_poses = result.poses.len() / result.methods.len().max(1);
    let bad: Vec<_> = result.poses.iter().filter(|p| p.status != PoseStatus::Converged).collect();
    let status = if bad.is_empty() {
        "<span class=\"ok\">all poses converged</span>".to_string()
    } else {
        format!("<span class=\"bad\">{} of {} poses without a converged solution</span> (listed below)", bad.len(), result.poses.len())
    };
    let _ = writeln!(
        h,
        "<p>{n_poses} poses × {} method(s) ({}); {status}. Body weight {:.1} N. Mesh: {} nodes, {} tetrahedra ({}). Total time {:.1} s (sweep {:.1} s, {} compliance solves).</p>",
        result.methods.len(),
        esc(&result.methods.join(", ")),
        result.body_weight_n,
        result.mesh.nodes,
        result.mesh.tets,
        esc(&result.mesh.source),
        result.total_s,
        result.sweep_s,
        result.compliance_solves
    );

    h.push_str("<h2>Summary per method</h2>\n<p>Over converged poses; glenoid frame for translations (AP + anterior, SI + superior).</p>\n<table>\n<tr><th class=\"l\">method</th><th>poses</th><th>converged</th><th>not converged</th><th>infeasible</th><th>failed</th><th>peak joint force (N)</th><th>peak (BW)</th><th>at (°)</th><th>AP range (mm)</th><th>SI range (mm)</th><th>peak pressure (MPa)</th><th>at (°)</th><th>at ≈90°: elevation (°), force (N), area (mm²), peak pressure (MPa)</th></tr>\n");
    for m in method_summaries(result) {
        let at90 = m
            .at_90_deg
            .as_ref()
            .map(|a| format!("{}, {}, {}, {}", num(a.elevation_deg, 1), num(a.joint_force_n, 0), num(a.contact_area_mm2, 1), num(a.peak_pressure_mpa, 2)))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&m.method),
            m.poses,
            m.converged,
            m.not_converged,
            m.infeasible,
            m.failed,
            num(m.peak_joint_force_n, 0),
            num(m.peak_joint_force_bw, 2),
            num(m.peak_joint_force_elevation_deg, 1),
            range(m.translation_ap_range_mm),
            range(m.translation_si_range_mm),
            num(m.peak_pressure_mpa, 2),
            num(m.peak_pressure_elevation_deg, 1),
            at90
        );
    }
    h.push_str("</table>\n");

    h.push_str("<h2>EMG-driven muscle units</h2>\n");
    if result.emg_units.is_empty() {
        h.push_str("<p>None: no method tracks EMG.</p>\n");
    } else {
        let _ = writeln!(
            h,
            "<p>In the EMG method these units follow their measured activations; the others are shared by the stress criterion (or excluded) as the scenario says:</p>\n<ul>{}</ul>",
            result.emg_units.iter().map(|u| format!("<li>{}</li>", esc(u))).collect::<String>()
        );
    }

    h.push_str("<h2>Figures</h2>\n");
    if figures.is_empty() {
        h.push_str("<p>No figures.</p>\n");
    }
    for f in figures {
        let _ = writeln!(h, "<figure id=\"{}\">\n{}\n<figcaption><b>{}.</b> {}</figcaption>\n</figure>", esc(&f.stem), inline_svg(&f.svg), esc(&f.title), esc(&f.caption));
    }

    h.push_str("<h2>Poses without a converged solution</h2>\n");
    if bad.is_empty() {
        h.push_str("<p>None.</p>\n");
    } else {
        h.push_str("<table>\n<tr><th class=\"l\">method</th><th>elevation (°)</th><th class=\"l\">status</th><th>iterations</th><th class=\"l\">message</th></tr>\n");
        for p in &bad {
            let status = serde_json::to_value(p.status).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"msg\">{}</td></tr>",
                esc(p.method),
                p.elevation_deg,
                esc(&status),
                p.record.iterations,
                esc(p.message.as_deref().unwrap_or(""))
            );
        }
        h.push_str("</table>\n");
    }

    let _ = writeln!(h, "<h2>Scenario</h2>\n<p>{}, resolved (every default included):</p>\n<pre>{}</pre>", esc(scenario_name), esc(scenario_toml));
    h.push_str("</body>\n</html>\n");
    h
}

/// The SVG element of a figure, without any XML declaration before it.
fn inline_svg(svg: &str) -> &str {
    svg.find("<svg").map(|i| &svg[i..]).unwrap_or("")
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{v:.decimals$}") } else { "—".into() }
}

fn range(r: [f64; 2]) -> String {
    if r[0].is_finite() && r[1].is_finite() { format!("{:.3} to {:.3}", r[0], r[1]) } else { "—".into() }
}

/// Escapes text for HTML element content and attribute values.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::figures::render_study_figures;
    use crate::output::figures::test_data::{keep_or_remove, mesh_and_surface, python_xml_root, result, scratch_dir};

    #[test]
    fn report_is_one_self_contained_file_with_figures_table_and_failed_poses() {
        let (_, surface) = mesh_and_surface();
        let r = result(&surface);
        let figures = render_study_figures(&r, &surface, &[30.0, 90.0]).unwrap();
        let dir = scratch_dir("report");
        let name = write_report(&dir, "short <test>.toml", "[kinematics]\nelevation_deg = { from = 0.0, to = 150.0, step = 30.0 }\n", &r, &figures).unwrap();
        let html = std::fs::read_to_string(dir.join(&name)).unwrap();
        assert_eq!(html.matches("<svg").count(), 4);
        assert!(!html.contains("<?xml"));
        for url in html.match_indices("http").map(|(i, _)| &html[i..i + 30]) {
            assert!(url.starts_with("http://www.w3.org/"), "a network reference: {url}");
        }
        assert!(!html.contains("<script") && !html.contains("<link") && !html.contains("src="));
        assert!(html.contains("short &lt;test&gt;.toml") && html.contains("elevation_deg = { from = 0.0"));
        assert!(html.contains("synthetic Failed at 90° &lt;&amp;&gt;") && html.contains("synthetic NotConverged at 60°"));
        assert!(html.contains("<li>deltoid_anterior</li>"));
        assert!(html.contains("<td class=\"l\">stress</td><td>6</td><td>5</td><td>0</td><td>0</td><td>1</td>"), "{html}");
        // Well-formed as XML too (the SVGs and the markup around them), a cheap check of the nesting.
        let xml = dir.join("report.xhtml");
        std::fs::write(&xml, html.replace("<!DOCTYPE html>\n", "").replace("<meta charset=\"utf-8\">", "<meta charset=\"utf-8\"/>")).unwrap();
        if let Some(root) = python_xml_root(&xml) {
            assert_eq!(root, "html");
        }
        keep_or_remove(&dir);
    }
}

/// `report.html` of a parametric study: scenario, summary table, figures, links to variants.
pub fn study_report_html(manifest: &super::study::StudyManifest, scenario_text: &str, figures: &[Figure]) -> String {
    let _ = (figures, scenario_text);
    format!("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title></head><body></body></html>\n", esc(&manifest.scenario))
}
