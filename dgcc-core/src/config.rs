//! Algorithms (spec §7) and their parameters (spec §8).
//!
//! The eight algorithms are configurations of one filter: [`Algorithm::variant`]
//! is the ablation table of §7 as switches.

use crate::error::ConfigError;
use crate::real::Real;

/// The eight algorithms of spec §7, and the project's robust filter
/// (spec §11, [`Algorithm::DgccRobust`]), which is not among
/// [`Algorithm::ALL`].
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
    /// The project's robust filter (spec §11): per-link adaptive noise,
    /// IGG-III robust weights, manoeuvre detection and fault containment
    /// in fusion, each behind a switch of [`RobustParams`].
    DgccRobust,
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
    /// The robust update of [`Algorithm::DgccRobust`] (iteratively
    /// reweighted Kalman update with per-link noise; [`RobustParams`]).
    Robust,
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

    /// The paper's eight and the project's robust filter (what `--algo`
    /// and [`Algorithm::from_name`] accept).
    pub const EXTENDED: [Algorithm; 9] = [
        Algorithm::SEkf,
        Algorithm::DEkf,
        Algorithm::DAkf,
        Algorithm::DccAkf,
        Algorithm::DgAkf,
        Algorithm::DgccAkf,
        Algorithm::Vbakf,
        Algorithm::MccEkf,
        Algorithm::DgccRobust,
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
            Algorithm::DgccRobust => "dgcc-robust",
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
            Algorithm::DgccRobust => "DGCC-Robust",
        }
    }

    /// Parses [`Algorithm::name`] (case-insensitive; the paper's labels too).
    pub fn from_name(s: &str) -> Option<Algorithm> {
        Algorithm::EXTENDED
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
            Algorithm::DgccRobust => (true, Fixed, Robust),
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
    /// Largest accepted `|dt_s|` of a time-tagged range (`UbRange::dt_s`,
    /// `UuRange::dt_s`), s, finite and >= 0 (0.5); a range beyond it is
    /// dropped (`DropReason::TimeOffset`).
    ///
    /// **\[choice\]** not in the spec (docs/algorithm.md §3, time-tagged
    /// ranges). A range is predicted at its time by constant-velocity
    /// extrapolation, with H's velocity columns left out. At 0.5 s both
    /// approximations stay well below the range noise of 1.5-2 m: the
    /// neglected `dt g . dv` has std 0.25 m for a 0.5 m/s velocity std,
    /// and a 2.6 m/s^2 manoeuvre (a 15 deg bank) moves the UAV
    /// `a dt^2 / 2` = 0.33 m off the extrapolation. A logger that tags each
    /// range to its nearest epoch has `|dt|` at most half an epoch, within
    /// 0.5 s for every rate down to 1 Hz; an offset beyond is a corrupt tag
    /// or a range of another epoch.
    pub max_time_offset_s: T,
    /// The switches and constants of [`Algorithm::DgccRobust`] (unused by the eight).
    pub robust: RobustParams<T>,
    /// The height aid's sensor-offset model (used only when height
    /// observations are given, [`crate::Node::update_with_height`]).
    pub height: crate::height::HeightParams<T>,
    /// The local-state mode's constants ([`crate::local`]; unused by the
    /// global-state [`crate::Node`]).
    pub local: LocalParams<T>,
}

/// Constants of the local-state mode ([`crate::LocalNode`],
/// docs/algorithm.md "Local-state mode").
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalParams<T> {
    /// A neighbour not heard for more than this is dropped from the
    /// neighbour table, s, finite and > 0 (1.0: ten epochs at 10 Hz; the
    /// swarm's link loses single frames, a neighbour silent for a second
    /// has left or failed, and its last estimate, never propagated, is
    /// then no use for a range row anyway).
    pub neighbour_timeout_s: T,
    /// Golden-section steps of the covariance-intersection weight search,
    /// 1..=64 (24: the bracket [0.001, 0.999] shrinks by 0.618^24 = 1e-5,
    /// well below any weight difference that matters).
    pub ci_steps: u8,
    /// Split covariance intersection (Li and Nashashibi 2013): keep the
    /// independent part of the covariance apart and give only the
    /// dependent parts CI weights; the message is then two 6-state frames
    /// (docs/algorithm.md §13). Off: plain CI in the update.
    pub split: bool,
}

