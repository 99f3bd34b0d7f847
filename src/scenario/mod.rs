//! The scenario file: TOML schema, documented defaults and validation. Knows nothing of
//! solving.
//!
//! Every numeric key carries its unit in its name (mm, N, MPa, degrees). Unknown keys are
//! errors. Every default lives in one `Default` impl per table below; where the domain type a
//! table becomes has a `Default` of its own (`CapGeometry`, `MeshControls`, `NewtonSettings`,
//! `ContactSettings`, `ForceLength`), the table takes its values from it, so what an empty table
//! means is what the code does without one. The force sharing's defaults are the default study's
//! (`scenarios/tsa_abduction.toml`): they live here ([`SharingSpec::default`], [`EmgSpec::default`],
//! [`DEFAULT_EMG_MIN_ACTIVATION_BY_UNIT`], the bundled EMG table [`BUNDLED_EMG_CSV`]) and nowhere
//! else; `sharing` has no defaults of its own. `glenosim check` prints the fully resolved scenario. An empty file (whitespace and comments only) is
//! an error, not the default study. Relative paths inside a scenario (`implant.mesh`) are resolved
//! against the directory of the scenario file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use crate::sharing::settings::{EmgOutsideRange, SharingMethod};
use crate::contact::ContactSettings;
use crate::geometry::{GeometryError, HeadPlacement};
use crate::mesh::generator::{CapGeometry, MeshControls};
use crate::sharing::settings::{EmgSettings, SharingSettings};
use crate::scenario::muscles::resolve_muscle_units;
use crate::solve::NewtonSettings;
use crate::sharing::{HertzPatch, ImplantRim, QpAlgorithm, StabilityLimit, UntrackedTreatment};

pub mod kinematics;
pub mod motion;
pub mod muscles;
pub mod study;

/// A whole scenario, as read from its TOML file with defaults filled in.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(default)]
    pub implant: Implant,
    #[serde(default)]
    pub material: MaterialSpec,
    #[serde(default)]
    pub mesh: MeshSpec,
    /// Present: a contact study (a force applied to the head centre). Absent: the abduction
    /// study described by `[kinematics]`, `[muscles]`, `[[muscle]]` and `[sharing]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<HeadLoad>,
    #[serde(default)]
    pub kinematics: kinematics::KinematicsConfig,
    /// Present: a measured motion (`[motion]`, `motion::MotionConfig`) instead of the `[kinematics]`
    /// sweep; the two are exclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<motion::MotionConfig>,
    #[serde(default)]
    pub muscles: muscles::MusclesConfig,
    /// Muscle units added to (or replacing, by name) the default units of `[muscles] set`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub muscle: Vec<muscles::MuscleUnitConfig>,
    #[serde(default)]
    pub sharing: SharingSpec,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// Present: the humeral component's clearance to the glenoid's rim and the scapula, and muscle
    /// paths through the scapula, at every pose (`impingement`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impingement: Option<ImpingementSpec>,
    /// Present: a parametric study, every combination of the listed values of scenario keys
    /// (`study::plan`), each variant a whole abduction study.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<study::StudySpec>,
}

/// The implant: metal head on a polyethylene glenoid. The default is a generic implant
/// (the Aequalis CAD is not public): a spherical-cap layer of uniform thickness with an
/// elliptical rim.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Implant {
    /// Radius of the rigid humeral head (mm). Default 24 (docs/MODEL.md §2). Exclusive with
    /// `head_semi_axes_mm` and `head_mesh`.
    pub head_radius_mm: f64,
    /// An ellipsoidal head instead of the sphere: semi-axes [a_ap, a_si, a_n] along the glenoid
    /// frame's axes at the seated pose, rotating with the humerus (docs/MODEL.md §16), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head_semi_axes_mm: Option<[f64; 3]>,
    /// A CAD head instead of the sphere: a closed STL (ASCII or binary) or OBJ surface in mm, origin at
    /// the head centre, axes those of the glenoid frame at the seated pose. Relative to the
    /// scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head_mesh: Option<PathBuf>,
    /// Radius of the concave articular surface of the glenoid (mm). Default 30: a radial
    /// mismatch of 6 mm (docs/MODEL.md §2).
    pub glenoid_radius_mm: f64,
    /// Polyethylene thickness along the normal (mm). Default 4.
    pub thickness_mm: f64,
    /// Rim extent superior–inferior (mm), the major axis of the elliptical rim. Default 30.
    pub rim_si_mm: f64,
    /// Rim extent antero–posterior (mm). Default 30.
    pub rim_ap_mm: f64,
    /// Glenoid version (degrees, + anteversion): rotation of the implant about its superior
    /// axis through the articular centre, as an offset from the anatomical glenoid orientation
    /// (`geometry::frames`). Default 0.
    pub version_deg: f64,
    /// Glenoid inclination (degrees, + superior tilt): rotation about its anterior axis, an
    /// offset from the anatomical orientation. Default 0.
    pub inclination_deg: f64,
    /// Head centre offset on the humeral cut along its lateral axis (mm, + superolateral,
    /// towards the greater tuberosity), from the anatomical glenohumeral centre. The cut's
    /// axes: `geometry::humeral_cut` (inclination 135°, retroversion 21.4°). The muscle
    /// insertions stay on the humerus, so they move by the opposite against the head. Default 0.
    pub head_offset_ml_mm: f64,
    /// Head centre offset along the cut's anterior axis (mm, + anterior). Default 0.
    pub head_offset_ap_mm: f64,
    /// Head centre offset along the head's axis, normal to the cut (mm, + away from the cut: a
    /// taller head). Default 0.
    pub head_offset_height_mm: f64,
    /// Optional user mesh (Gmsh MSH 4.1, mm, glenoid frame, physical surfaces `articular`
    /// and `back`) used instead of the generated one. Relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<PathBuf>,
}

impl Implant {
    /// Where the head sits on the humeral cut (`[implant] head_offset_*_mm`), checked.
    pub fn head_placement(&self) -> Result<HeadPlacement, GeometryError> {
        HeadPlacement::new(self.head_offset_ml_mm, self.head_offset_ap_mm, self.head_offset_height_mm)
    }
}

/// The glenoid's defaults are those of the generic implant, `mesh::generator::CapGeometry::default()`.
impl Default for Implant {
    fn default() -> Self {
        let cap = CapGeometry::default();
        Self {
            head_radius_mm: 24.0,
            glenoid_radius_mm: cap.glenoid_radius_mm,
            thickness_mm: cap.thickness_mm,
            rim_si_mm: cap.rim_si_mm,
            rim_ap_mm: cap.rim_ap_mm,
            version_deg: 0.0,
            inclination_deg: 0.0,
            head_offset_ml_mm: 0.0,
            head_offset_ap_mm: 0.0,
            head_offset_height_mm: 0.0,
            mesh: None,
            head_semi_axes_mm: None,
            head_mesh: None,
        }
    }
}

/// `[impingement]`: the surfaces checked at every pose of an abduction study (`impingement`).
/// Present with no keys: the generated component against the rim and the bundled scapula.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ImpingementSpec {
    /// Height of the head's cap above the humeral cut, mm. Default 19: the mean humeral head
    /// thickness of Iannotti et al. 1992 (J Bone Joint Surg Am 74:491, 140 shoulders: 19 ± 2.4 mm for a
    /// radius of curvature of 24 ± 2.1 mm, the default head).
    pub head_height_mm: f64,
    /// Radius of the neck below the cut, mm. Default 12 (a modelling choice: the metaphysis just
    /// under a 47 mm head's base; no implant's drawing is public).
    pub neck_radius_mm: f64,
    /// Length of the neck below the cut, mm. Default 20 (a modelling choice).
    pub neck_length_mm: f64,
    /// The scapula's surface: `"bundled"` (the thoracoscapular model's scapula, `data/bones/scapula.vtp`,
    /// in its own frame), `"none"` (the rim only), or a `.vtp` (VTK PolyData, ASCII), `.stl` or `.obj` file (relative
    /// to the scenario file) in the coordinates `scapula_frame` says. Default `"bundled"`.
    pub scapula: String,
    /// Coordinates of a scapula file: `"glenosim"` (the scapula frame, mm) or `"tsm"` (the
    /// thoracoscapular model's scapula body frame, metres, scaled by that model's factors for its
    /// `scapula.vtp`). Default `"glenosim"`; the bundled surface is always `"tsm"`.
    pub scapula_frame: SurfaceFrame,
}

