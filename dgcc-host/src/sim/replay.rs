//! The semi-physical replay (spec §9, paper §3.4): a generator of a
//! replay-style dataset, and the Monte Carlo redraw of its U-U rows.
//!
//! # The replay-style dataset ([`replay_dataset`])
//!
//! Stands in for a recording (the authors' flight data are not public):
//!
//! * trajectories: [`RoutePlan::replay`], the paper route with its entry
//!   17.7 km further out, 42.6-44.2 km north-west of BS0 (a 253 s inbound
//!   towards the hull's corner at BS2), and a fixed-seed wobble; from about
//!   270 s on its search pattern lies over the network as the paper
//!   route's (inside the hull of BS0-BS3, BS0-BS3 above 10 deg);
//! * U-B ranges (the "recorded" part, fixed seed, the same in every Monte
//!   Carlo run): a station is receivable only within `r_max_m` (44 km) slant
//!   range, with intermittent dropouts in the outer `edge_band_m` (8 km) of
//!   coverage: a two-state (received / faded) process per UAV-station link
//!   that each epoch, with probability `switch_prob`, redraws its state as
//!   "received" with probability `(r_max - r) / edge_band` (clipped to
//!   [0, 1]); so in the first 200 s, when the formation is far north-west,
//!   few stations are visible and the visible set switches: BS2 steadily,
//!   BS0 and BS1 coming and going until about 90 s, BS3 until about 150 s,
//!   BS4 and BS5 never (mostly 1-3 stations in the first 100 s; 2-4 in
//!   86 % of the UAV-epochs); BS0-BS3 are steady from 160 s, BS4 joins from
//!   220 s (steadily from 330 s), BS5 stays beyond 44 km;
//!   ranges are the true range + N(0, 2 m^2), plus the natural anomaly: on
//!   UAV1 (uav 0) in [1200, 1300) a multipath-like bias of 24-35 m
//!   (`base + amp * sin^2(pi w / W + phase)`, a phase per station) on its
//!   ranges to the anomaly stations (BS1 and BS2, non-reference stations
//!   that see it steadily then);
//! * U-U rows: every ordered pair at every epoch, simulated as in
//!   [`super::rows`] with the U-U fault on UAV3 (uav 2) in [2500, 3000);
//!   they are exactly `redraw_uu(ds, truth, recording_seed, 0, &[fault])`;
//! * periods `first-200s` (all UAVs, [0, 2000)), `ub-anomaly` (uav 0,
//!   [1200, 1300)), `uu-fault` (uav 2, [2500, 3000));
//! * declared faults (`[[fault]]`, format version 2): the anomaly, one
//!   `recorded` U-B fault per anomaly station (it is part of the recording:
//!   no redraw makes or removes it), and the U-U fault, `composite` with the
//!   spec's model on UAV3's own U-U rows (the one the Monte Carlo redraws);
//! * `init` (default; `with_init`): truth at epoch 0 + N(0, 10^2 m^2) per
//!   position axis, N(0, 5^2 (m/s)^2) per velocity axis, one fixed draw of
//!   the recording seed, so every Monte Carlo run starts alike (S-EKF is the
//!   same in every run, spec §9). Without it the harness would use the
//!   least-squares start of spec §9, which needs fixes from >= 4 stations:
//!   4 are received steadily only from about 160 s on, and seen from
//!   25-40 km outside the network their single-epoch geometry is poor, so
//!   that start would come late in the first 200 s, leaving the
//!   `first-200s` period almost unfiltered.
//!
//! # The Monte Carlo redraw ([`redraw_uu`], [`redraw_all`])
//!
//! Run `k` regenerates every U-U row of a dataset from the truth with the U-U
//! noise and exactly the U-U faults the dataset declares as `injected`
//! ([`uu_faults`]), keyed by `(seed, k)` with the same stream layout as the
//! simulated scenarios; the rows kept are exactly the dataset's (epoch, uav,
//! peer) set (with their time tags), the U-B rows are left as recorded. With
//! the dataset's own seed and run it reproduces a simulated dataset's U-U
//! rows bit for bit.

use std::collections::HashMap;

use crate::dataset::{
    Dataset, FAULTS_FORMAT_VERSION, Fault, FaultKind, FaultStatus, FaultTarget, Kinematic, Meta,
    Period, PeriodName, TruthRow, UbRow, UuRow,
};

use super::SimError;
use super::periods::clip;
use super::rng::{Domain, Draws, MAX_ID, Stream};
use super::rows::UuNoise;
use super::site::{distance, paper_site};
use super::track::Track;
use super::trajectory::{self, RATE_HZ, RoutePlan, UAVS};
use super::{FaultModel, SimConfig, initial_estimate};

