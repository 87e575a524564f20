//! Range observations of the paper's scenarios (spec §9, paper Table 2) and
//! of the fault families (spec §11), fault injection, the initial estimate
//! and the evaluation periods.
//!
//! * U-B: for every UAV and every station of the scenario's site, the true
//!   range plus N(0, `sigma_ub_m`^2) (2.0 m).
//! * U-U: for every ordered pair (i, j), i != j, UAV i's own row
//!   `uu(uav = i, peer = j)`: the true distance plus N(0, `sigma_uu_m`^2)
//!   (1.5 m), its own draw (spec §9 [choice]).
//! * Exp. 2 uses the site BS0-BS3; Exp. 3 loses every row independently with
//!   `loss_prob` (0.2); Exp. 4 drops U-B rows whose UAV is below
//!   `mask_deg` (10 deg) over the station's horizon.
//! * The fault families ([`Scenario::FAULT_FAMILIES`]), each on the Exp. 1
//!   setup: exp1-faults (the faults of spec §9), faults-ref, faults-multi and
//!   faults-nlos ([`Scenario::faults`] says what each injects). Their faults
//!   are data ([`Fault`]): the dataset declares them in `[[fault]]`, and a
//!   [`Twin`] of the scenario keeps the declaration with its status.
//!
//! All draws come from [`super::rng`] with the Monte Carlo key `(seed, run)`:
//! the base noise of a row depends only on (seed, run, epoch, uav,
//! station|peer), never on the scenario or twin, so run `k` of every scenario
//! shares it; loss, every fault kind ([`super::fault`]) and the initial error
//! have their own streams.
//!
//! Every true range of the presets exceeds 1 km, so a simulated range is
//! positive; with absurd noise settings a range is clamped to 1 mm, keeping
//! the row set independent of the noise.

use std::fmt;
use std::str::FromStr;

use crate::dataset::{
    CompositeFault, Dataset, FAULTS_FORMAT_VERSION, Fault, FaultKind, FaultStatus, FaultTarget,
    FlakyFault, Kinematic, Meta, NlosFault, Period, Site, TruthRow, UbRow, UuRow,
};

use super::SimError;
use super::fault::{FaultDraws, Rows};
use super::rng::{Domain, Draws, MAX_ID, Stream};
use super::site::{distance, elevation, paper_site, subset};
use super::trajectory::{self, RATE_HZ, Route, RoutePlan};

/// The paper's composite fault model (spec §9); see [`CompositeFault`].
pub type FaultModel = CompositeFault;

/// exp1-faults: the UAV (0-based; "UAV3" in the paper) whose observations the faults hit.
pub const FAULT_UAV: usize = 2;
/// exp1-faults: the station (BS1) whose range to [`FAULT_UAV`] the U-B fault hits.
pub const FAULT_STATION: usize = 1;
/// exp1-faults: U-U fault window (`uu-fault`), half-open epochs.
pub const UU_FAULT_WINDOW: [u32; 2] = [1000, 1500];
/// exp1-faults: U-B fault window (`ub-fault`), half-open epochs.
pub const UB_FAULT_WINDOW: [u32; 2] = [2000, 2500];
/// exp1-faults: concurrent (U-U and U-B) fault window (`concurrent`), half-open epochs.
pub const CONCURRENT_WINDOW: [u32; 2] = [3000, 3500];

/// faults-ref: the UAV whose range to the reference station is faulted.
/// UAV3 (uav 2) in [`REF_FAULT_WINDOW`] = exp1-faults' `ub-fault` UAV and
/// window, so that the two scenarios differ only in the station (BS1 there,
/// the reference here): what the fault costs because it enters every single
/// difference.
pub const REF_FAULT_UAV: usize = 2;
/// faults-ref: the reference station (BS0, id 0, the dataset's reference).
pub const REF_FAULT_STATION: usize = 0;
/// faults-ref: the window of the composite fault (`f-ref`), half-open epochs.
pub const REF_FAULT_WINDOW: [u32; 2] = [2000, 2500];

/// faults-multi: the UAV with steps on two stations at once (UAV1, uav 0).
pub const MULTI_STEP_UAV: usize = 0;
/// faults-multi: (station, step in metres) of the two-station fault: BS1
/// +12 m and BS2 +18 m (inside the issue's +10..+20 m; two non-reference
/// stations, so the two single differences they enter do not share the
/// fault; 6 and 9 sigma of the 2 m U-B noise).
pub const MULTI_STEPS: [(usize, f64); 2] = [(1, 12.0), (2, 18.0)];
/// faults-multi: window of the steps (`f-2st`), half-open epochs (50 s).
pub const MULTI_STEP_WINDOW: [u32; 2] = [1000, 1500];
/// faults-multi: the UAV whose own U-U rows carry the paper's composite
/// fault (UAV2, uav 1: another UAV than [`MULTI_STEP_UAV`] and than
/// exp1-faults' UAV3).
pub const MULTI_UU_UAV: usize = 1;
/// faults-multi: window of the U-U fault (`f-uu`), half-open epochs (50 s).
pub const MULTI_UU_WINDOW: [u32; 2] = [2500, 3000];

/// faults-nlos: the UAV with the NLOS episode (UAV2, uav 1).
pub const NLOS_UAV: usize = 1;
/// faults-nlos: the station of the NLOS episode: BS5 (33 km east of BS0),
/// a station no other family faults. On the paper route of spec §9
/// [revised] (search pattern inside the hull of BS0-BS3) it is the station
/// farthest from UAV2 in [`NLOS_WINDOW`] (about 47 km) and the lowest
/// (about 5.5 deg elevation), where NLOS and multipath are most plausible.
pub const NLOS_STATION: usize = 5;
/// faults-nlos: window of the NLOS episode (`f-nlos`), half-open epochs
/// (80 s: a long episode).
pub const NLOS_WINDOW: [u32; 2] = [1000, 1800];
/// faults-nlos: the two UAVs of the flaky link (UAV1 <-> UAV3); both copies,
/// uav 0 -> 2 and uav 2 -> 0, are faulted.
pub const FLAKY_LINK: [usize; 2] = [0, 2];
/// faults-nlos: window of the flaky link (`f-link`), half-open epochs (80 s).
pub const FLAKY_WINDOW: [u32; 2] = [2400, 3200];

/// faults-nlos: the NLOS episode's fault: a bias between 4 and 12 m varying
/// over periods of 1000, 450 and 200 epochs (100, 45 and 20 s; peak slope
/// 0.046 m per epoch, so slow against the 10 Hz filter), with a +25 m spike
/// at 3 % of the epochs (about 24 in the 800-epoch window).
pub fn nlos_fault() -> NlosFault {
    NlosFault {
        bias_min_m: 4.0,
        bias_max_m: 12.0,
        periods_epochs: vec![1000, 450, 200],
        spike_prob: 0.03,
        spike_m: 25.0,
    }
}

/// faults-nlos: the flaky link's fault: +25 m in bursts of 5 epochs (0.5 s),
/// each burst bad with probability 0.1 (10 % of the epochs, about 16 bursts
/// in the 800-epoch window); both copies go bad together.
pub const FLAKY: FlakyFault = FlakyFault {
    prob: 0.1,
    error_m: 25.0,
    burst_epochs: 5,
};

/// First epoch of the `post-convergence` period (30 s).
pub const POST_CONVERGENCE_EPOCH: u32 = 300;
/// Free-text frame of the simulated datasets.
pub const FRAME: &str = "local ENU, metres, origin at the site datum below BS0 (spec section 9)";

/// The simulated scenarios of spec §9 and the fault families of spec §11.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// 6 stations, no loss, no mask.
    Exp1,
    /// Stations BS0-BS3 only.
    Exp2,
    /// 6 stations, every range row lost with probability 0.2.
    Exp3,
    /// 6 stations, 10 deg elevation mask on U-B rows.
    Exp4,
    /// Exp. 1 with the faults of spec §9 on UAV3 (uav 2).
    Exp1Faults,
    /// Exp. 1 with the paper's composite fault on UAV3's range to the
    /// reference station BS0 (`f-ref`).
    FaultsRef,
    /// Exp. 1 with steps on two stations of UAV1 at once (`f-2st`) and the
    /// composite U-U fault on UAV2 in another window (`f-uu`).
    FaultsMulti,
    /// Exp. 1 with a long NLOS episode on UAV2-BS5 (`f-nlos`) and a flaky
    /// UAV1-UAV3 link in another window (`f-link`).
    FaultsNlos,
}

