//! OpenSim storage files (`.mot`, `.sto`): a header ending in `endheader`, a line of column
//! labels starting with `time`, then one row of numbers per time, separated by tabs or spaces.
//!
//! The header must say `inDegrees=yes` or `inDegrees=no` (OpenSim writes it; without it the
//! angle unit would be a guess). When it gives `nRows`/`nColumns` (the version-1 header), they
//! must match the table: a cut-off file is an error, not a shorter motion. Labels may be
//! coordinate names (`shoulder_elv`) or state paths (`/jointset/GlenoHumeral/shoulder_elv/value`),
//! read as the name. Times must be finite and strictly increasing and every value finite.
//!
//! [`CoordinateTable::for_model`] then checks the columns against a model: every coordinate
//! the model has is present once, no column names anything else, and every value lies in its
//! coordinate's range (OpenSim's `range`, inclusive, with 10⁻⁶ rad or m of slack because the
//! file writes π as 3.14159265). Rotational values are converted to radians when
//! `inDegrees=yes`. Every error names the file, and where it applies the column and the row
//! (1-based data row, with its 1-based line in the file).

use std::path::Path;

use super::osim::{CoordinateMotion, OsimModel};
use super::MotionError;

/// Slack on the coordinate ranges, rad or m (the model writes π rounded to 3.14159265).
pub const RANGE_SLACK: f64 = 1e-6;

/// A storage table as read, values in the file's units.
#[derive(Debug, Clone, PartialEq)]
pub struct StorageTable {
    /// The file, as given (for messages).
    pub file: String,
    /// Whether rotational values are in degrees.
    pub in_degrees: bool,
    /// Column labels after `time`, as written.
    pub labels: Vec<String>,
    /// Times, s.
    pub times_s: Vec<f64>,
    /// One row per time, one value per label.
    pub rows: Vec<Vec<f64>>,
    /// 1-based line in the file of each row.
    pub lines: Vec<usize>,
}

/// The coordinate name a column label stands for: the label itself, or the coordinate part of
/// a state path `/jointset/JOINT/COORD/value`.
pub fn coordinate_name(label: &str) -> Option<&str> {
    if !label.starts_with('/') {
        return Some(label);
    }
    match label.split('/').collect::<Vec<_>>().as_slice() {
        ["", "jointset", _, coord, "value"] if !coord.is_empty() => Some(coord),
        _ => None,
    }
}

