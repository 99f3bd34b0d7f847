//! Geometry: frames and rotations (ISB, Wu et al. 2005), the placement of the glenoid implant
//! on the scapula, the scapular rhythm and the arm kinematics of a pose.
//!
//! Owns:
//! - [`rotation`]: elementary rotations and the ISB Euler sequences (scapula Y-X'-Z'',
//!   humerus Y-X'-Y'').
//! - [`frames`]: MoBL-ARMS ↔ glenosim frames (R_rest), the seated head centre, [`GlenoidFrame`].
//! - [`humeral_cut`]: the humeral cut's axes and the head's placement on it ([`HeadPlacement`]).
//! - [`rhythm`]: [`ScapularRhythm`] (McClure 2001 table, constant ratio, user CSV).
//! - [`kinematics`]: [`ArmPose`] and [`arm_pose`]: R_GH = R_STᵀ · R_HT, g_scapula = R_STᵀ·(0,−1,0).
//!
//! Every length is in mm, every angle in degrees. Everything downstream (muscles, contact,
//! solve) works in the scapula frame: x anterior, y superior, z lateral, fixed at each pose.
//! Knows nothing of muscles, meshes, solving or the scenario schema (`scenario` builds these
//! types; `input::rhythm_csv` reads rhythm tables into them).

use thiserror::Error;

pub mod frames;
pub mod humeral_cut;
pub mod kinematics;
pub mod rhythm;
pub mod rotation;

pub use frames::{reference_head_centre_mm, GlenoidFrame};
pub use humeral_cut::{HeadPlacement, HumeralCut};
pub use kinematics::{arm_pose, sweep_angles_deg, ArmPose, Kinematics, GRAVITY_M_PER_S2};
pub use rhythm::{OutsideRange, ScapulaAngles, ScapularRhythm};

/// Errors of the geometry module, each naming the scenario key or file it comes from.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GeometryError {
    /// A scenario value is out of its domain.
    #[error("{key}: {message}")]
    InvalidValue {
        /// Scenario key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A rhythm CSV could not be read.
    #[error("{file}: {message}")]
    RhythmFile {
        /// File path.
        file: String,
        /// I/O message.
        message: String,
    },
    /// A rhythm CSV has a bad line or column (1-based).
    #[error("{file}:{line}:{column}: {message}")]
    RhythmCsv {
        /// File path or name.
        file: String,
        /// Line, 1-based.
        line: u64,
        /// Column (field), 1-based.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The sweep leaves the rhythm table and extrapolation is not allowed.
    #[error(
        "elevation {elevation_deg}° is outside the rhythm table {table} ({min_deg}° to {max_deg}°); \
         set {key}.outside_range = \"linear\" or \"hold\" to allow it, or narrow kinematics.elevation_deg"
    )]
    OutsideRhythmRange {
        /// Requested humerothoracic elevation, degrees.
        elevation_deg: f64,
        /// First table elevation, degrees.
        min_deg: f64,
        /// Last table elevation, degrees.
        max_deg: f64,
        /// Table file or name.
        table: String,
        /// Scenario key of the rhythm.
        key: String,
    },
}
