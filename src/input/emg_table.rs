//! EMG tables: measured activations of some muscle units at a few elevation angles, read from CSV and
//! turned into one natural cubic spline per unit (`sharing::spline`).
//!
//! Format (comma-separated, first line the header, whitespace around fields ignored, lines starting
//! with `#` are comments, e.g. for the source and licence of the data):
//!
//! ```text
//! # Seth et al. 2019, CC BY 4.0
//! elevation_deg, deltoid_anterior, deltoid_middle
//! 0,   0.02, 0.03
//! 30,  0.10, 0.21
//! 60,  0.18, 0.35
//! ```
//!
//! The first column is `elevation_deg` (humerothoracic elevation, degrees, strictly increasing, at least
//! two rows); every other column is named after a muscle unit of the model (exact, case-sensitive match
//! against the names the caller passes) and holds activations as fractions of MVC in [0, 1]. A unit may
//! appear at most once; units absent from the table have no EMG. Every error names the file, and where it
//! applies the line (1-based, as an editor shows it) and the column (1-based, with its header).
//!
//! Between the rows the activation is the natural cubic spline clamped to [0, 1]. Outside the rows the
//! spline is held at its end value, so callers check the sweep with [`EmgTable::check_covers`] first.
//!
//! The reading and checking of the columns ([`read_emg_columns`]) is shared with the time-indexed
//! tables of measured motions (`emg_time_table`), whose first column is `time_s`.

use crate::sharing::spline::ActivationSpline;
use std::fmt;
use std::path::Path;

/// Where in a table file something went wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct TableLocation {
    pub file: String,
    pub line: u64,
    /// 1-based column number and its header, when the error is about one column.
    pub column: Option<(usize, String)>,
}

impl fmt::Display for TableLocation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.file, self.line)?;
        if let Some((c, name)) = &self.column {
            write!(f, ", column {c} (`{name}`)")?;
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmgTableError {
    #[error("{file}: cannot read the EMG table: {message}")]
    Io { file: String, message: String },
    #[error("{at}: malformed CSV: {message}")]
    Csv { at: TableLocation, message: String },
    #[error("{at}: the first column must be `{}`", index.header())]
    FirstColumnNotIndex { at: TableLocation, index: TableIndex },
    #[error("{at}: the table has no muscle columns")]
    NoMuscleColumns { at: TableLocation },
    #[error("{at}: `{name}` is not a muscle unit of the model (units: {valid})")]
    UnknownMuscle { at: TableLocation, name: String, valid: String },
    #[error("{at}: muscle unit `{name}` appears twice")]
    DuplicateMuscle { at: TableLocation, name: String },
    #[error("{at}: `{value}` is not a number")]
    NonNumeric { at: TableLocation, value: String },
    #[error("{at}: activation {value} is outside [0, {max}] (fractions of MVC)")]
    OutOfRange { at: TableLocation, value: f64, max: f64 },
    #[error("{at}: {} {value}{unit} does not increase strictly (previous row {previous}{unit})", index.quantity(), unit = index.unit())]
    IndexNotIncreasing { at: TableLocation, index: TableIndex, previous: f64, value: f64 },
    #[error("{file}: the table has {rows} data row(s); interpolation needs at least 2")]
    TooFewRows { file: String, rows: usize },
    #[error(
        "{file}: the sweep {from_deg}°–{to_deg}° is not covered by the EMG table, which spans \
         {table_from_deg}°–{table_to_deg}°"
    )]
    NotCovered { file: String, from_deg: f64, to_deg: f64, table_from_deg: f64, table_to_deg: f64 },
    #[error("{file}: time {time_s} s is not covered by the EMG table, which spans {table_from_s} s – {table_to_s} s")]
    TimeNotCovered { file: String, time_s: f64, table_from_s: f64, table_to_s: f64 },
}

/// The first column of an EMG table: what the rows are indexed by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableIndex {
    /// Humerothoracic elevation, degrees (`EmgTable`).
    ElevationDeg,
    /// Time, seconds (`emg_time_table::EmgTimeSeries`).
    TimeS,
}

impl TableIndex {
    /// The header the first column must have.
    pub fn header(self) -> &'static str {
        match self {
            TableIndex::ElevationDeg => "elevation_deg",
            TableIndex::TimeS => "time_s",
        }
    }
    fn quantity(self) -> &'static str {
        match self {
            TableIndex::ElevationDeg => "elevation",
            TableIndex::TimeS => "time",
        }
    }
    fn unit(self) -> &'static str {
        match self {
            TableIndex::ElevationDeg => "°",
            TableIndex::TimeS => " s",
        }
    }
}

