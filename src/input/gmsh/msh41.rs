//! MSH 4.1, ASCII and binary: the sections through `mshio`, the `$PhysicalNames` and the node
//! tags read here (`mshio` drops tags that are contiguous, whatever their order).

use super::*;

/// MSH 4.1, ASCII or binary, through `mshio`.
pub(super) fn read(bytes: &[u8]) -> Result<RawMesh, String> {
    let parsed = std::panic::catch_unwind(|| {
        mshio::parse_msh_bytes(bytes).map_err(|e| mshio_message(bytes, &e))
    })
    .map_err(|_| "the MSH parser failed on this file (internal panic)".to_string())??;
    let names = physical_names(bytes)?;

    // Nodes: coordinates from mshio, tags from our own scan of $Nodes.
    let nodes_section = parsed
        .data
        .nodes
        .as_ref()
        .ok_or("the file has no $Nodes section")?;
    let binary = parsed.header.file_type == 1;
    let tags = node_tags_msh41(bytes, binary)?;
    let n_coordinates: usize = nodes_section
        .node_blocks
        .iter()
        .map(|b| b.nodes.len())
        .sum();
    if tags.len() != n_coordinates {
        return Err(format!(
            "$Nodes lists {} node tags but {n_coordinates} coordinates",
            tags.len()
        ));
    }
    let mut raw = RawMesh::default();
    let coordinates = nodes_section
        .node_blocks
        .iter()
        .flat_map(|b| b.nodes.iter());
    raw.nodes = tags
        .into_iter()
        .zip(coordinates)
        .map(|(tag, n)| (tag, [n.x, n.y, n.z]))
        .collect();

    // Physical groups of each entity, from $Entities.
    let mut entity_groups: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    if let Some(entities) = &parsed.data.entities {
        for p in &entities.points {
            entity_groups.insert((0, p.tag), p.physical_tags.clone());
        }
        for c in &entities.curves {
            entity_groups.insert((1, c.tag), c.physical_tags.clone());
        }
        for s in &entities.surfaces {
            entity_groups.insert((2, s.tag), s.physical_tags.clone());
        }
        for v in &entities.volumes {
            entity_groups.insert((3, v.tag), v.physical_tags.clone());
        }
    }
    let used_groups: Vec<(i32, i32)> = entity_groups
        .iter()
        .flat_map(|(&(dim, _), tags)| tags.iter().map(move |&t| (dim, t.abs())))
        .collect();
    raw.groups_found = describe_groups(&names, &used_groups);
    if parsed.data.entities.is_none() {
        raw.groups_found
            .push("none: the file has no $Entities section".into());
    }

    if let Some(elements) = &parsed.data.elements {
        for block in &elements.element_blocks {
            let element_type = block.element_type as i32;
            let group_names: Vec<String> = entity_groups
                .get(&(block.entity_dim, block.entity_tag))
                .map(|tags| {
                    tags.iter()
                        .filter_map(|&t| names.get(&(block.entity_dim, t.abs())))
                        .map(|n| n.to_lowercase())
                        .collect()
                })
                .unwrap_or_default();
            let group_names = if block.entity_dim == 2 {
                group_names
            } else {
                Vec::new()
            };
            for element in &block.elements {
                raw.add_element(
                    element_type,
                    element.element_tag,
                    &element.nodes,
                    &group_names,
                );
            }
        }
    }
    Ok(raw)
}

/// A short mshio error message: its context chain and the position, not its hex dump of the rest
/// of the file.
fn mshio_message(bytes: &[u8], error: &mshio::MshParserError<&[u8]>) -> String {
    let full = error.to_string();
    let text: String = full
        .split("Hex dump")
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let position = error
        .backtrace
        .first()
        .map(|(rest, _)| bytes.len().saturating_sub(rest.len()));
    match position {
        Some(offset) => {
            let line = bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
            format!("{text} (at byte {offset}, line {line} if ASCII)")
        }
        None => text,
    }
}

