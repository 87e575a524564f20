//! One algorithm over a whole dataset, every UAV, in the order of spec §6a,
//! with the perfect link of the simulations: every cooperative node fuses
//! all `L` messages of the epoch.
//!
//! * [`Prepared`]: a dataset's rows bucketed per processed epoch and UAV, in
//!   the core's types (station ids mapped to site indices).
//! * [`Start`]: the initial state, from `init.csv` or the least-squares start
//!   of spec §9 ([`Start::from_dataset`] says which).
//! * [`run`]: drives the nodes and hands every (epoch, UAV) output to a sink.
//!
//! [`Prepared`] and [`Start`] are the host's one dataset-to-node pipeline:
//! the threaded swarm (`crate::swarm`) cuts its nodes' rows from them too.
//!
//! S-EKF is one single-UAV node per UAV (`L = 1`, U-B rows only, no fusion).
//!
//! [`Mode::Local`] runs the local-state mode (docs/algorithm.md
//! "Local-state mode") through the same [`Prepared`] and [`Start`]: every
//! UAV is a [`LocalHostNode`] of its own 6-state; in each epoch all UAVs
//! predict and update with their U-B rows and broadcast, then each runs
//! its U-U step with the other UAVs' messages of that epoch (a synchronous
//! radio round), the [`LOCAL_NEIGHBOURS`] nearest when it hears more.

use dgcc_core::{
    Algorithm, Estimate, FuseOutcome, GroupReport, HeightObs, HeightReport, Params, Site, UbRange,
    UpdateOutcome, UuRange,
};

use crate::dataset::{Dataset, InitError, Kinematic, UuRow, least_squares_init};
use crate::dispatch::{
    HostNode, LOCAL_NEIGHBOURS, LocalHostNode, MAX_LOCAL_UAVS, MAX_UAVS, STATIONS, SingleNode,
};
use crate::dispatch_uavs;

/// Why a dataset cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// More UAVs than the host instantiates, or none.
    #[error("the dataset has {0} UAVs; this build runs 1..={MAX_UAVS}")]
    Uavs(usize),
    /// More UAVs than the global-state mode serves: every UAV holds the
    /// whole swarm's state, so its cost grows as L^3 and its messages as L^2
    /// (issue 13); larger swarms are for the local-state mode.
    #[error(
        "the dataset has {uavs} UAVs; the global-state mode (the default) serves at most {MAX_UAVS}: \
         run a larger swarm in the local-state mode, --mode local"
    )]
    GlobalModeUavs {
        /// The dataset's UAV count.
        uavs: usize,
    },
    /// More stations than the host's station capacity.
    #[error("the site has {0} stations; this build runs at most {STATIONS}")]
    Stations(usize),
    /// The core refused the site, the parameters or the initial state.
    #[error("cannot build the filter: {0}")]
    Core(dgcc_core::Error),
    /// No initial state.
    #[error("{0}")]
    Init(#[from] InitError),
    /// The dataset has no row at all.
    #[error("the dataset has no observation rows")]
    Empty,
    /// The site's reference id is none of its stations.
    #[error("the reference station {0} is not in the site")]
    UnknownReference(usize),
    /// A U-B row names a station the site does not have.
    #[error("epoch {epoch}, uav {uav}: unknown station {station}")]
    UnknownStation {
        /// The row's epoch.
        epoch: u32,
        /// The row's UAV.
        uav: usize,
        /// The station id it names.
        station: usize,
    },
    /// A row's UAV is not below the dataset's UAV count.
    #[error("epoch {epoch}: uav {uav} is not one of the dataset's {uavs} UAVs")]
    UnknownUav {
        /// The row's epoch.
        epoch: u32,
        /// The row's UAV.
        uav: usize,
        /// The dataset's UAV count.
        uavs: usize,
    },
    /// A run the local-state mode does not serve.
    #[error("local mode: {0}")]
    Local(String),
    /// The height aid was asked for on a dataset without `alt.csv`.
    #[error("the height aid (--height) needs alt.csv, and the dataset has none")]
    NoHeightRows,
}

/// One processed epoch: its counter and time (its rows are
/// [`Prepared::uu`] and [`Prepared::ub`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessedEpoch {
    /// The dataset's epoch counter.
    pub epoch: u32,
    /// Its time, s (the `ub.csv` time when the epoch has U-B rows, else the
    /// `uu.csv` one).
    pub t_s: f64,
}

/// Whether [`Prepared`] hands the rows' measurement times to the core
/// (docs/algorithm.md §3, time-tagged ranges).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimeTags {
    /// `dt_s = t_meas_s - t_s` for every row that has a `t_meas_s`, exactly
    /// 0 for a row without one.
    #[default]
    Use,
    /// `dt_s = 0` for every row: every range as if taken at its epoch
    /// (`dgcc run --ignore-time-tags`, the "without the tags" comparison).
    Ignore,
}

