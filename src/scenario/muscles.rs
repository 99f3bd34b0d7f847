//! Schema of the muscle units: the `[[muscle]]` tables and the `[muscles]` section.
//!
//! ```toml
//! [muscles]
//! include_defaults = true            # start from the default units of `set`
//! set = "tsm"                        # "tsm": the 11 thoracoscapular-model units (data/muscles_default.toml);
//!                                    # "mobl_arms": the former 10 MoBL-ARMS units (data/muscles_mobl_arms.toml)
//! remove = ["supraspinatus"]         # take units out by name
//! passive_force = false              # add the passive fibre force (off, as in the reference model)
//!
//! [[muscle]]                         # a unit of the same name replaces the default one; a new name adds one
//! name = "teres_major"
//! origin    = { body = "scapula", position_mm = [-104.89, -108.95, -71.17], frame = "mobl_arms" }
//! insertion = { body = "humerus", position_mm = [9.98, -54.19, -5.68] }
//! via = []                           # ordered from origin to insertion
//! wrap = [{ kind = "humeral_head", radius_offset_mm = 0.0 }]
//! pcsa_cm2 = 15.69
//! specific_tension_n_per_cm2 = 33.0
//! optimal_fibre_length_mm = 162.4
//! tendon_slack_length_mm = 20.0
//! pennation_deg = 16.0
//! force_length = { kind = "thelen2003" }
//! ```
//!
//! Points: `body` is the bone the point is fixed to. `frame` says in which coordinates
//! `position_mm` is written:
//! - `"glenosim"` (default): scapula points in the scapula frame (ISB axes: x anterior,
//!   y superior, z lateral; origin at the MoBL-ARMS scapula origin, the acromioclavicular
//!   joint), humerus points in the humerus frame relative to the head centre.
//! - `"mobl_arms"`: the MoBL-ARMS 4.1 body frames (in mm). Scapula and clavicle points are
//!   converted to the scapula frame with the rest transform documented in
//!   `geometry::frames`; the humerus frame is the MoBL-ARMS one, so humerus points are taken
//!   as they are. Clavicle points exist only in this frame.
//!
//! The schema, its documented defaults, the merging of units and the building of the one
//! domain type of a muscle, `muscle::MuscleUnit` ([`muscle_units`]).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::frames::{
    clavicle_point_from_mobl, clavicle_vector_from_mobl, scapula_point_from_mobl, scapula_point_from_tsm, scapula_vector_from_mobl,
    scapula_vector_from_tsm,
};
pub use crate::muscle::force_length::default_thelen_shape_factor;
use crate::muscle::unit::{Bone, MuscleUnit, WrapSurface};
use crate::muscle::ForceLength;

/// The default units, TOML text (copied from the thoracoscapular model, CC BY 4.0; notice inside).
pub const DEFAULT_MUSCLES_TOML: &str = include_str!("../../data/muscles_default.toml");
/// The MoBL-ARMS-derived units, TOML text (non-commercial licence; notice inside).
pub const MOBL_ARMS_MUSCLES_TOML: &str = include_str!("../../data/muscles_mobl_arms.toml");

/// `[muscles] set`: which built-in unit set `include_defaults` starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MuscleSet {
    /// The thoracoscapular model's geometry (Seth et al. 2019; Belli et al. 2023): 11 units with
    /// its split cuff (data/muscles_default.toml). Why it is the default:
    /// validation/muscle_audit/README.md.
    #[default]
    Tsm,
    /// The MoBL-ARMS 4.1 geometry, ten units (data/muscles_mobl_arms.toml), the default before.
    MoblArms,
}

/// `[muscles]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MusclesConfig {
    /// Start from the units of `set`. Default `true`.
    #[serde(default = "default_include_defaults")]
    pub include_defaults: bool,
    /// The built-in set the defaults come from. Default `"tsm"`.
    #[serde(default)]
    pub set: MuscleSet,
    /// Names of units to take out (after defaults and `[[muscle]]` tables are merged).
    #[serde(default)]
    pub remove: Vec<String>,
    /// Add the passive fibre force (Thelen 2003 exponential). Default `false`.
    #[serde(default)]
    pub passive_force: bool,
}

