//! Figures of an abduction study, drawn with plotters as SVG and PNG into `figures/`:
//!
//! - `muscle_forces`: force (N) of each muscle unit against arm elevation, one panel per unit,
//!   one line per force-sharing method;
//! - `joint_force`: joint (contact) force against elevation, N on the left axis and % body
//!   weight on the right, one line per method;
//! - `head_translation`: head-centre translation from the seated position (glenoid frame, mm),
//!   AP and SI panels, one line per method;
//! - `clearance` (with `[impingement]`): the humeral component's clearance to the glenoid's rim
//!   and to the scapula against elevation, one line per method, the first contact marked;
//! - `glenoid_pressure`: the glenoid face (articular surface projected on its AP–SI plane,
//!   glenoid frame) coloured by contact pressure at chosen elevations of a sweep or chosen times
//!   of a motion ([`MapSelection`]: the converged pose nearest each), one row per method, one
//!   colour scale for all panels, with the head-centre trajectory (AP vs SI translation over the
//!   sweep or motion, true scale) drawn on it.
//!
//! A measured motion's figures are drawn over time instead of elevation, and add `muscle_power`
//! (each unit's power P = −v·F over time), `work_per_phase` (positive and negative work per unit
//! as bars, one panel per phase) and, with an EMG validation table, `emg_agreement` (r and r_max
//! per EMG'd unit as bars).
//!
//! Only converged poses are drawn: a line is broken where a pose has no converged solution,
//! and every figure's caption says which poses were left out. Text in PNGs is drawn with the
//! bundled DejaVu Sans (`assets/fonts/`), so no system font library is needed; the SVGs name
//! the `sans-serif` family. Each file is written whole (temporary name, then rename).
//!
//! The line charts (`LineFigure`: panels in a grid over a numeric or categorical x axis, a
//! legend wrapped into rows, a text scale) also draw a parametric study's summary figures
//! (`study_figures`).

use std::fmt::Write as _;
use std::io;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::contact::ArticularSurface;
use crate::impingement::first_contact;
use crate::study::abduction::{AbductionResult, PoseImpingement, PoseResult, PoseStatus};
use crate::study::motion::MotionResult;

use crate::file_write::write_atomic;

/// The font family every text of the figures uses (registered from the bundled font).
const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Line colours, in order: the methods of an abduction study (`AbductionResult::methods`),
/// the series of a study's summary figures.
pub(super) const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(230, 110, 0),
    RGBColor(44, 160, 44),
    RGBColor(200, 30, 40),
    RGBColor(120, 80, 170),
    RGBColor(140, 86, 75),
    RGBColor(220, 90, 180),
    RGBColor(110, 110, 110),
    RGBColor(170, 170, 20),
    RGBColor(20, 180, 200),
];
const GRID: RGBColor = RGBColor(228, 228, 228);
/// Fill of the glenoid face where there is no contact.
const NO_CONTACT: RGBColor = RGBColor(215, 215, 215);
/// Header band of each figure (title, caption line, one row of legend), px.
const HEADER_PX: u32 = 96;
/// Height of each further row of a wrapped legend, px.
const LEGEND_ROW_PX: u32 = 30;
/// Height of each further line of a wrapped note, px at text scale 1.
const NOTE_LINE_PX: u32 = 22;
/// Width of a character of the note (DejaVu Sans at 17 px averages about 7.3 px on these
/// captions; 8 leaves room for wide letters), px at text scale 1.
const NOTE_CHAR_PX: f64 = 8.0;

/// A figure of the study: its file stem (`<stem>.svg`, `<stem>.png`), what it shows, and its
/// SVG text (for inlining in the report).
#[derive(Debug, Clone)]
pub struct Figure {
    pub stem: String,
    pub title: String,
    /// What is drawn, with units, and which poses were left out.
    pub caption: String,
    pub svg: String,
}

impl Figure {
    /// The file names this figure is written as.
    pub fn file_names(&self) -> [String; 2] {
        [format!("{}.svg", self.stem), format!("{}.png", self.stem)]
    }
}

/// Which poses the glenoid pressure maps show: each map the converged pose nearest one value.
#[derive(Debug, Clone, PartialEq)]
pub enum MapSelection {
    /// A sweep's arm elevations, degrees.
    Elevations(Vec<f64>),
    /// A motion's times, s, each with why it was chosen (e.g. "peak elevation"; empty when the
    /// scenario gave it).
    Times(Vec<(f64, String)>),
}

impl MapSelection {
    fn values(&self) -> Vec<f64> {
        match self {
            Self::Elevations(a) => a.iter().copied().filter(|a| a.is_finite()).collect(),
            Self::Times(t) => t.iter().map(|t| t.0).filter(|t| t.is_finite()).collect(),
        }
    }
}

/// The default times of a motion's pressure maps (`scenario::DEFAULT_PRESSURE_MAP_TIMES`): the
/// frame of peak humerothoracic elevation and, per method, the converged frame of peak joint
/// force; in time order, a time chosen twice given once with both reasons.
pub fn default_map_times(result: &AbductionResult) -> Vec<(f64, String)> {
    let mut chosen: Vec<(f64, String)> = Vec::new();
    let peak = |poses: &mut dyn Iterator<Item = &PoseResult>, value: &dyn Fn(&PoseResult) -> f64| {
        poses.filter(|p| p.time_s.is_some() && value(p).is_finite()).max_by(|a, b| value(a).total_cmp(&value(b))).and_then(|p| p.time_s)
    };
    if let Some(t) = peak(&mut result.poses.iter(), &|p| p.elevation_deg) {
        chosen.push((t, "peak elevation".into()));
    }
    for &m in &result.methods {
        let mut converged = result.poses.iter().filter(|p| p.method == m && p.status == PoseStatus::Converged);
        if let Some(t) = peak(&mut converged, &|p| p.joint_force_n) {
            chosen.push((t, format!("peak joint force, {m}")));
        }
    }
    chosen.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, String)> = Vec::new();
    for (t, why) in chosen {
        match out.last_mut() {
            Some(last) if last.0 == t => last.1 = format!("{}; {why}", last.1),
            _ => out.push((t, why)),
        }
    }
    out
}

/// Draws the figures of `result` (SVG in memory, nothing written). `surface` is the articular
/// surface the study was solved on (its node order is that of `surface_pressure_mpa`);
/// `maps` chooses the poses of the pressure maps.
pub fn render_study_figures(result: &AbductionResult, surface: &ArticularSurface, maps: &MapSelection) -> io::Result<Vec<Figure>> {
    plots(result, surface, maps)
        .into_iter()
        .map(|(meta, plot)| Ok(Figure { svg: plot.svg().map_err(io::Error::other)?, stem: meta.0, title: meta.1, caption: meta.2 }))
        .collect()
}

/// Draws the figures of `result` and writes each as `<stem>.svg` and `<stem>.png` into `dir`
/// (created if needed). Returns the figures (with their SVG text, for the report).
pub fn write_study_figures(dir: &Path, result: &AbductionResult, surface: &ArticularSurface, maps: &MapSelection) -> io::Result<Vec<Figure>> {
    std::fs::create_dir_all(dir)?;
    let mut figures = Vec::new();
    for ((stem, title, caption), plot) in plots(result, surface, maps) {
        let svg = plot.svg().map_err(io::Error::other)?;
        write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
        write_atomic(&dir.join(format!("{stem}.png")), &plot.png().map_err(io::Error::other)?)?;
        figures.push(Figure { stem, title, caption, svg });
    }
    Ok(figures)
}

// ---------------------------------------------------------------------------------------
// What is drawn: data taken out of the result.

