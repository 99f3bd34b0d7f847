//! Gmsh `.msh` files read into a [`GlenoidMesh`]: the user's glenoid mesh. The two formats have
//! a reader each (`msh41`, `msh22`) that fills a [`RawMesh`] in Gmsh tags; this module picks the
//! reader from the `$MeshFormat` line, holds what both share (sections, physical names) and
//! checks and renumbers the result (`assemble`). Our own meshes are written by
//! `mesh::msh_writer`.
//!
//! # What a glenoid mesh file must contain
//! - Coordinates in **mm, in the glenoid frame** (origin at the centre of the articular surface,
//!   z its outward normal towards the head, y superior, x anterior). No unit conversion is made.
//! - Linear tetrahedra (Gmsh element type 4), in any volume entity. In Gmsh, put them in a
//!   `Physical Volume` (any name), or Gmsh does not save them.
//! - Two 2D physical groups of triangles (type 2), named `articular` (the contact surface) and
//!   `back` (bonded to bone); names are matched case-insensitively. Other groups are ignored.
//!
//! Quadratic meshes (Tet10, type 11, with Tri6, type 9) are accepted by **dropping the mid-side
//! nodes**: the solver is linear, and the element becomes a Tet4 on the same corners. When this
//! happens `GlenoidMesh::source` says so. Other 3D elements (hexahedra, prisms, pyramids) are an
//! error.
//!
//! # Versions
//! MSH 4.1, ASCII and binary, parsed by `mshio` (which ignores `$PhysicalNames`: that section,
//! ASCII in both encodings, is read here; node tags are also read here, because `mshio` drops
//! them when they are contiguous, whatever their order). MSH 2.2 ASCII is read by a small parser
//! here; MSH 2.2 binary and other versions are refused with a hint (`gmsh -format msh41`).
//!
//! # What the reader does
//! Node tags may be sparse and in any order: nodes are renumbered 0.. in ascending tag order,
//! keeping only the nodes of the tetrahedra. Each articular or back triangle must be a boundary
//! face of a tetrahedron; it is reoriented so that its normal (x₁−x₀)×(x₂−x₀) points out of the
//! body (away from the node of the owning tet opposite the face). Tetrahedra keep the node order
//! of the file: an inverted one is left for [`crate::mesh::quality::check`] to report.

use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::path::Path;

use crate::mesh::quality::{area_vector, dot, face_owners, sub};
use crate::mesh::{GlenoidMesh, MeshError};

mod msh22;
mod msh41;
#[cfg(test)]
mod tests;

use crate::mesh::msh_writer::{ARTICULAR, BACK, TET4, TRI3};

/// Reads a Gmsh MSH 4.1 (ASCII or binary) or MSH 2.2 ASCII file into a glenoid mesh (see the
/// module doc for what the file must contain). Errors name the file and what is wrong.
pub fn read_msh(path: &Path) -> Result<GlenoidMesh, MeshError> {
    let bytes = fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let parse_error = |message: String| MeshError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let format = read_format_line(&bytes).map_err(parse_error)?;
    const HINT: &str = "save as MSH 4.1 (gmsh -format msh41)";
    let raw = match (format.version.as_str(), format.binary) {
        ("4.1", _) => msh41::read(&bytes),
        ("2.2" | "2.1" | "2", false) => msh22::read_ascii(&bytes),
        ("2.2" | "2.1" | "2", true) => {
            Err(format!("binary MSH 2 is not supported: {HINT} or as ASCII"))
        }
        (version, _) => Err(format!(
            "MSH version {version} is not supported: {HINT} or 2.2"
        )),
    }
    .map_err(parse_error)?;
    assemble(path, raw)
}


// ---------------------------------------------------------------------------------------------
// Reading: the parsed file before checks and renumbering, with Gmsh tags.

/// A triangle or tet with the Gmsh element tag it had in the file.
struct TaggedElement<const N: usize> {
    element_tag: u64,
    nodes: [u64; N],
}

