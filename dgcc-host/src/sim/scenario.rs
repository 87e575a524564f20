//! The simulated scenarios (spec §9, paper Table 2, and the fault families
//! of spec §11), their twins and parameters, and the dataset of one Monte
//! Carlo run of a scenario.
//!
//! * Exp. 1: six stations, no loss, no mask; Exp. 2 uses the site BS0-BS3;
//!   Exp. 3 loses every row independently with `loss_prob` (0.2); Exp. 4
//!   drops U-B rows whose UAV is below `mask_deg` (10 deg) over the
//!   station's horizon ([`super::rows`] makes the rows).
//! * The fault families ([`Scenario::FAULT_FAMILIES`]), each on the Exp. 1
//!   setup: exp1-faults (the faults of spec §9), faults-ref, faults-multi and
//!   faults-nlos ([`Scenario::faults`], in [`super::families`], says what
//!   each injects). Their faults are data ([`Fault`]): the dataset declares
//!   them in `[[fault]]`, and a [`Twin`] of the scenario keeps the
//!   declaration with its status.
//! * lowalt ([`Scenario::Lowalt`], not one of the paper's): Exp. 1 flown
//!   [`LOWALT_DROP_M`] lower, a few hundred metres above the near-coplanar
//!   stations, where ranges alone hardly see the vertical (a study of
//!   height aids, `alt.csv`).
//! * [`super::periods`](mod@super::periods) gives the evaluation periods
//!   the dataset names.

use std::fmt;
use std::str::FromStr;

use crate::dataset::{
    CompositeFault, Dataset, Fault, FaultStatus, Kinematic, Meta, Site, TruthRow,
};

use super::SimError;
use super::baro::{BaroModel, alt_rows};
use super::fleet::UuLinks;
use super::periods::periods;
use super::rows::{initial_estimate, truth_layout, ub_rows, uu_rows};
use super::site::{paper_site, subset};
use super::trajectory::{self, RATE_HZ, Route, RoutePlan};

/// The paper's composite fault model (spec §9); see [`CompositeFault`].
pub type FaultModel = CompositeFault;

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
    /// Exp. 1 at low altitude: the same site, noise and route (horizontally
    /// bit for bit), flown [`LOWALT_DROP_M`] lower ([`Scenario::fly`]), so
    /// the UAVs are 369-448 m above the stations (paper route; the
    /// stations' heights lie within 11 m of 50 m) at 10-54 km: every station is seen
    /// a few degrees above the horizon and the vertical is nearly
    /// unobservable from ranges alone.
    Lowalt,
}

/// How much lower lowalt flies than the route it is given, metres: the
/// paper route's 4530-4587 m become 430-487 m above the site datum, 369-448
/// m above its stations (39-61 m; measured in `sim/aids_tests.rs`). The
/// east route's 4420-4590 m (its entry heights +- amplitudes) become
/// 320-490 m, 259-451 m above the stations.
pub const LOWALT_DROP_M: f64 = 4100.0;

impl Scenario {
    /// The paper's scenarios, then the fault families: the scenarios of the
    /// evaluation protocol (`dgcc reproduce`, its `visibility.md`).
    /// [`Scenario::REGISTERED`] adds the studies beyond it.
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

    /// Every scenario `dgcc simulate --scenario` and [`Scenario::from_name`]
    /// know: [`Scenario::ALL`], then lowalt.
    pub const REGISTERED: [Scenario; 9] = [
        Scenario::Exp1,
        Scenario::Exp2,
        Scenario::Exp3,
        Scenario::Exp4,
        Scenario::Exp1Faults,
        Scenario::FaultsRef,
        Scenario::FaultsMulti,
        Scenario::FaultsNlos,
        Scenario::Lowalt,
    ];

    /// The scenarios with faults (spec §11), each with its twins.
    pub const FAULT_FAMILIES: [Scenario; 4] = [
        Scenario::Exp1Faults,
        Scenario::FaultsRef,
        Scenario::FaultsMulti,
        Scenario::FaultsNlos,
    ];

