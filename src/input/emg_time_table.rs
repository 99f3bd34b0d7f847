//! Time-indexed EMG tables of a measured motion, for validating a model's muscle activity against
//! EMG (Pearson r and lagged r_max, `signal::agreement`); not an input to force sharing.
//!
//! Format: as the angle-indexed tables of [`super::emg_table`] (comma-separated, header first,
//! `#` comment lines, whitespace ignored; one column per muscle unit of the model, at most once),
//! but the first column is `time_s` (seconds, strictly increasing, at least two rows) and
//! activations, as fractions of MVC, may reach [`MAX_ACTIVATION`] (a submaximal MVC trial is often
//! exceeded in a dynamic task). Every error names the file, and where it applies the line and the
//! column. Reading and checking are the angle-indexed reader's (`read_emg_columns`).
//!
//! ```text
//! # Seth et al. 2019, CC BY 4.0
//! time_s, deltoid_anterior, deltoid_middle
//! 0.00, 0.02, 0.03
//! 0.01, 0.03, 0.03
//! ```
//!
//! [`EmgTimeSeries::resample`] interpolates linearly to the motion's frame times and refuses a time
//! outside the table.

use super::emg_table::{open_table, read_emg_columns, EmgColumns, EmgTableError, TableIndex};
use std::path::Path;

/// Largest activation accepted (fraction of MVC).
pub const MAX_ACTIVATION: f64 = 1.5;

/// Measured activations of some muscle units over time.
#[derive(Debug, Clone, PartialEq)]
pub struct EmgTimeSeries {
    /// The file (or source name) the table came from, for errors.
    pub source: String,
    /// Sample times, s, strictly increasing.
    pub times_s: Vec<f64>,
    /// Per muscle unit, in column order: its name and one activation per time.
    pub muscles: Vec<(String, Vec<f64>)>,
}

