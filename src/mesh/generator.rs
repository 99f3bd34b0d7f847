//! Generator of the generic glenoid implant: a graded linear-tetrahedron mesh of a spherical-cap
//! layer with an elliptical rim.
//!
//! # Geometry (glenoid frame, mm)
//! Origin at the centre of the articular surface, z its outward normal (towards the head),
//! y superior, x anterior. The articular surface is the concave sphere of radius
//! R = `glenoid_radius_mm` centred at C = (0, 0, R). Every point of the implant is
//!
//! ```text
//!     P = C + (R + s) ω,   ω = (sin θ cos φ, sin θ sin φ, −cos θ),   0 ≤ s ≤ thickness,
//! ```
//!
//! so the implant has a uniform thickness along the normal; s = 0 is the articular surface and
//! s = thickness the back face, bonded to bone. Laterally it is bounded by the cone through C and
//! the rim. The rim is the set of articular-surface points whose (x, y) projection lies on the
//! ellipse (x/a)² + (y/b)² = 1 with a = `rim_ap_mm`/2, b = `rim_si_mm`/2. Along azimuth φ its
//! polar angle is θ_rim(φ) = asin(r(φ)/R), with r(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2).
//!
//! The default implant ([`CapGeometry::default`]) has R = 30 mm, thickness 4 mm and a circular
//! 30 mm × 30 mm rim; a generic stand-in for a keeled or pegged polyethylene component
//! (the Aequalis CAD is not public).
//!
//! # Construction
//! 1. **Rings.** The articular surface is covered by rings θ = t_k θ_rim(φ) of the rim shape
//!    (t_0 = 0 is a single centre node, t_K = 1 the rim itself). Spacing between rings, measured
//!    along the surface on the rim's long axis, is `contact_size_mm` while the ring lies within
//!    `fine_radius_mm` of the centre (measured along the short axis, so the fine zone contains the
//!    geodesic disc of that radius), then grows by `growth` per ring up to `max_size_mm`; the
//!    graded steps are rescaled so that the last ring is the rim exactly.
//! 2. **Nodes on a ring** are spaced by the ring's size along the surface. On an elliptical rim
//!    the node density is weighted by θ_max/θ_rim(φ), so the spacing along the ring follows the
//!    (smaller) spacing between rings on the short axis and the triangles keep their shape.
//! 3. **Zipper triangulation** between consecutive rings, choosing the shorter diagonal (and never
//!    an inverted triangle), in the azimuthal-equidistant plane u = R θ (cos φ, sin φ).
//! 4. **Layers** through the thickness: first layer `contact_size_mm` at the articular side,
//!    growing by `growth`, capped at `max_size_mm`, the whole sequence scaled to fill the
//!    thickness exactly.
//! 5. **Prisms to tetrahedra.** Each prism (surface triangle × layer) is split into 3 tets with
//!    the conforming rule: on the quad face between surface vertices p < q the diagonal joins the
//!    bottom of p to the top of q. With the triangle's vertices sorted a < b < c the tets are
//!    (a₀ b₀ c₀ c₁), (a₀ b₀ b₁ c₁), (a₀ a₁ b₁ c₁); neighbouring prisms agree on every shared
//!    quad, so the mesh is conforming. Each tet is then ordered to positive volume.
//!
//! Node numbering is surface-node-major (node = p · n_node_layers + layer), rings from the centre
//! outwards, which keeps the stiffness matrix banded.

use std::f64::consts::PI;

use super::quality::{signed_volume, sub};
use super::{GlenoidMesh, MeshError};

/// Shape of the generic implant, mm. Keys in the scenario file: `implant.*`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapGeometry {
    /// Radius R of the concave articular sphere (`implant.glenoid_radius_mm`).
    pub glenoid_radius_mm: f64,
    /// Thickness of the layer along the normal (`implant.thickness_mm`).
    pub thickness_mm: f64,
    /// Supero-inferior (y) extent of the rim's (x, y) projection (`implant.rim_si_mm`).
    pub rim_si_mm: f64,
    /// Antero-posterior (x) extent of the rim's (x, y) projection (`implant.rim_ap_mm`).
    pub rim_ap_mm: f64,
}

impl Default for CapGeometry {
    /// The default generic implant: R = 30 mm, 4 mm thick, circular rim 30 mm × 30 mm.
    fn default() -> Self {
        CapGeometry {
            glenoid_radius_mm: 30.0,
            thickness_mm: 4.0,
            rim_si_mm: 30.0,
            rim_ap_mm: 30.0,
        }
    }
}

/// Element sizes, mm. Keys in the scenario file: `mesh.*`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshControls {
    /// Element size in the contact zone and first layer thickness (`mesh.contact_size_mm`).
    pub contact_size_mm: f64,
    /// Surface distance from the centre over which the size stays `contact_size_mm` (`mesh.fine_radius_mm`).
    pub fine_radius_mm: f64,
    /// Size ratio between neighbouring rings or layers outside the fine zone, in [1, 2] (`mesh.growth`).
    pub growth: f64,
    /// Largest element size (`mesh.max_size_mm`).
    pub max_size_mm: f64,
}

impl Default for MeshControls {
    /// Defaults: 0.4 mm in a 10 mm fine zone, growth 1.25, at most 2 mm.
    fn default() -> Self {
        MeshControls {
            contact_size_mm: 0.4,
            fine_radius_mm: 10.0,
            growth: 1.25,
            max_size_mm: 2.0,
        }
    }
}

/// Most nodes a generated mesh may have: guards against sizes that would exhaust memory.
pub const MAX_GENERATED_NODES: usize = 5_000_000;

