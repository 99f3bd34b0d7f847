//! Readers of the user's files: each turns a file named in a scenario into a domain type,
//! with errors naming the file and the line. Knows the file formats, nothing of the TOML
//! schema and nothing of solving.
//!
//! - [`emg_table`]: EMG activation tables (CSV) → `EmgTable` (one activation spline per unit).
//! - [`emg_time_table`]: time-indexed EMG of a measured motion (CSV, for validation) →
//!   `EmgTimeSeries`, resampled linearly to the motion's frames.
//! - [`gmsh`]: Gmsh MSH 4.1 (ASCII, binary) and 2.2 (ASCII) glenoid meshes → `mesh::GlenoidMesh`.
//! - [`vtp`]: VTK PolyData XML surfaces (the bones) → `TriangleSurface`.
//! - [`triangle_surface`]: a triangle surface in mm (`TriangleSurface`), what surface files become.
//! - [`rhythm_csv`]: scapular rhythm tables (the user's and McClure 2001) → `geometry::ScapularRhythm`.
//! - [`obj`]: Wavefront OBJ surfaces → [`triangle_surface::TriangleSurface`].
//! - [`stl`]: STL surfaces (ASCII, binary) → [`triangle_surface::TriangleSurface`], and the checks of a
//!   humeral head mesh (closed, in mm, outward, around its origin).

pub mod emg_table;
pub mod emg_time_table;
pub mod gmsh;
pub mod obj;
pub mod rhythm_csv;
pub mod stl;
pub mod triangle_surface;
pub mod vtp;
