//! The core's one error type.
//!
//! Every fallible operation in `bekker-env-core` returns [`CoreError`]. The Python bindings map each
//! variant onto one exception class (config and input errors become `ValueError` subclasses), so the
//! variants are split by *what the user did wrong*, not by where in the code it was noticed.

use std::fmt;

/// Result alias used throughout the core.
pub type Result<T> = std::result::Result<T, CoreError>;

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A configuration field is out of its allowed range or inconsistent with another field.
    /// `field` is the field's path (for example `soil.friction_angle_deg`).
    #[error("invalid config field `{field}`: {reason}")]
    InvalidConfig {
        /// Path of the offending field.
        field: String,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// A configuration document could not be parsed (syntax, unknown field, wrong type).
    #[error("could not parse config: {0}")]
    ConfigParse(String),
    /// A call argument (not a config field) is invalid: NaN, out of the model's domain, wrong length.
    #[error("invalid argument `{argument}`: {reason}")]
    InvalidInput {
        /// Name of the argument as the caller knows it.
        argument: &'static str,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// The static single-wheel problem has no solution: even at the deepest admissible sinkage
    /// (z = r, entry angle 90°) the soil carries less than the requested load.
    #[error(
        "no sinkage below the wheel radius carries a load of {load_n} N at slip {slip}: \
         the most this soil carries at full sinkage (z = r) is {capacity_n:.6} N"
    )]
    LoadExceedsCapacity {
        /// Requested vertical load, N.
        load_n: f64,
        /// Slip ratio at which the load was requested.
        slip: f64,
        /// Load carried at z = r, N.
        capacity_n: f64,
    },
    /// An iterative solver did not converge (should not happen; reported rather than hidden).
    #[error("{solver} did not converge after {iterations} iterations")]
    NoConvergence {
        /// Which solver.
        solver: &'static str,
        /// Iterations spent.
        iterations: usize,
    },
    /// The simulation left its valid domain (a non-finite or runaway state, a singular system).
    /// The state is left as it was before the failing step.
    #[error("simulation diverged at t = {time_s:.4} s: {reason}")]
    Diverged {
        /// Simulated time of the failing step, s.
        time_s: f64,
        /// What was detected.
        reason: String,
    },
    /// A long call was cancelled (the Python bindings cancel one when a signal handler raises,
    /// e.g. Ctrl-C's `KeyboardInterrupt`). Nothing it would have returned is kept.
    #[error("interrupted")]
    Interrupted,
    /// An error at one element of a batch call; `index` is the flat (C-order) element index.
    #[error("at element {index}: {source}")]
    AtIndex {
        /// Flat index of the failing element.
        index: usize,
        /// The element's error.
        source: Box<CoreError>,
    },
}

impl CoreError {
    /// Shorthand for [`CoreError::InvalidConfig`].
    pub fn config(field: impl Into<String>, reason: impl fmt::Display) -> Self {
        Self::InvalidConfig {
            field: field.into(),
            reason: reason.to_string(),
        }
    }

    /// Shorthand for [`CoreError::InvalidInput`].
    pub fn input(argument: &'static str, reason: impl fmt::Display) -> Self {
        Self::InvalidInput {
            argument,
            reason: reason.to_string(),
        }
    }

    /// Wraps `self` with the index of the batch element it belongs to.
    #[must_use]
    pub fn at_index(self, index: usize) -> Self {
        Self::AtIndex {
            index,
            source: Box::new(self),
        }
    }

    /// The error underneath any [`CoreError::AtIndex`] wrappers.
    pub fn innermost(&self) -> &CoreError {
        match self {
            Self::AtIndex { source, .. } => source.innermost(),
            other => other,
        }
    }
}

/// Checks that a config field is finite and inside `[lo, hi]` (closed at both ends when the flags
/// say so), naming the field and the allowed range in the error.
pub(crate) fn check_range(
    field: &str,
    value: f64,
    lo: f64,
    lo_closed: bool,
    hi: f64,
    hi_closed: bool,
) -> Result<()> {
    let above = if lo_closed { value >= lo } else { value > lo };
    let below = if hi_closed { value <= hi } else { value < hi };
    if value.is_finite() && above && below {
        Ok(())
    } else {
        // Tiny and huge values in scientific notation (5e-324, not 324 digits).
        let value = if value != 0.0 && !(1e-6..1e15).contains(&value.abs()) {
            format!("{value:e}")
        } else {
            format!("{value}")
        };
        Err(CoreError::config(
            field,
            format!(
                "{value} is out of range: allowed {}{lo}, {hi}{}",
                if lo_closed { '[' } else { '(' },
                if hi_closed { ']' } else { ')' },
            ),
        ))
    }
}
