//! ParaView files: VTK XML UnstructuredGrid (`.vtu`) of the tetrahedral implant with point data
//! (displacement, pressure, ...), and VTK XML PolyData (`.vtp`) of polylines with cell data
//! (muscle paths coloured by force).
//!
//! Both are written as ASCII XML (`format="ascii"`, no base64), Float64 values in shortest
//! round-trip decimal, Int64 indices, one tuple per line. Each file is written to a temporary
//! file in the same directory and renamed into place, so ParaView (or a crash) never sees a half
//! file. Inputs are checked before anything is written: a field of the wrong length, a
//! non-finite value or an index out of range is an `InvalidInput` error naming the field and
//! the offending entry.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use super::escape::escape_markup;
use crate::file_write::{format_f64, write_atomically};

/// VTK cell type of a linear tetrahedron.
const VTK_TETRA: u8 = 10;

/// A named field with `components` values per node, node-major
/// (`values[node * components + c]`).
#[derive(Debug, Clone, Copy)]
pub struct PointField<'a> {
    pub name: &'a str,
    pub components: usize,
    pub values: &'a [f64],
}

/// A named field with `components` values per cell (per polyline), cell-major.
#[derive(Debug, Clone, Copy)]
pub struct CellField<'a> {
    pub name: &'a str,
    pub components: usize,
    pub values: &'a [f64],
}

/// Writes a `.vtu` of linear tetrahedra (`tets` index `nodes_mm`) with point fields.
pub fn write_vtu(
    path: &Path,
    nodes_mm: &[[f64; 3]],
    tets: &[[usize; 4]],
    point_fields: &[PointField],
) -> io::Result<()> {
    check_points(nodes_mm)?;
    let n_points = nodes_mm.len();
    if let Some((e, tet)) = tets
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&n| n >= n_points))
    {
        return Err(invalid(format!(
            "tetrahedron {e} {tet:?} refers to a node beyond the {n_points} nodes"
        )));
    }
    let fields: Vec<(&str, usize, &[f64])> = point_fields
        .iter()
        .map(|f| (f.name, f.components, f.values))
        .collect();
    check_fields("point", &fields, n_points)?;

    let mut xml = String::with_capacity(80 * n_points + 40 * tets.len());
    xml.push_str("<?xml version=\"1.0\"?>\n");
    xml.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n",
    );
    xml.push_str("  <UnstructuredGrid>\n");
    let _ = writeln!(
        xml,
        "    <Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{}\">",
        tets.len()
    );
    push_field_arrays(&mut xml, "PointData", &fields);
    push_points(&mut xml, nodes_mm);
    xml.push_str("      <Cells>\n");
    push_array_start(&mut xml, "Int64", "connectivity", 1);
    for t in tets {
        let _ = writeln!(xml, "{} {} {} {}", t[0], t[1], t[2], t[3]);
    }
    push_array_end(&mut xml);
    push_array_start(&mut xml, "Int64", "offsets", 1);
    for e in 0..tets.len() {
        let _ = writeln!(xml, "{}", 4 * (e + 1));
    }
    push_array_end(&mut xml);
    push_array_start(&mut xml, "UInt8", "types", 1);
    for _ in tets {
        let _ = writeln!(xml, "{VTK_TETRA}");
    }
    push_array_end(&mut xml);
    xml.push_str("      </Cells>\n");
    xml.push_str("    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    write_atomically(path, |out| out.write_all(xml.as_bytes()))
}