/// What a file holds, in Gmsh tags, before renumbering and checks.
#[derive(Default)]
struct RawMesh {
    nodes: Vec<(u64, [f64; 3])>,
    tets: Vec<TaggedElement<4>>,
    /// Triangles of each named 2D physical group, by lower-case name.
    surface_groups: BTreeMap<String, Vec<TaggedElement<3>>>,
    /// Every physical group, as "name (2D)" or "#7 (3D, unnamed)", for messages.
    groups_found: Vec<String>,
    /// Element types seen (Gmsh number → count), for messages.
    element_types: BTreeMap<i32, usize>,
    /// Quadratic elements were reduced to linear.
    reduced_quadratic: bool,
    /// Elements that are neither tets nor triangles in a group but make the body (hexahedra, ...).
    unsupported_3d: BTreeMap<i32, usize>,
    /// Elements of the articular or back group that are not triangles.
    unsupported_2d: BTreeMap<(String, i32), usize>,
}

impl RawMesh {
    /// Files an element of Gmsh type `element_type` with node tags `nodes` and, for 2D
    /// elements, the lower-case names of its physical groups.
    fn add_element(
        &mut self,
        element_type: i32,
        element_tag: u64,
        nodes: &[u64],
        group_names: &[String],
    ) {
        *self.element_types.entry(element_type).or_insert(0) += 1;
        match element_type {
            TET4 | TET10 => {
                self.reduced_quadratic |= element_type == TET10;
                self.tets.push(TaggedElement {
                    element_tag,
                    nodes: [nodes[0], nodes[1], nodes[2], nodes[3]],
                });
            }
            TRI3 | TRI6 => {
                self.reduced_quadratic |= element_type == TRI6;
                for name in group_names {
                    self.surface_groups
                        .entry(name.clone())
                        .or_default()
                        .push(TaggedElement {
                            element_tag,
                            nodes: [nodes[0], nodes[1], nodes[2]],
                        });
                }
            }
            5 | 6 | 7 | 12 | 13 | 14 | 17 | 18 | 19 => {
                *self.unsupported_3d.entry(element_type).or_insert(0) += 1;
            }
            other => {
                for name in group_names {
                    if name == ARTICULAR || name == BACK {
                        *self
                            .unsupported_2d
                            .entry((name.clone(), other))
                            .or_insert(0) += 1;
                    }
                }
            }
        }
    }
}

const TRI6: i32 = 9;
const TET10: i32 = 11;

fn element_type_name(t: i32) -> String {
    let name = match t {
        1 => "line",
        2 => "triangle",
        3 => "quadrangle",
        4 => "tetrahedron",
        5 => "hexahedron",
        6 => "prism",
        7 => "pyramid",
        8 => "line3",
        9 => "triangle6",
        10 => "quadrangle9",
        11 => "tetrahedron10",
        15 => "point",
        16 => "quadrangle8",
        17 => "hexahedron20",
        _ => "",
    };
    if name.is_empty() {
        format!("type {t}")
    } else {
        format!("{name} (type {t})")
    }
}

/// The `$MeshFormat` line: version, ASCII or binary, data size.
struct FormatLine {
    version: String,
    binary: bool,
}

fn read_format_line(bytes: &[u8]) -> Result<FormatLine, String> {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let rest = &bytes[start..];
    let rest = rest.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(rest);
    if !rest.starts_with(b"$MeshFormat") {
        return Err("not a Gmsh mesh file: it does not start with $MeshFormat".into());
    }
    let line: String = rest
        .split(|&b| b == b'\n')
        .nth(1)
        .map(|l| String::from_utf8_lossy(l).trim().to_string())
        .unwrap_or_default();
    let fields: Vec<&str> = line.split_whitespace().collect();
    if fields.len() < 3 {
        return Err(format!(
            "malformed $MeshFormat line {line:?} (expected: version file-type data-size)"
        ));
    }
    let binary = match fields[1] {
        "0" => false,
        "1" => true,
        other => {
            return Err(format!(
                "file type {other:?} in $MeshFormat is neither 0 (ASCII) nor 1 (binary)"
            ))
        }
    };
    if fields[2] != "8" {
        return Err(format!(
            "data size {} in $MeshFormat is not supported (only 8)",
            fields[2]
        ));
    }
    let version = match fields[0] {
        "4.1" | "4.10" => "4.1".to_string(),
        "2.2" | "2.20" => "2.2".to_string(),
        other => other.to_string(),
    };
    Ok(FormatLine { version, binary })
}

