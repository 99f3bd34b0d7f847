//! Reading glenoid meshes: Gmsh files of both versions, our own files read back, and the
//! messages of bad files.

use std::fs;
use std::io;
use std::path::PathBuf;

use super::*;
use crate::mesh::msh_writer::write_msh;
use crate::mesh::generator::{generate_cap, CapGeometry, MeshControls};
use crate::mesh::quality::check;

/// A fresh directory under the system temporary directory, removed when dropped.
struct ScratchDir(PathBuf);

impl std::ops::Deref for ScratchDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn scratch_dir(name: &str) -> ScratchDir {
    let dir = std::env::temp_dir().join(format!("glenosim-gmsh-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    ScratchDir(dir)
}

fn small_cap() -> GlenoidMesh {
    let controls = MeshControls {
        contact_size_mm: 1.5,
        fine_radius_mm: 3.0,
        growth: 1.3,
        max_size_mm: 3.0,
    };
    generate_cap(&CapGeometry::default(), &controls).unwrap()
}

/// Two tets sharing the face (2, 3, 4), written Gmsh-style with sparse, shuffled node tags,
/// a point element, an unrelated group and misoriented surface triangles.
const TWO_TETS_MSH41: &str = r#"$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
4
2 11 "Articular"
2 12 "BACK"
2 13 "rim"
3 20 "implant"
$EndPhysicalNames
$Entities
1 0 3 1
7 0 0 -1 0
1 0 0 0 1 1 1 1 11 0
2 0 0 -1 1 1 0 1 12 0
3 0 0 -1 1 1 1 1 13 0
1 0 0 -1 1 1 1 1 20 3 1 2 3
$EndEntities
$Nodes
2 6 10 50
0 7 0 1
10
0 0 -1
3 1 0 5
50
40
20
30
41
0.3 0.3 1
0 0 0
1 0 0
0 1 0
9 9 9
$EndNodes
$Elements
4 5 1 9
0 7 15 1
1 10
2 1 2 1
2 50 30 20
2 2 2 1
3 10 20 30
3 1 4 2
8 10 20 30 40
9 50 20 40 30
$EndElements
"#;

#[test]
fn reads_sparse_shuffled_tags_and_orients_surface_triangles_outwards() {
    let dir = scratch_dir("sparse");
    let path = dir.join("two.msh");
    fs::write(&path, TWO_TETS_MSH41).unwrap();
    let mesh = read_msh(&path).unwrap();
    // Node 41 (9, 9, 9) is used by no tet: dropped. Tags 10, 20, 30, 40, 50 → 0..4.
    assert_eq!(
        mesh.nodes_mm,
        vec![
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.3, 0.3, 1.0]
        ]
    );
    assert_eq!(mesh.tets, vec![[0, 1, 2, 3], [4, 1, 3, 2]]);
    assert_eq!(mesh.articular_faces.len(), 1);
    assert_eq!(mesh.back_faces.len(), 1);
    // Both triangles were written pointing into the body: reoriented.
    let report = check(&mesh).unwrap();
    assert_eq!(report.n_tets, 2);
    assert_eq!(mesh.articular_faces[0], [4, 1, 2]);
    assert_eq!(mesh.back_faces[0], [0, 2, 1]);
}

#[test]
fn write_then_read_gives_the_same_mesh() {
    let mesh = small_cap();
    let dir = scratch_dir("roundtrip");
    let path = dir.join("cap.msh");
    write_msh(&mesh, &path).unwrap();
    let back = read_msh(&path).unwrap();
    assert_eq!(
        back.nodes_mm, mesh.nodes_mm,
        "coordinates must round-trip exactly"
    );
    assert_eq!(back.tets, mesh.tets);
    assert_eq!(back.articular_faces, mesh.articular_faces);
    assert_eq!(back.back_faces, mesh.back_faces);
    assert_eq!(back.source, path.display().to_string());
    // No temporary file left beside it.
    let leftovers: Vec<_> = fs::read_dir(&*dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
}

#[test]
fn missing_group_is_reported_with_the_groups_found() {
    let dir = scratch_dir("missing-group");
    let path = dir.join("noback.msh");
    fs::write(&path, TWO_TETS_MSH41.replace("\"BACK\"", "\"bone\"")).unwrap();
    let message = read_msh(&path).unwrap_err().to_string();
    assert!(message.contains("noback.msh"), "{message}");
    assert!(
        message.contains("no 2D physical group named \"back\""),
        "{message}"
    );
    assert!(
        message.contains("\"Articular\" (2D), \"bone\" (2D), \"rim\" (2D), \"implant\" (3D)"),
        "{message}"
    );
}

#[test]
fn missing_file_is_an_io_error_naming_the_file() {
    let path = Path::new("/nonexistent/dir/glenoid.msh");
    let error = read_msh(path).unwrap_err();
    assert!(
        matches!(&error, MeshError::Io { source, .. } if source.kind() == io::ErrorKind::NotFound)
    );
    assert!(error.to_string().contains("/nonexistent/dir/glenoid.msh"));
}

#[test]
fn content_errors_say_what_is_wrong() {
    let dir = scratch_dir("content");
    let read = |name: &str, text: String| {
        let path = dir.join(name);
        fs::write(&path, text).unwrap();
        read_msh(&path).unwrap_err().to_string()
    };
    // A tet refers to a node tag that is not defined.
    let m = read(
        "undefined.msh",
        TWO_TETS_MSH41.replace("9 50 20 40 30", "9 50 20 40 77"),
    );
    assert!(
        m.contains("refers to node tag 77, which is not defined"),
        "{m}"
    );
    // A surface triangle that is not a tet face.
    let m = read(
        "notface.msh",
        TWO_TETS_MSH41.replace("2 50 30 20\n", "2 50 30 10\n"),
    );
    assert!(
        m.contains("triangle (element tag 2) of group \"articular\"")
            && m.contains("is not a face of any tetrahedron"),
        "{m}"
    );
    // No tetrahedra.
    let m = read(
        "notets.msh",
        TWO_TETS_MSH41
            .replace("4 5 1 9", "3 3 1 3")
            .replace("3 1 4 2\n8 10 20 30 40\n9 50 20 40 30\n", ""),
    );
    assert!(
        m.contains("no tetrahedra") && m.contains("triangle (type 2)"),
        "{m}"
    );
    // Unparsable.
    let m = read(
        "garbage.msh",
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\nthis is not a number\n$EndNodes\n"
            .into(),
    );
    assert!(m.contains("garbage.msh: cannot parse"), "{m}");
    let m = read("text.msh", "hello".into());
    assert!(m.contains("does not start with $MeshFormat"), "{m}");
    let m = read("v3.msh", "$MeshFormat\n3.0 0 8\n$EndMeshFormat\n".into());
    assert!(m.contains("version 3.0 is not supported"), "{m}");
    // Hexahedra are refused.
    let m = read(
        "hex.msh",
        TWO_TETS_MSH41.replace("4 5 1 9", "5 6 1 10").replace(
            "$EndElements",
            "3 1 5 1\n10 10 20 30 40 50 10 20 30\n$EndElements",
        ),
    );
    assert!(m.contains("hexahedron (type 5): only tetrahedra"), "{m}");
}

#[test]
fn inverted_element_in_a_file_is_caught_by_check() {
    let dir = scratch_dir("inverted");
    let path = dir.join("inverted.msh");
    fs::write(
        &path,
        TWO_TETS_MSH41.replace("9 50 20 40 30", "9 50 20 30 40"),
    )
    .unwrap();
    let mesh = read_msh(&path).unwrap();
    let message = check(&mesh).unwrap_err().to_string();
    assert!(
        message.contains("inverted.msh: tetrahedron 2 (1-based) is inverted"),
        "{message}"
    );
}

#[test]
fn msh22_ascii_is_read_like_msh41() {
    let text = r#"$MeshFormat
2.2 0 8
$EndMeshFormat
$PhysicalNames
2
2 1 "articular"
2 2 "back"
$EndPhysicalNames
$Nodes
5
10 0 0 -1
20 1 0 0
30 0 1 0
40 0 0 0
50 0.3 0.3 1
$EndNodes
$Elements
4
1 2 2 1 1 50 20 30
2 2 2 2 2 10 20 30
3 4 2 3 1 10 20 30 40
4 4 2 3 1 50 20 40 30
$EndElements
"#;
    let dir = scratch_dir("msh22");
    let path = dir.join("two22.msh");
    fs::write(&path, text).unwrap();
    let mesh22 = read_msh(&path).unwrap();
    let path41 = dir.join("two41.msh");
    fs::write(&path41, TWO_TETS_MSH41).unwrap();
    let mesh41 = read_msh(&path41).unwrap();
    assert_eq!(mesh22.nodes_mm, mesh41.nodes_mm);
    assert_eq!(mesh22.tets, mesh41.tets);
    assert_eq!(mesh22.articular_faces, mesh41.articular_faces);
    assert_eq!(mesh22.back_faces, mesh41.back_faces);
}

/// Writes `mesh` as binary MSH 4.1 (little endian), with node tags 1000 + 7·(N − i), i.e.
/// sparse and descending, to test the binary path and tag recovery.
fn write_binary_msh41(mesh: &GlenoidMesh, path: &Path) {
    let mut b: Vec<u8> = Vec::new();
    let size = |b: &mut Vec<u8>, v: u64| b.extend_from_slice(&v.to_le_bytes());
    let int = |b: &mut Vec<u8>, v: i32| b.extend_from_slice(&v.to_le_bytes());
    let dbl = |b: &mut Vec<u8>, v: f64| b.extend_from_slice(&v.to_le_bytes());
    b.extend_from_slice(b"$MeshFormat\n4.1 1 8\n");
    int(&mut b, 1);
    b.extend_from_slice(b"\n$EndMeshFormat\n$PhysicalNames\n3\n2 1 \"articular\"\n2 2 \"back\"\n3 3 \"implant\"\n$EndPhysicalNames\n");
    b.extend_from_slice(b"$Entities\n");
    for n in [0u64, 0, 2, 1] {
        size(&mut b, n);
    }
    for (tag, physical) in [(1, 1), (2, 2)] {
        int(&mut b, tag);
        (0..6).for_each(|_| dbl(&mut b, 0.0));
        size(&mut b, 1);
        int(&mut b, physical);
        size(&mut b, 0);
    }
    int(&mut b, 1);
    (0..6).for_each(|_| dbl(&mut b, 0.0));
    size(&mut b, 1);
    int(&mut b, 3);
    size(&mut b, 2);
    int(&mut b, 1);
    int(&mut b, 2);
    b.extend_from_slice(b"\n$EndEntities\n$Nodes\n");
    let n = mesh.nodes_mm.len() as u64;
    let tag_of = |i: usize| 1000 + 7 * (n - i as u64);
    for v in [1, n, tag_of(mesh.nodes_mm.len() - 1), tag_of(0)] {
        size(&mut b, v);
    }
    int(&mut b, 3);
    int(&mut b, 1);
    int(&mut b, 0);
    size(&mut b, n);
    (0..mesh.nodes_mm.len()).for_each(|i| size(&mut b, tag_of(i)));
    mesh.nodes_mm.iter().flatten().for_each(|&c| dbl(&mut b, c));
    b.extend_from_slice(b"\n$EndNodes\n$Elements\n");
    let n_el = (mesh.articular_faces.len() + mesh.back_faces.len() + mesh.tets.len()) as u64;
    for v in [3, n_el, 1, n_el] {
        size(&mut b, v);
    }
    let mut tag = 0u64;
    for (dim, entity, kind, elements) in [
        (
            2,
            1,
            TRI3,
            mesh.articular_faces
                .iter()
                .map(|f| f.to_vec())
                .collect::<Vec<_>>(),
        ),
        (
            2,
            2,
            TRI3,
            mesh.back_faces.iter().map(|f| f.to_vec()).collect(),
        ),
        (3, 1, TET4, mesh.tets.iter().map(|t| t.to_vec()).collect()),
    ] {
        int(&mut b, dim);
        int(&mut b, entity);
        int(&mut b, kind);
        size(&mut b, elements.len() as u64);
        for e in elements {
            tag += 1;
            size(&mut b, tag);
            e.iter().for_each(|&i| size(&mut b, tag_of(i)));
        }
    }
    b.extend_from_slice(b"\n$EndElements\n");
    fs::write(path, b).unwrap();
}

#[test]
fn binary_msh41_with_descending_sparse_tags_is_read() {
    let mesh = small_cap();
    let dir = scratch_dir("binary");
    let path = dir.join("cap-binary.msh");
    write_binary_msh41(&mesh, &path);
    let back = read_msh(&path).unwrap();
    // Ascending tag order reverses the node order.
    let n = mesh.nodes_mm.len();
    let reversed: Vec<[f64; 3]> = mesh.nodes_mm.iter().rev().copied().collect();
    assert_eq!(back.nodes_mm, reversed);
    let expected_tets: Vec<[usize; 4]> =
        mesh.tets.iter().map(|t| t.map(|i| n - 1 - i)).collect();
    assert_eq!(back.tets, expected_tets);
    assert_eq!(back.articular_faces.len(), mesh.articular_faces.len());
    check(&back).unwrap();
}

/// Runs Gmsh, when it is installed, on a spherical-cap .geo and reads its ASCII 4.1, binary
/// 4.1 and ASCII 2.2 output; also lets Gmsh re-read our writer's file.
#[test]
fn gmsh_files_are_read_and_our_files_open_in_gmsh() {
    let Ok(status) = std::process::Command::new("gmsh").arg("--version").output() else {
        eprintln!("gmsh not installed: skipping the Gmsh interoperability test");
        return;
    };
    if !status.status.success() {
        return;
    }
    let dir = scratch_dir("gmsh");
    let geo = dir.join("cap.geo");
    fs::write(
        &geo,
        r#"SetFactory("OpenCASCADE");
Sphere(1) = {0, 0, 30, 34};
Sphere(2) = {0, 0, 30, 30};
Cylinder(3) = {0, 0, -10, 0, 0, 30, 15};
BooleanDifference(4) = { Volume{1}; Delete; }{ Volume{2}; Delete; };
BooleanIntersection(5) = { Volume{4}; Delete; }{ Volume{3}; Delete; };
Mesh.CharacteristicLengthMax = 3;
eps = 1e-3;
art() = Surface In BoundingBox{-16, -16, -eps, 16, 16, 4.1};
bk() = Surface In BoundingBox{-16, -16, -4.1, 16, 16, -0.5};
Physical Surface("Articular") = {art()};
Physical Surface("back") = {bk()};
Physical Volume("implant") = {5};
"#,
    )
    .unwrap();
    let mut meshes = Vec::new();
    for (name, args) in [
        ("a41.msh", vec!["-format", "msh41"]),
        ("b41.msh", vec!["-format", "msh41", "-bin"]),
        ("a22.msh", vec!["-format", "msh22"]),
        ("q41.msh", vec!["-format", "msh41", "-order", "2"]),
    ] {
        let out = dir.join(name);
        let run = std::process::Command::new("gmsh")
            .arg(&geo)
            .arg("-3")
            .args(&args)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "gmsh failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let mesh = read_msh(&out).unwrap_or_else(|e| panic!("{e}"));
        check(&mesh).unwrap_or_else(|e| panic!("{e}"));
        meshes.push(mesh);
    }
    for m in &meshes[1..3] {
        // Gmsh writes ASCII coordinates with 16 significant digits, binary ones exactly.
        assert_eq!(m.nodes_mm.len(), meshes[0].nodes_mm.len());
        let max_difference = m
            .nodes_mm
            .iter()
            .zip(&meshes[0].nodes_mm)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0f64, f64::max);
        assert!(
            max_difference < 1e-12,
            "{}: coordinates differ by {max_difference}",
            m.source
        );
        assert_eq!(m.tets, meshes[0].tets);
        assert_eq!(m.articular_faces, meshes[0].articular_faces);
        assert_eq!(m.back_faces, meshes[0].back_faces);
    }
    assert!(meshes[3].source.contains("mid-side nodes dropped"));
    assert_eq!(meshes[3].tets.len(), meshes[0].tets.len());

    // Gmsh re-reads our file and writes it back; we read that too.
    let ours = dir.join("ours.msh");
    let cap = small_cap();
    write_msh(&cap, &ours).unwrap();
    let again = dir.join("again.msh");
    let run = std::process::Command::new("gmsh")
        .arg(&ours)
        .args(["-0", "-format", "msh41", "-o"])
        .arg(&again)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "gmsh could not open our file: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("Error"), "{stderr}");
    let reread = read_msh(&again).unwrap();
    assert_eq!(reread.tets.len(), cap.tets.len());
    assert_eq!(reread.articular_faces.len(), cap.articular_faces.len());
    check(&reread).unwrap();
}
