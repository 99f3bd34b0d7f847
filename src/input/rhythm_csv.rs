//! Scapular rhythm tables from CSV: the user's file (`kinematics.rhythm = { kind = "csv" }`)
//! and the McClure et al. 2001 table shipped in the binary, both read into a
//! `geometry::ScapularRhythm`.
//!
//! Format: a header line naming the four columns `humerothoracic_elevation_deg`,
//! `internal_rotation_deg`, `upward_rotation_deg`, `posterior_tilt_deg` (any order, other
//! columns refused), then one row per elevation, strictly increasing, at least two rows; lines
//! starting with `#` are comments. Errors give the file, line and column.

use std::path::Path;

use crate::geometry::rhythm::{OutsideRange, ScapularRhythm};
use crate::geometry::GeometryError;

/// McClure et al. 2001 table in glenosim's convention (source and conversion in the file).
pub const MCCLURE2001_CSV: &str = include_str!("../../data/scapular_rhythm_mcclure2001.csv");

const COLUMNS: [&str; 4] = [
    "humerothoracic_elevation_deg",
    "internal_rotation_deg",
    "upward_rotation_deg",
    "posterior_tilt_deg",
];

/// The McClure et al. 2001 bone-pin table (JSES 10:269), covering 10.775–147.11° of elevation.
pub fn mcclure2001(outside_range: OutsideRange) -> Result<ScapularRhythm, GeometryError> {
    read_str(MCCLURE2001_CSV, "data/scapular_rhythm_mcclure2001.csv", outside_range, "kinematics.rhythm")
}

