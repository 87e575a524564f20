//! The in-memory form of a docs/formats.md dataset (one directory).
//!
//! Units: metres, seconds, metres per second; positions in the dataset's local
//! ENU frame (spec §1). Ids are 0-based. The reader guarantees every invariant
//! stated on a field; code that builds a `Dataset` by hand (the simulator)
//! must keep them too (`Dataset::validate` checks them).

/// `dataset.toml`: format version, name, rate, UAV count, frame, whether it
/// is a replay, periods and declared faults.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    /// 1, 2 or 3. Version 2 is version 1 plus `[[fault]]` entries; version
    /// 3 is version 2 plus the optional `t_meas_s` column of `ub.csv` and
    /// `uu.csv`. A dataset must carry at least the version of what it uses;
    /// the generators (simulator, slicer) give it the lowest such version
    /// ([`Dataset::lowest_format_version`]), so datasets without faults or
    /// time tags read and write as before, and the writer writes the
    /// version the dataset states. `alt.csv` is an optional file of any
    /// version.
    pub format_version: u32,
    pub name: String,
    /// Epoch rate in Hz (> 0); the nominal epoch period is `1 / rate_hz`.
    pub rate_hz: f64,
    /// Number of UAVs; UAV ids are `0..uavs`.
    pub uavs: usize,
    /// Free text describing the frame.
    pub frame: String,
    /// Whether the dataset is a replay in the sense of spec §9 (recorded
    /// U-B rows; the Monte Carlo redraws the U-U rows), evaluated like the
    /// paper's Tables 6 and 7: its `ub-anomaly` and `uu-fault` for every UAV,
    /// and `dgcc run` writes `tables.md`. `replay` in `dataset.toml`; a file
    /// without the key means [`Meta::replay_by_default`] of its periods.
    pub replay: bool,
    /// Named evaluation periods (half-open epoch windows).
    pub periods: Vec<Period>,
    /// Declared faults (`[[fault]]`, format version 2): which rows carry an
    /// error beyond the nominal noise, where and of what kind. A replay Monte
    /// Carlo regenerates exactly the `injected` U-U faults declared here.
    pub faults: Vec<Fault>,
}

impl Meta {
    /// What a `dataset.toml` without `replay` means: whether `periods` holds
    /// a `first-200s` period (how datasets written before the key marked a
    /// replay). The writer leaves the key out when [`Meta::replay`] equals
    /// this, so such files read and write as before.
    pub fn replay_by_default(periods: &[Period]) -> bool {
        periods
            .iter()
            .any(|p| p.name == super::PeriodName::First200s)
    }

    /// The largest `|t_meas_s - t_s|` a range row may have, s: one nominal
    /// epoch period `1 / rate_hz`, plus [`CROSS_FILE_TIME_TOL_S`] for the
    /// rounding of the two times (`inf` when `1 / rate_hz` overflows).
    ///
    /// Why one period: a logger that gives each epoch the measurement
    /// nearest to it is at most half a period away, one that gives it the
    /// latest measurement before it at most one period; a larger offset is
    /// a measurement of another epoch (or a broken clock).
    ///
    /// [`CROSS_FILE_TIME_TOL_S`]: super::CROSS_FILE_TIME_TOL_S
    pub fn t_meas_limit_s(&self) -> f64 {
        1.0 / self.rate_hz + super::CROSS_FILE_TIME_TOL_S
    }
}

/// The `format_version`s the reader knows.
pub const FORMAT_VERSIONS: [u32; 3] = [1, 2, 3];
/// The first format version with `[[fault]]` entries.
pub const FAULTS_FORMAT_VERSION: u32 = 2;
/// The first format version with `t_meas_s` columns in `ub.csv` / `uu.csv`.
pub const TIME_TAGS_FORMAT_VERSION: u32 = 3;

