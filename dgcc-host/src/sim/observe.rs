//! Range observations of the paper's scenarios (spec §9, paper Table 2),
//! fault injection, the initial estimate and the evaluation periods.
//!
//! * U-B: for every UAV and every station of the scenario's site, the true
//!   range plus N(0, `sigma_ub_m`^2) (2.0 m).
//! * U-U: for every ordered pair (i, j), i != j, UAV i's own row
//!   `uu(uav = i, peer = j)`: the true distance plus N(0, `sigma_uu_m`^2)
//!   (1.5 m), its own draw (spec §9 [choice]).
//! * Exp. 2 uses the site BS0-BS3; Exp. 3 loses every row independently with
//!   `loss_prob` (0.2); Exp. 4 drops U-B rows whose UAV is below
//!   `mask_deg` (10 deg) over the station's horizon; exp1-faults adds the
//!   faults of spec §9 ([`FaultPlan::paper`]).
//!
//! All draws come from [`super::rng`] with the Monte Carlo key `(seed, run)`:
//! the base noise of a row depends only on (seed, run, epoch, uav,
//! station|peer), never on the scenario, so run `k` of every scenario shares
//! it; loss, fault noise, fault outliers and the initial error have their own
//! streams.
//!
//! Every true range of the presets exceeds 1 km, so a simulated range is
//! positive; with absurd noise settings a range is clamped to 1 mm, keeping
//! the row set independent of the noise.

use std::fmt;
use std::str::FromStr;

use crate::dataset::{Dataset, Kinematic, Meta, Period, Site, TruthRow, UbRow, UuRow};

use super::SimError;
use super::rng::{Domain, Draws, MAX_ID, Stream};
use super::site::{distance, elevation, paper_site, subset};
use super::trajectory::{self, RATE_HZ, Route, RoutePlan};

/// The UAV (0-based; "UAV3" in the paper) whose observations the faults hit.
pub const FAULT_UAV: usize = 2;
/// The station (BS1) whose range to [`FAULT_UAV`] the U-B fault hits.
pub const FAULT_STATION: usize = 1;
/// U-U fault window, half-open epochs.
pub const UU_FAULT_WINDOW: [u32; 2] = [1000, 1500];
/// U-B fault window, half-open epochs.
pub const UB_FAULT_WINDOW: [u32; 2] = [2000, 2500];
/// Concurrent (U-U and U-B) fault window, half-open epochs.
pub const CONCURRENT_WINDOW: [u32; 2] = [3000, 3500];
/// First epoch of the `post-convergence` period (30 s).
pub const POST_CONVERGENCE_EPOCH: u32 = 300;
/// Free-text frame of the simulated datasets.
pub const FRAME: &str = "local ENU, metres, origin at the site datum below BS0 (spec section 9)";

/// The simulated scenarios of spec §9.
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
}

impl Scenario {
    /// Every scenario, in the paper's order.
    pub const ALL: [Scenario; 5] = [
        Scenario::Exp1,
        Scenario::Exp2,
        Scenario::Exp3,
        Scenario::Exp4,
        Scenario::Exp1Faults,
    ];

    /// The dataset name: `exp1`, `exp2`, `exp3`, `exp4` or `exp1-faults`.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Exp1 => "exp1",
            Scenario::Exp2 => "exp2",
            Scenario::Exp3 => "exp3",
            Scenario::Exp4 => "exp4",
            Scenario::Exp1Faults => "exp1-faults",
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