/// Poses of one method with a converged solution and a finite value become points
/// (elevation, value); any other pose breaks the line.
fn segments(result: &AbductionResult, method: &str, value: impl Fn(&PoseResult) -> Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for p in result.poses.iter().filter(|p| p.method == method) {
        match value(p).filter(|v| v.is_finite() && p.status == PoseStatus::Converged && x_of(p).is_finite()) {
            Some(v) => out.last_mut().expect("never empty").push((x_of(p), v)),
            None => {
                if !out.last().expect("never empty").is_empty() {
                    out.push(Vec::new());
                }
            }
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// (elevation, value) of the converged poses of `method` whose stability limit is active.
fn constrained_points(result: &AbductionResult, method: &str, value: impl Fn(&PoseResult) -> Option<f64>) -> Vec<(f64, f64)> {
    result
        .poses
        .iter()
        .filter(|p| p.method == method && p.status == PoseStatus::Converged && p.stability_active)
        .filter_map(|p| value(p).filter(|v| v.is_finite()).map(|v| (x_of(p), v)))
        .collect()
}

/// "Hollow markers: …" when some converged pose of some method is held by a stability limit.
fn constrained_note(result: &AbductionResult) -> String {
    let parts: Vec<String> = result
        .methods
        .iter()
        .filter_map(|&m| {
            let all = result.poses.iter().filter(|p| p.method == m && p.status == PoseStatus::Converged);
            let held = all.clone().filter(|p| p.stability_active).count();
            (held > 0).then(|| format!("{m} {held} of {}", all.count()))
        })
        .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!(
            " Hollow markers: poses held by the stability limit (joint force on the limit), where the translation is set by the constraint, not predicted: {}.",
            parts.join("; ")
        )
    }
}

/// Angles of the poses of `method` without a converged solution.
fn left_out(result: &AbductionResult, method: &str) -> (Vec<f64>, usize) {
    let all: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method).collect();
    (all.iter().filter(|p| p.status != PoseStatus::Converged).map(|p| p.elevation_deg).collect(), all.len())
}

/// "all 151 poses converged" or "left out (no converged solution): stress 2 of 6 (60°, 90°); …".
fn left_out_note(result: &AbductionResult, long: bool) -> String {
    let parts: Vec<String> = result
        .methods
        .iter()
        .filter_map(|&m| {
            let (angles, n) = left_out(result, m);
            if angles.is_empty() {
                return None;
            }
            let mut s = format!("{m} {} of {n}", angles.len());
            if long {
                let shown: Vec<String> = angles.iter().take(12).map(|a| format!("{a}°")).collect();
                let more = if angles.len() > 12 { format!(", … {} more", angles.len() - 12) } else { String::new() };
                let _ = write!(s, " ({}{more})", shown.join(", "));
            }
            Some(s)
        })
        .collect();
    if parts.is_empty() {
        let n = result.poses.len() / result.methods.len().max(1);
        format!("All {n} poses of every method converged.")
    } else {
        format!("Poses without a converged solution are left out (lines broken there): {}.", parts.join("; "))
    }
}

/// Where a pose sits on the x axis: its time in a motion, its elevation in a sweep.
fn x_of(p: &PoseResult) -> f64 {
    p.time_s.unwrap_or(p.elevation_deg)
}

/// The x axis's label and what the figures' titles say they are drawn against.
fn x_label(result: &AbductionResult) -> (&'static str, &'static str) {
    if result.motion.is_some() { ("time (s)", "over time") } else { ("arm elevation (°)", "against arm elevation") }
}

fn elevation_range(result: &AbductionResult) -> (f64, f64) {
    let (lo, hi) = finite_range(result.poses.iter().map(x_of)).unwrap_or((0.0, 1.0));
    if hi > lo { (lo, hi) } else { (lo - 1.0, hi + 1.0) }
}

pub(super) fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |r, v| Some(r.map_or((v, v), |(a, b): (f64, f64)| (a.min(v), b.max(v)))))
}