/// A dataset in the core's types: the processed epochs (those with any row,
/// spec §6a) and, per epoch and UAV, its U-U and U-B ranges.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// UAV count `L`.
    pub uavs: usize,
    /// The site, station ids mapped to indices `0..` in ascending id order.
    pub site: Site<f64, STATIONS>,
    /// Dataset station id of every site index.
    pub station_ids: Vec<usize>,
    /// Processed epochs, ascending.
    pub epochs: Vec<ProcessedEpoch>,
    /// Whether the rows carry their time offsets ([`TimeTags`]).
    pub time_tags: TimeTags,
    uu: Vec<UuRange<f64>>,
    ub: Vec<UbRange<f64>>,
    /// `uu[uu_off[e * L + i]..uu_off[e * L + i + 1]]` are UAV i's rows of epoch e.
    uu_off: Vec<usize>,
    ub_off: Vec<usize>,
    /// `alt.csv` by (processed epoch, UAV) slot, when the dataset has it
    /// (a height row at an epoch without any range row is not processed).
    alt: Option<Vec<Option<HeightObs<f64>>>>,
    /// The height aid is on: [`Prepared::height`] hands the rows out.
    height: bool,
}

impl Prepared {
    /// Buckets `ds`'s rows; `uu_override` replaces `ds.uu` (a Monte Carlo
    /// redraw). Rows of one (epoch, UAV) keep ascending peer / station order.
    ///
    /// The dataset need not be validated (the swarm validates it first, the
    /// Monte Carlo redraws are not): a station id or reference outside the
    /// site, or a row's UAV not below `meta.uavs`, is an error, not a guess.
    /// The rows carry their time tags ([`TimeTags::Use`]).
    pub fn new(ds: &Dataset, uu_override: Option<&[UuRow]>) -> Result<Self, EngineError> {
        Self::with_time_tags(ds, uu_override, TimeTags::Use)
    }

    /// [`Prepared::new`], with the rows' time tags used or ignored.
    pub fn with_time_tags(
        ds: &Dataset,
        uu_override: Option<&[UuRow]>,
        time_tags: TimeTags,
    ) -> Result<Self, EngineError> {
        let uavs = ds.meta.uavs;
        // The global mode's own limit is checked where its nodes are built
        // (`run`); the local mode's nodes do not depend on `L`.
        if uavs == 0 || uavs > MAX_LOCAL_UAVS {
            return Err(EngineError::Uavs(uavs));
        }
        let n_st = ds.site.stations.len();
        if n_st > STATIONS {
            return Err(EngineError::Stations(n_st));
        }
        let station_ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
        let positions: Vec<[f64; 3]> = ds.site.stations.iter().map(|s| s.enu).collect();
        let reference = station_index(&station_ids, ds.site.reference)
            .ok_or(EngineError::UnknownReference(ds.site.reference))?;
        let site = Site::new(&positions, reference).map_err(EngineError::Core)?;
        let uu_rows = uu_override.unwrap_or(&ds.uu);
        // Processed epochs: the union of the row epochs; an epoch's time is
        // its first U-B row's, else its first U-U row's.
        let mut keys: Vec<(u32, f64)> = ds
            .ub
            .iter()
            .map(|r| (r.epoch, r.t_s))
            .chain(uu_rows.iter().map(|r| (r.epoch, r.t_s)))
            .collect();
        keys.sort_by_key(|k| k.0);
        keys.dedup_by_key(|k| k.0);
        if keys.is_empty() {
            return Err(EngineError::Empty);
        }
        // Every row's epoch is a key: the partition point is its index.
        let slot = |epoch: u32, uav: usize| -> Result<usize, EngineError> {
            if uav >= uavs {
                return Err(EngineError::UnknownUav { epoch, uav, uavs });
            }
            Ok(keys.partition_point(|k| k.0 < epoch) * uavs + uav)
        };
        let slots = keys.len() * uavs;
        // A row's offset from its epoch, s: exactly 0 without a tag.
        let dt = |t_meas_s: Option<f64>, t_s: f64| match time_tags {
            TimeTags::Use => t_meas_s.map_or(0.0, |t| t - t_s),
            TimeTags::Ignore => 0.0,
        };
        // Counting sort into (epoch, uav) buckets, stable in the input order,
        // then each bucket sorted by peer / station.
        let mut uu_b: Vec<Vec<UuRange<f64>>> = vec![Vec::new(); slots];
        for r in uu_rows {
            uu_b[slot(r.epoch, r.uav)?].push(UuRange::at(r.peer, r.range_m, dt(r.t_meas_s, r.t_s)));
        }
        let mut ub_b: Vec<Vec<UbRange<f64>>> = vec![Vec::new(); slots];
        for r in &ds.ub {
            let station =
                station_index(&station_ids, r.station).ok_or(EngineError::UnknownStation {
                    epoch: r.epoch,
                    uav: r.uav,
                    station: r.station,
                })?;
            ub_b[slot(r.epoch, r.uav)?].push(UbRange::at(
                station,
                r.range_m,
                dt(r.t_meas_s, r.t_s),
            ));
        }
        let alt = match &ds.alt {
            None => None,
            Some(rows) => {
                let mut a = vec![None; slots];
                for r in rows {
                    if r.uav >= uavs {
                        return Err(EngineError::UnknownUav {
                            epoch: r.epoch,
                            uav: r.uav,
                            uavs,
                        });
                    }
                    let e = keys.partition_point(|k| k.0 < r.epoch);
                    if keys.get(e).is_some_and(|k| k.0 == r.epoch) {
                        a[e * uavs + r.uav] = Some(HeightObs {
                            u_m: r.u_m,
                            std_m: r.std_m,
                        });
                    }
                }
                Some(a)
            }
        };
        let (mut uu, mut ub) = (Vec::new(), Vec::new());
        let (mut uu_off, mut ub_off) = (vec![0], vec![0]);
        for (a, b) in uu_b.iter_mut().zip(ub_b.iter_mut()) {
            a.sort_by_key(|r| r.peer);
            b.sort_by_key(|r| r.station);
            uu.extend_from_slice(a);
            ub.extend_from_slice(b);
            uu_off.push(uu.len());
            ub_off.push(ub.len());
        }
        Ok(Prepared {
            uavs,
            site,
            station_ids,
            epochs: keys
                .into_iter()
                .map(|(epoch, t_s)| ProcessedEpoch { epoch, t_s })
                .collect(),
            time_tags,
            uu,
            ub,
            uu_off,
            ub_off,
            alt,
            height: false,
        })
    }