impl CapGeometry {
    /// Solid angle (sr) seen from C of the region inside the rim:
    /// Ω = ∫₀^{2π} (1 − cos θ_rim(φ)) dφ, by the trapezoidal rule (spectrally accurate for this
    /// smooth periodic integrand).
    pub fn rim_solid_angle_sr(&self) -> f64 {
        let rim = RimShape::new(self);
        let n = 4096;
        let dphi = 2.0 * PI / n as f64;
        (0..n)
            .map(|i| 1.0 - rim.polar_angle(i as f64 * dphi).cos())
            .sum::<f64>()
            * dphi
    }

    /// θ_rim(φ) = asin(r(φ)/R) (radians), r(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2): the polar angle
    /// seen from the centre of curvature C of the rim along azimuth φ (radians, from anterior
    /// towards superior), which is also the angle from −z of the articular surface's normal
    /// there (docs/MODEL.md §2). The one definition of the rim's angle in the program.
    pub fn rim_polar_angle_rad(&self, azimuth_rad: f64) -> f64 {
        rim_polar_angle_rad(self.glenoid_radius_mm, self.rim_ap_mm, self.rim_si_mm, azimuth_rad)
    }


    /// Exact volume of the layer: V = Ω ((R + t)³ − R³) / 3.
    pub fn exact_volume_mm3(&self) -> f64 {
        let r = self.glenoid_radius_mm;
        let r_back = r + self.thickness_mm;
        self.rim_solid_angle_sr() * (r_back.powi(3) - r.powi(3)) / 3.0
    }

    /// Exact area of the articular surface: A = Ω R².
    pub fn exact_articular_area_mm2(&self) -> f64 {
        self.rim_solid_angle_sr() * self.glenoid_radius_mm.powi(2)
    }
}

/// Builds the graded Tet4 mesh of the implant described by `geometry` (see the module doc).
///
/// Errors name the offending scenario key when an argument is out of range.
pub fn generate_cap(
    geometry: &CapGeometry,
    controls: &MeshControls,
) -> Result<GlenoidMesh, MeshError> {
    validate(geometry, controls)?;
    let rim = RimShape::new(geometry);
    let steps = ring_steps(&rim, controls);
    let depths_mm = layer_depths_mm(geometry.thickness_mm, controls);
    let n_node_layers = depths_mm.len();
    let estimate = estimated_nodes(&rim, &steps, n_node_layers);
    if estimate > MAX_GENERATED_NODES {
        return Err(too_many_nodes(controls.contact_size_mm, estimate));
    }
    let surface = surface_triangulation(&rim, &steps)?;
    let n_nodes = surface.directions.len() * n_node_layers;

    // Nodes: C + (R + s) ω, surface-node-major.
    let radius = geometry.glenoid_radius_mm;
    let centre = [0.0, 0.0, radius];
    let node_index = |p: usize, layer: usize| p * n_node_layers + layer;
    let mut nodes_mm = Vec::with_capacity(n_nodes);
    for omega in &surface.directions {
        for s in &depths_mm {
            let r = radius + s;
            nodes_mm.push([
                centre[0] + r * omega[0],
                centre[1] + r * omega[1],
                centre[2] + r * omega[2],
            ]);
        }
    }

    // Tetrahedra: 3 per prism, conforming diagonal rule, then ordered to positive volume.
    let mut tets = Vec::with_capacity(3 * surface.triangles.len() * (n_node_layers - 1));
    for tri in &surface.triangles {
        let mut sorted = *tri;
        sorted.sort_unstable();
        let [a, b, c] = sorted;
        for layer in 0..n_node_layers - 1 {
            let (bottom, top) = (layer, layer + 1);
            let prism_tets = [
                [
                    node_index(a, bottom),
                    node_index(b, bottom),
                    node_index(c, bottom),
                    node_index(c, top),
                ],
                [
                    node_index(a, bottom),
                    node_index(b, bottom),
                    node_index(b, top),
                    node_index(c, top),
                ],
                [
                    node_index(a, bottom),
                    node_index(a, top),
                    node_index(b, top),
                    node_index(c, top),
                ],
            ];
            for mut tet in prism_tets {
                let v = signed_volume(
                    &nodes_mm[tet[0]],
                    &nodes_mm[tet[1]],
                    &nodes_mm[tet[2]],
                    &nodes_mm[tet[3]],
                );
                if v < 0.0 {
                    tet.swap(2, 3);
                }
                tets.push(tet);
            }
        }
    }

    // Surface triangles are counter-clockwise seen from +z, so their normal points towards C
    // (out of the implant) on the articular side; reversed on the back.
    let last = n_node_layers - 1;
    let articular_faces = surface
        .triangles
        .iter()
        .map(|t| {
            [
                node_index(t[0], 0),
                node_index(t[1], 0),
                node_index(t[2], 0),
            ]
        })
        .collect();
    let back_faces = surface
        .triangles
        .iter()
        .map(|t| {
            [
                node_index(t[0], last),
                node_index(t[2], last),
                node_index(t[1], last),
            ]
        })
        .collect();

    Ok(GlenoidMesh {
        nodes_mm,
        tets,
        articular_faces,
        back_faces,
        source: format!(
            "generated (R {} mm, thickness {} mm, rim SI {} × AP {} mm; size {} mm within {} mm, growth {}, max {} mm)",
            geometry.glenoid_radius_mm,
            geometry.thickness_mm,
            geometry.rim_si_mm,
            geometry.rim_ap_mm,
            controls.contact_size_mm,
            controls.fine_radius_mm,
            controls.growth,
            controls.max_size_mm
        ),
    })
}

