//! Muscle power and the work done in each phase of a motion (docs/MODEL.md §14).
//!
//! Sign convention: P = −v·F with F ≥ 0 the muscle tension and v = dL/dt the rate of change of
//! the muscle's path length, so a shortening muscle (v < 0) does positive work on the skeleton
//! (concentric) and a lengthening one negative work (eccentric, the muscle absorbs energy).
//! Work over a phase is the time integral of P, its positive and negative parts integrated
//! separately by the trapezoidal rule on the piecewise-linear interpolant of P: a trapezoid is
//! split exactly at a zero crossing of P and at a phase boundary that falls between samples.

use super::{check_at_least, check_finite, check_same_length, check_times, SignalError};

/// A named time interval of a motion.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Phase {
    pub name: String,
    pub start_s: f64,
    pub end_s: f64,
}

/// Work of one phase: `positive_j` ≥ 0 is ∫max(P, 0) dt (shortening), `negative_j` ≤ 0 is
/// ∫min(P, 0) dt (lengthening), so that their sum is the net work ∫P dt.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PhaseWork {
    pub name: String,
    pub positive_j: f64,
    pub negative_j: f64,
}

/// Muscle power P = −v·F (W) per sample from the tension (N) and the path-length rate (m/s);
/// shortening (v < 0) gives positive power. The two slices come from the same frames of one
/// motion; unequal lengths are a caller's bug and panic.
pub fn muscle_power_w(force_n: &[f64], path_length_rate_m_per_s: &[f64]) -> Vec<f64> {
    assert_eq!(
        force_n.len(),
        path_length_rate_m_per_s.len(),
        "muscle_power_w: force_n and path_length_rate_m_per_s must have one sample per frame"
    );
    force_n.iter().zip(path_length_rate_m_per_s).map(|(f, v)| -v * f).collect()
}

/// ∫ of the positive and the negative part of the linear function from (t₀, p₀) to (t₁, p₁):
/// split at the zero crossing t* = t₀ + (t₁ − t₀)·p₀/(p₀ − p₁) when p changes sign.
fn linear_segment_parts(t0: f64, p0: f64, t1: f64, p1: f64) -> (f64, f64) {
    let dt = t1 - t0;
    if p0 >= 0.0 && p1 >= 0.0 {
        (0.5 * (p0 + p1) * dt, 0.0)
    } else if p0 <= 0.0 && p1 <= 0.0 {
        (0.0, 0.5 * (p0 + p1) * dt)
    } else {
        let t_zero = dt * p0 / (p0 - p1);
        let first = 0.5 * p0 * t_zero;
        let second = 0.5 * p1 * (dt - t_zero);
        if p0 > 0.0 {
            (first, second)
        } else {
            (second, first)
        }
    }
}

/// Positive and negative work of each phase (see the module notes): the piecewise-linear power
/// between samples, each interval clipped to the phase (P at a boundary between samples by linear
/// interpolation) and split at zero crossings.
///
/// Errors: unequal lengths, fewer than 2 samples, times not strictly increasing, a non-finite
/// power, a phase with start ≥ end or not inside the sampled times.
pub fn work_by_phase(times_s: &[f64], power_w: &[f64], phases: &[Phase]) -> Result<Vec<PhaseWork>, SignalError> {
    check_same_length("times_s", times_s.len(), "power_w", power_w.len())?;
    check_at_least("power_w", power_w.len(), 2)?;
    check_times(times_s)?;
    check_finite("power_w", power_w)?;
    let (first_s, last_s) = (times_s[0], times_s[times_s.len() - 1]);
    for p in phases {
        if !(p.start_s.is_finite() && p.end_s.is_finite() && p.start_s < p.end_s) {
            return Err(SignalError::EmptyPhase { name: p.name.clone(), start_s: p.start_s, end_s: p.end_s });
        }
        if p.start_s < first_s || p.end_s > last_s {
            return Err(SignalError::PhaseOutsideSamples {
                name: p.name.clone(),
                start_s: p.start_s,
                end_s: p.end_s,
                first_s,
                last_s,
            });
        }
    }
    let at = |i: usize, t: f64| {
        let (t0, t1) = (times_s[i], times_s[i + 1]);
        power_w[i] + (power_w[i + 1] - power_w[i]) * (t - t0) / (t1 - t0)
    };
    Ok(phases
        .iter()
        .map(|phase| {
            let (mut positive_j, mut negative_j) = (0.0, 0.0);
            for i in 0..times_s.len() - 1 {
                let a = times_s[i].max(phase.start_s);
                let b = times_s[i + 1].min(phase.end_s);
                if b > a {
                    let (pos, neg) = linear_segment_parts(a, at(i, a), b, at(i, b));
                    positive_j += pos;
                    negative_j += neg;
                }
            }
            PhaseWork { name: phase.name.clone(), positive_j, negative_j }
        })
        .collect())
}

