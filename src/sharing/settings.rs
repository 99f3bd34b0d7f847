//! What the force sharing of a study is: which methods run side by side over the same poses,
//! how their QPs are solved, how units without EMG are treated, and the glenohumeral
//! stability choice. `scenario` builds it from `[sharing]`; what an empty `[sharing]` means (the
//! default study's sharing) is written once, in `scenario::SharingSpec::default`, so these types
//! have no defaults of their own.
//!
//! New options (further constraints, criteria) are new fields here, with their default in the
//! scenario's `[sharing]` table, read by the pose problem through `PoseSharing`.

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EmgOutsideRange {
    /// The sweep must lie within the table's angles.
    Error,
    /// The first (last) row's activations hold below (above) the table.
    Hold,
}

/// How the EMG method treats what its table does not say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgSettings {
    /// Units without a column in the table.
    pub untracked: UntrackedTreatment,
    /// Elevations outside the table.
    pub outside_range: EmgOutsideRange,
}

/// The sharing of a study, every method.
#[derive(Debug, Clone, PartialEq)]
pub struct SharingSettings {
    /// Methods, in the order they run and are reported.
    pub methods: Vec<SharingMethod>,
    /// How the QPs are solved (both give the same forces).
    pub algorithm: QpAlgorithm,
    /// The EMG method's treatment of untracked units and of elevations outside its table.
    pub emg: EmgSettings,
    /// The glenohumeral stability choice on the joint force (`StabilityLimit`: none, the implant's rim,
    /// a chosen cone, or the soft penalty).
    pub stability: StabilityLimit,
}
