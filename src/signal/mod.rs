//! TEMPORARY stand-in for the `signal` module being built on branch `signal` (same API); replaced
//! by it at the merge. Low-pass filtering and differentiation of sampled signals, muscle power and
//! work per phase.

pub mod filter;
pub mod work;

/// A signal that cannot be processed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SignalError(pub String);