impl<T: Real> Default for LocalParams<T> {
    fn default() -> Self {
        LocalParams {
            neighbour_timeout_s: T::lit(1.0),
            ci_steps: 24,
            split: false,
        }
    }
}

impl<T: Real> LocalParams<T> {
    /// Checks the ranges stated on the fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.neighbour_timeout_s.finite() && self.neighbour_timeout_s > T::zero()) {
            return Err(ConfigError::NeighbourTimeout);
        }
        if !(1..=64).contains(&self.ci_steps) {
            return Err(ConfigError::CiSteps);
        }
        Ok(())
    }

    /// The same constants in another precision.
    pub fn cast<U: Real>(&self) -> LocalParams<U> {
        LocalParams {
            neighbour_timeout_s: U::lit(self.neighbour_timeout_s.to_f64()),
            ci_steps: self.ci_steps,
            split: self.split,
        }
    }
}

/// The mechanisms of [`Algorithm::DgccRobust`], each a switch (defaults: all
/// on but `links`, see its field), with their constants. The statistical reason for every default is
/// stated on its field; none is fitted to a result table.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RobustParams<T> {
    /// `links`: one adaptive variance per station (raw range) and per U-U
    /// peer, kept in the node; off: the a-priori variances `s0_ub`, `s0_uu`.
    /// Off by default: the ablation (docs/algorithm.md §11.1) shows that the
    /// innovation-based per-link estimate reads a turn's model lag as link
    /// noise (turn-epoch horizontal error 3.0 m against D-EKF's 1.8 m on
    /// Exp. 1) and costs 10-22 % in normal periods, while it pays only
    /// against slowly varying NLOS-like biases.
    pub links: bool,
    /// `robust_weights`: IGG-III equivalent weights on standardised
    /// per-station / per-peer residuals, by iteratively reweighted updates.
    pub robust_weights: bool,
    /// `joint_test` (with `robust_weights`): each link's weight comes from
    /// Baarda's w-test on the whole innovation vector,
    /// `w = c^T S^-1 v / sqrt(c^T S^-1 c)` with `S = H P- H^T + R`, the
    /// link at its own nominal variance and the others at their current
    /// weights (`c`: how a fault of that link enters the rows). Under no
    /// fault `w ~ N(0, 1)` whatever the geometry, so the IGG-III levels keep
    /// their meaning; the other rows and the prediction together say what
    /// the link should have read, so a bias that a weak axis of P- could
    /// explain in the marginal test is still seen. Off: the marginal test
    /// of each raw residual (median-centred, standardised by its own
    /// predicted std), reweighted on posterior residuals.
    pub joint_test: bool,
    /// `joint_test`: the IGG-III `k0` of the w-test, above which the
    /// largest statistic of a round is down-weighted, > 0, < k1 (2.5: the
    /// search acts on the largest of the epoch's n statistics, so the level
    /// is a per-epoch one: with n = 8 links a healthy epoch has a statistic
    /// above 2.5 with probability 1 - 0.9876^8 = 9.5 %, above 2.0 with
    /// 31 %; the marginal test keeps `k0`).
    pub joint_k0: T,
    /// `persistent` (with `joint_test`): cap each link's weight by a test of
    /// the mean of its recent w-statistics, each judged against the other
    /// links of its epoch (see `bias_alpha`), so that a bias too small to
    /// see in one epoch is seen over many.
    pub persistent: bool,
    /// `persistent`: fading-memory coefficient of each link's persistent-
    /// bias test, in (0, 1] (0.1: a memory of ~10 epochs = 1 s at 10 Hz).
    /// The mean of a link's w over the memory has std `sqrt(a / (2 - a))`
    /// = 0.23 under no fault, so a bias of one w-unit, invisible epoch by
    /// epoch, stands at 4.4 std after a few memories and gets the IGG-III
    /// weight of that; each epoch's w enters winsorised at `k1`, so a single
    /// spike moves the mean by at most `a k1` = 0.49 and does not set the
    /// link aside. Not fed on manoeuvre epochs.
    pub bias_alpha: T,
    /// `markov`: each link's probability of being faulty, a two-state
    /// (healthy / faulty) hidden Markov chain observed through its joint
    /// w-test statistic: `w ~ N(0, 1)` when healthy, `N(0, fault_scale^2)`
    /// when faulty (a contaminated normal). The probability carried from
    /// epoch to epoch is what makes a persistent fault of a few sigma stay
    /// rejected: each epoch's w alone sits in IGG-III's partial band and
    /// would let part of the bias in, epoch after epoch. It caps the
    /// link's weight at the posterior mean of its inverse variance ratio,
    /// `(1 - p) + p / fault_scale^2`. The reference station is left to the
    /// epoch-by-epoch test. On by default since 2026-12-22, with
    /// `markov_gate`: it wins the persistent faults of a few sigma (two
    /// faulty stations, `faults-multi` f-2st: 17.8 m -> 3.3 m, 8-run
    /// screening); ungated it self-confirmed in weak geometry (Exp. 2:
    /// 5.3 m against 4.0 m; Exp. 4 with its 10 deg mask: 24 m against
    /// 7.0 m), see docs/algorithm.md §11.1.
    pub markov: bool,
    /// `markov_gate` (with `markov`): a link's w-test feeds its fault chain
    /// only when the epoch's other links alone fix the own position (at
    /// least three single differences at full weight besides the link): the
    /// w-test judges the link against the prediction, and only a prediction
    /// the other links check can make that judgement a memory. Without it,
    /// in a weak geometry (4 stations, a 10 deg mask) a state error along a
    /// direction only one link sees reads as that link's fault, and the
    /// chain holds the link out for as long as the state stays wrong.
    pub markov_gate: bool,
    /// `markov`: probability per epoch that a healthy link becomes faulty,
    /// in (0, 1) (1e-3: one fault onset per 100 s of a link at 10 Hz).
    pub fault_onset: T,
    /// `markov`: probability per epoch that a faulty link becomes healthy,
    /// in (0, 1) (0.01: faults last 10 s on average at 10 Hz; the fault
    /// windows of the simulations are 25-80 s).
    pub fault_end: T,
    /// `markov`: std of a faulty link's w-statistic, in
    /// (1, 1 / sqrt(weight_floor)] so that its weight cap `1 / c^2` stays
    /// at or above the floor (10: the faults of interest are 3-20 sigma).
    pub fault_scale: T,
    /// `fault_persists` (with `markov`): a faulty link's weight cap counts
    /// its error as persistent, `(1 - p) + p fault_end / c^2` (floored at
    /// `weight_floor`), instead of `(1 - p) + p / c^2`. The chain's faulty
    /// state lasts `1 / fault_end` epochs on average, and an error that
    /// stays for `n` epochs does not average down over them as white noise
    /// of the same variance does: in the filter it weighs as a white error
    /// `n` times that variance. Off: the contaminated-normal cap, which
    /// treats the faulty link as white noise of std `c` times its own. On
    /// by default since 2026-12-22: with the white-noise cap of 1 / c^2 =
    /// 0.01, BS2's +18 m step in `faults-multi` leaked into UAV1's weak
    /// vertical in 7 of 100 runs (24-25 m there); with it the cap is the
    /// weight floor (docs/algorithm.md §11.1).
    pub fault_persists: bool,
    /// `markov_bias` (with `markov`): the chain's faulty state also explains
    /// a persistent bias. Each link keeps the fading-memory mean `mu` of its
    /// joint w (memory `bias_alpha`, fed on the epochs that feed its chain),
    /// and a faulty link's w is the even mixture of `N(0, c^2)` (the
    /// contaminated normal: spikes, noise) and `N(mu, 1 + a / (2 - a))` (a
    /// bias that persists: `mu` is the mean before this epoch, `a / (2 - a)`
    /// its variance under no fault). Off: faulty is `N(0, c^2)` only, under
    /// which a bias of one or two sigma per epoch reads as healthy (the
    /// likelihood ratio favours `N(0, 1)` for `|w| < 2.1` at `c = 10`), so the
    /// chain lets such a bias back in, and in a weak vertical it accumulates
    /// (faults-nlos, run 34, UAV2: BS5's joint w near -1.5 for 100 epochs at
    /// full weight, 17 m vertical error). It is the two-state form of a
    /// generalised likelihood-ratio test for a mean shift (Willsky and
    /// Jones 1976), the shift estimated by the fading mean. It takes effect
    /// only with `input`: a mean shift of one link's w is also what an
    /// unmodelled manoeuvre leaves on the links that see its lag, and with
    /// the input estimation off the ablation measured the turns of Exp. 1
    /// held as link faults (mean error 5.96 m after convergence against
    /// 2.96 m with the contaminated normal alone, 10 runs). On by default
    /// since 2026-12-22 (screening, 20 runs: faults-nlos UAV2's f-nlos
    /// window 3.40 m against 3.79 m; no other period worse to the printed
    /// digit; docs/algorithm.md §11.1).
    pub markov_bias: bool,
    /// `sticky_reference`: each epoch starts from the single-difference
    /// reference the last one ended with (the node moves the reference away
    /// from a station whose effective variance is more than 4x the best
    /// one's). Off: every epoch starts from the dataset's reference, so a
    /// faulty reference comes back as the reference each epoch, where the
    /// fault chain cannot hold it (`markov` leaves the reference alone) and
    /// the epoch-by-epoch test must catch it again. On by default since
    /// 2026-12-22 (screening, 20 runs: `faults-ref` UAV3's f-ref window
    /// 4.08 m against 4.97 m, every other period of every scenario the same
    /// to the printed digit; docs/algorithm.md §11.1).
    pub sticky_reference: bool,
    /// `manoeuvre`: when the median squared standardised innovation of the
    /// epoch's rows is far above its chi-square(1) value, inflate the own
    /// UAV's block of the predicted covariance instead of R. **Off by
    /// default** since 2026-12-22: it had no measurable effect on the
    /// simulated turns, and on the replay it reads the U-B anomaly of UAV1
    /// (several stations at once, few stations) as a manoeuvre and lets it
    /// in (UAV1's anomaly window 103 m with it, 20 m without; run 0),
    /// see docs/algorithm.md §11.1.
    pub manoeuvre: bool,
    /// `containment`: down-weight a neighbour's fusion message whose UAV
    /// blocks disagree with the own estimate (Mahalanobis test).
    pub containment: bool,
    /// Fading-memory coefficient of the per-link variance estimate, in
    /// (0, 1] (0.02: a memory of ~50 epochs = 5 s at 10 Hz, long enough that
    /// the estimate of a variance has a relative std of about
    /// `sqrt(2 a / (2 - a)) = 0.14`, short against fault windows of 50 s).
    pub link_alpha: T,
    /// Floor of a per-link variance as a multiple of its a-priori value, in
    /// (0, link_cap] (1: the test is one-sided. The a-priori variance is the
    /// specification of a healthy link and faults only add noise, so the
    /// estimate may rise above it but not fall below; a lower floor, e.g.
    /// DGCC-AKF's eta = 0.5, lets the Sage-Husa estimate, biased low by the
    /// median centring and the subtracted `h P h^T`, make healthy links
    /// over-confident: measured on exp1-faults, normal period).
    pub link_floor: T,
    /// Cap of a per-link variance as a multiple of its a-priori value, >= 1
    /// (400: a std at most 20x the a-priori one, i.e. 40 m for U-B, beyond
    /// which the robust weight, not the variance, does the work).
    pub link_cap: T,
    /// IGG-III `k0`: weight 1 below this standardised residual, > 0 (2.0:
    /// about the two-sided 95 % normal point, so a healthy row keeps full
    /// weight 95 % of the time).
    pub k0: T,
    /// IGG-III `k1`: weight 0 (the floor) above this, > k0 (4.9: the
    /// two-sided 1e-6 normal point; a healthy row is rejected about once in
    /// 10^6 rows).
    pub k1: T,
    /// Floor of a robust weight, in (0, 1] (1e-4: the row's std is inflated
    /// at most 100x, so R stays finite and well conditioned).
    pub weight_floor: T,
    /// Reweighting iterations (a fixed count, for determinism), 1..=10 (3:
    /// with `joint_test`, the first round sees every link at its nominal
    /// variance, the second tests each link with the worst ones already
    /// down-weighted, which is what separates two simultaneous faults; the
    /// third settles the weights).
    pub iterations: u8,
    /// Manoeuvre threshold on the median of the squared standardised
    /// innovations, > 0 (2.0: for 7 rows the sample median of chi-square(1)
    /// values exceeds 2.0 with probability about 1.3 %).
    pub manoeuvre_median: T,
    /// Largest covariance inflation factor of the manoeuvre mechanism, >= 1 (10).
    pub manoeuvre_max: T,
    /// `input`: input estimation in the prediction (docs/algorithm.md
    /// §11.1): each UAV's unmodelled acceleration, the scaled running sum
    /// of the velocity corrections its predictions needed, applied as a
    /// known input of the next prediction, so that a coordinated turn is
    /// predicted instead of lagged.
    pub input: bool,
    /// `input`: the share of each epoch's velocity correction (over its
    /// gap) that is added to the acceleration estimate, in (0, 1].
    pub input_gain: T,
    /// `input`: bound on each UAV's estimated acceleration, m/s^2, > 0 (20:
    /// 2 g, beyond what the fixed-wing aircraft of this class pull).
    pub input_max: T,
    /// `input`: correlation time of a manoeuvre's acceleration, s, > 0 (20:
    /// Singer's model; a coordinated 180-degree turn at 3.6 deg/s lasts
    /// 50 s). Without a position fix the estimate decays by
    /// `1 - gap / input_tau_s` per prediction.
    pub input_tau_s: T,
    /// `ici`: fuse by sequential Inverse Covariance Intersection (Noack et
    /// al. 2017) instead of Fast CI: tighter than CI when the unknown
    /// correlation comes from common information, with its weight found by
    /// a search (`ici_steps` evaluations per message, each two 18 x 18
    /// factorisations and two inversions). Containment scales a suspect
    /// message's information instead of its CI weight. Off by default: see
    /// docs/algorithm.md §11.1 for what it buys and costs. Needs the crate's
    /// `ici` feature (host studies; the flight build leaves it out), else
    /// validation gives [`ConfigError::IciNotCompiled`].
    pub ici: bool,
    /// `ici`: evaluations of the golden-section search for each message's
    /// weight, 2..=32 (12: the weight to about 0.005).
    pub ici_steps: u8,
    /// Containment chi-square level on one UAV's 6-state block, > 0 (16.81,
    /// the 99 % point of chi-square(6)); a block above it scales the
    /// message's CI weight by `level / d2`.
    pub containment_chi2: T,
}

