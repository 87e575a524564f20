//! Algorithms (spec §7) and their parameters (spec §8).
//!
//! The eight algorithms are configurations of one filter: [`Algorithm::variant`]
//! is the ablation table of §7 as switches.

use crate::error::ConfigError;
use crate::real::Real;

/// The eight algorithms of spec §7.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Algorithm {
    /// Single-UAV EKF: own 6-state, U-B rows only, fixed R, no fusion.
    SEkf,
    /// Distributed EKF: cooperative, fixed R.
    DEkf,
    /// Distributed AKF with one (unified) adaptive group.
    DAkf,
    /// D-AKF with CI compensation (lambda).
    DccAkf,
    /// Distributed AKF with grouped (U-U / U-B) adaptation.
    DgAkf,
    /// Grouped adaptation with CI compensation: the paper's filter.
    DgccAkf,
    /// Variational-Bayes AKF (Huang et al. 2018) as the local update.
    Vbakf,
    /// Maximum-correntropy EKF (Chen et al. 2017) as the local update.
    MccEkf,
}

/// How the observation noise R of the Kalman update is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NoiseModel {
    /// The structured R0 of §4 with the a-priori variances.
    Fixed,
    /// One adaptive group over all observations (§5.1, unified layout).
    Unified {
        /// Use the bounded lambda of eq. 29-30 (DCC-AKF) instead of 1.
        compensate: bool,
    },
    /// Two adaptive groups, U-U and U-B (§5.1, grouped layout).
    Grouped {
        /// Use the bounded lambda of eq. 29-30 (DGCC-AKF) instead of 1.
        compensate: bool,
    },
}

/// Which local update replaces §5's single Kalman step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LocalUpdate {
    /// One Joseph-form Kalman update (§5) with the R of the noise model.
    Kalman,
    /// Variational Bayes, Appendix A.
    VariationalBayes,
    /// Maximum correntropy, Appendix B.
    Correntropy,
}

/// One row of the ablation table of §7.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Variant {
    /// U-U rows and CI fusion.
    pub cooperative: bool,
    /// The R of the Kalman update.
    pub noise: NoiseModel,
    /// The local update.
    pub local: LocalUpdate,
}

impl Algorithm {
    /// All eight, in the order of the paper's tables.
    pub const ALL: [Algorithm; 8] = [
        Algorithm::SEkf,
        Algorithm::DEkf,
        Algorithm::DAkf,
        Algorithm::DccAkf,
        Algorithm::DgAkf,
        Algorithm::DgccAkf,
        Algorithm::Vbakf,
        Algorithm::MccEkf,
    ];

    /// The stable name used in every output file (docs/formats.md).
    pub const fn name(self) -> &'static str {
        match self {
            Algorithm::SEkf => "s-ekf",
            Algorithm::DEkf => "d-ekf",
            Algorithm::DAkf => "d-akf",
            Algorithm::DccAkf => "dcc-akf",
            Algorithm::DgAkf => "dg-akf",
            Algorithm::DgccAkf => "dgcc-akf",
            Algorithm::Vbakf => "vbakf",
            Algorithm::MccEkf => "mcc-ekf",
        }
    }

    /// The paper's spelling (S-EKF, DGCC-AKF, ...), for tables and plots.
    pub const fn label(self) -> &'static str {
        match self {
            Algorithm::SEkf => "S-EKF",
            Algorithm::DEkf => "D-EKF",
            Algorithm::DAkf => "D-AKF",
            Algorithm::DccAkf => "DCC-AKF",
            Algorithm::DgAkf => "DG-AKF",
            Algorithm::DgccAkf => "DGCC-AKF",
            Algorithm::Vbakf => "VBAKF",
            Algorithm::MccEkf => "MCC-EKF",
        }
    }

    /// Parses [`Algorithm::name`] (case-insensitive; the paper's labels too).
    pub fn from_name(s: &str) -> Option<Algorithm> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s) || a.label().eq_ignore_ascii_case(s))
    }

    /// The switches of §7's table.
    pub const fn variant(self) -> Variant {
        use LocalUpdate::*;
        use NoiseModel::*;
        let (cooperative, noise, local) = match self {
            Algorithm::SEkf => (false, Fixed, Kalman),
            Algorithm::DEkf => (true, Fixed, Kalman),
            Algorithm::DAkf => (true, Unified { compensate: false }, Kalman),
            Algorithm::DccAkf => (true, Unified { compensate: true }, Kalman),
            Algorithm::DgAkf => (true, Grouped { compensate: false }, Kalman),
            Algorithm::DgccAkf => (true, Grouped { compensate: true }, Kalman),
            Algorithm::Vbakf => (true, Fixed, VariationalBayes),
            Algorithm::MccEkf => (true, Fixed, Correntropy),
        };
        Variant {
            cooperative,
            noise,
            local,
        }
    }
}

