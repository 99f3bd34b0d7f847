//! MSH 2.2 ASCII, by a small parser of its `$Nodes` and `$Elements` sections.

use super::*;

/// MSH 2.2 ASCII: `$Nodes` lines "tag x y z", `$Elements` lines
/// "tag type n-tags physical elementary ... nodes".
pub(super) fn read_ascii(bytes: &[u8]) -> Result<RawMesh, String> {
    let names = physical_names(bytes)?;
    let mut raw = RawMesh::default();
    let text = |name: &str| -> Result<String, String> {
        let section =
            ascii_section(bytes, name).ok_or(format!("the file has no ${name} section"))?;
        Ok(String::from_utf8_lossy(section).into_owned())
    };
    let nodes_text = text("Nodes")?;
    let mut lines = nodes_text.lines().map(str::trim).filter(|l| !l.is_empty());
    let n_nodes: usize = lines
        .next()
        .and_then(|l| l.parse().ok())
        .ok_or("$Nodes does not start with the number of nodes")?;
    for line in lines.take(n_nodes) {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let parsed = (fields.len() == 4).then(|| {
            let tag = fields[0].parse::<u64>().ok()?;
            let xyz = [
                fields[1].parse().ok()?,
                fields[2].parse().ok()?,
                fields[3].parse().ok()?,
            ];
            Some((tag, xyz))
        });
        raw.nodes.push(
            parsed
                .flatten()
                .ok_or_else(|| format!("$Nodes: malformed line {line:?}"))?,
        );
    }
    if raw.nodes.len() != n_nodes {
        return Err(format!(
            "$Nodes announces {n_nodes} nodes but lists {}",
            raw.nodes.len()
        ));
    }

    let elements_text = text("Elements")?;
    let mut lines = elements_text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty());
    let n_elements: usize = lines
        .next()
        .and_then(|l| l.parse().ok())
        .ok_or("$Elements does not start with the number of elements")?;
    let mut used_groups = Vec::new();
    let mut n_read = 0;
    for line in lines.take(n_elements) {
        let fields: Option<Vec<u64>> = line
            .split_whitespace()
            .map(|f| f.parse::<u64>().ok())
            .collect();
        let fields = fields.ok_or_else(|| format!("$Elements: malformed line {line:?}"))?;
        if fields.len() < 3 {
            return Err(format!("$Elements: malformed line {line:?}"));
        }
        let (tag, element_type, n_tags) = (fields[0], fields[1] as i32, fields[2] as usize);
        let nodes = fields.get(3 + n_tags..).unwrap_or(&[]);
        let expected = match element_type {
            TRI3 => 3,
            TET4 => 4,
            TRI6 => 6,
            TET10 => 10,
            _ => 0,
        };
        if nodes.len() < expected {
            return Err(format!(
                "$Elements: element {tag} of {} has too few nodes",
                element_type_name(element_type)
            ));
        }
        let physical = if n_tags >= 1 { fields[3] as i32 } else { 0 };
        // Dimension of the common Gmsh element types (points, lines, surfaces, else volumes).
        let dim = match element_type {
            15 => 0,
            1 | 8 | 26..=28 => 1,
            TRI3 | TRI6 | 3 | 10 | 16 | 20..=25 => 2,
            _ => 3,
        };
        if physical != 0 {
            used_groups.push((dim, physical));
        }
        let group_names: Vec<String> = if dim == 2 {
            names
                .get(&(2, physical))
                .map(|n| vec![n.to_lowercase()])
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        raw.add_element(element_type, tag, nodes, &group_names);
        n_read += 1;
    }
    if n_read != n_elements {
        return Err(format!(
            "$Elements announces {n_elements} elements but lists {n_read}"
        ));
    }
    raw.groups_found = describe_groups(&names, &used_groups);
    Ok(raw)
}
