//! Readers of the user's files: each turns a file named in a scenario into a domain type,
//! with errors naming the file and the line. Knows the file formats, nothing of the TOML
//! schema and nothing of solving.
//!
//! - [`gmsh`]: Gmsh MSH 4.1 (ASCII, binary) and 2.2 (ASCII) glenoid meshes → `mesh::GlenoidMesh`.

pub mod gmsh;
