//! TEMPORARY stand-in (see `signal`): muscle power and positive/negative work per phase.

use super::SignalError;

/// P = −v·F (W), shortening positive.
pub fn muscle_power_w(force_n: &[f64], path_length_rate_m_per_s: &[f64]) -> Vec<f64> {
    force_n.iter().zip(path_length_rate_m_per_s).map(|(f, v)| -v * f).collect()
}

/// A named time interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    pub name: String,
    pub start_s: f64,
    pub end_s: f64,
}

/// Work of one phase, J.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseWork {
    pub name: String,
    pub positive_j: f64,
    pub negative_j: f64,
}

/// ∫P⁺ dt and ∫P⁻ dt over each phase (trapezoids).
pub fn work_by_phase(times_s: &[f64], power_w: &[f64], phases: &[Phase]) -> Result<Vec<PhaseWork>, SignalError> {
    Ok(phases
        .iter()
        .map(|ph| {
            let (mut pos, mut neg) = (0.0, 0.0);
            for i in 1..times_s.len() {
                if times_s[i - 1] >= ph.start_s && times_s[i] <= ph.end_s {
                    let w = 0.5 * (power_w[i] + power_w[i - 1]) * (times_s[i] - times_s[i - 1]);
                    if w > 0.0 { pos += w } else { neg += w }
                }
            }
            PhaseWork { name: ph.name.clone(), positive_j: pos, negative_j: neg }
        })
        .collect())
}

/// Two phases: start to the signal's peak, the peak to the end.
pub fn phases_split_at_peak(times_s: &[f64], signal: &[f64], names: [&str; 2]) -> Result<Vec<Phase>, SignalError> {
    let k = (0..signal.len()).max_by(|&a, &b| signal[a].total_cmp(&signal[b])).ok_or_else(|| SignalError("empty signal".into()))?;
    let (t0, tp, t1) = (times_s[0], times_s[k], times_s[times_s.len() - 1]);
    Ok(vec![
        Phase { name: names[0].into(), start_s: t0, end_s: tp },
        Phase { name: names[1].into(), start_s: tp, end_s: t1 },
    ])
}
