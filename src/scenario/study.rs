//! `[study]`: a parametric study, the full product of scenario keys varied over lists of
//! values. Knows nothing of solving: it turns one scenario file into its variants, each a
//! whole, validated scenario, and finds every bad `vary` entry before anything runs.
//!
//! ```toml
//! [study]
//! vary."implant.glenoid_radius_mm" = [27.0, 30.0, 33.0, 36.0]
//! vary."muscles.remove" = [[], ["supraspinatus"]]
//! ```
//!
//! Keys are dotted paths into the scenario's tables (`implant.version_deg`,
//! `sharing.stability.half_angle_deg`, `sharing.emg.untracked`). Variants are numbered in the
//! order of nested loops over the keys as written, the first key varying slowest.

use serde::{Deserialize, Serialize};

use super::{LoadedScenario, Scenario, ScenarioError};

/// `[study]` as written.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Dotted scenario key → the list of values it takes.
    pub vary: toml::Table,
}

/// One variant of a study: which values it takes and the whole scenario they make.
#[derive(Debug, Clone)]
pub struct Variant {
    /// 0-based position in the product.
    pub index: usize,
    /// (dotted key, value) for every varied key, in the order of `[study] vary`.
    pub values: Vec<(String, toml::Value)>,
    /// The variant's scenario (no `[study]`), validated; relative paths resolve against the
    /// study file's directory.
    pub loaded: LoadedScenario,
}

impl Variant {
    /// `v001`, `v002`, …: the variant's directory name.
    pub fn id(&self) -> String {
        format!("v{:03}", self.index + 1)
    }

    /// `glenoid_radius_mm = 27, remove = [supraspinatus]`: the last part of each key.
    pub fn label(&self) -> String {
        self.values.iter().map(|(k, v)| format!("{} = {}", short_key(k), value_text(v))).collect::<Vec<_>>().join(", ")
    }
}