impl EmgTimeSeries {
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
        let EmgColumns { file, index, muscles } =
            read_emg_columns(reader, source, valid_unit_names, TableIndex::TimeS, MAX_ACTIVATION)?;
        Ok(EmgTimeSeries { source: file, times_s: index, muscles })
    }

    /// The activations of one unit, None if it has no EMG.
    pub fn muscle(&self, name: &str) -> Option<&[f64]> {
        self.muscles.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    /// The table at other times (any order), each muscle linearly interpolated between the two
    /// rows around each time: a(t) = aᵢ + (aᵢ₊₁ − aᵢ)(t − tᵢ)/(tᵢ₊₁ − tᵢ). A time outside the
    /// table's span (beyond a relative 10⁻⁹ for rounding at the ends) or not finite is an error
    /// naming the file and the time.
    pub fn resample(&self, times_s: &[f64]) -> Result<EmgTimeSeries, EmgTableError> {
        let (first, last) = (self.times_s[0], self.times_s[self.times_s.len() - 1]);
        let tol = 1e-9 * (1.0 + first.abs().max(last.abs()));
        // For each requested time: the interval i (rows i, i + 1) and the weight of row i + 1.
        let mut stencil = Vec::with_capacity(times_s.len());
        for &t in times_s {
            if !(t.is_finite() && t >= first - tol && t <= last + tol) {
                return Err(EmgTableError::TimeNotCovered {
                    file: self.source.clone(),
                    time_s: t,
                    table_from_s: first,
                    table_to_s: last,
                });
            }
            let t = t.clamp(first, last);
            let i = (self.times_s.partition_point(|&ti| ti <= t).max(1) - 1).min(self.times_s.len() - 2);
            let w = (t - self.times_s[i]) / (self.times_s[i + 1] - self.times_s[i]);
            stencil.push((i, w));
        }
        let muscles = self
            .muscles
            .iter()
            .map(|(name, a)| (name.clone(), stencil.iter().map(|&(i, w)| a[i] + (a[i + 1] - a[i]) * w).collect()))
            .collect();
        Ok(EmgTimeSeries { source: self.source.clone(), times_s: times_s.to_vec(), muscles })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNITS: [&str; 3] = ["deltoid_anterior", "deltoid_middle", "supraspinatus"];

    fn read(text: &str) -> Result<EmgTimeSeries, EmgTableError> {
        EmgTimeSeries::from_reader(text.as_bytes(), "emg_time.csv", &UNITS)
    }

    #[test]
    fn a_valid_table_reads_its_columns() {
        let t = read("# source\ntime_s, deltoid_middle, supraspinatus\n0.0, 0.1, 0.2\n0.5, 1.3, 0.4\n1.0, 0.5, 0.0\n")
            .unwrap();
        assert_eq!(t.times_s, vec![0.0, 0.5, 1.0]);
        assert_eq!(t.muscles[0], ("deltoid_middle".to_string(), vec![0.1, 1.3, 0.5]));
        assert_eq!(t.muscle("supraspinatus"), Some(&[0.2, 0.4, 0.0][..]));
        assert_eq!(t.muscle("deltoid_anterior"), None);
        assert_eq!(t.source, "emg_time.csv");
    }

    #[test]
    fn resampling_interpolates_linearly() {
        // Linear data a = 0.2 + 0.4 t on uneven rows: the interpolant reproduces it at any time
        // inside (exact to rounding, 10⁻¹⁵), including the end rows themselves.
        let t = read("time_s,deltoid_middle\n0.0,0.2\n0.3,0.32\n1.0,0.6\n2.0,1.0\n").unwrap();
        let at = [0.0, 0.15, 0.3, 0.65, 1.7, 2.0, 1.0];
        let r = t.resample(&at).unwrap();
        assert_eq!(r.times_s, at.to_vec());
        for (time, a) in at.iter().zip(&r.muscles[0].1) {
            assert!((a - (0.2 + 0.4 * time)).abs() < 1e-15, "t = {time}: {a}");
        }
        // A kink: halfway between rows (0, 0) and (1, 1) then (2, 0).
        let t = read("time_s,supraspinatus\n0,0\n1,1\n2,0\n").unwrap();
        let r = t.resample(&[0.5, 1.0, 1.25]).unwrap();
        assert_eq!(r.muscles[0].1, vec![0.5, 1.0, 0.75]);
    }

    #[test]
    fn a_time_outside_the_table_names_file_and_time() {
        let t = read("time_s,deltoid_middle\n0.1,0.2\n2.0,0.3\n").unwrap();
        let e = t.resample(&[0.1, 1.0, 2.05]).unwrap_err();
        assert_eq!(e, EmgTableError::TimeNotCovered { file: "emg_time.csv".into(), time_s: 2.05, table_from_s: 0.1, table_to_s: 2.0 });
        assert!(e.to_string().contains("emg_time.csv: time 2.05 s is not covered") && e.to_string().contains("0.1 s – 2 s"), "{e}");
        assert!(t.resample(&[0.0]).is_err());
        assert!(t.resample(&[f64::NAN]).is_err());
    }

    #[test]
    fn bad_tables_name_file_line_and_column() {
        let e = read("elevation_deg,deltoid_middle\n0,0.1\n1,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::FirstColumnNotIndex { index: TableIndex::TimeS, .. }), "{e}");
        assert!(e.to_string().contains("emg_time.csv:1, column 1 (`elevation_deg`): the first column must be `time_s`"), "{e}");

        let e = read("time_s,deltoid_middle\n0,0.1\n0.5,0.2\n0.5,0.3\n").unwrap_err();
        assert!(matches!(e, EmgTableError::IndexNotIncreasing { .. }), "{e}");
        assert!(
            e.to_string() == "emg_time.csv:4, column 1 (`time_s`): time 0.5 s does not increase strictly (previous row 0.5 s)",
            "{e}"
        );

        let e = read("time_s,deltoid_middle\n0,0.1\n0.5,NaN\n").unwrap_err();
        assert!(matches!(e, EmgTableError::NonNumeric { .. }), "{e}");
        assert!(e.to_string().contains("emg_time.csv:3, column 2 (`deltoid_middle`)") && e.to_string().contains("NaN"), "{e}");

        let e = read("time_s,deltoid_middle\n0,0.1\n0.5,1.6\n").unwrap_err();
        assert!(matches!(e, EmgTableError::OutOfRange { value, max, .. } if value == 1.6 && max == 1.5), "{e}");
        assert!(e.to_string().contains("outside [0, 1.5]"), "{e}");
        // 1.5 itself is accepted; below zero is not.
        assert!(read("time_s,deltoid_middle\n0,1.5\n0.5,0.2\n").is_ok());
        assert!(read("time_s,deltoid_middle\n0,-0.01\n0.5,0.2\n").is_err());

        let e = read("time_s,teres_major\n0,0.1\n0.5,0.2\n").unwrap_err();
        assert!(matches!(e, EmgTableError::UnknownMuscle { .. }), "{e}");
        let e = read("time_s,deltoid_middle\n0,0.1\n").unwrap_err();
        assert!(matches!(e, EmgTableError::TooFewRows { rows: 1, .. }), "{e}");
    }

    #[test]
    fn read_path_names_a_missing_file() {
        let e = EmgTimeSeries::read_path("/nonexistent/emg_time.csv", &UNITS).unwrap_err();
        assert!(matches!(e, EmgTableError::Io { .. }) && e.to_string().contains("/nonexistent/emg_time.csv"), "{e}");
    }
}