/// A declared fault: the rows it hits (`target`), in which epochs
/// (`epochs`, ascending, non-overlapping half-open windows), how (`kind`),
/// and whether the dataset's rows carry it (`status`).
///
/// A row is *targeted* when it is a row of `target` at an epoch inside one of
/// the windows; it is *faulty* when the kind adds an error to it at that
/// epoch (every targeted row, except for [`FaultKind::Flaky`], whose
/// good blocks are not faulty). Faults on the same row add up.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    pub target: FaultTarget,
    /// Half-open epoch windows `[start, end)`, ascending and non-overlapping
    /// (`end` of one <= `start` of the next). They describe the injection and
    /// may extend beyond the dataset's epochs (e.g. in a slice): a ramp or a
    /// burst pattern is counted from the window's own start.
    pub epochs: Vec<[u32; 2]>,
    pub kind: FaultKind,
    pub status: FaultStatus,
}

impl Fault {
    /// The window of [`Fault::epochs`] that holds `epoch`, if any.
    pub fn window_at(&self, epoch: u32) -> Option<[u32; 2]> {
        self.epochs
            .iter()
            .copied()
            .find(|w| epoch >= w[0] && epoch < w[1])
    }
}

/// The rows a [`Fault`] hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaultTarget {
    /// The range from UAV `uav` to station `station` (`rows = "ub"`). A fault
    /// on the reference station's range enters every single difference of
    /// that UAV.
    Ub { uav: usize, station: usize },
    /// UAV `uav`'s own copy of its U-U link to `peer` (`rows = "uu"`), or of
    /// its links to every peer when `peer` is `None`. The peer's copy of the
    /// same link is its own row: "both copies of one link" is two faults,
    /// `uav i -> peer j` and `uav j -> peer i`.
    Uu { uav: usize, peer: Option<usize> },
}

impl FaultTarget {
    /// The UAV whose rows are hit.
    pub fn uav(&self) -> usize {
        match *self {
            FaultTarget::Ub { uav, .. } | FaultTarget::Uu { uav, .. } => uav,
        }
    }

    /// Whether the U-B row (uav, station) is one of the target's rows.
    pub fn hits_ub(&self, uav: usize, station: usize) -> bool {
        *self == FaultTarget::Ub { uav, station }
    }

    /// Whether the U-U row (uav, peer) is one of the target's rows.
    pub fn hits_uu(&self, uav: usize, peer: usize) -> bool {
        matches!(*self, FaultTarget::Uu { uav: u, peer: p } if u == uav && p.is_none_or(|p| p == peer))
    }
}

/// What a fault adds to a faulty row (on top of the row's nominal noise),
/// metres. The random parts are drawn by the simulator from their own
/// streams (`sim::rng`), keyed by the Monte Carlo `(seed, run)`.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultKind {
    /// The paper's fault (spec §9), `kind = "composite"`.
    Composite(CompositeFault),
    /// A constant offset `offset_m` in every targeted epoch, `kind = "step"`.
    Step { offset_m: f64 },
    /// A long NLOS-like episode, `kind = "nlos"`.
    Nlos(NlosFault),
    /// Intermittent large errors, `kind = "flaky"`.
    Flaky(FlakyFault),
    /// An error that is in the recorded data and that no generator makes or
    /// removes (the replay's natural U-B anomaly), `kind = "recorded"`: the
    /// declaration only says which rows are faulty (every targeted row).
    Recorded,
}

impl FaultKind {
    /// The `kind` string of `dataset.toml`.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::Composite(_) => "composite",
            FaultKind::Step { .. } => "step",
            FaultKind::Nlos(_) => "nlos",
            FaultKind::Flaky(_) => "flaky",
            FaultKind::Recorded => "recorded",
        }
    }
}

/// The paper's composite fault (spec §9): with `w` the epoch offset inside a
/// window of length `W`, a bias `bias_max_m * min(1, w / (W/2))` (the ramp
/// restarts in each window), plus N(0, `sigma_m`^2), plus `outlier_m` with
/// probability `outlier_prob`; noise and outlier drawn independently per
/// range and epoch. `Default` is the paper's: 2 m, 8 m, 0.05, +20 m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompositeFault {
    /// Final bias of the ramp, metres (2).
    pub bias_max_m: f64,
    /// Standard deviation of the extra Gaussian noise, metres (8).
    pub sigma_m: f64,
    /// Probability of an outlier per range and epoch (0.05).
    pub outlier_prob: f64,
    /// Outlier size, metres, added (+20).
    pub outlier_m: f64,
}