/// Every tunable of the filter, with the defaults of spec §8 and §7.
///
/// Standard deviations are per axis and per link; process noise is per
/// nominal epoch (`1 / rate_hz`). All values must be finite;
/// [`Params::validate`] states the ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Params<T> {
    /// Nominal epoch rate in Hz (10).
    pub rate_hz: T,
    /// Initial position std per axis, m (10).
    pub sigma_p0: T,
    /// Initial velocity std per axis, m/s (5).
    pub sigma_v0: T,
    /// Process noise, position, per epoch, m (1; Table 3 says 10, see §8).
    pub sigma_qp: T,
    /// Process noise, velocity, per epoch, m/s (0.5).
    pub sigma_qv: T,
    /// A-priori U-B per-link noise std, m (2).
    pub sigma0_ub: T,
    /// A-priori U-U per-link noise std, m (1.5).
    pub sigma0_uu: T,
    /// EMA coefficient alpha of §5.1, in (0, 1] (0.3).
    pub alpha: T,
    /// Lambda smoothing gamma, in [0, 1] (0.3).
    pub gamma: T,
    /// Lower bound of lambda, > 0 (0.5).
    pub lambda_min: T,
    /// Upper bound of lambda, >= lambda_min (1.0).
    pub lambda_max: T,
    /// Variance floor factor eta, > 0 (0.5).
    pub eta: T,
    /// VBAKF tuning tau, > 0 (3).
    pub vb_tau: T,
    /// VBAKF forgetting rho, in (0, 1] (1 - exp(-4)).
    pub vb_rho: T,
    /// VBAKF fixed-point iterations, 1..=50 (10).
    pub vb_iterations: u8,
    /// MCC kernel bandwidth in whitened units, > 0 (2).
    pub mcc_sigma: T,
    /// MCC iteration bound, 1..=50 (10).
    pub mcc_max_iterations: u8,
    /// MCC relative convergence threshold, >= 0 (1e-6).
    pub mcc_tolerance: T,
    /// Ranges above this are implausible and dropped, m (1e6).
    ///
    /// **\[choice\]** not in the spec: a pseudolite or inter-UAV range beyond
    /// 1000 km is a corrupt value, and in `f32` its square would overflow.
    pub max_range_m: T,
    /// Predicted ranges below this are dropped (spec §3 guard), m (1e-3).
    pub min_predicted_range_m: T,
}

impl<T: Real> Default for Params<T> {
    fn default() -> Self {
        Params {
            rate_hz: T::lit(10.0),
            sigma_p0: T::lit(10.0),
            sigma_v0: T::lit(5.0),
            sigma_qp: T::lit(1.0),
            sigma_qv: T::lit(0.5),
            sigma0_ub: T::lit(2.0),
            sigma0_uu: T::lit(1.5),
            alpha: T::lit(0.3),
            gamma: T::lit(0.3),
            lambda_min: T::lit(0.5),
            lambda_max: T::lit(1.0),
            eta: T::lit(0.5),
            vb_tau: T::lit(3.0),
            vb_rho: T::lit(1.0 - 0.018_315_638_888_734_18),
            vb_iterations: 10,
            mcc_sigma: T::lit(2.0),
            mcc_max_iterations: 10,
            mcc_tolerance: T::lit(1e-6),
            max_range_m: T::lit(1e6),
            min_predicted_range_m: T::lit(1e-3),
        }
    }
}

