//! Wavefront OBJ surfaces → [`TriangleSurface`]: `v x y z` vertices (mm) and `f` faces (1-based
//! or negative indices, `i`, `i/t`, `i//n` or `i/t/n` forms; polygons split into a fan of
//! triangles); other records (normals, texture coordinates, groups, materials) are ignored.

use std::path::{Path, PathBuf};

use super::triangle_surface::TriangleSurface;

#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    #[error("{file}: cannot read OBJ: {message}")]
    Read { file: PathBuf, message: String },
    #[error("{file}, line {line}: {message}")]
    Line { file: PathBuf, line: usize, message: String },
}

/// Reads an OBJ file (coordinates taken as mm).
pub fn read_obj(path: &Path) -> Result<TriangleSurface, ObjError> {
    let text = std::fs::read_to_string(path).map_err(|e| ObjError::Read { file: path.into(), message: e.to_string() })?;
    parse_obj(&text).map_err(|(line, message)| ObjError::Line { file: path.into(), line, message })
}

/// The surface of OBJ text, or the 1-based line and what is wrong there.
pub fn parse_obj(text: &str) -> Result<TriangleSurface, (usize, String)> {
    let mut surface = TriangleSurface { vertices_mm: Vec::new(), triangles: Vec::new() };
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let mut fields = raw.split('#').next().unwrap_or("").split_whitespace();
        match fields.next() {
            Some("v") => {
                let xyz: Vec<f64> = fields.take(3).map(str::parse).collect::<Result<_, _>>().map_err(|e| (line, format!("vertex: {e}")))?;
                let [x, y, z] = xyz[..] else { return Err((line, "a vertex needs three coordinates".into())) };
                surface.vertices_mm.push([x, y, z]);
            }
            Some("f") => {
                let n = surface.vertices_mm.len() as i64;
                let corners: Vec<u32> = fields
                    .map(|f| {
                        let i: i64 = f.split('/').next().unwrap_or("").parse().map_err(|e| (line, format!("face index `{f}`: {e}")))?;
                        let zero_based = if i < 0 { n + i } else { i - 1 };
                        if i == 0 || zero_based < 0 || zero_based >= n {
                            return Err((line, format!("face index {i} names no vertex (there are {n} so far)")));
                        }
                        Ok(zero_based as u32)
                    })
                    .collect::<Result<_, _>>()?;
                if corners.len() < 3 {
                    return Err((line, "a face needs at least three vertices".into()));
                }
                for j in 1..corners.len() - 1 {
                    surface.triangles.push([corners[0], corners[j], corners[j + 1]]);
                }
            }
            _ => {}
        }
    }
    if surface.triangles.is_empty() {
        return Err((text.lines().count(), "the OBJ has no faces".into()));
    }
    Ok(surface)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An octahedron of radius 24 mm written with quads split by hand into the `i/t/n` and
    /// negative-index forms: read as 8 outward triangles around the origin, a valid head.
    #[test]
    fn octahedron_reads_and_is_a_valid_head() {
        let text = "# octahedron\nv 24 0 0\nv -24 0 0\nv 0 24 0\nv 0 -24 0\nv 0 0 24\nv 0 0 -24\n\
                    f 1/1/1 3/1/1 5/1/1\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf -6 -3 -1\n";
        let s = parse_obj(text).unwrap();
        assert_eq!((s.vertices_mm.len(), s.triangles.len()), (6, 8));
        assert_eq!(s.triangles[7], [0, 3, 5]);
        assert_eq!(s.head_problem(), None);
    }

    #[test]
    fn bad_faces_name_their_line() {
        assert_eq!(parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err().0, 3);
        assert_eq!(parse_obj("v 0 0\n").unwrap_err().0, 1);
    }
}
