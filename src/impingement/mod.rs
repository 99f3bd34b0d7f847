//! Impingement and clearance: how close the humeral component comes to the glenoid's rim and to
//! the scapula at a pose, and whether a muscle's path passes through the scapula. The distance
//! queries are parry's (`parry3d_f64`): the scapula is a `TriMesh` with its bounding-volume
//! hierarchy (built once per study, in [`ImpingementGeometry::new`]), the rim a closed
//! `Polyline`, the component's parts `Cylinder`s; composite-against-convex queries walk the BVH
//! (docs/MODEL.md §15).
//!
//! **The humeral component** (humerus frame, relative to the head centre c; the cut's axes are
//! `geometry::humeral_cut`'s: lateral e_lat, anterior e_ant, the head's axis n). A head of radius
//! R and height h above the cut sits with its centre R − h below the cut at zero offset; the cut
//! is fixed on the bone, so with the head moved by o on it the cut plane passes through
//! (R − h) n − o, at the signed distance δ = R − h − o·n above the head centre. Its parts:
//! - the *base disc* of the head: the circle where the head's sphere meets the cut, radius
//!   √(R² − δ²), centred at δ n, drawn as a 1 mm collar below the cut (the metal edge);
//! - the *neck*: a cylinder of radius r_n and length L_n below the cut on the bone's (anatomical)
//!   head axis, from (R − h) n − o down to (R − h − L_n) n − o.
//!
//! At a pose the parts are moved to the scapula frame by x = c + R_GH x_h.
//!
//! **Clearance** of a part and a surface: parry's distance when they are apart; when they overlap,
//! minus the penetration depth (parry's contact query), so the clearance is signed and crosses 0
//! at contact. The pose's clearance to a surface is the smaller of its two parts'.
//!
//! **First contact** over a sweep: the first elevation at which a clearance reaches 0, found by
//! linear interpolation between the last pose above 0 and the first at or below.
//!
//! **Paths through the scapula**: each segment of a muscle's joint-crossing path (from its last
//! scapula point over any wrap to its first humerus point) is cast as a ray against the scapula's
//! mesh; a hit more than [`PATH_END_MARGIN_MM`] from both ends flags the unit at that pose. The
//! fixed scapula-side segments are the model's and are not checked.

use nalgebra::{Rotation3, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query::{self, ClosestPoints, Ray, RayCast};
use parry3d_f64::shape::{Cylinder, Polyline, Shape, TriMesh};
use serde::Serialize;
use thiserror::Error;

use crate::geometry::{GlenoidFrame, HumeralCut};
use crate::input::triangle_surface::TriangleSurface;
use crate::mesh::generator::rim_polar_angle_rad;

/// Thickness of the base disc (the metal edge of the head at the cut), mm.
pub const DISC_THICKNESS_MM: f64 = 1.0;
/// Points of the rim polyline (one every 1° of azimuth).
pub const RIM_POINTS: usize = 360;
/// A path segment's hit on the scapula within this of either end is not counted (its ends are
/// attachment or wrap points lying on or next to the bone), mm.
pub const PATH_END_MARGIN_MM: f64 = 1.0;
/// Clearances are searched up to this distance, mm (anything farther is reported as farther).
pub const SEARCH_DISTANCE_MM: f64 = 1.0e4;

/// A component or surface that cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ImpingementError {
    /// A dimension of the humeral component is out of its domain.
    #[error("{key}: {message}")]
    InvalidValue { key: String, message: String },
    /// A bone surface cannot be used.
    #[error("{file}: {message}")]
    Surface { file: String, message: String },
}

/// The humeral component's parts in the humerus frame, relative to the head centre (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumeralComponent {
    /// The head's axis n (unit), from the cut into the head.
    pub axis: Vector3<f64>,
    /// Centre of the base disc's collar.
    pub disc_centre_mm: Vector3<f64>,
    /// Radius of the base disc, √(R² − δ²).
    pub disc_radius_mm: f64,
    /// Centre of the neck cylinder.
    pub neck_centre_mm: Vector3<f64>,
    /// Radius of the neck.
    pub neck_radius_mm: f64,
    /// Length of the neck below the cut.
    pub neck_length_mm: f64,
}