/// The named fault windows of exp1-faults (spec §9).
const EXP1_FAULT_WINDOWS: [(&str, [u32; 2]); 3] = [
    ("uu-fault", UU_FAULT_WINDOW),
    ("ub-fault", UB_FAULT_WINDOW),
    ("concurrent", CONCURRENT_WINDOW),
];
const REF_FAULT_WINDOWS: [(&str, [u32; 2]); 1] = [("f-ref", REF_FAULT_WINDOW)];
const MULTI_FAULT_WINDOWS: [(&str, [u32; 2]); 2] =
    [("f-2st", MULTI_STEP_WINDOW), ("f-uu", MULTI_UU_WINDOW)];
const NLOS_FAULT_WINDOWS: [(&str, [u32; 2]); 2] =
    [("f-nlos", NLOS_WINDOW), ("f-link", FLAKY_WINDOW)];

impl Scenario {
    /// Every scenario: the paper's, then the other fault families.
    pub const ALL: [Scenario; 8] = [
        Scenario::Exp1,
        Scenario::Exp2,
        Scenario::Exp3,
        Scenario::Exp4,
        Scenario::Exp1Faults,
        Scenario::FaultsRef,
        Scenario::FaultsMulti,
        Scenario::FaultsNlos,
    ];

    /// The scenarios with faults (spec §11), each with its twins.
    pub const FAULT_FAMILIES: [Scenario; 4] = [
        Scenario::Exp1Faults,
        Scenario::FaultsRef,
        Scenario::FaultsMulti,
        Scenario::FaultsNlos,
    ];

    /// The dataset name: `exp1`, `exp2`, `exp3`, `exp4`, `exp1-faults`,
    /// `faults-ref`, `faults-multi` or `faults-nlos` (stable).
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Exp1 => "exp1",
            Scenario::Exp2 => "exp2",
            Scenario::Exp3 => "exp3",
            Scenario::Exp4 => "exp4",
            Scenario::Exp1Faults => "exp1-faults",
            Scenario::FaultsRef => "faults-ref",
            Scenario::FaultsMulti => "faults-multi",
            Scenario::FaultsNlos => "faults-nlos",
        }
    }

    /// The scenario called `name` (exactly as [`Scenario::name`] spells it).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Self::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| SimError::UnknownScenario(name.to_owned()))
    }

    /// The scenario's site: all six stations, or BS0-BS3 for Exp. 2.
    pub fn site(self) -> Site {
        let full = paper_site();
        match self {
            Scenario::Exp2 => subset(&full, &[0, 1, 2, 3]).unwrap_or(full),
            _ => full,
        }
    }

    /// Whether rows are lost at random (Exp. 3).
    pub fn has_loss(self) -> bool {
        self == Scenario::Exp3
    }

    /// Whether the elevation mask applies to U-B rows (Exp. 4).
    pub fn has_mask(self) -> bool {
        self == Scenario::Exp4
    }

    /// Whether the scenario injects faults (one of [`Scenario::FAULT_FAMILIES`]).
    pub fn is_fault_family(self) -> bool {
        Self::FAULT_FAMILIES.contains(&self)
    }

    /// The named fault windows, half-open epochs, in time order: each is a
    /// period of the dataset (for every UAV) named for its fault; `normal`
    /// is their complement. Empty for a scenario without faults.
    pub fn fault_windows(self) -> &'static [(&'static str, [u32; 2])] {
        match self {
            Scenario::Exp1Faults => &EXP1_FAULT_WINDOWS,
            Scenario::FaultsRef => &REF_FAULT_WINDOWS,
            Scenario::FaultsMulti => &MULTI_FAULT_WINDOWS,
            Scenario::FaultsNlos => &NLOS_FAULT_WINDOWS,
            _ => &[],
        }
    }

    /// The names of the fault periods ([`Scenario::fault_windows`]), e.g.
    /// `["f-2st", "f-uu"]` for faults-multi.
    pub fn fault_periods(self) -> Vec<&'static str> {
        self.fault_windows().iter().map(|(n, _)| *n).collect()
    }

    /// The injected faults, status `injected` (none for Exp. 1-4); `model`
    /// is the composite fault of exp1-faults, faults-ref and faults-multi's
    /// U-U fault. In declaration order (faults on one row add in this order):
    ///
    /// * exp1-faults: UAV3's own U-U rows (every peer) in [1000, 1500) and
    ///   [3000, 3500); UAV3-BS1 in [2000, 2500) and [3000, 3500); composite.
    /// * faults-ref: UAV3-BS0 (the reference) in [2000, 2500); composite.
    /// * faults-multi: UAV1-BS1 +12 m and UAV1-BS2 +18 m, steps, in
    ///   [1000, 1500); UAV2's own U-U rows (every peer) in [2500, 3000),
    ///   composite.
    /// * faults-nlos: UAV2-BS5 in [1000, 1800), [`nlos_fault`]; both copies
    ///   of the UAV1-UAV3 link (uav 0 -> 2, uav 2 -> 0) in [2400, 3200),
    ///   [`FLAKY`].
    pub fn faults(self, model: FaultModel) -> Vec<Fault> {
        let f = |target, epochs: &[[u32; 2]], kind| Fault {
            target,
            epochs: epochs.to_vec(),
            kind,
            status: FaultStatus::Injected,
        };
        let composite = FaultKind::Composite(model);
        match self {
            Scenario::Exp1Faults => vec![
                f(
                    FaultTarget::Uu {
                        uav: FAULT_UAV,
                        peer: None,
                    },
                    &[UU_FAULT_WINDOW, CONCURRENT_WINDOW],
                    composite.clone(),
                ),
                f(
                    FaultTarget::Ub {
                        uav: FAULT_UAV,
                        station: FAULT_STATION,
                    },
                    &[UB_FAULT_WINDOW, CONCURRENT_WINDOW],
                    composite,
                ),
            ],
            Scenario::FaultsRef => vec![f(
                FaultTarget::Ub {
                    uav: REF_FAULT_UAV,
                    station: REF_FAULT_STATION,
                },
                &[REF_FAULT_WINDOW],
                composite,
            )],
            Scenario::FaultsMulti => {
                let mut v: Vec<Fault> = MULTI_STEPS
                    .iter()
                    .map(|&(station, offset_m)| {
                        f(
                            FaultTarget::Ub {
                                uav: MULTI_STEP_UAV,
                                station,
                            },
                            &[MULTI_STEP_WINDOW],
                            FaultKind::Step { offset_m },
                        )
                    })
                    .collect();
                v.push(f(
                    FaultTarget::Uu {
                        uav: MULTI_UU_UAV,
                        peer: None,
                    },
                    &[MULTI_UU_WINDOW],
                    composite,
                ));
                v
            }
            Scenario::FaultsNlos => {
                let [a, b] = FLAKY_LINK;
                vec![
                    f(
                        FaultTarget::Ub {
                            uav: NLOS_UAV,
                            station: NLOS_STATION,
                        },
                        &[NLOS_WINDOW],
                        FaultKind::Nlos(nlos_fault()),
                    ),
                    f(
                        FaultTarget::Uu {
                            uav: a,
                            peer: Some(b),
                        },
                        &[FLAKY_WINDOW],
                        FaultKind::Flaky(FLAKY),
                    ),
                    f(
                        FaultTarget::Uu {
                            uav: b,
                            peer: Some(a),
                        },
                        &[FLAKY_WINDOW],
                        FaultKind::Flaky(FLAKY),
                    ),
                ]
            }
            Scenario::Exp1 | Scenario::Exp2 | Scenario::Exp3 | Scenario::Exp4 => Vec::new(),
        }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scenario {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Self::from_name(s)
    }
}

/// Which version of a fault scenario to simulate (spec §11): the same
/// trajectories and noise draws in all three (common random numbers). On a
/// scenario without faults the three are the same dataset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Twin {
    /// The scenario with its faults (their status `injected`).
    #[default]
    Faulted,
    /// The fault-free twin: no fault is added to any row; the dataset still
    /// declares the faults, with status `absent`.
    NoFaults,
    /// Clairvoyant exclusion: the faulted data with exactly the faulty rows
    /// removed (the rows a fault adds an error to: every targeted row inside
    /// its windows, except the good blocks of a flaky fault); every other row
    /// as faulted. The dataset declares the faults with status `dropped`.
    DropFaulty,
}

impl Twin {
    /// The status the dataset gives its declared faults.
    pub fn status(self) -> FaultStatus {
        match self {
            Twin::Faulted => FaultStatus::Injected,
            Twin::NoFaults => FaultStatus::Absent,
            Twin::DropFaulty => FaultStatus::Dropped,
        }
    }
}