/// Writes a `.vtp` of polylines (each at least 2 points, mm) with one cell per polyline and
/// cell fields (e.g. the force of each muscle).
pub fn write_vtp_polylines<P: AsRef<[[f64; 3]]>>(
    path: &Path,
    polylines: &[P],
    cell_fields: &[CellField],
) -> io::Result<()> {
    for (k, line) in polylines.iter().enumerate() {
        let n = line.as_ref().len();
        if n < 2 {
            return Err(invalid(format!(
                "polyline {k} has {n} point(s); a line needs at least 2"
            )));
        }
    }
    let points: Vec<[f64; 3]> = polylines
        .iter()
        .flat_map(|l| l.as_ref().iter().copied())
        .collect();
    check_points(&points)?;
    let fields: Vec<(&str, usize, &[f64])> = cell_fields
        .iter()
        .map(|f| (f.name, f.components, f.values))
        .collect();
    check_fields("cell", &fields, polylines.len())?;

    let mut xml = String::with_capacity(80 * points.len() + 64);
    xml.push_str("<?xml version=\"1.0\"?>\n");
    xml.push_str("<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    xml.push_str("  <PolyData>\n");
    let _ = writeln!(
        xml,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        points.len(),
        polylines.len()
    );
    push_field_arrays(&mut xml, "CellData", &fields);
    push_points(&mut xml, &points);
    xml.push_str("      <Lines>\n");
    push_array_start(&mut xml, "Int64", "connectivity", 1);
    let mut next_point = 0;
    for line in polylines {
        let n = line.as_ref().len();
        let indices: Vec<String> = (next_point..next_point + n)
            .map(|i| i.to_string())
            .collect();
        let _ = writeln!(xml, "{}", indices.join(" "));
        next_point += n;
    }
    push_array_end(&mut xml);
    push_array_start(&mut xml, "Int64", "offsets", 1);
    let mut offset = 0;
    for line in polylines {
        offset += line.as_ref().len();
        let _ = writeln!(xml, "{offset}");
    }
    push_array_end(&mut xml);
    xml.push_str("      </Lines>\n");
    xml.push_str("    </Piece>\n  </PolyData>\n</VTKFile>\n");
    write_atomically(path, |out| out.write_all(xml.as_bytes()))
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

fn check_points(points: &[[f64; 3]]) -> io::Result<()> {
    match points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        Some(i) => Err(invalid(format!(
            "point {i} has a non-finite coordinate {:?}",
            points[i]
        ))),
        None => Ok(()),
    }
}

/// Each field: a non-empty unique name, at least one component, `components · n_entries`
/// finite values.
fn check_fields(kind: &str, fields: &[(&str, usize, &[f64])], n_entries: usize) -> io::Result<()> {
    let mut names = HashSet::new();
    for &(name, components, values) in fields {
        if name.trim().is_empty() {
            return Err(invalid(format!("a {kind} field has an empty name")));
        }
        if !names.insert(name) {
            return Err(invalid(format!("two {kind} fields are named {name:?}")));
        }
        if components == 0 {
            return Err(invalid(format!("{kind} field {name:?} has 0 components")));
        }
        if values.len() != components * n_entries {
            return Err(invalid(format!(
                "{kind} field {name:?} has {} values, expected {components} × {n_entries} = {}",
                values.len(),
                components * n_entries
            )));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "{kind} field {name:?} has a non-finite value {} at entry {} (component {})",
                values[i],
                i / components,
                i % components
            )));
        }
    }
    Ok(())
}

fn push_array_start(xml: &mut String, data_type: &str, name: &str, components: usize) {
    let _ = writeln!(
        xml,
        "        <DataArray type=\"{data_type}\" Name=\"{}\" NumberOfComponents=\"{components}\" format=\"ascii\">",
        escape_markup(name)
    );
}

fn push_array_end(xml: &mut String) {
    xml.push_str("        </DataArray>\n");
}

fn push_points(xml: &mut String, points: &[[f64; 3]]) {
    xml.push_str("      <Points>\n");
    push_array_start(xml, "Float64", "Points", 3);
    for p in points {
        let _ = writeln!(
            xml,
            "{} {} {}",
            format_f64(p[0]),
            format_f64(p[1]),
            format_f64(p[2])
        );
    }
    push_array_end(xml);
    xml.push_str("      </Points>\n");
}

