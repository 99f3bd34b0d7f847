//! Signal processing for measured motions (docs/MODEL.md §14): a bottom layer, like `geometry`,
//! that imports nothing from glenosim.
//!
//! - [`filter`]: the zero-lag low-pass Butterworth of biomechanics (Winter 2009, §3.4) and first
//!   and second derivatives by second-order finite differences on uniform or non-uniform times.
//! - [`work`]: muscle power (P = −v·F, shortening positive) and its positive and negative work
//!   per phase of a motion, phases split at a peak.
//! - [`agreement`]: Pearson r and the largest lagged cross-correlation r_max with its lag, for the
//!   agreement of model activity with measured EMG.
//!
//! Every function takes plain slices of samples and returns a [`SignalError`] (never a panic) on
//! bad input, naming the argument and what was expected.

pub mod agreement;
pub mod filter;
pub mod work;

pub use agreement::{max_cross_correlation, pearson_r, LaggedCorrelation};
pub use filter::{derivative, low_pass_zero_lag, second_derivative};
pub use work::{muscle_power_w, phases_split_at_peak, work_by_phase, Phase, PhaseWork};

/// Bad input to a signal function; each message says what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SignalError {
    #[error("{what} has {got} sample(s); at least {need} are needed")]
    TooFewSamples { what: String, got: usize, need: usize },
    #[error("{a} has {len_a} samples but {b} has {len_b}; they must have the same length")]
    LengthMismatch { a: String, len_a: usize, b: String, len_b: usize },
    #[error("{what}: sample {index} is {value}; every sample must be a finite number")]
    NonFinite { what: String, index: usize, value: f64 },
    #[error("{name} = {value}; expected {expected}")]
    InvalidParameter { name: String, value: f64, expected: String },
    #[error("times_s: sample {index} is {value} s, not after the previous sample ({previous} s); times must increase strictly")]
    TimesNotIncreasing { index: usize, previous: f64, value: f64 },
    #[error("{what} has zero variance (all samples equal {value}); a correlation needs a varying signal")]
    ZeroVariance { what: String, value: f64 },
    #[error("phase `{name}` runs {start_s} s to {end_s} s; expected start < end, both finite")]
    EmptyPhase { name: String, start_s: f64, end_s: f64 },
    #[error("phase `{name}` ({start_s} s to {end_s} s) is not inside the sampled times {first_s} s to {last_s} s")]
    PhaseOutsideSamples { name: String, start_s: f64, end_s: f64, first_s: f64, last_s: f64 },
    #[error("the maximum of {what} is at its {which} sample (t = {time_s} s), so phase `{empty}` would be empty")]
    PeakAtEnd { what: String, which: &'static str, time_s: f64, empty: String },
}

/// Error unless every sample of `values` is finite.
pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<(), SignalError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(SignalError::NonFinite { what: what.to_string(), index, value: values[index] }),
        None => Ok(()),
    }
}

/// Error unless `a` and `b` have the same length.
pub(crate) fn check_same_length(a: &str, len_a: usize, b: &str, len_b: usize) -> Result<(), SignalError> {
    if len_a == len_b {
        Ok(())
    } else {
        Err(SignalError::LengthMismatch { a: a.to_string(), len_a, b: b.to_string(), len_b })
    }
}

/// Error unless there are at least `need` samples.
pub(crate) fn check_at_least(what: &str, got: usize, need: usize) -> Result<(), SignalError> {
    if got >= need {
        Ok(())
    } else {
        Err(SignalError::TooFewSamples { what: what.to_string(), got, need })
    }
}

/// Error unless the times are finite and strictly increasing.
pub(crate) fn check_times(times_s: &[f64]) -> Result<(), SignalError> {
    check_finite("times_s", times_s)?;
    for (index, w) in times_s.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(SignalError::TimesNotIncreasing { index: index + 1, previous: w[0], value: w[1] });
        }
    }
    Ok(())
}