fn validate(g: &CapGeometry, c: &MeshControls) -> Result<(), MeshError> {
    let bad = |key: &'static str, value: f64, reason: &str| {
        Err(MeshError::InvalidParameter {
            key,
            value,
            reason: reason.to_string(),
        })
    };
    let positive = [
        ("implant.glenoid_radius_mm", g.glenoid_radius_mm),
        ("implant.thickness_mm", g.thickness_mm),
        ("implant.rim_si_mm", g.rim_si_mm),
        ("implant.rim_ap_mm", g.rim_ap_mm),
        ("mesh.contact_size_mm", c.contact_size_mm),
        ("mesh.max_size_mm", c.max_size_mm),
    ];
    for (key, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return bad(key, value, "must be a positive finite number");
        }
    }
    if !(c.fine_radius_mm.is_finite() && c.fine_radius_mm >= 0.0) {
        return bad(
            "mesh.fine_radius_mm",
            c.fine_radius_mm,
            "must be a finite number ≥ 0",
        );
    }
    if !(c.growth.is_finite() && (1.0..=2.0).contains(&c.growth)) {
        return bad(
            "mesh.growth",
            c.growth,
            "must be between 1 and 2 (larger jumps make poor elements)",
        );
    }
    if c.max_size_mm < c.contact_size_mm {
        return bad(
            "mesh.max_size_mm",
            c.max_size_mm,
            &format!("must be ≥ mesh.contact_size_mm = {}", c.contact_size_mm),
        );
    }
    // The rim must lie on less than a hemisphere: both semi-axes below R.
    let (key, extent) = if g.rim_si_mm >= g.rim_ap_mm {
        ("implant.rim_si_mm", g.rim_si_mm)
    } else {
        ("implant.rim_ap_mm", g.rim_ap_mm)
    };
    if extent / 2.0 >= g.glenoid_radius_mm {
        return bad(
            key,
            extent,
            &format!(
                "the rim must lie on less than a hemisphere: half of it must be < implant.glenoid_radius_mm = {}",
                g.glenoid_radius_mm
            ),
        );
    }
    // Step counts are bounded before any loop runs: at most this many steps of contact_size fit
    // along the rim distance (< π R / 2) or the thickness.
    let longest = (g.glenoid_radius_mm * PI / 2.0).max(g.thickness_mm);
    if longest / c.contact_size_mm > 1e5 {
        return bad(
            "mesh.contact_size_mm",
            c.contact_size_mm,
            &format!("is too small: more than 100000 elements along {longest:.1} mm"),
        );
    }
    Ok(())
}

/// Number of nodes the mesh will have, from the ring steps (each ring's perimeter over its
/// spacing, bounded above using the long axis) and the layer count; computed before allocating.
fn estimated_nodes(rim: &RimShape, ring_steps: &[f64], n_node_layers: usize) -> usize {
    let theta_max = rim.max_polar_angle();
    let rim_distance: f64 = ring_steps.iter().sum();
    let mut distance = 0.0;
    let mut n_surface = 1.0;
    for (k, h) in ring_steps.iter().enumerate() {
        distance += h;
        let theta = theta_max * distance / rim_distance;
        let spacing = ring_steps.get(k + 1).map_or(*h, |outer| 0.5 * (h + outer));
        n_surface += (2.0 * PI * rim.radius_mm * theta.sin() / spacing).max(6.0) * theta_max
            / rim.min_polar_angle()
            + 1.0;
    }
    (n_surface * n_node_layers as f64).min(usize::MAX as f64 / 2.0) as usize
}

fn too_many_nodes(contact_size_mm: f64, n_nodes: usize) -> MeshError {
    MeshError::InvalidParameter {
        key: "mesh.contact_size_mm",
        value: contact_size_mm,
        reason: format!(
            "would give about {n_nodes} nodes, more than the limit of {MAX_GENERATED_NODES}"
        ),
    }
}

/// θ_rim(φ) = asin(r(φ)/R) (radians) of an elliptical rim whose (x, y) projection has extents
/// `rim_ap_mm` × `rim_si_mm` on a cavity of radius R, r(φ) = (cos²φ/a² + sin²φ/b²)^(−1/2),
/// a = rim_ap/2, b = rim_si/2, φ from anterior towards superior: the one formula of the rim's
/// angle, used by the generator, the fail-fast rim check and the `implant` stability limit.
pub fn rim_polar_angle_rad(glenoid_radius_mm: f64, rim_ap_mm: f64, rim_si_mm: f64, azimuth_rad: f64) -> f64 {
    let (a, b) = (rim_ap_mm / 2.0, rim_si_mm / 2.0);
    let (s, c) = azimuth_rad.sin_cos();
    let r = 1.0 / ((c / a).powi(2) + (s / b).powi(2)).sqrt();
    (r / glenoid_radius_mm).min(1.0).asin()
}

/// For a force F pressed onto the glenoid (glenoid axes, N): its angle from −z and the rim's
/// angle θ_rim at F's azimuth ([`rim_polar_angle_rad`]), both in degrees. A force that does not
/// press into the glenoid (F_z ≥ 0) is more than 90° from −z.
pub fn force_angle_and_rim_deg(glenoid_radius_mm: f64, rim_ap_mm: f64, rim_si_mm: f64, force_glenoid_n: [f64; 3]) -> (f64, f64) {
    let [x, y, z] = force_glenoid_n;
    let shear = (x * x + y * y).sqrt();
    (shear.atan2(-z).to_degrees(), rim_polar_angle_rad(glenoid_radius_mm, rim_ap_mm, rim_si_mm, y.atan2(x)).to_degrees())
}

/// The elliptical rim seen from C: its polar angle along each azimuth.
struct RimShape {
    radius_mm: f64,
    semi_ap_mm: f64,
    semi_si_mm: f64,
}

