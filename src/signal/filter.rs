//! Zero-lag low-pass filtering and differentiation of sampled signals (docs/MODEL.md §14).
//!
//! The filter is the one biomechanics uses for kinematics before differentiating (Winter,
//! Biomechanics and Motor Control of Human Movement, 4th ed. 2009, §3.4): a 2nd-order low-pass
//! Butterworth run forward and then backward over the samples, so that the phase lags cancel
//! (zero lag) and the magnitudes multiply (4th order overall).
//!
//! - **Design.** Analog prototype H(s) = Ω_c² / (s² + √2 Ω_c s + Ω_c²), mapped to the digital
//!   filter by the bilinear transform s = (1 − z⁻¹)/(1 + z⁻¹), which takes the analog frequency
//!   Ω = tan(π f / f_s) to the digital frequency f (pre-warping).
//! - **Double-pass correction.** One pass has |H|² = 1/(1 + (Ω/Ω_c)⁴); the forward and backward
//!   passes together have gain G(f) = |H|² (zero phase). G = 1/√2 (−3 dB) where
//!   (Ω/Ω_c)⁴ = √2 − 1, so the prototype's cut-off is placed at Ω_c = tan(π f_c / f_s) / C with
//!   C = (√2 − 1)^(1/4) = 0.802 (Winter's correction factor for one forward + backward pass), and
//!   the overall −3 dB point is exactly at the requested f_c. Winter applies C to f_c before
//!   warping (f_c / C, then tan); applying it to the warped frequency, as here, is exact at every
//!   f_c < f_s/2 and equal to Winter's to first order in f_c/f_s.
//! - **Overall gain**: G(f) = 1 / (1 + (tan(π f / f_s) / Ω_c)⁴) = 1 / (1 + (√2 − 1)·(tan(π f/f_s) / tan(π f_c/f_s))⁴).
//! - **Ends.** Each end is padded by odd (point) reflection about its end sample,
//!   x₋ᵢ = 2x₀ − xᵢ, so that a constant and a ramp continue unchanged into the pad; each pass starts
//!   in the steady state of a constant equal to its first padded sample. The pad is long enough for
//!   the start transient to decay by 10⁻⁹ (r^pad ≤ 10⁻⁹, r the modulus of the filter's poles), or
//!   the whole signal less its end sample if that is shorter.
//!
//! Derivatives are the derivatives of the Lagrange polynomial through neighbouring samples
//! (weights by Fornberg's algorithm, 1988), so they hold on non-uniform times and are exact on
//! quadratics.

use super::{check_at_least, check_finite, check_same_length, check_times, SignalError};

/// Winter's (2009, §3.4) correction factor for one forward and one backward pass of a
/// 2nd-order Butterworth: C = (2^(1/2) − 1)^(1/4) ≈ 0.802.
pub fn double_pass_correction() -> f64 {
    (2f64.sqrt() - 1.0).powf(0.25)
}

/// Fewest samples [`low_pass_zero_lag`] accepts.
pub const MIN_FILTER_SAMPLES: usize = 4;

/// Decay of each pass's start transient over the pad (see the module notes).
const PAD_DECAY: f64 = 1e-9;

/// One 2nd-order section y_n = b₀x_n + b₁x_{n−1} + b₂x_{n−2} − a₁y_{n−1} − a₂y_{n−2}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    pub a: [f64; 2],
}

impl Biquad {
    /// The bilinear-transformed 2nd-order Butterworth low-pass with pre-warped prototype cut-off
    /// Ω_c (dimensionless, tan of half the digital angular frequency):
    /// with D = 1 + √2Ω_c + Ω_c², b = Ω_c²(1, 2, 1)/D, a₁ = 2(Ω_c² − 1)/D, a₂ = (1 − √2Ω_c + Ω_c²)/D.
    pub fn butterworth_low_pass(omega_c: f64) -> Self {
        let k = std::f64::consts::SQRT_2 * omega_c;
        let w2 = omega_c * omega_c;
        let d = 1.0 + k + w2;
        let b0 = w2 / d;
        Biquad { b: [b0, 2.0 * b0, b0], a: [2.0 * (w2 - 1.0) / d, (1.0 - k + w2) / d] }
    }

