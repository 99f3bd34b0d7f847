//! Our meshes as Gmsh MSH 4.1 ASCII (`glenosim mesh`): physical groups `articular`, `back` and
//! `implant`, one entity each, nodes tagged 1..N in mesh order; written whole or not at all.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use super::{GlenoidMesh, MeshError};
use crate::file_write::{format_f64, write_atomically};

/// Names of the two surface groups a glenoid mesh file carries (lower case; the readers match
/// them case-insensitively).
pub const ARTICULAR: &str = "articular";
pub const BACK: &str = "back";
/// Gmsh element types of a linear mesh: 3-node triangle and 4-node tetrahedron.
pub const TRI3: i32 = 2;
pub const TET4: i32 = 4;

/// Writes `mesh` as MSH 4.1 ASCII: physical groups `articular` (2D, tag 1), `back` (2D, tag 2)
/// and `implant` (3D, tag 3), one entity each, nodes tagged 1..N in mesh order. The file is
/// written to a temporary file beside it and renamed, so a failed write leaves no half file.
pub fn write_msh(mesh: &GlenoidMesh, path: &Path) -> Result<(), MeshError> {
    write_atomically(path, |out| write_msh41(mesh, out)).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })
}

// ---------------------------------------------------------------------------------------------

fn write_msh41(mesh: &GlenoidMesh, out: &mut impl Write) -> io::Result<()> {
    let n_nodes = mesh.nodes_mm.len();
    if let Some(bad) = mesh
        .tets
        .iter()
        .flatten()
        .chain(mesh.articular_faces.iter().flatten())
        .chain(mesh.back_faces.iter().flatten())
        .find(|&&n| n >= n_nodes)
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("node index {bad} out of range ({n_nodes} nodes)"),
        ));
    }
    if mesh.nodes_mm.iter().flatten().any(|c| !c.is_finite()) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "a node coordinate is not finite",
        ));
    }
    // Bounding boxes of the entities.
    let bounds = |nodes: &mut dyn Iterator<Item = usize>| {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for n in nodes {
            for k in 0..3 {
                b[k] = b[k].min(mesh.nodes_mm[n][k]);
                b[k + 3] = b[k + 3].max(mesh.nodes_mm[n][k]);
            }
        }
        if b[0] > b[3] {
            b = [0.0; 6];
        }
        b.map(format_f64).join(" ")
    };
    let mut text = String::with_capacity(64 * (n_nodes + mesh.tets.len()));
    // Writing into a String cannot fail.
    let _ = writeln!(text, "$MeshFormat\n4.1 0 8\n$EndMeshFormat");
    let _ = writeln!(text, "$PhysicalNames\n3\n2 1 \"{ARTICULAR}\"\n2 2 \"{BACK}\"\n3 3 \"implant\"\n$EndPhysicalNames");
    let _ = writeln!(text, "$Entities\n0 0 2 1");
    let _ = writeln!(
        text,
        "1 {} 1 1 0",
        bounds(&mut mesh.articular_faces.iter().flatten().copied())
    );
    let _ = writeln!(
        text,
        "2 {} 1 2 0",
        bounds(&mut mesh.back_faces.iter().flatten().copied())
    );
    let _ = writeln!(text, "1 {} 1 3 2 1 2", bounds(&mut (0..n_nodes)));
    let _ = writeln!(text, "$EndEntities");
    // All nodes in one block on the volume entity, tags 1..N.
    let _ = writeln!(
        text,
        "$Nodes\n1 {n_nodes} {} {n_nodes}\n3 1 0 {n_nodes}",
        n_nodes.min(1)
    );
    for tag in 1..=n_nodes {
        let _ = writeln!(text, "{tag}");
    }
    for p in &mesh.nodes_mm {
        let _ = writeln!(
            text,
            "{} {} {}",
            format_f64(p[0]),
            format_f64(p[1]),
            format_f64(p[2])
        );
    }
    let _ = writeln!(text, "$EndNodes");
    let n_art = mesh.articular_faces.len();
    let n_back = mesh.back_faces.len();
    let n_elements = n_art + n_back + mesh.tets.len();
    let _ = writeln!(
        text,
        "$Elements\n3 {n_elements} {} {n_elements}",
        n_elements.min(1)
    );
    let mut tag = 0;
    let _ = writeln!(text, "2 1 {TRI3} {n_art}");
    for f in &mesh.articular_faces {
        tag += 1;
        let _ = writeln!(text, "{tag} {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    let _ = writeln!(text, "2 2 {TRI3} {n_back}");
    for f in &mesh.back_faces {
        tag += 1;
        let _ = writeln!(text, "{tag} {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    let _ = writeln!(text, "3 1 {TET4} {}", mesh.tets.len());
    for t in &mesh.tets {
        tag += 1;
        let _ = writeln!(
            text,
            "{tag} {} {} {} {}",
            t[0] + 1,
            t[1] + 1,
            t[2] + 1,
            t[3] + 1
        );
    }
    let _ = writeln!(text, "$EndElements");
    out.write_all(text.as_bytes())
}
