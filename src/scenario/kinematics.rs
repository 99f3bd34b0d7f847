//! Schema of the `[kinematics]` section: which arm poses a study visits and how the scapula
//! moves with the arm, plus the arm's own load.
//!
//! ```toml
//! [kinematics]
//! elevation_deg = { from = 0.0, to = 150.0, step = 1.0 }   # humerothoracic elevation sweep
//! plane_of_elevation_deg = 34.45                          # 0 = frontal plane (abduction), 90 = sagittal (flexion)
//! axial_rotation_deg = 0.0                                # humeral axial rotation, + internal
//! rhythm = { kind = "mcclure2001", outside_range = "linear" }
//! # rhythm = { kind = "ratio", gh_to_st_ratio = 2.0 }     # Inman et al. 1944, 2:1
//! # rhythm = { kind = "csv", path = "my_rhythm.csv" }     # columns: see geometry::rhythm
//! arm_mass_kg = 3.75
//! hand_load_n = 0.0
//! ```
//!
//! The schema and its documented defaults live here, and the building of the domain type
//! `geometry::Kinematics` from it ([`KinematicsConfig::kinematics`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::geometry::rhythm::OutsideRange;
use crate::geometry::frames::REST_INTERNAL_ROTATION_DEG;
use crate::geometry::{sweep_angles_deg, GeometryError, Kinematics, ScapularRhythm};
use crate::input::rhythm_csv;

/// `[kinematics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicsConfig {
    /// Humerothoracic elevation sweep, degrees (ISB Y-X'-Y'' elevation angle of the humerus
    /// relative to the thorax). Default [`default_elevation_deg`]: 0 to 150 in 1° steps.
    #[serde(default = "default_elevation_deg")]
    pub elevation_deg: SweepDeg,
    /// Plane of elevation, degrees, measured about the thorax's vertical axis from the frontal
    /// plane towards anterior (0 = abduction in the frontal plane, 90 = forward flexion).
    /// Default [`default_plane_of_elevation_deg`]: the scapular plane.
    #[serde(default = "default_plane_of_elevation_deg")]
    pub plane_of_elevation_deg: f64,
    /// Humeral axial rotation, degrees, + internal, relative to the neutral rotation of the
    /// MoBL-ARMS model's hanging arm. Default 0.
    #[serde(default)]
    pub axial_rotation_deg: f64,
    /// Scapular rhythm: the scapula's orientation as a function of humerothoracic elevation.
    /// Default [`default_rhythm`]: McClure et al. 2001 with linear extrapolation.
    #[serde(default = "default_rhythm")]
    pub rhythm: RhythmConfig,
    /// Mass of the whole arm (upper arm, forearm, hand), kg. Default [`default_arm_mass_kg`].
    #[serde(default = "default_arm_mass_kg")]
    pub arm_mass_kg: f64,
    /// Weight held in the hand, N (a force along gravity at the hand; negative pushes up).
    /// Default 0.
    #[serde(default)]
    pub hand_load_n: f64,
}

impl Default for KinematicsConfig {
    fn default() -> Self {
        Self {
            elevation_deg: default_elevation_deg(),
            plane_of_elevation_deg: default_plane_of_elevation_deg(),
            axial_rotation_deg: 0.0,
            rhythm: default_rhythm(),
            arm_mass_kg: default_arm_mass_kg(),
            hand_load_n: 0.0,
        }
    }
}

impl KinematicsConfig {
    /// The study's kinematics: the sweep's angles, the rhythm (a CSV path relative to
    /// `base_dir`, the scenario's folder), the plane, rotation and loads of the arm.
    pub fn kinematics(&self, base_dir: &Path) -> Result<Kinematics, GeometryError> {
        let sweep = &self.elevation_deg;
        Kinematics::new(
            sweep_angles_deg(sweep.from, sweep.to, sweep.step)?,
            self.plane_of_elevation_deg,
            self.axial_rotation_deg,
            self.rhythm.rhythm(base_dir)?,
            self.arm_mass_kg,
            self.hand_load_n,
        )
    }
}

impl RhythmConfig {
    /// The scapular rhythm this table names; a CSV path is relative to `base_dir`.
    pub fn rhythm(&self, base_dir: &Path) -> Result<ScapularRhythm, GeometryError> {
        match self {
            RhythmConfig::Mcclure2001 { outside_range } => rhythm_csv::mcclure2001(*outside_range),
            RhythmConfig::Ratio { gh_to_st_ratio } => ScapularRhythm::constant_ratio(*gh_to_st_ratio),
            RhythmConfig::Csv { path, outside_range } => rhythm_csv::read_path(&base_dir.join(path), *outside_range),
        }
    }
}

/// An inclusive sweep `from, from + step, …, to`, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDeg {
    /// First angle, degrees.
    pub from: f64,
    /// Last angle, degrees (included when the steps land on it within 1e-9°).
    pub to: f64,
    /// Step, degrees, > 0.
    pub step: f64,
}