/// Noise, loss, mask, fault and initial-error parameters; `Default` is the spec's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// U-B per-link range noise std, metres (2.0).
    pub sigma_ub_m: f64,
    /// U-U per-link range noise std, metres (1.5).
    pub sigma_uu_m: f64,
    /// Exp. 3 probability that a range row is lost (0.2).
    pub loss_prob: f64,
    /// Exp. 4 elevation mask, degrees (10).
    pub mask_deg: f64,
    /// The composite fault model of exp1-faults, faults-ref and
    /// faults-multi's U-U fault (the paper's, spec §9).
    pub fault: FaultModel,
    /// Initial position error std per axis, metres (10).
    pub sigma_p0_m: f64,
    /// Initial velocity error std per axis, m/s (5).
    pub sigma_v0_mps: f64,
    /// Faulted data, its fault-free twin, or its clairvoyant twin.
    pub twin: Twin,
    /// The route [`simulate_with`] flies (default [`Route::Paper`]).
    pub route: Route,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            sigma_ub_m: 2.0,
            sigma_uu_m: 1.5,
            loss_prob: 0.2,
            mask_deg: 10.0,
            fault: FaultModel::default(),
            sigma_p0_m: 10.0,
            sigma_v0_mps: 5.0,
            twin: Twin::Faulted,
            route: Route::Paper,
        }
    }
}

impl SimConfig {
    /// Checks every value's domain.
    pub fn check(&self) -> Result<(), SimError> {
        let std_ok = |s: f64| s.is_finite() && s >= 0.0;
        if !(std_ok(self.sigma_ub_m)
            && std_ok(self.sigma_uu_m)
            && std_ok(self.sigma_p0_m)
            && std_ok(self.sigma_v0_mps))
        {
            return Err(SimError::BadParameter(
                "a noise std is negative or not finite".into(),
            ));
        }
        if !(0.0..=1.0).contains(&self.loss_prob) {
            return Err(SimError::BadParameter("loss_prob outside [0, 1]".into()));
        }
        if !(-90.0..=90.0).contains(&self.mask_deg) {
            return Err(SimError::BadParameter("mask_deg outside [-90, 90]".into()));
        }
        self.fault.check()
    }
}

/// Truth laid out as [`trajectory::generate`] makes it: row `k * uavs + i` is
/// epoch `k` of UAV `i`. Returns (epochs, uavs).
fn truth_layout(truth: &[TruthRow]) -> Result<(u32, usize), SimError> {
    let uavs = truth.iter().take_while(|r| r.epoch == 0).count();
    if uavs == 0 || uavs > MAX_ID || !truth.len().is_multiple_of(uavs) {
        return Err(SimError::BadParameter(
            "truth must hold every UAV at every epoch from 0".into(),
        ));
    }
    for (n, r) in truth.iter().enumerate() {
        if r.epoch as usize != n / uavs || r.uav != n % uavs {
            return Err(SimError::BadParameter(format!(
                "truth row {n} is (epoch {}, uav {}), expected (epoch {}, uav {})",
                r.epoch,
                r.uav,
                n / uavs,
                n % uavs
            )));
        }
    }
    Ok(((truth.len() / uavs) as u32, uavs))
}

/// The U-B rows of `scenario` on `site` (normally `scenario.site()`) for truth laid out by
/// [`trajectory::generate`], sorted by (epoch, uav, station); the faults of
/// [`Scenario::faults`] as `cfg.twin` says.
pub fn ub_rows(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: &[TruthRow],
    site: &Site,
    seed: u64,
    run: u32,
) -> Result<Vec<UbRow>, SimError> {
    cfg.check()?;
    truth_layout(truth)?;
    if site.stations.iter().any(|s| s.id >= MAX_ID) {
        return Err(SimError::BadSite("station id too large".into()));
    }
    let faults = match cfg.twin {
        Twin::NoFaults => Vec::new(),
        Twin::Faulted | Twin::DropFaulty => scenario.faults(cfg.fault),
    };
    let drop = cfg.twin == Twin::DropFaulty;
    let mut noise = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbNoise);
    let mut loss = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbLoss);
    let mut fault_draws = FaultDraws::new(Rows::Ub, seed, run);
    let mask = cfg.mask_deg.to_radians();
    let mut rows = Vec::with_capacity(truth.len() * site.stations.len());
    for r in truth {
        for st in &site.stations {
            let (k, i, b) = (r.epoch, r.uav, st.id);
            if scenario.has_mask() && elevation(&st.enu, &r.state.pos) < mask {
                continue;
            }
            if scenario.has_loss() && loss.uniform(k, i, b) < cfg.loss_prob {
                continue;
            }
            let mut range =
                distance(&r.state.pos, &st.enu) + cfg.sigma_ub_m * noise.normal(k, i, b);
            if fault_draws.apply(&faults, k, i, b, &mut range) && drop {
                continue;
            }
            rows.push(UbRow {
                epoch: k,
                t_s: r.t_s,
                uav: i,
                station: b,
                range_m: range.max(1e-3),
            });
        }
    }
    Ok(rows)
}

/// The U-U noise and fault generator shared by [`uu_rows`] and the replay's
/// redraw: one row of UAV `uav` to `peer` at `epoch` over true distance `d`.
#[derive(Debug)]
pub(crate) struct UuNoise {
    sigma: f64,
    noise: Draws,
    faults: FaultDraws,
}

impl UuNoise {
    pub(crate) fn new(sigma: f64, seed: u64, run: u32) -> Self {
        Self {
            sigma,
            noise: Draws::new(Domain::MonteCarlo, seed, run, Stream::UuNoise),
            faults: FaultDraws::new(Rows::Uu, seed, run),
        }
    }

    /// The range (clamped to 1 mm) and whether a fault of `faults` made the
    /// row faulty. Precondition: `uav`, `peer` < [`MAX_ID`].
    pub(crate) fn range(
        &mut self,
        d: f64,
        epoch: u32,
        uav: usize,
        peer: usize,
        faults: &[Fault],
    ) -> (f64, bool) {
        let mut range = d + self.sigma * self.noise.normal(epoch, uav, peer);
        let faulty = self.faults.apply(faults, epoch, uav, peer, &mut range);
        (range.max(1e-3), faulty)
    }
}

/// The U-U rows of `scenario` for truth laid out by [`trajectory::generate`]:
/// every ordered pair, sorted by (epoch, uav, peer); the faults of
/// [`Scenario::faults`] as `cfg.twin` says.
pub fn uu_rows(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: &[TruthRow],
    seed: u64,
    run: u32,
) -> Result<Vec<UuRow>, SimError> {
    cfg.check()?;
    let (_, uavs) = truth_layout(truth)?;
    let faults = match cfg.twin {
        Twin::NoFaults => Vec::new(),
        Twin::Faulted | Twin::DropFaulty => scenario.faults(cfg.fault),
    };
    let drop = cfg.twin == Twin::DropFaulty;
    let mut uu_gen = UuNoise::new(cfg.sigma_uu_m, seed, run);
    let mut loss = Draws::new(Domain::MonteCarlo, seed, run, Stream::UuLoss);
    let mut rows = Vec::with_capacity(truth.len() * uavs.saturating_sub(1));
    for epoch_rows in truth.chunks(uavs) {
        for a in epoch_rows {
            for b in epoch_rows {
                let (k, i, j) = (a.epoch, a.uav, b.uav);
                if i == j {
                    continue;
                }
                if scenario.has_loss() && loss.uniform(k, i, j) < cfg.loss_prob {
                    continue;
                }
                let d = distance(&a.state.pos, &b.state.pos);
                let (range_m, faulty) = uu_gen.range(d, k, i, j, &faults);
                if faulty && drop {
                    continue;
                }
                rows.push(UuRow {
                    epoch: k,
                    t_s: a.t_s,
                    uav: i,
                    peer: j,
                    range_m,
                });
            }
        }
    }
    Ok(rows)
}

/// The initial estimate (`init.csv`): each UAV's truth at epoch 0 plus
/// N(0, `sigma_p0_m`^2) per position axis and N(0, `sigma_v0_mps`^2) per
/// velocity axis, from the initial-error stream of `(seed, run)`.
/// `truth0[i]` is UAV `i`'s truth (at most [`MAX_ID`] UAVs).
pub fn initial_estimate(
    cfg: &SimConfig,
    truth0: &[Kinematic],
    seed: u64,
    run: u32,
) -> Vec<Kinematic> {
    let mut d = Draws::new(Domain::MonteCarlo, seed, run, Stream::InitError);
    truth0
        .iter()
        .enumerate()
        .map(|(i, s)| Kinematic {
            pos: std::array::from_fn(|ax| s.pos[ax] + cfg.sigma_p0_m * d.normal(0, i, ax)),
            vel: std::array::from_fn(|ax| s.vel[ax] + cfg.sigma_v0_mps * d.normal(0, i, 3 + ax)),
        })
        .collect()
}

/// Clips `window` to `[0, epochs)`; `None` when nothing is left.
fn clip(window: [u32; 2], epochs: u32) -> Option<[u32; 2]> {
    let w = [window[0], window[1].min(epochs)];
    (w[0] < w[1]).then_some(w)
}