impl StorageTable {
    /// Read a storage file.
    pub fn from_file(path: &Path) -> Result<Self, MotionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| MotionError::File { file: file.clone(), message: format!("cannot read the motion: {e}") })?;
        Self::parse(&text, &file)
    }

    /// Parse storage text; `file` names it in messages.
    pub fn parse(text: &str, file: &str) -> Result<Self, MotionError> {
        let line_err = |line: usize, message: String| MotionError::Line { file: file.into(), line, message };
        let lines: Vec<&str> = text.lines().collect();
        let end = lines
            .iter()
            .position(|l| l.trim() == "endheader")
            .ok_or_else(|| MotionError::File { file: file.into(), message: "no `endheader` line: not an OpenSim storage file".into() })?;
        let mut in_degrees = None;
        let (mut n_rows, mut n_columns) = (None, None);
        for (i, l) in lines[..end].iter().enumerate() {
            let Some((key, value)) = l.split_once('=') else { continue };
            let (key, value) = (key.trim(), value.trim());
            let count = || value.parse::<usize>().map_err(|_| line_err(i + 1, format!("`{key}={value}` is not a count")));
            match key {
                "inDegrees" => {
                    in_degrees = Some(match value {
                        "yes" => true,
                        "no" => false,
                        _ => return Err(line_err(i + 1, format!("inDegrees must be `yes` or `no`, not `{value}`"))),
                    })
                }
                "nRows" => n_rows = Some(count()?),
                "nColumns" => n_columns = Some(count()?),
                _ => {}
            }
        }
        let in_degrees = in_degrees.ok_or_else(|| MotionError::File {
            file: file.into(),
            message: "the header has no `inDegrees=yes` or `inDegrees=no` line: the unit of the angles is unknown".into(),
        })?;
        let label_line = (end + 1..lines.len())
            .find(|&i| !lines[i].trim().is_empty())
            .ok_or_else(|| line_err(end + 1, "no column labels after `endheader`".into()))?;
        let all: Vec<&str> = lines[label_line].split_whitespace().collect();
        if all.first() != Some(&"time") {
            return Err(line_err(label_line + 1, format!("the first column must be `time`, not `{}`", all[0])));
        }
        let labels: Vec<String> = all[1..].iter().map(|s| s.to_string()).collect();
        if let Some(n) = n_columns {
            if n != all.len() {
                return Err(line_err(label_line + 1, format!("the header says nColumns={n}, the table has {} columns", all.len())));
            }
        }
        let (mut times_s, mut rows, mut row_lines) = (Vec::new(), Vec::new(), Vec::new());
        for (i, l) in lines.iter().enumerate().skip(label_line + 1) {
            if l.trim().is_empty() {
                continue;
            }
            let line = i + 1;
            let row = rows.len() + 1;
            let cell = |column: &str, message: String| MotionError::Cell { file: file.into(), line, row, column: column.into(), message };
            let fields: Vec<&str> = l.split_whitespace().collect();
            if fields.len() != all.len() {
                return Err(line_err(line, format!("row {row} has {} values, the labels name {}", fields.len(), all.len())));
            }
            let mut values = Vec::with_capacity(labels.len());
            for (k, f) in fields.iter().enumerate() {
                let v: f64 = f.parse().map_err(|_| cell(all[k], format!("`{f}` is not a number")))?;
                if !v.is_finite() {
                    return Err(cell(all[k], format!("`{f}` is not a finite number")));
                }
                values.push(v);
            }
            let t = values.remove(0);
            if let Some(&prev) = times_s.last() {
                if t <= prev {
                    return Err(cell("time", format!("time {t} s does not increase (previous row {prev} s)")));
                }
            }
            times_s.push(t);
            rows.push(values);
            row_lines.push(line);
        }
        if rows.is_empty() {
            return Err(MotionError::File { file: file.into(), message: "the table has no rows".into() });
        }
        if let Some(n) = n_rows {
            if n != rows.len() {
                return Err(MotionError::File { file: file.into(), message: format!("the header says nRows={n}, the table has {} rows (cut off?)", rows.len()) });
            }
        }
        Ok(Self { file: file.into(), in_degrees, labels, times_s, rows, lines: row_lines })
    }
}

/// A motion as coordinate values of one model, one row per time.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinateTable {
    /// The file the motion came from.
    pub file: String,
    /// Times, s.
    pub times_s: Vec<f64>,
    /// Per row, every coordinate of the model in model order, radians and metres.
    pub rows: Vec<Vec<f64>>,
    /// 1-based line in the file of each row.
    pub lines: Vec<usize>,
}

