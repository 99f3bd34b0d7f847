//! Agreement of a model's muscle activity with measured EMG (docs/MODEL.md §14): Pearson's r,
//! and the largest cross-correlation over a window of time lags (r_max) with its lag.
//!
//! - Pearson r = Σ(aᵢ − ā)(bᵢ − b̄) / √(Σ(aᵢ − ā)² Σ(bᵢ − b̄)²), in [−1, 1].
//! - Lagged: for every integer lag k with |k·Δt| ≤ max_lag_s, r_k is Pearson's r of the
//!   overlapping parts, model[i + k] against measured[i]. **A positive lag means the model lags
//!   behind the measurement**: model(t + τ) ≈ measured(t) with τ = k·Δt > 0. r_max is the largest
//!   r_k (on a tie, the lag of smallest |k|, then the negative one). Each overlap must keep at least
//!   half the samples ([`MIN_OVERLAP_FRACTION`]), so that r_max is not the correlation of a short
//!   end piece.

use super::{check_at_least, check_finite, check_same_length, SignalError};

/// Fewest samples of a correlation.
pub const MIN_CORRELATION_SAMPLES: usize = 3;

/// Smallest overlap of the lagged parts, as a fraction of the samples.
pub const MIN_OVERLAP_FRACTION: f64 = 0.5;

/// The largest lagged correlation and its lag (s; positive: the model lags behind the measurement).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LaggedCorrelation {
    pub r_max: f64,
    pub lag_s: f64,
}

/// Pearson's r of `a` and `b` (two-pass: means first, then the centred sums).
///
/// Errors: unequal lengths, fewer than 3 samples, a non-finite sample, zero variance (names `a`
/// or `b`).
pub fn pearson_r(a: &[f64], b: &[f64]) -> Result<f64, SignalError> {
    pearson_named(a, "a", b, "b")
}

fn pearson_named(a: &[f64], name_a: &str, b: &[f64], name_b: &str) -> Result<f64, SignalError> {
    check_same_length(name_a, a.len(), name_b, b.len())?;
    check_at_least(name_a, a.len(), MIN_CORRELATION_SAMPLES)?;
    check_finite(name_a, a)?;
    check_finite(name_b, b)?;
    let n = a.len() as f64;
    let mean_a = a.iter().sum::<f64>() / n;
    let mean_b = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - mean_a, y - mean_b);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    // All samples equal ⇔ Σ(x − x̄)² = 0 (two-pass: exactly 0 for equal samples).
    if saa == 0.0 || a.iter().all(|&x| x == a[0]) {
        return Err(SignalError::ZeroVariance { what: name_a.into(), value: a[0] });
    }
    if sbb == 0.0 || b.iter().all(|&y| y == b[0]) {
        return Err(SignalError::ZeroVariance { what: name_b.into(), value: b[0] });
    }
    Ok((sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0))
}