    /// Modulus of the poles (the two roots of z² + a₁z + a₂ are complex conjugates for a
    /// Butterworth, so |z|² = a₂).
    pub fn pole_modulus(&self) -> f64 {
        self.a[1].sqrt()
    }

    /// Filters in place, starting in the steady state of a constant input equal to `x[0]`
    /// (unit DC gain: b₀ + b₁ + b₂ = 1 + a₁ + a₂).
    fn run(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        for v in x.iter_mut() {
            let x0 = *v;
            let y0 = self.b[0] * x0 + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            x2 = x1;
            x1 = x0;
            y2 = y1;
            y1 = y0;
            *v = y0;
        }
    }
}

/// The filter [`low_pass_zero_lag`] uses at this sample rate and cut-off (checked).
pub fn zero_lag_section(sample_rate_hz: f64, cutoff_hz: f64) -> Result<Biquad, SignalError> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(SignalError::InvalidParameter {
            name: "sample_rate_hz".into(),
            value: sample_rate_hz,
            expected: "a finite sample rate > 0 Hz".into(),
        });
    }
    let nyquist_hz = 0.5 * sample_rate_hz;
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist_hz) {
        return Err(SignalError::InvalidParameter {
            name: "cutoff_hz".into(),
            value: cutoff_hz,
            expected: format!("a cut-off > 0 Hz and below the Nyquist frequency {nyquist_hz} Hz"),
        });
    }
    let omega_c = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan() / double_pass_correction();
    Ok(Biquad::butterworth_low_pass(omega_c))
}

/// The overall gain of [`low_pass_zero_lag`] at frequency `f_hz` (0 ≤ f < f_s/2):
/// G(f) = 1 / (1 + (√2 − 1)·(tan(πf/f_s) / tan(πf_c/f_s))⁴), the square of one pass's magnitude.
pub fn zero_lag_gain(f_hz: f64, sample_rate_hz: f64, cutoff_hz: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let ratio = (pi * f_hz / sample_rate_hz).tan() / (pi * cutoff_hz / sample_rate_hz).tan();
    1.0 / (1.0 + (2f64.sqrt() - 1.0) * ratio.powi(4))
}

/// Zero-lag 4th-order low-pass (a 2nd-order Butterworth forward and backward, cut-off corrected
/// for the double pass so that the overall −3 dB point is `cutoff_hz`; Winter 2009, §3.4), ends
/// padded by odd reflection. See the module notes for the design and the gain G(f).
///
/// Errors: sample rate not finite or ≤ 0; cut-off ≤ 0 or ≥ Nyquist; fewer than
/// [`MIN_FILTER_SAMPLES`] samples; a non-finite sample (its index).
pub fn low_pass_zero_lag(samples: &[f64], sample_rate_hz: f64, cutoff_hz: f64) -> Result<Vec<f64>, SignalError> {
    let section = zero_lag_section(sample_rate_hz, cutoff_hz)?;
    check_at_least("samples", samples.len(), MIN_FILTER_SAMPLES)?;
    check_finite("samples", samples)?;
    let n = samples.len();
    let wanted = (PAD_DECAY.ln() / section.pole_modulus().ln()).ceil();
    let pad = if wanted.is_finite() && wanted >= 1.0 { (wanted as usize).min(n - 1) } else { n - 1 };

    // Odd reflection about each end sample: x₋ᵢ = 2x₀ − xᵢ, x_{n−1+i} = 2x_{n−1} − x_{n−1−i}.
    let (first, last) = (samples[0], samples[n - 1]);
    let mut x: Vec<f64> = Vec::with_capacity(n + 2 * pad);
    x.extend((1..=pad).rev().map(|i| 2.0 * first - samples[i]));
    x.extend_from_slice(samples);
    x.extend((1..=pad).map(|i| 2.0 * last - samples[n - 1 - i]));

    section.run(&mut x);
    x.reverse();
    section.run(&mut x);
    x.reverse();
    Ok(x[pad..pad + n].to_vec())
}