/// Name of the replay-style dataset.
pub const REPLAY_NAME: &str = "replay";
/// The replay's U-U fault window on uav 2, half-open epochs.
pub const REPLAY_UU_FAULT_WINDOW: [u32; 2] = [2500, 3000];
/// The replay's natural U-B anomaly window on uav 0, half-open epochs.
pub const REPLAY_ANOMALY_WINDOW: [u32; 2] = [1200, 1300];
/// End of the `first-200s` period (epochs).
pub const FIRST_200S_END: u32 = 2000;

/// The range-limited coverage model of the recorded U-B ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coverage {
    /// Maximum slant range at which a station is received, metres (44 km).
    pub r_max_m: f64,
    /// Width of the unstable band inside `r_max_m`, metres (8 km).
    pub edge_band_m: f64,
    /// Per-epoch probability that a link redraws its received/faded state (0.05).
    pub switch_prob: f64,
}

impl Default for Coverage {
    fn default() -> Self {
        Self {
            r_max_m: 44_000.0,
            edge_band_m: 8_000.0,
            switch_prob: 0.05,
        }
    }
}

impl Coverage {
    /// Probability that a link at slant range `r` (metres) is received.
    pub fn availability(&self, r: f64) -> f64 {
        ((self.r_max_m - r) / self.edge_band_m).clamp(0.0, 1.0)
    }
}

/// The natural U-B anomaly: a multipath-like bias on one UAV's ranges to
/// some stations in a window, `base_m + amp_m * sin^2(pi w / W + phase_s)`
/// metres with a random phase per station.
#[derive(Clone, Debug, PartialEq)]
pub struct Anomaly {
    pub uav: usize,
    /// Half-open epoch window.
    pub window: [u32; 2],
    /// Affected station ids.
    pub stations: Vec<usize>,
    pub base_m: f64,
    pub amp_m: f64,
}

impl Default for Anomaly {
    fn default() -> Self {
        Self {
            uav: 0,
            window: REPLAY_ANOMALY_WINDOW,
            stations: vec![1, 2],
            base_m: 24.0,
            amp_m: 11.0,
        }
    }
}

impl Anomaly {
    /// The anomaly as declared faults: one `recorded` U-B fault per station.
    pub fn faults(&self) -> Vec<Fault> {
        self.stations
            .iter()
            .map(|&station| Fault {
                target: FaultTarget::Ub {
                    uav: self.uav,
                    station,
                },
                epochs: vec![self.window],
                kind: FaultKind::Recorded,
                status: FaultStatus::Injected,
            })
            .collect()
    }
}

/// The U-U fault of the replay (spec §9): uav 2's own U-U rows (every
/// peer), [2500, 3000), the §9 composite model.
pub fn replay_uu_fault() -> Fault {
    Fault {
        target: FaultTarget::Uu { uav: 2, peer: None },
        epochs: vec![REPLAY_UU_FAULT_WINDOW],
        kind: FaultKind::Composite(FaultModel::default()),
        status: FaultStatus::Injected,
    }
}

/// Parameters of [`replay_dataset`]; `Default` is the design of the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayConfig {
    /// Epoch count (>= 4000 for the spec's windows; default 4200).
    pub epochs: u32,
    /// Seed of everything "recorded" (wobble, coverage, U-B noise, anomaly)
    /// and of the dataset's own U-U rows (as run 0).
    pub recording_seed: u64,
    /// U-B per-link noise std, metres (2.0).
    pub sigma_ub_m: f64,
    /// U-U per-link noise std, metres (1.5).
    pub sigma_uu_m: f64,
    pub coverage: Coverage,
    pub anomaly: Anomaly,
    /// The U-U fault of the simulated U-U rows (`None`: no fault); a fault
    /// on U-U rows with a generated kind (not `recorded`).
    pub uu_fault: Option<Fault>,
    /// Write `init`: truth at epoch 0 + N(0, 10^2 m^2) per position axis and
    /// N(0, 5^2 (m/s)^2) per velocity axis, drawn once from the recording
    /// seed (the same in every Monte Carlo run). Default true (module docs).
    pub with_init: bool,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            epochs: trajectory::DEFAULT_EPOCHS,
            recording_seed: 2026,
            sigma_ub_m: 2.0,
            sigma_uu_m: 1.5,
            coverage: Coverage::default(),
            anomaly: Anomaly::default(),
            uu_fault: Some(replay_uu_fault()),
            with_init: true,
        }
    }
}