    /// Switches the height aid on or off for every run of this dataset
    /// (off by default: the paper's algorithms see only the ranges). On
    /// needs `alt.csv`.
    pub fn set_height(&mut self, on: bool) -> Result<(), EngineError> {
        if on && self.alt.is_none() {
            return Err(EngineError::NoHeightRows);
        }
        self.height = on;
        Ok(())
    }

    /// Whether the height aid is on.
    pub fn height_on(&self) -> bool {
        self.height
    }

    /// UAV `uav`'s height observation of processed epoch index `e`, when
    /// the aid is on and the dataset has one.
    pub fn height(&self, e: usize, uav: usize) -> Option<HeightObs<f64>> {
        if !self.height {
            return None;
        }
        self.alt
            .as_ref()
            .and_then(|a| a.get(e * self.uavs + uav).copied().flatten())
    }

    /// UAV `uav`'s U-U rows of processed epoch index `e`.
    pub fn uu(&self, e: usize, uav: usize) -> &[UuRange<f64>] {
        let s = e * self.uavs + uav;
        &self.uu[self.uu_off[s]..self.uu_off[s + 1]]
    }

    /// UAV `uav`'s U-B rows of processed epoch index `e`.
    pub fn ub(&self, e: usize, uav: usize) -> &[UbRange<f64>] {
        let s = e * self.uavs + uav;
        &self.ub[self.ub_off[s]..self.ub_off[s + 1]]
    }

    /// Index of the first processed epoch at or after `epoch`.
    pub fn first_at(&self, epoch: u32) -> usize {
        self.epochs.partition_point(|e| e.epoch < epoch)
    }
}

/// The site index of dataset station `id`: its position in the site's
/// station list (ascending id order in a valid dataset).
fn station_index(station_ids: &[usize], id: usize) -> Option<usize> {
    station_ids.iter().position(|&s| s == id)
}

/// Where the initial state came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartSource {
    /// The dataset's `init.csv`, at its first epoch.
    InitCsv,
    /// The least-squares start of spec §9.
    LeastSquares,
}

/// The initial state of every filter: the epoch it holds at, and every UAV's state there.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// The first epoch processed (the state is its prior).
    pub epoch: u32,
    /// One state per UAV.
    pub states: Vec<Kinematic>,
    /// `init.csv` or least squares.
    pub source: StartSource,
}

impl Start {
    /// `init.csv` at the dataset's first epoch when present, else
    /// [`least_squares_init`].
    pub fn from_dataset(ds: &Dataset, prep: &Prepared) -> Result<Start, EngineError> {
        match &ds.init {
            Some(init) => Ok(Start {
                epoch: prep.epochs[0].epoch,
                states: init.clone(),
                source: StartSource::InitCsv,
            }),
            None => {
                let fix = least_squares_init(ds)?;
                Ok(Start {
                    epoch: fix.epoch,
                    states: fix.states,
                    source: StartSource::LeastSquares,
                })
            }
        }
    }

    /// A human-readable account of the start.
    pub fn describe(&self) -> String {
        match self.source {
            StartSource::InitCsv => format!("initial state from init.csv at epoch {}", self.epoch),
            StartSource::LeastSquares => format!(
                "initial state from the least-squares start (spec section 9) at epoch {} (no init.csv)",
                self.epoch
            ),
        }
    }
}

/// What one UAV's own filter reports at the end of one processed epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// Index into [`Prepared::epochs`].
    pub index: usize,
    /// UAV id.
    pub uav: usize,
    /// Its estimate of itself after fusion (S-EKF: after the update).
    pub estimate: Estimate<f64>,
    /// U-U group of its update.
    pub uu: Option<GroupReport<f64>>,
    /// U-B group of its update.
    pub ub: Option<GroupReport<f64>>,
    /// Its height row, when the aid is on and the epoch had one.
    pub height: Option<HeightReport<f64>>,
}

