//! What the force sharing of a study is: which methods run side by side over the same poses,
//! how their QPs are solved, how units without EMG are treated, and the glenohumeral
//! stability choice. `scenario` builds it from `[sharing]`; its `Default` is what an empty
//! `[sharing]` table (or none) means, and the scenario's defaults are taken from it.
//!
//! New options (further constraints, criteria) are new fields here with their default in
//! [`SharingSettings::default`], read by the pose problem through `PoseSharing`.

use serde::{Deserialize, Serialize};

use super::{QpAlgorithm, StabilityLimit, UntrackedTreatment};

/// A force-sharing method of the abduction study (its name is the scenario's and the
/// results' label).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SharingMethod {
    /// Minimum sum of squared muscle stresses.
    Stress,
    /// Tracking of measured activations (an EMG table), untracked units by `EmgSettings::untracked`.
    Emg,
}

impl SharingMethod {
    pub fn name(&self) -> &'static str {
        match self {
            SharingMethod::Stress => "stress",
            SharingMethod::Emg => "emg",
        }
    }
}

/// Elevations outside the angles of the EMG table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EmgOutsideRange {
    /// The sweep must lie within the table's angles.
    #[default]
    Error,
    /// The first (last) row's activations hold below (above) the table.
    Hold,
}

/// How the EMG method treats what its table does not say.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmgSettings {
    /// Units without a column in the table (default: the stress criterion, σ_ref = 0.33 MPa).
    pub untracked: UntrackedTreatment,
    /// Elevations outside the table (default: an error before anything runs).
    pub outside_range: EmgOutsideRange,
}

/// The sharing of a study, every method.
#[derive(Debug, Clone, PartialEq)]
pub struct SharingSettings {
    /// Methods, in the order they run and are reported. Default: the stress criterion alone
    /// (the EMG method needs a table the user provides).
    pub methods: Vec<SharingMethod>,
    /// How the QPs are solved (both give the same forces). Default: null space.
    pub algorithm: QpAlgorithm,
    /// The EMG method's treatment of untracked units and of elevations outside its table.
    pub emg: EmgSettings,
    /// The glenohumeral stability choice on the joint force (`StabilityLimit`: none, the implant's rim,
    /// a chosen cone, or the soft penalty). Default: none (the muscles alone hold the head).
    pub stability: StabilityLimit,
}

impl Default for SharingSettings {
    fn default() -> Self {
        Self { methods: vec![SharingMethod::Stress], algorithm: QpAlgorithm::default(), emg: EmgSettings::default(), stability: StabilityLimit::None }
    }
}