impl RimShape {
    fn new(g: &CapGeometry) -> Self {
        RimShape {
            radius_mm: g.glenoid_radius_mm,
            semi_ap_mm: g.rim_ap_mm / 2.0,
            semi_si_mm: g.rim_si_mm / 2.0,
        }
    }

    /// θ_rim(φ) = asin(r(φ)/R), r(φ) the ellipse's radius along azimuth φ.
    fn polar_angle(&self, phi: f64) -> f64 {
        rim_polar_angle_rad(self.radius_mm, 2.0 * self.semi_ap_mm, 2.0 * self.semi_si_mm, phi)
    }

    fn max_polar_angle(&self) -> f64 {
        (self.semi_ap_mm.max(self.semi_si_mm) / self.radius_mm).asin()
    }

    fn min_polar_angle(&self) -> f64 {
        (self.semi_ap_mm.min(self.semi_si_mm) / self.radius_mm).asin()
    }
}

/// Unit direction from C at polar angle θ and azimuth φ (θ = 0 points to the origin).
fn direction(theta: f64, phi: f64) -> [f64; 3] {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    [st * cp, st * sp, -ct]
}

/// The triangulated articular surface before extrusion.
struct SurfaceTriangulation {
    /// Unit direction from C of each surface node; ring by ring from the centre.
    directions: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from +z.
    triangles: Vec<[usize; 3]>,
}

/// Step lengths that fill `total` exactly. The first step is `first`; while a step starts
/// before `uniform_until` it stays `first`; after that each step is `growth` times the previous,
/// capped at `max`. The number of steps is the one whose sum is closest to `total`, then the
/// graded steps (or all of them, when there are too few graded ones) are rescaled to fit.
fn graded_steps(total: f64, uniform_until: f64, first: f64, growth: f64, max: f64) -> Vec<f64> {
    let mut steps: Vec<f64> = Vec::new();
    let mut position = 0.0;
    let mut n_uniform = 0;
    while position < total {
        let step = match steps.last() {
            None => first,
            Some(_) if position + 1e-9 * first < uniform_until => first,
            Some(&previous) => (previous * growth).min(max).max(first),
        };
        if steps.is_empty() || position + 1e-9 * first < uniform_until {
            n_uniform += 1;
        }
        steps.push(step);
        position += step;
    }
    // Keep the step count whose sum is closest to the total.
    let last = *steps.last().unwrap_or(&total);
    if steps.len() > 1 && total - (position - last) < position - total {
        steps.pop();
        position -= last;
    }
    n_uniform = n_uniform.min(steps.len());
    let uniform_sum: f64 = steps[..n_uniform].iter().sum();
    let graded_sum = position - uniform_sum;
    let graded_target = total - uniform_sum;
    if graded_sum > 0.0 && graded_target > 0.5 * graded_sum {
        let scale = graded_target / graded_sum;
        steps[n_uniform..].iter_mut().for_each(|h| *h *= scale);
    } else {
        let scale = total / position;
        steps.iter_mut().for_each(|h| *h *= scale);
    }
    steps
}

/// Depths s of the node layers, from 0 (articular) to the thickness (back).
fn layer_depths_mm(thickness_mm: f64, c: &MeshControls) -> Vec<f64> {
    let steps = graded_steps(
        thickness_mm,
        0.0,
        c.contact_size_mm,
        c.growth,
        c.max_size_mm,
    );
    let mut depths = Vec::with_capacity(steps.len() + 1);
    depths.push(0.0);
    let mut s = 0.0;
    for h in &steps {
        s += h;
        depths.push(s);
    }
    // Exact back face despite rounding.
    if let Some(last) = depths.last_mut() {
        *last = thickness_mm;
    }
    depths
}

/// Spacing between consecutive rings, from the centre to the rim, as distances along the surface
/// on the long axis: the rim is at R θ_max; the fine zone, measured on the short axis, ends at
/// fine_radius · θ_max/θ_min on the long axis.
fn ring_steps(rim: &RimShape, c: &MeshControls) -> Vec<f64> {
    let theta_max = rim.max_polar_angle();
    let rim_distance = rim.radius_mm * theta_max;
    let fine_until = c.fine_radius_mm * theta_max / rim.min_polar_angle();
    graded_steps(
        rim_distance,
        fine_until,
        c.contact_size_mm,
        c.growth,
        c.max_size_mm,
    )
}

/// Rings at the distances `steps` add up to, their nodes, and the zipper triangulation between them.
fn surface_triangulation(rim: &RimShape, steps: &[f64]) -> Result<SurfaceTriangulation, MeshError> {
    let theta_max = rim.max_polar_angle();
    let rim_distance: f64 = steps.iter().sum();

    // Ring k ≥ 1 sits at t_k = (distance_k / rim_distance); its target node spacing is the mean of
    // the band widths on either side of it (the inner one alone for the rim).
    let mut distances = Vec::with_capacity(steps.len());
    let mut d = 0.0;
    for h in steps {
        d += h;
        distances.push(d);
    }
    let mut directions: Vec<[f64; 3]> = vec![[0.0, 0.0, -1.0]];
    let mut plane: Vec<[f64; 2]> = vec![[0.0, 0.0]];
    let mut ring_ranges: Vec<(usize, usize)> = vec![(0, 1)];
    for (k, &distance) in distances.iter().enumerate() {
        let t = if k + 1 == distances.len() {
            1.0
        } else {
            distance / rim_distance
        };
        let spacing = match steps.get(k + 1) {
            Some(outer) => 0.5 * (steps[k] + outer),
            None => steps[k],
        };
        let start = directions.len();
        place_ring_nodes(rim, t, spacing, theta_max, &mut directions, &mut plane);
        ring_ranges.push((start, directions.len()));
    }

    let mut triangles = Vec::new();
    for pair in ring_ranges.windows(2) {
        zip_rings(pair[0], pair[1], &plane, &mut triangles)?;
    }
    Ok(SurfaceTriangulation {
        directions,
        triangles,
    })
}

