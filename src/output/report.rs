//! `report.html`, one self-contained file (CSS inline, figures inlined as SVG, no scripts, no
//! network), of
//!
//! - an abduction study: the per-method summary table, the EMG-driven muscle units, the
//!   figures with their captions, the poses without a converged solution and their messages,
//!   and the resolved scenario; written whole (temporary name, then rename);
//! - a parametric study: how many variants and how they ended, the summary table (a row per
//!   variant and method, linking to each variant's own report), the failed variants and their
//!   messages, the summary figures with their captions, and the study file.

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::study::abduction::{AbductionResult, PoseStatus};

use super::escape::escape_markup;
use super::figures::Figure;
use crate::study::records::{StudyManifest, VariantStatus};
use crate::file_write::write_atomic;
use crate::study::records::method_summaries;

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
    let kind = if result.motion.is_some() { "motion" } else { "abduction" };
    open_page(&mut h, &format!("glenosim {kind} study: {scenario_name}"));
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
        escape_markup(&result.methods.join(", ")),
        result.body_weight_n,
        result.mesh.nodes,
        result.mesh.tets,
        escape_markup(&result.mesh.source),
        result.total_s,
        result.sweep_s,
        result.compliance_solves
    );
    let _ = writeln!(h, "<p>Profile (README, “Reading the profile”): {}.</p>", escape_markup(&result.profile.describe()));
    if let Some(m) = &result.motion {
        let _ = writeln!(h, "<p>{}</p>", escape_markup(&motion_line(result, m)));
    }

    h.push_str("<h2>Summary per method</h2>\n<p>Over converged poses; glenoid frame for translations (AP + anterior, SI + superior). <em>Stability active</em>: converged poses where the stability limit (a cone or rim facet, or the soft penalty) sets the forces, so that their translation is held by the constraint, not predicted by the muscles alone.</p>\n<table>\n<tr><th class=\"l\">method</th><th>poses</th><th>converged</th><th>not converged</th><th>infeasible</th><th>failed</th><th>stability active</th><th>peak joint force (N)</th><th>peak (BW)</th><th>at (°)</th><th>AP range (mm)</th><th>SI range (mm)</th><th>peak pressure (MPa)</th><th>at (°)</th><th>at ≈90°: elevation (°), force (N), area (mm²), peak pressure (MPa)</th></tr>\n");
    for m in method_summaries(result) {
        let at90 = m
            .at_90_deg
            .as_ref()
            .map(|a| format!("{}, {}, {}, {}", num(a.elevation_deg, 1), num(a.joint_force_n, 0), num(a.contact_area_mm2, 1), num(a.peak_pressure_mpa, 2)))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}<td>{}</td></tr>",
            escape_markup(&m.method),
            m.poses,
            m.converged,
            m.not_converged,
            m.infeasible,
            m.failed,
            m.stability_active,
            peak_cells(
                [m.peak_joint_force_n, m.peak_joint_force_bw, m.peak_joint_force_elevation_deg],
                [m.translation_ap_range_mm, m.translation_si_range_mm],
                [m.peak_pressure_mpa, m.peak_pressure_elevation_deg]
            ),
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
            result.emg_units.iter().map(|u| format!("<li>{}</li>", escape_markup(u))).collect::<String>()
        );
    }

    figures_section(&mut h, figures);

    h.push_str("<h2>Poses without a converged solution</h2>\n");
    if bad.is_empty() {
        h.push_str("<p>None.</p>\n");
    } else {
        h.push_str("<table>\n<tr><th class=\"l\">method</th><th>elevation (°)</th><th>time (s)</th><th class=\"l\">status</th><th>iterations</th><th class=\"l\">message</th></tr>\n");
        for p in &bad {
            let status = serde_json::to_value(p.status).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"msg\">{}</td></tr>",
                escape_markup(p.method),
                p.elevation_deg,
                p.time_s.map_or_else(|| "–".to_string(), |t| t.to_string()),
                escape_markup(&status),
                p.record.iterations,
                escape_markup(p.message.as_deref().unwrap_or(""))
            );
        }
        h.push_str("</table>\n");
    }

    let _ = writeln!(h, "<h2>Scenario</h2>\n<p>{}, resolved (every default included):</p>\n<pre>{}</pre>", escape_markup(scenario_name), escape_markup(scenario_toml));
    h.push_str("</body>\n</html>\n");
    h
}