/// The ASCII text between `$Name` and `$EndName` (the first such section), if any.
fn ascii_section<'a>(bytes: &'a [u8], name: &str) -> Option<&'a [u8]> {
    let start_tag = format!("${name}");
    let end_tag = format!("$End{name}");
    let start = find_line(bytes, start_tag.as_bytes(), 0)?;
    let body_start = start + start_tag.len();
    let end = find_line(bytes, end_tag.as_bytes(), body_start)?;
    Some(&bytes[body_start..end])
}

/// Position of `tag` at the start of a line (after optional spaces), followed by an end of line,
/// searching from `from`.
fn find_line(bytes: &[u8], tag: &[u8], from: usize) -> Option<usize> {
    let mut at = from;
    while at + tag.len() <= bytes.len() {
        let found = at + bytes[at..].windows(tag.len()).position(|w| w == tag)?;
        let line_start = found == 0 || matches!(bytes[found - 1], b'\n' | b' ' | b'\t' | b'\r');
        let after = bytes.get(found + tag.len()).copied();
        let line_end = matches!(after, None | Some(b'\n') | Some(b'\r') | Some(b' '));
        if line_start && line_end {
            return Some(found);
        }
        at = found + 1;
    }
    None
}

/// `$PhysicalNames`: (dimension, tag) → name as written.
fn physical_names(bytes: &[u8]) -> Result<HashMap<(i32, i32), String>, String> {
    let mut names = HashMap::new();
    let Some(section) = ascii_section(bytes, "PhysicalNames") else {
        return Ok(names);
    };
    let text = String::from_utf8_lossy(section);
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let count: usize = lines
        .next()
        .and_then(|l| l.parse().ok())
        .ok_or("$PhysicalNames does not start with the number of names")?;
    for line in lines.take(count) {
        let mut fields = line.splitn(3, char::is_whitespace);
        let dim = fields.next().and_then(|f| f.parse::<i32>().ok());
        let tag = fields.next().and_then(|f| f.parse::<i32>().ok());
        let name = fields
            .next()
            .map(|f| f.trim().trim_matches('"').to_string());
        match (dim, tag, name) {
            (Some(dim), Some(tag), Some(name)) => {
                names.insert((dim, tag), name);
            }
            _ => {
                return Err(format!(
                    "malformed $PhysicalNames line {line:?} (expected: dim tag \"name\")"
                ))
            }
        }
    }
    Ok(names)
}

/// Lists every physical group for messages, and maps (dim, tag) to lower-case names.
fn describe_groups(names: &HashMap<(i32, i32), String>, used: &[(i32, i32)]) -> Vec<String> {
    let mut all: Vec<(i32, i32)> = names.keys().copied().chain(used.iter().copied()).collect();
    all.sort_unstable();
    all.dedup();
    all.into_iter()
        .map(|(dim, tag)| match names.get(&(dim, tag)) {
            Some(name) => format!("\"{name}\" ({dim}D)"),
            None => format!("#{tag} ({dim}D, unnamed)"),
        })
        .collect()
}


