//! A measured motion as a study (docs/MODEL.md §5.1, §5.2, §11): the `[motion]` table turned
//! into the study's poses (each frame's arm pose and the loads riding on the humerus there,
//! inertia included) for the one pose loop of [`super::abduction`], and, after it, each muscle's
//! power and work per phase.
//!
//! ```text
//! P_i(t) = −v_i(t) F_i(t)        W⁺ = ∫ max(P, 0) dt,  W⁻ = ∫ min(P, 0) dt   over each phase
//! ```
//!
//! with F_i the muscle's tension at the frame's solution and v_i = dℓ_i/dt the rate of its path
//! length ℓ_i, differentiated from ℓ_i at every frame with the head at its seat (the head's
//! sub-millimetre translation is left out of the rate: it would carry the solver's noise, not the
//! motion's). Frames without a converged solution have no force: their power is NaN and a phase holding
//! one has NaN work (reported as incomplete), never a guess.
//!
//! With `[motion] emg_validation_file`, each EMG'd unit's activation F/F_max is compared with its
//! EMG resampled to the frames: Pearson r and the largest cross-correlation r_max over lags within
//! `emg_max_lag_s`, with its lag (`signal::agreement`); validation only, not an input to sharing.

use nalgebra::Vector3;

use crate::motion::dynamics::{body_mass_from_arm_kg, filtered_motion, ArmDynamics, UPPER_ARM_AND_FOREARM_MASS_FRACTION};
use crate::motion::storage::{CoordinateTable, StorageTable};
use crate::motion::{load_motion, FrameSelection, ModelKinematics, OsimModel};
use crate::muscle::arm_load::ArmLoads;
use crate::muscle::{evaluate_all, MuscleUnit};
use crate::scenario::motion::{MotionConfig, CSV_ARM_MASS_KG};
use crate::scenario::LoadedScenario;
use crate::geometry::{GlenoidFrame, GRAVITY_M_PER_S2};
use crate::signal::filter::derivative;
use crate::signal::agreement::{max_cross_correlation, pearson_r};
use crate::signal::work::{muscle_power_w, phases_split_at_peak, work_by_phase, Phase, PhaseWork};
use crate::input::emg_time_table::EmgTimeSeries;

use super::abduction::{PoseResult, PoseStatus, StudyPose, ARM_MASS_FRACTION};
use super::StudyError;

/// The checked motion of a study.
#[derive(Debug, Clone)]
pub struct MotionSetup {
    /// The motion file as named in messages.
    pub file: String,
    /// Times of the kept frames, s.
    pub times_s: Vec<f64>,
    /// The arm's segments at each kept frame (empty for a `.csv` motion: no model, no inertia).
    pub dynamics: Vec<ArmDynamics>,
    /// Phases of the work, in time order.
    pub phases: Vec<Phase>,
    /// Mass the humerus carries (segments + hand mass), kg.
    pub arm_mass_kg: f64,
    /// The subject's body mass, kg (the BW of joint forces), and where it comes from.
    pub body_mass_kg: f64,
    pub body_mass_source: String,
    /// Measured EMG at the kept frames, for validation only.
    pub emg: Option<EmgTimeSeries>,
    /// Lag window of r_max, s.
    pub emg_max_lag_s: f64,
}