/// r_max and its lag over |lag| ≤ `max_lag_s` (see the module notes for the sign of the lag and
/// the minimum overlap). `model` and `measured` are sampled at the same times, `sample_interval_s`
/// apart.
///
/// Errors: unequal lengths, fewer than 3 samples, a non-finite sample, `sample_interval_s` not
/// finite and > 0, `max_lag_s` not finite and ≥ 0, a window whose largest lag leaves fewer than
/// half the samples overlapping, zero variance of an overlapping part (names the signal and lag).
pub fn max_cross_correlation(
    model: &[f64],
    measured: &[f64],
    sample_interval_s: f64,
    max_lag_s: f64,
) -> Result<LaggedCorrelation, SignalError> {
    check_same_length("model", model.len(), "measured", measured.len())?;
    check_at_least("model", model.len(), MIN_CORRELATION_SAMPLES)?;
    check_finite("model", model)?;
    check_finite("measured", measured)?;
    if !(sample_interval_s.is_finite() && sample_interval_s > 0.0) {
        return Err(SignalError::InvalidParameter {
            name: "sample_interval_s".into(),
            value: sample_interval_s,
            expected: "a finite sample interval > 0 s".into(),
        });
    }
    if !(max_lag_s.is_finite() && max_lag_s >= 0.0) {
        return Err(SignalError::InvalidParameter {
            name: "max_lag_s".into(),
            value: max_lag_s,
            expected: "a finite lag window ≥ 0 s".into(),
        });
    }
    let n = model.len();
    // Lags up to max_lag_s, with a relative tolerance so that a window of exactly m samples
    // (e.g. 0.3 s at 0.1 s) includes lag m despite rounding.
    let max_k = (max_lag_s / sample_interval_s * (1.0 + 1e-12)).floor() as usize;
    let min_overlap = ((MIN_OVERLAP_FRACTION * n as f64).ceil() as usize).max(MIN_CORRELATION_SAMPLES);
    if max_k > n - min_overlap {
        let limit_s = (n - min_overlap) as f64 * sample_interval_s;
        return Err(SignalError::InvalidParameter {
            name: "max_lag_s".into(),
            value: max_lag_s,
            expected: format!(
                "at most {limit_s} s: every lag must leave at least {min_overlap} of the {n} samples overlapping (half)"
            ),
        });
    }
    let mut best: Option<(f64, i64)> = None;
    for k in -(max_k as i64)..=(max_k as i64) {
        let m = k.unsigned_abs() as usize;
        // model[i + k] against measured[i].
        let (part_model, part_measured) =
            if k >= 0 { (&model[m..], &measured[..n - m]) } else { (&model[..n - m], &measured[m..]) };
        let name_model = format!("model at lag {} s", k as f64 * sample_interval_s);
        let name_measured = format!("measured at lag {} s", k as f64 * sample_interval_s);
        let r = pearson_named(part_model, &name_model, part_measured, &name_measured)?;
        let better = match best {
            None => true,
            Some((r_best, k_best)) => r > r_best || (r == r_best && (k.abs(), k) < (k_best.abs(), k_best)),
        };
        if better {
            best = Some((r, k));
        }
    }
    let (r_max, k) = best.expect("at least lag 0 is tried");
    Ok(LaggedCorrelation { r_max, lag_s: k as f64 * sample_interval_s })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth, non-periodic test signal (no second lag at which it repeats).
    fn base(i: usize) -> f64 {
        let t = i as f64 * 0.01;
        (2.1 * t).sin() + 0.4 * (7.3 * t + 0.5).cos() + 0.3 * t * t
    }

    #[test]
    fn a_signal_with_itself_and_its_negative() {
        let a: Vec<f64> = (0..50).map(base).collect();
        let neg: Vec<f64> = a.iter().map(|x| -2.0 * x + 1.0).collect();
        assert!((pearson_r(&a, &a).unwrap() - 1.0).abs() < 1e-14);
        assert!((pearson_r(&a, &neg).unwrap() + 1.0).abs() < 1e-14);
    }

    #[test]
    fn a_hand_computed_case() {
        // a = (1, 2, 3, 4), b = (2, 1, 4, 3): means 2.5, 2.5; deviations (−1.5, −0.5, 0.5, 1.5)
        // and (−0.5, −1.5, 1.5, 0.5); Σab = 0.75 + 0.75 + 0.75 + 0.75 = 3, Σa² = Σb² = 5: r = 0.6.
        let r = pearson_r(&[1.0, 2.0, 3.0, 4.0], &[2.0, 1.0, 4.0, 3.0]).unwrap();
        assert!((r - 0.6).abs() < 1e-15, "{r}");
    }

    #[test]
    fn a_known_lag_is_recovered_exactly() {
        // measured[i] = g(i + m), model[i] = g(i): the model shows at i + m what was measured at
        // i, so it lags by +m samples; the overlap at lag m is identical (r = 1 to rounding).
        let n = 200;
        for &m in &[0usize, 1, 7, 23] {
            let measured: Vec<f64> = (0..n).map(|i| base(i + m)).collect();
            let model: Vec<f64> = (0..n).map(base).collect();
            let dt = 0.01;
            let c = max_cross_correlation(&model, &measured, dt, 0.3).unwrap();
            assert!((c.r_max - 1.0).abs() < 1e-12, "m = {m}: {c:?}");
            assert!((c.lag_s - m as f64 * dt).abs() < 1e-15, "m = {m}: {c:?}");
            // And the other way round: the model leads.
            let c = max_cross_correlation(&measured, &model, dt, 0.3).unwrap();
            assert!((c.r_max - 1.0).abs() < 1e-12 && (c.lag_s + m as f64 * dt).abs() < 1e-15, "m = {m}: {c:?}");
        }
    }

    #[test]
    fn a_lag_outside_the_window_is_not_found() {
        // The true lag (30 samples = 0.3 s) is outside a 0.1 s window: r_max < 1 at a lag ≤ 0.1 s.
        let measured: Vec<f64> = (0..200).map(|i| base(i + 30)).collect();
        let model: Vec<f64> = (0..200).map(base).collect();
        let c = max_cross_correlation(&model, &measured, 0.01, 0.1).unwrap();
        assert!(c.lag_s.abs() <= 0.1 + 1e-12 && c.r_max < 1.0 - 1e-6, "{c:?}");
        // The window of exactly 0.3 s includes the lag.
        let c = max_cross_correlation(&model, &measured, 0.01, 0.3).unwrap();
        assert!((c.lag_s - 0.3).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn bad_correlation_input_names_what_was_wrong() {
        let e = pearson_r(&[1.0, 2.0, 3.0], &[1.0, 2.0]).unwrap_err();
        assert!(matches!(e, SignalError::LengthMismatch { .. }), "{e}");
        let e = pearson_r(&[1.0, 2.0], &[1.0, 2.0]).unwrap_err();
        assert!(e.to_string().contains("at least 3"), "{e}");
        let e = pearson_r(&[1.0, 2.0, 3.0], &[0.2, 0.2, 0.2]).unwrap_err();
        assert_eq!(e, SignalError::ZeroVariance { what: "b".into(), value: 0.2 });
        let e = pearson_r(&[5.0, 5.0, 5.0], &[1.0, 2.0, 3.0]).unwrap_err();
        assert!(e.to_string().starts_with("a has zero variance"), "{e}");

        let x: Vec<f64> = (0..20).map(base).collect();
        // 20 samples: overlaps ≥ 10, so lags ≤ 10 samples = 0.1 s.
        assert!(max_cross_correlation(&x, &x, 0.01, 0.1).is_ok());
        let e = max_cross_correlation(&x, &x, 0.01, 0.11).unwrap_err();
        assert!(e.to_string().contains("at most 0.1 s") && e.to_string().contains("10 of the 20"), "{e}");
        assert!(max_cross_correlation(&x, &x, 0.0, 0.1).is_err());
        assert!(max_cross_correlation(&x, &x, 0.01, -0.1).is_err());
        // A measured signal flat at its start: zero variance of the overlap at some lag, named.
        let mut flat = x.clone();
        for v in flat.iter_mut().take(12) {
            *v = 0.0;
        }
        let e = max_cross_correlation(&x, &flat, 0.01, 0.1).unwrap_err();
        assert!(e.to_string().contains("measured at lag"), "{e}");
    }
}