/// Two phases split at the (first) maximum of `signal`: `names[0]` from the first sample to the
/// time of the maximum, `names[1]` from there to the last sample (e.g. "raise" and "lower" by the
/// peak elevation).
///
/// Errors: unequal lengths, fewer than 3 samples, times not strictly increasing, a non-finite
/// sample, the maximum at the first or the last sample (one phase would be empty).
pub fn phases_split_at_peak(times_s: &[f64], signal: &[f64], names: [&str; 2]) -> Result<Vec<Phase>, SignalError> {
    check_same_length("times_s", times_s.len(), "signal", signal.len())?;
    check_at_least("signal", signal.len(), 3)?;
    check_times(times_s)?;
    check_finite("signal", signal)?;
    let mut peak = 0;
    for (i, &v) in signal.iter().enumerate() {
        if v > signal[peak] {
            peak = i;
        }
    }
    let n = signal.len();
    if peak == 0 || peak == n - 1 {
        let (which, empty) = if peak == 0 { ("first", names[0]) } else { ("last", names[1]) };
        return Err(SignalError::PeakAtEnd { what: "signal".into(), which, time_s: times_s[peak], empty: empty.into() });
    }
    Ok(vec![
        Phase { name: names[0].into(), start_s: times_s[0], end_s: times_s[peak] },
        Phase { name: names[1].into(), start_s: times_s[peak], end_s: times_s[n - 1] },
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn whole(times_s: &[f64]) -> Vec<Phase> {
        vec![Phase { name: "all".into(), start_s: times_s[0], end_s: *times_s.last().unwrap() }]
    }

    #[test]
    fn constant_force_shortening_at_constant_speed_does_f_v_t() {
        // F = 250 N, shortening at v = −0.04 m/s for T = 2 s: P = 10 W, W⁺ = F·v·T = 20 J exactly
        // (the trapezoidal rule is exact on a constant; rounding of 200 sums ~10⁻¹³).
        let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
        let p = muscle_power_w(&vec![250.0; t.len()], &vec![-0.04; t.len()]);
        assert!(p.iter().all(|&p| (p - 10.0).abs() < 1e-12));
        let w = work_by_phase(&t, &p, &whole(&t)).unwrap();
        assert!((w[0].positive_j - 20.0).abs() < 1e-12, "{w:?}");
        assert_eq!(w[0].negative_j, 0.0);

        // Lengthening at the same speed: the same work, negative.
        let p = muscle_power_w(&vec![250.0; t.len()], &vec![0.04; t.len()]);
        let w = work_by_phase(&t, &p, &whole(&t)).unwrap();
        assert_eq!(w[0].positive_j, 0.0);
        assert!((w[0].negative_j + 20.0).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn a_sine_power_over_a_period_has_equal_positive_and_negative_work() {
        // P = P₀ sin(2πt/T): ∫⁺ = P₀T/π, ∫⁻ = −P₀T/π. The trapezoidal rule on n intervals per
        // half-period has error ≤ (T/2)·h²·max|P″|/12 = P₀(2π/T)²h²T/24 per half (h = T/n, here
        // 3·10⁻⁵ of P₀T/π at n = 400); the zero crossings fall on samples.
        let (p0, period) = (12.0, 1.6);
        let n = 400;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * period / n as f64).collect();
        let p: Vec<f64> = t.iter().map(|t| p0 * (2.0 * PI * t / period).sin()).collect();
        let w = work_by_phase(&t, &p, &whole(&t)).unwrap();
        let exact = p0 * period / PI;
        let h = period / n as f64;
        let bound = p0 * (2.0 * PI / period).powi(2) * h * h * period / 24.0;
        assert!((w[0].positive_j - exact).abs() <= bound, "{} vs {exact} ± {bound}", w[0].positive_j);
        assert!((w[0].negative_j + exact).abs() <= bound, "{} vs {} ± {bound}", w[0].negative_j, -exact);
        assert!((w[0].positive_j + w[0].negative_j).abs() < 1e-12);
    }

    #[test]
    fn a_zero_crossing_between_samples_splits_the_trapezoid_exactly() {
        // P linear from +3 W at 0 s to −1 W at 1 s: zero at 0.75 s, W⁺ = ½·3·0.75 = 1.125 J,
        // W⁻ = −½·1·0.25 = −0.125 J; exact for a linear power.
        let w = work_by_phase(&[0.0, 1.0], &[3.0, -1.0], &whole(&[0.0, 1.0])).unwrap();
        assert!((w[0].positive_j - 1.125).abs() < 1e-15 && (w[0].negative_j + 0.125).abs() < 1e-15, "{w:?}");
        // The other way round.
        let w = work_by_phase(&[0.0, 1.0], &[-1.0, 3.0], &whole(&[0.0, 1.0])).unwrap();
        assert!((w[0].positive_j - 1.125).abs() < 1e-15 && (w[0].negative_j + 0.125).abs() < 1e-15, "{w:?}");
    }

    #[test]
    fn phase_boundaries_between_samples_are_interpolated() {
        // P = 2t (W) on samples 0, 0.3, 0.7, 1.0 s: linear, so the interpolant is exact and
        // ∫_a^b 2t dt = b² − a². Phases [0.1, 0.5] and [0.5, 0.95] both end between samples.
        let t = [0.0, 0.3, 0.7, 1.0];
        let p: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
        let phases = [
            Phase { name: "a".into(), start_s: 0.1, end_s: 0.5 },
            Phase { name: "b".into(), start_s: 0.5, end_s: 0.95 },
        ];
        let w = work_by_phase(&t, &p, &phases).unwrap();
        assert_eq!(w[0].name, "a");
        assert!((w[0].positive_j - (0.25 - 0.01)).abs() < 1e-15, "{w:?}");
        assert!((w[1].positive_j - (0.9025 - 0.25)).abs() < 1e-15, "{w:?}");
        assert!(w.iter().all(|w| w.negative_j == 0.0));

        // A phase inside one interval, across a zero crossing: P = t − 0.5 on [0, 1] sampled at
        // the ends only; ∫_{0.2}^{0.9}: negative ½·0.3·(−0.3) = −0.045, positive ½·0.4·0.4 = 0.08.
        let phase = [Phase { name: "mid".into(), start_s: 0.2, end_s: 0.9 }];
        let w = work_by_phase(&[0.0, 1.0], &[-0.5, 0.5], &phase).unwrap();
        assert!((w[0].positive_j - 0.08).abs() < 1e-15 && (w[0].negative_j + 0.045).abs() < 1e-15, "{w:?}");
    }

    #[test]
    fn split_at_peak_gives_raise_and_lower() {
        let t: Vec<f64> = (0..=10).map(|i| i as f64 * 0.5).collect();
        let elevation: Vec<f64> = t.iter().map(|t| 90.0 - (t - 3.0) * (t - 3.0)).collect();
        let phases = phases_split_at_peak(&t, &elevation, ["raise", "lower"]).unwrap();
        assert_eq!(
            phases,
            vec![
                Phase { name: "raise".into(), start_s: 0.0, end_s: 3.0 },
                Phase { name: "lower".into(), start_s: 3.0, end_s: 5.0 },
            ]
        );
        let rising: Vec<f64> = t.clone();
        let e = phases_split_at_peak(&t, &rising, ["raise", "lower"]).unwrap_err();
        assert!(e.to_string().contains("last sample") && e.to_string().contains("`lower`"), "{e}");
    }

    #[test]
    fn bad_work_input_is_an_error() {
        let t = [0.0, 1.0, 2.0];
        let p = [1.0, 1.0, 1.0];
        let e = work_by_phase(&t, &p, &[Phase { name: "x".into(), start_s: 1.0, end_s: 1.0 }]).unwrap_err();
        assert!(matches!(e, SignalError::EmptyPhase { .. }), "{e}");
        let e = work_by_phase(&t, &p, &[Phase { name: "x".into(), start_s: 0.5, end_s: 2.5 }]).unwrap_err();
        assert!(e.to_string().contains("phase `x`") && e.to_string().contains("0 s to 2 s"), "{e}");
        let e = work_by_phase(&t, &p[..2], &[]).unwrap_err();
        assert!(matches!(e, SignalError::LengthMismatch { .. }), "{e}");
        let e = work_by_phase(&t, &[1.0, f64::NAN, 1.0], &[]).unwrap_err();
        assert!(e.to_string().contains("power_w: sample 1"), "{e}");
        let e = work_by_phase(&[0.0, 2.0, 1.0], &p, &[]).unwrap_err();
        assert!(matches!(e, SignalError::TimesNotIncreasing { index: 2, .. }), "{e}");
    }
}