impl ReplayConfig {
    fn check(&self) -> Result<(), SimError> {
        let c = &self.coverage;
        let a = &self.anomaly;
        let ok = self.sigma_ub_m.is_finite()
            && self.sigma_ub_m >= 0.0
            && self.sigma_uu_m.is_finite()
            && self.sigma_uu_m >= 0.0
            && c.r_max_m.is_finite()
            && c.r_max_m > 0.0
            && c.edge_band_m.is_finite()
            && c.edge_band_m > 0.0
            && (0.0..=1.0).contains(&c.switch_prob)
            && a.base_m.is_finite()
            && a.amp_m.is_finite()
            && a.stations.iter().all(|s| *s < MAX_ID)
            && a.window[0] < a.window[1]
            && self.uu_fault.as_ref().is_none_or(|f| {
                matches!(f.target, FaultTarget::Uu { .. })
                    && !f.epochs.is_empty()
                    && f.kind != FaultKind::Recorded
            });
        if ok {
            Ok(())
        } else {
            Err(SimError::BadParameter("replay configuration".into()))
        }
    }
}

/// The recorded-style U-B rows: coverage model, noise and anomaly (module docs).
/// `truth` is laid out as [`trajectory::generate`] makes it.
fn recorded_ub(cfg: &ReplayConfig, truth: &[TruthRow]) -> Vec<UbRow> {
    let site = paper_site();
    let seed = cfg.recording_seed;
    let mut coverage = Draws::new(Domain::Recording, seed, 0, Stream::Coverage);
    let mut noise = Draws::new(Domain::Recording, seed, 0, Stream::UbNoise);
    let mut anomaly = Draws::new(Domain::Recording, seed, 0, Stream::Anomaly);
    let a = &cfg.anomaly;
    let phases: Vec<f64> = a
        .stations
        .iter()
        .map(|&s| std::f64::consts::PI * anomaly.uniform(0, a.uav, s))
        .collect();
    // Received/faded state per (uav, station index).
    let mut state = vec![vec![false; site.stations.len()]; UAVS];
    let mut rows = Vec::new();
    for r in truth {
        let (k, i) = (r.epoch, r.uav);
        for (n, st) in site.stations.iter().enumerate() {
            let d = distance(&r.state.pos, &st.enu);
            let p = cfg.coverage.availability(d);
            let u = coverage.uniform(k, i, st.id);
            let q = cfg.coverage.switch_prob;
            if k == 0 {
                state[i][n] = u < p;
            } else if u < q {
                // Given u < q, u / q is uniform in [0, 1).
                state[i][n] = u / q < p;
            }
            // Out of range is never received, full coverage always.
            let received = p >= 1.0 || (p > 0.0 && state[i][n]);
            if !received {
                continue;
            }
            let mut range = d + cfg.sigma_ub_m * noise.normal(k, i, st.id);
            if i == a.uav
                && k >= a.window[0]
                && k < a.window[1]
                && let Some(m) = a.stations.iter().position(|&s| s == st.id)
            {
                let w = f64::from(k - a.window[0]) / f64::from(a.window[1] - a.window[0]);
                let s = (std::f64::consts::PI * w + phases[m]).sin();
                range += a.base_m + a.amp_m * s * s;
            }
            rows.push(UbRow {
                t_meas_s: None,
                epoch: k,
                t_s: r.t_s,
                uav: i,
                station: st.id,
                range_m: range.max(1e-3),
            });
        }
    }
    rows
}

/// The replay periods, clipped to `[0, epochs)` (empty ones omitted).
pub fn replay_periods(cfg: &ReplayConfig) -> Vec<Period> {
    let specs = vec![
        (PeriodName::First200s, None, [0, FIRST_200S_END]),
        (
            PeriodName::UbAnomaly,
            Some(cfg.anomaly.uav),
            cfg.anomaly.window,
        ),
    ];
    let mut out: Vec<Period> = specs
        .into_iter()
        .filter_map(|(name, uav, w)| {
            clip(w, cfg.epochs).map(|c| Period {
                name,
                uav,
                epochs: vec![c],
            })
        })
        .collect();
    if let Some(f) = &cfg.uu_fault {
        let epochs: Vec<[u32; 2]> = f
            .epochs
            .iter()
            .filter_map(|&w| clip(w, cfg.epochs))
            .collect();
        if !epochs.is_empty() {
            out.push(Period {
                name: PeriodName::UuFault,
                uav: Some(f.target.uav()),
                epochs,
            });
        }
    }
    out
}