/// Counts of the events of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunCounts {
    /// Processed epochs.
    pub epochs: usize,
    /// Node updates skipped (no rows, S not PD, ...).
    pub skipped_updates: usize,
    /// Fusions that kept the local posterior.
    pub failed_fusions: usize,
}

/// Which architecture a run uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The paper's: every UAV estimates the whole swarm (`Node`, spec §6).
    #[default]
    Global,
    /// Every UAV estimates its own 6-state, U-U by covariance
    /// intersection in the update (`LocalNode`).
    Local,
}

impl Mode {
    /// `global` or `local`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Global => "global",
            Mode::Local => "local",
        }
    }

    /// Parses [`Mode::name`].
    pub fn from_name(s: &str) -> Option<Mode> {
        match s {
            "global" => Some(Mode::Global),
            "local" => Some(Mode::Local),
            _ => None,
        }
    }
}

/// Runs `algorithm` over `prep` from `start` with `params` (its `rate_hz`
/// should be the dataset's) and calls `sink` for every processed epoch at
/// or after the start and every UAV, UAVs in ascending order.
pub fn run(
    prep: &Prepared,
    algorithm: Algorithm,
    params: &Params<f64>,
    start: &Start,
    sink: &mut dyn FnMut(&Output),
) -> Result<RunCounts, EngineError> {
    run_mode(prep, algorithm, Mode::Global, params, start, sink)
}

/// [`run`] in the given [`Mode`].
pub fn run_mode(
    prep: &Prepared,
    algorithm: Algorithm,
    mode: Mode,
    params: &Params<f64>,
    start: &Start,
    sink: &mut dyn FnMut(&Output),
) -> Result<RunCounts, EngineError> {
    if start.states.len() != prep.uavs {
        return Err(EngineError::Core(dgcc_core::Error::InitialStateLength));
    }
    if mode == Mode::Local {
        return run_local(prep, algorithm, params, start, sink);
    }
    if algorithm == Algorithm::SEkf {
        return run_single(prep, params, start, sink);
    }
    dispatch_uavs!(prep.uavs, run_coop(prep, algorithm, params, start, sink);
        else Err(EngineError::GlobalModeUavs { uavs: prep.uavs }))
}

fn run_single(
    prep: &Prepared,
    params: &Params<f64>,
    start: &Start,
    sink: &mut dyn FnMut(&Output),
) -> Result<RunCounts, EngineError> {
    let mut nodes: Vec<SingleNode<f64>> = start
        .states
        .iter()
        .map(|s| SingleNode::new(0, Algorithm::SEkf, *params, prep.site.clone(), &[*s]))
        .collect::<Result<_, _>>()
        .map_err(EngineError::Core)?;
    let mut counts = RunCounts::default();
    for e in prep.first_at(start.epoch)..prep.epochs.len() {
        let ep = &prep.epochs[e];
        counts.epochs += 1;
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.predict(ep.epoch, ep.t_s).map_err(EngineError::Core)?;
            let rep = node
                .update_with_height(&[], prep.ub(e, uav), prep.height(e, uav))
                .map_err(EngineError::Core)?;
            if rep.outcome != UpdateOutcome::Updated {
                counts.skipped_updates += 1;
            }
            node.fuse(&[]).map_err(EngineError::Core)?;
            sink(&Output {
                index: e,
                uav,
                estimate: node.estimate(),
                uu: rep.uu,
                ub: rep.ub,
                height: rep.height,
            });
        }
    }
    Ok(counts)
}

fn run_coop<const L: usize, const N: usize, const M: usize>(
    prep: &Prepared,
    algorithm: Algorithm,
    params: &Params<f64>,
    start: &Start,
    sink: &mut dyn FnMut(&Output),
) -> Result<RunCounts, EngineError> {
    let initial: &[Kinematic] = &start.states;
    let mut nodes: Vec<HostNode<f64, L, N, M>> = (0..L)
        .map(|i| HostNode::new(i, algorithm, *params, prep.site.clone(), initial))
        .collect::<Result<_, _>>()
        .map_err(EngineError::Core)?;
    let mut counts = RunCounts::default();
    let mut reports = Vec::with_capacity(L);
    let mut messages = Vec::with_capacity(L);
    for e in prep.first_at(start.epoch)..prep.epochs.len() {
        let ep = &prep.epochs[e];
        counts.epochs += 1;
        reports.clear();
        messages.clear();
        // Phase 1: predict, update, message (spec §6a).
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.predict(ep.epoch, ep.t_s).map_err(EngineError::Core)?;
            let rep = node
                .update_with_height(prep.uu(e, uav), prep.ub(e, uav), prep.height(e, uav))
                .map_err(EngineError::Core)?;
            if rep.outcome != UpdateOutcome::Updated {
                counts.skipped_updates += 1;
            }
            reports.push((rep.uu, rep.ub, rep.height));
            if let Some(m) = node.message() {
                messages.push(m);
            }
        }
        // Phase 2: every node fuses every message of the epoch.
        for (uav, node) in nodes.iter_mut().enumerate() {
            let f = node.fuse(&messages).map_err(EngineError::Core)?;
            if f.outcome != FuseOutcome::Fused {
                counts.failed_fusions += 1;
            }
            sink(&Output {
                index: e,
                uav,
                estimate: node.estimate(),
                uu: reports[uav].0,
                ub: reports[uav].1,
                height: reports[uav].2,
            });
        }
    }
    Ok(counts)
}