/// The checked columns of an EMG table, before interpolation.
#[derive(Debug, Clone)]
pub(crate) struct EmgColumns {
    pub file: String,
    /// The first column (strictly increasing, finite, at least 2 rows).
    pub index: Vec<f64>,
    /// Muscle columns in file order: name and activations (finite, in [0, max]).
    pub muscles: Vec<(String, Vec<f64>)>,
}

/// Opens `path` for [`read_emg_columns`], the error naming the file.
pub(crate) fn open_table(path: &Path) -> Result<(std::fs::File, String), EmgTableError> {
    let file = path.display().to_string();
    let reader = std::fs::File::open(path).map_err(|e| EmgTableError::Io { file: file.clone(), message: e.to_string() })?;
    Ok((reader, file))
}

/// Reads the CSV of an EMG table (format in the module notes): the first column is `index`,
/// strictly increasing; every other column a muscle unit of `valid_unit_names`, at most once, with
/// activations in [0, `max_activation`]; at least 2 rows. Every error names the file, line and column.
pub(crate) fn read_emg_columns<R: std::io::Read, S: AsRef<str>>(
    reader: R,
    source: &str,
    valid_unit_names: &[S],
    index: TableIndex,
    max_activation: f64,
) -> Result<EmgColumns, EmgTableError> {
    let file = source.to_string();
    let at = |line: u64, column: Option<(usize, &str)>| TableLocation {
        file: file.clone(),
        line,
        column: column.map(|(c, n)| (c, n.to_string())),
    };
    let csv_error = |e: csv::Error| {
        let line = e.position().map(|p| p.line()).unwrap_or(0);
        match e.kind() {
            csv::ErrorKind::Io(io) => EmgTableError::Io { file: file.clone(), message: io.to_string() },
            _ => EmgTableError::Csv { at: at(line, None), message: e.to_string() },
        }
    };
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(reader);
    let headers = rdr.headers().map_err(csv_error)?.clone();
    let header_line = headers.position().map(|p| p.line()).unwrap_or(1);
    let names: Vec<String> = headers.iter().map(str::to_string).collect();
    if names.first().map(String::as_str) != Some(index.header()) {
        let first = names.first().map(String::as_str).unwrap_or("");
        return Err(EmgTableError::FirstColumnNotIndex { at: at(header_line, Some((1, first))), index });
    }
    if names.len() < 2 {
        return Err(EmgTableError::NoMuscleColumns { at: at(header_line, None) });
    }
    for (c, name) in names.iter().enumerate().skip(1) {
        if !valid_unit_names.iter().any(|v| v.as_ref() == name) {
            let valid = valid_unit_names.iter().map(|v| v.as_ref()).collect::<Vec<_>>().join(", ");
            return Err(EmgTableError::UnknownMuscle {
                at: at(header_line, Some((c + 1, name))),
                name: name.clone(),
                valid,
            });
        }
        if names[1..c].contains(name) {
            return Err(EmgTableError::DuplicateMuscle { at: at(header_line, Some((c + 1, name))), name: name.clone() });
        }
    }

    let mut index_values: Vec<f64> = Vec::new();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len() - 1];
    for record in rdr.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        for (c, field) in record.iter().enumerate() {
            let loc = || at(line, Some((c + 1, &names[c])));
            let value: f64 = match field.parse::<f64>() {
                Ok(v) if v.is_finite() => v,
                _ => {
                    let shown = if field.is_empty() { "(empty)".to_string() } else { field.to_string() };
                    return Err(EmgTableError::NonNumeric { at: loc(), value: shown });
                }
            };
            if c == 0 {
                if let Some(&previous) = index_values.last() {
                    if value <= previous {
                        return Err(EmgTableError::IndexNotIncreasing { at: loc(), index, previous, value });
                    }
                }
                index_values.push(value);
            } else {
                if !(0.0..=max_activation).contains(&value) {
                    return Err(EmgTableError::OutOfRange { at: loc(), value, max: max_activation });
                }
                columns[c - 1].push(value);
            }
        }
    }
    if index_values.len() < 2 {
        return Err(EmgTableError::TooFewRows { file, rows: index_values.len() });
    }
    let muscles = names.into_iter().skip(1).zip(columns).collect();
    Ok(EmgColumns { file, index: index_values, muscles })
}

/// Activation splines of the muscle units that have EMG.
#[derive(Debug, Clone)]
pub struct EmgTable {
    source: String,
    elevation_deg: Vec<f64>,
    curves: Vec<(String, ActivationSpline)>,
}

impl EmgTable {
    /// Reads a table file; `valid_unit_names` are the muscle units of the model.
    pub fn read_path<S: AsRef<str>>(path: impl AsRef<Path>, valid_unit_names: &[S]) -> Result<Self, EmgTableError> {
        let (reader, file) = open_table(path.as_ref())?;
        Self::from_reader(reader, &file, valid_unit_names)
    }