impl HumeralComponent {
    /// The component of a head of radius `head_radius_mm` and height `head_height_mm` above the
    /// cut, moved by `offset_humerus_mm` on the cut (module comment), with a neck of radius
    /// `neck_radius_mm` and length `neck_length_mm`.
    pub fn new(
        head_radius_mm: f64,
        head_height_mm: f64,
        neck_radius_mm: f64,
        neck_length_mm: f64,
        cut: &HumeralCut,
        offset_humerus_mm: Vector3<f64>,
    ) -> Result<Self, ImpingementError> {
        let bad = |key: &str, message: String| ImpingementError::InvalidValue { key: key.into(), message };
        for (key, v) in [
            ("impingement.head_height_mm", head_height_mm),
            ("impingement.neck_radius_mm", neck_radius_mm),
            ("impingement.neck_length_mm", neck_length_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(key, format!("must be a positive number (mm), got {v}")));
            }
        }
        let n = cut.normal;
        let delta = head_radius_mm - head_height_mm - offset_humerus_mm.dot(&n);
        if delta.abs() >= head_radius_mm {
            return Err(bad(
                "impingement.head_height_mm",
                format!(
                    "the cut lies {delta:.2} mm from the head centre along its axis, outside the head (radius {head_radius_mm} mm): \
                     the head height ({head_height_mm} mm) with implant.head_offset_height_mm must leave a cap of height in (0, 2R)"
                ),
            ));
        }
        let disc_radius_mm = (head_radius_mm * head_radius_mm - delta * delta).sqrt();
        if neck_radius_mm > disc_radius_mm {
            return Err(bad(
                "impingement.neck_radius_mm",
                format!("the neck ({neck_radius_mm} mm) must not be wider than the head's base ({disc_radius_mm:.2} mm)"),
            ));
        }
        let cut_point = (head_radius_mm - head_height_mm) * n - offset_humerus_mm;
        Ok(Self {
            axis: n,
            disc_centre_mm: (delta - 0.5 * DISC_THICKNESS_MM) * n,
            disc_radius_mm,
            neck_centre_mm: cut_point - 0.5 * neck_length_mm * n,
            neck_radius_mm,
            neck_length_mm,
        })
    }
}

/// Which part of the humeral component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// The head's base disc at the cut.
    BaseDisc,
    /// The neck below the cut.
    Neck,
}

impl Part {
    pub fn name(self) -> &'static str {
        match self {
            Part::BaseDisc => "base_disc",
            Part::Neck => "neck",
        }
    }
}

/// The clearance between the component and one surface at a pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SurfaceClearance {
    /// Signed clearance, mm: distance apart, minus the penetration depth when overlapping.
    pub clearance_mm: f64,
    /// The part nearest the surface.
    pub part: Part,
    /// The nearest point of the surface, glenoid frame, mm.
    pub point_glenoid_mm: [f64; 3],
}

/// The rim and scapula against which the component is checked, in the scapula frame, built once.
pub struct ImpingementGeometry {
    pub component: HumeralComponent,
    frame: GlenoidFrame,
    rim: Polyline,
    scapula: Option<TriMesh>,
    disc: Cylinder,
    neck: Cylinder,
}