/// The y range of a panel: its data padded by 6 %, from 0 when `from_zero`.
fn value_range(series: &[Line], from_zero: bool, min_span: f64) -> (f64, f64) {
    let (mut lo, mut hi) = finite_range(series.iter().flat_map(|l| l.segments.iter().flatten().map(|p| p.1))).unwrap_or((0.0, 1.0));
    if hi - lo < min_span {
        let mid = 0.5 * (lo + hi);
        (lo, hi) = (mid - 0.5 * min_span, mid + 0.5 * min_span);
    }
    if from_zero {
        lo = lo.min(0.0);
    }
    if hi - lo < 1e-9 * (1.0 + hi.abs()) {
        let pad = if hi.abs() > 0.0 { 0.1 * hi.abs() } else { 1.0 };
        return (lo - if from_zero && lo == 0.0 { 0.0 } else { pad }, hi + pad);
    }
    let pad = 0.06 * (hi - lo);
    (if from_zero && lo >= 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

/// One series of a line chart: points (x, y), broken where `segments` are.
pub(super) struct Line {
    pub(super) colour: RGBColor,
    /// Stroke width, px ([`line_width`]).
    pub(super) width: u32,
    pub(super) segments: Vec<Vec<(f64, f64)>>,
    /// Points of poses held by a stability limit (a cone or rim facet active): drawn hollow, so a
    /// value set by the constraint is not read as a prediction of the mechanics.
    pub(super) constrained: Vec<(f64, f64)>,
}

/// Stroke width of the `i`-th of `n` lines, px: wider for earlier ones, so that coinciding
/// lines stay visible.
pub(super) fn line_width(i: usize, n: usize) -> u32 {
    2 + 2 * (n.saturating_sub(1 + i) as u32).min(2)
}

/// A line chart panel; its x axis is the figure's.
pub(super) struct Panel {
    pub(super) title: String,
    pub(super) y_desc: String,
    pub(super) lines: Vec<Line>,
    pub(super) from_zero: bool,
    /// The y axis spans at least this much (data units), so that differences at round-off
    /// level are not blown up to fill the panel; 0 for no minimum.
    pub(super) min_span: f64,
    /// A right axis showing the left axis times a factor (e.g. N → % body weight).
    pub(super) secondary: Option<(f64, String)>,
    /// Draw each point as a bar from 0 (lines side by side at each x, a category axis's step
    /// shared between them) instead of a line.
    pub(super) bars: bool,
}

/// The x axis shared by the panels of a line figure.
pub(super) struct XAxis {
    /// Axis label, with units.
    pub(super) desc: String,
    pub(super) range: (f64, f64),
    /// A categorical axis: the label of each position 0, 1, …, k−1 (the range should be
    /// −0.5 to k−0.5); `None` for a numeric axis.
    pub(super) categories: Option<Vec<String>>,
}

/// Panels of line charts in a grid, under a header with title, note and legend.
pub(super) struct LineFigure {
    pub(super) title: String,
    pub(super) note: String,
    /// (entry, colour) of each line, in the order of the panels' lines.
    pub(super) legend: Vec<(String, RGBColor)>,
    /// Said after the legend entries (what they are).
    pub(super) legend_title: String,
    pub(super) x: XAxis,
    pub(super) panels: Vec<Panel>,
    /// (rows, columns).
    pub(super) grid: (usize, usize),
    pub(super) panel_px: (u32, u32),
    /// Multiplies every text size and the space for it (1 for the abduction figures, whose
    /// smallest text, size 15, is about 12 px high: plotters draws size s at s / 1.24 px).
    pub(super) text_scale: f64,
    /// Said in a panel without any point.
    pub(super) no_data: String,
}

/// One pressure map panel: a method at the pose nearest a requested elevation or time.
struct Map {
    method: &'static str,
    /// The elevation (°) or time (s) asked for.
    requested: f64,
    /// The converged pose drawn, if any.
    pose: Option<MapPose>,
    /// Head translation (AP, SI) over the converged poses of the sweep, broken at others.
    trajectory: Vec<Vec<(f64, f64)>>,
}

/// The pose a pressure map draws.
struct MapPose {
    /// Its time (a motion's frame) and elevation, s and °.
    time_s: Option<f64>,
    elevation_deg: f64,
    /// Pressure per surface node, MPa.
    pressure_mpa: Vec<f64>,
    /// Head translation (AP, SI), mm.
    translation_mm: (f64, f64),
}

impl MapPose {
    /// What the map was chosen by: the time of a motion's frame, the elevation of a sweep's pose.
    fn chosen_by(&self) -> f64 {
        self.time_s.unwrap_or(self.elevation_deg)
    }

    /// "t = 1.80 s, 67°" or "67°", with what was asked when the nearest pose is elsewhere.
    fn label(&self, requested: f64) -> String {
        let asked = (self.chosen_by() - requested).abs() > 1e-9;
        match self.time_s {
            Some(t) if asked => format!("t = {t:.2} s (asked {requested:.2} s), {:.0}°", self.elevation_deg),
            Some(t) => format!("t = {t:.2} s, {:.0}°", self.elevation_deg),
            None if asked => format!("{}° (asked {requested}°)", self.elevation_deg),
            None => format!("{}°", self.elevation_deg),
        }
    }
}

pub(super) struct PressureFigure {
    title: String,
    note: String,
    /// Maps chosen by time (a motion), not elevation.
    by_time: bool,
    /// Surface node positions projected on the face (AP, SI), mm; triangles; rim loop.
    nodes: Vec<(f64, f64)>,
    faces: Vec<[usize; 3]>,
    rim: Vec<(f64, f64)>,
    half_extent_mm: (f64, f64),
    maps: Vec<Map>,
    rows: usize,
    cols: usize,
    max_pressure_mpa: f64,
}

/// A figure to draw as SVG or PNG.
pub(super) enum Plot {
    Lines(LineFigure),
    Pressure(PressureFigure),
}

fn method_colours(result: &AbductionResult) -> Vec<(&'static str, RGBColor)> {
    result.methods.iter().enumerate().map(|(i, &m)| (m, COLOURS[i % COLOURS.len()])).collect()
}

fn lines_of(result: &AbductionResult, value: &dyn Fn(&PoseResult) -> Option<f64>) -> Vec<Line> {
    let n = result.methods.len();
    method_colours(result)
        .into_iter()
        .enumerate()
        .map(|(i, (method, colour))| Line {
            colour,
            width: line_width(i, n),
            segments: segments(result, method, value),
            constrained: constrained_points(result, method, value),
        })
        .collect()
}

/// The four figures with their (stem, title, caption).
fn plots(result: &AbductionResult, surface: &ArticularSurface, maps: &MapSelection) -> Vec<((String, String, String), Plot)> {
    let legend: Vec<(String, RGBColor)> = method_colours(result).into_iter().map(|(m, c)| (m.to_string(), c)).collect();
    let lines_figure = |title: String, note: &str, panels: Vec<Panel>, grid: (usize, usize), panel_px: (u32, u32)| {
        Plot::Lines(LineFigure {
            title,
            note: note.to_string(),
            legend: legend.clone(),
            legend_title: "force-sharing method".into(),
            x: XAxis { desc: x_label(result).0.into(), range: elevation_range(result), categories: None },
            panels,
            grid,
            panel_px,
            text_scale: 1.0,
            no_data: "no converged pose".into(),
        })
    };
    let note = left_out_note(result, false) + &constrained_note(result);
    let long_note = left_out_note(result, true) + &constrained_note(result);
    let mut out = Vec::new();

    // Muscle forces: one panel per unit.
    let n = result.unit_names.len().max(1);
    let rows = n.div_ceil(5);
    let cols = n.div_ceil(rows);
    let panels = result
        .unit_names
        .iter()
        .map(|name| Panel {
            title: name.clone(),
            y_desc: "force (N)".into(),
            lines: lines_of(result, &|p| p.muscles.iter().find(|m| &m.name == name).map(|m| m.force_n)),
            from_zero: true,
            min_span: 0.0,
            secondary: None,
            bars: false,
        })
        .collect();
    let against = x_label(result).1;
    let title = format!("Muscle forces {against}");
    out.push((
        (
            "muscle_forces".to_string(),
            title.clone(),
            format!("Force (N) of each muscle unit {against} ({}), one line per force-sharing method. {long_note}", x_label(result).0),
        ),
        lines_figure(title, &note, panels, (rows, cols), (380, 300)),
    ));

    // Joint force, N and % body weight.
    let bw = result.body_weight_n;
    let secondary = (bw.is_finite() && bw > 0.0).then(|| (100.0 / bw, format!("% body weight (BW = {bw:.0} N)")));
    let title = format!("Joint force {against}");
    out.push((
        (
            "joint_force".to_string(),
            title.clone(),
            format!("Glenohumeral joint (contact) force |F| {against}: N on the left axis, % body weight on the right (BW = {bw:.1} N), one line per method. {long_note}"),
        ),
        lines_figure(
            title,
            &note,
            vec![Panel {
                title: "joint force".into(),
                y_desc: "joint force (N)".into(),
                lines: lines_of(result, &|p| Some(p.joint_force_n)),
                from_zero: true,
                min_span: 0.0,
                secondary,
                bars: false,
            }],
            (1, 1),
            (1000, 560),
        ),
    ));

    // Head translation, AP and SI.
    let panel = |k: usize, what: &str| Panel {
        title: format!("{what} translation"),
        y_desc: format!("{what} (mm)"),
        lines: lines_of(result, &|p| Some(p.head_translation_mm[k])),
        from_zero: false,
        min_span: 0.0,
        secondary: None,
        bars: false,
    };
    let title = format!("Head translation {against}");
    out.push((
        (
            "head_translation".to_string(),
            title.clone(),
            format!("Head-centre translation from the seated position, glenoid frame (mm): AP (+ anterior) and SI (+ superior), one line per method. {long_note}"),
        ),
        lines_figure(title, &note, vec![panel(0, "AP (+ anterior)"), panel(1, "SI (+ superior)")], (1, 2), (680, 500)),
    ));

    // Clearance of the humeral component to the rim and the scapula ([impingement]).
    if result.poses.iter().any(|p| p.impingement.is_some()) {
        let has_scapula = result.poses.iter().any(|p| p.impingement.as_ref().is_some_and(|i| i.scapula.is_some()));
        let mut contacts = Vec::new();
        let mut panels = Vec::new();
        for (what, pick) in [
            ("glenoid rim", (&|i: &PoseImpingement| Some(i.rim.clearance_mm)) as &dyn Fn(&PoseImpingement) -> Option<f64>),
            ("scapula", &|i: &PoseImpingement| i.scapula.map(|s| s.clearance_mm)),
        ] {
            if what == "scapula" && !has_scapula {
                continue;
            }
            let value = |p: &PoseResult| p.impingement.as_ref().and_then(pick);
            let mut lines = lines_of(result, &value);
            let (x0, x1) = elevation_range(result);
            let top = lines.iter().flat_map(|l| l.segments.iter().flatten().map(|p| p.1)).fold(0.0f64, f64::max);
            // contact: a clearance of 0 (grey line); the first contact of each method: a vertical line in its colour
            lines.push(Line { colour: RGBColor(120, 120, 120), width: 1, segments: vec![vec![(x0, 0.0), (x1, 0.0)]], constrained: Vec::new() });
            for (method, colour) in method_colours(result) {
                let poses: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method && value(p).is_some()).collect();
                let xs: Vec<f64> = poses.iter().map(|p| x_of(p)).collect();
                let vs: Vec<f64> = poses.iter().filter_map(|p| value(p)).collect();
                match first_contact(&xs, &vs) {
                    Some(x) => {
                        contacts.push(format!("{method} with the {what} at {x:.1}"));
                        lines.push(Line { colour, width: 2, segments: vec![vec![(x, 0.0), (x, top.max(1.0))]], constrained: Vec::new() });
                    }
                    None => contacts.push(format!("{method}: none with the {what}")),
                }
            }
            panels.push(Panel {
                title: format!("clearance to the {what}"),
                y_desc: "clearance (mm)".into(),
                lines,
                from_zero: true,
                min_span: 0.0,
                secondary: None,
                bars: false,
            });
        }
        let n = panels.len();
        let title = format!("Clearance of the humeral component {against}");
        out.push((
            (
                "clearance".to_string(),
                title.clone(),
                format!(
                    "Smallest distance (mm) from the humeral component (the head's base disc at the cut and the neck) to the glenoid's rim{} at each converged pose, minus the penetration depth where they overlap; one line per method, the grey line a clearance of 0 (contact). First contact, a vertical line in the method's colour: {}. {long_note}",
                    if has_scapula { " and to the scapula" } else { "" },
                    contacts.join("; ")
                ),
            ),
            lines_figure(title, &note, panels, (1, n), (680, 500)),
        ));
    }

    if let Some(motion) = &result.motion {
        out.extend(motion_plots(result, motion, &legend, &note));
    }

    // Glenoid pressure maps.
    let pressure = pressure_figure(result, surface, maps, note);
    let unit = if matches!(maps, MapSelection::Times(_)) { " s" } else { "°" };
    let drawn: Vec<String> = pressure
        .maps
        .iter()
        .map(|m| match &m.pose {
            Some(p) => format!("{} {}{unit} → {}", m.method, m.requested, p.label(p.chosen_by())),
            None => format!("{} {}{unit} → none converged", m.method, m.requested),
        })
        .collect();
    let (nearest, over) = match maps {
        MapSelection::Elevations(_) => ("the converged pose nearest the requested elevation".to_string(), "the sweep"),
        MapSelection::Times(times) => {
            let why: Vec<String> = times.iter().filter(|t| !t.1.is_empty()).map(|(t, why)| format!("{t:.2} s {why}")).collect();
            let why = if why.is_empty() { String::new() } else { format!(", times chosen as {}", why.join(", ")) };
            (format!("the converged frame nearest the requested time{why}"), "the motion")
        }
    };
    let caption = format!(
        "Contact pressure (MPa) on the glenoid face: the articular surface projected on its AP–SI plane (glenoid frame, mm; viewed from the head, anterior to the right), each triangle coloured by the mean of its nodal pressures, grey where there is no contact; one colour scale (0–{:.2} MPa) for all panels. Each panel is {nearest} (requested → drawn: {}). The black line is the head-centre translation (AP vs SI, true scale) over the converged poses of {over}; the red dot the {} drawn. {long_note}",
        pressure.max_pressure_mpa,
        drawn.join("; "),
        if matches!(maps, MapSelection::Times(_)) { "frame" } else { "pose" }
    );
    out.push((("glenoid_pressure".to_string(), pressure.title.clone(), caption), Plot::Pressure(pressure)));
    out
}

/// A motion's power over time (one panel per unit) and work per phase (bars: one panel per phase,
/// positive and negative work per unit, one colour per method).
fn motion_plots(result: &AbductionResult, motion: &MotionResult, legend: &[(String, RGBColor)], note: &str) -> Vec<((String, String, String), Plot)> {
    let colours = method_colours(result);
    let n_methods = colours.len();
    let n = result.unit_names.len().max(1);
    let rows = n.div_ceil(5);
    let cols = n.div_ceil(rows);
    let work_of = |method: &str, unit: &str| motion.work.iter().find(|w| w.method == method && w.muscle == unit);
    let power_panels = result
        .unit_names
        .iter()
        .map(|name| Panel {
            title: name.clone(),
            y_desc: "power (W)".into(),
            lines: colours
                .iter()
                .enumerate()
                .map(|(i, &(method, colour))| {
                    let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                    for (k, &t) in motion.times_s.iter().enumerate() {
                        match work_of(method, name).map(|w| w.power_w[k]).filter(|p| p.is_finite()) {
                            Some(p) => segments.last_mut().expect("never empty").push((t, p)),
                            None if !segments.last().expect("never empty").is_empty() => segments.push(Vec::new()),
                            None => {}
                        }
                    }
                    segments.retain(|s| !s.is_empty());
                    Line { colour, width: line_width(i, n_methods), segments, constrained: Vec::new() }
                })
                .collect(),
            from_zero: false,
            min_span: 0.0,
            secondary: None,
            bars: false,
        })
        .collect();
    let figure = |title: &str, x: XAxis, panels: Vec<Panel>, grid: (usize, usize), panel_px: (u32, u32)| {
        Plot::Lines(LineFigure {
            title: title.to_string(),
            note: note.to_string(),
            legend: legend.to_vec(),
            legend_title: "force-sharing method".into(),
            x,
            panels,
            grid,
            panel_px,
            text_scale: 1.0,
            no_data: "no converged frame".into(),
        })
    };
    let (lo, hi) = finite_range(motion.times_s.iter().copied()).unwrap_or((0.0, 1.0));
    let time_axis = XAxis { desc: "time (s)".into(), range: if hi > lo { (lo, hi) } else { (lo - 1.0, hi + 1.0) }, categories: None };
    let mut out = vec![(
        (
            "muscle_power".to_string(),
            "Muscle power over time".to_string(),
            "Power of each muscle unit, P = −v·F (W; shortening positive, v the rate of its path length), one line per force-sharing method; broken where a frame has no solution.".to_string(),
        ),
        figure("Muscle power over time", time_axis, power_panels, (rows, cols), (380, 300)),
    )];
    let categories: Vec<String> = result.unit_names.clone();
    let k = categories.len();
    let work_panels = motion
        .phases
        .iter()
        .enumerate()
        .map(|(j, phase)| Panel {
            title: format!("{} ({:.2}–{:.2} s)", phase.name, phase.start_s, phase.end_s),
            y_desc: "work (J)".into(),
            lines: colours
                .iter()
                .enumerate()
                .map(|(i, &(method, colour))| {
                    let bars = |f: &dyn Fn(&crate::signal::work::PhaseWork) -> f64| -> Vec<(f64, f64)> {
                        result
                            .unit_names
                            .iter()
                            .enumerate()
                            .filter_map(|(u, name)| work_of(method, name).map(|w| (u as f64, f(&w.phases[j]))))
                            .filter(|p| p.1.is_finite())
                            .collect()
                    };
                    Line { colour, width: line_width(i, n_methods), segments: vec![bars(&|w| w.positive_j), bars(&|w| w.negative_j)], constrained: Vec::new() }
                })
                .collect(),
            from_zero: true,
            min_span: 0.0,
            secondary: None,
            bars: true,
        })
        .collect::<Vec<Panel>>();
    let phases = motion.phases.len().max(1);
    let unit_axis = XAxis { desc: "muscle unit".into(), range: (-0.5, k.max(1) as f64 - 0.5), categories: Some(categories) };
    out.push((
        (
            "work_per_phase".to_string(),
            "Muscle work per phase".to_string(),
            "Positive (up) and negative (down) work of each muscle unit in each phase of the motion (J), one colour per force-sharing method; a unit whose phase holds a frame without a solution has no bar there.".to_string(),
        ),
        figure("Muscle work per phase", unit_axis, work_panels, (phases, 1), (2000, 420)),
    ));
    if !motion.emg_agreement.is_empty() {
        let units: Vec<String> = motion.emg_agreement.iter().fold(Vec::new(), |mut v, a| {
            if !v.contains(&a.muscle) {
                v.push(a.muscle.clone());
            }
            v
        });
        let metric_panel = |title: &str, value: &dyn Fn(&crate::study::motion::EmgAgreement) -> f64| Panel {
            title: title.to_string(),
            y_desc: "correlation".into(),
            lines: colours
                .iter()
                .enumerate()
                .map(|(i, &(method, colour))| {
                    let points: Vec<(f64, f64)> = units
                        .iter()
                        .enumerate()
                        .filter_map(|(u, name)| {
                            motion.emg_agreement.iter().find(|a| a.method == method && &a.muscle == name).map(|a| (u as f64, value(a)))
                        })
                        .filter(|p| p.1.is_finite())
                        .collect();
                    Line { colour, width: line_width(i, n_methods), segments: vec![points], constrained: Vec::new() }
                })
                .collect(),
            from_zero: true,
            min_span: 0.0,
            secondary: None,
            bars: true,
        };
        let k = units.len();
        let panels = vec![
            metric_panel("Pearson r (no lag)", &|a| a.r),
            metric_panel(&format!("r_max over lags within ±{} s", motion.emg_max_lag_s), &|a| a.r_max),
        ];
        let axis = XAxis { desc: "muscle unit".into(), range: (-0.5, k.max(1) as f64 - 0.5), categories: Some(units.clone()) };
        out.push((
            (
                "emg_agreement".to_string(),
                "Model activation against measured EMG".to_string(),
                format!(
                    "Agreement of each EMG'd unit's model activation F/F_max with its measured EMG over the motion's frames: Pearson r, and the largest cross-correlation r_max over lags within ±{} s (its lag in emg_agreement.csv, + when the model lags); one colour per force-sharing method; no bar where a frame has no converged solution.",
                    motion.emg_max_lag_s
                ),
            ),
            figure("Model activation against measured EMG", axis, panels, (2, 1), (900, 380)),
        ));
    }
    out
}

fn pressure_figure(result: &AbductionResult, surface: &ArticularSurface, selection: &MapSelection, note: String) -> PressureFigure {
    let nodes: Vec<(f64, f64)> = surface.positions_mm.iter().map(|p| (p.x, p.y)).collect();
    let angles = selection.values();
    let by_time = matches!(selection, MapSelection::Times(_));
    let key = |p: &PoseResult| if by_time { p.time_s.unwrap_or(f64::NAN) } else { p.elevation_deg };
    let mut maps = Vec::new();
    for &method in &result.methods {
        let converged: Vec<&PoseResult> = result
            .poses
            .iter()
            .filter(|p| p.method == method && p.status == PoseStatus::Converged && p.surface_pressure_mpa.len() == surface.len())
            .collect();
        let ap = segments(result, method, |p| Some(p.head_translation_mm[0]));
        let si = segments(result, method, |p| Some(p.head_translation_mm[1]));
        // Both come from the same poses, so their segments pair up point for point.
        let trajectory: Vec<Vec<(f64, f64)>> = ap.iter().zip(&si).map(|(a, s)| a.iter().zip(s).map(|(a, s)| (a.1, s.1)).collect()).collect();
        for &angle in &angles {
            let nearest = converged.iter().filter(|p| key(p).is_finite()).min_by(|a, b| (key(a) - angle).abs().total_cmp(&(key(b) - angle).abs()));
            maps.push(Map {
                method,
                requested: angle,
                pose: nearest.map(|p| MapPose {
                    time_s: p.time_s,
                    elevation_deg: p.elevation_deg,
                    pressure_mpa: p.surface_pressure_mpa.iter().map(|v| if v.is_finite() { *v } else { 0.0 }).collect(),
                    translation_mm: (p.head_translation_mm[0], p.head_translation_mm[1]),
                }),
                trajectory: trajectory.clone(),
            });
        }
    }
    let max_pressure_mpa = maps
        .iter()
        .filter_map(|m| m.pose.as_ref())
        .flat_map(|p| p.pressure_mpa.iter().copied())
        .fold(0.0_f64, f64::max);
    let (hx, hy) = nodes.iter().fold((0.0_f64, 0.0_f64), |(x, y), p| (x.max(p.0.abs()), y.max(p.1.abs())));
    PressureFigure {
        title: "Contact pressure on the glenoid face".into(),
        note,
        by_time,
        rim: rim_loop(surface),
        faces: surface.faces.clone(),
        nodes,
        half_extent_mm: (hx.max(1.0) * 1.06, hy.max(1.0) * 1.06),
        rows: result.methods.len().max(1),
        cols: angles.len().max(1),
        maps,
        max_pressure_mpa: if max_pressure_mpa > 0.0 { max_pressure_mpa } else { 1.0 },
    }
}

/// The rim nodes in angular order about their centroid (a closed outline of the face; the
/// rim of an implant is convex seen along its normal).
fn rim_loop(surface: &ArticularSurface) -> Vec<(f64, f64)> {
    let rim: Vec<(f64, f64)> = surface.positions_mm.iter().zip(&surface.on_rim).filter(|(_, &r)| r).map(|(p, _)| (p.x, p.y)).collect();
    if rim.is_empty() {
        return rim;
    }
    let (cx, cy) = rim.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (cx, cy) = (cx / rim.len() as f64, cy / rim.len() as f64);
    let mut rim = rim;
    rim.sort_by(|a, b| (a.1 - cy).atan2(a.0 - cx).total_cmp(&(b.1 - cy).atan2(b.0 - cx)));
    rim
}

/// An axis tick label: integers without decimals, others with at most three.
fn tick(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 * (1.0 + v.abs()) {
        return format!("{:.0}", v.round() + 0.0);
    }
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The viridis colour map (matplotlib), t in [0, 1], linear between nine samples.
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

// ---------------------------------------------------------------------------------------
// Drawing (the same code for the SVG and the PNG backend).

/// A drawing failure, as text (plotters' errors are generic over the backend).
#[derive(Debug)]
pub(super) struct FigError(String);

impl std::fmt::Display for FigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot draw figure: {}", self.0)
    }
}