/// Places the nodes of the ring θ = t θ_rim(φ): spacing `spacing` along the surface on the long
/// axis, weighted by θ_max/θ_rim(φ) elsewhere. Appends unit directions and plane coordinates.
fn place_ring_nodes(
    rim: &RimShape,
    t: f64,
    spacing: f64,
    theta_max: f64,
    directions: &mut Vec<[f64; 3]>,
    plane: &mut Vec<[f64; 2]>,
) {
    let radius = rim.radius_mm;
    // Weighted arc length L(φ) = ∫ |dP/dφ| θ_max/θ_rim(φ) dφ, tabulated on a fine polygon.
    let n_samples = 1024;
    let point = |phi: f64| {
        let w = direction(t * rim.polar_angle(phi), phi);
        [radius * w[0], radius * w[1], radius * w[2]]
    };
    let mut cumulative = Vec::with_capacity(n_samples + 1);
    cumulative.push(0.0);
    let mut previous = point(0.0);
    for i in 1..=n_samples {
        let phi = 2.0 * PI * i as f64 / n_samples as f64;
        let here = point(phi);
        let mid_phi = phi - PI / n_samples as f64;
        let weight = theta_max / rim.polar_angle(mid_phi);
        let chord = sub(&here, &previous);
        let length = (chord[0] * chord[0] + chord[1] * chord[1] + chord[2] * chord[2]).sqrt();
        cumulative.push(cumulative[i - 1] + length * weight);
        previous = here;
    }
    let total = cumulative[n_samples];
    let n_nodes = ((total / spacing).round() as usize).max(6);
    let mut sample = 0;
    for j in 0..n_nodes {
        let target = total * j as f64 / n_nodes as f64;
        while sample + 1 < n_samples && cumulative[sample + 1] < target {
            sample += 1;
        }
        let span = cumulative[sample + 1] - cumulative[sample];
        let fraction = if span > 0.0 {
            (target - cumulative[sample]) / span
        } else {
            0.0
        };
        let phi = 2.0 * PI * (sample as f64 + fraction) / n_samples as f64;
        let theta = t * rim.polar_angle(phi);
        directions.push(direction(theta, phi));
        plane.push([radius * theta * phi.cos(), radius * theta * phi.sin()]);
    }
}