impl CoordinateTable {
    /// Match a storage table's columns to `model`'s coordinates, convert angles to radians and
    /// check every value against its coordinate's range.
    pub fn for_model(table: &StorageTable, model: &OsimModel) -> Result<Self, MotionError> {
        let col_err = |column: &str, message: String| MotionError::Column { file: table.file.clone(), column: column.into(), message };
        let mut column_of = vec![None; model.coordinates.len()];
        for (k, label) in table.labels.iter().enumerate() {
            let name = coordinate_name(label)
                .ok_or_else(|| col_err(label, "is neither a coordinate name nor a path /jointset/JOINT/COORDINATE/value".into()))?;
            let i = model.coordinate_index(name).ok_or_else(|| {
                col_err(label, format!("is not a coordinate of the model {} (it has: {})", model.file, names(model)))
            })?;
            if column_of[i].replace(k).is_some() {
                return Err(col_err(label, format!("coordinate `{name}` has two columns")));
            }
        }
        if let Some(i) = column_of.iter().position(Option::is_none) {
            let c = &model.coordinates[i];
            return Err(MotionError::File {
                file: table.file.clone(),
                message: format!("no column for coordinate `{}` of the model {} (joint {})", c.name, model.file, c.joint),
            });
        }
        let mut rows = Vec::with_capacity(table.rows.len());
        for (r, values) in table.rows.iter().enumerate() {
            let mut q = Vec::with_capacity(model.coordinates.len());
            for (c, k) in model.coordinates.iter().zip(&column_of) {
                let k = k.expect("checked above");
                let rotational = c.motion == CoordinateMotion::Rotational;
                let to_model = if rotational && table.in_degrees { 1f64.to_radians() } else { 1.0 };
                let v = values[k] * to_model;
                if v < c.range[0] - RANGE_SLACK || v > c.range[1] + RANGE_SLACK {
                    let (unit, s) = if rotational { ("°", 1f64.to_degrees()) } else { (" m", 1.0) };
                    let shown = if rotational && !table.in_degrees { format!("{} rad = ", values[k]) } else { String::new() };
                    return Err(MotionError::Cell {
                        file: table.file.clone(),
                        line: table.lines[r],
                        row: r + 1,
                        column: table.labels[k].clone(),
                        message: format!(
                            "{shown}{:.4}{unit} is outside the model's range of `{}`, {:.4}{unit} to {:.4}{unit} ({})",
                            v * s,
                            c.name,
                            c.range[0] * s,
                            c.range[1] * s,
                            model.file
                        ),
                    });
                }
                q.push(v);
            }
            rows.push(q);
        }
        Ok(Self { file: table.file.clone(), times_s: table.times_s.clone(), rows, lines: table.lines.clone() })
    }
}

fn names(model: &OsimModel) -> String {
    model.coordinates.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOT: &str = "Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\n\
                       time\ta\tb\n0.00\t1.0\t2.0\n0.01\t1.5\t2.5\n0.02\t2.0\t3.0\n";

    fn err(text: &str) -> String {
        StorageTable::parse(text, "m.mot").unwrap_err().to_string()
    }

    #[test]
    fn reads_header_labels_and_rows() {
        let t = StorageTable::parse(MOT, "m.mot").unwrap();
        assert!(t.in_degrees);
        assert_eq!(t.labels, ["a", "b"]);
        assert_eq!(t.times_s, [0.0, 0.01, 0.02]);
        assert_eq!(t.rows[2], [2.0, 3.0]);
        assert_eq!(t.lines, [8, 9, 10]);
    }

    #[test]
    fn state_paths_name_their_coordinate() {
        assert_eq!(coordinate_name("shoulder_elv"), Some("shoulder_elv"));
        assert_eq!(coordinate_name("/jointset/GlenoHumeral/shoulder_elv/value"), Some("shoulder_elv"));
        assert_eq!(coordinate_name("/jointset/GlenoHumeral/shoulder_elv/speed"), None);
        assert_eq!(coordinate_name("/forceset/DeltoideusScapula_M/activation"), None);
    }

    #[test]
    fn bad_tables_name_file_line_row_and_column() {
        let e = err(&MOT.replace("0.01\t1.5", "0.01\tnan"));
        assert!(e.contains("m.mot") && e.contains("row 2") && e.contains("line 9") && e.contains("`a`"), "{e}");
        let e = err(&MOT.replace("0.02\t2.0", "0.01\t2.0"));
        assert!(e.contains("row 3") && e.contains("`time`") && e.contains("does not increase"), "{e}");
        let e = err(&MOT.replace("2.5", "x"));
        assert!(e.contains("row 2") && e.contains("`b`") && e.contains("`x` is not a number"), "{e}");
        let e = err(&MOT.replace("inDegrees=yes\n", ""));
        assert!(e.contains("inDegrees"), "{e}");
        let e = err(&MOT.replace("nRows=3", "nRows=4"));
        assert!(e.contains("nRows=4") && e.contains("3 rows"), "{e}");
        let e = err(&MOT.replace("endheader", "end"));
        assert!(e.contains("endheader"), "{e}");
        let e = err(&MOT.replace("\t2.5", ""));
        assert!(e.contains("m.mot:9") && e.contains("2 values"), "{e}");
    }
}