impl std::error::Error for FigError {}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        FigError(e.to_string())
    }
}

type Drawn = Result<(), FigError>;

/// Registers the bundled font once (text layout needs it, for SVG too).
fn ensure_font() -> Drawn {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok { Ok(()) } else { Err(FigError("the bundled font assets/fonts/DejaVuSans.ttf cannot be read".into())) }
}

fn text(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK)
}

impl LineFigure {
    fn width(&self) -> u32 {
        self.grid.1 as u32 * self.panel_px.0
    }

    /// The header's height: one more legend row for each wrap, one more note line for each.
    fn header_px(&self) -> u32 {
        let rows = legend_layout(&self.legend, &self.legend_title, self.width(), self.text_scale).rows;
        scaled(HEADER_PX + LEGEND_ROW_PX * rows.saturating_sub(1), self.text_scale) + note_extra_px(&self.note, self.width(), self.text_scale)
    }
}

impl Plot {
    fn size(&self) -> (u32, u32) {
        match self {
            Plot::Lines(f) => (f.width(), f.grid.0 as u32 * f.panel_px.1 + f.header_px()),
            Plot::Pressure(f) => {
                let width = f.cols as u32 * MAP_PX.0 + COLOUR_BAR_PX;
                (width, f.rows as u32 * MAP_PX.1 + HEADER_PX + note_extra_px(&f.note, width, 1.0))
            }
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn
    where
        DB::ErrorType: 'static,
    {
        ensure_font()?;
        root.fill(&WHITE)?;
        match self {
            Plot::Lines(f) => {
                let (header, body) = root.split_vertically(f.header_px());
                draw_header(&header, &f.title, &f.note, (&f.legend, &f.legend_title), f.text_scale)?;
                let areas = body.split_evenly(f.grid);
                for (panel, area) in f.panels.iter().zip(&areas) {
                    draw_panel(area, panel, f)?;
                }
                Ok(())
            }
            Plot::Pressure(f) => {
                let dy = note_extra_px(&f.note, root.dim_in_pixel().0, 1.0) as i32;
                let (header, body) = root.split_vertically(HEADER_PX as i32 + dy);
                draw_header(&header, &f.title, &f.note, (&[], ""), 1.0)?;
                header.draw(&PathElement::new(vec![(16, 80 + dy), (52, 80 + dy)], BLACK.stroke_width(2)))?;
                let (over, drawn) = if f.by_time { ("the motion", "the frame drawn") } else { ("the sweep", "the pose drawn") };
                header.draw(&Text::new(format!("head-centre translation AP vs SI over {over} (mm, true scale)"), (60, 70 + dy), text(17.0)))?;
                header.draw(&Circle::new((620, 80 + dy), 5, RGBColor(220, 20, 30).filled()))?;
                header.draw(&Text::new(drawn.to_string(), (632, 70 + dy), text(17.0)))?;
                draw_pressure(&body, f)
            }
        }
    }

    pub(super) fn svg(&self) -> Result<String, FigError> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size()).into_drawing_area();
            self.draw(&root)?;
            root.present()?;
        }
        Ok(svg)
    }

    /// The figure as PNG bytes (8-bit RGB).
    pub(super) fn png(&self) -> Result<Vec<u8>, FigError> {
        let (w, h) = self.size();
        let mut rgb = vec![0u8; 3 * w as usize * h as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            self.draw(&root)?;
            root.present()?;
        }
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        let encode = |e: png::EncodingError| FigError(format!("PNG encoding: {e}"));
        let mut writer = encoder.write_header().map_err(encode)?;
        writer.write_image_data(&rgb).map_err(encode)?;
        writer.finish().map_err(encode)?;
        Ok(bytes)
    }
}

