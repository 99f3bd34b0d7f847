//! A surface of triangles read from a file (STL, OBJ, VTK PolyData), in mm.

/// Vertices in mm and triangles as indices into them, counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleSurface {
    pub vertices_mm: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}
