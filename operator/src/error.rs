//! The one error type of the crate.

/// Everything the operator peer can refuse. No variant is ever produced by a NaN sneaking through:
/// singular poses and bad parameters are caught before they poison a number.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OperatorError {
    #[error("invalid parameter `{key}`: {problem}")]
    InvalidParameter { key: String, problem: String },
    #[error("the Omni is singular at theta = {theta:?} rad: {which}")]
    Singular { theta: [f64; 3], which: &'static str },
    #[error("the HIP point {point:?} m (device axes) is out of reach: {reason}")]
    Unreachable { point: [f64; 3], reason: String },
    #[error("the Omni's inertia M(theta) is not positive definite at theta = {theta:?} rad")]
    InertiaNotPositiveDefinite { theta: [f64; 3] },
    #[error("the Omni's integration produced a non-finite state at theta = {theta:?} rad")]
    NonFinite { theta: [f64; 3] },
}

impl OperatorError {
    pub(crate) fn invalid(key: impl Into<String>, problem: impl Into<String>) -> Self {
        OperatorError::InvalidParameter { key: key.into(), problem: problem.into() }
    }
}

/// Rejects NaN and infinities in a named parameter.
pub(crate) fn finite(key: &str, values: &[f64]) -> Result<(), OperatorError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(OperatorError::invalid(format!("{key}[{i}]"), "must be finite")),
    }
}

/// Rejects negative (and non-finite) values in a named parameter.
pub(crate) fn non_negative(key: &str, values: &[f64]) -> Result<(), OperatorError> {
    finite(key, values)?;
    match values.iter().position(|&v| v < 0.0) {
        None => Ok(()),
        Some(i) => Err(OperatorError::invalid(format!("{key}[{i}]"), "must be >= 0")),
    }
}

/// Rejects zero, negative and non-finite values in a named parameter.
pub(crate) fn positive(key: &str, values: &[f64]) -> Result<(), OperatorError> {
    finite(key, values)?;
    match values.iter().position(|&v| v <= 0.0) {
        None => Ok(()),
        Some(i) => Err(OperatorError::invalid(format!("{key}[{i}]"), "must be > 0")),
    }
}