/// The report of a parametric study as HTML text: `manifest` (the variants this run holds),
/// `scenario_text` (the study file's text) and the summary figures to inline (may be empty).
/// Each variant links to `variants/<id>/report.html`.
pub fn study_report_html(manifest: &StudyManifest, scenario_text: &str, figures: &[Figure]) -> String {
    let mut h = String::with_capacity(64 * 1024 + figures.iter().map(|f| f.svg.len()).sum::<usize>());
    open_page(&mut h, &format!("glenosim parametric study: {}", manifest.scenario));
    let failed: Vec<_> = manifest.variants.iter().filter(|v| v.status == VariantStatus::Failed).collect();
    let unconverged = manifest.variants.iter().filter(|v| v.status == VariantStatus::DoneWithUnconverged).count();
    let held = match manifest.shard {
        Some([i, n]) => format!("{} of the study's {} variants (shard {i} of {n})", manifest.variants.len(), manifest.variants_total),
        None => format!("{} variants (of {})", manifest.variants.len(), manifest.variants_total),
    };
    let status = if failed.is_empty() && unconverged == 0 {
        "<span class=\"ok\">every variant finished with every pose converged</span>".to_string()
    } else {
        let bad = |n: usize, what: &str| if n == 0 { format!("{n} {what}") } else { format!("<span class=\"bad\">{n} {what}</span>") };
        format!("{}, {}", bad(failed.len(), "failed"), bad(unconverged, "with poses without a converged solution"))
    };
    let keys = manifest.keys.iter().map(|k| format!("<code>{}</code>", escape_markup(k))).collect::<Vec<_>>().join(", ");
    let _ = writeln!(h, "<p>{held}, varying {keys}; {status}. Plan fingerprint {}.</p>", escape_markup(&manifest.fingerprint));
    let _ = writeln!(h, "<p>Profile (README, “Reading the profile”): {}.</p>", escape_markup(&manifest.study_profile().describe()));

    h.push_str("<h2>Summary per variant and method</h2>\n<p>Over each variant's converged poses; glenoid frame for translations (SI + superior, AP + anterior). Each variant links to its own report.</p>\n<table>\n<tr><th class=\"l\">variant</th>");
    for k in &manifest.keys {
        let _ = write!(h, "<th class=\"l\">{}</th>", escape_markup(k));
    }
    h.push_str("<th class=\"l\">method</th><th>converged / poses</th><th>peak joint force (N)</th><th>peak (BW)</th><th>at (°)</th><th>SI range (mm)</th><th>AP range (mm)</th><th>peak pressure (MPa)</th><th>at (°)</th><th>area at ≈90° (mm²)</th><th>at (°)</th></tr>\n");
    for v in &manifest.variants {
        let span = v.methods.len().max(1);
        let id = if v.status == VariantStatus::Failed {
            escape_markup(&v.id)
        } else {
            format!("<a href=\"variants/{0}/report.html\">{0}</a>", escape_markup(&v.id))
        };
        let _ = write!(h, "<tr><td class=\"l\" rowspan=\"{span}\">{id}</td>");
        for (_, value) in &v.values {
            let _ = write!(h, "<td class=\"l\" rowspan=\"{span}\">{}</td>", escape_markup(&crate::scenario::study::value_text(value)));
        }
        if v.methods.is_empty() {
            let what = if v.status == VariantStatus::Failed { "failed (below)" } else { "no method was solved" };
            let _ = writeln!(h, "<td class=\"l bad\" colspan=\"11\">{what}</td></tr>");
        }
        for (i, m) in v.methods.iter().enumerate() {
            if i > 0 {
                h.push_str("<tr>");
            }
            let converged = format!("{} / {}", m.converged, m.poses);
            let _ = writeln!(
                h,
                "<td class=\"l\">{}</td><td{}>{converged}</td>{}<td>{}</td><td>{}</td></tr>",
                escape_markup(&m.method),
                if m.converged < m.poses { " class=\"bad\"" } else { "" },
                peak_cells(
                    [m.peak_joint_force_n, m.peak_joint_force_bw, m.peak_joint_force_elevation_deg],
                    [m.translation_si_range_mm, m.translation_ap_range_mm],
                    [m.peak_pressure_mpa, m.peak_pressure_elevation_deg]
                ),
                num(m.contact_area_90_mm2(), 1),
                num(m.elevation_90_deg(), 1)
            );
        }
    }
    h.push_str("</table>\n");

    h.push_str("<h2>Failed variants</h2>\n");
    if failed.is_empty() {
        h.push_str("<p>None.</p>\n");
    } else {
        h.push_str("<table>\n<tr><th class=\"l\">variant</th><th class=\"l\">values</th><th class=\"l\">message</th></tr>\n");
        for v in &failed {
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"msg\">{}</td></tr>",
                escape_markup(&v.id),
                escape_markup(&v.label),
                escape_markup(v.message.as_deref().unwrap_or(""))
            );
        }
        h.push_str("</table>\n");
    }

    figures_section(&mut h, figures);

    let _ = writeln!(h, "<h2>Study file</h2>\n<p>{}, as given:</p>\n<pre>{}</pre>", escape_markup(&manifest.scenario), escape_markup(scenario_text));
    h.push_str("</body>\n</html>\n");
    h
}