/// The replay-style dataset of the module docs, with `truth`.
///
/// Errors: `epochs` outside `1..=MAX_EPOCHS`, or a parameter out of its domain.
pub fn replay_dataset(cfg: &ReplayConfig) -> Result<Dataset, SimError> {
    cfg.check()?;
    let truth = trajectory::generate(&RoutePlan::replay(cfg.recording_seed), cfg.epochs)?;
    let ub = recorded_ub(cfg, &truth);
    // Every ordered pair at every epoch; values from the redraw (run 0).
    let mut uu = Vec::with_capacity(truth.len() * (UAVS - 1));
    for r in &truth {
        for peer in (0..UAVS).filter(|&p| p != r.uav) {
            uu.push(UuRow {
                t_meas_s: None,
                epoch: r.epoch,
                t_s: r.t_s,
                uav: r.uav,
                peer,
                range_m: 0.0,
            });
        }
    }
    let mut faults = cfg.anomaly.faults();
    faults.extend(cfg.uu_fault.iter().cloned());
    let mut ds = Dataset {
        alt: None,
        meta: Meta {
            format_version: if faults.is_empty() {
                1
            } else {
                FAULTS_FORMAT_VERSION
            },
            name: REPLAY_NAME.into(),
            rate_hz: RATE_HZ,
            uavs: UAVS,
            frame: super::FRAME.into(),
            replay: true,
            periods: replay_periods(cfg),
            faults,
        },
        site: paper_site(),
        ub,
        uu,
        init: None,
        truth: None,
    };
    ds.uu = redraw_uu_with(
        cfg.sigma_uu_m,
        &ds,
        &truth,
        cfg.recording_seed,
        0,
        cfg.uu_fault.as_slice(),
    )?;
    if cfg.with_init {
        let sim = SimConfig::default();
        let truth0: Vec<Kinematic> = truth[..UAVS].iter().map(|r| r.state).collect();
        ds.init = Some(initial_estimate(&sim, &truth0, cfg.recording_seed, 0));
    }
    ds.truth = Some(truth);
    Ok(ds)
}

/// Monte Carlo run `run` of the replay: every U-U row of `ds` regenerated
/// from `truth` as true distance + N(0, 1.5^2 m^2), plus the errors of
/// `faults` on the rows they hit (in the order given; faults on U-B rows
/// hit none), keyed by `(seed, run)` with the simulator's stream layout
/// ([`super::rng`], [`super::fault`]). The result has exactly the rows of
/// `ds.uu` (same order, epochs, times, time tags, uav and peer), only the
/// ranges change; the U-B rows are not touched. A row with `t_meas_s` is a
/// range between the true positions at that time ([`Track`]: cubic
/// Hermite between `truth`'s rows), as the simulator's time-tagged rows. `status` is not looked at: the
/// caller passes the faults to inject ([`uu_faults`]).
///
/// Errors: a U-U row whose epoch lacks the truth of its UAV or peer, an id
/// of 2^16 or more, a `recorded` fault on U-U rows (there is nothing to
/// redraw it from), or a composite model out of its domain.
pub fn redraw_uu(
    ds: &Dataset,
    truth: &[TruthRow],
    seed: u64,
    run: u32,
    faults: &[Fault],
) -> Result<Vec<UuRow>, SimError> {
    redraw_uu_with(1.5, ds, truth, seed, run, faults)
}

/// [`redraw_uu`] with an explicit U-U noise std `sigma_uu_m` (metres, finite, >= 0).
pub fn redraw_uu_with(
    sigma_uu_m: f64,
    ds: &Dataset,
    truth: &[TruthRow],
    seed: u64,
    run: u32,
    faults: &[Fault],
) -> Result<Vec<UuRow>, SimError> {
    if !(sigma_uu_m.is_finite() && sigma_uu_m >= 0.0) {
        return Err(SimError::BadParameter("sigma_uu_m".into()));
    }
    let faults: Vec<Fault> = faults
        .iter()
        .filter(|f| matches!(f.target, FaultTarget::Uu { .. }))
        .cloned()
        .collect();
    for f in &faults {
        match &f.kind {
            FaultKind::Composite(m) => m
                .check()
                .map_err(|_| SimError::BadParameter("U-U fault model".into()))?,
            FaultKind::Recorded => {
                return Err(SimError::Redraw(format!(
                    "a recorded U-U fault ({:?}) cannot be redrawn",
                    f.target
                )));
            }
            _ => {}
        }
    }
    let pos: HashMap<(u32, usize), [f64; 3]> = truth
        .iter()
        .map(|r| ((r.epoch, r.uav), r.state.pos))
        .collect();
    // Time-tagged rows are ranges between the true positions at t_meas_s.
    let track = ds
        .uu
        .iter()
        .any(|r| r.t_meas_s.is_some())
        .then(|| Track::new(truth));
    let mut uu_gen = UuNoise::new(sigma_uu_m, seed, run);
    ds.uu
        .iter()
        .map(|r| {
            if r.uav >= MAX_ID || r.peer >= MAX_ID {
                return Err(SimError::Redraw(format!("id of row {r:?} too large")));
            }
            let get = |u: usize| {
                pos.get(&(r.epoch, u)).ok_or_else(|| {
                    SimError::Redraw(format!("no truth for uav {u} at epoch {}", r.epoch))
                })
            };
            let (a, b) = (*get(r.uav)?, *get(r.peer)?);
            let d = match (r.t_meas_s, &track) {
                (Some(t), Some(track)) => {
                    let at = |u: usize, p: [f64; 3]| track.position(u, t).unwrap_or(p);
                    distance(&at(r.uav, a), &at(r.peer, b))
                }
                _ => distance(&a, &b),
            };
            Ok(UuRow {
                range_m: uu_gen.range(d, r.epoch, r.uav, r.peer, &faults).0,
                ..*r
            })
        })
        .collect()
}