/// The evaluation periods written into the dataset's meta, clipped to
/// `[0, epochs)` (a period with no epoch left is omitted), all for every UAV
/// (`uav` absent: a fault on one UAV's rows reaches the others through
/// cooperation, so each is evaluated for all, as the paper's Table 7 does):
///
/// * a fault scenario: `normal`, every epoch outside its fault windows, then
///   one period per fault window named for its fault
///   ([`Scenario::fault_windows`]: exp1-faults `uu-fault` [1000, 1500),
///   `ub-fault` [2000, 2500), `concurrent` [3000, 3500); faults-ref `f-ref`;
///   faults-multi `f-2st`, `f-uu`; faults-nlos `f-nlos`, `f-link`);
///   `normal` is written too (a choice): an evaluator then needs no
///   knowledge of which names are fault windows, and a reader sees the
///   complement explicitly;
/// * every scenario: `post-convergence`, epochs >= 300.
///
/// `all` (every epoch) is left to the evaluator, as for any dataset.
pub fn periods(scenario: Scenario, epochs: u32) -> Vec<Period> {
    let mut out = Vec::new();
    let windows = scenario.fault_windows();
    if !windows.is_empty() {
        let mut normal = Vec::new();
        let mut start = 0;
        for (_, w) in windows {
            if let Some(c) = clip([start, w[0]], epochs) {
                normal.push(c);
            }
            start = w[1];
        }
        if let Some(c) = clip([start, epochs], epochs) {
            normal.push(c);
        }
        if !normal.is_empty() {
            out.push(Period {
                name: "normal".into(),
                uav: None,
                epochs: normal,
            });
        }
        for (name, w) in windows {
            if let Some(c) = clip(*w, epochs) {
                out.push(Period {
                    name: (*name).into(),
                    uav: None,
                    epochs: vec![c],
                });
            }
        }
    }
    if let Some(c) = clip([POST_CONVERGENCE_EPOCH, epochs], epochs) {
        out.push(Period {
            name: "post-convergence".into(),
            uav: None,
            epochs: vec![c],
        });
    }
    out
}

/// Monte Carlo run `run` of `scenario` with the spec's parameters over
/// `epochs` epochs (spec §9 wants at least 4000; [`trajectory::DEFAULT_EPOCHS`]
/// is 4200) of the paper route ([`RoutePlan::paper`]): name = scenario name, 10 Hz, 3 UAVs,
/// `t_s = epoch / 10`, with `init` and `truth`.
///
/// Errors: `epochs` outside `1..=MAX_EPOCHS`.
pub fn simulate(scenario: Scenario, seed: u64, run: u32, epochs: u32) -> Result<Dataset, SimError> {
    simulate_with(&SimConfig::default(), scenario, seed, run, epochs)
}

/// [`simulate`] with explicit parameters, on the route `cfg.route`.
pub fn simulate_with(
    cfg: &SimConfig,
    scenario: Scenario,
    seed: u64,
    run: u32,
    epochs: u32,
) -> Result<Dataset, SimError> {
    let truth = trajectory::generate(&RoutePlan::of(cfg.route), epochs)?;
    simulate_on_truth(cfg, scenario, truth, seed, run)
}