impl Default for CompositeFault {
    fn default() -> Self {
        Self {
            bias_max_m: 2.0,
            sigma_m: 8.0,
            outlier_prob: 0.05,
            outlier_m: 20.0,
        }
    }
}

/// A long NLOS-like episode: a slowly varying positive bias
/// `b(k) = mid + half * s(k)` with `mid = (bias_min_m + bias_max_m) / 2`,
/// `half = (bias_max_m - bias_min_m) / 2` and
/// `s(k) = sum_j a_j sin(2 pi k / P_j + phi_j) / sum_j a_j` in [-1, 1]
/// (a band-limited process: periods `P_j = periods_epochs[j]` epochs,
/// weights `a_j = P_j / P_0`, so each component has the same peak slope;
/// phases `phi_j` uniform in [0, 2 pi) per (seed, run, row); `k` the absolute
/// epoch), so `b` stays in [`bias_min_m`, `bias_max_m`]; plus, with
/// probability `spike_prob` per epoch, a spike of `spike_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct NlosFault {
    /// Lowest bias, metres (>= 0).
    pub bias_min_m: f64,
    /// Highest bias, metres (>= `bias_min_m`).
    pub bias_max_m: f64,
    /// Periods of the bias components, epochs (1 to 8 of them, each >= 1).
    pub periods_epochs: Vec<u32>,
    /// Probability of a spike per epoch, [0, 1].
    pub spike_prob: f64,
    /// Spike size, metres, added to the bias.
    pub spike_m: f64,
}

/// Intermittent errors: each window is cut into consecutive blocks of
/// `burst_epochs` epochs from its start; a block is bad with probability
/// `prob` (drawn per block and (seed, run)), and every epoch of a bad block
/// gets `error_m`. The rows of a good block are not faulty. For U-U rows the
/// draw belongs to the unordered link {uav, peer}, so both copies of a link,
/// when both are targeted, go bad in the same blocks (the link is flaky).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlakyFault {
    /// Probability that a block is bad, [0, 1] (the expected fraction of
    /// faulty epochs).
    pub prob: f64,
    /// Error of a bad epoch, metres.
    pub error_m: f64,
    /// Block length, epochs (>= 1; 1: independent epochs).
    pub burst_epochs: u32,
}

/// Whether a dataset's rows carry a declared fault (spec §11 twins).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FaultStatus {
    /// The rows carry the fault (`status = "injected"`, the default).
    #[default]
    Injected,
    /// The fault-free twin: the rows are as without the fault
    /// (`status = "absent"`).
    Absent,
    /// Clairvoyant exclusion: the faulty rows are removed from the dataset
    /// (`status = "dropped"`).
    Dropped,
}

impl FaultStatus {
    /// The `status` string of `dataset.toml`.
    pub fn name(self) -> &'static str {
        match self {
            FaultStatus::Injected => "injected",
            FaultStatus::Absent => "absent",
            FaultStatus::Dropped => "dropped",
        }
    }
}

/// A named evaluation period: half-open epoch windows `[start, end)`, for one UAV or all.
#[derive(Clone, Debug, PartialEq)]
pub struct Period {
    /// The period's name (`name` in `dataset.toml`).
    pub name: super::PeriodName,
    /// `None`: the period applies to every UAV.
    pub uav: Option<usize>,
    pub epochs: Vec<[u32; 2]>,
}

/// One base station (pseudolite) in the local ENU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Station {
    pub id: usize,
    /// East, north, up in metres.
    pub enu: [f64; 3],
}

/// The site: stations sorted by ascending id, exactly one designated reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    pub stations: Vec<Station>,
    /// Id (not index) of the designated reference station.
    pub reference: usize,
    /// When the site was read from `site_geodetic.csv`: the WGS-84 origin
    /// (lat_deg, lon_deg, h_m) of the ENU frame (the reference station).
    pub geodetic_origin: Option<[f64; 3]>,
}

