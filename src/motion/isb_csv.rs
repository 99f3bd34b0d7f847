//! A motion as a CSV of ISB angles, for motions measured or published without a model.
//!
//! Comma-separated, a header line, then one row per time; whitespace around fields ignored,
//! lines starting with `#` are comments (source, licence). Columns, in any order:
//!
//! | column | meaning |
//! |---|---|
//! | `time_s` | time, s, strictly increasing |
//! | `st_internal_rotation_deg`, `st_upward_rotation_deg`, `st_posterior_tilt_deg` | scapula relative to thorax, ISB Y-X'-Z'' with anatomical signs: R_ST = R_y(internal) R_x(−upward) R_z(tilt) (the rhythm's convention, docs/MODEL.md §5); upward rotation within ±90° |
//! | `gh_plane_of_elevation_deg`, `gh_elevation_deg`, `gh_axial_rotation_deg` | humerus relative to scapula, ISB Y-X'-Y'': R_GH = R_y(φ) R_x(−θ) R_y(ψ), ψ the ISB's third angle (+ internal) |
//! | or `ht_plane_of_elevation_deg`, `ht_elevation_deg`, `ht_axial_rotation_deg` | humerus relative to thorax, the same sequence: R_HT, then R_GH = R_STᵀ R_HT |
//!
//! Exactly one of the two humerus triples, all three of its columns; no other column. Elevation
//! θ lies in [0°, 180°], every other angle within ±180°. The thorax is upright (its y axis
//! vertical, ground = thorax), as in a sweep, and the humerus frame of the muscle data is taken
//! to be the ISB humerus. Every error names the file, and where it applies the row (1-based,
//! with its line) and the column.

use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use super::angles::{humerus_yxy_isb, HumerusAngles};
use super::{FrameSelection, Motion, MotionError, MotionFrame};
use crate::geometry::rotation::scapula_yxz;

/// The scapulothoracic columns.
pub const SCAPULA_COLUMNS: [&str; 3] = ["st_internal_rotation_deg", "st_upward_rotation_deg", "st_posterior_tilt_deg"];
/// The glenohumeral columns.
pub const GLENOHUMERAL_COLUMNS: [&str; 3] = ["gh_plane_of_elevation_deg", "gh_elevation_deg", "gh_axial_rotation_deg"];
/// The humerothoracic columns.
pub const HUMEROTHORACIC_COLUMNS: [&str; 3] = ["ht_plane_of_elevation_deg", "ht_elevation_deg", "ht_axial_rotation_deg"];

/// Read a CSV of ISB angles and keep the selected frames.
pub fn read(path: &Path, selection: &FrameSelection) -> Result<Motion, MotionError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| MotionError::File { file: file.clone(), message: format!("cannot read the motion: {e}") })?;
    parse(&text, &file, selection)
}

