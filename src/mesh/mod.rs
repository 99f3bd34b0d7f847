//! The glenoid implant mesh: linear tetrahedra in the glenoid frame (mm).
//!
//! Owns the mesh data type shared by everything downstream, the generator of the generic
//! implant (`generator`), the Gmsh MSH 4.1 writer (`msh_writer`; the readers of user files are
//! in `input::gmsh`) and the quality checks
//! (`quality`). Knows nothing of loads, contact or solving.
//!
//! Glenoid frame: origin at the centre of the articular surface, z its outward normal there
//! (towards the head), y superior, x anterior. The concave articular surface is the sphere of
//! radius `glenoid_radius_mm` centred at (0, 0, glenoid_radius_mm).

/// A tetrahedral mesh of the glenoid implant with its two boundary groups.
#[derive(Debug, Clone)]
pub struct GlenoidMesh {
    /// Node coordinates in the glenoid frame, mm.
    pub nodes_mm: Vec<[f64; 3]>,
    /// Linear tetrahedra (4 node indices), each with positive signed volume
    /// ((x1-x0)·((x2-x0)×(x3-x0)) > 0).
    pub tets: Vec<[usize; 4]>,
    /// Triangles of the articular (contact) surface, ordered so that their normal
    /// (x1-x0)×(x2-x0) points out of the implant, towards the head.
    pub articular_faces: Vec<[usize; 3]>,
    /// Triangles of the back face, bonded to rigid bone: all their nodes are fixed.
    pub back_faces: Vec<[usize; 3]>,
    /// Where the mesh came from ("generated" or the file path), for messages and reports.
    pub source: String,
}

impl GlenoidMesh {
    /// Sorted, unique node indices of the articular surface.
    pub fn articular_nodes(&self) -> Vec<usize> {
        unique_nodes(&self.articular_faces)
    }

    /// Sorted, unique node indices of the fixed back face.
    pub fn fixed_nodes(&self) -> Vec<usize> {
        unique_nodes(&self.back_faces)
    }
}

fn unique_nodes(faces: &[[usize; 3]]) -> Vec<usize> {
    let mut nodes: Vec<usize> = faces.iter().flatten().copied().collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes
}

pub mod error;
pub mod generator;
pub mod msh_writer;
pub mod quality;

pub use error::MeshError;