    /// Reads a table from any reader; `source` names it in errors.
    pub fn from_reader<R: std::io::Read, S: AsRef<str>>(
        reader: R,
        source: &str,
        valid_unit_names: &[S],
    ) -> Result<Self, EmgTableError> {
        let columns = read_emg_columns(reader, source, valid_unit_names, TableIndex::ElevationDeg, 1.0)?;
        let EmgColumns { file, index: elevation_deg, muscles } = columns;
        let curves = muscles
            .into_iter()
            .map(|(name, values)| {
                let spline = ActivationSpline::new(elevation_deg.clone(), values)
                    .expect("rows were checked: ≥ 2, increasing, finite");
                (name, spline)
            })
            .collect();
        Ok(EmgTable { source: file, elevation_deg, curves })
    }

    /// The file (or source name) the table came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Muscle units with EMG, in column order.
    pub fn unit_names(&self) -> impl Iterator<Item = &str> {
        self.curves.iter().map(|(n, _)| n.as_str())
    }

    /// First and last tabulated elevation (degrees).
    pub fn elevation_range_deg(&self) -> (f64, f64) {
        (self.elevation_deg[0], *self.elevation_deg.last().unwrap())
    }

    /// Interpolated activation of one unit at an elevation (clamped to [0, 1]); None if the unit has no EMG.
    pub fn activation(&self, unit_name: &str, elevation_deg: f64) -> Option<f64> {
        self.curves.iter().find(|(n, _)| n == unit_name).map(|(_, s)| s.activation_at(elevation_deg))
    }

    /// Targets for `sharing::EmgProblem::target_activation`, in the order of `unit_names`.
    pub fn targets<S: AsRef<str>>(&self, unit_names: &[S], elevation_deg: f64) -> Vec<Option<f64>> {
        unit_names.iter().map(|n| self.activation(n.as_ref(), elevation_deg)).collect()
    }