/// `<PointData>` or `<CellData>` with one Float64 array per field, one tuple per line.
fn push_field_arrays(xml: &mut String, section: &str, fields: &[(&str, usize, &[f64])]) {
    let _ = writeln!(xml, "      <{section}>");
    for &(name, components, values) in fields {
        push_array_start(xml, "Float64", name, components);
        for tuple in values.chunks_exact(components) {
            let text: Vec<String> = tuple.iter().map(|&v| format_f64(v)).collect();
            let _ = writeln!(xml, "{}", text.join(" "));
        }
        push_array_end(xml);
    }
    let _ = writeln!(xml, "      </{section}>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;
    use std::process::Command;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("glenosim-vtu-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Checks a VTK XML file with Python's XML parser (when python3 is installed): well formed,
    /// and every DataArray holds as many numbers as the Piece's counts say; then, if that Python
    /// has the `vtk` module, reads it with VTK's own XML readers (what ParaView uses).
    fn python_validates(path: &Path) -> Option<String> {
        let script = r#"
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
assert root.tag == "VTKFile", root.tag
kind = root.get("type")
grid = root.find(kind)
piece = grid.find("Piece")
n_points = int(piece.get("NumberOfPoints"))
def numbers(array):
    assert array.get("format") == "ascii"
    return (array.text or "").split()
pts = piece.find("Points").find("DataArray")
assert len(numbers(pts)) == 3 * n_points
if kind == "UnstructuredGrid":
    n_cells = int(piece.get("NumberOfCells")); cells = piece.find("Cells"); data = piece.find("PointData"); n_data = n_points
else:
    n_cells = int(piece.get("NumberOfLines")); cells = piece.find("Lines"); data = piece.find("CellData"); n_data = n_cells
arrays = {a.get("Name"): numbers(a) for a in cells.findall("DataArray")}
offsets = [int(v) for v in arrays["offsets"]]
assert len(offsets) == n_cells
assert len(arrays["connectivity"]) == (offsets[-1] if offsets else 0)
assert all(0 <= int(i) < n_points for i in arrays["connectivity"])
if kind == "UnstructuredGrid":
    assert arrays["types"] == ["10"] * n_cells
for a in data.findall("DataArray"):
    assert len(numbers(a)) == int(a.get("NumberOfComponents")) * n_data, a.get("Name")
    [float(v) for v in numbers(a)]
names = sorted(a.get("Name") for a in data.findall("DataArray"))
# With VTK's Python module installed, read the file the way ParaView does.
try:
    import vtk
except ImportError:
    vtk = None
if vtk is not None:
    log = vtk.vtkStringOutputWindow()
    vtk.vtkOutputWindow.SetInstance(log)
    reader = vtk.vtkXMLUnstructuredGridReader() if kind == "UnstructuredGrid" else vtk.vtkXMLPolyDataReader()
    reader.SetFileName(sys.argv[1])
    reader.Update()
    grid = reader.GetOutput()
    assert "ERROR" not in log.GetOutput() and "Warning" not in log.GetOutput(), log.GetOutput()
    assert grid.GetNumberOfPoints() == n_points and grid.GetNumberOfCells() == n_cells
    vtk_data = grid.GetPointData() if kind == "UnstructuredGrid" else grid.GetCellData()
    assert sorted(vtk_data.GetArrayName(i) for i in range(vtk_data.GetNumberOfArrays())) == names
    print("vtk", vtk.vtkVersion.GetVTKVersion(), "reads it")
print("ok", kind, n_points, n_cells, names)
"#;
        // GLENOSIM_PYTHON may name a Python that has VTK's module (pip install vtk).
        let python = std::env::var("GLENOSIM_PYTHON").unwrap_or_else(|_| "python3".into());
        let out = Command::new(python)
            .arg("-c")
            .arg(script)
            .arg(path)
            .output()
            .ok()?;
        assert!(
            out.status.success(),
            "python3 rejects {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        Some(String::from_utf8_lossy(&out.stdout).into_owned())
    }

    #[test]
    fn vtu_of_a_generated_cap_is_well_formed_xml_with_matching_counts() {
        use crate::mesh::generator::{generate_cap, CapGeometry, MeshControls};
        let controls = MeshControls {
            contact_size_mm: 1.5,
            fine_radius_mm: 3.0,
            growth: 1.3,
            max_size_mm: 3.0,
        };
        let mesh = generate_cap(&CapGeometry::default(), &controls).unwrap();
        let n = mesh.nodes_mm.len();
        let displacement: Vec<f64> = mesh
            .nodes_mm
            .iter()
            .flat_map(|p| [1e-3 * p[0], -2e-20, p[2] * 1e20])
            .collect();
        let pressure: Vec<f64> = (0..n).map(|i| i as f64 * 0.5).collect();
        let dir = scratch_dir("cap");
        let path = dir.join("cap.vtu");
        write_vtu(
            &path,
            &mesh.nodes_mm,
            &mesh.tets,
            &[
                PointField {
                    name: "displacement_mm",
                    components: 3,
                    values: &displacement,
                },
                PointField {
                    name: "pressure <MPa> & \"p\"",
                    components: 1,
                    values: &pressure,
                },
            ],
        )
        .unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\""));
        assert!(text.contains(&format!(
            "NumberOfPoints=\"{n}\" NumberOfCells=\"{}\"",
            mesh.tets.len()
        )));
        assert!(text.contains("Name=\"pressure &lt;MPa&gt; &amp; &quot;p&quot;\""));
        assert_eq!(
            fs::read_dir(&dir).unwrap().count(),
            1,
            "temporary file left behind"
        );
        match python_validates(&path) {
            Some(out) => {
                eprint!("{out}");
                assert!(out.contains("ok UnstructuredGrid"), "{out}")
            }
            None => eprintln!("python3 not available: XML structure not checked"),
        }
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn vtp_polylines_are_well_formed_xml_with_one_cell_per_line() {
        let deltoid = vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [2.0, 2.0, 5.0]];
        let supraspinatus = vec![[5.0, 5.0, 5.0], [6.0, 6.0, 6.0]];
        let force = [120.5, 33.0];
        let dir = scratch_dir("lines");
        let path = dir.join("muscles.vtp");
        write_vtp_polylines(
            &path,
            &[deltoid, supraspinatus],
            &[CellField {
                name: "force_n",
                components: 1,
                values: &force,
            }],
        )
        .unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.contains("NumberOfPoints=\"5\" NumberOfVerts=\"0\" NumberOfLines=\"2\""));
        assert!(text.contains("0 1 2\n3 4\n"));
        match python_validates(&path) {
            Some(out) => {
                eprint!("{out}");
                assert!(out.contains("PolyData 5 2 ['force_n']"), "{out}")
            }
            None => eprintln!("python3 not available: XML structure not checked"),
        }
        // Slices work as well as vectors.
        let a: &[[f64; 3]] = &[[0.0; 3], [1.0; 3]];
        write_vtp_polylines(&path, &[a], &[]).unwrap();
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_inputs_are_refused_before_anything_is_written() {
        let dir = scratch_dir("bad");
        let path = dir.join("bad.vtu");
        let nodes = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let tets = [[0, 1, 2, 3]];
        let short = [1.0, 2.0, 3.0];
        let error = write_vtu(
            &path,
            &nodes,
            &tets,
            &[PointField {
                name: "u",
                components: 3,
                values: &short,
            }],
        )
        .unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::InvalidInput);
        assert!(
            error
                .to_string()
                .contains("\"u\" has 3 values, expected 3 × 4 = 12"),
            "{error}"
        );
        let nan = [0.0, f64::NAN, 0.0, 0.0];
        let error = write_vtu(
            &path,
            &nodes,
            &tets,
            &[PointField {
                name: "p",
                components: 1,
                values: &nan,
            }],
        )
        .unwrap_err();
        assert!(
            error
                .to_string()
                .contains("non-finite value NaN at entry 1"),
            "{error}"
        );
        let error = write_vtu(&path, &nodes, &[[0, 1, 2, 4]], &[]).unwrap_err();
        assert!(error.to_string().contains("beyond the 4 nodes"), "{error}");
        let error = write_vtp_polylines(&dir.join("bad.vtp"), &[vec![[0.0; 3]]], &[]).unwrap_err();
        assert!(
            error.to_string().contains("polyline 0 has 1 point(s)"),
            "{error}"
        );
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 0, "a file was written");
        // A directory that does not exist: an error, not a panic.
        assert!(write_vtu(&dir.join("missing/sub.vtu"), &nodes, &tets, &[]).is_err());
        let _ = fs::remove_dir_all(&dir);
    }
}