impl Default for MusclesConfig {
    fn default() -> Self {
        Self { include_defaults: default_include_defaults(), set: MuscleSet::default(), remove: Vec::new(), passive_force: false }
    }
}

/// Default of `[muscles] include_defaults`: `true`.
pub fn default_include_defaults() -> bool {
    true
}

/// One `[[muscle]]` table: a muscle unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleUnitConfig {
    /// Unique name (used by `[muscles] remove`, outputs, EMG inputs).
    pub name: String,
    /// Origin, on the scapula or the clavicle.
    pub origin: PointConfig,
    /// Insertion, on the humerus.
    pub insertion: PointConfig,
    /// Via points, ordered from origin to insertion: first the scapula/clavicle ones, then
    /// the humerus ones. Default none.
    #[serde(default)]
    pub via: Vec<PointConfig>,
    /// Wrap surfaces of the segment that crosses the joint (from the last scapula-side point
    /// to the first humerus-side point). At most one. Default none (straight segment).
    #[serde(default)]
    pub wrap: Vec<WrapConfig>,
    /// Physiological cross-sectional area, cm².
    pub pcsa_cm2: f64,
    /// Specific tension k, N/cm² (F_max = k · f_l · PCSA). Default
    /// [`default_specific_tension_n_per_cm2`].
    #[serde(default = "default_specific_tension_n_per_cm2")]
    pub specific_tension_n_per_cm2: f64,
    /// Optimal fibre length, mm.
    pub optimal_fibre_length_mm: f64,
    /// Tendon slack length, mm (rigid tendon: fibre length along the path = path − tendon).
    pub tendon_slack_length_mm: f64,
    /// Pennation angle at optimal fibre length, degrees, in [0, 90). Default 0.
    #[serde(default)]
    pub pennation_deg: f64,
    /// Normalised active force–length curve f_l. Default Thelen 2003.
    #[serde(default)]
    pub force_length: ForceLength,
}

/// A point fixed to a bone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointConfig {
    /// Bone the point is fixed to.
    pub body: Body,
    /// Coordinates, mm, in `frame`.
    pub position_mm: [f64; 3],
    /// Coordinates the position is written in. Default `"glenosim"`.
    #[serde(default)]
    pub frame: PointFrame,
}

/// Bones a muscle point can be fixed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    /// Scapula (with the glenoid implant).
    Scapula,
    /// Clavicle: attached rigidly to the scapula in the MoBL-ARMS rest pose (simplification).
    Clavicle,
    /// Humerus (with the humeral head).
    Humerus,
}

/// Coordinates of a point's `position_mm`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointFrame {
    /// glenosim frames (scapula ISB frame; humerus frame relative to the head centre).
    #[default]
    Glenosim,
    /// MoBL-ARMS 4.1 body frames, converted with the documented rest transform.
    MoblArms,
    /// Thoracoscapular-model (TSM) body frames: scapula points converted to the ISB axes of its
    /// aa/ts/ai markers with its GH centre on the seated head centre; humerus points (relative to
    /// its GH centre) as they are. Scapula and humerus only.
    Tsm,
}

/// A wrap surface of the joint-crossing segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WrapConfig {
    /// The implant's humeral head: sphere centred at the current head centre, radius = head
    /// radius + `radius_offset_mm` (tendon thickness, or for the deltoid the tuberosities and
    /// the muscle's own thickness). Moves with the head when it translates.
    HumeralHead {
        /// Added to the head radius, mm, ≥ 0 … any value giving a positive radius. Default 0.
        #[serde(default)]
        radius_offset_mm: f64,
    },
    /// An infinite cylinder fixed to a bone. The path wraps on the side its straight line
    /// passes (shortest way around).
    Cylinder {
        /// Bone the cylinder is fixed to (scapula or humerus).
        body: Body,
        /// A point of the axis, mm, in `frame`.
        centre_mm: [f64; 3],
        /// Axis direction (any length > 0), in `frame`.
        axis: [f64; 3],
        /// Radius, mm, > 0.
        radius_mm: f64,
        /// Coordinates of `centre_mm` and `axis`. Default `"glenosim"`.
        #[serde(default)]
        frame: PointFrame,
    },
}