/// The `[motion]` of `loaded` read, filtered and differentiated: the study's poses.
pub fn setup(loaded: &LoadedScenario, config: &MotionConfig, units: &[MuscleUnit]) -> Result<(MotionSetup, Vec<StudyPose>), StudyError> {
    let scenario = loaded.path.display().to_string();
    let input = |key: &str, e: &dyn std::fmt::Display| StudyError::Input { file: scenario.clone(), message: format!("{key}: {e}") };
    let file = loaded.resolve(&config.file);
    let model = config.model.as_ref().map(|m| loaded.resolve(m));
    let selection = FrameSelection { every: config.every, start_s: config.start_s, end_s: config.end_s };
    let ext = file.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let (name, frames, dynamics, model_body_mass_kg) = match (ext.as_str(), &model) {
        ("mot" | "sto", Some(model)) => {
            let kin = ModelKinematics::new(OsimModel::from_file(model).map_err(|e| input("motion.model", &e))?)
                .map_err(|e| input("motion.model", &e))?;
            let table = StorageTable::from_file(&file).map_err(|e| input("motion.file", &e))?;
            let all = CoordinateTable::for_model(&table, &kin.model).map_err(|e| input("motion.file", &e))?;
            let (motion, dynamics) = filtered_motion(&all, &kin, &selection, config.filter_cutoff_hz, config.hand_mass_kg)
                .map_err(|e| input("motion.file", &e))?;
            (motion.file, motion.frames, dynamics, body_mass_from_arm_kg(&kin.model))
        }
        _ => {
            // a CSV of ISB angles, or a file `load_motion` refuses with its own message
            let motion = load_motion(&file, model.as_deref(), &selection).map_err(|e| input("motion.file", &e))?;
            (motion.file, motion.frames, Vec::new(), None)
        }
    };
    let times_s: Vec<f64> = frames.iter().map(|f| f.time_s).collect();
    let poses: Vec<StudyPose> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let pose = f.arm_pose();
            let loads = match dynamics.get(i) {
                Some(d) => d.loads(),
                // no model: the sweep's straight arm and the hand mass's weight
                None => ArmLoads::weight_and_hand(&pose, CSV_ARM_MASS_KG, config.hand_mass_kg * GRAVITY_M_PER_S2),
            };
            StudyPose { pose, time_s: Some(f.time_s), loads }
        })
        .collect();
    let arm_mass_kg = dynamics.first().map_or(CSV_ARM_MASS_KG + config.hand_mass_kg, ArmDynamics::mass_kg);
    let (body_mass_kg, body_mass_source) = match (config.body_mass_kg, model_body_mass_kg) {
        (Some(m), _) => (m, "[motion] body_mass_kg".to_string()),
        (None, Some(m)) => (m, format!("the model's humerus, ulna and radius / {UPPER_ARM_AND_FOREARM_MASS_FRACTION} (Winter's fractions)")),
        (None, None) => (CSV_ARM_MASS_KG / ARM_MASS_FRACTION, format!("the sweep's {CSV_ARM_MASS_KG} kg arm / {ARM_MASS_FRACTION} (no model)")),
    };
    let (t0, t1) = (times_s[0], *times_s.last().expect("a selection keeps at least one frame"));
    let phases = if config.phase.is_empty() {
        if times_s.len() < 2 {
            return Err(input("motion", &format!("{name}: one frame kept; a motion needs at least two (check every, start_s, end_s)")));
        }
        let elevation: Vec<f64> = poses.iter().map(|p| p.pose.elevation_deg).collect();
        phases_split_at_peak(&times_s, &elevation, ["raise", "lower"]).map_err(|e| input("motion.phases", &e))?
    } else {
        for (i, p) in config.phase.iter().enumerate() {
            if p.start_s < t0 || p.end_s > t1 {
                return Err(input(
                    &format!("motion.phase[{i}]"),
                    &format!("`{}` ({} s to {} s) lies outside the frames kept ({t0} s to {t1} s)", p.name, p.start_s, p.end_s),
                ));
            }
        }
        config.phase.iter().map(|p| Phase { name: p.name.clone(), start_s: p.start_s, end_s: p.end_s }).collect()
    };
    if let Some(times) = &loaded.scenario.output.pressure_map_times_s {
        if let Some(t) = times.iter().find(|&&t| t < t0 || t > t1) {
            return Err(input("output.pressure_map_times_s", &format!("{t} s lies outside the frames kept ({t0} s to {t1} s)")));
        }
    }
    let emg = match &config.emg_validation_file {
        Some(path) => {
            let names: Vec<&str> = units.iter().map(|u| u.name.as_str()).collect();
            let table = EmgTimeSeries::read_path(loaded.resolve(path), &names).map_err(|e| input("motion.emg_validation_file", &e))?;
            Some(table.resample(&times_s).map_err(|e| input("motion.emg_validation_file", &format!("{e} (the motion's frames run {t0} s to {t1} s)")))?)
        }
        None => None,
    };
    let setup = MotionSetup {
        file: name,
        times_s,
        dynamics,
        phases,
        arm_mass_kg,
        body_mass_kg,
        body_mass_source,
        emg,
        emg_max_lag_s: config.emg_max_lag_s,
    };
    Ok((setup, poses))
}

/// Power and work of one muscle under one method.
#[derive(Debug, Clone)]
pub struct MuscleWork {
    pub method: &'static str,
    pub muscle: String,
    /// Power at each frame, W (NaN where the frame has no solution).
    pub power_w: Vec<f64>,
    /// Work per phase, J (NaN for a phase holding a frame without a solution).
    pub phases: Vec<PhaseWork>,
}

/// A finished motion's time series beyond the per-pose results.
#[derive(Debug, Clone)]
pub struct MotionResult {
    pub times_s: Vec<f64>,
    pub phases: Vec<Phase>,
    /// Path-length rate of each unit (seated head), m/s, unit order.
    pub length_rate_m_per_s: Vec<(String, Vec<f64>)>,
    /// Per method and unit.
    pub work: Vec<MuscleWork>,
    /// Agreement of each EMG'd unit's activation F/F_max with its EMG, per method.
    pub emg_agreement: Vec<EmgAgreement>,
    /// Lag window of r_max, s.
    pub emg_max_lag_s: f64,
    /// The subject's body mass (the BW of joint forces), kg, and where it comes from.
    pub body_mass_kg: f64,
    pub body_mass_source: String,
}

/// How one unit's model activation agrees with its measured EMG under one method.
#[derive(Debug, Clone)]
pub struct EmgAgreement {
    pub method: &'static str,
    pub muscle: String,
    /// Pearson r at zero lag (NaN with `note` when it cannot be computed).
    pub r: f64,
    /// Largest cross-correlation over |lag| ≤ the window, and its lag (+: the model lags), s.
    pub r_max: f64,
    pub lag_s: f64,
    /// Why r is missing (frames without a solution, a constant signal), empty otherwise.
    pub note: String,
}