/// Largest iteration bound accepted for VBAKF and MCC-EKF.
pub const MAX_ITERATIONS: u8 = 50;

impl<T: Real> Params<T> {
    /// Checks every range stated on the fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |v: T| v.finite() && v > T::zero();
        let unit = |v: T| v.finite() && v > T::zero() && v <= T::one();
        let checks: [(bool, ConfigError); 18] = [
            (pos(self.rate_hz), ConfigError::RateHz),
            (pos(self.sigma_p0), ConfigError::SigmaP0),
            (pos(self.sigma_v0), ConfigError::SigmaV0),
            (
                self.sigma_qp.finite() && self.sigma_qp >= T::zero(),
                ConfigError::SigmaQp,
            ),
            (
                self.sigma_qv.finite() && self.sigma_qv >= T::zero(),
                ConfigError::SigmaQv,
            ),
            (pos(self.sigma0_ub), ConfigError::Sigma0Ub),
            (pos(self.sigma0_uu), ConfigError::Sigma0Uu),
            (unit(self.alpha), ConfigError::Alpha),
            (
                self.gamma.finite() && self.gamma >= T::zero() && self.gamma <= T::one(),
                ConfigError::Gamma,
            ),
            (
                pos(self.lambda_min)
                    && self.lambda_max.finite()
                    && self.lambda_max >= self.lambda_min,
                ConfigError::LambdaBounds,
            ),
            (pos(self.eta), ConfigError::Eta),
            (pos(self.vb_tau), ConfigError::VbTau),
            (unit(self.vb_rho), ConfigError::VbRho),
            (
                (1..=MAX_ITERATIONS).contains(&self.vb_iterations),
                ConfigError::Iterations,
            ),
            (pos(self.mcc_sigma), ConfigError::MccSigma),
            (
                (1..=MAX_ITERATIONS).contains(&self.mcc_max_iterations)
                    && self.mcc_tolerance.finite()
                    && self.mcc_tolerance >= T::zero(),
                ConfigError::Iterations,
            ),
            (pos(self.max_range_m), ConfigError::RangeGuards),
            (
                pos(self.min_predicted_range_m) && self.min_predicted_range_m < self.max_range_m,
                ConfigError::RangeGuards,
            ),
        ];
        for (ok, err) in checks {
            if !ok {
                return Err(err);
            }
        }
        Ok(())
    }

    /// The nominal epoch period `1 / rate_hz`, s.
    pub fn dt(&self) -> T {
        T::one() / self.rate_hz
    }

    /// A-priori U-U variance `s0_uu`, m^2.
    pub fn s0_uu(&self) -> T {
        self.sigma0_uu * self.sigma0_uu
    }

    /// A-priori U-B per-link variance `s0_ub`, m^2.
    pub fn s0_ub(&self) -> T {
        self.sigma0_ub * self.sigma0_ub
    }

    /// The same parameters in another precision.
    pub fn cast<U: Real>(&self) -> Params<U> {
        let c = |v: T| U::lit(v.to_f64());
        Params {
            rate_hz: c(self.rate_hz),
            sigma_p0: c(self.sigma_p0),
            sigma_v0: c(self.sigma_v0),
            sigma_qp: c(self.sigma_qp),
            sigma_qv: c(self.sigma_qv),
            sigma0_ub: c(self.sigma0_ub),
            sigma0_uu: c(self.sigma0_uu),
            alpha: c(self.alpha),
            gamma: c(self.gamma),
            lambda_min: c(self.lambda_min),
            lambda_max: c(self.lambda_max),
            eta: c(self.eta),
            vb_tau: c(self.vb_tau),
            vb_rho: c(self.vb_rho),
            vb_iterations: self.vb_iterations,
            mcc_sigma: c(self.mcc_sigma),
            mcc_max_iterations: self.mcc_max_iterations,
            mcc_tolerance: c(self.mcc_tolerance),
            max_range_m: c(self.max_range_m),
            min_predicted_range_m: c(self.min_predicted_range_m),
        }
    }
}