impl<T: Real> Default for RobustParams<T> {
    fn default() -> Self {
        RobustParams {
            links: false,
            robust_weights: true,
            joint_test: true,
            persistent: true,
            joint_k0: T::lit(2.5),
            bias_alpha: T::lit(0.1),
            markov: true,
            markov_gate: true,
            fault_onset: T::lit(1e-3),
            fault_end: T::lit(0.01),
            fault_scale: T::lit(10.0),
            fault_persists: true,
            markov_bias: true,
            sticky_reference: true,
            manoeuvre: false,
            containment: true,
            link_alpha: T::lit(0.02),
            link_floor: T::lit(1.0),
            link_cap: T::lit(400.0),
            k0: T::lit(2.0),
            k1: T::lit(4.9),
            weight_floor: T::lit(1e-4),
            iterations: 3,
            manoeuvre_median: T::lit(2.0),
            manoeuvre_max: T::lit(10.0),
            containment_chi2: T::lit(16.81),
            input: true,
            input_gain: T::lit(0.02),
            input_max: T::lit(20.0),
            input_tau_s: T::lit(20.0),
            ici: false,
            ici_steps: 12,
        }
    }
}

/// Largest reweighting iteration count of [`RobustParams::iterations`].
pub const MAX_ROBUST_ITERATIONS: u8 = 10;