/// The U-U faults a replay Monte Carlo regenerates: exactly the dataset's
/// declared faults on U-U rows with status `injected`, in declaration order.
/// An `absent` fault (a fault-free twin) is not injected, nor a `dropped`
/// one (a clairvoyant twin: its faulty rows are not in the dataset, and the
/// rows left are redrawn fault-free). A dataset without `[[fault]]` entries
/// (e.g. format version 1) has none, whatever its periods are called.
pub fn uu_faults(ds: &Dataset) -> Vec<Fault> {
    ds.meta
        .faults
        .iter()
        .filter(|f| matches!(f.target, FaultTarget::Uu { .. }) && f.status == FaultStatus::Injected)
        .cloned()
        .collect()
}

/// Run `run` of a replay Monte Carlo: every U-U row of `ds` redrawn from its
/// truth with the faults of [`uu_faults`] ([`redraw_uu`], seed `seed`).
///
/// Errors: no `truth.csv`, or those of [`redraw_uu`].
pub fn redraw_all(ds: &Dataset, seed: u64, run: u32) -> Result<Vec<UuRow>, SimError> {
    let truth = ds
        .truth
        .as_deref()
        .ok_or_else(|| SimError::Redraw("a Monte Carlo replay needs truth.csv".into()))?;
    redraw_uu(ds, truth, seed, run, &uu_faults(ds))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::site::STATIONS_ENU;
    use crate::sim::tests::check_invariants;
    use crate::sim::trajectory::tests::{envelope, over_network};
    use crate::sim::visibility::Visibility;
    use crate::sim::{Scenario, simulate};
    use std::collections::BTreeSet;

    fn replay() -> Dataset {
        replay_dataset(&ReplayConfig::default()).unwrap()
    }

    /// Visible station sets per (epoch, uav).
    fn visible(ds: &Dataset) -> HashMap<(u32, usize), BTreeSet<usize>> {
        let mut m: HashMap<(u32, usize), BTreeSet<usize>> = HashMap::new();
        for r in &ds.ub {
            m.entry((r.epoch, r.uav)).or_default().insert(r.station);
        }
        m
    }

    #[test]
    fn replay_dataset_shape_and_periods() {
        let ds = replay();
        check_invariants(&ds);
        assert_eq!(ds.meta.name, "replay");
        assert_eq!(ds.meta.uavs, 3);
        let init = ds.init.as_ref().unwrap();
        let t0 = &ds.truth.as_ref().unwrap()[..3];
        for (k, t) in init.iter().zip(t0) {
            let d = distance(&k.pos, &t.state.pos);
            assert!(d > 0.0 && d < 60.0, "{d}");
        }
        assert_eq!(ds.uu.len(), 4200 * 6);
        let p = &ds.meta.periods;
        assert_eq!(p.len(), 3);
        assert_eq!(
            (p[0].name.as_str(), p[0].uav, p[0].epochs.clone()),
            ("first-200s", None, vec![[0, 2000]])
        );
        assert_eq!(
            (p[1].name.as_str(), p[1].uav, p[1].epochs.clone()),
            ("ub-anomaly", Some(0), vec![[1200, 1300]])
        );
        assert_eq!(
            (p[2].name.as_str(), p[2].uav, p[2].epochs.clone()),
            ("uu-fault", Some(2), vec![[2500, 3000]])
        );
        let e = envelope(ds.truth.as_ref().unwrap());
        assert!(
            e.entry_dist[0] >= 30_000.0 && e.entry_dist[1] <= 45_000.0,
            "{e:?}"
        );
        assert_eq!(ds, replay(), "the recording is deterministic");
        let no_init = replay_dataset(&ReplayConfig {
            with_init: false,
            ..ReplayConfig::default()
        })
        .unwrap();
        assert!(no_init.init.is_none());
        assert_eq!((&no_init.ub, &no_init.uu), (&ds.ub, &ds.uu));
        // Another recording seed: another wobble, coverage and noise.
        let other = replay_dataset(&ReplayConfig {
            recording_seed: 7,
            ..ReplayConfig::default()
        })
        .unwrap();
        assert_ne!(other.truth, ds.truth);
        assert_ne!(other.ub, ds.ub);
        assert_ne!(other.init, ds.init);
    }

    #[test]
    fn replay_coverage_is_poor_then_good() {
        let ds = replay();
        let vis = visible(&ds);
        let count = |k: u32, i: usize| vis.get(&(k, i)).map_or(0, BTreeSet::len);
        let (mut few, mut switches, mut good_later, mut later) = (0usize, 0usize, 0usize, 0usize);
        let mut total_first = 0usize;
        for i in 0..3 {
            for k in 0..FIRST_200S_END {
                total_first += 1;
                few += usize::from((2..=4).contains(&count(k, i)));
                if k > 0 && vis.get(&(k, i)) != vis.get(&(k - 1, i)) {
                    switches += 1;
                }
            }
            for k in 3000..4200 {
                later += 1;
                good_later += usize::from(count(k, i) >= 5);
            }
        }
        let few_frac = few as f64 / total_first as f64;
        let good_frac = good_later as f64 / later as f64;
        eprintln!(
            "first 200 s: 2-4 visible {few_frac:.3}, switches {switches}; after 300 s: >=5 {good_frac:.3}"
        );
        assert!(few_frac > 0.7, "{few_frac}");
        assert!(switches > 30, "{switches}");
        assert!(good_frac > 0.95, "{good_frac}");
        // Nothing beyond the coverage radius.
        let t: HashMap<(u32, usize), [f64; 3]> = ds
            .truth
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| ((r.epoch, r.uav), r.state.pos))
            .collect();
        for r in &ds.ub {
            assert!(
                distance(&t[&(r.epoch, r.uav)], &STATIONS_ENU[r.station])
                    <= Coverage::default().r_max_m
            );
        }
    }

    /// The first 200 s are sparse (far from most stations: few rows, and
    /// few stations above 10 deg), then the search pattern lies over the
    /// network as the paper route's: inside the hull of BS0-BS3 with >= 4
    /// stations above 10 deg.
    #[test]
    fn replay_is_sparse_first_then_over_the_network() {
        let ds = replay();
        let first =
            Visibility::of(&crate::fixtures::slice(&ds, [0, FIRST_200S_END]), 0, 10.0).unwrap();
        let later = Visibility::of(&ds, 3000, 10.0).unwrap();
        eprintln!("first 200 s: {first}after 300 s: {later}");
        let plan = RoutePlan::replay(ReplayConfig::default().recording_seed);
        let truth = ds.truth.as_ref().unwrap();
        let ends: [u32; UAVS] =
            std::array::from_fn(|i| (plan.inbound_end_s(i) * RATE_HZ).ceil() as u32);
        let (margin, frac) = over_network(truth, ends);
        let (margin_p, frac_p) = over_network(truth, [3000; UAVS]);
        eprintln!(
            "from the inbound end (epoch {}): hull margin {margin:.0} m, >= 4 above 10 deg {frac:.4}; \
             from 300 s: {margin_p:.0} m, {frac_p:.4}",
            plan.inbound_end_epoch()
        );
        // First 200 s: no UAV-epoch with 4 stations above 10 deg (BS2 alone
        // for 95 %), and fewer than 3 single differences in half of them.
        assert_eq!(first.stations.fraction_at_least(4), 0.0);
        assert!(first.stations.mean() < 1.1, "{first}");
        assert!(
            first.single_differences.fraction_at_least(3) < 0.6,
            "{first}"
        );
        assert!(first.single_differences.counts[0] > 500, "{first}");
        // From 300 s on: inside the hull, BS0-BS3 above 10 deg, >= 3 single
        // differences, in every UAV-epoch.
        assert!(margin_p > 100.0 && frac_p == 1.0, "{margin_p} {frac_p}");
        assert_eq!(later.stations.fraction_at_least(4), 1.0);
        assert_eq!(later.single_differences.fraction_at_least(3), 1.0);
        // The transit from the inbound's end (the hull's corner at BS2) to
        // the pattern is the only weak part after the first 200 s.
        assert!(frac > 0.75 && margin > -500.0, "{frac} {margin}");
    }

    #[test]
    fn replay_anomaly_exceeds_20_m() {
        let ds = replay();
        let t: HashMap<(u32, usize), [f64; 3]> = ds
            .truth
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| ((r.epoch, r.uav), r.state.pos))
            .collect();
        let err = |r: &UbRow| r.range_m - distance(&t[&(r.epoch, r.uav)], &STATIONS_ENU[r.station]);
        let anomalous: Vec<f64> = ds
            .ub
            .iter()
            .filter(|r| {
                r.uav == 0
                    && (1200..1300).contains(&r.epoch)
                    && Anomaly::default().stations.contains(&r.station)
            })
            .map(err)
            .collect();
        // BS1 and BS2 both see UAV1 throughout the window.
        assert_eq!(anomalous.len(), 200);
        let above = anomalous.iter().filter(|e| **e > 20.0).count();
        let mean = anomalous.iter().sum::<f64>() / anomalous.len() as f64;
        assert!(above >= 190, "{above}");
        assert!(mean > 24.0 && mean < 35.0, "{mean}");
        // Outside the anomaly the recorded ranges have the 2 m noise only.
        let normal: Vec<f64> = ds
            .ub
            .iter()
            .filter(|r| !(r.uav == 0 && (1200..1300).contains(&r.epoch)))
            .map(err)
            .collect();
        let m = normal.iter().sum::<f64>() / normal.len() as f64;
        let s =
            (normal.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / normal.len() as f64).sqrt();
        assert!(m.abs() < 0.05 && (s - 2.0).abs() < 0.05, "{m} {s}");
    }

    #[test]
    fn redraw_keeps_rows_changes_values() {
        let ds = replay();
        let truth = ds.truth.clone().unwrap();
        let fault = replay_uu_fault();
        let r0 = redraw_uu(&ds, &truth, 2026, 0, std::slice::from_ref(&fault)).unwrap();
        assert_eq!(
            r0, ds.uu,
            "the dataset's U-U rows are run 0 of the recording seed"
        );
        let r1 = redraw_uu(&ds, &truth, 2026, 1, std::slice::from_ref(&fault)).unwrap();
        assert_eq!(
            r1,
            redraw_uu(&ds, &truth, 2026, 1, std::slice::from_ref(&fault)).unwrap()
        );
        assert_eq!(r1.len(), ds.uu.len());
        let mut changed = 0;
        for (a, b) in ds.uu.iter().zip(&r1) {
            assert_eq!(
                (a.epoch, a.t_s, a.uav, a.peer),
                (b.epoch, b.t_s, b.uav, b.peer)
            );
            changed += usize::from(a.range_m != b.range_m);
        }
        assert_eq!(changed, ds.uu.len());
        // Errors: N(0, 1.5) outside the fault, fault mean ~3 m in its second half.
        let t: HashMap<(u32, usize), [f64; 3]> = truth
            .iter()
            .map(|r| ((r.epoch, r.uav), r.state.pos))
            .collect();
        let err = |r: &UuRow| r.range_m - distance(&t[&(r.epoch, r.uav)], &t[&(r.epoch, r.peer)]);
        let clean: Vec<f64> = r1
            .iter()
            .filter(|r| !(r.uav == 2 && (2500..3000).contains(&r.epoch)))
            .map(err)
            .collect();
        let m = clean.iter().sum::<f64>() / clean.len() as f64;
        let s = (clean.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / clean.len() as f64).sqrt();
        assert!(m.abs() < 0.05 && (s - 1.5).abs() < 0.04, "{m} {s}");
        let mut late = Vec::new();
        for run in 1..5 {
            let rr = redraw_uu(&ds, &truth, 2026, run, std::slice::from_ref(&fault)).unwrap();
            late.extend(
                rr.iter()
                    .filter(|r| r.uav == 2 && (2750..3000).contains(&r.epoch))
                    .map(err),
            );
        }
        let fm = late.iter().sum::<f64>() / late.len() as f64;
        assert!((fm - 3.0).abs() < 0.75, "fault mean {fm}");
        // Without the fault the window is clean.
        let nf = redraw_uu(&ds, &truth, 2026, 1, &[]).unwrap();
        for (a, b) in nf.iter().zip(&r1) {
            if !(a.uav == 2 && (2500..3000).contains(&a.epoch)) {
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn redraw_keeps_a_sparse_row_set_and_matches_the_simulator() {
        // Exp. 3 has lost rows: the redraw keeps exactly the surviving ones,
        // and with the same key reproduces the simulator's values.
        let ds = simulate(Scenario::Exp3, 77, 4, 600).unwrap();
        let truth = ds.truth.clone().unwrap();
        let r = redraw_uu(&ds, &truth, 77, 4, &[]).unwrap();
        assert_eq!(r, ds.uu);
        let r2 = redraw_uu(&ds, &truth, 77, 5, &[]).unwrap();
        assert_ne!(r2, ds.uu);
        // Missing truth is an error, not a panic.
        assert!(matches!(
            redraw_uu(&ds, &truth[..30], 77, 4, &[]),
            Err(SimError::Redraw(_))
        ));
    }

    /// The combined redraw equals the simulator's own U-U rows when the
    /// seed and run are the simulator's (same addressed draws, both faults).
    #[test]
    fn redraw_with_every_fault_window_matches_the_simulator() {
        let ds = simulate(Scenario::Exp1Faults, 5, 3, 3600).unwrap();
        let rows = redraw_all(&ds, 5, 3).unwrap();
        assert_eq!(rows.len(), ds.uu.len());
        assert!(rows.iter().zip(&ds.uu).all(|(a, b)| a == b));
    }

    /// The redraw regenerates exactly the U-U faults a dataset declares:
    /// every fault family and its twins reproduce, and the dataset's faults,
    /// not its period names, decide.
    #[test]
    fn redraw_regenerates_the_declared_faults() {
        use crate::sim::{Twin, simulate_with};
        for sc in Scenario::FAULT_FAMILIES {
            for twin in [Twin::Faulted, Twin::NoFaults, Twin::DropFaulty] {
                let cfg = SimConfig {
                    twin,
                    ..SimConfig::default()
                };
                let ds = simulate_with(&cfg, sc, 9, 2, 3300).unwrap();
                assert_eq!(redraw_all(&ds, 9, 2).unwrap(), ds.uu, "{sc} {twin:?}");
                let uu_declared = sc
                    .faults(FaultModel::default())
                    .into_iter()
                    .filter(|f| matches!(f.target, FaultTarget::Uu { .. }))
                    .count();
                let want = if twin == Twin::Faulted {
                    uu_declared
                } else {
                    0
                };
                assert_eq!(uu_faults(&ds).len(), want, "{sc} {twin:?}");
            }
        }
        // exp1-faults with its declarations removed: the period names alone
        // inject nothing (the rows are exp1's).
        let mut ds = simulate(Scenario::Exp1Faults, 5, 3, 1600).unwrap();
        ds.meta.faults.clear();
        ds.meta.format_version = 1;
        let e1 = simulate(Scenario::Exp1, 5, 3, 1600).unwrap();
        assert_eq!(redraw_all(&ds, 5, 3).unwrap(), e1.uu);
        // A recorded U-U fault cannot be redrawn; no truth is an error.
        let mut rec = replay_uu_fault();
        rec.kind = FaultKind::Recorded;
        ds.meta.faults = vec![rec];
        assert!(matches!(redraw_all(&ds, 5, 3), Err(SimError::Redraw(_))));
        ds.truth = None;
        assert!(matches!(redraw_all(&ds, 5, 3), Err(SimError::Redraw(_))));
    }

    #[test]
    fn replay_declares_its_faults() {
        let ds = replay();
        assert_eq!(ds.meta.format_version, 2);
        let recorded = |station| Fault {
            target: FaultTarget::Ub { uav: 0, station },
            epochs: vec![[1200, 1300]],
            kind: FaultKind::Recorded,
            status: FaultStatus::Injected,
        };
        let anomaly: Vec<Fault> = Anomaly::default()
            .stations
            .iter()
            .map(|&s| recorded(s))
            .collect();
        assert_eq!(anomaly.len(), 2);
        let mut all = anomaly.clone();
        all.push(replay_uu_fault());
        assert_eq!(ds.meta.faults, all);
        assert_eq!(uu_faults(&ds), vec![replay_uu_fault()]);
        // Run 0 of the redraw is the dataset's own U-U rows.
        assert_eq!(redraw_all(&ds, 2026, 0).unwrap(), ds.uu);
        // Without the U-U fault the replay declares the anomaly only.
        let clean = replay_dataset(&ReplayConfig {
            uu_fault: None,
            epochs: 1400,
            ..ReplayConfig::default()
        })
        .unwrap();
        assert_eq!(clean.meta.faults, anomaly);
        assert!(uu_faults(&clean).is_empty());
    }
}