/// Checks the raw file content, renumbers nodes and orients the surface triangles.
fn assemble(path: &Path, raw: RawMesh) -> Result<GlenoidMesh, MeshError> {
    let content = |message: String| MeshError::Content {
        path: path.to_path_buf(),
        message,
    };
    let groups_found = if raw.groups_found.is_empty() {
        "none".to_string()
    } else {
        raw.groups_found.join(", ")
    };
    if let Some((&t, &n)) = raw.unsupported_3d.iter().next() {
        return Err(content(format!(
            "contains {n} elements of {}: only tetrahedra are supported",
            element_type_name(t)
        )));
    }
    if let Some(((group, t), n)) = raw.unsupported_2d.iter().next() {
        return Err(content(format!(
            "group \"{group}\" contains {n} elements of {}: only triangles are supported",
            element_type_name(*t)
        )));
    }
    if raw.tets.is_empty() {
        let present: Vec<String> = raw
            .element_types
            .iter()
            .map(|(&t, &n)| format!("{n} × {}", element_type_name(t)))
            .collect();
        return Err(content(format!(
            "no tetrahedra (element type 4) found (elements present: {}); in Gmsh, put the volume in a Physical Volume",
            if present.is_empty() { "none".to_string() } else { present.join(", ") }
        )));
    }
    let mut surface_groups = raw.surface_groups;
    let mut take_group = |name: &str| {
        surface_groups.remove(name).ok_or_else(|| {
            content(format!(
                "no 2D physical group named \"{name}\" (groups found: {groups_found})"
            ))
        })
    };
    let articular = take_group(ARTICULAR)?;
    let back = take_group(BACK)?;

    // Node tags → coordinates.
    let mut coordinates: HashMap<u64, [f64; 3]> = HashMap::with_capacity(raw.nodes.len());
    for &(tag, xyz) in &raw.nodes {
        if coordinates.insert(tag, xyz).is_some() {
            return Err(content(format!("node tag {tag} is defined twice")));
        }
    }
    // Keep the nodes of the tets, in ascending tag order.
    for tet in &raw.tets {
        if let Some(missing) = tet.nodes.iter().find(|t| !coordinates.contains_key(t)) {
            return Err(content(format!(
                "tetrahedron (element tag {}) refers to node tag {missing}, which is not defined in $Nodes",
                tet.element_tag
            )));
        }
    }
    let mut used_tags: Vec<u64> = raw.tets.iter().flat_map(|t| t.nodes).collect();
    used_tags.sort_unstable();
    used_tags.dedup();
    let index_of: HashMap<u64, usize> =
        used_tags.iter().enumerate().map(|(i, &t)| (t, i)).collect();
    let nodes_mm: Vec<[f64; 3]> = used_tags.iter().map(|t| coordinates[t]).collect();
    let tets: Vec<[usize; 4]> = raw
        .tets
        .iter()
        .map(|t| t.nodes.map(|n| index_of[&n]))
        .collect();

    // Surface triangles: each a boundary face of a tet, normal pointing away from the tet.
    let owners = face_owners(&tets);
    let orient = |name: &str,
                  triangles: Vec<TaggedElement<3>>|
     -> Result<Vec<[usize; 3]>, MeshError> {
        let mut faces = Vec::with_capacity(triangles.len());
        for tri in triangles {
            if let Some(missing) = tri.nodes.iter().find(|t| !coordinates.contains_key(t)) {
                return Err(content(format!(
                    "triangle (element tag {}) of group \"{name}\" refers to node tag {missing}, which is not defined in $Nodes",
                    tri.element_tag
                )));
            }
            let not_a_face = || {
                content(format!(
                    "triangle (element tag {}) of group \"{name}\" with nodes {:?} is not a face of any tetrahedron",
                    tri.element_tag, tri.nodes
                ))
            };
            let mut face = [0usize; 3];
            for (k, tag) in tri.nodes.iter().enumerate() {
                face[k] = *index_of.get(tag).ok_or_else(not_a_face)?;
            }
            let mut key = face;
            key.sort_unstable();
            let &(count, _, opposite) = owners.get(&key).ok_or_else(not_a_face)?;
            if count > 1 {
                return Err(content(format!(
                    "triangle (element tag {}) of group \"{name}\" is inside the body (shared by two tetrahedra)",
                    tri.element_tag
                )));
            }
            let x = face.map(|n| nodes_mm[n]);
            if dot(
                &area_vector(&x[0], &x[1], &x[2]),
                &sub(&nodes_mm[opposite], &x[0]),
            ) > 0.0
            {
                face.swap(1, 2);
            }
            faces.push(face);
        }
        Ok(faces)
    };
    let articular_faces = orient(ARTICULAR, articular)?;
    let back_faces = orient(BACK, back)?;

    let mut source = path.display().to_string();
    if raw.reduced_quadratic {
        source.push_str(" (quadratic elements read as linear: mid-side nodes dropped)");
    }
    Ok(GlenoidMesh {
        nodes_mm,
        tets,
        articular_faces,
        back_faces,
        source,
    })
}