impl Default for ImpingementSpec {
    fn default() -> Self {
        Self { head_height_mm: 19.0, neck_radius_mm: 12.0, neck_length_mm: 20.0, scapula: BUNDLED_SCAPULA.into(), scapula_frame: SurfaceFrame::Glenosim }
    }
}

/// `[impingement] scapula` for the surface compiled into glenosim.
pub const BUNDLED_SCAPULA: &str = "bundled";
/// `[impingement] scapula` for no scapula surface.
pub const NO_SCAPULA: &str = "none";
/// The bundled scapula surface (thoracoscapular model, CC BY 4.0: `data/bones/README.md`).
pub const BUNDLED_SCAPULA_VTP: &str = include_str!("../../data/bones/scapula.vtp");

/// Coordinates of a bone surface file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceFrame {
    /// The glenosim scapula frame, mm.
    Glenosim,
    /// The thoracoscapular model's scapula body frame, metres (its geometry files).
    Tsm,
}

/// Linear-elastic polyethylene. Defaults E = 500 MPa, ν = 0.4 (docs/MODEL.md §2).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialSpec {
    pub young_modulus_mpa: f64,
    pub poisson_ratio: f64,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        Self { young_modulus_mpa: 500.0, poisson_ratio: 0.4 }
    }
}

/// Controls of the generated mesh (ignored with a user mesh). The defaults come from the
/// mesh-convergence study in `validation/mesh_convergence`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshSpec {
    /// Element size in the contact zone (mm). Default 0.4.
    pub contact_size_mm: f64,
    /// Radius of the finely meshed zone around the glenoid centre (mm). Default 10.
    pub fine_radius_mm: f64,
    /// Ratio between the sizes of neighbouring element rings and layers outside it. Default 1.25.
    pub growth: f64,
    /// Largest element size (mm). Default 2.
    pub max_size_mm: f64,
}

/// Taken from `mesh::generator::MeshControls::default()`.
impl Default for MeshSpec {
    fn default() -> Self {
        let c = MeshControls::default();
        Self { contact_size_mm: c.contact_size_mm, fine_radius_mm: c.fine_radius_mm, growth: c.growth, max_size_mm: c.max_size_mm }
    }
}

/// A contact study: a force on the head centre, in the glenoid frame (x anterior,
/// y superior, z the outward normal at the glenoid centre). Compression has negative z.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadLoad {
    pub head_force_n: [f64; 3],
}

/// `[sharing]`: which methods run side by side over the same poses, and how.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SharingSpec {
    /// Default ["stress", "emg"] (the EMG method with `[sharing.emg]`, by default the bundled table).
    pub methods: Vec<SharingMethod>,
    /// "null-space" (default: the weighted pseudo-inverse, then a QP in the null space of the
    /// moment arms, the EPFL method) or "direct" (one QP in the forces); both give the same forces.
    pub algorithm: QpAlgorithm,
    pub emg: EmgSpec,
    /// Glenohumeral stability, every method: what, besides the muscles, keeps the head on the glenoid.
    /// Default `{ kind = "implant", patch_margin = true }`: the implant's rim, the Hertz patch half-angle of
    /// the joint force inside ([`DEFAULT_STABILITY`]).
    pub stability: StabilitySpec,
    /// Model parameter (a co-contraction assumption, not data): minimum activation of every unit, in
    /// [0, 1), for every method: stress fᵢ ≥ a_min f_max,i (f_max,i from force–length at the pose), EMG
    /// aᵢ ≥ a_min. Default 0.
    pub min_activation: f64,
    /// Model parameter: minimum activation by unit name, overriding `min_activation` for the units
    /// named (a name that is no unit of the study is an error). Default: none.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub min_activation_by_unit: BTreeMap<String, f64>,
    /// Replaced by `stability`; read only to say so.
    #[serde(skip_serializing)]
    pub stability_cone_deg: Option<toml::Value>,
}

/// The default stability limit: the implant's rim, the joint force kept the half-angle of its Hertz contact
/// patch inside (docs/MODEL.md §8.3; the reasoning is written out in `scenarios/tsa_abduction.toml`). It
/// replaced a fixed 5° margin, under which a 2 kg hand load found no equilibrium from 45–50° of
/// frontal-plane abduction on (the patch cut by the rim).
pub const DEFAULT_STABILITY: StabilitySpec = StabilitySpec::Implant { margin_deg: 0.0, patch_margin: true };

/// An empty `[sharing]` (or none) means the default study's sharing: both methods, the implant's
/// limit the Hertz patch half-angle inside the rim, and `[sharing.emg]` as [`EmgSpec::default`].
impl Default for SharingSpec {
    fn default() -> Self {
        Self {
            methods: vec![SharingMethod::Stress, SharingMethod::Emg],
            algorithm: QpAlgorithm::NullSpace,
            emg: EmgSpec::default(),
            stability: DEFAULT_STABILITY,
            min_activation: 0.0,
            min_activation_by_unit: BTreeMap::new(),
            stability_cone_deg: None,
        }
    }
}

impl SharingSpec {
    /// The domain settings of the study's sharing; `rim` and `patch` are the implant's, for the `implant`
    /// kind (`patch` used only with `patch_margin = true`).
    pub fn settings(&self, rim: ImplantRim, patch: HertzPatch) -> SharingSettings {
        let e = &self.emg;
        let emg = EmgSettings {
            untracked: match e.untracked {
                UntrackedMuscles::Stress => UntrackedTreatment::StressCriterion { reference_stress_mpa: e.reference_stress_mpa },
                UntrackedMuscles::Excluded => UntrackedTreatment::Excluded,
            },
            outside_range: e.outside_range,
        };
        let stability = match self.stability {
            StabilitySpec::None => StabilityLimit::None,
            StabilitySpec::Cone { half_angle_deg } => StabilityLimit::Cone { half_angle_deg },
            StabilitySpec::Implant { margin_deg, patch_margin } => {
                StabilityLimit::Implant { rim, margin_deg, patch: patch_margin.then_some(patch), patch_deg: 0.0 }
            }
            StabilitySpec::Soft { shear_area_mm2 } => StabilityLimit::Soft { shear_area_mm2 },
        };
        SharingSettings { methods: self.methods.clone(), algorithm: self.algorithm, emg, stability }
    }
}