/// Twice the signed area of the plane triangle (a, b, c); positive when counter-clockwise.
fn twice_area(a: &[f64; 2], b: &[f64; 2], c: &[f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn distance2(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Triangulates the band between an inner and an outer ring (node index ranges, both ordered
/// counter-clockwise from φ = 0). A one-node inner "ring" is the centre: a fan. Otherwise walk
/// both rings together, each step adding the triangle whose new diagonal is shorter, unless that
/// triangle would be inverted.
fn zip_rings(
    inner: (usize, usize),
    outer: (usize, usize),
    plane: &[[f64; 2]],
    triangles: &mut Vec<[usize; 3]>,
) -> Result<(), MeshError> {
    let n_inner = inner.1 - inner.0;
    let n_outer = outer.1 - outer.0;
    let a = |i: usize| inner.0 + i % n_inner;
    let b = |j: usize| outer.0 + j % n_outer;
    let (mut i, mut j) = (0, 0);
    while i < n_inner || j < n_outer {
        let advance_outer_tri = [a(i), b(j), b(j + 1)];
        let advance_inner_tri = [a(i), b(j), a(i + 1)];
        let outer_ok =
            j < n_outer && twice_area(&plane[a(i)], &plane[b(j)], &plane[b(j + 1)]) > 0.0;
        let inner_ok = n_inner > 1
            && i < n_inner
            && twice_area(&plane[a(i)], &plane[b(j)], &plane[a(i + 1)]) > 0.0;
        let advance_outer = match (outer_ok, inner_ok) {
            (true, true) => distance2(&plane[a(i)], &plane[b(j + 1)]) <= distance2(&plane[a(i + 1)], &plane[b(j)]),
            (true, false) => true,
            (false, true) => false,
            (false, false) => {
                return Err(MeshError::Invalid {
                    source_name: "generated".into(),
                    message: format!(
                        "internal error: cannot triangulate between rings of {n_inner} and {n_outer} nodes; \
                         try a smaller mesh.growth or mesh.max_size_mm"
                    ),
                })
            }
        };
        if advance_outer {
            triangles.push(advance_outer_tri);
            j += 1;
        } else {
            triangles.push(advance_inner_tri);
            i += 1;
        }
        if n_inner == 1 && j == n_outer {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rim_angle_follows_the_ellipse_and_force_angles_are_measured_from_the_inward_normal() {
        // An elliptical rim 20 mm across AP (a = 10) and 36 mm SI (b = 18) on R = 30 mm.
        let cap = CapGeometry { rim_ap_mm: 20.0, rim_si_mm: 36.0, ..Default::default() };
        let asin_deg = |r: f64| (r / 30.0f64).asin().to_degrees();
        // Along the axes the ellipse's radius is a or b; 1e-12: rounding only.
        assert!((cap.rim_polar_angle_rad(0.0).to_degrees() - asin_deg(10.0)).abs() < 1e-12);
        assert!((cap.rim_polar_angle_rad(std::f64::consts::FRAC_PI_2).to_degrees() - asin_deg(18.0)).abs() < 1e-12);
        // A force 40° from −z towards superior (+y) pressing in: its angle, and b's rim angle.
        let t = 40f64.to_radians();
        let (angle, rim) = force_angle_and_rim_deg(cap.glenoid_radius_mm, cap.rim_ap_mm, cap.rim_si_mm, [0.0, 100.0 * t.sin(), -100.0 * t.cos()]);
        assert!((angle - 40.0).abs() < 1e-12 && (rim - asin_deg(18.0)).abs() < 1e-12, "{angle} {rim}");
        // Pulling out (F_z > 0): beyond 90°.
        assert!(force_angle_and_rim_deg(cap.glenoid_radius_mm, cap.rim_ap_mm, cap.rim_si_mm, [10.0, 0.0, 1.0]).0 > 90.0);
    }
    use crate::mesh::quality::{check, tet_metrics};
    use std::collections::HashMap;
    use std::time::Instant;

    fn thick_validation() -> (CapGeometry, MeshControls) {
        (
            CapGeometry {
                glenoid_radius_mm: 30.0,
                thickness_mm: 30.0,
                rim_si_mm: 48.0,
                rim_ap_mm: 48.0,
            },
            MeshControls {
                contact_size_mm: 0.35,
                fine_radius_mm: 9.0,
                ..MeshControls::default()
            },
        )
    }

    fn elliptical() -> (CapGeometry, MeshControls) {
        (
            CapGeometry {
                glenoid_radius_mm: 28.0,
                thickness_mm: 5.0,
                rim_si_mm: 36.0,
                rim_ap_mm: 27.0,
            },
            MeshControls {
                contact_size_mm: 0.6,
                fine_radius_mm: 6.0,
                growth: 1.3,
                max_size_mm: 2.5,
            },
        )
    }

    /// Faces of tets that belong to exactly one tet, as sorted triples.
    fn boundary_faces(mesh: &GlenoidMesh) -> Vec<[usize; 3]> {
        let mut count: HashMap<[usize; 3], usize> = HashMap::new();
        for t in &mesh.tets {
            for f in [
                [t[0], t[1], t[2]],
                [t[0], t[1], t[3]],
                [t[0], t[2], t[3]],
                [t[1], t[2], t[3]],
            ] {
                let mut f = f;
                f.sort_unstable();
                *count.entry(f).or_insert(0) += 1;
            }
        }
        assert!(
            count.values().all(|&c| c <= 2),
            "a face is shared by more than two tets"
        );
        count
            .into_iter()
            .filter(|&(_, c)| c == 1)
            .map(|(f, _)| f)
            .collect()
    }

    /// Relative tolerance for volume and area of a faceted cap: chords of length h on a circle of
    /// radius r fall short of it by h²/(8r) (relative h²/(8r²)); the polygonal rim of edge h_rim
    /// on a ring of radius r_rim loses (2π/n)²/6 ≈ h_rim²/(6 r_rim²) of the area near it. We allow
    /// twice the sum of both.
    fn faceting_tolerance(g: &CapGeometry, c: &MeshControls) -> f64 {
        let r_rim = g.rim_si_mm.min(g.rim_ap_mm) / 2.0;
        let h = c.max_size_mm;
        2.0 * (h * h / (8.0 * g.glenoid_radius_mm.powi(2)) + h * h / (6.0 * r_rim * r_rim))
    }

    #[test]
    fn generated_cap_volume_matches_spherical_shell_sector() {
        for (g, c) in [
            (CapGeometry::default(), MeshControls::default()),
            elliptical(),
            thick_validation(),
        ] {
            let mesh = generate_cap(&g, &c).unwrap();
            let report = check(&mesh).unwrap();
            let exact_v = g.exact_volume_mm3();
            let exact_a = g.exact_articular_area_mm2();
            let tol = faceting_tolerance(&g, &c);
            let err_v = (report.volume_mm3 - exact_v).abs() / exact_v;
            let err_a = (report.articular_area_mm2 - exact_a).abs() / exact_a;
            assert!(
                err_v < tol,
                "{}: volume {} vs {exact_v}: rel err {err_v:e} > {tol:e}",
                mesh.source,
                report.volume_mm3
            );
            assert!(
                err_a < tol,
                "{}: area {} vs {exact_a}: rel err {err_a:e} > {tol:e}",
                mesh.source,
                report.articular_area_mm2
            );
            // An inscribed polyhedral surface is smaller than the sphere cap it approximates.
            assert!(report.articular_area_mm2 < exact_a);
        }
    }

    #[test]
    fn generated_cap_is_valid_for_default_thick_and_elliptical_implants() {
        // The thick implant keeps the 0.35 mm surface grid down to layers 2 mm thick (an extrusion
        // cannot coarsen with depth), hence its lower bound.
        let cases = [
            (CapGeometry::default(), MeshControls::default(), 12.0),
            (elliptical().0, elliptical().1, 12.0),
            (thick_validation().0, thick_validation().1, 8.0),
        ];
        for (g, c, min_dihedral_deg) in cases {
            let mesh = generate_cap(&g, &c).unwrap();
            let report = check(&mesh).unwrap();
            assert!(report.min_volume_mm3 > 0.0);
            assert!(
                report.min_dihedral_deg > min_dihedral_deg,
                "{}: min dihedral {}",
                mesh.source,
                report.min_dihedral_deg
            );
            assert!(
                report.max_aspect_ratio < 6.0,
                "{}: max aspect {}",
                mesh.source,
                report.max_aspect_ratio
            );
        }
    }

    #[test]
    fn every_boundary_face_is_articular_back_or_side() {
        for (g, c) in [
            (CapGeometry::default(), MeshControls::default()),
            elliptical(),
        ] {
            let mesh = generate_cap(&g, &c).unwrap();
            let sorted = |f: &[usize; 3]| {
                let mut f = *f;
                f.sort_unstable();
                f
            };
            let articular: std::collections::HashSet<_> =
                mesh.articular_faces.iter().map(sorted).collect();
            let back: std::collections::HashSet<_> = mesh.back_faces.iter().map(sorted).collect();
            let radius = g.glenoid_radius_mm;
            let centre = [0.0, 0.0, radius];
            let rim = RimShape::new(&g);
            let mut n_side = 0;
            let boundary = boundary_faces(&mesh);
            for f in &boundary {
                if articular.contains(f) || back.contains(f) {
                    continue;
                }
                // A side face: every node on the cone through C and the rim.
                for &n in f {
                    let v = sub(&mesh.nodes_mm[n], &centre);
                    let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    let theta = (-v[2] / r).acos();
                    let phi = v[1].atan2(v[0]);
                    assert!(
                        (theta - rim.polar_angle(phi)).abs() < 1e-9,
                        "boundary face {f:?} is neither articular, back nor on the rim cone"
                    );
                }
                n_side += 1;
            }
            assert!(n_side > 0);
            assert_eq!(
                boundary.len(),
                articular.len() + back.len() + n_side,
                "articular or back faces not on the boundary"
            );
            // Every articular node on the sphere R, every back node on R + t.
            for (faces, r_expected) in [
                (&mesh.articular_faces, radius),
                (&mesh.back_faces, radius + g.thickness_mm),
            ] {
                for f in faces.iter() {
                    for &n in f {
                        let v = sub(&mesh.nodes_mm[n], &centre);
                        let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                        assert!((r - r_expected).abs() < 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn articular_normals_point_towards_the_head_and_back_normals_into_bone() {
        let g = CapGeometry::default();
        let mesh = generate_cap(&g, &MeshControls::default()).unwrap();
        let centre = [0.0, 0.0, g.glenoid_radius_mm];
        for (faces, towards_centre) in [(&mesh.articular_faces, true), (&mesh.back_faces, false)] {
            for f in faces.iter() {
                let [p0, p1, p2] = [
                    mesh.nodes_mm[f[0]],
                    mesh.nodes_mm[f[1]],
                    mesh.nodes_mm[f[2]],
                ];
                let n = crate::mesh::quality::cross(&sub(&p1, &p0), &sub(&p2, &p0));
                let to_centre = sub(&centre, &p0);
                let dot = n[0] * to_centre[0] + n[1] * to_centre[1] + n[2] * to_centre[2];
                assert_eq!(dot > 0.0, towards_centre);
            }
        }
    }

    #[test]
    fn elements_are_contact_size_near_the_centre_and_larger_at_the_rim() {
        let g = CapGeometry::default();
        let c = MeshControls::default();
        let mesh = generate_cap(&g, &c).unwrap();
        // Mean articular edge length within 5 mm of the centre and in the outermost 1 mm band.
        let mut centre_edges = (0.0, 0usize);
        let mut rim_edges = (0.0, 0usize);
        for f in &mesh.articular_faces {
            for k in 0..3 {
                let (p, q) = (mesh.nodes_mm[f[k]], mesh.nodes_mm[f[(k + 1) % 3]]);
                let d = sub(&p, &q);
                let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let rho = ((p[0] + q[0]).powi(2) + (p[1] + q[1]).powi(2)).sqrt() / 2.0;
                if rho < 5.0 {
                    centre_edges = (centre_edges.0 + length, centre_edges.1 + 1);
                } else if rho > g.rim_ap_mm / 2.0 - 1.0 {
                    rim_edges = (rim_edges.0 + length, rim_edges.1 + 1);
                }
            }
        }
        let centre_mean = centre_edges.0 / centre_edges.1 as f64;
        let rim_mean = rim_edges.0 / rim_edges.1 as f64;
        assert!(
            (centre_mean / c.contact_size_mm - 1.0).abs() < 0.15,
            "centre edge {centre_mean}"
        );
        assert!(
            rim_mean > 2.5 * c.contact_size_mm && rim_mean < 1.3 * c.max_size_mm,
            "rim edge {rim_mean}"
        );
        // First layer at the articular side is about contact_size thick.
        let depths = layer_depths_mm(g.thickness_mm, &c);
        assert!(
            (depths[1] / c.contact_size_mm - 1.0).abs() < 0.2,
            "first layer {}",
            depths[1]
        );
        assert!((depths.last().unwrap() - g.thickness_mm).abs() < 1e-12);
    }

    #[test]
    fn graded_steps_fill_the_length_exactly() {
        for (total, uniform, first, growth, max) in [
            (15.7, 10.0, 0.4, 1.25, 2.0),
            (4.0, 0.0, 0.4, 1.25, 2.0),
            (1.0, 5.0, 0.3, 1.1, 1.0),
            (0.1, 0.0, 0.4, 1.2, 2.0),
        ] {
            let steps = graded_steps(total, uniform, first, growth, max);
            let sum: f64 = steps.iter().sum();
            assert!((sum - total).abs() < 1e-9 * total, "{steps:?}");
            assert!(steps.iter().all(|&h| h > 0.0));
            for w in steps.windows(2) {
                assert!(w[1] / w[0] < growth * 1.6 && w[0] / w[1] < 1.6, "{steps:?}");
            }
        }
    }

    #[test]
    fn bad_arguments_name_the_scenario_key() {
        let g = CapGeometry::default();
        let c = MeshControls::default();
        let key_of = |g: CapGeometry, c: MeshControls| match generate_cap(&g, &c) {
            Err(MeshError::InvalidParameter { key, .. }) => key,
            other => panic!("expected InvalidParameter, got {other:?}"),
        };
        assert_eq!(
            key_of(
                CapGeometry {
                    glenoid_radius_mm: -1.0,
                    ..g
                },
                c
            ),
            "implant.glenoid_radius_mm"
        );
        assert_eq!(
            key_of(
                CapGeometry {
                    thickness_mm: 0.0,
                    ..g
                },
                c
            ),
            "implant.thickness_mm"
        );
        assert_eq!(
            key_of(
                CapGeometry {
                    rim_si_mm: f64::NAN,
                    ..g
                },
                c
            ),
            "implant.rim_si_mm"
        );
        assert_eq!(
            key_of(
                CapGeometry {
                    rim_ap_mm: 60.0,
                    ..g
                },
                c
            ),
            "implant.rim_ap_mm"
        );
        assert_eq!(
            key_of(
                CapGeometry {
                    rim_si_mm: 61.0,
                    rim_ap_mm: 20.0,
                    ..g
                },
                c
            ),
            "implant.rim_si_mm"
        );
        assert_eq!(
            key_of(
                g,
                MeshControls {
                    contact_size_mm: 0.0,
                    ..c
                }
            ),
            "mesh.contact_size_mm"
        );
        assert_eq!(
            key_of(
                g,
                MeshControls {
                    contact_size_mm: 1e-4,
                    ..c
                }
            ),
            "mesh.contact_size_mm"
        );
        assert_eq!(
            key_of(
                g,
                MeshControls {
                    fine_radius_mm: -2.0,
                    ..c
                }
            ),
            "mesh.fine_radius_mm"
        );
        assert_eq!(key_of(g, MeshControls { growth: 0.9, ..c }), "mesh.growth");
        assert_eq!(
            key_of(
                g,
                MeshControls {
                    max_size_mm: 0.1,
                    ..c
                }
            ),
            "mesh.max_size_mm"
        );
        let message = generate_cap(
            &CapGeometry {
                thickness_mm: -3.0,
                ..g
            },
            &c,
        )
        .unwrap_err()
        .to_string();
        assert!(
            message.contains("implant.thickness_mm") && message.contains("-3"),
            "{message}"
        );
    }

    #[test]
    fn small_and_coarse_caps_are_still_valid() {
        let g = CapGeometry {
            glenoid_radius_mm: 25.0,
            thickness_mm: 0.3,
            rim_si_mm: 4.0,
            rim_ap_mm: 3.0,
        };
        for c in [
            MeshControls {
                contact_size_mm: 2.0,
                fine_radius_mm: 0.0,
                growth: 1.0,
                max_size_mm: 2.0,
            },
            MeshControls {
                contact_size_mm: 0.2,
                fine_radius_mm: 0.0,
                growth: 2.0,
                max_size_mm: 5.0,
            },
        ] {
            let mesh = generate_cap(&g, &c).unwrap();
            check(&mesh).unwrap();
        }
        // Almost a hemisphere.
        let g = CapGeometry {
            glenoid_radius_mm: 20.0,
            thickness_mm: 3.0,
            rim_si_mm: 39.0,
            rim_ap_mm: 30.0,
        };
        let mesh = generate_cap(
            &g,
            &MeshControls {
                contact_size_mm: 0.8,
                ..MeshControls::default()
            },
        )
        .unwrap();
        check(&mesh).unwrap();
    }

    #[test]
    fn node_estimate_made_before_allocation_bounds_the_real_count() {
        let uniform = MeshControls {
            contact_size_mm: 0.4,
            fine_radius_mm: 0.0,
            growth: 1.0,
            max_size_mm: 2.0,
        };
        for (g, c) in [
            (CapGeometry::default(), MeshControls::default()),
            elliptical(),
            thick_validation(),
            (CapGeometry::default(), uniform),
        ] {
            let rim = RimShape::new(&g);
            let n_layers = layer_depths_mm(g.thickness_mm, &c).len();
            let estimate = estimated_nodes(&rim, &ring_steps(&rim, &c), n_layers);
            let actual = generate_cap(&g, &c).unwrap().nodes_mm.len();
            assert!(
                estimate >= actual && estimate < 2 * actual,
                "estimate {estimate}, actual {actual}"
            );
        }
    }

    /// Prints sizes and times for the default and the thick validation meshes
    /// (`cargo test --release --lib mesh -- --nocapture generator_sizes`).
    #[test]
    fn generator_sizes_and_times_for_default_and_thick_implants() {
        for (name, (g, c)) in [
            ("default", (CapGeometry::default(), MeshControls::default())),
            ("elliptical", elliptical()),
            ("thick", thick_validation()),
        ] {
            let start = Instant::now();
            let mesh = generate_cap(&g, &c).unwrap();
            let seconds = start.elapsed().as_secs_f64();
            let report = check(&mesh).unwrap();
            let worst = mesh
                .tets
                .iter()
                .map(|t| tet_metrics(&mesh.nodes_mm, t).aspect_ratio)
                .fold(0.0f64, f64::max);
            assert_eq!(worst, report.max_aspect_ratio);
            println!(
                "{name}: {} nodes, {} tets, {} articular faces, {} layers, generated in {:.1} ms; \
                 min dihedral {:.1}°, max aspect ratio {:.2}; volume error {:.2e}, area error {:.2e}",
                report.n_nodes,
                report.n_tets,
                report.n_articular_faces,
                layer_depths_mm(g.thickness_mm, &c).len() - 1,
                seconds * 1e3,
                report.min_dihedral_deg,
                report.max_aspect_ratio,
                report.volume_mm3 / g.exact_volume_mm3() - 1.0,
                report.articular_area_mm2 / g.exact_articular_area_mm2() - 1.0,
            );
        }
    }
}