/// How the scapula moves with the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RhythmConfig {
    /// The bone-pin table of McClure et al. 2001 (JSES 10:269), shipped as
    /// `data/scapular_rhythm_mcclure2001.csv`; covers 10.775–147.11° of elevation.
    Mcclure2001 {
        /// What to do at elevations outside the table. Default [`default_outside_range`]
        /// (`"error"`) when the rhythm is written out; the built-in default rhythm uses
        /// `"linear"` (see [`default_rhythm`]).
        #[serde(default = "default_outside_range")]
        outside_range: OutsideRange,
    },
    /// A constant glenohumeral : scapulothoracic ratio (Inman et al. 1944: 2.0). The scapula
    /// upwardly rotates by θ / (1 + ratio) from its rest orientation, the other two angles stay.
    Ratio {
        /// Glenohumeral elevation over scapulothoracic upward rotation, > 0 (dimensionless).
        gh_to_st_ratio: f64,
    },
    /// A user table (CSV): columns `humerothoracic_elevation_deg`, `internal_rotation_deg`,
    /// `upward_rotation_deg`, `posterior_tilt_deg` (ISB Y-X'-Z'' for a right scapula, signs
    /// anatomical: + internal, + upward, + posterior); `#` starts a comment line.
    Csv {
        /// Path of the CSV file, relative to the scenario file's folder.
        path: String,
        /// What to do at elevations outside the table. Default `"error"`.
        #[serde(default = "default_outside_range")]
        outside_range: OutsideRange,
    },
}

/// Default sweep: 0° to 150° of humerothoracic elevation in 1° steps (docs/MODEL.md §5).
pub fn default_elevation_deg() -> SweepDeg {
    SweepDeg { from: 0.0, to: 150.0, step: 1.0 }
}

/// Default plane of elevation, degrees: the scapular plane, taken as the scapula's resting
/// internal rotation in the McClure et al. 2001 table (34.45°, the table's first two rows
/// extrapolated to 0° elevation: 35.0 − 10.775 · (35.725 − 35.0) / (25 − 10.775)).
/// That number is `geometry::frames::REST_INTERNAL_ROTATION_DEG`, taken from there.
pub fn default_plane_of_elevation_deg() -> f64 {
    REST_INTERNAL_ROTATION_DEG
}

/// Default rhythm: McClure et al. 2001 bone-pin table, continued linearly outside its range
/// (10.775–147.11°) because the default sweep (0–150°) leaves it by 10.8° and 2.9°.
pub fn default_rhythm() -> RhythmConfig {
    RhythmConfig::Mcclure2001 { outside_range: OutsideRange::Linear }
}

/// Default outside-range behaviour of a rhythm written out in a scenario: an error.
pub fn default_outside_range() -> OutsideRange {
    OutsideRange::Error
}

/// Default arm mass, kg: 3.75 kg = 5.0 % of a 75 kg body (Winter, Biomechanics and Motor
/// Control of Human Movement; `shared/reference/arm_inertia.csv`), the reference model's value.
pub fn default_arm_mass_kg() -> f64 {
    3.75
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Wrapper {
        #[serde(default)]
        kinematics: KinematicsConfig,
    }

    #[test]
    fn missing_section_gives_documented_defaults() {
        let w: Wrapper = toml::from_str("").unwrap();
        assert_eq!(w.kinematics, KinematicsConfig::default());
        assert_eq!(w.kinematics.elevation_deg, SweepDeg { from: 0.0, to: 150.0, step: 1.0 });
        assert_eq!(w.kinematics.rhythm, RhythmConfig::Mcclure2001 { outside_range: OutsideRange::Linear });
    }

    #[test]
    fn written_rhythm_defaults_to_error_outside_range() {
        let w: Wrapper = toml::from_str("[kinematics]\nrhythm = { kind = \"mcclure2001\" }\n").unwrap();
        assert_eq!(w.kinematics.rhythm, RhythmConfig::Mcclure2001 { outside_range: OutsideRange::Error });
    }

    #[test]
    fn ratio_and_csv_rhythms_parse() {
        let w: Wrapper = toml::from_str(
            "[kinematics]\nelevation_deg = { from = 10.0, to = 20.0, step = 0.5 }\nrhythm = { kind = \"ratio\", gh_to_st_ratio = 2.0 }\n",
        )
        .unwrap();
        assert_eq!(w.kinematics.rhythm, RhythmConfig::Ratio { gh_to_st_ratio: 2.0 });
        let w: Wrapper = toml::from_str(
            "[kinematics]\nrhythm = { kind = \"csv\", path = \"r.csv\", outside_range = \"hold\" }\n",
        )
        .unwrap();
        assert_eq!(
            w.kinematics.rhythm,
            RhythmConfig::Csv { path: "r.csv".into(), outside_range: OutsideRange::Hold }
        );
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = toml::from_str::<Wrapper>("[kinematics]\nelevation = 3\n").unwrap_err();
        assert!(e.to_string().contains("elevation"), "{e}");
        let e = toml::from_str::<Wrapper>("[kinematics]\nrhythm = { kind = \"ratio\", ratio = 2.0 }\n").unwrap_err();
        assert!(e.to_string().contains("ratio"), "{e}");
    }

    #[test]
    fn default_config_gives_151_poses_and_written_mcclure_refuses_zero() {
        let k = KinematicsConfig::default().kinematics(Path::new(".")).unwrap();
        assert_eq!(k.poses().unwrap().len(), 151);
        let cfg = KinematicsConfig { rhythm: RhythmConfig::Mcclure2001 { outside_range: OutsideRange::Error }, ..KinematicsConfig::default() };
        let k = cfg.kinematics(Path::new(".")).unwrap();
        let e = k.poses().unwrap_err().to_string();
        assert!(e.contains("10.775"), "{e}");
    }
}