/// `[sharing] stability = { kind = ... }`: the glenohumeral stability limit on the joint force F (the
/// muscles, weight, hand load and passive tension on the humerus: the force pushed onto the glenoid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum StabilitySpec {
    /// The muscles alone hold the head. A pose they cannot hold is reported (not converged) with the
    /// joint force's shear/compression and its angle against the angle the rim allows.
    None,
    /// The limit the implant itself sets: F within the cone of articular normals inside the elliptical
    /// rim (`sharing::ImplantRim`), every direction `margin_deg` (default 0: the rim itself) inside; with
    /// `patch_margin = true` also the half-angle of the joint force's Hertz contact patch inside, so that the
    /// whole patch stays on the articular surface (`sharing::HertzPatch`, docs/MODEL.md §8.3; default false).
    Implant {
        #[serde(default)]
        margin_deg: f64,
        #[serde(default)]
        patch_margin: bool,
    },
    /// A free cone: F within `half_angle_deg` (in (0, 90)) of the inward glenoid normal, on 16 inscribed
    /// facets (the convention of musculoskeletal shoulder models).
    Cone { half_angle_deg: f64 },
    /// No hard limit: the joint force's shear |P F| is penalised in the sharing cost, priced like the
    /// stress of a muscle of PCSA `shear_area_mm2` carrying it (`sharing::ShearPenalty`; default 1000
    /// mm², the order of one cuff muscle's PCSA). Needs `algorithm = "direct"`.
    Soft {
        #[serde(default = "default_shear_area_mm2")]
        shear_area_mm2: f64,
    },
}

fn default_shear_area_mm2() -> f64 {
    crate::sharing::DEFAULT_SHEAR_AREA_MM2
}

/// Muscle units without EMG in the EMG method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UntrackedMuscles {
    /// Minimum squared stress, in the same QP as the tracking term (weight 1/σ_ref²).
    Stress,
    /// Switched off (a = 0).
    Excluded,
}

/// The EMG table compiled into glenosim, the default `[sharing.emg] file`: deltoid and
/// infraspinatus of one subject (Seth et al. 2019, CC BY 4.0; sources and caveats in the file).
pub const BUNDLED_EMG_CSV: &str = include_str!("../../data/emg_abduction_deltoid_infraspinatus_seth2019.csv");
/// Its name, as `file = "bundled: <name>"` writes it (the file of the same name in `data/`).
pub const BUNDLED_EMG_NAME: &str = "emg_abduction_deltoid_infraspinatus_seth2019.csv";

/// Model parameter, not data: the default `[sharing.emg.min_activation_by_unit]`, the co-contraction
/// of the cuff units without EMG (at least 20 % of capacity) that the EMG method assumes. Measured in
/// the default study (thoracoscapular set): with it the EMG method converges at all 151 poses with
/// the implant limit active at none; without it the stress-shared cuff stays nearly idle and the
/// joint force leaves the rim. It names units of the default set (`[muscles] set = "tsm"`): an entry
/// naming a unit the study does not have (another set, a removed unit) is left out silently.
pub const DEFAULT_EMG_MIN_ACTIVATION_BY_UNIT: [(&str, f64); 6] = [
    ("supraspinatus_anterior", 0.2),
    ("supraspinatus_posterior", 0.2),
    ("teres_minor", 0.2),
    ("subscapularis_superior", 0.2),
    ("subscapularis_middle", 0.2),
    ("subscapularis_inferior", 0.2),
];

/// `[sharing.emg] file`: a CSV file (relative to the scenario file) or the table compiled into
/// glenosim, written `"bundled: <name>"`.
#[derive(Debug, Clone, PartialEq)]
pub enum EmgFile {
    /// [`BUNDLED_EMG_CSV`].
    Bundled,
    Path(PathBuf),
}

const BUNDLED_PREFIX: &str = "bundled:";

impl std::fmt::Display for EmgFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EmgFile::Bundled => write!(f, "{BUNDLED_PREFIX} {BUNDLED_EMG_NAME}"),
            EmgFile::Path(p) => write!(f, "{}", p.display()),
        }
    }
}

impl Serialize for EmgFile {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for EmgFile {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        match text.strip_prefix(BUNDLED_PREFIX).map(str::trim) {
            Some(BUNDLED_EMG_NAME) => Ok(EmgFile::Bundled),
            Some(other) => Err(serde::de::Error::custom(format!(
                "no bundled EMG table is called \"{other}\" (bundled: {BUNDLED_EMG_NAME}); give a file path or \"{BUNDLED_PREFIX} {BUNDLED_EMG_NAME}\""
            ))),
            None => Ok(EmgFile::Path(text.into())),
        }
    }
}

/// `[sharing.emg]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmgSpec {
    /// CSV: column `elevation_deg`, then one column per muscle unit, MVC-normalised activations
    /// in [0, 1]. Relative to the scenario file. Default: the bundled table ([`BUNDLED_EMG_NAME`];
    /// a column of a unit the study does not have is left out).
    pub file: EmgFile,
    /// Default "stress".
    pub untracked: UntrackedMuscles,
    /// σ_ref of the stress treatment of untracked units, MPa. Default 0.33 (the EPFL model's
    /// specific tension, `reference/pcsa_fmax_summary.csv`).
    pub reference_stress_mpa: f64,
    /// Default "hold" (the bundled table starts at 10.6°, the default sweep at 0°).
    pub outside_range: EmgOutsideRange,
    /// Model parameter: EMG as bounds, [λ_l, λ_u] with 0 ≤ λ_l ≤ λ_u: every tracked unit keeps
    /// λ_l ā ≤ a ≤ λ_u ā (within [0, 1]) around its measured activation ā. Default: none (0 ≤ a ≤ 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds_factor: Option<[f64; 2]>,
    /// Model parameter: minimum activation by unit name for the EMG method only (the larger of this
    /// and `[sharing] min_activation…` applies): the cuff co-contraction an EMG-based method assumes
    /// where no EMG is measured. Not written: [`DEFAULT_EMG_MIN_ACTIVATION_BY_UNIT`], the entries for
    /// units of the study (filled in when the scenario is read, [`Scenario::fill_unit_defaults`]);
    /// written (an empty table for none): exactly what is written, every name a unit of the study.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_activation_by_unit: Option<BTreeMap<String, f64>>,
}

impl Default for EmgSpec {
    fn default() -> Self {
        Self {
            file: EmgFile::Bundled,
            untracked: UntrackedMuscles::Stress,
            reference_stress_mpa: crate::sharing::DEFAULT_REFERENCE_STRESS_MPA,
            outside_range: EmgOutsideRange::Hold,
            bounds_factor: None,
            min_activation_by_unit: None,
        }
    }
}

impl EmgSpec {
    /// The EMG method's minimum activations by unit: what the scenario wrote, or the default entries
    /// that name one of `unit_names`.
    pub fn min_activation_by_unit<S: AsRef<str>>(&self, unit_names: &[S]) -> BTreeMap<String, f64> {
        self.min_activation_by_unit.clone().unwrap_or_else(|| {
            DEFAULT_EMG_MIN_ACTIVATION_BY_UNIT
                .iter()
                .filter(|(name, _)| unit_names.iter().any(|u| u.as_ref() == *name))
                .map(|&(name, a)| (name.to_string(), a))
                .collect()
        })
    }
}

impl Scenario {
    /// Writes out the defaults that depend on the study's muscle units (the EMG method's default
    /// minimum activations), so that the resolved scenario shows them. Left as they are when the
    /// units cannot be built: the study's setup then reports why.
    pub fn fill_unit_defaults(&mut self) {
        if let Ok(units) = resolve_muscle_units(&self.muscles, &self.muscle) {
            let names: Vec<&str> = units.iter().map(|u| u.name.as_str()).collect();
            self.sharing.emg.min_activation_by_unit = Some(self.sharing.emg.min_activation_by_unit(&names));
        }
    }
}