/// Where the legend goes: the top-left corner of each entry and of the legend title (after
/// the last entry), px, left to right and wrapped to new rows within `width`.
struct LegendLayout {
    entries: Vec<(i32, i32)>,
    title: (i32, i32),
    rows: u32,
}

/// The legend's layout; entry widths are estimated from their length (12 px a character at
/// text scale 1).
fn legend_layout(legend: &[(String, RGBColor)], title: &str, width: u32, scale: f64) -> LegendLayout {
    let px = |v: i32| scaled(v as u32, scale) as i32;
    let (left, right) = (16, width as i32 - 16);
    let (mut x, mut row) = (left, 0);
    let mut entries = Vec::with_capacity(legend.len());
    for (name, _) in legend {
        let w = px(60 + 12 * name.chars().count() as i32);
        if x > left && x + w > right {
            (x, row) = (left, row + 1);
        }
        entries.push((x, px(row * LEGEND_ROW_PX as i32)));
        x += w + px(24);
    }
    let title_w = px(10 + 10 * title.chars().count() as i32);
    if x > left && x + title_w > right {
        (x, row) = (left - px(10), row + 1);
    }
    LegendLayout { entries, title: (x + px(10), px(row * LEGEND_ROW_PX as i32)), rows: row as u32 + 1 }
}

