//! A motion's time series beside `results.csv`: OpenSim storage tables (`.sto`, read by OpenSim
//! and its Python readers: header `name`, `version=1`, `nRows`, `nColumns` (time included),
//! `inDegrees=no`, `endheader`, then a tab-separated `time` column and one column per quantity),
//! one file per quantity and force-sharing method, and `work.csv` (positive and negative work per
//! muscle, method and phase). A frame without a converged solution is NaN in every table (its
//! status and message are in `results.csv` and `poses.json`).
//!
//! - `forces_<method>.sto`: tension of each unit, N;
//! - `activations_<method>.sto`: tension over the unit's force capacity at the pose, F/F_max;
//! - `joint_reaction_<method>.sto`: the force of the humeral head on the glenoid, glenoid frame
//!   (x anterior, y superior, z the outward normal; compression negative z), N;
//! - `head_translation_<method>.sto`: head-centre translation from the seat, glenoid frame, mm;
//! - `power_<method>.sto`: each unit's power P = −v·F, W (shortening positive; study::motion);
//! - `emg_agreement.csv` (with `[motion] emg_validation_file`): per method and EMG'd unit, Pearson r,
//!   r_max and its lag (+: the model lags) within the window.

use std::fmt::Write as _;
use std::path::Path;

use crate::file_write::{format_f64, write_atomic};
use crate::study::abduction::{AbductionResult, PoseResult, PoseStatus};
use crate::study::motion::MotionResult;

/// An OpenSim storage table: `columns` after `time`, one row per time.
pub fn storage_text(name: &str, columns: &[String], times_s: &[f64], rows: &[Vec<f64>]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{name}\nversion=1\nnRows={}\nnColumns={}\ninDegrees=no\nendheader", times_s.len(), columns.len() + 1);
    let _ = writeln!(s, "time\t{}", columns.join("\t"));
    for (t, row) in times_s.iter().zip(rows) {
        s += &format_f64(*t);
        for v in row {
            s.push('\t');
            s += &format_f64(*v);
        }
        s.push('\n');
    }
    s
}

/// Writes the `.sto` tables and `work.csv` of a motion into `dir`; returns their names.
pub fn write_motion_tables(dir: &Path, result: &AbductionResult, motion: &MotionResult) -> std::io::Result<Vec<String>> {
    let mut written = Vec::new();
    let t = &motion.times_s;
    let names = &result.unit_names;
    for &method in &result.methods {
        let frames: Vec<&PoseResult> = result.poses.iter().filter(|p| p.method == method).collect();
        let converged = |p: &PoseResult| p.status == PoseStatus::Converged;
        let per_unit = |value: &dyn Fn(&crate::study::abduction::MuscleResult) -> f64| -> Vec<Vec<f64>> {
            frames
                .iter()
                .map(|p| {
                    names
                        .iter()
                        .map(|n| p.muscles.iter().find(|m| &m.name == n).filter(|_| converged(p)).map_or(f64::NAN, value))
                        .collect()
                })
                .collect()
        };
        let glenoid = |p: &PoseResult| -> Vec<f64> {
            if !converged(p) {
                return vec![f64::NAN; 3];
            }
            // the head pushes the glenoid with −(force of the glenoid on the head)
            let f = result.frame.vector_to_glenoid(-nalgebra::Vector3::from(p.contact_force_n));
            vec![f.x, f.y, f.z]
        };
        let power: Vec<Vec<f64>> = (0..t.len())
            .map(|k| names.iter().map(|n| motion.work.iter().find(|w| w.method == method && &w.muscle == n).map_or(f64::NAN, |w| w.power_w[k])).collect())
            .collect();
        let tables: [(&str, Vec<String>, Vec<Vec<f64>>); 5] = [
            ("forces", names.iter().map(|n| format!("{n}_n")).collect(), per_unit(&|m| m.force_n)),
            (
                "activations",
                names.clone(),
                per_unit(&|m| if m.max_force_n > 0.0 { m.force_n / m.max_force_n } else { f64::NAN }),
            ),
            (
                "joint_reaction",
                ["gh_force_ap_n", "gh_force_si_n", "gh_force_normal_n"].map(String::from).to_vec(),
                frames.iter().map(|p| glenoid(p)).collect(),
            ),
            (
                "head_translation",
                ["head_ap_mm", "head_si_mm", "head_normal_mm"].map(String::from).to_vec(),
                frames.iter().map(|p| if converged(p) { p.head_translation_mm.to_vec() } else { vec![f64::NAN; 3] }).collect(),
            ),
            ("power", names.iter().map(|n| format!("{n}_w")).collect(), power),
        ];
        for (what, columns, rows) in tables {
            let file = format!("{what}_{method}.sto");
            write_atomic(&dir.join(&file), storage_text(&format!("{what}_{method}"), &columns, t, &rows).as_bytes())?;
            written.push(file);
        }
    }
    let mut csv = String::from("method,muscle,phase,start_s,end_s,positive_work_j,negative_work_j,complete\n");
    for w in &motion.work {
        for (ph, work) in motion.phases.iter().zip(&w.phases) {
            let complete = work.positive_j.is_finite() && work.negative_j.is_finite();
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{complete}",
                w.method,
                w.muscle,
                ph.name,
                format_f64(ph.start_s),
                format_f64(ph.end_s),
                format_f64(work.positive_j),
                format_f64(work.negative_j)
            );
        }
    }
    write_atomic(&dir.join("work.csv"), csv.as_bytes())?;
    written.push("work.csv".into());
    if !motion.emg_agreement.is_empty() {
        let mut csv = String::from("method,muscle,r,r_max,lag_s,max_lag_s,note\n");
        for a in &motion.emg_agreement {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},\"{}\"",
                a.method,
                a.muscle,
                format_f64(a.r),
                format_f64(a.r_max),
                format_f64(a.lag_s),
                format_f64(motion.emg_max_lag_s),
                a.note.replace('"', "'")
            );
        }
        write_atomic(&dir.join("emg_agreement.csv"), csv.as_bytes())?;
        written.push("emg_agreement.csv".into());
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn storage_header_counts_the_time_column() {
        let s = storage_text("forces_stress", &["a_n".into(), "b_n".into()], &[0.0, 0.5], &[vec![1.0, 2.0], vec![3.0, f64::NAN]]);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(&lines[..7], ["forces_stress", "version=1", "nRows=2", "nColumns=3", "inDegrees=no", "endheader", "time\ta_n\tb_n"]);
        assert_eq!(lines.len(), 9);
        assert_eq!(lines[8].split('\t').count(), 3);
    }
}
