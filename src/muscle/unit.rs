//! A muscle unit ready to evaluate: its points in glenosim frames (mm), its wrap surface and
//! force parameters. The one domain type of a muscle: `scenario::muscles` builds it from a
//! `[[muscle]]` table (MoBL-ARMS points converted there).
//!
//! Path layout: `scapula_points_mm` (origin first, then the scapula-side via points, in the
//! scapula frame), then the joint-crossing segment (the only one whose length changes with the
//! pose, and the only one that wraps), then `humerus_points_mm` (from the joint side to the
//! insertion, in the humerus frame relative to the head centre).

use nalgebra::Vector3;

use super::force_length::ForceLength;

/// The bone a wrap surface is fixed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bone {
    /// Scapula (fixed in space at a pose).
    Scapula,
    /// Humerus (rotates with the pose, translates with the head centre).
    Humerus,
}

/// Wrap surface of the joint-crossing segment.
#[derive(Debug, Clone, PartialEq)]
pub enum WrapSurface {
    /// The implant head: sphere at the current head centre, radius head + offset.
    HumeralHead {
        /// Added to the head radius, mm.
        radius_offset_mm: f64,
    },
    /// Infinite cylinder fixed to a bone.
    Cylinder {
        /// Bone it is fixed to.
        bone: Bone,
        /// Point of the axis: scapula frame, or humerus frame relative to the head centre; mm.
        centre_mm: Vector3<f64>,
        /// Unit axis in the same frame.
        axis: Vector3<f64>,
        /// Radius, mm.
        radius_mm: f64,
    },
}

/// One muscle unit.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleUnit {
    /// Unique name.
    pub name: String,
    /// Origin and scapula-side via points, scapula frame, mm (clavicle points attached with the
    /// rest transform).
    pub scapula_points_mm: Vec<Vector3<f64>>,
    /// Humerus-side via points and insertion (last), humerus frame relative to the head centre, mm.
    pub humerus_points_mm: Vec<Vector3<f64>>,
    /// Wrap surface of the joint-crossing segment, if any.
    pub wrap: Option<WrapSurface>,
    /// PCSA, cm².
    pub pcsa_cm2: f64,
    /// Specific tension, N/cm².
    pub specific_tension_n_per_cm2: f64,
    /// Optimal fibre length, mm.
    pub optimal_fibre_length_mm: f64,
    /// Tendon slack length, mm.
    pub tendon_slack_length_mm: f64,
    /// Pennation at optimal fibre length, degrees.
    pub pennation_deg: f64,
    /// Active force–length curve.
    pub force_length: ForceLength,
    /// Whether the passive force is computed.
    pub passive_force: bool,
}

impl MuscleUnit {
    /// The scapula-side end of the joint-crossing segment (last scapula point), scapula frame.
    pub fn scapula_joint_point_mm(&self) -> Vector3<f64> {
        // scenario::muscles builds every unit with at least its origin
        self.scapula_points_mm.last().copied().unwrap_or_else(Vector3::zeros)
    }

    /// The humerus-side end of the joint-crossing segment, humerus frame relative to the head centre.
    pub fn humerus_joint_point_mm(&self) -> Vector3<f64> {
        self.humerus_points_mm.first().copied().unwrap_or_else(Vector3::zeros)
    }

    /// The unit on a head whose centre sits at `offset_humerus_mm` from the anatomical centre
    /// (humerus frame; `geometry::HeadPlacement`): the bone stays where it is, so every
    /// humerus-side point and humerus-fixed cylinder, held relative to the head centre, moves
    /// by −offset (h′ = h − o). Scapula points and a head wrap (centred on the head) are unchanged.
    pub fn with_head_offset(&self, offset_humerus_mm: Vector3<f64>) -> MuscleUnit {
        let mut unit = self.clone();
        for h in &mut unit.humerus_points_mm {
            *h -= offset_humerus_mm;
        }
        if let Some(WrapSurface::Cylinder { bone: Bone::Humerus, centre_mm, .. }) = &mut unit.wrap {
            *centre_mm -= offset_humerus_mm;
        }
        unit
    }

    /// Maximal isometric force at optimal length, k · PCSA, N.
    pub fn peak_force_n(&self) -> f64 {
        self.specific_tension_n_per_cm2 * self.pcsa_cm2
    }
}