/// Weights c[j][k] of f(x_j) in the k-th derivative at `z` of the polynomial through the
/// nodes `x` (k = 0..=m); Fornberg, Math. Comp. 51:699 (1988), in the form of his 1998 SIAM
/// Review note.
fn fornberg_weights(z: f64, x: &[f64], m: usize) -> Vec<Vec<f64>> {
    let n = x.len();
    let mut c = vec![vec![0.0; m + 1]; n];
    let mut c1 = 1.0;
    let mut c4 = x[0] - z;
    c[0][0] = 1.0;
    for i in 1..n {
        let mn = i.min(m);
        let mut c2 = 1.0;
        let c5 = c4;
        c4 = x[i] - z;
        for j in 0..i {
            let c3 = x[i] - x[j];
            c2 *= c3;
            if j == i - 1 {
                for k in (1..=mn).rev() {
                    c[i][k] = c1 * (k as f64 * c[i - 1][k - 1] - c5 * c[i - 1][k]) / c2;
                }
                c[i][0] = -c1 * c5 * c[i - 1][0] / c2;
            }
            for k in (1..=mn).rev() {
                c[j][k] = (c4 * c[j][k] - k as f64 * c[j][k - 1]) / c3;
            }
            c[j][0] = c4 * c[j][0] / c3;
        }
        c1 = c2;
    }
    c
}

/// The `order`-th derivative at every sample from the polynomial through a stencil of
/// `stencil` neighbouring samples (centred inside, shifted one-sided at the ends).
fn differentiate(times_s: &[f64], values: &[f64], order: usize, stencil: usize, ends: usize) -> Vec<f64> {
    let n = times_s.len();
    (0..n)
        .map(|i| {
            let (lo, len) = if i == 0 {
                (0, ends)
            } else if i == n - 1 {
                (n - ends, ends)
            } else {
                (i - stencil / 2, stencil)
            };
            let w = fornberg_weights(times_s[i], &times_s[lo..lo + len], order);
            (0..len).map(|j| w[j][order] * values[lo + j]).sum()
        })
        .collect()
}

fn check_series(times_s: &[f64], values: &[f64], need: usize) -> Result<(), SignalError> {
    check_same_length("times_s", times_s.len(), "values", values.len())?;
    check_at_least("values", values.len(), need)?;
    check_times(times_s)?;
    check_finite("values", values)
}

/// First derivative dv/dt at every sample: inside, the derivative of the parabola through samples
/// i−1, i, i+1 (with h₁ = tᵢ − tᵢ₋₁, h₂ = tᵢ₊₁ − tᵢ:
/// f′ᵢ ≈ [−h₂/(h₁(h₁+h₂))] fᵢ₋₁ + [(h₂−h₁)/(h₁h₂)] fᵢ + [h₁/(h₂(h₁+h₂))] fᵢ₊₁, error h₁h₂ f‴/6);
/// at each end the one-sided parabola through the end sample and its two neighbours (uniform:
/// (−3f₀ + 4f₁ − f₂)/(2h), error h² f‴/3). Second order everywhere, exact on quadratics.
///
/// Errors: unequal lengths, fewer than 3 samples, times not finite or not strictly increasing,
/// a non-finite value.
pub fn derivative(times_s: &[f64], values: &[f64]) -> Result<Vec<f64>, SignalError> {
    check_series(times_s, values, 3)?;
    Ok(differentiate(times_s, values, 1, 3, 3))
}