/// Newton–Raphson and contact controls.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Newton iterations allowed per pose. Default 50.
    pub max_iterations: usize,
    /// Relative force residual |r|/|F| at convergence. Default 1e-9.
    pub force_tolerance: f64,
    /// Head-centre increment at convergence (mm). Default 1e-9.
    pub increment_tolerance_mm: f64,
    /// Surface nodes closer than this to the head (rigid gap, mm) enter the contact problem;
    /// widened automatically if the surface moves by more than half of it. Default 0.5.
    pub candidate_margin_mm: f64,
    /// Abduction poses: before Newton, seat the head rigidly along the muscle + load resultant
    /// (sharing only, no contact) and stop at once with status `beyond_rim` if the resultant
    /// points past the rim (docs/MODEL.md §9, Fail fast). Generated implants only. Default true.
    pub fail_fast: bool,
    /// How far past the rim's angle (degrees) the resultant may point before `fail_fast`
    /// rejects the pose: the elastic rim edge carries some load beyond its normal. Default
    /// [`crate::solve::pose::DEFAULT_RIM_MARGIN_DEG`].
    pub fail_fast_margin_deg: f64,
    /// Start of each abduction pose's Newton solve, always with the last converged contact set:
    /// `previous` (the last converged pose's head centre), `rigid_seat` (the head
    /// seated along the resultant from the sharing alone), `auto` (`previous`, unless the
    /// rigid seat is more than [`crate::solve::pose::LARGE_STEP_MM`] from it: then the seat) or
    /// `foundation` (`auto`, moved by the step of an elastic-foundation solve of every pose made
    /// before the sweep, whose patches' compliance is built in a phase of its own; generated
    /// implants, else `auto`). Default `foundation`.
    pub predictor: Predictor,
    /// Poses of a sweep solved as one continuation chain (each from the last converged one); the
    /// chains run side by side on the `--jobs` threads, each chain's first pose started as a
    /// sweep's first is. Fixed by the pose count alone, so results do not depend on the threads;
    /// 0 makes the whole sweep one chain. Default [`crate::study::abduction::CHAIN_POSES`].
    pub chain_poses: usize,
}

/// The start of a pose's Newton solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Predictor {
    Foundation,
    Auto,
    Previous,
    RigidSeat,
}

/// Taken from `solve::NewtonSettings::default()` and `contact::ContactSettings::default()`.
impl Default for SolverSpec {
    fn default() -> Self {
        let newton = NewtonSettings::default();
        Self {
            max_iterations: newton.max_iterations,
            force_tolerance: newton.force_tolerance,
            increment_tolerance_mm: newton.increment_tolerance_mm,
            candidate_margin_mm: ContactSettings::default().candidate_margin_mm,
            fail_fast: true,
            fail_fast_margin_deg: crate::solve::pose::DEFAULT_RIM_MARGIN_DEG,
            predictor: Predictor::Foundation,
            chain_poses: crate::study::abduction::CHAIN_POSES,
        }
    }
}

/// Which result files to write besides the tables.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Write `pressure.vtu` (ParaView) of a contact study. Default true.
    pub vtu: bool,
    /// Abduction study: write `figures/` (SVG and PNG: muscle forces, joint force, head
    /// translation, glenoid pressure maps). Default true.
    pub figures: bool,
    /// Abduction study: write `report.html` (one self-contained file: scenario, figures,
    /// summary table, poses without a solution). Default true.
    pub report: bool,
    /// Abduction study: write `paraview/` (per method a `.pvd` series over elevation of the
    /// glenoid with `pressure_mpa` and `displacement_mm` and of the muscle paths with `force_n`,
    /// scapula frame).
    /// Default false: each pose writes the whole glenoid volume (about 4 MB a pose on the
    /// default mesh, over a gigabyte for the default study), so it is asked for explicitly.
    pub paraview: bool,
    /// Arm elevations (degrees) of a sweep's glenoid pressure maps; each map shows the converged
    /// pose nearest the angle. Default [30, 60, 90, 120]. Refused for a motion (an elevation is
    /// passed twice there, raising and lowering): use `pressure_map_times_s`.
    pub pressure_map_angles_deg: Vec<f64>,
    /// Times (s) of a motion's glenoid pressure maps; each map shows the converged frame nearest
    /// the time. Default (`None`): the time of peak elevation and of each method's peak joint
    /// force ([`DEFAULT_PRESSURE_MAP_TIMES`]). Refused for a sweep; checked against the motion's
    /// frames before any solve.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_map_times_s: Option<Vec<f64>>,
}

/// What a motion's pressure maps show when `[output] pressure_map_times_s` is not given.
pub const DEFAULT_PRESSURE_MAP_TIMES: &str = "the frame of peak humerothoracic elevation and, per method, the frame of peak joint force";

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            vtu: true,
            figures: true,
            report: true,
            paraview: false,
            pressure_map_angles_deg: vec![30.0, 60.0, 90.0, 120.0],
            pressure_map_times_s: None,
        }
    }
}

/// A bad scenario: which file, which key, what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read the scenario file: {source}")]
    Read { file: PathBuf, source: std::io::Error },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    /// Nothing but whitespace and comments: refused rather than run as the default study.
    #[error("{file}: the scenario file is empty (give at least one table, e.g. [load] for a contact study or [kinematics] for the abduction study; `glenosim check` prints every default)")]
    Empty { file: PathBuf },
    #[error("{file}: `{key}`: {message}")]
    Invalid { file: PathBuf, key: String, message: String },
}

/// A scenario together with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    pub path: PathBuf,
    pub scenario: Scenario,
    /// The file's TOML tree as written (no defaults): study variants are made from it.
    pub raw: toml::Table,
}