/// Parse CSV text; `file` names it in messages.
pub fn parse(text: &str, file: &str, selection: &FrameSelection) -> Result<Motion, MotionError> {
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .has_headers(true)
        .from_reader(text.as_bytes());
    let file_err = |message: String| MotionError::File { file: file.into(), message };
    let header: Vec<String> =
        rdr.headers().map_err(|e| file_err(format!("malformed CSV header: {e}")))?.iter().map(str::to_string).collect();
    let col_err = |column: &str, message: &str| MotionError::Column { file: file.into(), column: column.into(), message: message.into() };
    let known: Vec<&str> =
        ["time_s"].into_iter().chain(SCAPULA_COLUMNS).chain(GLENOHUMERAL_COLUMNS).chain(HUMEROTHORACIC_COLUMNS).collect();
    for (k, h) in header.iter().enumerate() {
        if !known.contains(&h.as_str()) {
            return Err(col_err(h, &format!("is not a column of an ISB angle motion (columns: {})", known.join(", "))));
        }
        if header[..k].contains(h) {
            return Err(col_err(h, "appears twice"));
        }
    }
    let index = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| index(name).ok_or_else(|| file_err(format!("no column `{name}`")));
    let time = need("time_s")?;
    let st = [need(SCAPULA_COLUMNS[0])?, need(SCAPULA_COLUMNS[1])?, need(SCAPULA_COLUMNS[2])?];
    let has = |cols: &[&str; 3]| cols.iter().any(|c| index(c).is_some());
    let (humerus_cols, relative_to_thorax) = match (has(&GLENOHUMERAL_COLUMNS), has(&HUMEROTHORACIC_COLUMNS)) {
        (true, false) => (GLENOHUMERAL_COLUMNS, false),
        (false, true) => (HUMEROTHORACIC_COLUMNS, true),
        (true, true) => return Err(file_err("give the humerus either relative to the scapula (gh_…) or to the thorax (ht_…), not both".into())),
        (false, false) => return Err(file_err(format!("no humerus columns: give {} or {}", GLENOHUMERAL_COLUMNS.join(", "), HUMEROTHORACIC_COLUMNS.join(", ")))),
    };
    let hum = [need(humerus_cols[0])?, need(humerus_cols[1])?, need(humerus_cols[2])?];

    let (mut times, mut frames) = (Vec::new(), Vec::new());
    for (r, rec) in rdr.records().enumerate() {
        let row = r + 1;
        let rec = rec.map_err(|e| file_err(format!("row {row}: malformed CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let cell = |k: usize, message: String| MotionError::Cell { file: file.into(), line, row, column: header[k].clone(), message };
        let value = |k: usize, limit: (f64, f64)| -> Result<f64, MotionError> {
            let s = rec.get(k).unwrap_or("");
            let v: f64 = s.parse().map_err(|_| cell(k, format!("`{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(cell(k, format!("`{s}` is not a finite number")));
            }
            if v < limit.0 || v > limit.1 {
                return Err(cell(k, format!("{v} is outside {} to {}", limit.0, limit.1)));
            }
            Ok(v)
        };
        let any = (f64::NEG_INFINITY, f64::INFINITY);
        let turn = (-180.0, 180.0);
        let t = value(time, any)?;
        if let Some(&prev) = times.last() {
            if t <= prev {
                return Err(cell(time, format!("time {t} s does not increase (previous row {prev} s)")));
            }
        }
        let scapula_to_thorax = scapula_yxz(value(st[0], turn)?, value(st[1], (-90.0, 90.0))?, value(st[2], turn)?);
        let humerus = humerus_yxy_isb(&HumerusAngles {
            plane_of_elevation_deg: value(hum[0], turn)?,
            elevation_deg: value(hum[1], (0.0, 180.0))?,
            axial_rotation_deg: value(hum[2], turn)?,
        });
        let humerus_to_thorax = if relative_to_thorax { humerus } else { scapula_to_thorax * humerus };
        times.push(t);
        frames.push(MotionFrame::new(t, Rotation3::identity(), scapula_to_thorax, humerus_to_thorax, &Rotation3::identity(), -Vector3::y()));
    }
    if frames.is_empty() {
        return Err(file_err("the table has no rows".into()));
    }
    let kept = selection.indices(file, &times)?;
    Ok(Motion { file: file.into(), frames: kept.into_iter().map(|i| frames[i].clone()).collect(), coordinates: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GH: &str = "# test\ntime_s,st_internal_rotation_deg,st_upward_rotation_deg,st_posterior_tilt_deg,gh_plane_of_elevation_deg,gh_elevation_deg,gh_axial_rotation_deg\n\
                      0.0, 34.0, 17.0, 2.0, 10.0, 20.0, 5.0\n\
                      0.1, 35.0, 25.0, 4.0, 15.0, 40.0, 0.0\n";

    fn err(text: &str) -> String {
        parse(text, "isb.csv", &FrameSelection::default()).unwrap_err().to_string()
    }

    #[test]
    fn glenohumeral_and_humerothoracic_forms_agree_and_angles_come_back() {
        let gh = parse(GH, "isb.csv", &FrameSelection::default()).unwrap();
        assert_eq!(gh.frames.len(), 2);
        let f = &gh.frames[1];
        // the ISB angles reported are the ones given
        assert!((f.glenohumeral.elevation_deg - 40.0).abs() < 1e-9 && (f.glenohumeral.plane_of_elevation_deg - 15.0).abs() < 1e-9);
        assert!((f.scapulothoracic.upward_rotation_deg - 25.0).abs() < 1e-9);
        // the same motion given humerothoracically
        let ht = f.humerothoracic;
        let text = format!(
            "time_s,st_internal_rotation_deg,st_upward_rotation_deg,st_posterior_tilt_deg,ht_plane_of_elevation_deg,ht_elevation_deg,ht_axial_rotation_deg\n0.1,35,25,4,{},{},{}\n",
            ht.plane_of_elevation_deg, ht.elevation_deg, ht.axial_rotation_deg
        );
        let g = &parse(&text, "isb.csv", &FrameSelection::default()).unwrap().frames[0];
        assert!((g.humerus_to_scapula.matrix() - f.humerus_to_scapula.matrix()).norm() < 1e-12);
        // thorax upright: gravity is −y of the thorax
        assert!((f.scapula_to_thorax * f.gravity_dir_scapula + Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn bad_rows_and_columns_are_named() {
        let e = err(&GH.replace("40.0", "190.0"));
        assert!(e.contains("isb.csv") && e.contains("row 2") && e.contains("line 4") && e.contains("`gh_elevation_deg`"), "{e}");
        let e = err(&GH.replace("0.1, 35.0", "0.0, 35.0"));
        assert!(e.contains("row 2") && e.contains("`time_s`") && e.contains("does not increase"), "{e}");
        let e = err(&GH.replace("25.0", "NaN"));
        assert!(e.contains("`st_upward_rotation_deg`") && e.contains("finite"), "{e}");
        let e = err(&GH.replace("gh_axial_rotation_deg", "gh_axial_deg"));
        assert!(e.contains("`gh_axial_deg`") && e.contains("is not a column"), "{e}");
        let e = err(&GH.replace(",gh_axial_rotation_deg", ",ht_axial_rotation_deg"));
        assert!(e.contains("not both"), "{e}");
        let e = err("time_s,st_internal_rotation_deg,st_upward_rotation_deg,st_posterior_tilt_deg\n0,1,2,3\n");
        assert!(e.contains("no humerus columns"), "{e}");
    }
}