/// The messages a local-state node uses, into `heard` as (squared
/// distance, message): of the messages of its epoch from the other UAVs
/// (not its own id, not another epoch), the nearest [`LOCAL_NEIGHBOURS`]
/// by its own position estimate, nearest first ([`nearer`]; ties keep the
/// order of arrival). The swarm's framed nodes decode only the frames of
/// these messages (`swarm::framed`), with the same rule on the frames'
/// peeked heads ([`distance2`], [`nearer`]).
pub(crate) fn nearest_neighbours<T: dgcc_core::Real>(
    node: &LocalHostNode<T>,
    messages: &[dgcc_core::Message<T, 6>],
    heard: &mut Vec<(T, dgcc_core::Message<T, 6>)>,
) {
    let own = node.estimate().state.pos;
    let (id, epoch) = (node.id(), node.epoch());
    heard.clear();
    heard.extend(
        messages
            .iter()
            .filter(|m| m.sender != id && m.epoch == epoch)
            .map(|m| (distance2(&own, &[m.x[0], m.x[1], m.x[2]]), *m)),
    );
    // A stable sort: equal distances keep the order of arrival.
    heard.sort_by(|a, b| nearer(a.0, b.0));
    heard.truncate(LOCAL_NEIGHBOURS);
}

/// The squared distance from `own` to `pos`, m^2 (ENU m), as
/// [`nearest_neighbours`] orders the neighbours.
pub(crate) fn distance2<T: dgcc_core::Real>(own: &[T; 3], pos: &[T; 3]) -> T {
    let mut d = T::zero();
    for a in 0..3 {
        let e = pos[a] - own[a];
        d += e * e;
    }
    d
}

/// The order of [`nearest_neighbours`] on squared distances: the smaller
/// first, a non-finite one (an overflow) after every finite one; a total
/// order.
pub(crate) fn nearer<T: dgcc_core::Real>(a: T, b: T) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    match (a.finite(), b.finite()) {
        (true, true) => a.partial_cmp(&b).unwrap_or(Ordering::Equal),
        (true, false) => Ordering::Less,
        (false, true) => Ordering::Greater,
        (false, false) => Ordering::Equal,
    }
}