/// The page's head (style inline) and its title as heading.
fn open_page(h: &mut String, title: &str) {
    let _ = write!(h, "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n", escape_markup(title));
    let _ = writeln!(h, "<h1>{}</h1>", escape_markup(title));
}

/// The figures, inlined as SVG, each with its title and caption.
fn figures_section(h: &mut String, figures: &[Figure]) {
    h.push_str("<h2>Figures</h2>\n");
    if figures.is_empty() {
        h.push_str("<p>No figures.</p>\n");
    }
    for f in figures {
        let _ = writeln!(h, "<figure id=\"{}\">\n{}\n<figcaption><b>{}.</b> {}</figcaption>\n</figure>", escape_markup(&f.stem), inline_svg(&f.svg), escape_markup(&f.title), escape_markup(&f.caption));
    }
}

/// The SVG element of a figure, without any XML declaration before it.
fn inline_svg(svg: &str) -> &str {
    svg.find("<svg").map(|i| &svg[i..]).unwrap_or("")
}

/// A motion's frames, phases, body mass and each method's peak joint force by time (the summary
/// table gives elevations, which a motion passes twice).
fn motion_line(result: &AbductionResult, m: &crate::study::motion::MotionResult) -> String {
    let (t0, t1) = (m.times_s.first().copied().unwrap_or(f64::NAN), m.times_s.last().copied().unwrap_or(f64::NAN));
    let phases: Vec<String> = m.phases.iter().map(|p| format!("{} {:.2}–{:.2} s", p.name, p.start_s, p.end_s)).collect();
    let peaks: Vec<String> = result
        .methods
        .iter()
        .filter_map(|&method| {
            let peak = result
                .poses
                .iter()
                .filter(|p| p.method == method && p.status == PoseStatus::Converged && p.joint_force_n.is_finite())
                .max_by(|a, b| a.joint_force_n.total_cmp(&b.joint_force_n))?;
            Some(format!("{method} {:.0} N at {:.2} s ({:.0}°)", peak.joint_force_n, peak.time_s.unwrap_or(f64::NAN), peak.elevation_deg))
        })
        .collect();
    format!(
        "Motion: {} frames, {t0:.2}–{t1:.2} s; phases {}; body mass {:.2} kg ({}); peak joint force {}.",
        m.times_s.len(),
        phases.join(", "),
        m.body_mass_kg,
        m.body_mass_source,
        peaks.join("; ")
    )
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{v:.decimals$}") } else { "—".into() }
}

/// The cells of a method's peaks: joint force (N, BW, elevation °), two translation ranges
/// (mm, in the table's order) and pressure (MPa, elevation °).
fn peak_cells(force: [f64; 3], ranges: [[f64; 2]; 2], pressure: [f64; 2]) -> String {
    format!(
        "<td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
        num(force[0], 0),
        num(force[1], 2),
        num(force[2], 1),
        range(ranges[0]),
        range(ranges[1]),
        num(pressure[0], 2),
        num(pressure[1], 1)
    )
}