    /// Error unless the table spans the whole sweep between `from_deg` and `to_deg` (either order).
    pub fn check_covers(&self, from_deg: f64, to_deg: f64) -> Result<(), EmgTableError> {
        let (lo, hi) = (from_deg.min(to_deg), from_deg.max(to_deg));
        let (first, last) = self.elevation_range_deg();
        let tol = 1e-9 * (1.0 + first.abs().max(last.abs()));
        if lo >= first - tol && hi <= last + tol {
            Ok(())
        } else {
            Err(EmgTableError::NotCovered {
                file: self.source.clone(),
                from_deg,
                to_deg,
                table_from_deg: first,
                table_to_deg: last,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNITS: [&str; 4] = ["deltoid_anterior", "deltoid_middle", "deltoid_posterior", "supraspinatus"];

    fn read(text: &str) -> Result<EmgTable, EmgTableError> {
        EmgTable::from_reader(text.as_bytes(), "emg.csv", &UNITS)
    }

    #[test]
    fn a_valid_table_gives_one_spline_per_column() {
        let t = read(
            "# source: test\nelevation_deg, deltoid_anterior, supraspinatus\n0, 0.1, 0.2\n30, 0.3, 0.25\n60, 0.5, 0.4\n",
        )
        .unwrap();
        assert_eq!(t.unit_names().collect::<Vec<_>>(), ["deltoid_anterior", "supraspinatus"]);
        assert_eq!(t.elevation_range_deg(), (0.0, 60.0));
        assert!((t.activation("deltoid_anterior", 30.0).unwrap() - 0.3).abs() < 1e-15);
        assert_eq!(t.activation("deltoid_middle", 30.0), None);
        let targets = t.targets(&UNITS, 60.0);
        assert_eq!(targets, vec![Some(0.5), None, None, Some(0.4)]);
    }

    #[test]
    fn non_numeric_value_names_file_line_and_column() {
        let e = read("elevation_deg,deltoid_middle\n0,0.1\n30,abc\n").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, EmgTableError::NonNumeric { .. }), "{msg}");
        assert!(msg.contains("emg.csv:3") && msg.contains("column 2") && msg.contains("deltoid_middle"), "{msg}");
        assert!(msg.contains("abc"), "{msg}");
    }

    #[test]
    fn empty_value_is_reported_as_non_numeric() {
        let e = read("elevation_deg,deltoid_middle\n0,\n30,0.2\n").unwrap_err();
        assert!(e.to_string().contains("emg.csv:2, column 2") && e.to_string().contains("(empty)"), "{e}");
    }

    #[test]
    fn line_numbers_count_comment_lines() {
        let e = read("# a comment\n# another\nelevation_deg,deltoid_middle\n0,0.1\n30,x\n").unwrap_err();
        assert!(e.to_string().contains("emg.csv:5, column 2"), "{e}");
    }

    #[test]
    fn activation_outside_unit_interval_is_rejected() {
        let e = read("elevation_deg,deltoid_middle,supraspinatus\n0,0.1,0.2\n30,0.2,1.5\n").unwrap_err();
        assert!(matches!(e, EmgTableError::OutOfRange { value, .. } if value == 1.5));
        assert!(e.to_string().contains("emg.csv:3, column 3 (`supraspinatus`)"), "{e}");
        let e = read("elevation_deg,deltoid_middle\n0,-0.1\n30,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::OutOfRange { .. }));
    }

    #[test]
    fn angles_must_increase_strictly() {
        let e = read("elevation_deg,deltoid_middle\n0,0.1\n30,0.2\n30,0.3\n").unwrap_err();
        assert!(matches!(e, EmgTableError::IndexNotIncreasing { .. }));
        assert!(e.to_string().contains("emg.csv:4, column 1 (`elevation_deg`)"), "{e}");
        let e = read("elevation_deg,deltoid_middle\n30,0.1\n0,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::IndexNotIncreasing { .. }));
    }

    #[test]
    fn fewer_than_two_rows_is_rejected() {
        let e = read("elevation_deg,deltoid_middle\n0,0.1\n").unwrap_err();
        assert_eq!(e, EmgTableError::TooFewRows { file: "emg.csv".into(), rows: 1 });
        assert!(e.to_string().starts_with("emg.csv:"));
        assert!(matches!(read("elevation_deg,deltoid_middle\n").unwrap_err(), EmgTableError::TooFewRows { rows: 0, .. }));
    }

    #[test]
    fn column_naming_no_muscle_unit_is_rejected_with_the_valid_names() {
        let e = read("elevation_deg,deltoid_middle,teres_major\n0,0.1,0.2\n30,0.2,0.3\n").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, EmgTableError::UnknownMuscle { ref name, .. } if name == "teres_major"));
        assert!(msg.contains("emg.csv:1, column 3 (`teres_major`)") && msg.contains("supraspinatus"), "{msg}");
    }

    #[test]
    fn duplicate_column_and_wrong_first_column_are_rejected() {
        let e = read("elevation_deg,deltoid_middle,deltoid_middle\n0,0.1,0.1\n30,0.2,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::DuplicateMuscle { .. }), "{e}");
        let e = read("angle,deltoid_middle\n0,0.1\n30,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::FirstColumnNotIndex { .. }), "{e}");
        assert!(e.to_string().contains("emg.csv:1, column 1 (`angle`)"), "{e}");
        let e = read("elevation_deg\n0\n30\n").unwrap_err();
        assert!(matches!(e, EmgTableError::NoMuscleColumns { .. }), "{e}");
    }

    #[test]
    fn ragged_row_is_a_csv_error_with_its_line() {
        let e = read("elevation_deg,deltoid_middle\n0,0.1\n30,0.2,0.3\n").unwrap_err();
        assert!(matches!(e, EmgTableError::Csv { ref at, .. } if at.line == 3), "{e}");
    }

    #[test]
    fn check_covers_refuses_a_sweep_beyond_the_table() {
        let t = read("elevation_deg,deltoid_middle\n10,0.1\n90,0.2\n150,0.3\n").unwrap();
        assert!(t.check_covers(10.0, 150.0).is_ok());
        assert!(t.check_covers(150.0, 30.0).is_ok());
        let e = t.check_covers(0.0, 150.0).unwrap_err();
        assert!(matches!(e, EmgTableError::NotCovered { .. }));
        assert!(e.to_string().contains("emg.csv") && e.to_string().contains("10°–150°"), "{e}");
        assert!(t.check_covers(10.0, 151.0).is_err());
    }

    #[test]
    fn missing_file_names_the_file() {
        let e = EmgTable::read_path("/nonexistent/emg_table.csv", &UNITS).unwrap_err();
        assert!(matches!(e, EmgTableError::Io { .. }));
        assert!(e.to_string().contains("/nonexistent/emg_table.csv"));
    }

    #[test]
    fn read_path_reads_a_file() {
        let dir = std::env::temp_dir().join(format!("glenosim_emg_table_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("emg.csv");
        std::fs::write(&path, "elevation_deg,supraspinatus\n0,0.1\n30,0.3\n").unwrap();
        let t = EmgTable::read_path(&path, &UNITS).unwrap();
        assert!(t.source().ends_with("emg.csv"));
        assert!((t.activation("supraspinatus", 15.0).unwrap() - 0.2).abs() < 1e-15);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