/// The note broken at spaces into lines that fit `width` px (estimated, [`NOTE_CHAR_PX`] a
/// character) with 16 px either side.
fn note_lines(note: &str, width: u32, scale: f64) -> Vec<String> {
    let max_chars = ((width as f64 - 32.0) / (NOTE_CHAR_PX * scale)).max(20.0) as usize;
    let mut lines: Vec<String> = Vec::new();
    for word in note.split_whitespace() {
        match lines.last_mut() {
            Some(line) if line.chars().count() + 1 + word.chars().count() <= max_chars => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// What the note's lines after the first add to the header's height, px.
fn note_extra_px(note: &str, width: u32, scale: f64) -> u32 {
    scaled(NOTE_LINE_PX * (note_lines(note, width, scale).len().max(1) as u32 - 1), scale)
}

/// `v` px times a text scale, rounded.
fn scaled(v: u32, scale: f64) -> u32 {
    (v as f64 * scale).round() as u32
}

/// Title, the note (wrapped into lines) and the legend (a short line of each colour, then the
/// legend's title: what the entries are), wrapped into rows within the header's width.
fn draw_header<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, title: &str, note: &str, legend: (&[(String, RGBColor)], &str), scale: f64) -> Drawn
where
    DB::ErrorType: 'static,
{
    let px = |v: i32| scaled(v as u32, scale) as i32;
    area.draw(&Text::new(title.to_string(), (16, px(10)), text(26.0 * scale)))?;
    let width = area.dim_in_pixel().0;
    for (i, line) in note_lines(note, width, scale).into_iter().enumerate() {
        area.draw(&Text::new(line, (16, px(44 + NOTE_LINE_PX as i32 * i as i32)), text(17.0 * scale).color(&RGBColor(70, 70, 70))))?;
    }
    let (entries, legend_title) = legend;
    if entries.is_empty() {
        return Ok(());
    }
    let note_dy = note_extra_px(note, width, scale) as i32;
    let layout = legend_layout(entries, legend_title, width, scale);
    for ((name, colour), &(x, dy)) in entries.iter().zip(&layout.entries) {
        let dy = dy + note_dy;
        area.draw(&PathElement::new(vec![(x, px(80) + dy), (x + px(36), px(80) + dy)], colour.stroke_width(3)))?;
        area.draw(&Circle::new((x + px(18), px(80) + dy), 4, colour.filled()))?;
        area.draw(&Text::new(name.clone(), (x + px(44), px(70) + dy), text(19.0 * scale)))?;
    }
    let (x, dy) = layout.title;
    let dy = dy + note_dy;
    area.draw(&Text::new(legend_title.to_string(), (x, px(70) + dy), text(17.0 * scale).color(&RGBColor(90, 90, 90))))?;
    Ok(())
}

/// One panel of `figure`: its lines against the figure's x axis.
fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel, figure: &LineFigure) -> Drawn
where
    DB::ErrorType: 'static,
{
    let (x, s) = (&figure.x, figure.text_scale);
    let px = |v: u32| scaled(v, s);
    let x_range = x.range;
    // A categorical axis has a tick at each position (and only there), labelled by name.
    let category = |v: &f64| {
        let i = v.round();
        let names = x.categories.as_deref().unwrap_or_default();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() { names[i as usize].clone() } else { String::new() }
    };
    let x_labels = x.categories.as_ref().map_or(6, Vec::len);
    let (y0, y1) = value_range(&panel.lines, panel.from_zero, panel.min_span);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, text(20.0 * s))
        .margin(10)
        .margin_right(if panel.secondary.is_some() { 10 } else { 22 })
        .x_label_area_size(px(48))
        .y_label_area_size(px(76));
    if panel.secondary.is_some() {
        builder.right_y_label_area_size(px(80));
    }
    // Always a dual chart (one type for both cases); the right axis is drawn only if asked.
    let factor = panel.secondary.as_ref().map(|s| s.0).unwrap_or(1.0);
    let mut chart = builder
        .build_cartesian_2d(x_range.0..x_range.1, y0..y1)?
        .set_secondary_coord(x_range.0..x_range.1, y0 * factor..y1 * factor);
    chart
        .configure_mesh()
        .x_desc(x.desc.as_str())
        .y_desc(panel.y_desc.as_str())
        .label_style(text(15.0 * s))
        .axis_desc_style(text(17.0 * s))
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .x_labels(x_labels)
        .y_labels(6)
        .x_label_formatter(if x.categories.is_some() { &category } else { &tick })
        .y_label_formatter(&tick)
        .draw()?;
    if let Some((_, desc)) = &panel.secondary {
        chart
            .configure_secondary_axes()
            .y_desc(desc.as_str())
            .label_style(text(15.0 * s))
            .axis_desc_style(text(17.0 * s))
            .y_labels(6)
            .y_label_formatter(&tick)
            .draw()?;
    }
    let mut any = false;
    if panel.bars {
        // each line's bars in its own slot of the 0.8-wide band around each x
        let n = panel.lines.len().max(1) as f64;
        let w = 0.8 / n;
        for (i, line) in panel.lines.iter().enumerate() {
            let left = -0.4 + i as f64 * w;
            for &(x, y) in line.segments.iter().flatten() {
                any = true;
                chart.draw_series(std::iter::once(Rectangle::new([(x + left, 0.0), (x + left + w, y)], line.colour.filled())))?;
            }
        }
    }
    for line in panel.lines.iter().filter(|_| !panel.bars) {
        for seg in &line.segments {
            any = true;
            chart.draw_series(LineSeries::new(seg.iter().copied(), line.colour.stroke_width(line.width)))?;
            let radius = if seg.len() > 40 { 1 } else { 2 } + line.width / 2;
            chart.draw_series(seg.iter().map(|&p| Circle::new(p, radius, line.colour.filled())))?;
        }
        // held by a stability limit: a white dot ringed in the line's colour, larger than the points
        let ring = 3 + line.width / 2;
        chart.draw_series(line.constrained.iter().map(|&p| Circle::new(p, ring, WHITE.filled())))?;
        chart.draw_series(line.constrained.iter().map(|&p| Circle::new(p, ring, line.colour.stroke_width(2))))?;
    }
    if !any {
        let (w, h) = area.dim_in_pixel();
        let at = (w as i32 / 2 - px(70) as i32, h as i32 / 2);
        area.draw(&Text::new(figure.no_data.clone(), at, text(18.0 * s).color(&RGBColor(160, 0, 0))))?;
    }
    Ok(())
}

/// Pixel size of one pressure map panel (title, axes and a square-ish face).
const MAP_PX: (u32, u32) = (370, 390);
/// Width of the colour bar strip, px.
const COLOUR_BAR_PX: u32 = 150;

fn draw_pressure<DB: DrawingBackend>(body: &DrawingArea<DB, Shift>, f: &PressureFigure) -> Drawn
where
    DB::ErrorType: 'static,
{
    let (w, _) = body.dim_in_pixel();
    let (maps_area, bar_area) = body.split_horizontally(w - COLOUR_BAR_PX);
    let areas = maps_area.split_evenly((f.rows, f.cols));
    for (map, area) in f.maps.iter().zip(&areas) {
        draw_map(area, f, map)?;
    }
    draw_colour_bar(&bar_area, f.max_pressure_mpa, f.maps.iter().any(|m| m.pose.is_some()))
}