fn range(r: [f64; 2]) -> String {
    if r[0].is_finite() && r[1].is_finite() { format!("{:.3} to {:.3}", r[0], r[1]) } else { "—".into() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::figures::render_study_figures;
    use crate::output::figures::test_data::{keep_or_remove, mesh_and_surface, python_xml_root, result, scratch_dir};

    /// Checks the report is well-formed as XML (the SVGs and the markup around them), a cheap
    /// check of the nesting; the file is written into `dir`.
    fn check_well_formed(dir: &Path, html: &str) {
        let xml = dir.join("report.xhtml");
        std::fs::write(&xml, html.replace("<!DOCTYPE html>\n", "").replace("<meta charset=\"utf-8\">", "<meta charset=\"utf-8\"/>")).unwrap();
        if let Some(root) = python_xml_root(&xml) {
            assert_eq!(root, "html");
        }
    }

    /// No scripts, links or network references.
    fn check_self_contained(html: &str) {
        assert!(!html.contains("<?xml"));
        for url in html.match_indices("http").map(|(i, _)| &html[i..i + 30]) {
            assert!(url.starts_with("http://www.w3.org/"), "a network reference: {url}");
        }
        assert!(!html.contains("<script") && !html.contains("<link") && !html.contains("src="));
    }

    #[test]
    fn report_is_one_self_contained_file_with_figures_table_and_failed_poses() {
        let (_, surface) = mesh_and_surface();
        let r = result(&surface);
        let figures = render_study_figures(&r, &surface, &crate::output::figures::MapSelection::Elevations(vec![30.0, 90.0])).unwrap();
        let dir = scratch_dir("report");
        let name = write_report(&dir, "short <test>.toml", "[kinematics]\nelevation_deg = { from = 0.0, to = 150.0, step = 30.0 }\n", &r, &figures).unwrap();
        let html = std::fs::read_to_string(dir.join(&name)).unwrap();
        assert_eq!(html.matches("<svg").count(), 4);
        check_self_contained(&html);
        assert!(html.contains("short &lt;test&gt;.toml") && html.contains("elevation_deg = { from = 0.0"));
        assert!(html.contains("synthetic Failed at 90° &lt;&amp;&gt;") && html.contains("synthetic NotConverged at 60°"));
        assert!(html.contains("<li>deltoid_anterior</li>"));
        assert!(html.contains("<td class=\"l\">stress</td><td>6</td><td>5</td><td>0</td><td>0</td><td>1</td>"), "{html}");
        check_well_formed(&dir, &html);
        keep_or_remove(&dir);
    }

    #[test]
    fn study_report_has_a_row_per_variant_and_method_and_the_failed_variants_escaped() {
        let m = crate::output::study_figures::test_data::manifest();
        let figures: Vec<Figure> = crate::output::study_figures::render(&m).unwrap().into_iter().map(|f| f.figure).collect();
        let study = "[study]\nvary.\"muscles.remove\" = [[], [\"supraspinatus\"]] # <&>\n";
        let html = study_report_html(&m, study, &figures);
        check_self_contained(&html);
        assert_eq!(html.matches("<svg").count(), 2);
        assert!(html.contains("<title>glenosim parametric study: study &lt;radius&gt;.toml</title>"));
        assert!(html.contains("6 variants (of 6)") && html.contains("\"bad\">1 failed</span>") && html.contains("\"bad\">1 with poses without a converged solution"), "{html}");
        // Five variants with two methods each, and one row for the failed one.
        assert_eq!(html.matches("<td class=\"l\">stress</td>").count(), 5);
        assert_eq!(html.matches("<td class=\"l\">emg</td>").count(), 5);
        assert!(html.contains(
            "<tr><td class=\"l\" rowspan=\"2\"><a href=\"variants/v001/report.html\">v001</a></td><td class=\"l\" rowspan=\"2\">27</td><td class=\"l\" rowspan=\"2\">[]</td>\
             <td class=\"l\">stress</td><td>6 / 6</td><td>502</td><td>0.68</td><td>90.0</td><td>-0.740 to 0.750</td><td>-0.330 to 0.410</td><td>10.20</td><td>90.0</td><td>48.0</td><td>90.0</td></tr>"
        ), "{html}");
        assert!(html.contains("<td class=\"l\" rowspan=\"2\">[supraspinatus]</td>"));
        assert!(html.contains("<td class=\"bad\">5 / 6</td>"), "v003 emg");
        assert!(html.contains("<td class=\"l\" rowspan=\"1\">v005</td>") && !html.contains("variants/v005/"));
        assert!(html.contains("<td class=\"msg\">mesh &lt;failed&gt; &amp; gave up</td>"));
        assert!(html.contains("vary.&quot;muscles.remove&quot; = [[], [&quot;supraspinatus&quot;]] # &lt;&amp;&gt;"));
        assert!(html.contains("<figure id=\"summary_remove\">"));
        let dir = scratch_dir("study-report");
        check_well_formed(&dir, &html);
        keep_or_remove(&dir);
    }
}
