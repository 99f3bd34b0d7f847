//! Schema of the `[motion]` section: a measured motion instead of the `[kinematics]` sweep
//! (docs/MODEL.md §5.1, §5.2).
//!
//! ```toml
//! [motion]
//! file = "../data/thoracoscapular/ABD21.mot"            # .mot/.sto (with `model`) or a CSV of ISB angles
//! model = "../data/thoracoscapular/TSM_subject_2kgWeight.osim"   # the .osim the coordinates belong to
//! every = 1                                              # keep every N-th frame of the window
//! # start_s = 0.5                                        # first time kept, s (default: the file's first)
//! # end_s = 3.0                                          # last time kept, s (default: the file's last)
//! filter_cutoff_hz = 6.0                                 # low-pass of the coordinates before differentiation
//! hand_mass_kg = 0.0                                     # a mass moving with the hand: weight and inertia
//! # body_mass_kg = 64.0                                  # the subject's mass, for joint forces in BW (kg)
//! phases = "split_at_peak_elevation"                     # or [[motion.phase]] tables:
//! # [[motion.phase]]
//! # name = "raise"
//! # start_s = 0.0
//! # end_s = 2.1
//! # emg_validation_file = "emg_over_time.csv"          # optional: EMG to compare activations with (time_s + units)
//! # emg_max_lag_s = 0.2                                 # lag window of r_max, s
//! ```
//!
//! Defaults: `every = 1`, the whole file, `filter_cutoff_hz = 6` (Winter 2009, Biomechanics and
//! Motor Control of Human Movement, 4th ed., §3.4: about 6 Hz for the
//! kinematics of the limbs in everyday movements; [`DEFAULT_FILTER_CUTOFF_HZ`]), `hand_mass_kg = 0`, phases split at the
//! frame of peak humerothoracic elevation (`raise` up to it, `lower` after it), no EMG
//! validation, `emg_max_lag_s = 0.2` ([`DEFAULT_EMG_MAX_LAG_S`]), `body_mass_kg` estimated from the
//! model's upper-arm and forearm bodies (`motion::dynamics::body_mass_from_arm_kg`; a `.csv` motion:
//! the sweep's 75 kg). A scenario has
//! `[kinematics]` or `[motion]`, not both. A `.csv` motion of ISB angles has no model, so no
//! segment inertia: its loads are the sweep's (the straight arm's weight, [`CSV_ARM_MASS_KG`])
//! plus the hand mass's weight, quasi-static.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Low-pass cut-off of the coordinates, Hz: Winter 2009 (Biomechanics and Motor Control of Human Movement, 4th ed., §3.4; docs/MODEL.md §13), limb kinematics.
pub const DEFAULT_FILTER_CUTOFF_HZ: f64 = 6.0;

/// Whole-arm mass of a `.csv` motion (no model to take it from), kg: `[kinematics] arm_mass_kg`'s default.
pub const CSV_ARM_MASS_KG: f64 = 3.75;

/// `[motion]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// The motion: an OpenSim `.mot`/`.sto` of the model's coordinates or a `.csv` of ISB angles;
    /// relative to the scenario file.
    pub file: PathBuf,
    /// The `.osim` model of a `.mot`/`.sto` (required for them, refused for a `.csv`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// Keep every N-th frame of the window (≥ 1). Default 1.
    #[serde(default = "default_every")]
    pub every: usize,
    /// First time kept, s. Default: the file's first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_s: Option<f64>,
    /// Last time kept, s. Default: the file's last.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
    /// Cut-off of the zero-lag low-pass applied to the coordinates before they are
    /// differentiated, Hz. Default [`DEFAULT_FILTER_CUTOFF_HZ`].
    #[serde(default = "default_cutoff")]
    pub filter_cutoff_hz: f64,
    /// A mass that moves with the hand (at the hand's centre of mass): its weight and its
    /// d'Alembert force join the loads, kg. Default 0. (The shared `TSM_subject_2kgWeight.osim`
    /// already has its 2 kg in the hand body: leave this at 0 with it.)
    #[serde(default)]
    pub hand_mass_kg: f64,
    /// The subject's body mass, kg: the BW of joint forces in body weights. Default: estimated from
    /// the model's humerus, ulna and radius as fractions of body mass (Winter's tables; the hand is
    /// left out because a hand load is often put into the hand body, as in the 2 kg model), or for
    /// a `.csv` motion the sweep's 3.75 kg arm / 0.05 = 75 kg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_mass_kg: Option<f64>,
    /// How the motion is cut into phases for the work: `split_at_peak_elevation` (the default when
    /// no `[[motion.phase]]` is given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phases: Option<PhaseRule>,
    /// Phases by time (instead of `phases`): name, start_s, end_s.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phase: Vec<PhaseConfig>,
    /// A time-indexed EMG table (`time_s` + one column per unit, fractions of MVC) to compare the
    /// model's activations with, never an input to the sharing; it must cover the frames kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emg_validation_file: Option<PathBuf>,
    /// Largest lag of the cross-correlation r_max, s. Default [`DEFAULT_EMG_MAX_LAG_S`].
    #[serde(default = "default_max_lag")]
    pub emg_max_lag_s: f64,
}