/// Second derivative d²v/dt² at every sample: inside, the second derivative of the parabola
/// through samples i−1, i, i+1 (uniform: (fᵢ₋₁ − 2fᵢ + fᵢ₊₁)/h², error h² f⁗/12; on non-uniform
/// times the error is (h₂ − h₁) f‴/3 + O(h²)); at each end the one-sided cubic through the end
/// sample and its three neighbours (uniform: (2f₀ − 5f₁ + 4f₂ − f₃)/h², error 11h² f⁗/12).
/// Exact on quadratics (on cubics at uniform times).
///
/// Errors: as [`derivative`], with at least 4 samples.
pub fn second_derivative(times_s: &[f64], values: &[f64]) -> Result<Vec<f64>, SignalError> {
    check_series(times_s, values, 4)?;
    Ok(differentiate(times_s, values, 2, 3, 4))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Amplitude of the least-squares fit A sin(ωt) + B cos(ωt) to y over samples `range`.
    fn fitted_amplitude(y: &[f64], omega_per_sample: f64, range: std::ops::Range<usize>) -> f64 {
        let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in range {
            let (s, c) = (omega_per_sample * i as f64).sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            ys += y[i] * s;
            yc += y[i] * c;
        }
        let det = ss * cc - sc * sc;
        let a = (ys * cc - yc * sc) / det;
        let b = (yc * ss - ys * sc) / det;
        a.hypot(b)
    }

    #[test]
    fn correction_factor_is_winters_0_802() {
        // Winter 2009, §3.4: C = 0.802 to three digits.
        assert!((double_pass_correction() - 0.802).abs() < 5e-4, "{}", double_pass_correction());
        assert!((zero_lag_gain(6.0, 100.0, 6.0) - 0.5f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn gain_on_long_sines_matches_the_double_pass_butterworth() {
        // The bilinear transform maps the prototype exactly, so in the steady state the output of
        // a sine is the sine times G(f) = 1/(1 + (√2−1)(tan(πf/fs)/tan(πfc/fs))⁴). The samples
        // used for the fit lie ≥ 2000 samples from either end; the start transients decay as
        // rⁿ with r = the pole modulus (0.72 at fc/fs = 0.06), so r²⁰⁰⁰ < 10⁻²⁸⁰, and what is
        // left is rounding in ~10⁴ recursions of unit-size numbers (~10⁻¹²): tolerance 10⁻⁹.
        let (fs, fc) = (100.0, 6.0);
        let n = 6000;
        for &f in &[0.5, 2.0, 4.5, 6.0, 8.0, 12.0, 20.0] {
            let w = 2.0 * PI * f / fs;
            let x: Vec<f64> = (0..n).map(|i| (w * i as f64).sin()).collect();
            let y = low_pass_zero_lag(&x, fs, fc).unwrap();
            let gain = fitted_amplitude(&y, w, 2000..4000);
            let expected = zero_lag_gain(f, fs, fc);
            assert!((gain - expected).abs() < 1e-9, "f = {f} Hz: gain {gain}, analytic {expected}");
        }
        assert!(zero_lag_section(fs, fc).unwrap().pole_modulus() < 0.75);
    }

    #[test]
    fn zero_phase_a_filtered_sine_peaks_where_the_input_does() {
        // Zero lag: the steady-state output is G(f)·sin(ωt) with no phase shift, so sample by
        // sample it equals G(f) times the input (same 10⁻⁹ argument as the gain test).
        let (fs, fc, f) = (200.0, 10.0, 7.0);
        let w = 2.0 * PI * f / fs;
        let x: Vec<f64> = (0..4000).map(|i| (w * i as f64).sin()).collect();
        let y = low_pass_zero_lag(&x, fs, fc).unwrap();
        let g = zero_lag_gain(f, fs, fc);
        for i in 1000..3000 {
            assert!((y[i] - g * x[i]).abs() < 1e-9, "sample {i}: {} vs {}", y[i], g * x[i]);
        }
    }

    #[test]
    fn constant_and_ramp_pass_unchanged() {
        // A constant is the steady state of each pass from its first sample: exact to rounding
        // everywhere. A ramp continues as a ramp into the odd-reflected pads; each pass's start
        // transient has decayed by r^pad ≤ 10⁻⁹ before the first real sample, and the lag of the
        // forward pass is undone by the backward pass, so the ramp comes back to 10⁻⁹ of its
        // range (rounding ~10⁻¹³).
        let (fs, fc) = (100.0, 5.0);
        let constant = vec![3.25; 300];
        for (y, x) in low_pass_zero_lag(&constant, fs, fc).unwrap().iter().zip(&constant) {
            assert!((y - x).abs() < 1e-12);
        }
        let ramp: Vec<f64> = (0..300).map(|i| 2.0 + 0.5 * i as f64 / fs).collect();
        let y = low_pass_zero_lag(&ramp, fs, fc).unwrap();
        let range = ramp[299] - ramp[0];
        for i in 0..300 {
            assert!((y[i] - ramp[i]).abs() < 1e-8 * range, "sample {i}: {} vs {}", y[i], ramp[i]);
        }
    }

    #[test]
    fn noise_at_nyquist_is_removed_and_a_slow_signal_kept() {
        // A 1 Hz sine plus an alternating ±0.1 at the Nyquist frequency, where the numerator
        // (1 + z⁻¹)² of each pass vanishes (G = 0): in the steady state the output is the slow
        // sine times G(1 Hz) = 0.99970. The odd reflection about a noisy end sample puts a step
        // of ≤ 0.2 into each pad, whose response decays as rⁿ (r = 0.72 here): below 10⁻⁹ from
        // 70 samples on, the tolerance away from the ends.
        let (fs, fc) = (100.0, 6.0);
        let slow = |i: usize| (2.0 * PI * 1.0 * i as f64 / fs).sin();
        let x: Vec<f64> = (0..1000).map(|i| slow(i) + if i % 2 == 0 { 0.1 } else { -0.1 }).collect();
        let y = low_pass_zero_lag(&x, fs, fc).unwrap();
        let g = zero_lag_gain(1.0, fs, fc);
        assert!((g - 0.9997).abs() < 1e-4, "{g}");
        for i in 100..900 {
            assert!((y[i] - g * slow(i)).abs() < 1e-9, "sample {i}: {} vs {}", y[i], g * slow(i));
        }
    }

    #[test]
    fn bad_filter_input_is_an_error_naming_it() {
        let x = vec![0.0; 10];
        let e = low_pass_zero_lag(&x, 100.0, 50.0).unwrap_err();
        assert!(e.to_string().contains("cutoff_hz") && e.to_string().contains("Nyquist frequency 50 Hz"), "{e}");
        assert!(low_pass_zero_lag(&x, 100.0, 0.0).is_err());
        assert!(low_pass_zero_lag(&x, 100.0, -1.0).is_err());
        let e = low_pass_zero_lag(&x, 0.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("sample_rate_hz"), "{e}");
        assert!(low_pass_zero_lag(&x, f64::NAN, 1.0).is_err());
        let e = low_pass_zero_lag(&[1.0, 2.0, 3.0], 100.0, 6.0).unwrap_err();
        assert_eq!(e, SignalError::TooFewSamples { what: "samples".into(), got: 3, need: 4 });
        let mut y = vec![1.0; 10];
        y[7] = f64::NAN;
        let e = low_pass_zero_lag(&y, 100.0, 6.0).unwrap_err();
        assert!(matches!(e, SignalError::NonFinite { index: 7, .. }), "{e}");
        assert!(e.to_string().contains("sample 7"), "{e}");
    }

    #[test]
    fn short_signals_reflect_the_whole_signal() {
        // Fewer samples than the pad wants: the pad is n − 1 samples; a constant still passes.
        let y = low_pass_zero_lag(&[1.0, 1.0, 1.0, 1.0], 100.0, 1.0).unwrap();
        assert!(y.iter().all(|v| (v - 1.0).abs() < 1e-12), "{y:?}");
    }

    #[test]
    fn derivative_of_a_sine_is_within_the_truncation_bound() {
        // Central: error = h²f‴(ξ)/6 ≤ ω³h²/6; one-sided ends: h²f‴/3 ≤ ω³h²/3. Rounding adds
        // ~ε|f|/h ≈ 10⁻¹⁴.
        let (omega, h) = (2.0 * PI * 1.5, 0.01);
        let t: Vec<f64> = (0..200).map(|i| 0.3 + i as f64 * h).collect();
        let v: Vec<f64> = t.iter().map(|t| (omega * t).sin()).collect();
        let d = derivative(&t, &v).unwrap();
        let bound_inside = omega.powi(3) * h * h / 6.0;
        for i in 0..t.len() {
            let exact = omega * (omega * t[i]).cos();
            let bound = if i == 0 || i == t.len() - 1 { 2.0 * bound_inside } else { bound_inside };
            assert!((d[i] - exact).abs() <= bound + 1e-12, "sample {i}: {} vs {exact}", d[i]);
        }
        // The bound is not loose by orders of magnitude: the largest error inside is near it.
        let worst = (1..t.len() - 1).map(|i| (d[i] - omega * (omega * t[i]).cos()).abs()).fold(0.0, f64::max);
        assert!(worst > 0.9 * bound_inside, "{worst} vs {bound_inside}");
    }

    #[test]
    fn second_derivative_of_a_sine_is_within_the_truncation_bound() {
        // Central: h²f⁗/12 ≤ ω⁴h²/12; ends (4-point one-sided): 11h²f⁗/12 ≤ 11ω⁴h²/12; rounding
        // ~4ε|f|/h² ≈ 10⁻¹¹.
        let (omega, h) = (2.0 * PI, 0.005);
        let t: Vec<f64> = (0..300).map(|i| i as f64 * h).collect();
        let v: Vec<f64> = t.iter().map(|t| (omega * t).sin()).collect();
        let d2 = second_derivative(&t, &v).unwrap();
        let inside = omega.powi(4) * h * h / 12.0;
        for i in 0..t.len() {
            let exact = -omega * omega * (omega * t[i]).sin();
            let bound = if i == 0 || i == t.len() - 1 { 11.0 * inside } else { inside };
            assert!((d2[i] - exact).abs() <= bound + 1e-9, "sample {i}: {} vs {exact}", d2[i]);
        }
    }

    #[test]
    fn derivatives_are_exact_on_quadratics_at_non_uniform_times() {
        // A parabola is its own interpolating polynomial: exact up to rounding (10⁻¹⁰ at these
        // spacings of 0.01–0.1 s and values ~10).
        let t = [0.0, 0.1, 0.13, 0.3, 0.31, 0.5, 0.72, 0.8];
        let f = |t: f64| 3.0 - 2.0 * t + 4.5 * t * t;
        let v: Vec<f64> = t.iter().map(|&t| f(t)).collect();
        let d = derivative(&t, &v).unwrap();
        let d2 = second_derivative(&t, &v).unwrap();
        for i in 0..t.len() {
            assert!((d[i] - (-2.0 + 9.0 * t[i])).abs() < 1e-10, "f′ at {i}: {}", d[i]);
            assert!((d2[i] - 9.0).abs() < 1e-9, "f″ at {i}: {}", d2[i]);
        }
        // Uniform times: the second derivative is exact on cubics too (ends by the 4-point cubic,
        // inside by symmetry).
        let tu: Vec<f64> = (0..8).map(|i| i as f64 * 0.1).collect();
        let cubic: Vec<f64> = tu.iter().map(|t| t * t * t).collect();
        for (i, v) in second_derivative(&tu, &cubic).unwrap().iter().enumerate() {
            assert!((v - 6.0 * tu[i]).abs() < 1e-9, "{i}: {v}");
        }
    }

    #[test]
    fn bad_derivative_input_is_an_error() {
        let e = derivative(&[0.0, 0.1, 0.1], &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(e, SignalError::TimesNotIncreasing { index: 2, previous: 0.1, value: 0.1 });
        let e = derivative(&[0.0, 0.1], &[1.0, 2.0]).unwrap_err();
        assert!(matches!(e, SignalError::TooFewSamples { need: 3, .. }), "{e}");
        let e = derivative(&[0.0, 0.1, 0.2], &[1.0, 2.0]).unwrap_err();
        assert!(e.to_string().contains("times_s has 3 samples but values has 2"), "{e}");
        let e = second_derivative(&[0.0, 0.1, 0.2], &[1.0, 2.0, 3.0]).unwrap_err();
        assert!(matches!(e, SignalError::TooFewSamples { need: 4, .. }), "{e}");
        let e = derivative(&[0.0, 0.1, 0.2], &[1.0, f64::INFINITY, 3.0]).unwrap_err();
        assert!(matches!(e, SignalError::NonFinite { index: 1, .. }), "{e}");
    }
}