/// Node tags of `$Nodes` (MSH 4.1) in file order, read directly from the file.
fn node_tags_msh41(bytes: &[u8], binary: bool) -> Result<Vec<u64>, String> {
    let section = ascii_section(bytes, "Nodes").ok_or("the file has no $Nodes section")?;
    if !binary {
        let text = std::str::from_utf8(section).map_err(|_| "$Nodes is not ASCII text")?;
        let mut tokens = text.split_ascii_whitespace();
        // Integers are parsed; coordinates (what = None) only skipped.
        let mut next_token = |what: Option<&str>| -> Result<u64, String> {
            let token = tokens.next();
            match what {
                None => token
                    .map(|_| 0)
                    .ok_or_else(|| "$Nodes: missing coordinates".to_string()),
                Some(what) => token
                    .and_then(|t| t.parse::<u64>().ok())
                    .ok_or_else(|| format!("$Nodes: expected {what}")),
            }
        };
        let n_blocks = next_token(Some("the number of entity blocks"))?;
        let n_nodes = next_token(Some("the number of nodes"))?;
        next_token(Some("the minimum node tag"))?;
        next_token(Some("the maximum node tag"))?;
        let mut tags = Vec::with_capacity(n_nodes.min(1 << 26) as usize);
        for _ in 0..n_blocks {
            next_token(Some("an entity dimension"))?;
            next_token(Some("an entity tag"))?;
            let parametric = next_token(Some("the parametric flag"))?;
            let n = next_token(Some("the number of nodes in a block"))?;
            if parametric != 0 {
                return Err("parametric node coordinates are not supported".into());
            }
            for _ in 0..n {
                tags.push(next_token(Some("a node tag"))?);
            }
            for _ in 0..3 * n {
                next_token(None)?;
            }
        }
        return Ok(tags);
    }
    // Binary: size_t = 8 bytes, int = 4 bytes, double = 8 bytes, in the file's byte order.
    let little = binary_is_little_endian(bytes)?;
    let mut at = section
        .iter()
        .position(|&b| b == b'\n')
        .map(|p| p + 1)
        .unwrap_or(0);
    let mut take = |n: usize| -> Result<&[u8], String> {
        let chunk = section
            .get(at..at + n)
            .ok_or("$Nodes: binary data ends early")?;
        at += n;
        Ok(chunk)
    };
    let read_u64 = |b: &[u8]| {
        let a: [u8; 8] = b.try_into().unwrap_or([0; 8]);
        if little {
            u64::from_le_bytes(a)
        } else {
            u64::from_be_bytes(a)
        }
    };
    let read_i32 = |b: &[u8]| {
        let a: [u8; 4] = b.try_into().unwrap_or([0; 4]);
        if little {
            i32::from_le_bytes(a)
        } else {
            i32::from_be_bytes(a)
        }
    };
    let n_blocks = read_u64(take(8)?);
    let n_nodes = read_u64(take(8)?);
    take(16)?;
    let mut tags = Vec::with_capacity(n_nodes.min(1 << 26) as usize);
    for _ in 0..n_blocks {
        take(8)?;
        let parametric = read_i32(take(4)?);
        let n = read_u64(take(8)?) as usize;
        if parametric != 0 {
            return Err("parametric node coordinates are not supported".into());
        }
        let tag_bytes = take(n.checked_mul(8).ok_or("$Nodes: block too large")?)?;
        tags.extend(tag_bytes.chunks_exact(8).map(read_u64));
        take(n.checked_mul(24).ok_or("$Nodes: block too large")?)?;
    }
    Ok(tags)
}

/// Byte order of a binary MSH file, from the integer 1 written right after the `$MeshFormat` line.
fn binary_is_little_endian(bytes: &[u8]) -> Result<bool, String> {
    let start = find_line(bytes, b"$MeshFormat", 0).ok_or("no $MeshFormat")?;
    let after_tag = start + b"$MeshFormat".len();
    let line_end = after_tag
        + 1
        + bytes[after_tag + 1..]
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("$MeshFormat line not terminated")?;
    let one: [u8; 4] = bytes
        .get(line_end + 1..line_end + 5)
        .and_then(|b| b.try_into().ok())
        .ok_or("binary $MeshFormat: missing the byte-order integer")?;
    match (i32::from_le_bytes(one), i32::from_be_bytes(one)) {
        (1, _) => Ok(true),
        (_, 1) => Ok(false),
        _ => Err("binary $MeshFormat: cannot tell the byte order".into()),
    }
}
