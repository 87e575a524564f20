//! Typed errors. Nothing in the crate panics on data; every refusal is one of these.

/// A parameter outside the range documented on [`crate::Params`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ConfigError {
    /// `rate_hz` not finite and positive.
    RateHz,
    /// `sigma_p0` not finite and positive.
    SigmaP0,
    /// `sigma_v0` not finite and positive.
    SigmaV0,
    /// `sigma_qp` negative or not finite.
    SigmaQp,
    /// `sigma_qv` negative or not finite.
    SigmaQv,
    /// `sigma0_ub` not finite and positive.
    Sigma0Ub,
    /// `sigma0_uu` not finite and positive.
    Sigma0Uu,
    /// `alpha` outside (0, 1].
    Alpha,
    /// `gamma` outside [0, 1].
    Gamma,
    /// `lambda_min` not positive or `lambda_max < lambda_min`.
    LambdaBounds,
    /// `eta` not finite and positive.
    Eta,
    /// `vb_tau` not finite and positive.
    VbTau,
    /// `vb_rho` outside (0, 1].
    VbRho,
    /// An iteration bound outside 1..=50, or a negative tolerance.
    Iterations,
    /// `mcc_sigma` not finite and positive.
    MccSigma,
    /// Range guards not positive, or min >= max.
    RangeGuards,
    /// `max_time_offset_s` negative or not finite.
    TimeOffset,
    /// A field of `RobustParams` is out of its stated range.
    Robust,
    /// `RobustParams::ici` is on in a build without the `ici` feature.
    IciNotCompiled,
    /// A field of `HeightParams` is negative or not finite.
    Height,
    /// `LocalParams::neighbour_timeout_s` not finite and positive.
    NeighbourTimeout,
    /// `LocalParams::ci_steps` outside 1..=64.
    CiSteps,
    /// The algorithm has no local-state form (local mode runs D-EKF,
    /// DG-AKF, DGCC-AKF and dgcc-robust; docs/algorithm.md "Local-state mode").
    NotInLocalMode,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ConfigError::RateHz => "rate_hz must be finite and positive",
            ConfigError::SigmaP0 => "sigma_p0 must be finite and positive",
            ConfigError::SigmaV0 => "sigma_v0 must be finite and positive",
            ConfigError::SigmaQp => "sigma_qp must be finite and not negative",
            ConfigError::SigmaQv => "sigma_qv must be finite and not negative",
            ConfigError::Sigma0Ub => "sigma0_ub must be finite and positive",
            ConfigError::Sigma0Uu => "sigma0_uu must be finite and positive",
            ConfigError::Alpha => "alpha must be in (0, 1]",
            ConfigError::Gamma => "gamma must be in [0, 1]",
            ConfigError::LambdaBounds => "lambda_min must be positive and at most lambda_max",
            ConfigError::Eta => "eta must be finite and positive",
            ConfigError::VbTau => "vb_tau must be finite and positive",
            ConfigError::VbRho => "vb_rho must be in (0, 1]",
            ConfigError::Iterations => {
                "iteration bounds must be in 1..=50, tolerances not negative"
            }
            ConfigError::MccSigma => "mcc_sigma must be finite and positive",
            ConfigError::RangeGuards => "range guards must be positive with min < max",
            ConfigError::TimeOffset => "max_time_offset_s must be finite and not negative",
            ConfigError::Robust => "a robust parameter is out of its stated range",
            ConfigError::IciNotCompiled => "ici needs dgcc-core's `ici` feature",
            ConfigError::Height => "a height-aid parameter is negative or not finite",
            ConfigError::NeighbourTimeout => "neighbour_timeout_s must be finite and positive",
            ConfigError::CiSteps => "ci_steps must be in 1..=64",
            ConfigError::NotInLocalMode => {
                "local mode runs d-ekf, dg-akf, dgcc-akf and dgcc-robust only"
            }
        })
    }
}

impl core::error::Error for ConfigError {}

/// Why a filter, site or step was refused. The filter state is untouched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of range.
    Config(ConfigError),
    /// More stations than the capacity `B`.
    TooManyStations,
    /// Fewer than one station, or the reference id is not a station.
    BadReference,
    /// A station or initial-state value is not finite.
    NonFiniteInput,
    /// The UAV index is not below `L`.
    UavOutOfRange,
    /// The initial state does not have one entry per UAV.
    InitialStateLength,
    /// S-EKF holds only its own UAV: it needs `L == 1`.
    SEkfNeedsOneUav,
    /// `predict` with a time or epoch that does not advance, or is not finite.
    TimeNotIncreasing,
    /// A step called out of the order predict -> update -> (message) -> fuse.
    OutOfOrder,
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Config(c) => write!(f, "parameter out of range: {c}"),
            Error::TooManyStations => f.write_str("more stations than the filter's capacity B"),
            Error::BadReference => f.write_str("no stations, or the reference is not a station"),
            Error::NonFiniteInput => f.write_str("non-finite station or initial-state value"),
            Error::UavOutOfRange => f.write_str("UAV index not below L"),
            Error::InitialStateLength => f.write_str("initial state needs one entry per UAV"),
            Error::SEkfNeedsOneUav => f.write_str("S-EKF holds only its own UAV (L = 1)"),
            Error::TimeNotIncreasing => f.write_str("epoch or time does not advance"),
            Error::OutOfOrder => f.write_str("step out of order: predict, update, fuse"),
        }
    }
}

impl core::error::Error for Error {}