/// Window of lags for r_max, s: twice the longest electromechanical delay of skeletal muscle
/// (30–100 ms, Cavanagh & Komi 1979, Eur J Appl Physiol 42:159), so that a model activity leading
/// or lagging the EMG by that delay is found inside the window.
pub const DEFAULT_EMG_MAX_LAG_S: f64 = 0.2;

fn default_max_lag() -> f64 {
    DEFAULT_EMG_MAX_LAG_S
}

/// A rule that finds the phases from the motion itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseRule {
    /// `raise` from the first frame to the frame of peak humerothoracic elevation, `lower` after it.
    SplitAtPeakElevation,
}

/// `[[motion.phase]]`: a named time interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseConfig {
    pub name: String,
    pub start_s: f64,
    pub end_s: f64,
}

fn default_every() -> usize {
    1
}

fn default_cutoff() -> f64 {
    DEFAULT_FILTER_CUTOFF_HZ
}

impl MotionConfig {
    /// The default phase rule filled in when no phase is given (what `glenosim check` prints).
    pub fn resolve_defaults(&mut self) {
        if self.phase.is_empty() && self.phases.is_none() {
            self.phases = Some(PhaseRule::SplitAtPeakElevation);
        }
    }

    /// Checks the values that need no file: `(key, message)` of the first problem.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |key: &str, m: String| Err((format!("motion.{key}"), m));
        if self.every == 0 {
            return bad("every", "must be at least 1".into());
        }
        if !(self.filter_cutoff_hz.is_finite() && self.filter_cutoff_hz > 0.0) {
            return bad("filter_cutoff_hz", format!("must be a positive frequency (Hz), got {}", self.filter_cutoff_hz));
        }
        if !(self.hand_mass_kg.is_finite() && self.hand_mass_kg >= 0.0) {
            return bad("hand_mass_kg", format!("must be a finite mass ≥ 0 (kg), got {}", self.hand_mass_kg));
        }
        if let Some(m) = self.body_mass_kg {
            if !(m.is_finite() && m > 0.0) {
                return bad("body_mass_kg", format!("must be a positive mass (kg), got {m}"));
            }
        }
        for (key, v) in [("start_s", self.start_s), ("end_s", self.end_s)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return bad(key, "must be a finite time (s)".into());
            }
        }
        if let (Some(a), Some(b)) = (self.start_s, self.end_s) {
            if b <= a {
                return bad("end_s", format!("{b} s must be after start_s = {a} s"));
            }
        }
        if !(self.emg_max_lag_s.is_finite() && self.emg_max_lag_s >= 0.0) {
            return bad("emg_max_lag_s", format!("must be a finite time ≥ 0 (s), got {}", self.emg_max_lag_s));
        }
        if !self.phase.is_empty() && self.phases.is_some() {
            return bad("phases", "give either `phases = \"split_at_peak_elevation\"` or [[motion.phase]] tables, not both".into());
        }
        for (i, p) in self.phase.iter().enumerate() {
            if !(p.start_s.is_finite() && p.end_s.is_finite() && p.end_s > p.start_s) {
                return bad(&format!("phase[{i}]"), format!("`{}`: end_s ({} s) must be a finite time after start_s ({} s)", p.name, p.end_s, p.start_s));
            }
            if self.phase[..i].iter().any(|q| q.name == p.name) {
                return bad(&format!("phase[{i}].name"), format!("`{}` names two phases", p.name));
            }
        }
        Ok(())
    }
}