fn run_local(
    prep: &Prepared,
    algorithm: Algorithm,
    params: &Params<f64>,
    start: &Start,
    sink: &mut dyn FnMut(&Output),
) -> Result<RunCounts, EngineError> {
    if prep.height_on() {
        return Err(EngineError::Local(
            "the height aid (--height) is not part of the local-state mode".into(),
        ));
    }
    if !dgcc_core::local::supported(algorithm) {
        return Err(EngineError::Local(format!(
            "{} has no local-state form (local mode runs d-ekf, dg-akf, dgcc-akf, dgcc-robust)",
            algorithm.name()
        )));
    }
    let mut nodes: Vec<LocalHostNode<f64>> = start
        .states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            // `uavs <= MAX_LOCAL_UAVS = 255` (`Prepared`): the id fits.
            let id = u8::try_from(i).map_err(|_| EngineError::Uavs(prep.uavs))?;
            LocalHostNode::new(id, algorithm, *params, prep.site.clone(), *s)
                .map_err(EngineError::Core)
        })
        .collect::<Result<_, _>>()?;
    let mut counts = RunCounts::default();
    let mut reports = Vec::with_capacity(nodes.len());
    let mut messages = Vec::with_capacity(nodes.len());
    let mut heard = Vec::with_capacity(nodes.len());
    // Split CI (`Params::local.split`): the second frame of every message.
    let mut independent = Vec::with_capacity(nodes.len());
    for e in prep.first_at(start.epoch)..prep.epochs.len() {
        let ep = &prep.epochs[e];
        counts.epochs += 1;
        reports.clear();
        messages.clear();
        independent.clear();
        // Phase 1: predict, U-B update, broadcast.
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.predict(ep.epoch, ep.t_s).map_err(EngineError::Core)?;
            let rep = node.update(prep.ub(e, uav)).map_err(EngineError::Core)?;
            if rep.outcome != UpdateOutcome::Updated {
                counts.skipped_updates += 1;
            }
            reports.push(rep.ub);
            if let Some(m) = node.message() {
                messages.push(m);
            }
            independent.extend(node.independent_message());
        }
        // Phase 2: each UAV's U-U step with the others' messages (the
        // nearest LOCAL_NEIGHBOURS by its own estimate when it hears more).
        for (uav, node) in nodes.iter_mut().enumerate() {
            nearest_neighbours(node, &messages, &mut heard);
            let msgs: Vec<_> = heard.iter().map(|h| h.1).collect();
            let coop = node
                .cooperate_split(prep.uu(e, uav), &msgs, &independent)
                .map_err(EngineError::Core)?;
            if matches!(
                coop.outcome,
                dgcc_core::CoopOutcome::Skipped(dgcc_core::CoopSkip::Update(_))
            ) {
                counts.failed_fusions += 1;
            }
            sink(&Output {
                index: e,
                uav,
                estimate: node.estimate(),
                uu: coop.uu,
                ub: reports[uav],
                height: None,
            });
        }
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Scenario, simulate};
    use dgcc_core::Node;

    type N3 = dgcc_core::Node<f64, 3, 18, STATIONS, 9>;

    /// Local mode goes through the same pipeline: one output per epoch and
    /// UAV, the U-U group reported, and a U-B-only filter where CI finds no
    /// informative neighbour; algorithms without a local form and the
    /// height aid are refused.
    #[test]
    fn local_mode_runs_through_the_same_pipeline() {
        let ds = simulate(Scenario::Exp1Faults, 7, 0, 40).unwrap();
        let prep = Prepared::new(&ds, None).unwrap();
        let start = Start::from_dataset(&ds, &prep).unwrap();
        let params = Params::<f64>::default();
        for algo in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
            let mut got = Vec::new();
            run_mode(&prep, algo, Mode::Local, &params, &start, &mut |o| {
                got.push(*o)
            })
            .unwrap();
            assert_eq!(got.len(), 40 * 3);
            assert!(
                got.iter()
                    .all(|o| o.uu.is_some() && o.estimate.pos_std_m > 0.0)
            );
            // Local mode's U-B update is the one-UAV node's: D-EKF with CI
            // never informative here equals S-EKF bit for bit.
            if algo == Algorithm::DEkf {
                let mut single = Vec::new();
                run(&prep, Algorithm::SEkf, &params, &start, &mut |o| {
                    single.push(o.estimate)
                })
                .unwrap();
                for (a, b) in got.iter().zip(&single) {
                    assert_eq!(a.estimate.state, b.state);
                }
            }
        }
        for algo in [Algorithm::SEkf, Algorithm::DAkf, Algorithm::Vbakf] {
            let r = run_mode(&prep, algo, Mode::Local, &params, &start, &mut |_| {});
            assert!(matches!(r, Err(EngineError::Local(_))), "{}", algo.name());
        }
    }

    #[test]
    fn engine_equals_nodes_driven_by_hand() {
        let ds = simulate(Scenario::Exp1Faults, 7, 0, 40).unwrap();
        let prep = Prepared::new(&ds, None).unwrap();
        let start = Start::from_dataset(&ds, &prep).unwrap();
        assert_eq!(start.source, StartSource::InitCsv);
        let params = Params::<f64>::default();
        for algo in [Algorithm::DgccAkf, Algorithm::SEkf, Algorithm::Vbakf] {
            let mut got = Vec::new();
            run(&prep, algo, &params, &start, &mut |o| got.push(*o)).unwrap();
            assert_eq!(got.len(), 40 * 3);
            // By hand, straight from the dataset rows.
            let init: &[Kinematic] = ds.init.as_ref().unwrap();
            let site = prep.site.clone();
            let mut want = Vec::new();
            if algo == Algorithm::SEkf {
                let mut nodes: Vec<SingleNode<f64>> = (0..3)
                    .map(|i| Node::new(0, algo, params, site.clone(), &init[i..=i]).unwrap())
                    .collect();
                for k in 0..40u32 {
                    for (i, n) in nodes.iter_mut().enumerate() {
                        let ub: Vec<UbRange<f64>> = ds
                            .ub
                            .iter()
                            .filter(|r| r.epoch == k && r.uav == i)
                            .map(|r| UbRange::at(r.station, r.range_m, r.t_meas() - r.t_s))
                            .collect();
                        n.predict(k, f64::from(k) / 10.0).unwrap();
                        n.update(&[], &ub).unwrap();
                        want.push(n.estimate());
                    }
                }
            } else {
                let mut nodes: Vec<N3> = (0..3)
                    .map(|i| Node::new(i, algo, params, site.clone(), init).unwrap())
                    .collect();
                for k in 0..40u32 {
                    let mut msgs = Vec::new();
                    for (i, n) in nodes.iter_mut().enumerate() {
                        let ub: Vec<UbRange<f64>> = ds
                            .ub
                            .iter()
                            .filter(|r| r.epoch == k && r.uav == i)
                            .map(|r| UbRange::at(r.station, r.range_m, r.t_meas() - r.t_s))
                            .collect();
                        let uu: Vec<UuRange<f64>> = ds
                            .uu
                            .iter()
                            .filter(|r| r.epoch == k && r.uav == i)
                            .map(|r| UuRange::at(r.peer, r.range_m, r.t_meas() - r.t_s))
                            .collect();
                        n.predict(k, f64::from(k) / 10.0).unwrap();
                        n.update(&uu, &ub).unwrap();
                        msgs.push(n.message().unwrap());
                    }
                    for n in nodes.iter_mut() {
                        n.fuse(&msgs).unwrap();
                        want.push(n.estimate());
                    }
                }
            }
            let got_est: Vec<_> = got.iter().map(|o| o.estimate).collect();
            assert_eq!(got_est, want, "{}", algo.name());
        }
    }

    /// Mean |vertical error| over epochs >= 300 of every UAV, with or
    /// without the height aid.
    fn vertical_error(prep: &Prepared, start: &Start, ds: &Dataset, algo: Algorithm) -> f64 {
        let params = Params::default();
        let truth = ds.truth.as_ref().unwrap();
        let (mut sum, mut n) = (0.0, 0.0);
        run(prep, algo, &params, start, &mut |o| {
            let ep = prep.epochs[o.index].epoch;
            if ep >= 300 {
                let t = truth
                    .iter()
                    .find(|r| r.epoch == ep && r.uav == o.uav)
                    .unwrap();
                sum += (o.estimate.state.pos[2] - t.state.pos[2]).abs();
                n += 1.0;
                if prep.height_on() {
                    let h = o.height.unwrap();
                    assert_eq!(h.dropped, None);
                }
            }
        })
        .unwrap();
        sum / n
    }

    /// `alt.csv` from the truth with a constant offset per UAV and white
    /// noise: the height aid (and only with `set_height(true)`) cuts the
    /// vertical error of DGCC-AKF, D-EKF and dgcc-robust by more than half
    /// on Exp. 1; without `alt.csv` it is an error.
    #[test]
    fn the_height_aid_cuts_the_vertical_error() {
        let mut ds = simulate(Scenario::Exp1, 3, 0, 800).unwrap();
        let mut prep = Prepared::new(&ds, None).unwrap();
        assert!(matches!(
            prep.set_height(true),
            Err(EngineError::NoHeightRows)
        ));
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
        let bias = [3.0, -2.0, 4.0];
        ds.alt = Some(
            ds.truth
                .as_ref()
                .unwrap()
                .iter()
                .map(|r| crate::dataset::AltRow {
                    epoch: r.epoch,
                    t_s: r.t_s,
                    uav: r.uav,
                    u_m: r.state.pos[2]
                        + bias[r.uav]
                        + rng.sample::<f64, _>(rand_distr::StandardNormal),
                    std_m: 1.0,
                })
                .collect(),
        );
        let mut prep = Prepared::new(&ds, None).unwrap();
        let start = Start::from_dataset(&ds, &prep).unwrap();
        for algo in [Algorithm::DgccAkf, Algorithm::DEkf, Algorithm::DgccRobust] {
            let without = vertical_error(&prep, &start, &ds, algo);
            prep.set_height(true).unwrap();
            let with = vertical_error(&prep, &start, &ds, algo);
            prep.set_height(false).unwrap();
            assert!(
                with < 0.5 * without,
                "{algo:?}: {with} m with, {without} m without"
            );
        }
    }

    #[test]
    fn least_squares_start_on_a_dataset_without_init() {
        let mut ds = simulate(Scenario::Exp1, 3, 0, 30).unwrap();
        ds.init = None;
        let prep = Prepared::new(&ds, None).unwrap();
        let start = Start::from_dataset(&ds, &prep).unwrap();
        assert_eq!(start.source, StartSource::LeastSquares);
        let mut n = 0;
        run(
            &prep,
            Algorithm::DEkf,
            &Params::default(),
            &start,
            &mut |o| {
                assert!(prep.epochs[o.index].epoch >= start.epoch);
                n += 1;
            },
        )
        .unwrap();
        assert_eq!(n, 3 * (30 - start.epoch as usize));
    }

    /// A station, reference or UAV outside the dataset is an error: the
    /// engine no longer maps an unknown station to index 0.
    #[test]
    fn rows_outside_the_dataset_are_errors() {
        let ds = simulate(Scenario::Exp1, 3, 0, 5).unwrap();
        let mut bad = ds.clone();
        bad.ub[3].station = 99;
        let (epoch, uav) = (bad.ub[3].epoch, bad.ub[3].uav);
        assert!(matches!(
            Prepared::new(&bad, None),
            Err(EngineError::UnknownStation { epoch: e, uav: u, station: 99 }) if (e, u) == (epoch, uav)
        ));
        let mut bad = ds.clone();
        bad.site.reference = 77;
        assert!(matches!(
            Prepared::new(&bad, None),
            Err(EngineError::UnknownReference(77))
        ));
        let mut uu = ds.uu.clone();
        uu[0].uav = 3;
        assert!(matches!(
            Prepared::new(&ds, Some(&uu)),
            Err(EngineError::UnknownUav {
                uav: 3,
                uavs: 3,
                ..
            })
        ));
        assert!(Prepared::new(&ds, None).is_ok());
    }

    fn untag(ds: &mut Dataset) {
        ds.ub.iter_mut().for_each(|r| r.t_meas_s = None);
        ds.uu.iter_mut().for_each(|r| r.t_meas_s = None);
    }

    /// A row's `t_meas_s` becomes `dt_s = t_meas_s - t_s`; a row without
    /// one has `dt_s` exactly 0; [`TimeTags::Ignore`] zeroes them all and
    /// keeps the ranges.
    #[test]
    fn time_tags_become_offsets_from_the_epoch() {
        let mut ds = simulate(Scenario::Exp1, 3, 0, 5).unwrap();
        untag(&mut ds);
        let ib = ds.ub.iter().position(|r| r.epoch == 2).unwrap();
        let iu = ds.uu.iter().position(|r| r.epoch == 2).unwrap();
        ds.ub[ib].t_meas_s = Some(ds.ub[ib].t_s + 0.025);
        ds.uu[iu].t_meas_s = Some(ds.uu[iu].t_s - 0.04);
        let prep = Prepared::new(&ds, None).unwrap();
        assert_eq!(prep.time_tags, TimeTags::Use);
        let e = prep.epochs.iter().position(|p| p.epoch == 2).unwrap();
        let (b, u) = (&ds.ub[ib], &ds.uu[iu]);
        let st = station_index(&prep.station_ids, b.station).unwrap();
        let got_b = prep.ub(e, b.uav).iter().find(|o| o.station == st).unwrap();
        assert_eq!(got_b.dt_s, b.t_meas() - b.t_s);
        assert!((got_b.dt_s - 0.025).abs() < 1e-15, "{}", got_b.dt_s);
        let got_u = prep.uu(e, u.uav).iter().find(|o| o.peer == u.peer).unwrap();
        assert!((got_u.dt_s + 0.04).abs() < 1e-15, "{}", got_u.dt_s);
        let ignored = Prepared::with_time_tags(&ds, None, TimeTags::Ignore).unwrap();
        assert_eq!(ignored.time_tags, TimeTags::Ignore);
        let mut tagged = 0;
        for e in 0..prep.epochs.len() {
            for uav in 0..3 {
                let (a, z) = (prep.ub(e, uav), ignored.ub(e, uav));
                assert_eq!(a.len(), z.len());
                for (a, z) in a.iter().zip(z) {
                    assert_eq!((a.station, a.range_m), (z.station, z.range_m));
                    assert_eq!(z.dt_s.to_bits(), 0);
                    tagged += usize::from(a.dt_s.to_bits() != 0);
                }
                let (a, z) = (prep.uu(e, uav), ignored.uu(e, uav));
                assert_eq!(a.len(), z.len());
                for (a, z) in a.iter().zip(z) {
                    assert_eq!((a.peer, a.range_m), (z.peer, z.range_m));
                    assert_eq!(z.dt_s.to_bits(), 0);
                    tagged += usize::from(a.dt_s.to_bits() != 0);
                }
            }
        }
        assert_eq!(tagged, 2);
    }

    /// Ranges taken at the epoch but tagged 50 ms late: with the tags the
    /// filter places each UAV where it was 50 ms before the ranges, i.e.
    /// `v * 0.05` (4.5 m at 90 m/s) behind the untagged estimate; ignoring
    /// the tags gives the untagged run bit for bit.
    #[test]
    fn ignoring_the_tags_runs_the_untagged_dataset() {
        let mut ds = simulate(Scenario::Exp1, 5, 0, 60).unwrap();
        untag(&mut ds);
        let estimates = |prep: &Prepared| {
            let start = Start::from_dataset(&ds, prep).unwrap();
            let mut out = Vec::new();
            run(
                prep,
                Algorithm::DgccAkf,
                &Params::default(),
                &start,
                &mut |o| out.push(o.estimate),
            )
            .unwrap();
            out
        };
        let untagged = estimates(&Prepared::new(&ds, None).unwrap());
        let mut late = ds.clone();
        late.ub
            .iter_mut()
            .for_each(|r| r.t_meas_s = Some(r.t_s + 0.05));
        late.uu
            .iter_mut()
            .for_each(|r| r.t_meas_s = Some(r.t_s + 0.05));
        let ignored = {
            let prep = Prepared::with_time_tags(&late, None, TimeTags::Ignore).unwrap();
            estimates(&prep)
        };
        assert_eq!(ignored, untagged);
        let used = estimates(&Prepared::new(&late, None).unwrap());
        // Over the last 30 epochs, the along-track offset of the tagged
        // estimate behind the untagged one, against |v| * 0.05 s (measured
        // 4.78 m against 4.55 m: the filter's velocity absorbs part of it).
        let (mut along, mut want, mut n) = (0.0, 0.0, 0.0);
        for (a, b) in untagged.iter().zip(&used).skip(30 * 3) {
            let v = a.state.vel;
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            along += (0..3)
                .map(|k| (a.state.pos[k] - b.state.pos[k]) * v[k] / speed)
                .sum::<f64>();
            want += speed * 0.05;
            n += 1.0;
        }
        let (along, want) = (along / n, want / n);
        println!("along-track offset {along:.3} m, |v| * 0.05 s = {want:.3} m");
        assert!((want - 4.5).abs() < 0.5, "{want}");
        assert!((along - want).abs() < 0.1 * want, "{along} vs {want}");
    }
}