fn draw_map<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, f: &PressureFigure, map: &Map) -> Drawn
where
    DB::ErrorType: 'static,
{
    let title = match &map.pose {
        Some(p) => format!("{}, {}", map.method, p.label(map.requested)),
        None if f.by_time => format!("{}, t = {:.2} s", map.method, map.requested),
        None => format!("{}, {}°", map.method, map.requested),
    };
    let (margin, x_lab, y_lab, title_px) = (8u32, 42u32, 54u32, 30u32);
    let (w, h) = area.dim_in_pixel();
    // Equal scale on both axes: widen the axis whose pixels per mm would be larger.
    let (pw, ph) = ((w - 2 * margin - y_lab) as f64, (h - 2 * margin - x_lab - title_px) as f64);
    let (hx, hy) = f.half_extent_mm;
    let scale = (pw / (2.0 * hx)).min(ph / (2.0 * hy));
    let (hx, hy) = (pw / scale / 2.0, ph / scale / 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(19.0))
        .margin(margin)
        .x_label_area_size(x_lab)
        .y_label_area_size(y_lab)
        .build_cartesian_2d(-hx..hx, -hy..hy)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("AP (mm)")
        .y_desc("SI (mm)")
        .label_style(text(14.0))
        .axis_desc_style(text(15.0))
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    let mut outline = f.rim.clone();
    if let Some(&first) = f.rim.first() {
        outline.push(first);
    }
    if f.rim.len() >= 3 {
        chart.draw_series(std::iter::once(Polygon::new(f.rim.clone(), NO_CONTACT.filled())))?;
    }
    let Some(MapPose { pressure_mpa: pressure, translation_mm: here, .. }) = &map.pose else {
        chart.draw_series(std::iter::once(PathElement::new(outline, BLACK.stroke_width(1))))?;
        let (w, h) = area.dim_in_pixel();
        area.draw(&Text::new("no converged pose".to_string(), (w as i32 / 2 - 70, h as i32 / 2), text(18.0).color(&RGBColor(160, 0, 0))))?;
        return Ok(());
    };
    // Only loaded triangles are drawn over the grey face (keeps the SVG small).
    chart.draw_series(f.faces.iter().filter_map(|t| {
        let mean = (pressure[t[0]] + pressure[t[1]] + pressure[t[2]]) / 3.0;
        (mean > 0.0).then(|| {
            let colour = viridis(mean / f.max_pressure_mpa);
            Polygon::new(t.iter().map(|&i| f.nodes[i]).collect::<Vec<_>>(), colour.filled())
        })
    }))?;
    chart.draw_series(std::iter::once(PathElement::new(outline, BLACK.stroke_width(1))))?;
    for seg in &map.trajectory {
        chart.draw_series(LineSeries::new(seg.iter().copied(), BLACK.stroke_width(2)))?;
        chart.draw_series(seg.iter().map(|&p| Circle::new(p, 2, BLACK.filled())))?;
    }
    chart.draw_series(std::iter::once(Circle::new(*here, 5, RGBColor(220, 20, 30).filled())))?;
    chart.draw_series(std::iter::once(Circle::new(*here, 5, BLACK.stroke_width(1))))?;
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, max_mpa: f64, has_data: bool) -> Drawn
where
    DB::ErrorType: 'static,
{
    let (_, h) = area.dim_in_pixel();
    let (bar, swatch) = area.split_vertically(h.saturating_sub(70));
    let mut chart = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(10)
        .margin_left(8)
        .margin_right(40)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, 0.0..max_mpa)?
        .set_secondary_coord(0.0..1.0, 0.0..max_mpa);
    chart.configure_mesh().disable_mesh().disable_x_axis().disable_y_axis().draw()?;
    chart
        .configure_secondary_axes()
        .y_desc(if has_data { "pressure (MPa)" } else { "pressure (MPa): no data" })
        .label_style(text(15.0))
        .axis_desc_style(text(17.0))
        .y_labels(8)
        .y_label_formatter(&tick)
        .draw()?;
    let steps = 120;
    chart.draw_series((0..steps).map(|k| {
        let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a * max_mpa), (1.0, b * max_mpa)], viridis((a + b) / 2.0).filled())
    }))?;
    swatch.draw(&Rectangle::new([(10, 10), (40, 34)], NO_CONTACT.filled()))?;
    swatch.draw(&Rectangle::new([(10, 10), (40, 34)], BLACK.stroke_width(1)))?;
    swatch.draw(&Text::new("no contact".to_string(), (46, 12), text(15.0)))?;
    Ok(())
}

/// A small synthetic abduction study for the tests of the output modules: two methods, three
/// muscle units, elevations 0–150° by 30°, on a coarse generated glenoid. `stress` at 90° has
/// failed (NaN values, no muscles, no pressure) and `emg` at 60° did not converge (its values,
/// absurdly large, must not be drawn).
#[cfg(test)]
pub(crate) mod test_data {
    use crate::contact::ArticularSurface;
    use crate::geometry::GlenoidFrame;
    use crate::mesh::generator::{generate_cap, CapGeometry, MeshControls};
    use crate::mesh::GlenoidMesh;
    use crate::solve::pose::unsolved_record;
    use crate::study::abduction::{AbductionResult, MuscleResult, PoseResult, PoseStatus};
    use crate::study::{MeshSummary, PhaseTimes};

    pub const ABSURD_N: f64 = 9.9e6;

    pub fn mesh_and_surface() -> (GlenoidMesh, ArticularSurface) {
        let controls = MeshControls { contact_size_mm: 1.5, fine_radius_mm: 3.0, growth: 1.3, max_size_mm: 3.0 };
        let mesh = generate_cap(&CapGeometry::default(), &controls).unwrap();
        let surface = ArticularSurface::new(&mesh);
        (mesh, surface)
    }

    fn pose(method: &'static str, e: f64, status: PoseStatus, surface: &ArticularSurface, units: &[&str]) -> PoseResult {
        let s = e.to_radians().sin();
        let scale = if status == PoseStatus::NotConverged { ABSURD_N } else { 1.0 };
        let (ap, si) = (0.4 * s - 0.1, -0.8 + 1.6 * e / 150.0);
        let failed = status == PoseStatus::Failed;
        let force = if failed { f64::NAN } else { scale * (200.0 + 500.0 * s + if method == "emg" { 40.0 } else { 0.0 }) };
        let pressure = if failed {
            Vec::new()
        } else {
            surface
                .positions_mm
                .iter()
                .map(|p| {
                    let d2 = (p.x - 3.0 * ap).powi(2) + (p.y - 3.0 * si).powi(2);
                    (force / 60.0) * (1.0 - d2 / 25.0).max(0.0)
                })
                .collect()
        };
        let muscles = if failed {
            Vec::new()
        } else {
            units
                .iter()
                .enumerate()
                .map(|(k, &name)| MuscleResult {
                    name: name.to_string(),
                    force_n: scale * (50.0 * (k + 1) as f64 + 100.0 * s),
                    force_vector_n: [0.0, 0.0, -1.0],
                    application_point_mm: [0.0, 0.0, 0.0],
                    moment_arm_mm: [0.0, 0.0, 0.0],
                    max_force_n: 1000.0,
                    length_mm: 100.0,
                    emg_driven: method == "emg" && k == 0,
                    path_points_mm: vec![[10.0 * k as f64, 40.0, 0.0], [10.0 * k as f64, 10.0, 20.0 + s], [-14.0, -40.0, -8.0]],
                })
                .collect()
        };
        let nan3 = [f64::NAN; 3];
        PoseResult {
            method,
            time_s: None,
            elevation_deg: e,
            glenohumeral_elevation_deg: e * 2.0 / 3.0,
            status,
            message: (status != PoseStatus::Converged).then(|| format!("synthetic {status:?} at {e}° <&>")),
            record: unsolved_record(),
            profile: Default::default(),
            rim_check: None,
            head_centre_mm: [0.0; 3],
            head_translation_mm: if failed { nan3 } else { [scale * ap, scale * si, -0.05] },
            contact_force_n: if failed { nan3 } else { [0.0, 0.0, force] },
            joint_force_n: force,
            joint_force_bw: force / 735.0,
            contact_area_mm2: if failed { f64::NAN } else { 40.0 },
            peak_pressure_mpa: if failed { f64::NAN } else { force / 60.0 },
            centre_of_pressure_mm: nan3,
            touches_rim: false,
            // the stress method's first two poses are held by a stability limit
            stability_active: method == "stress" && e < 60.0 && !failed,
            joint_force_angle_deg: if failed { f64::NAN } else { 20.0 },
            allowed_angle_deg: if failed { f64::NAN } else { 30.0 },
            impingement: None,
            muscles,
            external_loads: Vec::new(),
            external_couple_nmm: [0.0; 3],
            surface_pressure_mpa: pressure,
            glenoid_node_forces_n: Vec::new(),
        }
    }

    pub fn result(surface: &ArticularSurface) -> AbductionResult {
        let units = ["deltoid_anterior", "supraspinatus", "infraspinatus"];
        let mut poses = Vec::new();
        for method in ["stress", "emg"] {
            for k in 0..6 {
                let e = 30.0 * k as f64;
                let status = match (method, k) {
                    ("stress", 3) => PoseStatus::Failed,
                    ("emg", 2) => PoseStatus::NotConverged,
                    _ => PoseStatus::Converged,
                };
                poses.push(pose(method, e, status, surface, &units));
            }
        }
        AbductionResult {
            poses,
            methods: vec!["stress", "emg"],
            unit_names: units.iter().map(|s| s.to_string()).collect(),
            emg_units: vec!["deltoid_anterior".into()],
            body_weight_n: 735.0,
            frame: GlenoidFrame::new(5.0, 3.0).unwrap(),
            mesh: MeshSummary {
                source: "synthetic".into(),
                nodes: 0,
                tets: 0,
                articular_faces: 0,
                free_dofs: 0,
                stiffness_nonzeros: 0,
                min_dihedral_deg: 0.0,
                max_aspect_ratio: 0.0,
            },
            times: PhaseTimes::default(),
            sweep_s: 0.0,
            compliance_solves: 0,
            total_s: 0.0,
            profile: Default::default(),
            motion: None,
        }
    }