    /// The dataset name: `exp1`, `exp2`, `exp3`, `exp4`, `exp1-faults`,
    /// `faults-ref`, `faults-multi`, `faults-nlos` or `lowalt` (stable).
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
            Scenario::Lowalt => "lowalt",
        }
    }

    /// The scenario called `name` (exactly as [`Scenario::name`] spells it).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Self::REGISTERED
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| SimError::UnknownScenario(name.to_owned()))
    }

    /// The scenario's site: all six stations (lowalt too), or BS0-BS3 for
    /// Exp. 2.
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

    /// The truth the scenario flies, from the truth of its route (laid out
    /// as [`trajectory::generate`] makes it): the route's own, or for
    /// lowalt the route [`LOWALT_DROP_M`] lower (positions' `u` only; the
    /// velocities and the horizontal track are the route's, bit for bit).
    pub fn fly(self, mut truth: Vec<TruthRow>) -> Vec<TruthRow> {
        if self == Scenario::Lowalt {
            for r in &mut truth {
                r.state.pos[2] -= LOWALT_DROP_M;
            }
        }
        truth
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
    /// Barometric height rows (`alt.csv`) for every UAV at every epoch
    /// ([`super::baro`]); `None` (the default): no `alt.csv`.
    pub baro: Option<BaroModel>,
    /// Time-tag jitter of the ranges, milliseconds (0, the default: off;
    /// at most one epoch period, `1000 / RATE_HZ` = 100): each U-B and U-U
    /// row is measured at its own time `t_meas = t_s + U(-J, +J)` ms (its own
    /// draw, [`Stream::UbJitter`](super::rng::Stream::UbJitter) /
    /// [`Stream::UuJitter`](super::rng::Stream::UuJitter)), its range taken
    /// between the true positions at `t_meas` ([`super::track`]), and the
    /// dataset carries `t_meas_s` (format version 3).
    pub jitter_ms: f64,
    /// The U-U link rule ([`UuLinks`]: range limit and K nearest, on the
    /// true positions at the epoch); `None` (the default): every ordered
    /// pair, as the paper's scenarios. The swarms of [`super::fleet`] use it.
    pub uu_links: Option<UuLinks>,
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
            baro: None,
            jitter_ms: 0.0,
            uu_links: None,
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
        let max_jitter_ms = 1000.0 / RATE_HZ;
        if !(0.0..=max_jitter_ms).contains(&self.jitter_ms) {
            return Err(SimError::BadParameter(format!(
                "jitter_ms outside [0, {max_jitter_ms}] (at most one epoch period)"
            )));
        }
        if let Some(b) = &self.baro {
            b.check()?;
        }
        if let Some(l) = &self.uu_links {
            l.check()?;
        }
        self.fault.check()
    }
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
/// makes it, at [`RATE_HZ`]): the truth of the route, which the scenario
/// flies as [`Scenario::fly`] says (lowalt lower); lets a Monte Carlo
/// driver generate the trajectory once and share it between runs. The
/// dataset declares the scenario's faults (`[[fault]]`) with the status of
/// `cfg.twin`: the same declaration in the three twins, so a twin says what
/// it is a twin of. Its format version is the lowest that holds it
/// ([`Dataset::lowest_format_version`]): 1, 2 with faults, 3 with time tags
/// (`cfg.jitter_ms` > 0). With `cfg.baro` it has `alt.csv`.
pub fn simulate_on_truth(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: Vec<TruthRow>,
    seed: u64,
    run: u32,
) -> Result<Dataset, SimError> {
    let (epochs, uavs) = truth_layout(&truth)?;
    let truth = scenario.fly(truth);
    let site = scenario.site();
    let ub = ub_rows(cfg, scenario, &truth, &site, seed, run)?;
    let uu = uu_rows(cfg, scenario, &truth, seed, run)?;
    let truth0: Vec<Kinematic> = truth[..uavs].iter().map(|r| r.state).collect();
    let init = initial_estimate(cfg, &truth0, seed, run);
    let alt = match &cfg.baro {
        Some(model) => Some(alt_rows(model, &truth, seed, run)?),
        None => None,
    };
    let status = cfg.twin.status();
    let faults: Vec<Fault> = scenario
        .faults(cfg.fault)
        .into_iter()
        .map(|f| Fault { status, ..f })
        .collect();
    let mut ds = Dataset {
        alt,
        meta: Meta {
            format_version: 1,
            name: scenario.name().into(),
            rate_hz: RATE_HZ,
            uavs,
            frame: FRAME.into(),
            replay: false,
            periods: periods(scenario, epochs),
            faults,
        },
        site,
        ub,
        uu,
        init: Some(init),
        truth: Some(truth),
    };
    ds.meta.format_version = ds.lowest_format_version();
    Ok(ds)
}

/// A swarm ([`super::fleet`]): `uavs` UAVs flying `pattern` for `epochs`
/// epochs, with the site, loss, mask and faults of `scenario` (Exp. 1: six
/// stations, no loss, no mask, no fault; a fault family's faults hit the
/// rows that exist: a U-U fault only the links the rule selects) and the
/// U-U link rule `cfg.uu_links` (`None`: every ordered pair). As
/// [`simulate_on_truth`] on the swarm's truth, named
/// `{scenario}-{pattern}-{uavs}` (e.g. `exp1-search-16`).
///
/// Errors: `uavs` outside `1..=MAX_SWARM_UAVS`, `epochs` outside
/// `1..=MAX_EPOCHS`, a parameter out of its domain.
pub fn simulate_swarm(
    cfg: &SimConfig,
    scenario: Scenario,
    pattern: super::fleet::Pattern,
    uavs: usize,
    seed: u64,
    run: u32,
    epochs: u32,
) -> Result<Dataset, SimError> {
    cfg.check()?;
    let truth = super::fleet::generate(pattern, uavs, epochs)?;
    let mut ds = simulate_on_truth(cfg, scenario, truth, seed, run)?;
    ds.meta.name = format!("{}-{}-{uavs}", scenario.name(), pattern.name());
    Ok(ds)
}