/// The last part of a dotted key (`implant.version_deg` → `version_deg`).
pub fn short_key(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// A value as a short text: numbers and strings bare, arrays in brackets.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => format!("[{}]", a.iter().map(value_text).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

/// Sets the dotted `key` of `tree` to `value`, creating tables on the way. Errors if the path
/// goes through a value that is not a table.
fn set_dotted(tree: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("is not a dotted key like \"implant.thickness_mm\"".into());
    }
    let mut table = tree;
    for (depth, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(format!("names no scenario key: `{}` holds a value, not a table", parts[..=depth].join("."))),
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// The first proper prefix of a dotted key that holds a value (not a table) in `tree`.
fn value_prefix(tree: &toml::Table, key: &str) -> Option<String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = tree;
    for depth in 0..parts.len().saturating_sub(1) {
        match table.get(parts[depth]) {
            Some(toml::Value::Table(t)) => table = t,
            Some(_) => return Some(parts[..=depth].join(".")),
            None => return None,
        }
    }
    None
}

/// The scenario a tree makes, or serde's reason why not.
fn scenario_of(tree: &toml::Table) -> Result<Scenario, String> {
    toml::Value::Table(tree.clone()).try_into::<Scenario>().map_err(|e| e.to_string().trim().to_string())
}

/// The variants of a scenario with `[study]` (the full product of its `vary` lists), each
/// validated. Every `vary` entry is checked first on its own, so a key that names no
/// scenario key or a value of the wrong type is reported with the key it was given under.
pub fn plan(loaded: &LoadedScenario) -> Result<Vec<Variant>, ScenarioError> {
    let Some(spec) = &loaded.scenario.study else { return Ok(Vec::new()) };
    let invalid = |key: String, message: String| ScenarioError::Invalid { file: loaded.path.clone(), key, message };
    if spec.vary.is_empty() {
        return Err(invalid("study.vary".into(), "lists no key to vary: add e.g. vary.\"implant.thickness_mm\" = [3.0, 4.0]".into()));
    }
    if loaded.scenario.load.is_some() {
        return Err(invalid("study".into(), "a study varies the abduction study; this scenario has [load] (a contact study)".into()));
    }
    let mut base = loaded.raw.clone();
    base.remove("study");
    // The scenario with its defaults, to tell tables from values along a key's path.
    let resolved: toml::Table = toml::Table::try_from(&loaded.scenario).unwrap_or_default();
    let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
    for (key, values) in &spec.vary {
        let name = format!("study.vary.\"{key}\"");
        let values = match values {
            toml::Value::Array(a) if !a.is_empty() => a.clone(),
            toml::Value::Array(_) => return Err(invalid(name, "must list at least one value".into())),
            other => return Err(invalid(name, format!("must be a list of values, e.g. [1.0, 2.0], got {other}"))),
        };
        if key == "study" || key.starts_with("study.") {
            return Err(invalid(name, "cannot vary the study itself".into()));
        }
        if let Some(prefix) = value_prefix(&resolved, key) {
            return Err(invalid(name, format!("names no scenario key: `{prefix}` holds a value, not a table")));
        }
        for (i, value) in values.iter().enumerate() {
            let mut tree = base.clone();
            set_dotted(&mut tree, key, value.clone()).map_err(|m| invalid(name.clone(), m))?;
            if let Err(reason) = scenario_of(&tree) {
                let message = if reason.contains("unknown field") {
                    format!("names no scenario key ({reason})")
                } else {
                    format!("value {} (#{} in the list) does not fit the key: {reason}", value_text(value), i + 1)
                };
                return Err(invalid(name, message));
            }
        }
        axes.push((key.clone(), values));
    }
    let total: usize = axes.iter().map(|(_, v)| v.len()).product();
    let mut variants = Vec::with_capacity(total);
    for index in 0..total {
        // Mixed-radix digits of `index`, the first key the most significant.
        let mut rest = index;
        let mut picks = vec![0; axes.len()];
        for (a, (_, values)) in axes.iter().enumerate().rev() {
            picks[a] = rest % values.len();
            rest /= values.len();
        }
        let values: Vec<(String, toml::Value)> = axes.iter().zip(&picks).map(|((k, v), &p)| (k.clone(), v[p].clone())).collect();
        let mut tree = base.clone();
        for (k, v) in &values {
            set_dotted(&mut tree, k, v.clone()).map_err(|m| invalid(format!("study.vary.\"{k}\""), m))?;
        }
        let mut scenario = scenario_of(&tree).map_err(|m| invalid("study.vary".into(), m))?;
        scenario.fill_unit_defaults();
        let variant_loaded = LoadedScenario { path: loaded.path.clone(), scenario, raw: tree };
        let variant = Variant { index, values, loaded: variant_loaded };
        variant.loaded.validate().map_err(|e| {
            invalid("study.vary".into(), format!("variant {} ({}): {}", variant.id(), variant.label(), loaded.without_file_prefix(&e.to_string())))
        })?;
        variants.push(variant);
    }
    Ok(variants)
}

/// A fingerprint of a study plan (FNV-1a, 64 bit, over every variant's resolved scenario):
/// shards of one study carry the same one, so `merge` can refuse slices of different studies.
pub fn fingerprint(variants: &[Variant]) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for v in variants {
        for byte in v.loaded.resolved_toml().bytes().chain(std::iter::once(0)) {
            hash ^= byte as u64;
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{hash:016x}")
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn parse(text: &str) -> Result<LoadedScenario, ScenarioError> {
        LoadedScenario::from_str(text, Path::new("study.toml"))
    }

    #[test]
    fn the_product_of_the_lists_in_file_order() {
        let loaded = parse(
            "[study]\nvary.\"implant.glenoid_radius_mm\" = [27.0, 30.0, 33.0]\nvary.\"muscles.remove\" = [[], [\"supraspinatus\"]]\n",
        )
        .unwrap();
        let variants = plan(&loaded).unwrap();
        assert_eq!(variants.len(), 6);
        assert_eq!(variants[0].loaded.scenario.implant.glenoid_radius_mm, 27.0);
        assert!(variants[0].loaded.scenario.muscles.remove.is_empty());
        assert_eq!(variants[1].loaded.scenario.muscles.remove, vec!["supraspinatus".to_string()]);
        assert_eq!(variants[5].loaded.scenario.implant.glenoid_radius_mm, 33.0);
        assert_eq!(variants[5].id(), "v006");
        assert_eq!(variants[5].label(), "glenoid_radius_mm = 33, remove = [supraspinatus]");
        assert!(variants.iter().all(|v| v.loaded.scenario.study.is_none()));
        assert_ne!(fingerprint(&variants), fingerprint(&variants[..5]));
    }

    #[test]
    fn a_key_naming_nothing_or_a_wrong_value_is_an_error_naming_the_key() {
        for (text, needle) in [
            ("[study]\nvary.\"implant.glenoid_radiusmm\" = [27.0]\n", "names no scenario key"),
            ("[study]\nvary.\"nothing.at_all\" = [1.0]\n", "names no scenario key"),
            ("[study]\nvary.\"implant.thickness_mm.x\" = [1.0]\n", "names no scenario key"),
            ("[study]\nvary.\"implant.thickness_mm\" = [4.0, \"thick\"]\n", "#2"),
            ("[study]\nvary.\"muscles.remove\" = [\"supraspinatus\"]\n", "does not fit"),
            ("[study]\nvary.\"implant.thickness_mm\" = []\n", "at least one value"),
            ("[study]\nvary.\"implant.thickness_mm\" = 4.0\n", "list of values"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            let key = text.split('"').nth(1).unwrap();
            assert!(e.contains(&format!("study.vary.\"{key}\"")), "{text}: {e}");
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn a_variant_that_breaks_a_rule_is_named() {
        let e = parse("[study]\nvary.\"implant.glenoid_radius_mm\" = [30.0, 22.0]\n").unwrap_err().to_string();
        assert!(e.contains("v002") && e.contains("glenoid_radius_mm = 22") && e.contains("implant.head_radius_mm"), "{e}");
    }
}