impl<T: Real> RobustParams<T> {
    /// Every switch off: the robust update is then D-EKF's (a-priori R,
    /// plain Fast CI, the constant-velocity prediction); the ablation's
    /// baseline.
    pub fn all_off() -> Self {
        RobustParams {
            links: false,
            robust_weights: false,
            manoeuvre: false,
            containment: false,
            input: false,
            ..Self::default()
        }
    }

    /// Checks the ranges stated on the fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |v: T| v.finite() && v > T::zero();
        let ok = pos(self.link_alpha)
            && self.link_alpha <= T::one()
            && self.link_cap.finite()
            && self.link_cap >= T::one()
            && pos(self.joint_k0)
            && self.k1 > self.joint_k0
            && pos(self.bias_alpha)
            && self.bias_alpha <= T::one()
            && pos(self.fault_onset)
            && self.fault_onset < T::one()
            && pos(self.fault_end)
            && self.fault_end < T::one()
            && self.fault_scale.finite()
            && self.fault_scale > T::one()
            && self.fault_scale * self.fault_scale * self.weight_floor <= T::one()
            && pos(self.link_floor)
            && self.link_floor <= self.link_cap
            && pos(self.k0)
            && self.k1.finite()
            && self.k1 > self.k0
            && pos(self.weight_floor)
            && self.weight_floor <= T::one()
            && (1..=MAX_ROBUST_ITERATIONS).contains(&self.iterations)
            && pos(self.manoeuvre_median)
            && self.manoeuvre_max.finite()
            && self.manoeuvre_max >= T::one()
            && pos(self.containment_chi2)
            && pos(self.input_gain)
            && self.input_gain <= T::one()
            && pos(self.input_max)
            && pos(self.input_tau_s)
            && (2..=32).contains(&self.ici_steps);
        if !ok {
            Err(ConfigError::Robust)
        } else if self.ici && !cfg!(feature = "ici") {
            Err(ConfigError::IciNotCompiled)
        } else {
            Ok(())
        }
    }

    /// The same parameters in another precision.
    pub fn cast<U: Real>(&self) -> RobustParams<U> {
        let c = |v: T| U::lit(v.to_f64());
        RobustParams {
            links: self.links,
            robust_weights: self.robust_weights,
            joint_test: self.joint_test,
            persistent: self.persistent,
            joint_k0: c(self.joint_k0),
            bias_alpha: c(self.bias_alpha),
            markov: self.markov,
            markov_gate: self.markov_gate,
            fault_onset: c(self.fault_onset),
            fault_end: c(self.fault_end),
            fault_scale: c(self.fault_scale),
            fault_persists: self.fault_persists,
            markov_bias: self.markov_bias,
            sticky_reference: self.sticky_reference,
            manoeuvre: self.manoeuvre,
            containment: self.containment,
            link_alpha: c(self.link_alpha),
            link_floor: c(self.link_floor),
            link_cap: c(self.link_cap),
            k0: c(self.k0),
            k1: c(self.k1),
            weight_floor: c(self.weight_floor),
            iterations: self.iterations,
            manoeuvre_median: c(self.manoeuvre_median),
            manoeuvre_max: c(self.manoeuvre_max),
            containment_chi2: c(self.containment_chi2),
            input: self.input,
            input_gain: c(self.input_gain),
            input_max: c(self.input_max),
            input_tau_s: c(self.input_tau_s),
            ici: self.ici,
            ici_steps: self.ici_steps,
        }
    }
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
            max_time_offset_s: T::lit(0.5),
            robust: RobustParams::default(),
            height: crate::height::HeightParams::default(),
            local: LocalParams::default(),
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
        let checks: [(bool, ConfigError); 19] = [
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
            (
                self.max_time_offset_s.finite() && self.max_time_offset_s >= T::zero(),
                ConfigError::TimeOffset,
            ),
        ];
        for (ok, err) in checks {
            if !ok {
                return Err(err);
            }
        }
        if !self.height.valid() {
            return Err(ConfigError::Height);
        }
        self.local.validate()?;
        self.robust.validate()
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
            max_time_offset_s: c(self.max_time_offset_s),
            robust: self.robust.cast(),
            height: self.height.cast(),
            local: self.local.cast(),
        }
    }
}