/// A U-B range row of `ub.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UbRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub station: usize,
    /// Corrected range in metres (finite, > 0).
    pub range_m: f64,
    /// The range's own measurement time, s (`t_meas_s`, format version 3);
    /// `None`: taken at `t_s`.
    pub t_meas_s: Option<f64>,
}

/// A U-U range row of `uu.csv`: the copy UAV `uav` holds of its link to `peer`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UuRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub peer: usize,
    /// Two-way range in metres (finite, > 0).
    pub range_m: f64,
    /// The range's own measurement time, s (`t_meas_s`, format version 3);
    /// `None`: taken at `t_s`.
    pub t_meas_s: Option<f64>,
}

impl UbRow {
    /// The measurement time: `t_meas_s`, or `t_s` without it.
    pub fn t_meas(&self) -> f64 {
        self.t_meas_s.unwrap_or(self.t_s)
    }
}

impl UuRow {
    /// The measurement time: `t_meas_s`, or `t_s` without it.
    pub fn t_meas(&self) -> f64 {
        self.t_meas_s.unwrap_or(self.t_s)
    }
}

/// An `alt.csv` row: a height observation of UAV `uav` (barometer, radar or
/// laser altimeter) at epoch `epoch`, in the site frame (the `u` axis of
/// the ENU positions, metres above the frame's origin). `std_m` is the
/// observation's own a-priori standard deviation; a slowly varying bias
/// (a barometer's) need not be in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AltRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    /// Observed height `u`, m (finite).
    pub u_m: f64,
    /// Its a-priori standard deviation, m (finite, > 0).
    pub std_m: f64,
}

/// Position and velocity of one UAV (ENU, m and m/s): the core's type in
/// `f64`, so a dataset's states go to the filters without conversion.
pub type Kinematic = dgcc_core::Kinematic<f64>;

/// A `truth.csv` row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub state: Kinematic,
}

/// A whole dataset. Rows are sorted by (epoch, uav, station|peer); epochs ascend.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub meta: Meta,
    pub site: Site,
    pub ub: Vec<UbRow>,
    pub uu: Vec<UuRow>,
    /// `init.csv`, indexed by UAV id, when present.
    pub init: Option<Vec<Kinematic>>,
    /// `truth.csv`, when present.
    pub truth: Option<Vec<TruthRow>>,
    /// `alt.csv`, when present: sorted by (epoch, uav), at most one row per
    /// UAV and epoch.
    pub alt: Option<Vec<AltRow>>,
}

impl Dataset {
    /// The dataset of its first `uavs` UAVs only: their rows, start, truth,
    /// heights and per-UAV periods, the U-U rows among them (the same
    /// flight without the others, e.g. to compare a swarm that lost a
    /// member with one that never had it).
    pub fn first_uavs(&self, uavs: usize) -> Dataset {
        let mut d = self.clone();
        d.meta.uavs = uavs.min(self.meta.uavs);
        d.meta.periods.retain(|p| p.uav.is_none_or(|u| u < uavs));
        d.ub.retain(|r| r.uav < uavs);
        d.uu.retain(|r| r.uav < uavs && r.peer < uavs);
        d.init = d.init.map(|i| i[..d.meta.uavs].to_vec());
        d.alt = d
            .alt
            .map(|a| a.into_iter().filter(|r| r.uav < uavs).collect());
        d.truth = d
            .truth
            .map(|t| t.into_iter().filter(|r| r.uav < uavs).collect());
        d
    }

    /// The lowest format version that holds the dataset's content:
    /// [`TIME_TAGS_FORMAT_VERSION`] when a U-B or U-U row has `t_meas_s`,
    /// else [`FAULTS_FORMAT_VERSION`] when it declares a fault, else 1
    /// (`alt.csv` needs no version). What the simulator and the slicer
    /// write; [`Dataset::validate`] refuses a `format_version` below it.
    pub fn lowest_format_version(&self) -> u32 {
        let tags = self.ub.iter().any(|r| r.t_meas_s.is_some())
            || self.uu.iter().any(|r| r.t_meas_s.is_some());
        if tags {
            TIME_TAGS_FORMAT_VERSION
        } else if !self.meta.faults.is_empty() {
            FAULTS_FORMAT_VERSION
        } else {
            1
        }
    }
}