/// Read a rhythm CSV file.
pub fn read_path(path: &Path, outside_range: OutsideRange) -> Result<ScapularRhythm, GeometryError> {
    let text = std::fs::read_to_string(path).map_err(|e| GeometryError::RhythmFile {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    read_str(&text, &path.display().to_string(), outside_range, "kinematics.rhythm")
}

/// Parse rhythm CSV text; `file` names it in errors, `key` is the scenario key.
pub fn read_str(text: &str, file: &str, outside_range: OutsideRange, key: &str) -> Result<ScapularRhythm, GeometryError> {
    let err = |line: u64, column: usize, message: String| GeometryError::RhythmCsv {
        file: file.to_string(),
        line,
        column,
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .has_headers(true)
        .from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(|e| err(e.position().map_or(1, |p| p.line()), 1, e.to_string()))?.clone();
    let header_line = text
        .lines()
        .position(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map_or(1, |i| i as u64 + 1);
    let mut index = [usize::MAX; 4];
    for (j, h) in headers.iter().enumerate() {
        match COLUMNS.iter().position(|c| *c == h) {
            Some(k) if index[k] == usize::MAX => index[k] = j,
            Some(_) => return Err(err(header_line, j + 1, format!("column '{h}' appears twice"))),
            None => {
                return Err(err(header_line, j + 1, format!("unknown column '{h}'; expected {}", COLUMNS.join(", "))))
            }
        }
    }
    if let Some(k) = index.iter().position(|&i| i == usize::MAX) {
        return Err(err(header_line, 1, format!("missing column '{}'", COLUMNS[k])));
    }
    let mut cols: [Vec<f64>; 4] = Default::default();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| err(e.position().map_or(0, |p| p.line()), 1, e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        for k in 0..4 {
            let j = index[k];
            let field = rec.get(j).ok_or_else(|| err(line, j + 1, format!("missing value for '{}'", COLUMNS[k])))?;
            let v: f64 = field
                .parse()
                .map_err(|_| err(line, j + 1, format!("'{field}' is not a number ({})", COLUMNS[k])))?;
            if !v.is_finite() {
                return Err(err(line, j + 1, format!("'{field}' is not finite")));
            }
            if k == 0 {
                if let Some(&prev) = cols[0].last() {
                    if v <= prev {
                        return Err(err(line, j + 1, format!("elevation {v} does not increase (previous row {prev})")));
                    }
                }
            }
            cols[k].push(v);
        }
    }
    if cols[0].len() < 2 {
        return Err(err(header_line, 1, "a rhythm table needs at least two rows".into()));
    }
    let [elevation, internal, upward, tilt] = cols;
    ScapularRhythm::table(file, key, elevation, [&internal, &upward, &tilt], outside_range)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::{mobl_rest_scapula_orientation, REST_UPWARD_ROTATION_DEG};
    use crate::geometry::rhythm::rest_angles;
    use crate::geometry::{arm_pose, sweep_angles_deg};
    use nalgebra::Vector3;

    #[test]
    fn mcclure_passes_through_its_rows_and_rest_is_its_extrapolation() {
        let r = mcclure2001(OutsideRange::Linear).unwrap();
        let (a, ex) = r.angles(90.0).unwrap();
        assert!(!ex);
        assert!((a.internal_rotation_deg - 34.037).abs() < 1e-12);
        assert!((a.upward_rotation_deg - 36.575).abs() < 1e-12);
        assert!((a.posterior_tilt_deg - 10.3).abs() < 1e-12);
        let (a, ex) = r.angles(0.0).unwrap();
        assert!(ex);
        let rest = rest_angles();
        assert!((a.internal_rotation_deg - rest.internal_rotation_deg).abs() < 1e-12);
        assert!((a.upward_rotation_deg - rest.upward_rotation_deg).abs() < 1e-12);
        assert!((a.posterior_tilt_deg - rest.posterior_tilt_deg).abs() < 1e-12);
    }

    #[test]
    fn outside_range_errors_unless_allowed() {
        let r = mcclure2001(OutsideRange::Error).unwrap();
        let e = r.angles(150.0).unwrap_err().to_string();
        assert!(e.contains("150") && e.contains("147.11") && e.contains("outside_range"), "{e}");
        assert!(r.angles(100.0).is_ok());
        let h = mcclure2001(OutsideRange::Hold).unwrap();
        assert_eq!(h.angles(150.0).unwrap().0, h.angles(147.11).unwrap().0);
    }

    #[test]
    fn interpolant_is_continuous_with_continuous_slope() {
        let r = mcclure2001(OutsideRange::Linear).unwrap();
        let f = |t: f64| r.angles(t).unwrap().0.upward_rotation_deg;
        for &knot in &[10.775, 25.0, 30.0, 90.0, 135.0, 147.11] {
            let e = 1e-6;
            let left = (f(knot) - f(knot - e)) / e;
            let right = (f(knot + e) - f(knot)) / e;
            assert!((left - right).abs() < 1e-4, "slope jump at {knot}: {left} {right}");
            assert!((f(knot - 1e-9) - f(knot + 1e-9)).abs() < 1e-6);
        }
    }

    #[test]
    fn ratio_rhythm_adds_a_third_of_elevation_for_inman() {
        let r = ScapularRhythm::constant_ratio(2.0).unwrap();
        let (a, _) = r.angles(90.0).unwrap();
        assert!((a.upward_rotation_deg - rest_angles().upward_rotation_deg - 30.0).abs() < 1e-12);
        assert!(ScapularRhythm::constant_ratio(0.0).is_err());
    }

    #[test]
    fn csv_errors_name_file_line_and_column() {
        let text = "# comment\nhumerothoracic_elevation_deg,internal_rotation_deg,upward_rotation_deg,posterior_tilt_deg\n0,30,5,1\n10,31,abc,2\n";
        let e = read_str(text, "my.csv", OutsideRange::Error, "k").unwrap_err();
        match &e {
            GeometryError::RhythmCsv { file, line, column, .. } => {
                assert_eq!((file.as_str(), *line, *column), ("my.csv", 4, 3), "{e}");
            }
            _ => panic!("{e}"),
        }
        assert!(e.to_string().contains("my.csv:4:3"), "{e}");
        let text = "humerothoracic_elevation_deg,internal_rotation_deg,upward_rotation_deg,tilt\n";
        let e = read_str(text, "t.csv", OutsideRange::Error, "k").unwrap_err().to_string();
        assert!(e.contains("t.csv:1:4") && e.contains("tilt"), "{e}");
        let text = "humerothoracic_elevation_deg,internal_rotation_deg,upward_rotation_deg,posterior_tilt_deg\n10,1,1,1\n5,1,1,1\n";
        let e = read_str(text, "t.csv", OutsideRange::Error, "k").unwrap_err().to_string();
        assert!(e.contains("t.csv:3:1"), "{e}");
        let e = read_path(Path::new("/nonexistent/r.csv"), OutsideRange::Error).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/r.csv"));
    }

    #[test]
    fn user_csv_with_reordered_columns_works() {
        let text = "upward_rotation_deg,humerothoracic_elevation_deg,posterior_tilt_deg,internal_rotation_deg\n0,0,0,30\n40,120,20,30\n";
        let r = read_str(text, "u.csv", OutsideRange::Error, "k").unwrap();
        let (a, _) = r.angles(60.0).unwrap();
        assert!((a.upward_rotation_deg - 20.0).abs() < 1e-12 && (a.internal_rotation_deg - 30.0).abs() < 1e-12);
    }

    // The McClure rhythm in the arm's poses (`geometry::kinematics`).
    #[test]
    fn rest_pose_is_the_mobl_rest_pose() {
        let p = arm_pose(0.0, 34.45, 0.0, &mcclure2001(OutsideRange::Linear).unwrap()).unwrap();
        let expect = mobl_rest_scapula_orientation().inverse();
        assert!((p.humerus_to_scapula.matrix() - expect.matrix()).norm() < 1e-12);
        assert!((p.glenohumeral_elevation_deg + REST_UPWARD_ROTATION_DEG).abs() < 0.5, "{}", p.glenohumeral_elevation_deg);
        // gravity points down the thorax, expressed in the scapula frame
        assert!((p.scapula_to_thorax * p.gravity_dir_scapula + Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn glenohumeral_elevation_grows_with_elevation_and_rotation_is_consistent() {
        let r = mcclure2001(OutsideRange::Linear).unwrap();
        let mut prev = -1e9;
        for t in sweep_angles_deg(0.0, 150.0, 10.0).unwrap() {
            let p = arm_pose(t, 34.45, 0.0, &r).unwrap();
            assert!(p.glenohumeral_elevation_deg > prev);
            prev = p.glenohumeral_elevation_deg;
            let rec = p.scapula_to_thorax * p.humerus_to_scapula;
            assert!((rec.matrix() - p.humerus_to_thorax.matrix()).norm() < 1e-12);
        }
        // at 150° HT, McClure gives ~70° of upward rotation: GH elevation ≈ 150 − 70 − a bit
        let p = arm_pose(150.0, 34.45, 0.0, &r).unwrap();
        assert!(p.glenohumeral_elevation_deg > 70.0 && p.glenohumeral_elevation_deg < 100.0, "{}", p.glenohumeral_elevation_deg);
    }
}