/// Default specific tension, N/cm²: 33 N/cm², the ratio Fmax0/PCSA0 used for every muscle in
/// the EPFL shoulder model's data (Garner & Pandy PCSA values;
/// `shared/reference/pcsa_fmax_summary.csv`).
pub fn default_specific_tension_n_per_cm2() -> f64 {
    33.0
}

/// Errors of the muscle schema: what is wrong and which key or unit.
#[derive(Debug, Error, PartialEq)]
pub enum MuscleConfigError {
    /// The TOML text did not parse (message includes line and column).
    #[error("{source_name}: {message}")]
    Parse {
        /// File or origin of the text.
        source_name: String,
        /// Parser message with line/column and snippet.
        message: String,
    },
    /// Two units share a name.
    #[error("muscle unit name '{name}' appears twice in [[muscle]]")]
    DuplicateName {
        /// The repeated name.
        name: String,
    },
    /// `[muscles] remove` names a unit that is not there.
    #[error("[muscles] remove: no muscle unit named '{name}' (known: {known})")]
    UnknownRemoved {
        /// The unknown name.
        name: String,
        /// Comma-separated known names.
        known: String,
    },
    /// Nothing is left.
    #[error("no muscle units left after [muscles] include_defaults/remove")]
    NoUnits,
    /// A value of a `[[muscle]]` table is invalid.
    #[error("muscle '{unit}', key {key}: {message}")]
    Invalid {
        /// Unit name.
        unit: String,
        /// Key inside the unit's table.
        key: String,
        /// What is wrong.
        message: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MuscleFile {
    #[serde(default)]
    muscle: Vec<MuscleUnitConfig>,
}

/// Parse a TOML text holding `[[muscle]]` tables (the format of data/muscles_default.toml).
pub fn parse_muscle_tables(text: &str, source_name: &str) -> Result<Vec<MuscleUnitConfig>, MuscleConfigError> {
    toml::from_str::<MuscleFile>(text)
        .map(|f| f.muscle)
        .map_err(|e| MuscleConfigError::Parse { source_name: source_name.to_string(), message: e.to_string() })
}

/// The default units (data/muscles_default.toml, included in the binary).
pub fn default_muscles() -> Result<Vec<MuscleUnitConfig>, MuscleConfigError> {
    set_muscles(MuscleSet::default())
}

/// The units of a built-in set (included in the binary).
pub fn set_muscles(set: MuscleSet) -> Result<Vec<MuscleUnitConfig>, MuscleConfigError> {
    match set {
        MuscleSet::Tsm => parse_muscle_tables(DEFAULT_MUSCLES_TOML, "data/muscles_default.toml"),
        MuscleSet::MoblArms => parse_muscle_tables(MOBL_ARMS_MUSCLES_TOML, "data/muscles_mobl_arms.toml"),
    }
}

/// The units a scenario uses: the defaults (if `include_defaults`), each replaced by a
/// `[[muscle]]` table of the same name or followed by the new ones, minus `remove`.
pub fn resolve_muscle_units(
    muscles: &MusclesConfig,
    listed: &[MuscleUnitConfig],
) -> Result<Vec<MuscleUnitConfig>, MuscleConfigError> {
    for (i, u) in listed.iter().enumerate() {
        if listed[..i].iter().any(|v| v.name == u.name) {
            return Err(MuscleConfigError::DuplicateName { name: u.name.clone() });
        }
    }
    let mut units: Vec<MuscleUnitConfig> = if muscles.include_defaults { set_muscles(muscles.set)? } else { Vec::new() };
    for u in listed {
        match units.iter_mut().find(|v| v.name == u.name) {
            Some(slot) => *slot = u.clone(),
            None => units.push(u.clone()),
        }
    }
    for name in &muscles.remove {
        match units.iter().position(|u| &u.name == name) {
            Some(i) => {
                units.remove(i);
            }
            None => {
                let known = units.iter().map(|u| u.name.as_str()).collect::<Vec<_>>().join(", ");
                return Err(MuscleConfigError::UnknownRemoved { name: name.clone(), known });
            }
        }
    }
    if units.is_empty() {
        return Err(MuscleConfigError::NoUnits);
    }
    Ok(units)
}

fn bad(unit: &str, key: &str, message: impl Into<String>) -> MuscleConfigError {
    MuscleConfigError::Invalid { unit: unit.to_string(), key: key.to_string(), message: message.into() }
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn point_on_scapula(unit: &str, key: &str, p: &PointConfig) -> Result<Vector3<f64>, MuscleConfigError> {
    let v = Vector3::from(p.position_mm);
    match (p.body, p.frame) {
        (Body::Scapula, PointFrame::Glenosim) => Ok(v),
        (Body::Scapula, PointFrame::MoblArms) => Ok(scapula_point_from_mobl(v)),
        (Body::Scapula, PointFrame::Tsm) => Ok(scapula_point_from_tsm(v)),
        (Body::Clavicle, PointFrame::MoblArms) => Ok(clavicle_point_from_mobl(v)),
        (Body::Clavicle, PointFrame::Tsm) => Err(bad(
            unit,
            key,
            "clavicle points cannot be given in frame = \"tsm\"; convert them to the TSM scapula frame at a pose \
             and give them on the scapula",
        )),
        (Body::Clavicle, PointFrame::Glenosim) => Err(bad(
            unit,
            key,
            "clavicle points can only be given in frame = \"mobl_arms\" (glenosim has no clavicle frame); \
             give the point on the scapula instead",
        )),
        (Body::Humerus, _) => Err(bad(unit, key, "expected a scapula or clavicle point here")),
    }
}

/// The domain unit of a `[[muscle]]` table (points converted to glenosim frames, every value
/// checked); `passive_force` from `[muscles]`.
pub fn muscle_unit(cfg: &MuscleUnitConfig, passive_force: bool) -> Result<MuscleUnit, MuscleConfigError> {
    let name = cfg.name.as_str();
    if name.trim().is_empty() {
        return Err(bad("(unnamed)", "name", "a muscle unit needs a non-empty name"));
    }
    let all = std::iter::once(("origin".to_string(), &cfg.origin))
        .chain(cfg.via.iter().enumerate().map(|(i, p)| (format!("via[{i}]"), p)))
        .chain(std::iter::once(("insertion".to_string(), &cfg.insertion)));
    let mut scapula_points_mm = Vec::new();
    let mut humerus_points_mm = Vec::new();
    for (key, p) in all {
        if !finite3(p.position_mm) {
            return Err(bad(name, &format!("{key}.position_mm"), "coordinates must be finite"));
        }
        match p.body {
            Body::Humerus => humerus_points_mm.push(Vector3::from(p.position_mm)),
            _ => {
                if !humerus_points_mm.is_empty() {
                    return Err(bad(
                        name,
                        &key,
                        "a scapula/clavicle point after a humerus point: order via points from origin to insertion, \
                         scapula side first (the path crosses the joint once)",
                    ));
                }
                scapula_points_mm.push(point_on_scapula(name, &key, p)?);
            }
        }
    }
    if cfg.origin.body == Body::Humerus {
        return Err(bad(name, "origin.body", "the origin must be on the scapula or the clavicle"));
    }
    if cfg.insertion.body != Body::Humerus {
        return Err(bad(name, "insertion.body", "the insertion must be on the humerus"));
    }
    if cfg.wrap.len() > 1 {
        return Err(bad(name, "wrap", "at most one wrap surface per unit (on the joint-crossing segment)"));
    }
    let wrap = match cfg.wrap.first() {
        None => None,
        Some(WrapConfig::HumeralHead { radius_offset_mm }) => {
            if !radius_offset_mm.is_finite() {
                return Err(bad(name, "wrap[0].radius_offset_mm", "must be finite"));
            }
            Some(WrapSurface::HumeralHead { radius_offset_mm: *radius_offset_mm })
        }
        Some(WrapConfig::Cylinder { body, centre_mm, axis, radius_mm, frame }) => {
            if !(finite3(*centre_mm) && finite3(*axis)) {
                return Err(bad(name, "wrap[0]", "centre_mm and axis must be finite"));
            }
            let a = Vector3::from(*axis);
            if a.norm() < 1e-12 {
                return Err(bad(name, "wrap[0].axis", "the axis must not be zero"));
            }
            if !(radius_mm.is_finite() && *radius_mm > 0.0) {
                return Err(bad(name, "wrap[0].radius_mm", format!("{radius_mm} must be > 0")));
            }
            let c = Vector3::from(*centre_mm);
            let (bone, centre, axis) = match (body, frame) {
                (Body::Humerus, _) => (Bone::Humerus, c, a),
                (Body::Scapula, PointFrame::Glenosim) => (Bone::Scapula, c, a),
                (Body::Scapula, PointFrame::MoblArms) => (Bone::Scapula, scapula_point_from_mobl(c), scapula_vector_from_mobl(a)),
                (Body::Scapula, PointFrame::Tsm) => (Bone::Scapula, scapula_point_from_tsm(c), scapula_vector_from_tsm(a)),
                (Body::Clavicle, PointFrame::MoblArms) => (Bone::Scapula, clavicle_point_from_mobl(c), clavicle_vector_from_mobl(a)),
                (Body::Clavicle, PointFrame::Glenosim | PointFrame::Tsm) => {
                    return Err(bad(name, "wrap[0].frame", "clavicle surfaces need frame = \"mobl_arms\""))
                }
            };
            Some(WrapSurface::Cylinder { bone, centre_mm: centre, axis: axis.normalize(), radius_mm: *radius_mm })
        }
    };
    let positive = [
        ("pcsa_cm2", cfg.pcsa_cm2),
        ("specific_tension_n_per_cm2", cfg.specific_tension_n_per_cm2),
        ("optimal_fibre_length_mm", cfg.optimal_fibre_length_mm),
    ];
    for (key, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(name, key, format!("{v} must be a finite number > 0")));
        }
    }
    if !(cfg.tendon_slack_length_mm.is_finite() && cfg.tendon_slack_length_mm >= 0.0) {
        return Err(bad(name, "tendon_slack_length_mm", format!("{} must be ≥ 0", cfg.tendon_slack_length_mm)));
    }
    if !(cfg.pennation_deg.is_finite() && (0.0..90.0).contains(&cfg.pennation_deg)) {
        return Err(bad(name, "pennation_deg", format!("{} must be in [0, 90)", cfg.pennation_deg)));
    }
    if let ForceLength::Thelen2003 { shape_factor } = cfg.force_length {
        if !(shape_factor.is_finite() && shape_factor > 0.0) {
            return Err(bad(name, "force_length.shape_factor", format!("{shape_factor} must be > 0")));
        }
    }
    Ok(MuscleUnit {
        name: name.to_string(),
        scapula_points_mm,
        humerus_points_mm,
        wrap,
        pcsa_cm2: cfg.pcsa_cm2,
        specific_tension_n_per_cm2: cfg.specific_tension_n_per_cm2,
        optimal_fibre_length_mm: cfg.optimal_fibre_length_mm,
        tendon_slack_length_mm: cfg.tendon_slack_length_mm,
        pennation_deg: cfg.pennation_deg,
        force_length: cfg.force_length,
        passive_force,
    })
}

/// The units of a scenario: defaults and `[[muscle]]` tables merged, `remove` applied, built.
pub fn muscle_units(muscles: &MusclesConfig, listed: &[MuscleUnitConfig]) -> Result<Vec<MuscleUnit>, MuscleConfigError> {
    resolve_muscle_units(muscles, listed)?
        .iter()
        .map(|c| muscle_unit(c, muscles.passive_force))
        .collect()
}

/// The default units (data/muscles_default.toml, the thoracoscapular-model set), passive force off.
pub fn default_units() -> Result<Vec<MuscleUnit>, MuscleConfigError> {
    muscle_units(&MusclesConfig::default(), &[])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit names of a set, in order.
    fn names(units: &[MuscleUnitConfig]) -> Vec<&str> {
        units.iter().map(|u| u.name.as_str()).collect()
    }

    const SUBSCAPULARIS: [&str; 3] = ["subscapularis_superior", "subscapularis_middle", "subscapularis_inferior"];
    const DELTOID: [&str; 3] = ["deltoid_anterior", "deltoid_middle", "deltoid_posterior"];

    #[test]
    fn default_file_has_the_eleven_tsm_units_in_order() {
        let cuff = ["supraspinatus_anterior", "supraspinatus_posterior", "infraspinatus_superior", "infraspinatus_inferior", "teres_minor"];
        assert_eq!(names(&default_muscles().unwrap()), [&SUBSCAPULARIS[..], &cuff, &DELTOID].concat());
    }

    #[test]
    fn mobl_arms_set_keeps_its_ten_units() {
        let cfg = MusclesConfig { set: MuscleSet::MoblArms, ..Default::default() };
        let cuff = ["supraspinatus", "infraspinatus_superior", "infraspinatus_middle", "infraspinatus_inferior"];
        assert_eq!(names(&resolve_muscle_units(&cfg, &[]).unwrap()), [&SUBSCAPULARIS[..], &cuff, &DELTOID].concat());
    }

    #[test]
    fn remove_takes_units_out_and_unknown_names_are_errors() {
        let cfg = MusclesConfig { remove: vec!["supraspinatus_anterior".into()], ..Default::default() };
        let units = resolve_muscle_units(&cfg, &[]).unwrap();
        assert_eq!(units.len(), 10);
        assert!(units.iter().all(|u| u.name != "supraspinatus_anterior"));
        let cfg = MusclesConfig { remove: vec!["supraspinatis".into()], ..Default::default() };
        let e = resolve_muscle_units(&cfg, &[]).unwrap_err();
        assert!(e.to_string().contains("supraspinatis"), "{e}");
    }

    #[test]
    fn listed_unit_replaces_default_of_same_name() {
        let mut u = default_muscles().unwrap()[3].clone();
        u.pcsa_cm2 = 1.0;
        let units = resolve_muscle_units(&MusclesConfig::default(), &[u.clone()]).unwrap();
        assert_eq!(units.len(), 11);
        assert_eq!(units[3], u);
        let e = resolve_muscle_units(&MusclesConfig::default(), &[u.clone(), u]).unwrap_err();
        assert!(matches!(e, MuscleConfigError::DuplicateName { .. }));
    }

    #[test]
    fn unknown_keys_in_a_muscle_table_are_refused() {
        let text = r#"
[[muscle]]
name = "x"
origin = { body = "scapula", position_mm = [0.0, 0.0, 0.0] }
insertion = { body = "humerus", position_mm = [0.0, 0.0, 30.0] }
pcsa_cm2 = 1.0
optimal_fibre_length_mm = 50.0
tendon_slack_length_mm = 20.0
max_force = 3.0
"#;
        let e = parse_muscle_tables(text, "test.toml").unwrap_err();
        assert!(e.to_string().contains("max_force") && e.to_string().contains("test.toml"), "{e}");
    }

    #[test]
    fn bad_unit_tables_name_unit_and_key() {
        let unit = |name: &str| default_muscles().unwrap().into_iter().find(|u| u.name == name).unwrap();
        let mut cfg = unit("supraspinatus_anterior");
        cfg.pcsa_cm2 = -1.0;
        let e = muscle_unit(&cfg, false).unwrap_err().to_string();
        assert!(e.contains("supraspinatus_anterior") && e.contains("pcsa_cm2"), "{e}");
        let mut cfg = unit("deltoid_middle"); // one scapula via point
        cfg.via[0].body = Body::Humerus;
        cfg.via.push(cfg.origin.clone());
        let e = muscle_unit(&cfg, false).unwrap_err().to_string();
        assert!(e.contains("via[1]"), "{e}");
        let mut cfg = unit("supraspinatus_anterior");
        cfg.insertion.body = Body::Scapula;
        assert!(muscle_unit(&cfg, false).unwrap_err().to_string().contains("insertion"));
    }
}