/// Power and work of every unit under every method (module docs). `poses` holds each method's
/// frames in time order, methods one after the other.
pub fn muscle_work(
    motion: &MotionSetup,
    study_poses: &[StudyPose],
    units: &[MuscleUnit],
    frame: &GlenoidFrame,
    head_radius_mm: f64,
    methods: &[&'static str],
    poses: &[PoseResult],
) -> Result<MotionResult, StudyError> {
    let t = &motion.times_s;
    let err = |e: crate::signal::SignalError| StudyError::Input { file: motion.file.clone(), message: format!("muscle power: {e}") };
    let seated: Vector3<f64> = frame.seated_head_centre_mm(head_radius_mm);
    let lengths: Vec<Vec<f64>> = study_poses.iter().map(|p| evaluate_all(units, &p.pose, seated, head_radius_mm).iter().map(|m| m.length_mm / 1000.0).collect()).collect();
    let mut length_rate_m_per_s = Vec::new();
    for (i, u) in units.iter().enumerate() {
        let l: Vec<f64> = lengths.iter().map(|row| row[i]).collect();
        length_rate_m_per_s.push((u.name.clone(), derivative(t, &l).map_err(err)?));
    }
    let mut work = Vec::new();
    for &method in methods {
        let frames: Vec<&PoseResult> = poses.iter().filter(|p| p.method == method).collect();
        for (name, rate) in &length_rate_m_per_s {
            // only converged frames have forces in equilibrium (a not-converged frame's last iterate is not one)
            let force: Vec<f64> = frames
                .iter()
                .map(|p| match p.status {
                    PoseStatus::Converged => p.muscles.iter().find(|m| &m.name == name).map_or(f64::NAN, |m| m.force_n),
                    _ => f64::NAN,
                })
                .collect();
            let power_w = muscle_power_w(&force, rate);
            let mut phases = Vec::new();
            for ph in &motion.phases {
                // the frames bracketing the phase (its ends may fall between frames)
                let first = (0..t.len()).rev().find(|&k| t[k] <= ph.start_s).unwrap_or(0);
                let last = (0..t.len()).find(|&k| t[k] >= ph.end_s).unwrap_or(t.len() - 1);
                let inside: Vec<usize> = (first..=last).collect();
                let complete = inside.iter().all(|&k| power_w[k].is_finite());
                let w = if complete && inside.len() >= 2 {
                    let ts: Vec<f64> = inside.iter().map(|&k| t[k]).collect();
                    let ps: Vec<f64> = inside.iter().map(|&k| power_w[k]).collect();
                    work_by_phase(&ts, &ps, std::slice::from_ref(ph)).map_err(err)?.remove(0)
                } else {
                    PhaseWork { name: ph.name.clone(), positive_j: f64::NAN, negative_j: f64::NAN }
                };
                phases.push(w);
            }
            work.push(MuscleWork { method, muscle: name.clone(), power_w, phases });
        }
    }
    let mut emg_agreement = Vec::new();
    if let Some(emg) = &motion.emg {
        let dt = if t.len() > 1 { (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64 } else { f64::NAN };
        for &method in methods {
            let frames: Vec<&PoseResult> = poses.iter().filter(|p| p.method == method).collect();
            for (name, measured) in &emg.muscles {
                let activation: Vec<f64> = frames
                    .iter()
                    .map(|p| match p.status {
                        PoseStatus::Converged => p
                            .muscles
                            .iter()
                            .find(|m| &m.name == name)
                            .filter(|m| m.max_force_n > 0.0)
                            .map_or(f64::NAN, |m| m.force_n / m.max_force_n),
                        _ => f64::NAN,
                    })
                    .collect();
                let missing = activation.iter().filter(|a| !a.is_finite()).count();
                let metrics = if missing > 0 {
                    Err(format!("{missing} of {} frames without a converged solution", activation.len()))
                } else {
                    pearson_r(&activation, measured)
                        .and_then(|r| max_cross_correlation(&activation, measured, dt, motion.emg_max_lag_s).map(|l| (r, l)))
                        .map_err(|e| e.to_string())
                };
                emg_agreement.push(match metrics {
                    Ok((r, l)) => EmgAgreement { method, muscle: name.clone(), r, r_max: l.r_max, lag_s: l.lag_s, note: String::new() },
                    Err(note) => EmgAgreement { method, muscle: name.clone(), r: f64::NAN, r_max: f64::NAN, lag_s: f64::NAN, note },
                });
            }
        }
    }
    Ok(MotionResult {
        times_s: t.clone(),
        phases: motion.phases.clone(),
        length_rate_m_per_s,
        work,
        emg_agreement,
        emg_max_lag_s: motion.emg_max_lag_s,
        body_mass_kg: motion.body_mass_kg,
        body_mass_source: motion.body_mass_source.clone(),
    })
}
