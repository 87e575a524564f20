//! The one error type of the statistics module.

/// Why a statistic could not be computed.
///
/// Every function of [`crate::stats`] validates its input and returns one of
/// these instead of panicking or silently returning NaN. `what` names the
/// argument (or quantity) that was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// The input has no values at all.
    #[error("{what}: empty input")]
    Empty {
        /// The rejected argument.
        what: &'static str,
    },
    /// The input has fewer values than the statistic needs.
    #[error("{what}: need at least {min} values, got {got}")]
    TooFew {
        /// The rejected argument.
        what: &'static str,
        /// The minimum number of values.
        min: usize,
        /// The number of values given.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}: non-finite value {value} at index {index}")]
    NonFinite {
        /// The rejected argument.
        what: &'static str,
        /// Index of the first offending value (flattened row-major for a
        /// matrix: `run * epochs + epoch`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A squared error (which must be `>= 0`) is negative.
    #[error("{what}: negative squared error {value} at index {index}")]
    Negative {
        /// The rejected argument.
        what: &'static str,
        /// Index of the first offending value (flattened row-major for a
        /// matrix: `run * epochs + epoch`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The rows of an `errors[run][epoch]` matrix differ in length.
    #[error("ragged matrix: row {row} has {got} epochs, row 0 has {expected}")]
    Ragged {
        /// The first row whose length differs from row 0.
        row: usize,
        /// The length of that row.
        got: usize,
        /// The length of row 0.
        expected: usize,
    },
    /// A period lists an epoch index the series does not have.
    #[error("epoch index {index} out of range: the series has {len} epochs")]
    EpochOutOfRange {
        /// The offending epoch index.
        index: usize,
        /// The number of epochs of the series.
        len: usize,
    },
    /// Two paired samples have different lengths.
    #[error("paired samples differ in length: {left} vs {right}")]
    LengthMismatch {
        /// Length of the first sample.
        left: usize,
        /// Length of the second sample.
        right: usize,
    },
    /// A parameter (percentile, confidence level, number of resamples...) is
    /// outside its domain.
    #[error("invalid parameter {what} = {value}: {expected}")]
    InvalidParameter {
        /// The parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Every paired difference is zero: the Wilcoxon signed-rank test has no
    /// observations left after dropping zeros (SciPy returns NaN here).
    #[error("wilcoxon: every difference is zero")]
    AllZeroDifferences,
    /// The bootstrap distribution lies entirely on one side of the observed
    /// statistic, so the BCa bias correction `z0` is infinite (SciPy returns
    /// NaN and a `DegenerateDataWarning` here).
    #[error("bca: degenerate bootstrap distribution (z0 is infinite)")]
    DegenerateBootstrap,
}

/// Returns `Err(NonFinite)` for the first NaN or infinite value of `xs`.
pub(crate) fn check_finite(what: &'static str, xs: &[f64]) -> Result<(), StatsError> {
    match xs.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StatsError::NonFinite {
            what,
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

/// Returns `Err(Empty)` for an empty slice, then checks finiteness.
pub(crate) fn check_nonempty_finite(what: &'static str, xs: &[f64]) -> Result<(), StatsError> {
    if xs.is_empty() {
        return Err(StatsError::Empty { what });
    }
    check_finite(what, xs)
}