    /// The injected faults (none except for exp1-faults).
    pub fn faults(self, model: FaultModel) -> FaultPlan {
        match self {
            Scenario::Exp1Faults => FaultPlan::paper(model),
            _ => FaultPlan::default(),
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

/// The fault added to an affected raw range (spec §9): with `w` the epoch
/// offset inside a window of length `W`, a bias
/// `bias_max_m * min(1, w / (W/2))` (the ramp restarts in each window), plus
/// N(0, `sigma_m`^2), plus `outlier_m` with probability `outlier_prob`; noise
/// and outlier are drawn independently per range and epoch. The fault adds to
/// the range's ordinary noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultModel {
    /// Final bias of the ramp, metres (2).
    pub bias_max_m: f64,
    /// Standard deviation of the extra Gaussian noise, metres (8).
    pub sigma_m: f64,
    /// Probability of an outlier per range and epoch (0.05).
    pub outlier_prob: f64,
    /// Outlier size, metres, added (+20).
    pub outlier_m: f64,
}

impl Default for FaultModel {
    fn default() -> Self {
        Self {
            bias_max_m: 2.0,
            sigma_m: 8.0,
            outlier_prob: 0.05,
            outlier_m: 20.0,
        }
    }
}

impl FaultModel {
    /// The ramp bias at `epoch` inside `window` (0 outside it), metres.
    pub fn bias(&self, epoch: u32, window: [u32; 2]) -> f64 {
        if !in_window(epoch, window) {
            return 0.0;
        }
        let w = f64::from(epoch - window[0]);
        let half = f64::from(window[1] - window[0]) / 2.0;
        self.bias_max_m * (w / half).min(1.0)
    }

    /// The expected fault error at `epoch` inside `window`:
    /// bias + `outlier_prob * outlier_m`.
    pub fn mean_error(&self, epoch: u32, window: [u32; 2]) -> f64 {
        if in_window(epoch, window) {
            self.bias(epoch, window) + self.outlier_prob * self.outlier_m
        } else {
            0.0
        }
    }

    fn check(&self) -> Result<(), SimError> {
        let ok = self.bias_max_m.is_finite()
            && self.sigma_m.is_finite()
            && self.sigma_m >= 0.0
            && (0.0..=1.0).contains(&self.outlier_prob)
            && self.outlier_m.is_finite();
        if ok {
            Ok(())
        } else {
            Err(SimError::BadParameter("fault model".into()))
        }
    }
}

fn in_window(epoch: u32, window: [u32; 2]) -> bool {
    epoch >= window[0] && epoch < window[1]
}

/// A fault on UAV `uav`'s own U-U rows (to every peer) in a window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UuFault {
    pub uav: usize,
    /// Half-open epoch window `[start, end)`.
    pub window: [u32; 2],
    pub model: FaultModel,
}

/// A fault on the range from UAV `uav` to station `station` in a window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UbFault {
    pub uav: usize,
    pub station: usize,
    /// Half-open epoch window `[start, end)`.
    pub window: [u32; 2],
    pub model: FaultModel,
}

/// The faults of a dataset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    pub uu: Vec<UuFault>,
    pub ub: Vec<UbFault>,
}

impl FaultPlan {
    /// The faults of spec §9 with `model`: UAV3's U-U rows in [1000, 1500),
    /// the UAV3-BS1 range in [2000, 2500), both in [3000, 3500).
    pub fn paper(model: FaultModel) -> Self {
        let uu = |window| UuFault {
            uav: FAULT_UAV,
            window,
            model,
        };
        let ub = |window| UbFault {
            uav: FAULT_UAV,
            station: FAULT_STATION,
            window,
            model,
        };
        Self {
            uu: vec![uu(UU_FAULT_WINDOW), uu(CONCURRENT_WINDOW)],
            ub: vec![ub(UB_FAULT_WINDOW), ub(CONCURRENT_WINDOW)],
        }
    }
}

