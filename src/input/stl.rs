//! STL surfaces (ASCII and binary, read by the `stl_io` crate; the format stores f32 vertices)
//! → [`TriangleSurface`], and the checks that make a surface a usable humeral head.
//!
//! A head mesh (`[implant] head_mesh`) must be closed (every edge shared by exactly two
//! triangles, in opposite directions), in mm (a humeral head is 36–56 mm across; a file in
//! metres is a thousand times smaller), oriented outwards (signed volume
//! V = Σ a·(b × c)/6 > 0) and around its origin, the head centre (winding number 1,
//! w = Σ Ωₜ/4π with Ωₜ the signed solid angle of triangle t seen from the origin,
//! van Oosterom & Strackee 1983, IEEE Trans. Biomed. Eng. 30:125).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::triangle_surface::TriangleSurface;

/// Smallest extent of a head mesh, mm: far below any humeral head (36–56 mm across) and far
/// above a head written in metres (0.036–0.056).
pub const MIN_HEAD_EXTENT_MM: f64 = 10.0;

#[derive(Debug, thiserror::Error)]
pub enum StlError {
    #[error("{file}: cannot read STL: {message}")]
    Read { file: PathBuf, message: String },
    #[error("{file}: the STL has no triangles")]
    Empty { file: PathBuf },
    #[error("{file}: not a usable head mesh: {problem}")]
    Head { file: PathBuf, problem: HeadMeshProblem },
    #[error("{0}")]
    Obj(#[from] super::obj::ObjError),
}

/// Why a closed surface cannot be a humeral head.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HeadMeshProblem {
    #[error("the surface is not closed: {count} edges belong to one triangle only (boundary edges), e.g. the edge from {from:?} to {to:?} mm")]
    NotClosed { count: usize, from: [f64; 3], to: [f64; 3] },
    #[error("the triangles are not consistently oriented or the surface is not manifold: {count} edges are used twice in the same direction or by more than two triangles, e.g. from {from:?} to {to:?} mm")]
    NotManifold { count: usize, from: [f64; 3], to: [f64; 3] },
    #[error("it is {extent_mm:.4} mm across, far too small for a humeral head (36–56 mm; at least {MIN_HEAD_EXTENT_MM} mm): is the file in metres? glenosim reads STL coordinates in mm")]
    TooSmall { extent_mm: f64 },
    #[error("its normals point inwards (signed volume {volume_mm3:.1} mm³ < 0): reverse the order of every triangle's vertices")]
    Inverted { volume_mm3: f64 },
    #[error("it does not contain its origin, which must be the head centre (winding number about the origin {winding:.3}, expected 1)")]
    OriginOutside { winding: f64 },
}

/// Reads an ASCII or binary STL file (coordinates taken as mm; duplicate vertices merged).
pub fn read_stl(path: &Path) -> Result<TriangleSurface, StlError> {
    let read_error = |message: String| StlError::Read { file: path.into(), message };
    let mut file = std::fs::File::open(path).map_err(|e| read_error(e.to_string()))?;
    let mesh = stl_io::read_stl(&mut file).map_err(|e| read_error(e.to_string()))?;
    if mesh.faces.is_empty() {
        return Err(StlError::Empty { file: path.into() });
    }
    let vertices_mm = mesh.vertices.iter().map(|v| [v[0] as f64, v[1] as f64, v[2] as f64]).collect();
    let triangles = mesh.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
    Ok(TriangleSurface { vertices_mm, triangles })
}

/// Whether a path names an OBJ file (by its `.obj` extension, any case).
pub fn is_obj(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj"))
}

/// Reads a surface file: OBJ by its `.obj` extension, STL (ASCII or binary) otherwise; coordinates as written.
pub fn read_surface(path: &Path) -> Result<TriangleSurface, StlError> {
    Ok(if is_obj(path) { super::obj::read_obj(path)? } else { read_stl(path)? })
}

/// Reads a head mesh ([`read_surface`]) and checks it ([`TriangleSurface::head_problem`]).
pub fn read_head_mesh(path: &Path) -> Result<TriangleSurface, StlError> {
    let surface = read_surface(path)?;
    match surface.head_problem() {
        Some(problem) => Err(StlError::Head { file: path.into(), problem }),
        None => Ok(surface),
    }
}

/// Writes a binary STL (used to make test heads).
pub fn write_stl(path: &Path, surface: &TriangleSurface) -> std::io::Result<()> {
    let v = |i: u32| {
        let p = surface.vertices_mm[i as usize];
        stl_io::Vertex::new([p[0] as f32, p[1] as f32, p[2] as f32])
    };
    let tris: Vec<stl_io::Triangle> = surface
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| nalgebra::Vector3::from(surface.vertices_mm[i as usize]));
            let n = (b - a).cross(&(c - a)).normalize();
            stl_io::Triangle { normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]), vertices: [v(t[0]), v(t[1]), v(t[2])] }
        })
        .collect();
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    stl_io::write_stl(&mut file, tris.iter())
}

impl TriangleSurface {
    /// The first reason this surface cannot be a head (module docs), or None.
    pub fn head_problem(&self) -> Option<HeadMeshProblem> {
        let p = |i: u32| self.vertices_mm[i as usize];
        // Directed edge uses: a closed, consistently oriented manifold uses each once, and its reverse once.
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &self.triangles {
            for e in 0..3 {
                *directed.entry((t[e], t[(e + 1) % 3])).or_default() += 1;
            }
        }
        let boundary: Vec<(u32, u32)> = directed.keys().filter(|&&(a, b)| !directed.contains_key(&(b, a))).copied().collect();
        let bad: Vec<(u32, u32)> = directed.iter().filter(|&(_, &n)| n > 1).map(|(&e, _)| e).collect();
        if let Some(&(a, b)) = boundary.iter().min() {
            return Some(HeadMeshProblem::NotClosed { count: boundary.len(), from: p(a), to: p(b) });
        }
        if let Some(&(a, b)) = bad.iter().min() {
            return Some(HeadMeshProblem::NotManifold { count: bad.len(), from: p(a), to: p(b) });
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for v in &self.vertices_mm {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let extent_mm = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        if extent_mm < MIN_HEAD_EXTENT_MM {
            return Some(HeadMeshProblem::TooSmall { extent_mm });
        }
        let (mut volume, mut solid_angle) = (0.0, 0.0);
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| nalgebra::Vector3::from(p(i)));
            let triple = a.dot(&b.cross(&c));
            volume += triple / 6.0;
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let denominator = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
            solid_angle += 2.0 * triple.atan2(denominator);
        }
        if volume < 0.0 {
            return Some(HeadMeshProblem::Inverted { volume_mm3: volume });
        }
        let winding = solid_angle / (4.0 * std::f64::consts::PI);
        if (winding - 1.0).abs() > 0.5 {
            return Some(HeadMeshProblem::OriginOutside { winding });
        }
        None
    }
}
