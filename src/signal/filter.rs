//! TEMPORARY stand-in (see `signal`): zero-lag Butterworth low-pass and central differences.

use super::SignalError;

/// 2nd-order Butterworth low-pass run forward and backward, cut-off corrected for the two passes.
pub fn low_pass_zero_lag(samples: &[f64], sample_rate_hz: f64, cutoff_hz: f64) -> Result<Vec<f64>, SignalError> {
    if samples.len() < 4 || !(cutoff_hz > 0.0 && cutoff_hz < sample_rate_hz / 2.0) {
        return Err(SignalError(format!("cannot filter {} samples at {sample_rate_hz} Hz with cut-off {cutoff_hz} Hz", samples.len())));
    }
    let c = 1.0 / (2f64.sqrt() - 1.0).sqrt().powf(0.5);
    let wc = (std::f64::consts::PI * cutoff_hz * c / sample_rate_hz).tan();
    let k1 = 2f64.sqrt() * wc;
    let k2 = wc * wc;
    let a0 = k2 / (1.0 + k1 + k2);
    let (a1, a2) = (2.0 * a0, a0);
    let k3 = 2.0 * a0 / k2;
    let (b1, b2) = (-2.0 * a0 + k3, 1.0 - 2.0 * a0 - k3);
    let pass = |x: &[f64]| {
        let mut y = x.to_vec();
        for i in 2..x.len() {
            y[i] = a0 * x[i] + a1 * x[i - 1] + a2 * x[i - 2] + b1 * y[i - 1] + b2 * y[i - 2];
        }
        y
    };
    let mut y = pass(samples);
    y.reverse();
    let mut z = pass(&y);
    z.reverse();
    Ok(z)
}

/// dy/dt by central differences (one-sided at the ends).
pub fn derivative(times_s: &[f64], values: &[f64]) -> Result<Vec<f64>, SignalError> {
    let n = values.len();
    if n < 2 || times_s.len() != n {
        return Err(SignalError("derivative needs two samples and one time per value".into()));
    }
    Ok((0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (values[b] - values[a]) / (times_s[b] - times_s[a])
        })
        .collect())
}

/// d²y/dt².
pub fn second_derivative(times_s: &[f64], values: &[f64]) -> Result<Vec<f64>, SignalError> {
    derivative(times_s, &derivative(times_s, values)?)
}