/// Which version of a fault scenario to simulate (spec §11): the same
/// trajectories and noise draws in all three (common random numbers).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Twin {
    /// The scenario with its faults.
    #[default]
    Faulted,
    /// The fault-free twin: no fault is added to any row.
    NoFaults,
    /// Clairvoyant exclusion: the faulted data with exactly the rows that a
    /// fault hits removed inside their windows (every other row as faulted).
    DropFaulty,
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
    /// The fault model of exp1-faults.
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
/// [`trajectory::generate`], sorted by (epoch, uav, station).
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
        Twin::NoFaults => FaultPlan::default(),
        Twin::Faulted | Twin::DropFaulty => scenario.faults(cfg.fault),
    };
    let drop = cfg.twin == Twin::DropFaulty;
    let mut noise = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbNoise);
    let mut loss = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbLoss);
    let mut fault_noise = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbFaultNoise);
    let mut fault_outlier = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbFaultOutlier);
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
            let hit = |f: &&UbFault| f.uav == i && f.station == b && in_window(k, f.window);
            if drop && faults.ub.iter().any(|f| hit(&f)) {
                continue;
            }
            let mut range =
                distance(&r.state.pos, &st.enu) + cfg.sigma_ub_m * noise.normal(k, i, b);
            for f in &faults.ub {
                if f.uav == i && f.station == b && in_window(k, f.window) {
                    range += fault_error(
                        &f.model,
                        f.window,
                        k,
                        i,
                        b,
                        &mut fault_noise,
                        &mut fault_outlier,
                    );
                }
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

/// The fault error of one range: ramp bias + N(0, sigma^2) + outlier.
pub(crate) fn fault_error(
    model: &FaultModel,
    window: [u32; 2],
    epoch: u32,
    uav: usize,
    link: usize,
    noise: &mut Draws,
    outlier: &mut Draws,
) -> f64 {
    let mut e = model.bias(epoch, window) + model.sigma_m * noise.normal(epoch, uav, link);
    if outlier.uniform(epoch, uav, link) < model.outlier_prob {
        e += model.outlier_m;
    }
    e
}

/// The U-U noise and fault generator shared by [`uu_rows`] and the replay's
/// redraw: one row of UAV `uav` to `peer` at `epoch` over true distance `d`.
#[derive(Debug)]
pub(crate) struct UuNoise {
    sigma: f64,
    noise: Draws,
    fault_noise: Draws,
    fault_outlier: Draws,
}

impl UuNoise {
    pub(crate) fn new(sigma: f64, seed: u64, run: u32) -> Self {
        Self {
            sigma,
            noise: Draws::new(Domain::MonteCarlo, seed, run, Stream::UuNoise),
            fault_noise: Draws::new(Domain::MonteCarlo, seed, run, Stream::UuFaultNoise),
            fault_outlier: Draws::new(Domain::MonteCarlo, seed, run, Stream::UuFaultOutlier),
        }
    }

    /// Precondition: `uav`, `peer` < [`MAX_ID`].
    pub(crate) fn range(
        &mut self,
        d: f64,
        epoch: u32,
        uav: usize,
        peer: usize,
        faults: &[UuFault],
    ) -> f64 {
        let mut range = d + self.sigma * self.noise.normal(epoch, uav, peer);
        for f in faults {
            if f.uav == uav && in_window(epoch, f.window) {
                range += fault_error(
                    &f.model,
                    f.window,
                    epoch,
                    uav,
                    peer,
                    &mut self.fault_noise,
                    &mut self.fault_outlier,
                );
            }
        }
        range.max(1e-3)
    }
}

/// The U-U rows of `scenario` for truth laid out by [`trajectory::generate`]:
/// every ordered pair, sorted by (epoch, uav, peer).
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
        Twin::NoFaults => FaultPlan::default(),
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
                if drop
                    && faults
                        .uu
                        .iter()
                        .any(|f| f.uav == i && in_window(k, f.window))
                {
                    continue;
                }
                let d = distance(&a.state.pos, &b.state.pos);
                rows.push(UuRow {
                    epoch: k,
                    t_s: a.t_s,
                    uav: i,
                    peer: j,
                    range_m: uu_gen.range(d, k, i, j, &faults.uu),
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
/// `[0, epochs)` (a period with no epoch left is omitted):
///
/// * every scenario: `post-convergence`, epochs >= 300, all UAVs;
/// * exp1-faults, for uav 2: `uu-fault` [1000, 1500), `ub-fault`
///   [2000, 2500), `concurrent` [3000, 3500), and `normal`, every epoch
///   outside the three windows. `normal` is written too (a choice): the
///   dataset then names every period of spec §9's Table 5 except `all`, an
///   evaluator needs no knowledge of which names are fault windows, and a
///   reader sees the complement explicitly. `all` (every epoch) is left to
///   the evaluator, as for any dataset.
pub fn periods(scenario: Scenario, epochs: u32) -> Vec<Period> {
    let mut out = Vec::new();
    if scenario == Scenario::Exp1Faults {
        let windows = [
            ("uu-fault", UU_FAULT_WINDOW),
            ("ub-fault", UB_FAULT_WINDOW),
            ("concurrent", CONCURRENT_WINDOW),
        ];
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
                uav: Some(FAULT_UAV),
                epochs: normal,
            });
        }
        for (name, w) in windows {
            if let Some(c) = clip(w, epochs) {
                out.push(Period {
                    name: name.into(),
                    uav: Some(FAULT_UAV),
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
/// trajectory once and share it between runs.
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
    Ok(Dataset {
        meta: Meta {
            format_version: 1,
            name: scenario.name().into(),
            rate_hz: RATE_HZ,
            uavs,
            frame: FRAME.into(),
            periods: periods(scenario, epochs),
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
    use crate::sim::site::STATIONS_ENU;
    use std::collections::HashMap;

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
            assert_eq!(get(n).uav, Some(2));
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
        for s in [Scenario::Exp1Faults, Scenario::Exp2] {
            let ds = simulate(s, 3, 2, 400).unwrap();
            let sub = dir.join(s.name());
            crate::dataset::write_dataset(&ds, &sub).unwrap();
            let back = crate::dataset::read_dataset(&sub).unwrap();
            assert_eq!(back, ds);
        }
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
}