impl LoadedScenario {
    /// Reads, parses and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read { file: path.into(), source })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates scenario text; `path` names it in messages and anchors
    /// relative paths.
    /// Text with nothing but whitespace and comments is refused (`ScenarioError::Empty`).
    pub fn from_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let mut scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::Parse { file: path.into(), message: e.to_string() })?;
        scenario.fill_unit_defaults();
        let raw: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError::Parse { file: path.into(), message: e.to_string() })?;
        if raw.is_empty() {
            return Err(ScenarioError::Empty { file: path.into() });
        }
        if raw.contains_key("kinematics") && raw.contains_key("motion") {
            return Err(ScenarioError::Invalid {
                file: path.into(),
                key: "motion".into(),
                message: "a scenario has [kinematics] (an elevation sweep) or [motion] (a measured motion), not both: remove one".into(),
            });
        }
        if let Some(m) = scenario.motion.as_mut() {
            m.resolve_defaults();
        }
        let loaded = Self { path: path.into(), scenario, raw };
        loaded.validate()?;
        // A study's every variant is checked now, before anything runs.
        study::plan(&loaded)?;
        Ok(loaded)
    }

    /// Directory against which relative paths in the scenario are resolved.
    pub fn base_dir(&self) -> PathBuf {
        self.path.parent().map(Path::to_path_buf).unwrap_or_default()
    }

    /// A path from the scenario, resolved against the scenario's directory.
    pub fn resolve(&self, path: &Path) -> PathBuf {
        if path.is_absolute() { path.to_path_buf() } else { self.base_dir().join(path) }
    }

    /// The user mesh path resolved against the scenario's directory, if one is given.
    pub fn mesh_path(&self) -> Option<PathBuf> {
        self.scenario.implant.mesh.as_deref().map(|m| self.resolve(m))
    }

    /// The user's scapula surface file (`[impingement] scapula`, neither "bundled" nor "none"),
    /// resolved against the scenario's directory.
    pub fn scapula_path(&self) -> Option<PathBuf> {
        let imp = self.scenario.impingement.as_ref()?;
        (imp.scapula != BUNDLED_SCAPULA && imp.scapula != NO_SCAPULA).then(|| self.resolve(Path::new(&imp.scapula)))
    }

    /// An error message about this file without its leading `file: ` (for a message that
    /// names the file once, around an inner one).
    pub fn without_file_prefix(&self, message: &str) -> String {
        let prefix = format!("{}: ", self.path.display());
        message.strip_prefix(&prefix).unwrap_or(message).to_string()
    }

    /// The head's shape keys: at most one of `head_radius_mm`, `head_semi_axes_mm`, `head_mesh`
    /// as written; semi-axes positive and within the glenoid's radius; the mesh file present.
    fn validate_head_shape(&self) -> Result<(), ScenarioError> {
        let im = &self.scenario.implant;
        let written: Vec<&str> = ["head_radius_mm", "head_semi_axes_mm", "head_mesh"]
            .into_iter()
            .filter(|k| self.raw.get("implant").and_then(|t| t.as_table()).is_some_and(|t| t.contains_key(*k)))
            .collect();
        if written.len() > 1 {
            return Err(self.invalid(
                &format!("implant.{}", written[1]),
                format!(
                    "the head is a sphere (`head_radius_mm`), an ellipsoid (`head_semi_axes_mm`) or a mesh (`head_mesh`): give one of them, not {}",
                    written.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(" and ")
                ),
            ));
        }
        if let Some(axes) = im.head_semi_axes_mm {
            if let Some(bad) = axes.iter().find(|a| !(a.is_finite() && **a > 0.0)) {
                return Err(self.invalid("implant.head_semi_axes_mm", format!("every semi-axis must be a positive number of mm, got {bad}")));
            }
            let largest = axes.iter().copied().fold(0.0, f64::max);
            if largest > im.glenoid_radius_mm {
                return Err(self.invalid(
                    "implant.head_semi_axes_mm",
                    format!("the largest semi-axis ({largest} mm) must not exceed the glenoid's articular radius `implant.glenoid_radius_mm` ({} mm)", im.glenoid_radius_mm),
                ));
            }
        }
        if let Some(path) = self.head_mesh_path() {
            if !path.is_file() {
                return Err(self.invalid("implant.head_mesh", format!("head mesh file {} does not exist", path.display())));
            }
            crate::input::stl::read_head_mesh(&path).map_err(|e| self.invalid("implant.head_mesh", e.to_string()))?;
        }
        Ok(())
    }

    /// The head mesh path resolved against the scenario's directory, if one is given.
    pub fn head_mesh_path(&self) -> Option<PathBuf> {
        self.scenario.implant.head_mesh.as_ref().map(|p| self.resolve(p))
    }

    fn invalid(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { file: self.path.clone(), key: key.into(), message: message.into() }
    }

    /// Checks the physical sense of every value; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let s = &self.scenario;
        let positive = |key: &str, v: f64| -> Result<(), ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.invalid(key, format!("must be a positive number, got {v}")))
            }
        };
        let im = &s.implant;
        self.validate_head_shape()?;
        positive("implant.head_radius_mm", im.head_radius_mm)?;
        positive("implant.glenoid_radius_mm", im.glenoid_radius_mm)?;
        positive("implant.thickness_mm", im.thickness_mm)?;
        positive("implant.rim_si_mm", im.rim_si_mm)?;
        positive("implant.rim_ap_mm", im.rim_ap_mm)?;
        if im.head_radius_mm > im.glenoid_radius_mm {
            return Err(self.invalid(
                "implant.head_radius_mm",
                format!(
                    "the head ({} mm) must not be larger than the glenoid's articular radius `implant.glenoid_radius_mm` ({} mm)",
                    im.head_radius_mm, im.glenoid_radius_mm
                ),
            ));
        }
        if im.rim_si_mm.max(im.rim_ap_mm) / 2.0 >= im.glenoid_radius_mm {
            return Err(self.invalid(
                "implant.rim_si_mm",
                format!(
                    "the rim (half-extents {} and {} mm) must lie on less than a hemisphere of the articular sphere (radius {} mm)",
                    im.rim_si_mm / 2.0,
                    im.rim_ap_mm / 2.0,
                    im.glenoid_radius_mm
                ),
            ));
        }
        im.head_placement().map_err(|e| match e {
            GeometryError::InvalidValue { key, message } => self.invalid(&key, message),
            other => self.invalid("implant", other.to_string()),
        })?;
        if let Some(imp) = &s.impingement {
            positive("impingement.head_height_mm", imp.head_height_mm)?;
            positive("impingement.neck_radius_mm", imp.neck_radius_mm)?;
            positive("impingement.neck_length_mm", imp.neck_length_mm)?;
            // The component's base disc is where the head sphere meets the cut (docs/MODEL.md §15):
            // it is defined for a spherical head only.
            if im.head_semi_axes_mm.is_some() || im.head_mesh.is_some() {
                return Err(self.invalid(
                    "impingement",
                    "the humeral component checked for impingement is built for a spherical head (`implant.head_radius_mm`); \
                     with `head_semi_axes_mm` or `head_mesh` remove [impingement]",
                ));
            }
            if let Some(path) = self.scapula_path() {
                if !path.is_file() {
                    return Err(self.invalid("impingement.scapula", format!("bone surface file {} does not exist", path.display())));
                }
            }
            if s.load.is_some() {
                return Err(self.invalid("impingement", "a contact study ([load]) has no arm poses to check: remove [impingement] or [load]"));
            }
        }
        if let Some(mesh) = self.mesh_path() {
            if !mesh.is_file() {
                return Err(self.invalid("implant.mesh", format!("mesh file {} does not exist", mesh.display())));
            }
        }
        let m = &s.material;
        positive("material.young_modulus_mpa", m.young_modulus_mpa)?;
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
            return Err(self.invalid("material.poisson_ratio", format!("must lie in (-1, 0.5) for a compressible solid, got {}", m.poisson_ratio)));
        }
        let me = &s.mesh;
        positive("mesh.contact_size_mm", me.contact_size_mm)?;
        positive("mesh.fine_radius_mm", me.fine_radius_mm)?;
        positive("mesh.max_size_mm", me.max_size_mm)?;
        if !(me.growth >= 1.0 && me.growth <= 3.0) {
            return Err(self.invalid("mesh.growth", format!("must lie in [1, 3], got {}", me.growth)));
        }
        if me.max_size_mm < me.contact_size_mm {
            return Err(self.invalid("mesh.max_size_mm", "must not be smaller than `mesh.contact_size_mm`"));
        }
        if let Some(load) = &s.load {
            if load.head_force_n.iter().any(|v| !v.is_finite()) {
                return Err(self.invalid("load.head_force_n", "must be three finite numbers (N)"));
            }
            let f = load.head_force_n;
            if (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() == 0.0 {
                return Err(self.invalid("load.head_force_n", "must not be zero: a contact study needs a load"));
            }
            if f[2] >= 0.0 {
                return Err(self.invalid(
                    "load.head_force_n",
                    format!("must press the head into the glenoid (negative z component in the glenoid frame), got {f:?}"),
                ));
            }
        }
        if s.sharing.methods.is_empty() {
            return Err(self.invalid("sharing.methods", "must name at least one method: \"stress\", \"emg\""));
        }
        if let Some(old) = &s.sharing.stability_cone_deg {
            return Err(self.invalid(
                "sharing.stability_cone_deg",
                format!(
                    "was replaced by `sharing.stability`: for the same cone write \
                     `stability = {{ kind = \"cone\", half_angle_deg = {old} }}` in [sharing]; the other kinds are \
                     \"none\" (the muscles alone) and \"implant\" (the limit of the implant's rim)"
                ),
            ));
        }
        match s.sharing.stability {
            StabilitySpec::None => {}
            StabilitySpec::Cone { half_angle_deg: beta } => {
                if !(beta > 0.0 && beta < 90.0) {
                    return Err(self.invalid("sharing.stability.half_angle_deg", format!("must lie in (0, 90) degrees, got {beta}")));
                }
            }
            StabilitySpec::Soft { shear_area_mm2 } => {
                positive("sharing.stability.shear_area_mm2", shear_area_mm2)?;
                if s.sharing.algorithm != QpAlgorithm::Direct {
                    return Err(self.invalid(
                        "sharing.algorithm",
                        "stability kind \"soft\" penalises shear in the sharing cost, which changes its Hessian; only the \
                         direct algorithm carries that (the null-space algorithm is the pseudo-inverse of a diagonal cost): \
                         write `algorithm = \"direct\"` in [sharing]",
                    ));
                }
            }
            StabilitySpec::Implant { margin_deg, .. } => {
                // the rim's smallest angle from the normal, asin(min(a, b)/R) (sharing::ImplantRim)
                let min_rim = (im.rim_si_mm.min(im.rim_ap_mm) / 2.0 / im.glenoid_radius_mm).asin().to_degrees();
                if !(margin_deg >= 0.0 && margin_deg < min_rim) {
                    return Err(self.invalid(
                        "sharing.stability.margin_deg",
                        format!("must lie in [0, {min_rim:.2}) degrees (the rim's smallest angle from the normal), got {margin_deg}"),
                    ));
                }
            }
        }
        let unit_range = |key: &str, a: f64| -> Result<(), ScenarioError> {
            if (0.0..1.0).contains(&a) {
                Ok(())
            } else {
                Err(self.invalid(key, format!("a minimum activation must lie in [0, 1), got {a}")))
            }
        };
        unit_range("sharing.min_activation", s.sharing.min_activation)?;
        for (name, &a) in &s.sharing.min_activation_by_unit {
            unit_range(&format!("sharing.min_activation_by_unit.{name}"), a)?;
        }
        for (name, &a) in s.sharing.emg.min_activation_by_unit.iter().flatten() {
            unit_range(&format!("sharing.emg.min_activation_by_unit.{name}"), a)?;
        }
        if s.sharing.methods.contains(&SharingMethod::Emg) {
            let emg = &s.sharing.emg;
            if let EmgFile::Path(file) = &emg.file {
                let path = self.resolve(file);
                if !path.is_file() {
                    return Err(self.invalid("sharing.emg.file", format!("EMG file {} does not exist", path.display())));
                }
            }
            positive("sharing.emg.reference_stress_mpa", emg.reference_stress_mpa)?;
            if let Some([lo, hi]) = emg.bounds_factor {
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
                    return Err(self.invalid("sharing.emg.bounds_factor", format!("must be [λ_l, λ_u] with 0 ≤ λ_l ≤ λ_u, got [{lo}, {hi}]")));
                }
            }
        }
        let wrote_angles = self.raw.get("output").and_then(|o| o.get("pressure_map_angles_deg")).is_some();
        match (&s.motion, &s.output.pressure_map_times_s) {
            (None, Some(_)) => {
                return Err(self.invalid(
                    "output.pressure_map_times_s",
                    "times of pressure maps belong to a measured motion ([motion]); a sweep's maps are chosen by `pressure_map_angles_deg`",
                ))
            }
            (Some(_), _) if wrote_angles => {
                return Err(self.invalid(
                    "output.pressure_map_angles_deg",
                    "a motion passes an elevation more than once (raising and lowering): choose its pressure maps by time, `pressure_map_times_s` (s)",
                ))
            }
            (Some(_), Some(times)) => {
                if times.is_empty() {
                    return Err(self.invalid("output.pressure_map_times_s", "give at least one time (s), or leave the key out for the default"));
                }
                if let Some(t) = times.iter().find(|t| !t.is_finite()) {
                    return Err(self.invalid("output.pressure_map_times_s", format!("must be finite times (s), got {t}")));
                }
            }
            _ => {}
        }
        if let Some(m) = &s.motion {
            m.check().map_err(|(key, message)| self.invalid(&key, message))?;
            if s.load.is_some() {
                return Err(self.invalid("motion", "a contact study ([load]) has no arm motion: remove [motion] or [load]"));
            }
            let file = self.resolve(&m.file);
            if !file.is_file() {
                return Err(self.invalid("motion.file", format!("motion file {} does not exist", file.display())));
            }
            if let Some(emg) = &m.emg_validation_file {
                let emg = self.resolve(emg);
                if !emg.is_file() {
                    return Err(self.invalid("motion.emg_validation_file", format!("EMG file {} does not exist", emg.display())));
                }
            }
            if let Some(model) = &m.model {
                let model = self.resolve(model);
                if !model.is_file() {
                    return Err(self.invalid("motion.model", format!("model file {} does not exist", model.display())));
                }
            }
        }
        let so = &s.solver;
        if so.max_iterations == 0 {
            return Err(self.invalid("solver.max_iterations", "must be at least 1"));
        }
        positive("solver.force_tolerance", so.force_tolerance)?;
        positive("solver.increment_tolerance_mm", so.increment_tolerance_mm)?;
        positive("solver.candidate_margin_mm", so.candidate_margin_mm)?;
        if !(so.fail_fast_margin_deg >= 0.0 && so.fail_fast_margin_deg < 90.0) {
            return Err(self.invalid("solver.fail_fast_margin_deg", "must be in [0, 90) degrees"));
        }
        Ok(())
    }

    /// What `glenosim check` says after the resolved TOML about the assumptions of the force sharing
    /// that are model parameters, not data: the stability limit and the co-contraction assumptions
    /// (minimum activations, EMG bound factors), as TOML comments.
    pub fn model_parameters_note(&self) -> String {
        let sh = &self.scenario.sharing;
        let stability = match sh.stability {
            StabilitySpec::None => "none: the muscles alone hold the head".to_string(),
            StabilitySpec::Implant { margin_deg, patch_margin } => {
                let patch = if patch_margin { " + the half-angle of its Hertz contact patch" } else { "" };
                format!("implant: the joint force within the implant's rim (margin {margin_deg}°{patch})")
            }
            StabilitySpec::Cone { half_angle_deg } => {
                format!("cone: the joint force within {half_angle_deg}° of the glenoid normal (a chosen angle, not a property of the implant)")
            }
            StabilitySpec::Soft { shear_area_mm2 } => {
                format!("soft: shear of the joint force penalised, priced like a muscle of {shear_area_mm2} mm² PCSA")
            }
        };
        let mut out = String::from("\n# Model parameters of the force sharing (assumptions, not data):\n");
        out += &format!("#   sharing.stability = {stability}\n");
        out += &format!("#   sharing.min_activation = {} (co-contraction assumption, every unit)\n", sh.min_activation);
        for (name, a) in &sh.min_activation_by_unit {
            out += &format!("#   sharing.min_activation_by_unit.{name} = {a} (co-contraction assumption)\n");
        }
        for (name, a) in sh.emg.min_activation_by_unit.iter().flatten() {
            out += &format!("#   sharing.emg.min_activation_by_unit.{name} = {a} (co-contraction assumption, EMG method)\n");
        }
        match sh.emg.bounds_factor {
            Some([lo, hi]) => out += &format!("#   sharing.emg.bounds_factor = [{lo}, {hi}] (EMG as bounds: {lo}·ā ≤ a ≤ {hi}·ā)\n"),
            None if sh.methods.contains(&SharingMethod::Emg) => out += "#   sharing.emg.bounds_factor: none (EMG tracked in the cost, 0 ≤ a ≤ 1)\n",
            None => {}
        }
        if sh.methods.contains(&SharingMethod::Emg) {
            out += &format!("#   sharing.emg.file = {} (measured activations the EMG method tracks)\n", sh.emg.file);
        }
        out
    }

    /// What `glenosim check` says after the resolved TOML about a motion's defaults that come from
    /// its files or its results (empty for a sweep or a contact study), as TOML comments.
    pub fn run_time_defaults_note(&self) -> String {
        let Some(m) = &self.scenario.motion else { return String::new() };
        let mut out = String::from("\n# Defaults of the motion found at run time:\n");
        if m.body_mass_kg.is_none() {
            out += if m.model.is_some() {
                "#   motion.body_mass_kg = (humerus + ulna + radius of the model) / (0.028 + 0.016) (Winter's upper-arm and forearm fractions of body mass)\n"
            } else {
                "#   motion.body_mass_kg = 75 (the sweep's 3.75 kg arm / 0.05; a CSV motion has no model)\n"
            };
        }
        if self.scenario.output.pressure_map_times_s.is_none() {
            out += &format!("#   output.pressure_map_times_s = {DEFAULT_PRESSURE_MAP_TIMES}\n");
        }
        out
    }

    /// The resolved scenario as TOML (what `glenosim check` prints).
    /// A motion's scenario has no `[kinematics]` (its poses come from the motion) and no
    /// `pressure_map_angles_deg` (its maps are chosen by time): not printed.
    pub fn resolved_toml(&self) -> String {
        let tree = toml::Table::try_from(&self.scenario).map(|mut t| {
            // The head is one of three exclusive shapes: the sphere's default radius is not printed
            // beside an ellipsoid or a mesh, so the printed scenario reads back.
            let im = &self.scenario.implant;
            if im.head_semi_axes_mm.is_some() || im.head_mesh.is_some() {
                if let Some(toml::Value::Table(i)) = t.get_mut("implant") {
                    i.remove("head_radius_mm");
                }
            }
            if self.scenario.motion.is_some() {
                t.remove("kinematics");
                // a motion's maps are chosen by time
                if let Some(toml::Value::Table(o)) = t.get_mut("output") {
                    o.remove("pressure_map_angles_deg");
                }
            }
            t
        });
        tree.and_then(|t| toml::to_string_pretty(&t).map_err(|e| serde::ser::Error::custom(e.to_string())))
            .unwrap_or_else(|e| format!("# cannot print the scenario: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<LoadedScenario, ScenarioError> {
        LoadedScenario::from_str(text, Path::new("test.toml"))
    }

    /// An ellipsoidal head's resolved scenario names its semi-axes and not the sphere's default
    /// radius, and reads back (the three head keys are exclusive).
    #[test]
    fn resolved_scenario_of_an_ellipsoidal_head_reads_back() {
        let loaded = parse("[implant]\nhead_semi_axes_mm = [24.0, 26.0, 24.0]\n").unwrap();
        let text = loaded.resolved_toml();
        assert!(text.contains("head_semi_axes_mm") && !text.contains("head_radius_mm"), "{text}");
        let again = parse(&text).unwrap();
        assert_eq!(again.scenario.implant.head_semi_axes_mm, Some([24.0, 26.0, 24.0]));
    }

    #[test]
    fn empty_tables_take_the_documented_defaults() {
        let s = parse("[implant]\n[sharing]\n").unwrap().scenario;
        assert_eq!(s.implant.head_radius_mm, 24.0);
        assert_eq!(s.implant.glenoid_radius_mm, 30.0);
        assert_eq!(s.material.poisson_ratio, 0.4);
        assert!(s.load.is_none());
    }

    #[test]
    fn empty_tables_mean_the_domain_defaults() {
        let s = parse("[implant]\n[mesh]\n[solver]\n[sharing]\n[kinematics]\n").unwrap().scenario;
        let newton = NewtonSettings::default();
        assert_eq!(
            (s.solver.max_iterations, s.solver.force_tolerance, s.solver.increment_tolerance_mm, s.solver.candidate_margin_mm),
            (newton.max_iterations, newton.force_tolerance, newton.increment_tolerance_mm, ContactSettings::default().candidate_margin_mm)
        );
        let c = MeshControls::default();
        assert_eq!((s.mesh.contact_size_mm, s.mesh.fine_radius_mm, s.mesh.growth, s.mesh.max_size_mm), (c.contact_size_mm, c.fine_radius_mm, c.growth, c.max_size_mm));
        assert_eq!(s.implant.glenoid_radius_mm, CapGeometry::default().glenoid_radius_mm);
    }

    #[test]
    fn an_empty_sharing_table_is_the_default_study_s_sharing() {
        let s = parse("[sharing]\n").unwrap().scenario.sharing;
        assert_eq!(s.methods, [SharingMethod::Stress, SharingMethod::Emg]);
        assert_eq!(s.stability, DEFAULT_STABILITY);
        assert_eq!((s.emg.file.clone(), s.emg.outside_range, s.emg.untracked), (EmgFile::Bundled, EmgOutsideRange::Hold, UntrackedMuscles::Stress));
        let defaults: BTreeMap<String, f64> = DEFAULT_EMG_MIN_ACTIVATION_BY_UNIT.iter().map(|&(n, a)| (n.to_string(), a)).collect();
        assert_eq!(s.emg.min_activation_by_unit, Some(defaults));
        // a key left out of a written [sharing.emg] takes the same default; an empty table is none
        let written = parse("[sharing]\nmethods = [\"stress\"]\n[sharing.emg]\nfile = \"x.csv\"\n").unwrap().scenario.sharing.emg;
        assert_eq!((written.outside_range, written.min_activation_by_unit.map(|m| m.len())), (EmgOutsideRange::Hold, Some(6)));
        let none = parse("[sharing.emg]\nmin_activation_by_unit = {}\n").unwrap().scenario.sharing.emg;
        assert_eq!(none.min_activation_by_unit, Some(BTreeMap::new()));
    }

    #[test]
    fn default_co_contraction_keeps_only_the_study_s_units_and_the_bundled_table_is_named() {
        // the MoBL-ARMS set has no supraspinatus_anterior/_posterior nor teres_minor
        let s = parse("[muscles]\nset = \"mobl_arms\"\n").unwrap();
        let by_unit = s.scenario.sharing.emg.min_activation_by_unit.clone().unwrap();
        assert_eq!(by_unit.keys().collect::<Vec<_>>(), ["subscapularis_inferior", "subscapularis_middle", "subscapularis_superior"]);
        let removed = parse("[muscles]\nremove = [\"teres_minor\"]\n").unwrap().scenario.sharing.emg.min_activation_by_unit.unwrap();
        assert!(removed.len() == 5 && !removed.contains_key("teres_minor"), "{removed:?}");
        let text = s.resolved_toml();
        assert!(text.contains(&format!("file = \"bundled: {BUNDLED_EMG_NAME}\"")), "{text}");
        assert!(s.model_parameters_note().contains(&format!("sharing.emg.file = bundled: {BUNDLED_EMG_NAME}")));
        let again = parse(&text).unwrap().scenario.sharing.emg;
        assert_eq!((again.file, again.min_activation_by_unit), (EmgFile::Bundled, Some(by_unit)));
        let e = parse("[sharing.emg]\nfile = \"bundled: other.csv\"\n").unwrap_err().to_string();
        assert!(e.contains("other.csv") && e.contains(BUNDLED_EMG_NAME), "{e}");
    }

    #[test]
    fn a_file_of_whitespace_and_comments_is_refused_as_empty() {
        for text in ["", "  \n\t\n", "# only a comment\n\n   # another\n"] {
            let e = parse(text).unwrap_err();
            assert!(matches!(e, ScenarioError::Empty { .. }), "{text:?}: {e}");
            let message = e.to_string();
            assert!(message.starts_with("test.toml: the scenario file is empty"), "{message}");
        }
    }

    #[test]
    fn unknown_key_is_an_error_naming_it_and_its_line() {
        let e = parse("[material]\npoisson = 0.3\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `poisson`"), "{e}");
        assert!(e.contains("line 2"), "{e}");
        assert!(e.contains("test.toml"), "{e}");
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("[implant]\nthickness_mm = -1.0\n", "implant.thickness_mm"),
            ("[material]\npoisson_ratio = 0.5\n", "material.poisson_ratio"),
            ("[implant]\nhead_radius_mm = 31.0\n", "implant.head_radius_mm"),
            ("[implant]\nmesh = \"no/such/file.msh\"\n", "implant.mesh"),
            ("[load]\nhead_force_n = [0.0, 0.0, 500.0]\n", "load.head_force_n"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    #[test]
    fn the_old_stability_cone_key_says_what_to_write_instead() {
        let e = parse("[sharing]\nstability_cone_deg = 25.0\n").unwrap_err().to_string();
        assert!(e.contains("sharing.stability_cone_deg") && e.contains("test.toml"), "{e}");
        assert!(e.contains(r#"stability = { kind = "cone", half_angle_deg = 25.0 }"#), "{e}");
    }

    #[test]
    fn stability_kinds_parse_and_bad_values_name_their_key() {
        for (text, want) in [
            ("[sharing]\n", DEFAULT_STABILITY),
            ("[sharing]\nstability = { kind = \"none\" }\n", StabilitySpec::None),
            ("[sharing]\nstability = { kind = \"implant\" }\n", StabilitySpec::Implant { margin_deg: 0.0, patch_margin: false }),
            ("[sharing]\nstability = { kind = \"implant\", margin_deg = 2.0 }\n", StabilitySpec::Implant { margin_deg: 2.0, patch_margin: false }),
            ("[sharing]\nstability = { kind = \"cone\", half_angle_deg = 20.0 }\n", StabilitySpec::Cone { half_angle_deg: 20.0 }),
        ] {
            assert_eq!(parse(text).unwrap().scenario.sharing.stability, want, "{text}");
        }
        for (text, key) in [
            ("[sharing]\nstability = { kind = \"cone\", half_angle_deg = 95.0 }\n", "sharing.stability.half_angle_deg"),
            // the default rim's smallest angle is asin(15/30) = 30°
            ("[sharing]\nstability = { kind = \"implant\", margin_deg = 31.0 }\n", "sharing.stability.margin_deg"),
            ("[sharing]\nmin_activation = 1.0\n", "sharing.min_activation"),
            ("[sharing.min_activation_by_unit]\nsupraspinatus = -0.1\n", "sharing.min_activation_by_unit.supraspinatus"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = parse("[sharing]\nstability = { kind = \"cone\", half_angle = 20.0 }\n").unwrap_err().to_string();
        assert!(e.contains("half_angle"), "{e}");
        let e = parse("[sharing]\nstability = { kind = \"wall\" }\n").unwrap_err().to_string();
        assert!(e.contains("wall"), "{e}");
    }

    #[test]
    fn check_names_the_co_contraction_assumptions_as_model_parameters() {
        let s = parse("[sharing]\nmin_activation = 0.02\n[sharing.min_activation_by_unit]\nsupraspinatus = 0.1\n").unwrap();
        let note = s.model_parameters_note();
        assert!(note.contains("Model parameters") && note.contains("sharing.min_activation = 0.02"), "{note}");
        assert!(note.contains("sharing.min_activation_by_unit.supraspinatus = 0.1 (co-contraction assumption)"), "{note}");
        assert!(note.contains("sharing.stability = implant: the joint force within the implant's rim (margin 0° + the half-angle of its Hertz contact patch)"), "{note}");
    }

    #[test]
    fn a_motion_takes_its_defaults_and_excludes_the_sweep() {
        let text = "[motion]\nfile = \"../data/thoracoscapular/ABD21.mot\"\nmodel = \"../data/thoracoscapular/TSM_subject_2kgWeight.osim\"\n";
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/test.toml");
        let s = LoadedScenario::from_str(text, &path).unwrap();
        let m = s.scenario.motion.as_ref().unwrap();
        assert_eq!((m.every, m.filter_cutoff_hz, m.hand_mass_kg), (1, motion::DEFAULT_FILTER_CUTOFF_HZ, 0.0));
        assert_eq!(m.phases, Some(motion::PhaseRule::SplitAtPeakElevation));
        let resolved = s.resolved_toml();
        assert!(resolved.contains("filter_cutoff_hz = 6.0") && !resolved.contains("[kinematics]"), "{resolved}");
        assert!(LoadedScenario::from_str(&resolved, &path).is_ok());
        let e = LoadedScenario::from_str(&format!("{text}[kinematics]\narm_mass_kg = 3.0\n"), &path).unwrap_err().to_string();
        assert!(e.contains("[kinematics]") && e.contains("[motion]") && e.contains("test.toml"), "{e}");
        for (extra, key) in [
            ("every = 0\n", "motion.every"),
            ("filter_cutoff_hz = -1.0\n", "motion.filter_cutoff_hz"),
            ("hand_mass_kg = -2.0\n", "motion.hand_mass_kg"),
            ("body_mass_kg = 0.0\n", "motion.body_mass_kg"),
        ] {
            let e = LoadedScenario::from_str(&format!("{text}{extra}"), &path).unwrap_err().to_string();
            assert!(e.contains(key), "{extra}: {e}");
        }
        let e = LoadedScenario::from_str(&format!("{text}filter_hz = 6.0\n"), &path).unwrap_err().to_string();
        assert!(e.contains("unknown field `filter_hz`"), "{e}");
        // the defaults found at run time are named by `glenosim check`
        let note = s.run_time_defaults_note();
        assert!(note.contains("motion.body_mass_kg = (humerus + ulna + radius") && note.contains("peak joint force"), "{note}");
        assert!(parse("[kinematics]\n").unwrap().run_time_defaults_note().is_empty());
    }

    #[test]
    fn pressure_maps_are_chosen_by_time_in_a_motion_and_by_elevation_in_a_sweep() {
        let text = "[motion]\nfile = \"../data/thoracoscapular/ABD21.mot\"\nmodel = \"../data/thoracoscapular/TSM_subject_2kgWeight.osim\"\n";
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/test.toml");
        let s = LoadedScenario::from_str(&format!("{text}[output]\npressure_map_times_s = [1.5, 3.0]\n"), &path).unwrap();
        assert_eq!(s.scenario.output.pressure_map_times_s, Some(vec![1.5, 3.0]));
        let resolved = s.resolved_toml();
        assert!(resolved.contains("pressure_map_times_s") && !resolved.contains("pressure_map_angles_deg"), "{resolved}");
        assert!(!s.run_time_defaults_note().contains("pressure_map_times_s"));
        for (output, key) in [("pressure_map_angles_deg = [90.0]", "output.pressure_map_angles_deg"), ("pressure_map_times_s = []", "output.pressure_map_times_s")] {
            let e = LoadedScenario::from_str(&format!("{text}[output]\n{output}\n"), &path).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("test.toml"), "{output}: {e}");
        }
        let e = parse("[kinematics]\n[output]\npressure_map_times_s = [1.0]\n").unwrap_err().to_string();
        assert!(e.contains("output.pressure_map_times_s") && e.contains("[motion]"), "{e}");
    }

    #[test]
    fn resolved_scenario_round_trips_through_toml() {
        let s = parse("[load]\nhead_force_n = [0.0, 0.0, -500.0]\n").unwrap();
        let again = parse(&s.resolved_toml()).unwrap();
        assert_eq!(again.scenario.load.unwrap().head_force_n, [0.0, 0.0, -500.0]);
        assert_eq!(again.scenario.mesh.contact_size_mm, s.scenario.mesh.contact_size_mm);
    }
}