    /// Parses an XML file with Python's parser (when python3 is there); returns the root tag.
    pub fn python_xml_root(path: &std::path::Path) -> Option<String> {
        let out = std::process::Command::new("python3")
            .arg("-c")
            .arg("import sys, xml.etree.ElementTree as ET; print(ET.parse(sys.argv[1]).getroot().tag)")
            .arg(path)
            .output()
            .ok()?;
        assert!(out.status.success(), "python3 rejects {}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
        Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
    }

    /// Removes a test's output directory, unless GLENOSIM_KEEP_TEST_OUTPUT is set (to look
    /// at the figures: they are in the system temporary directory, `glenosim-<test>-<pid>`).
    pub fn keep_or_remove(dir: &std::path::Path) {
        if std::env::var_os("GLENOSIM_KEEP_TEST_OUTPUT").is_some() {
            eprintln!("kept {}", dir.display());
        } else {
            let _ = std::fs::remove_dir_all(dir);
        }
    }

    pub fn scratch_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("glenosim-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }
}

#[cfg(test)]
mod tests {
    use super::test_data::*;
    use super::*;

    #[test]
    fn a_long_note_wraps_into_lines_within_the_figure_width() {
        let note = "All 151 poses of every method converged. Hollow markers: poses held by the stability limit (joint force on the limit), where the translation is set by the constraint, not predicted: stress 84 of 151.";
        let lines = note_lines(note, 1000, 1.0);
        assert!(lines.len() > 1, "{lines:?}");
        // each line within the width at the estimated character width, 16 px margins
        assert!(lines.iter().all(|l| l.chars().count() as f64 * NOTE_CHAR_PX <= 1000.0 - 32.0), "{lines:?}");
        assert_eq!(lines.join(" "), note);
        assert_eq!(note_extra_px(note, 1000, 1.0), NOTE_LINE_PX * (lines.len() as u32 - 1));
        assert_eq!(note_extra_px("short", 1000, 1.0), 0);
    }
    #[test]
    fn poses_held_by_a_stability_limit_are_marked_and_named() {
        let (_, surface) = mesh_and_surface();
        let r = result(&surface);
        let held = constrained_points(&r, "stress", |p| Some(p.joint_force_n));
        assert_eq!(held.iter().map(|p| p.0).collect::<Vec<_>>(), vec![0.0, 30.0]);
        assert!(constrained_points(&r, "emg", |p| Some(p.joint_force_n)).is_empty());
        let note = constrained_note(&r);
        assert!(note.contains("Hollow markers") && note.contains("stress 2 of 5"), "{note}");
    }

    #[test]
    fn lines_break_at_poses_without_a_converged_solution() {
        let (_, surface) = mesh_and_surface();
        let r = result(&surface);
        let s = segments(&r, "stress", |p| Some(p.joint_force_n));
        assert_eq!(s.iter().map(|s| s.iter().map(|p| p.0).collect::<Vec<_>>()).collect::<Vec<_>>(), vec![vec![0.0, 30.0, 60.0], vec![120.0, 150.0]]);
        let e = segments(&r, "emg", |p| Some(p.joint_force_n));
        assert_eq!(e.len(), 2);
        assert!(e.iter().flatten().all(|p| p.1 < ABSURD_N && p.0 != 60.0), "{e:?}");
        let note = left_out_note(&r, true);
        assert!(note.contains("stress 1 of 6 (90°)") && note.contains("emg 1 of 6 (60°)"), "{note}");
        // The colour scale comes from converged poses only.
        let fig = pressure_figure(&r, &surface, &MapSelection::Elevations(vec![30.0, 60.0, 90.0, 120.0]), String::new());
        assert!(fig.max_pressure_mpa > 0.0 && fig.max_pressure_mpa < 100.0, "{}", fig.max_pressure_mpa);
        // 90° for stress falls back to a neighbour (60° or 120°); 60° for emg to 30° or 90°.
        let drawn: Vec<(&str, f64, Option<f64>)> = fig.maps.iter().map(|m| (m.method, m.requested, m.pose.as_ref().map(|p| p.elevation_deg))).collect();
        assert_eq!(drawn[2].2, Some(60.0), "{drawn:?}");
        assert_eq!(drawn[5].2, Some(30.0), "{drawn:?}");
        assert_eq!(fig.rim.len(), surface.on_rim.iter().filter(|&&r| r).count());
    }

    #[test]
    fn a_motion_draws_its_maps_at_the_frames_nearest_the_times() {
        let (_, surface) = mesh_and_surface();
        let mut r = result(&surface);
        // a raise and a lowering at t = 0, 0.5, …, 2.5 s: 90° is passed twice, so elevation cannot choose
        let elevation = [0.0, 60.0, 120.0, 150.0, 90.0, 30.0];
        for (i, p) in r.poses.iter_mut().enumerate() {
            let k = i % 6;
            p.time_s = Some(0.5 * k as f64);
            p.elevation_deg = elevation[k];
            // stress peaks at 2.0 s (its 1.5 s frame failed), emg at 1.5 s (its 1.0 s frame did not converge)
            p.joint_force_n = match (p.method, k) {
                ("stress", 4) => 600.0,
                ("emg", 3) => 700.0,
                _ => 100.0 * k as f64,
            };
        }
        let times = default_map_times(&r);
        assert_eq!(times, vec![(1.5, "peak elevation; peak joint force, emg".to_string()), (2.0, "peak joint force, stress".to_string())]);
        let fig = pressure_figure(&r, &surface, &MapSelection::Times(vec![(1.6, String::new()), (2.0, String::new())]), String::new());
        let drawn: Vec<(&str, f64, Option<f64>, String)> = fig
            .maps
            .iter()
            .map(|m| (m.method, m.requested, m.pose.as_ref().and_then(|p| p.time_s), m.pose.as_ref().map_or(String::new(), |p| p.label(m.requested))))
            .collect();
        // stress at 1.6 s: its 1.5 s frame failed, the nearest converged is 2.0 s (90°), not 1.0 s
        assert_eq!(drawn[0], ("stress", 1.6, Some(2.0), "t = 2.00 s (asked 1.60 s), 90°".to_string()));
        assert_eq!(drawn[1].2, Some(2.0));
        assert_eq!(drawn[2], ("emg", 1.6, Some(1.5), "t = 1.50 s (asked 1.60 s), 150°".to_string()));
        assert_eq!(drawn[3].3, "t = 2.00 s, 90°");
        assert!(fig.by_time && fig.cols == 2 && fig.rows == 2);
        let figures = render_study_figures(&r, &surface, &MapSelection::Times(times)).unwrap();
        let pressure = figures.iter().find(|f| f.stem == "glenoid_pressure").unwrap();
        assert!(pressure.caption.contains("1.50 s peak elevation; peak joint force, emg"), "{}", pressure.caption);
        assert!(pressure.svg.contains("stress, t = 2.00 s, 90°"), "the panel titles name time and elevation");
    }

    #[test]
    fn figures_are_written_as_well_formed_svg_and_png() {
        let (_, surface) = mesh_and_surface();
        let r = result(&surface);
        let dir = scratch_dir("figures");
        let figures = write_study_figures(&dir, &r, &surface, &MapSelection::Elevations(vec![30.0, 60.0, 90.0, 120.0])).unwrap();
        let stems: Vec<&str> = figures.iter().map(|f| f.stem.as_str()).collect();
        assert_eq!(stems, ["muscle_forces", "joint_force", "head_translation", "glenoid_pressure"]);
        for f in &figures {
            assert!(f.caption.contains("left out"), "{}: {}", f.stem, f.caption);
            let [svg, png] = f.file_names();
            let text = std::fs::read_to_string(dir.join(&svg)).unwrap();
            assert_eq!(text, f.svg);
            assert!(text.contains("<svg") && text.contains("</svg>") && !text.contains("NaN"), "{svg}");
            let bytes = std::fs::read(dir.join(&png)).unwrap();
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{png}: {} bytes", bytes.len());
            if let Some(root) = python_xml_root(&dir.join(&svg)) {
                assert!(root.ends_with("svg"), "{root}");
            }
        }
        let names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert_eq!(names.len(), 8, "temporary files left behind? {names:?}");
        // Titles and units are in the figures.
        assert!(figures[0].svg.contains("supraspinatus") && figures[0].svg.contains("force (N)"));
        assert!(figures[1].svg.contains("% body weight"));
        assert!(figures[3].svg.contains("pressure (MPa)") && figures[3].svg.contains("AP (mm)"));
        keep_or_remove(&dir);
    }

    #[test]
    fn a_study_without_any_converged_pose_still_draws() {
        let (_, surface) = mesh_and_surface();
        let mut r = result(&surface);
        for p in &mut r.poses {
            p.status = PoseStatus::Failed;
        }
        let figures = render_study_figures(&r, &surface, &MapSelection::Elevations(vec![90.0, f64::NAN])).unwrap();
        assert_eq!(figures.len(), 4);
        assert!(figures[3].svg.contains("no converged pose"));
        assert!(figures.iter().all(|f| !f.svg.contains("NaN")));
    }
}