/// [`simulate_with`] on a given truth (laid out as [`trajectory::generate`]
/// makes it, at [`RATE_HZ`]); lets a Monte Carlo driver generate the
/// trajectory once and share it between runs. The dataset declares the
/// scenario's faults (`[[fault]]`, format version 2; none: version 1) with
/// the status of `cfg.twin`: the same declaration in the three twins, so a
/// twin says what it is a twin of.
pub fn simulate_on_truth(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: Vec<TruthRow>,
    seed: u64,
    run: u32,
) -> Result<Dataset, SimError> {
    let (epochs, uavs) = truth_layout(&truth)?;
    let site = scenario.site();
    let ub = ub_rows(cfg, scenario, &truth, &site, seed, run)?;
    let uu = uu_rows(cfg, scenario, &truth, seed, run)?;
    let truth0: Vec<Kinematic> = truth[..uavs].iter().map(|r| r.state).collect();
    let init = initial_estimate(cfg, &truth0, seed, run);
    let status = cfg.twin.status();
    let faults: Vec<Fault> = scenario
        .faults(cfg.fault)
        .into_iter()
        .map(|f| Fault { status, ..f })
        .collect();
    Ok(Dataset {
        meta: Meta {
            format_version: if faults.is_empty() {
                1
            } else {
                FAULTS_FORMAT_VERSION
            },
            name: scenario.name().into(),
            rate_hz: RATE_HZ,
            uavs,
            frame: FRAME.into(),
            periods: periods(scenario, epochs),
            faults,
        },
        site,
        ub,
        uu,
        init: Some(init),
        truth: Some(truth),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim::fault::in_window;
    use crate::sim::site::STATIONS_ENU;
    use std::collections::{HashMap, HashSet};

    const EPOCHS: u32 = 4000;

    /// Structural invariants of a dataset (dataset/model.rs).
    pub(crate) fn check_invariants(ds: &Dataset) {
        if let Err(e) = ds.validate() {
            panic!("simulated dataset {} fails validation: {e}", ds.meta.name);
        }
        let ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
        assert!(ids.windows(2).all(|w| w[0] < w[1]));
        assert!(ids.contains(&ds.site.reference));
        let key_ub: Vec<(u32, usize, usize)> =
            ds.ub.iter().map(|r| (r.epoch, r.uav, r.station)).collect();
        assert!(
            key_ub.windows(2).all(|w| w[0] < w[1]),
            "ub rows not strictly sorted"
        );
        let key_uu: Vec<(u32, usize, usize)> =
            ds.uu.iter().map(|r| (r.epoch, r.uav, r.peer)).collect();
        assert!(
            key_uu.windows(2).all(|w| w[0] < w[1]),
            "uu rows not strictly sorted"
        );
        for r in &ds.ub {
            assert!(r.range_m.is_finite() && r.range_m > 0.0);
            assert!(r.uav < ds.meta.uavs && ids.contains(&r.station));
            assert_eq!(r.t_s, f64::from(r.epoch) / 10.0);
        }
        for r in &ds.uu {
            assert!(r.range_m.is_finite() && r.range_m > 0.0);
            assert!(r.uav < ds.meta.uavs && r.peer < ds.meta.uavs && r.uav != r.peer);
            assert_eq!(r.t_s, f64::from(r.epoch) / 10.0);
        }
        for p in &ds.meta.periods {
            assert!(p.epochs.iter().all(|w| w[0] < w[1]));
        }
    }

    fn truth_map(ds: &Dataset) -> HashMap<(u32, usize), [f64; 3]> {
        ds.truth
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| ((r.epoch, r.uav), r.state.pos))
            .collect()
    }

    fn ub_errors(ds: &Dataset) -> Vec<f64> {
        let t = truth_map(ds);
        ds.ub
            .iter()
            .map(|r| r.range_m - distance(&t[&(r.epoch, r.uav)], &STATIONS_ENU[r.station]))
            .collect()
    }

    fn uu_errors(ds: &Dataset) -> Vec<((u32, usize, usize), f64)> {
        let t = truth_map(ds);
        ds.uu
            .iter()
            .map(|r| {
                let d = distance(&t[&(r.epoch, r.uav)], &t[&(r.epoch, r.peer)]);
                ((r.epoch, r.uav, r.peer), r.range_m - d)
            })
            .collect()
    }

    fn mean_std(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let v = x.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / (n - 1.0);
        (m, v.sqrt())
    }

    #[test]
    fn scenario_names_round_trip() {
        for s in Scenario::ALL {
            assert_eq!(Scenario::from_name(s.name()), Ok(s));
            assert_eq!(s.to_string().parse::<Scenario>(), Ok(s));
        }
        assert!(matches!(
            Scenario::from_name("exp5"),
            Err(SimError::UnknownScenario(_))
        ));
    }

    #[test]
    fn exp1_rows_and_noise_statistics() {
        let ds = simulate(Scenario::Exp1, 42, 0, EPOCHS).unwrap();
        check_invariants(&ds);
        assert_eq!(ds.meta.name, "exp1");
        assert_eq!(ds.meta.rate_hz, 10.0);
        assert_eq!(ds.meta.uavs, 3);
        assert_eq!(ds.ub.len(), EPOCHS as usize * 3 * 6);
        assert_eq!(ds.uu.len(), EPOCHS as usize * 3 * 2);
        assert_eq!(
            ds.meta.periods,
            vec![Period {
                name: "post-convergence".into(),
                uav: None,
                epochs: vec![[300, EPOCHS]],
            }]
        );
        // 72000 U-B draws: std of the mean 2/sqrt(72000) = 0.0075 m, of the std ~0.0053 m.
        let (m, s) = mean_std(&ub_errors(&ds));
        assert!(m.abs() < 0.04, "ub mean {m}");
        assert!((s - 2.0).abs() < 0.03, "ub std {s}");
        // 24000 U-U draws: std of the mean 0.0097 m, of the std ~0.0069 m.
        let e: Vec<f64> = uu_errors(&ds).into_iter().map(|(_, e)| e).collect();
        let (m, s) = mean_std(&e);
        assert!(m.abs() < 0.05, "uu mean {m}");
        assert!((s - 1.5).abs() < 0.035, "uu std {s}");
        // The two copies of a link carry independent draws: their correlation is ~0.
        let mut by_key: HashMap<(u32, usize, usize), f64> = HashMap::new();
        for (k, e) in uu_errors(&ds) {
            by_key.insert(k, e);
        }
        let pairs: Vec<(f64, f64)> = by_key
            .iter()
            .filter(|(k, _)| k.1 < k.2)
            .map(|(k, e)| (*e, by_key[&(k.0, k.2, k.1)]))
            .collect();
        let corr = pairs.iter().map(|(a, b)| a * b).sum::<f64>() / (pairs.len() as f64 * 2.25);
        assert!(corr.abs() < 0.05, "copy correlation {corr}");
    }

    #[test]
    fn initial_estimate_error_statistics() {
        let mut pos = Vec::new();
        let mut vel = Vec::new();
        for run in 0..400 {
            let ds = simulate(Scenario::Exp1, 9, run, 1).unwrap();
            let truth = ds.truth.as_ref().unwrap();
            for (i, k) in ds.init.as_ref().unwrap().iter().enumerate() {
                for ax in 0..3 {
                    pos.push(k.pos[ax] - truth[i].state.pos[ax]);
                    vel.push(k.vel[ax] - truth[i].state.vel[ax]);
                }
            }
        }
        // 3600 samples: std of the std ~1.2 %.
        let (mp, sp) = mean_std(&pos);
        let (mv, sv) = mean_std(&vel);
        assert!(mp.abs() < 0.6 && (sp - 10.0).abs() < 0.5, "{mp} {sp}");
        assert!(mv.abs() < 0.3 && (sv - 5.0).abs() < 0.25, "{mv} {sv}");
    }

    #[test]
    fn determinism_and_run_dependence() {
        let a = simulate(Scenario::Exp3, 7, 3, 500).unwrap();
        let b = simulate(Scenario::Exp3, 7, 3, 500).unwrap();
        assert_eq!(a, b);
        let c = simulate(Scenario::Exp3, 7, 4, 500).unwrap();
        assert_eq!(a.truth, c.truth, "the truth does not depend on the run");
        assert_ne!(a.ub, c.ub);
        assert_ne!(a.uu, c.uu);
        assert_ne!(a.init, c.init);
        let d = simulate(Scenario::Exp3, 8, 3, 500).unwrap();
        assert_ne!(a.ub, d.ub);
        // Same draws from any thread.
        let e = std::thread::spawn(|| simulate(Scenario::Exp3, 7, 3, 500).unwrap())
            .join()
            .unwrap();
        assert_eq!(a, e);
    }

    #[test]
    fn common_random_numbers_across_scenarios() {
        let e1 = simulate(Scenario::Exp1, 11, 5, EPOCHS).unwrap();
        let f = simulate(Scenario::Exp1Faults, 11, 5, EPOCHS).unwrap();
        assert_eq!(e1.init, f.init);
        assert_eq!(e1.ub.len(), f.ub.len());
        assert_eq!(e1.uu.len(), f.uu.len());
        let in_any = |k: u32, ws: &[[u32; 2]]| ws.iter().any(|w| in_window(k, *w));
        let mut differ_ub = 0;
        for (a, b) in e1.ub.iter().zip(&f.ub) {
            assert_eq!((a.epoch, a.uav, a.station), (b.epoch, b.uav, b.station));
            let faulty = a.uav == 2
                && a.station == 1
                && in_any(a.epoch, &[UB_FAULT_WINDOW, CONCURRENT_WINDOW]);
            if faulty {
                differ_ub += usize::from(a.range_m != b.range_m);
            } else {
                assert_eq!(a, b);
            }
        }
        assert_eq!(differ_ub, 1000);
        let mut differ_uu = 0;
        for (a, b) in e1.uu.iter().zip(&f.uu) {
            let faulty = a.uav == 2 && in_any(a.epoch, &[UU_FAULT_WINDOW, CONCURRENT_WINDOW]);
            if faulty {
                differ_uu += usize::from(a.range_m != b.range_m);
            } else {
                assert_eq!(a, b, "peer rows to UAV3 are not faulted");
            }
        }
        assert_eq!(differ_uu, 2000);
        // Exp. 2 and Exp. 3 rows are the same draws as Exp. 1's.
        let e1_ub: HashMap<(u32, usize, usize), f64> = e1
            .ub
            .iter()
            .map(|r| ((r.epoch, r.uav, r.station), r.range_m))
            .collect();
        for s in [Scenario::Exp2, Scenario::Exp3, Scenario::Exp4] {
            let ds = simulate(s, 11, 5, EPOCHS).unwrap();
            for r in &ds.ub {
                assert_eq!(r.range_m, e1_ub[&(r.epoch, r.uav, r.station)]);
            }
        }
    }

    #[test]
    fn exp2_uses_four_stations() {
        let ds = simulate(Scenario::Exp2, 1, 0, 200).unwrap();
        check_invariants(&ds);
        let ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
        assert_eq!(ids, vec![0, 1, 2, 3]);
        assert_eq!(ds.ub.len(), 200 * 3 * 4);
        assert!(ds.ub.iter().all(|r| r.station <= 3));
    }

    #[test]
    fn exp3_loses_a_fifth_of_the_rows() {
        let ds = simulate(Scenario::Exp3, 3, 1, EPOCHS).unwrap();
        check_invariants(&ds);
        let ub_frac = 1.0 - ds.ub.len() as f64 / f64::from(EPOCHS * 18);
        let uu_frac = 1.0 - ds.uu.len() as f64 / f64::from(EPOCHS * 6);
        // Binomial std: 0.0015 (U-B), 0.0026 (U-U).
        assert!((ub_frac - 0.2).abs() < 0.008, "ub loss {ub_frac}");
        assert!((uu_frac - 0.2).abs() < 0.012, "uu loss {uu_frac}");
    }

    #[test]
    fn exp4_masks_low_elevations() {
        let ds = simulate(Scenario::Exp4, 3, 1, EPOCHS).unwrap();
        check_invariants(&ds);
        let t = truth_map(&ds);
        let mask = 10f64.to_radians();
        for r in &ds.ub {
            assert!(elevation(&STATIONS_ENU[r.station], &t[&(r.epoch, r.uav)]) >= mask);
        }
        // Every masked-out link is really below the mask, and the mask bites.
        let kept = ds.ub.len();
        let expected = ds
            .truth
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| {
                STATIONS_ENU
                    .iter()
                    .filter(|s| elevation(s, &r.state.pos) >= mask)
                    .count()
            })
            .sum::<usize>();
        assert_eq!(kept, expected);
        assert!(
            kept < EPOCHS as usize * 18 * 9 / 10,
            "mask removed too little: {kept}"
        );
        assert!(
            kept > EPOCHS as usize * 3 * 2,
            "mask removed too much: {kept}"
        );
        assert_eq!(ds.uu.len(), EPOCHS as usize * 6);
    }

    #[test]
    fn fault_ramp_and_statistics() {
        let m = FaultModel::default();
        assert_eq!(m.bias(1000, UU_FAULT_WINDOW), 0.0);
        assert_eq!(m.bias(1125, UU_FAULT_WINDOW), 1.0);
        assert_eq!(m.bias(1250, UU_FAULT_WINDOW), 2.0);
        assert_eq!(m.bias(1499, UU_FAULT_WINDOW), 2.0);
        assert_eq!(m.bias(1500, UU_FAULT_WINDOW), 0.0);
        assert_eq!(m.bias(3050, CONCURRENT_WINDOW), 0.4);
        // UAV3's U-U rows, second half of [1000, 1500), pooled over runs:
        // mean 2 + 0.05 * 20 = 3 m, std sqrt(1.5^2 + 8^2 + 0.0475 * 400) = 9.2 m.
        let mut second_half = Vec::new();
        let mut first_half = Vec::new();
        let mut ub_fault = Vec::new();
        for run in 0..4 {
            let ds = simulate(Scenario::Exp1Faults, 5, run, EPOCHS).unwrap();
            check_invariants(&ds);
            for ((k, i, _), e) in uu_errors(&ds) {
                if i == 2 && (1250..1500).contains(&k) {
                    second_half.push(e);
                }
                if i == 2 && (1000..1250).contains(&k) {
                    first_half.push(e);
                }
            }
            let t = truth_map(&ds);
            for r in ds.ub.iter().filter(|r| r.uav == 2 && r.station == 1) {
                if (2250..2500).contains(&r.epoch) {
                    ub_fault.push(r.range_m - distance(&t[&(r.epoch, 2)], &STATIONS_ENU[1]));
                }
            }
        }
        // 2000 samples each: std of the mean 0.21 m.
        let (mean2, std2) = mean_std(&second_half);
        assert!((mean2 - 3.0).abs() < 0.75, "second-half mean {mean2}");
        assert!((std2 - 9.2).abs() < 0.8, "second-half std {std2}");
        // First half: mean ramp 1 m + 1 m outliers = 2 m.
        let (mean1, _) = mean_std(&first_half);
        assert!((mean1 - 2.0).abs() < 0.75, "first-half mean {mean1}");
        // U-B fault: 1000 samples, std of the mean 0.3 m.
        let (meanb, stdb) = mean_std(&ub_fault);
        assert!((meanb - 3.0).abs() < 1.0, "ub fault mean {meanb}");
        assert!((stdb - 9.2).abs() < 1.0, "ub fault std {stdb}");
        // Outliers exist: the fault error exceeds 20 m sometimes.
        assert!(second_half.iter().filter(|e| **e > 25.0).count() > 10);
    }

    #[test]
    fn fault_periods() {
        let p = periods(Scenario::Exp1Faults, EPOCHS);
        let get = |n: &str| p.iter().find(|x| x.name == n).unwrap().clone();
        assert_eq!(get("uu-fault").epochs, vec![[1000, 1500]]);
        assert_eq!(get("ub-fault").epochs, vec![[2000, 2500]]);
        assert_eq!(get("concurrent").epochs, vec![[3000, 3500]]);
        assert_eq!(
            get("normal").epochs,
            vec![[0, 1000], [1500, 2000], [2500, 3000], [3500, 4000]]
        );
        for n in ["uu-fault", "ub-fault", "concurrent", "normal"] {
            assert_eq!(get(n).uav, None, "evaluated for every UAV");
        }
        assert_eq!(get("post-convergence").epochs, vec![[300, 4000]]);
        assert_eq!(get("post-convergence").uav, None);
        // Clipped to short datasets; empty periods omitted.
        let short = periods(Scenario::Exp1Faults, 1200);
        let names: Vec<&str> = short.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, vec!["normal", "uu-fault", "post-convergence"]);
        assert_eq!(short[1].epochs, vec![[1000, 1200]]);
        assert!(periods(Scenario::Exp2, 300).is_empty());
    }

    #[test]
    fn datasets_round_trip_through_the_files() {
        let dir = std::env::temp_dir().join(format!("dgcc-sim-test-{}", std::process::id()));
        for s in [Scenario::Exp1Faults, Scenario::Exp2, Scenario::FaultsNlos] {
            let ds = simulate(s, 3, 2, 400).unwrap();
            let sub = dir.join(s.name());
            crate::dataset::write_dataset(&ds, &sub).unwrap();
            let back = crate::dataset::read_dataset(&sub).unwrap();
            assert_eq!(back, ds);
        }
        // A twin's fault declarations round-trip too.
        let cfg = SimConfig {
            twin: Twin::DropFaulty,
            ..SimConfig::default()
        };
        let ds = simulate_with(&cfg, Scenario::FaultsMulti, 3, 2, 1200).unwrap();
        let sub = dir.join("faults-multi-drop");
        crate::dataset::write_dataset(&ds, &sub).unwrap();
        assert_eq!(crate::dataset::read_dataset(&sub).unwrap(), ds);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(matches!(
            simulate(Scenario::Exp1, 0, 0, 0),
            Err(SimError::BadEpochs(0))
        ));
        let cfg = SimConfig {
            loss_prob: 1.5,
            ..SimConfig::default()
        };
        assert!(simulate_with(&cfg, Scenario::Exp3, 0, 0, 10).is_err());
        let cfg = SimConfig {
            sigma_ub_m: -1.0,
            ..SimConfig::default()
        };
        assert!(simulate_with(&cfg, Scenario::Exp1, 0, 0, 10).is_err());
        let mut truth = trajectory::generate(&RoutePlan::paper(), 10).unwrap();
        truth.swap(3, 4);
        assert!(simulate_on_truth(&SimConfig::default(), Scenario::Exp1, truth, 0, 0).is_err());
    }

    // ------------------------------------------------------------ fault families

    /// (scenario, seed, run, U-B?, epoch, uav, station|peer, error in m):
    /// range minus true distance, computed before the fault families were
    /// added (the values depend on the noise draws only, not on the route).
    #[allow(clippy::type_complexity)]
    const PINNED_ERRORS: [(Scenario, u64, u32, bool, u32, usize, usize, f64); 30] = [
        (Scenario::Exp1, 1, 0, true, 1200, 2, 1, 0.237354895),
        (Scenario::Exp1, 1, 0, true, 2200, 2, 1, 2.530144208),
        (Scenario::Exp1, 1, 0, true, 3400, 2, 1, 4.922761880),
        (Scenario::Exp1, 1, 0, true, 2200, 0, 1, -2.994205595),
        (Scenario::Exp1, 1, 0, true, 2200, 2, 0, -2.250866851),
        (Scenario::Exp1, 1, 0, false, 1200, 2, 0, -0.534473576),
        (Scenario::Exp1, 1, 0, false, 1300, 2, 1, -1.294352806),
        (Scenario::Exp1, 1, 0, false, 3200, 2, 0, 1.793277503),
        (Scenario::Exp1, 1, 0, false, 1200, 0, 2, 1.349070016),
        (Scenario::Exp1, 1, 0, false, 2200, 2, 0, 0.028777281),
        (Scenario::Exp1Faults, 1, 0, true, 1200, 2, 1, 0.237354895),
        (Scenario::Exp1Faults, 1, 0, true, 2200, 2, 1, -0.437107364),
        (Scenario::Exp1Faults, 1, 0, true, 3400, 2, 1, 29.678207094),
        (Scenario::Exp1Faults, 1, 0, true, 2200, 0, 1, -2.994205595),
        (Scenario::Exp1Faults, 1, 0, true, 2200, 2, 0, -2.250866851),
        (Scenario::Exp1Faults, 1, 0, false, 1200, 2, 0, 24.910000896),
        (Scenario::Exp1Faults, 1, 0, false, 1300, 2, 1, 0.653608179),
        (Scenario::Exp1Faults, 1, 0, false, 3200, 2, 0, -1.297860255),
        (Scenario::Exp1Faults, 1, 0, false, 1200, 0, 2, 1.349070016),
        (Scenario::Exp1Faults, 1, 0, false, 2200, 2, 0, 0.028777281),
        (Scenario::Exp1Faults, 7, 3, true, 1200, 2, 1, -3.132641467),
        (Scenario::Exp1Faults, 7, 3, true, 2200, 2, 1, 3.070413223),
        (Scenario::Exp1Faults, 7, 3, true, 3400, 2, 1, -4.817339690),
        (Scenario::Exp1Faults, 7, 3, true, 2200, 0, 1, 3.464939858),
        (Scenario::Exp1Faults, 7, 3, true, 2200, 2, 0, 0.194886449),
        (Scenario::Exp1Faults, 7, 3, false, 1200, 2, 0, 4.753289118),
        (Scenario::Exp1Faults, 7, 3, false, 1300, 2, 1, 0.632224489),
        (Scenario::Exp1Faults, 7, 3, false, 3200, 2, 0, -2.927400260),
        (Scenario::Exp1Faults, 7, 3, false, 1200, 0, 2, 0.317461148),
        (Scenario::Exp1Faults, 7, 3, false, 2200, 2, 0, 1.402647389),
    ];

    #[test]
    fn exp1_and_exp1_faults_are_unchanged() {
        for (sc, seed, run) in [
            (Scenario::Exp1, 1, 0),
            (Scenario::Exp1Faults, 1, 0),
            (Scenario::Exp1Faults, 7, 3),
        ] {
            let ds = simulate(sc, seed, run, EPOCHS).unwrap();
            let t = truth_map(&ds);
            for p in PINNED_ERRORS
                .iter()
                .filter(|p| (p.0, p.1, p.2) == (sc, seed, run))
            {
                let (_, _, _, ub, k, i, j, want) = *p;
                let got = if ub {
                    let r = ds
                        .ub
                        .iter()
                        .find(|r| (r.epoch, r.uav, r.station) == (k, i, j));
                    r.unwrap().range_m - distance(&t[&(k, i)], &STATIONS_ENU[j])
                } else {
                    let r = ds.uu.iter().find(|r| (r.epoch, r.uav, r.peer) == (k, i, j));
                    r.unwrap().range_m - distance(&t[&(k, i)], &t[&(k, j)])
                };
                assert!((got - want).abs() < 1e-6, "{sc} {p:?}: {got}");
            }
            // Bit for bit, every row: the pre-family formula from the raw draws.
            let d = |s| Draws::new(Domain::MonteCarlo, seed, run, s);
            let (mut ub_n, mut uu_n) = (d(Stream::UbNoise), d(Stream::UuNoise));
            let (mut ub_fn, mut ub_fo) = (d(Stream::UbFaultNoise), d(Stream::UbFaultOutlier));
            let (mut uu_fn, mut uu_fo) = (d(Stream::UuFaultNoise), d(Stream::UuFaultOutlier));
            let faulted = sc == Scenario::Exp1Faults;
            let window = |k: u32, ws: &[[u32; 2]]| ws.iter().copied().find(|w| in_window(k, *w));
            let paper = |k: u32, w: [u32; 2], n: &mut Draws, o: &mut Draws, i, j| {
                let half = f64::from(w[1] - w[0]) / 2.0;
                let bias = 2.0 * (f64::from(k - w[0]) / half).min(1.0);
                let mut e = bias + 8.0 * n.normal(k, i, j);
                if o.uniform(k, i, j) < 0.05 {
                    e += 20.0;
                }
                e
            };
            assert_eq!(ds.ub.len(), EPOCHS as usize * 18);
            for r in &ds.ub {
                let (k, i, b) = (r.epoch, r.uav, r.station);
                let mut want = distance(&t[&(k, i)], &STATIONS_ENU[b]) + 2.0 * ub_n.normal(k, i, b);
                if let Some(w) = window(k, &[UB_FAULT_WINDOW, CONCURRENT_WINDOW])
                    && faulted
                    && (i, b) == (2, 1)
                {
                    want += paper(k, w, &mut ub_fn, &mut ub_fo, i, b);
                }
                assert_eq!(r.range_m.to_bits(), want.to_bits(), "{sc} {r:?}");
            }
            assert_eq!(ds.uu.len(), EPOCHS as usize * 6);
            for r in &ds.uu {
                let (k, i, j) = (r.epoch, r.uav, r.peer);
                let mut want = distance(&t[&(k, i)], &t[&(k, j)]) + 1.5 * uu_n.normal(k, i, j);
                if let Some(w) = window(k, &[UU_FAULT_WINDOW, CONCURRENT_WINDOW])
                    && faulted
                    && i == 2
                {
                    want += paper(k, w, &mut uu_fn, &mut uu_fo, i, j);
                }
                assert_eq!(r.range_m.to_bits(), want.to_bits(), "{sc} {r:?}");
            }
        }
        // Exp. 1 stays a format-1 dataset without faults.
        let e1 = simulate(Scenario::Exp1, 1, 0, 10).unwrap();
        assert_eq!(e1.meta.format_version, 1);
        assert!(e1.meta.faults.is_empty());
    }

    fn twin(sc: Scenario, twin: Twin, seed: u64, run: u32) -> Dataset {
        let cfg = SimConfig {
            twin,
            ..SimConfig::default()
        };
        simulate_with(&cfg, sc, seed, run, EPOCHS).unwrap()
    }

    /// Whether a row (U-B: `link` = station; U-U: peer) is targeted by one of
    /// `faults` at `epoch` (`None`: not), and whether every such fault is flaky.
    fn targeted(faults: &[Fault], ub: bool, epoch: u32, uav: usize, link: usize) -> Option<bool> {
        faults
            .iter()
            .filter(|f| {
                let hit = if ub {
                    f.target.hits_ub(uav, link)
                } else {
                    f.target.hits_uu(uav, link)
                };
                hit && f.window_at(epoch).is_some()
            })
            .map(|f| matches!(f.kind, FaultKind::Flaky(_)))
            .reduce(|a, b| a && b)
    }

    /// The rows of `faulted` that differ from `clean` (same row set, same
    /// order): each must be targeted, and every targeted non-flaky row must
    /// differ.
    fn faulty_rows<R: PartialEq + Copy + std::fmt::Debug>(
        faulted: &[R],
        clean: &[R],
        key: impl Fn(&R) -> (u32, usize, usize),
        is_targeted: impl Fn(u32, usize, usize) -> Option<bool>,
    ) -> Vec<R> {
        assert_eq!(faulted.len(), clean.len());
        let mut out = Vec::new();
        for (a, b) in faulted.iter().zip(clean) {
            let (k, i, j) = key(a);
            assert_eq!(key(a), key(b), "same row set");
            match is_targeted(k, i, j) {
                None => assert_eq!(a, b, "untargeted row changed"),
                Some(flaky) if a == b => assert!(flaky, "{a:?} not faulted"),
                Some(_) => out.push(*a),
            }
        }
        out
    }

    /// Spec §11's twins, for every fault family and two runs: the fault-free
    /// twin differs from the faulted data only on the targeted rows inside
    /// the fault windows (every non-flaky targeted row differs; flaky ones in
    /// their bad blocks), with the same row set; the clairvoyant twin is the
    /// faulted data minus exactly the differing rows.
    #[test]
    fn twins_differ_only_on_the_faulty_rows() {
        for sc in Scenario::FAULT_FAMILIES {
            for run in [0, 7] {
                let f = twin(sc, Twin::Faulted, 11, run);
                let n = twin(sc, Twin::NoFaults, 11, run);
                let d = twin(sc, Twin::DropFaulty, 11, run);
                for ds in [&f, &n, &d] {
                    check_invariants(ds);
                }
                let faults = sc.faults(FaultModel::default());
                assert!(!faults.is_empty());
                assert_eq!((&f.init, &f.truth), (&n.init, &n.truth));
                assert_eq!((&f.init, &f.truth), (&d.init, &d.truth));
                assert_eq!(f.meta.periods, n.meta.periods);
                assert_eq!(f.meta.periods, d.meta.periods);
                for (ds, status) in [
                    (&f, FaultStatus::Injected),
                    (&n, FaultStatus::Absent),
                    (&d, FaultStatus::Dropped),
                ] {
                    assert_eq!(ds.meta.format_version, 2);
                    let want: Vec<Fault> = faults
                        .iter()
                        .map(|x| Fault {
                            status,
                            ..x.clone()
                        })
                        .collect();
                    assert_eq!(ds.meta.faults, want);
                }
                let faulty_ub = faulty_rows(
                    &f.ub,
                    &n.ub,
                    |r| (r.epoch, r.uav, r.station),
                    |k, i, j| targeted(&faults, true, k, i, j),
                );
                let drop: HashSet<(u32, usize, usize)> = faulty_ub
                    .iter()
                    .map(|r| (r.epoch, r.uav, r.station))
                    .collect();
                let kept: Vec<UbRow> =
                    f.ub.iter()
                        .filter(|r| !drop.contains(&(r.epoch, r.uav, r.station)))
                        .copied()
                        .collect();
                assert_eq!(d.ub, kept, "{sc} run {run}: clairvoyant U-B rows");
                let faulty_uu = faulty_rows(
                    &f.uu,
                    &n.uu,
                    |r| (r.epoch, r.uav, r.peer),
                    |k, i, j| targeted(&faults, false, k, i, j),
                );
                let drop: HashSet<(u32, usize, usize)> =
                    faulty_uu.iter().map(|r| (r.epoch, r.uav, r.peer)).collect();
                let kept: Vec<UuRow> =
                    f.uu.iter()
                        .filter(|r| !drop.contains(&(r.epoch, r.uav, r.peer)))
                        .copied()
                        .collect();
                assert_eq!(d.uu, kept, "{sc} run {run}: clairvoyant U-U rows");
                // The faulty row counts of each family (flaky: its bad blocks).
                let (ub_want, uu_want) = match sc {
                    Scenario::Exp1Faults => (1000, Some(2000)),
                    Scenario::FaultsRef => (500, Some(0)),
                    Scenario::FaultsMulti => (1000, Some(1000)),
                    _ => (800, None),
                };
                assert_eq!(faulty_ub.len(), ub_want, "{sc} run {run}");
                match uu_want {
                    Some(w) => assert_eq!(faulty_uu.len(), w, "{sc} run {run}"),
                    // 160 blocks of 5 epochs, p = 0.1, 2 copies: 2 * 5 * Bin(160, 0.1)
                    // rows, 160 +- 114 (3 sigma).
                    None => assert!(
                        (50..=280).contains(&faulty_uu.len()),
                        "{sc} run {run}: {}",
                        faulty_uu.len()
                    ),
                }
            }
        }
        // The twins of a scenario without faults are the scenario itself.
        let e = twin(Scenario::Exp3, Twin::Faulted, 2, 1);
        assert_eq!(twin(Scenario::Exp3, Twin::NoFaults, 2, 1), e);
        assert_eq!(twin(Scenario::Exp3, Twin::DropFaulty, 2, 1), e);
    }

    type Errors<R> = Vec<(R, f64)>;

    /// Faulted minus fault-free range (the injected fault error, to
    /// rounding) of the rows where they differ.
    fn fault_errors(sc: Scenario, seed: u64, run: u32) -> (Errors<UbRow>, Errors<UuRow>) {
        let f = twin(sc, Twin::Faulted, seed, run);
        let n = twin(sc, Twin::NoFaults, seed, run);
        let ub =
            f.ub.iter()
                .zip(&n.ub)
                .filter(|(a, b)| a != b)
                .map(|(a, b)| (*a, a.range_m - b.range_m))
                .collect();
        let uu =
            f.uu.iter()
                .zip(&n.uu)
                .filter(|(a, b)| a != b)
                .map(|(a, b)| (*a, a.range_m - b.range_m))
                .collect();
        (ub, uu)
    }

    #[test]
    fn fault_magnitudes_match_their_kinds() {
        let (mut ref_late, mut uu_late, mut nlos) = (Vec::new(), Vec::new(), Vec::new());
        let mut flaky_epochs = 0usize;
        let runs = 4;
        for run in 0..runs {
            // faults-ref: the paper's composite fault on UAV3-BS0 only.
            let (ub, uu) = fault_errors(Scenario::FaultsRef, 3, run);
            assert!(uu.is_empty());
            assert!(ub.iter().all(|(r, _)| (r.uav, r.station) == (2, 0)));
            ref_late.extend(ub.iter().filter(|(r, _)| r.epoch >= 2250).map(|x| x.1));
            // faults-multi: exact steps on UAV1-BS1/BS2; composite on UAV2's U-U rows.
            let (ub, uu) = fault_errors(Scenario::FaultsMulti, 3, run);
            assert_eq!(ub.len(), 1000);
            for (r, e) in &ub {
                assert!((1000..1500).contains(&r.epoch) && r.uav == 0);
                let step = if r.station == 1 { 12.0 } else { 18.0 };
                assert!((e - step).abs() < 1e-8, "{r:?} {e}");
            }
            assert!(
                uu.iter()
                    .all(|(r, _)| r.uav == 1 && (2500..3000).contains(&r.epoch))
            );
            uu_late.extend(uu.iter().filter(|(r, _)| r.epoch >= 2750).map(|x| x.1));
            // faults-nlos.
            let (ub, uu) = fault_errors(Scenario::FaultsNlos, 3, run);
            assert_eq!(ub.len(), 800);
            assert!(ub.iter().all(|(r, _)| (r.uav, r.station) == (1, 5)));
            nlos.push(ub.iter().map(|x| x.1).collect::<Vec<f64>>());
            let mut bad: HashMap<(u32, usize), f64> = HashMap::new();
            for (r, e) in &uu {
                assert!((e - 25.0).abs() < 1e-8, "{r:?} {e}");
                assert!((2400..3200).contains(&r.epoch));
                assert!([(0, 2), (2, 0)].contains(&(r.uav, r.peer)), "{r:?}");
                bad.insert((r.epoch, r.uav), *e);
            }
            for &(k, i) in bad.keys() {
                // Both copies together, in whole blocks of 5 from the window start.
                assert!(bad.contains_key(&(k, 2 - i)), "copy of {k} {i}");
                let start = 2400 + (k - 2400) / 5 * 5;
                assert!((start..start + 5).all(|e| bad.contains_key(&(e, i))));
            }
            flaky_epochs += bad.len() / 2;
        }
        // Composite, second half of the window: mean 2 + 0.05 * 20 = 3 m, std
        // sqrt(8^2 + 0.0475 * 20^2) = 9.1 m; 1000 samples: std of the mean 0.29 m.
        let (m, s) = mean_std(&ref_late);
        assert!(
            (m - 3.0).abs() < 1.0 && (s - 9.1).abs() < 0.8,
            "ref {m} {s}"
        );
        assert!(
            ref_late.iter().filter(|e| **e > 25.0).count() > 5,
            "outliers"
        );
        let (m, s) = mean_std(&uu_late);
        assert!((m - 3.0).abs() < 1.0 && (s - 9.1).abs() < 0.8, "uu {m} {s}");
        // NLOS: the bias within [4, 12] m, slowly varying and varying; spikes
        // +25 m on top at 3 % (3200 epochs: std of the rate 0.003).
        let mut spikes = 0usize;
        for e in &nlos {
            let bias: Vec<f64> = e.iter().copied().filter(|x| *x < 20.0).collect();
            spikes += e.len() - bias.len();
            assert!(bias.iter().all(|b| (4.0 - 1e-8..=12.0 + 1e-8).contains(b)));
            let lo = bias.iter().copied().fold(f64::MAX, f64::min);
            let hi = bias.iter().copied().fold(f64::MIN, f64::max);
            assert!(hi - lo > 1.0, "the bias changes: {lo} {hi}");
            for x in e.iter().filter(|x| **x >= 20.0) {
                assert!((29.0 - 1e-8..=37.0 + 1e-8).contains(x), "spike {x}");
            }
            // Consecutive epochs without spikes: at most 0.046 m apart.
            for w in e.windows(2) {
                if w[0] < 20.0 && w[1] < 20.0 {
                    assert!((w[1] - w[0]).abs() < 0.047, "{w:?}");
                }
            }
        }
        let rate = spikes as f64 / (800.0 * f64::from(runs));
        assert!((rate - 0.03).abs() < 0.012, "spike rate {rate}");
        // Flaky: 10 % of the epochs in 640 blocks: std of the rate 0.012.
        let rate = flaky_epochs as f64 / (800.0 * f64::from(runs));
        assert!((rate - 0.1).abs() < 0.04, "flaky rate {rate}");
    }

    #[test]
    fn fault_family_periods_and_names() {
        assert_eq!(
            Scenario::FAULT_FAMILIES.map(Scenario::name),
            ["exp1-faults", "faults-ref", "faults-multi", "faults-nlos"]
        );
        assert_eq!(Scenario::ALL[4..], Scenario::FAULT_FAMILIES);
        for s in Scenario::ALL {
            assert_eq!(s.is_fault_family(), !s.fault_windows().is_empty());
            assert_eq!(
                s.is_fault_family(),
                !s.faults(FaultModel::default()).is_empty()
            );
        }
        assert_eq!(Scenario::FaultsRef.fault_periods(), ["f-ref"]);
        assert_eq!(Scenario::FaultsMulti.fault_periods(), ["f-2st", "f-uu"]);
        assert_eq!(Scenario::FaultsNlos.fault_periods(), ["f-nlos", "f-link"]);
        assert_eq!(
            Scenario::Exp1Faults.fault_periods(),
            ["uu-fault", "ub-fault", "concurrent"]
        );
        for s in Scenario::FAULT_FAMILIES {
            let ws = s.fault_windows();
            // >= 500 epochs, after epoch 600, inside 4000, in order, not overlapping.
            for (i, (_, w)) in ws.iter().enumerate() {
                assert!(
                    w[1] - w[0] >= 500 && w[0] >= 600 && w[1] <= 4000,
                    "{s} {w:?}"
                );
                if i > 0 {
                    assert!(ws[i - 1].1[1] <= w[0], "{s}");
                }
            }
            // Every fault lies inside a named window.
            for f in s.faults(FaultModel::default()) {
                for w in &f.epochs {
                    assert!(ws.iter().any(|(_, n)| n[0] <= w[0] && w[1] <= n[1]), "{s}");
                }
            }
            let p = periods(s, EPOCHS);
            let names: Vec<&str> = p.iter().map(|x| x.name.as_str()).collect();
            let mut want = vec!["normal"];
            want.extend(s.fault_periods());
            want.push("post-convergence");
            assert_eq!(names, want, "{s}");
            assert!(p.iter().all(|x| x.uav.is_none()));
            // normal is the complement of the fault windows.
            for k in 0..EPOCHS {
                let in_fault = ws.iter().any(|(_, w)| in_window(k, *w));
                let in_normal = p[0].epochs.iter().any(|w| in_window(k, *w));
                assert_eq!(in_normal, !in_fault, "{s} {k}");
            }
        }
        let p = periods(Scenario::FaultsNlos, EPOCHS);
        assert_eq!(p[0].epochs, vec![[0, 1000], [1800, 2400], [3200, 4000]]);
        // The Monte Carlo's list of fault period names is the families'.
        let names: Vec<&str> = Scenario::FAULT_FAMILIES
            .iter()
            .flat_map(|s| s.fault_periods())
            .collect();
        assert_eq!(names, crate::montecarlo::FAULT_PERIODS);
        // The reference station of faults-ref is the dataset's reference.
        let ds = simulate(Scenario::FaultsRef, 1, 0, 10).unwrap();
        assert_eq!(ds.site.reference, REF_FAULT_STATION);
    }
}
