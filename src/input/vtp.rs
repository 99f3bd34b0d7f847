//! VTK PolyData XML (`.vtp`) surfaces → [`TriangleSurface`]: the bone surfaces of the
//! thoracoscapular model (`data/bones/`) and a user's. Reads the `<Points>` and `<Polys>` of the
//! first `<Piece>` written as ASCII DataArrays (what OpenSim's geometry files are); polygons of
//! more than three vertices are split into fans. Every error names the file and what is wrong.

use std::path::Path;

use thiserror::Error;

use super::triangle_surface::TriangleSurface;

/// A `.vtp` file that cannot be read or does not hold a surface of triangles.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{file}: {message}")]
pub struct VtpError {
    /// File path or name.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

impl TriangleSurface {
    /// Reads a `.vtp` file whose coordinates are in units of `mm_per_unit` mm (1000 for metres).
    pub fn read_vtp(path: &Path, mm_per_unit: f64) -> Result<Self, VtpError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| VtpError { file: file.clone(), message: format!("cannot be read: {e}") })?;
        Self::from_vtp_str(&text, &file, mm_per_unit)
    }

    /// Parses `.vtp` text (`file` names it in errors), coordinates scaled by `mm_per_unit` to mm.
    pub fn from_vtp_str(text: &str, file: &str, mm_per_unit: f64) -> Result<Self, VtpError> {
        let bad = |message: String| VtpError { file: file.to_string(), message };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("not an XML file: {e}")))?;
        let root = doc.root_element();
        if root.tag_name().name() != "VTKFile" || root.attribute("type") != Some("PolyData") {
            return Err(bad("not a VTK PolyData file (expected <VTKFile type=\"PolyData\">)".into()));
        }
        let piece = root
            .descendants()
            .find(|n| n.has_tag_name("Piece"))
            .ok_or_else(|| bad("no <Piece> in <PolyData>".into()))?;
        let child = |name: &str| piece.children().find(|n| n.has_tag_name(name));
        let points = child("Points").ok_or_else(|| bad("no <Points> in the <Piece>".into()))?;
        let coords = points
            .children()
            .find(|n| n.has_tag_name("DataArray"))
            .ok_or_else(|| bad("no <DataArray> in <Points>".into()))?;
        let coords: Vec<f64> = numbers(coords, "Points", &bad)?;
        if coords.len() % 3 != 0 || coords.is_empty() {
            return Err(bad(format!("<Points> holds {} numbers, not a positive multiple of 3", coords.len())));
        }
        let vertices_mm: Vec<[f64; 3]> = coords.chunks(3).map(|p| [p[0] * mm_per_unit, p[1] * mm_per_unit, p[2] * mm_per_unit]).collect();
        let polys = child("Polys").ok_or_else(|| bad("no <Polys> in the <Piece>: not a surface".into()))?;
        let array = |name: &str| {
            polys
                .children()
                .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
                .ok_or_else(|| bad(format!("no <DataArray Name=\"{name}\"> in <Polys>")))
        };
        let connectivity: Vec<f64> = numbers(array("connectivity")?, "Polys connectivity", &bad)?;
        let offsets: Vec<f64> = numbers(array("offsets")?, "Polys offsets", &bad)?;
        let index = |v: f64, what: &str| -> Result<usize, VtpError> {
            if v >= 0.0 && v.fract() == 0.0 && v < u32::MAX as f64 { Ok(v as usize) } else { Err(bad(format!("{what} {v} is not an index"))) }
        };
        let mut triangles = Vec::new();
        let mut start = 0;
        for (k, &end) in offsets.iter().enumerate() {
            let end = index(end, "offset")?;
            if end < start + 3 || end > connectivity.len() {
                return Err(bad(format!("polygon {k} ends at {end}: fewer than 3 vertices or past the {} connectivity entries", connectivity.len())));
            }
            let poly: Vec<usize> = connectivity[start..end].iter().map(|&v| index(v, "vertex")).collect::<Result<_, _>>()?;
            if let Some(v) = poly.iter().find(|&&v| v >= vertices_mm.len()) {
                return Err(bad(format!("polygon {k} names vertex {v}, but there are {} points", vertices_mm.len())));
            }
            for i in 1..poly.len() - 1 {
                triangles.push([poly[0] as u32, poly[i] as u32, poly[i + 1] as u32]);
            }
            start = end;
        }
        if triangles.is_empty() {
            return Err(bad("<Polys> holds no polygon".into()));
        }
        Ok(TriangleSurface { vertices_mm, triangles })
    }
}

/// The numbers of an ASCII `<DataArray>`.
fn numbers(node: roxmltree::Node, what: &str, bad: &dyn Fn(String) -> VtpError) -> Result<Vec<f64>, VtpError> {
    let format = node.attribute("format").unwrap_or("ascii");
    if format != "ascii" {
        return Err(bad(format!("{what}: DataArray format \"{format}\" is not read (only ASCII; save the file with ASCII data)")));
    }
    node.text()
        .unwrap_or("")
        .split_ascii_whitespace()
        .map(|t| t.parse::<f64>().map_err(|_| bad(format!("{what}: \"{t}\" is not a number"))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: &str = r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData><Piece NumberOfPoints="4" NumberOfPolys="1">
    <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 1 1 0 0 1 0</DataArray></Points>
    <Polys>
      <DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3</DataArray>
      <DataArray type="Int32" Name="offsets" format="ascii">4</DataArray>
    </Polys>
  </Piece></PolyData>
</VTKFile>"#;

    #[test]
    fn a_quad_becomes_two_triangles_in_mm() {
        let s = TriangleSurface::from_vtp_str(SQUARE, "square.vtp", 1000.0).unwrap();
        assert_eq!(s.vertices_mm[2], [1000.0, 1000.0, 0.0]);
        assert_eq!(s.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn bad_files_name_the_file_and_the_problem() {
        let e = TriangleSurface::from_vtp_str("not xml <", "a.vtp", 1.0).unwrap_err().to_string();
        assert!(e.starts_with("a.vtp: not an XML file"), "{e}");
        let e = TriangleSurface::from_vtp_str(&SQUARE.replace("0 1 2 3<", "0 1 2 9<"), "b.vtp", 1.0).unwrap_err().to_string();
        assert!(e.contains("b.vtp") && e.contains("vertex 9"), "{e}");
        let e = TriangleSurface::from_vtp_str(&SQUARE.replace("format=\"ascii\">0 0 0", "format=\"binary\">0 0 0"), "c.vtp", 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("binary") && e.contains("ASCII"), "{e}");
        let e = TriangleSurface::read_vtp(Path::new("/nonexistent/bone.vtp"), 1.0).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/bone.vtp") && e.contains("cannot be read"), "{e}");
    }
}