fn vector(v: Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn vector3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

impl ImpingementGeometry {
    /// The glenoid's rim (an ellipse of extents `rim_ap_mm` × `rim_si_mm` on the articular sphere of
    /// radius `glenoid_radius_mm`, placed by `frame`) and the scapula's surface (scapula frame, mm;
    /// `None`: the rim only); `scapula_name` names the surface in errors.
    pub fn new(
        component: HumeralComponent,
        frame: GlenoidFrame,
        (glenoid_radius_mm, rim_ap_mm, rim_si_mm): (f64, f64, f64),
        scapula: Option<(&TriangleSurface, &str)>,
    ) -> Result<Self, ImpingementError> {
        let r = glenoid_radius_mm;
        let rim_points: Vec<Vector> = (0..RIM_POINTS)
            .map(|k| {
                let phi = k as f64 * std::f64::consts::TAU / RIM_POINTS as f64;
                let theta = rim_polar_angle_rad(r, rim_ap_mm, rim_si_mm, phi);
                // on the articular sphere (centre (0, 0, R) in the glenoid frame), θ from its bottom
                let p = Vector3::new(r * theta.sin() * phi.cos(), r * theta.sin() * phi.sin(), r * (1.0 - theta.cos()));
                vector(frame.point_to_scapula(p))
            })
            .collect();
        let loop_indices = (0..RIM_POINTS as u32).map(|k| [k, (k + 1) % RIM_POINTS as u32]).collect();
        let rim = Polyline::new(rim_points, Some(loop_indices));
        let scapula = match scapula {
            Some((surface, name)) => {
                let vertices = surface.vertices_mm.iter().map(|&[x, y, z]| Vector::new(x, y, z)).collect();
                Some(TriMesh::new(vertices, surface.triangles.clone()).map_err(|e| ImpingementError::Surface {
                    file: name.to_string(),
                    message: format!("not a usable triangle mesh: {e}"),
                })?)
            }
            None => None,
        };
        let disc = Cylinder::new(0.5 * DISC_THICKNESS_MM, component.disc_radius_mm);
        let neck = Cylinder::new(0.5 * component.neck_length_mm, component.neck_radius_mm);
        Ok(Self { component, frame, rim, scapula, disc, neck })
    }

    /// Whether a scapula surface is checked.
    pub fn has_scapula(&self) -> bool {
        self.scapula.is_some()
    }

    /// The parts' poses in the scapula frame with the head centre at `head_centre_mm` and the humerus
    /// turned by `humerus_to_scapula` (a parry cylinder's axis is its local y).
    fn part_poses(&self, head_centre_mm: Vector3<f64>, humerus_to_scapula: &Rotation3<f64>) -> [(Part, &Cylinder, Pose); 2] {
        let c = &self.component;
        let axis = vector(humerus_to_scapula * c.axis);
        let turn = Rot3::from_rotation_arc(Vector::Y, axis);
        let at = |centre: Vector3<f64>| Pose::from_parts(vector(head_centre_mm + humerus_to_scapula * centre), turn);
        [(Part::BaseDisc, &self.disc, at(c.disc_centre_mm)), (Part::Neck, &self.neck, at(c.neck_centre_mm))]
    }

    /// The signed clearance of one part at `pose` against `surface` (identity pose), and the surface's
    /// nearest point (scapula frame).
    fn part_clearance(part: &Cylinder, pose: &Pose, surface: &dyn Shape) -> (f64, Vector3<f64>) {
        let id = Pose::IDENTITY;
        match query::closest_points(pose, part, &id, surface, SEARCH_DISTANCE_MM) {
            Ok(ClosestPoints::WithinMargin(on_part, on_surface)) => ((on_part - on_surface).length(), vector3(on_surface)),
            Ok(ClosestPoints::Intersecting) => match query::contact(pose, part, &id, surface, 0.0) {
                Ok(Some(contact)) => (contact.dist.min(0.0), vector3(contact.point2)),
                _ => (0.0, vector3(pose.translation)),
            },
            Ok(ClosestPoints::Disjoint) | Err(_) => (f64::INFINITY, Vector3::from_element(f64::NAN)),
        }
    }

    fn clearance_to(&self, head_centre_mm: Vector3<f64>, humerus_to_scapula: &Rotation3<f64>, surface: &dyn Shape) -> SurfaceClearance {
        let mut best: Option<SurfaceClearance> = None;
        for (part, shape, pose) in self.part_poses(head_centre_mm, humerus_to_scapula) {
            let (d, point) = Self::part_clearance(shape, &pose, surface);
            if best.is_none_or(|b| d < b.clearance_mm) {
                best = Some(SurfaceClearance { clearance_mm: d, part, point_glenoid_mm: self.frame.point_to_glenoid(point).into() });
            }
        }
        best.expect("two parts")
    }

    /// The component's clearance to the rim at a pose.
    pub fn rim_clearance(&self, head_centre_mm: Vector3<f64>, humerus_to_scapula: &Rotation3<f64>) -> SurfaceClearance {
        self.clearance_to(head_centre_mm, humerus_to_scapula, &self.rim)
    }

    /// The component's clearance to the scapula at a pose (`None` without a scapula surface).
    pub fn scapula_clearance(&self, head_centre_mm: Vector3<f64>, humerus_to_scapula: &Rotation3<f64>) -> Option<SurfaceClearance> {
        self.scapula.as_ref().map(|mesh| self.clearance_to(head_centre_mm, humerus_to_scapula, mesh))
    }

    /// Whether the polyline `points` (scapula frame, mm) crosses the scapula's surface more than
    /// [`PATH_END_MARGIN_MM`] from the ends of each of its segments.
    pub fn crosses_scapula(&self, points: &[Vector3<f64>]) -> bool {
        let Some(mesh) = &self.scapula else { return false };
        points.windows(2).any(|w| {
            let v = w[1] - w[0];
            let length = v.norm();
            if length <= 2.0 * PATH_END_MARGIN_MM {
                return false;
            }
            let dir = v / length;
            let ray = Ray::new(vector(w[0] + PATH_END_MARGIN_MM * dir), vector(dir));
            mesh.cast_ray(&Pose::IDENTITY, &ray, length - 2.0 * PATH_END_MARGIN_MM, false).is_some()
        })
    }
}

/// The first x at which `values` (over increasing `xs`) reaches 0 from above, by linear interpolation
/// between the last value above 0 and the first at or below; `None` if it never does or starts at or
/// below 0 (then the first x, flagged by the caller). Non-finite values break the search.
pub fn first_contact(xs: &[f64], values: &[f64]) -> Option<f64> {
    let mut last_above: Option<(f64, f64)> = None;
    for (&x, &v) in xs.iter().zip(values) {
        if !v.is_finite() {
            last_above = None;
            continue;
        }
        if v <= 0.0 {
            return Some(match last_above {
                Some((x0, v0)) => x0 + (x - x0) * v0 / (v0 - v),
                None => x,
            });
        }
        last_above = Some((x, v));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_contact_interpolates_and_handles_the_ends() {
        assert_eq!(first_contact(&[0.0, 1.0, 2.0], &[2.0, 1.0, -1.0]), Some(1.5));
        assert_eq!(first_contact(&[0.0, 1.0], &[1.0, 0.5]), None);
        assert_eq!(first_contact(&[0.0, 1.0], &[-1.0, 0.5]), Some(0.0));
        assert_eq!(first_contact(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, -1.0]), Some(2.0));
    }

    #[test]
    fn component_parts_sit_on_the_cut() {
        let cut = HumeralCut::standard();
        let c = HumeralComponent::new(24.0, 19.0, 12.0, 15.0, &cut, Vector3::zeros()).unwrap();
        // δ = R − h = 5 mm: disc radius √(24² − 5²)
        assert!((c.disc_radius_mm - (24f64 * 24.0 - 25.0).sqrt()).abs() < 1e-12);
        assert!((c.disc_centre_mm - 4.5 * cut.normal).norm() < 1e-12);
        assert!((c.neck_centre_mm - (5.0 - 7.5) * cut.normal).norm() < 1e-12);
        // the head lifted 2 mm off the cut: the cut 3 mm above its centre, the neck stays on the bone
        let up = HumeralComponent::new(24.0, 19.0, 12.0, 15.0, &cut, 2.0 * cut.normal).unwrap();
        assert!((up.disc_radius_mm - (24f64 * 24.0 - 9.0).sqrt()).abs() < 1e-12);
        assert!((up.neck_centre_mm - (c.neck_centre_mm - 2.0 * cut.normal)).norm() < 1e-12);
        assert!(HumeralComponent::new(24.0, 50.0, 12.0, 15.0, &cut, Vector3::zeros()).is_err());
        assert!(HumeralComponent::new(24.0, 19.0, 30.0, 15.0, &cut, Vector3::zeros()).unwrap_err().to_string().contains("neck_radius_mm"));
    }
}
