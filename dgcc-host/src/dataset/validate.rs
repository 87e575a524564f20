//! The docs/formats.md rules, shared by the reader (locations in the file) and
//! [`Dataset::validate`] (locations as [`write_dataset`](super::write_dataset)
//! would write them).
//!
//! Time rule \[choice\]: within one file, every row of an epoch has the same
//! `t_s` (bit-exact); across files (ub, uu, truth, alt) the `t_s` of an epoch
//! may differ by at most [`CROSS_FILE_TIME_TOL_S`] (different writers may
//! round differently). Over all files, `t_s` strictly increases with the
//! epoch. A range's own time tag `t_meas_s` (format version 3) lies within
//! [`Meta::t_meas_limit_s`] of its row's `t_s`.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use super::PeriodName;
use super::error::{DatasetError, Location};
use super::model::{
    AltRow, Dataset, FAULTS_FORMAT_VERSION, FORMAT_VERSIONS, Fault, FaultKind, FaultTarget,
    Kinematic, Meta, Site, TIME_TAGS_FORMAT_VERSION, TruthRow, UbRow, UuRow,
};

/// Most UAVs a dataset may declare (a guard against absurd allocations; the
/// filter's state has `6 * uavs` entries).
pub const MAX_UAVS: usize = 4096;

/// Largest difference, in seconds, between the `t_s` two files give one epoch.
pub const CROSS_FILE_TIME_TOL_S: f64 = 1e-6;

pub(super) const SITE_CSV: &str = "site.csv";
pub(super) const SITE_GEODETIC_CSV: &str = "site_geodetic.csv";
pub(super) const UB_CSV: &str = "ub.csv";
pub(super) const UU_CSV: &str = "uu.csv";
pub(super) const INIT_CSV: &str = "init.csv";
pub(super) const TRUTH_CSV: &str = "truth.csv";
pub(super) const ALT_CSV: &str = "alt.csv";
pub(super) const DATASET_TOML: &str = "dataset.toml";

pub(super) const SITE_COLS: &[&str] = &["station", "e_m", "n_m", "u_m", "reference"];
pub(super) const SITE_GEODETIC_COLS: &[&str] =
    &["station", "lat_deg", "lon_deg", "h_m", "reference"];
/// `ub.csv`: five required columns, then the optional `t_meas_s`
/// ([`RANGE_REQUIRED`]).
pub(super) const UB_COLS: &[&str] = &["epoch", "t_s", "uav", "station", "range_m", "t_meas_s"];
/// `uu.csv`: as `ub.csv`, `peer` for `station`.
pub(super) const UU_COLS: &[&str] = &["epoch", "t_s", "uav", "peer", "range_m", "t_meas_s"];
/// The required columns of `ub.csv` and `uu.csv` (the first five of
/// [`UB_COLS`] / [`UU_COLS`]); the sixth, `t_meas_s`, is optional.
pub(super) const RANGE_REQUIRED: usize = 5;
/// Documented column of `t_meas_s` in `ub.csv` and `uu.csv`.
pub(super) const T_MEAS_DOC: usize = 5;
pub(super) const ALT_COLS: &[&str] = &["epoch", "t_s", "uav", "u_m", "std_m"];
pub(super) const INIT_COLS: &[&str] = &["uav", "e_m", "n_m", "u_m", "ve_mps", "vn_mps", "vu_mps"];
pub(super) const TRUTH_COLS: &[&str] = &[
    "epoch", "t_s", "uav", "e_m", "n_m", "u_m", "ve_mps", "vn_mps", "vu_mps",
];

/// Locates the fields of one row: its file and line, and the file column of
/// each documented column (`map[doc]` is the 0-based file index; `None`: the
/// documented order).
#[derive(Clone, Copy, Debug)]
pub(super) struct At<'a> {
    pub file: &'static str,
    pub line: usize,
    pub names: &'static [&'static str],
    pub map: Option<&'a [usize]>,
}

impl At<'_> {
    /// The row as written by the writer: line `index + 2`, documented columns.
    pub fn written(file: &'static str, index: usize, names: &'static [&'static str]) -> Self {
        At {
            file,
            line: index + 2,
            names,
            map: None,
        }
    }

    /// The location of documented column `doc` (its documented place when
    /// the file does not have that optional column).
    pub fn col(&self, doc: usize) -> Location {
        let index = match self.map {
            Some(m) if m[doc] != usize::MAX => m[doc],
            _ => doc,
        } + 1;
        Location::field(self.file, self.line, index, self.names[doc])
    }

    /// The location of the whole line.
    pub fn line(&self) -> Location {
        Location::line(self.file, self.line)
    }
}

pub(super) fn value_error(loc: Location, expected: &str, found: impl ToString) -> DatasetError {
    DatasetError::Value {
        loc: Box::new(loc),
        expected: expected.to_owned(),
        found: found.to_string(),
    }
}

pub(super) fn invalid(loc: Location, message: impl Into<String>) -> DatasetError {
    DatasetError::Invalid {
        loc: Box::new(loc),
        message: message.into(),
    }
}

/// A finite number in documented column `doc`.
pub(super) fn check_finite(x: f64, at: &At, doc: usize) -> Result<(), DatasetError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(value_error(at.col(doc), "a finite number", x))
    }
}

/// A positive finite range in documented column `doc`.
pub(super) fn check_range(x: f64, at: &At, doc: usize) -> Result<(), DatasetError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(value_error(at.col(doc), "a positive finite number", x))
    }
}

/// A UAV id below `uavs`.
pub(super) fn check_uav(id: usize, uavs: usize, at: &At, doc: usize) -> Result<(), DatasetError> {
    if id < uavs {
        Ok(())
    } else {
        Err(DatasetError::UnknownUav {
            loc: at.col(doc).into(),
            id,
            uavs,
        })
    }
}

/// The station ids of a site, for look-ups and messages.
#[derive(Debug)]
pub(super) struct StationIds(pub BTreeSet<usize>);

impl StationIds {
    pub fn of(site: &Site) -> Self {
        StationIds(site.stations.iter().map(|s| s.id).collect())
    }

    pub fn check(&self, id: usize, at: &At, doc: usize) -> Result<(), DatasetError> {
        if self.0.contains(&id) {
            return Ok(());
        }
        let known = self
            .0
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(", ");
        Err(DatasetError::UnknownStation {
            loc: at.col(doc).into(),
            id,
            known,
        })
    }
}

/// The `t_s` of every epoch seen so far, over all files.
#[derive(Debug, Default)]
pub(super) struct Clock {
    epochs: BTreeMap<u32, (f64, &'static str, usize)>,
}

impl Clock {
    /// Checks `t_s` (documented column `doc`) of a row of `epoch`.
    pub fn check(&mut self, epoch: u32, t_s: f64, at: &At, doc: usize) -> Result<(), DatasetError> {
        check_finite(t_s, at, doc)?;
        let time_error = |message: String| DatasetError::Time {
            loc: at.col(doc).into(),
            message,
        };
        if let Some(&(t0, file0, line0)) = self.epochs.get(&epoch) {
            let same = if file0 == at.file {
                t0 == t_s
            } else {
                (t0 - t_s).abs() <= CROSS_FILE_TIME_TOL_S
            };
            return if same {
                Ok(())
            } else {
                Err(time_error(format!(
                    "expected t_s {t0} for epoch {epoch} (as given at {file0}:{line0}), found {t_s}"
                )))
            };
        }
        if let Some((&e, &(t, f, l))) = self.epochs.range(..epoch).next_back()
            && t_s <= t
        {
            return Err(time_error(format!(
                "t_s must increase with the epoch: expected t_s > {t} (epoch {e} at {f}:{l}) for epoch {epoch}, found {t_s}"
            )));
        }
        if let Some((&e, &(t, f, l))) = self.epochs.range(epoch.saturating_add(1)..).next()
            && t_s >= t
        {
            return Err(time_error(format!(
                "t_s must increase with the epoch: expected t_s < {t} (epoch {e} at {f}:{l}) for epoch {epoch}, found {t_s}"
            )));
        }
        self.epochs.insert(epoch, (t_s, at.file, at.line));
        Ok(())
    }
}

/// What the second key of a row names (for duplicate messages).
#[derive(Clone, Copy, Debug)]
pub(super) enum KeyKind {
    Station,
    Peer,
    /// Truth and alt rows: one per UAV and epoch.
    None,
}

/// Ascending epochs and one row per key and epoch, within one file.
#[derive(Debug)]
pub(super) struct Links {
    kind: KeyKind,
    epoch: Option<u32>,
    seen: HashMap<(usize, usize), usize>,
}

impl Links {
    pub fn new(kind: KeyKind) -> Self {
        Links {
            kind,
            epoch: None,
            seen: HashMap::new(),
        }
    }

    /// `epoch_doc`: documented column of the epoch; `key_doc`: of the last key
    /// column (where a duplicate is reported).
    pub fn check(
        &mut self,
        epoch: u32,
        key: (usize, usize),
        at: &At,
        epoch_doc: usize,
        key_doc: usize,
    ) -> Result<(), DatasetError> {
        if let Some(previous) = self.epoch {
            if epoch < previous {
                return Err(DatasetError::EpochBackwards {
                    loc: at.col(epoch_doc).into(),
                    previous,
                    found: epoch,
                });
            }
            if epoch > previous {
                self.seen.clear();
            }
        }
        self.epoch = Some(epoch);
        if let Some(&first_line) = self.seen.get(&key) {
            let what = match self.kind {
                KeyKind::Station => format!("epoch {epoch}, uav {}, station {}", key.0, key.1),
                KeyKind::Peer => format!("epoch {epoch}, uav {}, peer {}", key.0, key.1),
                KeyKind::None => format!("epoch {epoch}, uav {}", key.0),
            };
            return Err(DatasetError::Duplicate {
                loc: at.col(key_doc).into(),
                what,
                first_line,
            });
        }
        self.seen.insert(key, at.line);
        Ok(())
    }
}

/// A range's time tag (documented column [`T_MEAS_DOC`]): finite and within
/// `limit_s` ([`Meta::t_meas_limit_s`]) of its row's `t_s`.
pub(super) fn check_t_meas(
    t_meas: Option<f64>,
    t_s: f64,
    limit_s: f64,
    at: &At,
) -> Result<(), DatasetError> {
    let Some(t) = t_meas else {
        return Ok(());
    };
    check_finite(t, at, T_MEAS_DOC)?;
    if (t - t_s).abs() <= limit_s {
        Ok(())
    } else {
        Err(DatasetError::Time {
            loc: at.col(T_MEAS_DOC).into(),
            message: format!(
                "expected t_meas_s within {limit_s} s (one epoch period 1 / rate_hz, plus {CROSS_FILE_TIME_TOL_S} s) of the row's t_s {t_s}, found {t}"
            ),
        })
    }
}

/// The rules of one `ub.csv` row; `t_meas_limit_s` is [`Meta::t_meas_limit_s`].
pub(super) fn check_ub_row(
    r: &UbRow,
    at: &At,
    uavs: usize,
    stations: &StationIds,
    t_meas_limit_s: f64,
    clock: &mut Clock,
    links: &mut Links,
) -> Result<(), DatasetError> {
    links.check(r.epoch, (r.uav, r.station), at, 0, 3)?;
    clock.check(r.epoch, r.t_s, at, 1)?;
    check_uav(r.uav, uavs, at, 2)?;
    stations.check(r.station, at, 3)?;
    check_range(r.range_m, at, 4)?;
    check_t_meas(r.t_meas_s, r.t_s, t_meas_limit_s, at)
}

/// The rules of one `uu.csv` row; `t_meas_limit_s` is [`Meta::t_meas_limit_s`].
pub(super) fn check_uu_row(
    r: &UuRow,
    at: &At,
    uavs: usize,
    t_meas_limit_s: f64,
    clock: &mut Clock,
    links: &mut Links,
) -> Result<(), DatasetError> {
    links.check(r.epoch, (r.uav, r.peer), at, 0, 3)?;
    clock.check(r.epoch, r.t_s, at, 1)?;
    check_uav(r.uav, uavs, at, 2)?;
    check_uav(r.peer, uavs, at, 3)?;
    if r.peer == r.uav {
        return Err(value_error(
            at.col(3),
            &format!("a peer other than the row's uav {}", r.uav),
            r.peer,
        ));
    }
    check_range(r.range_m, at, 4)?;
    check_t_meas(r.t_meas_s, r.t_s, t_meas_limit_s, at)
}

/// A file with `t_meas_s` needs format version [`TIME_TAGS_FORMAT_VERSION`];
/// `loc` is where the time tags are (the header column, or the first row
/// that has one).
pub(super) fn check_time_tags_version(meta: &Meta, loc: Location) -> Result<(), DatasetError> {
    if meta.format_version >= TIME_TAGS_FORMAT_VERSION {
        return Ok(());
    }
    Err(invalid(
        loc,
        format!(
            "t_meas_s needs format_version = {TIME_TAGS_FORMAT_VERSION}, found format_version = {}",
            meta.format_version
        ),
    ))
}

/// The rules of one `alt.csv` row: at most one row per (epoch, uav), the
/// time rule, a known UAV, a finite height and a positive finite std.
pub(super) fn check_alt_row(
    r: &AltRow,
    at: &At,
    uavs: usize,
    clock: &mut Clock,
    links: &mut Links,
) -> Result<(), DatasetError> {
    links.check(r.epoch, (r.uav, 0), at, 0, 2)?;
    clock.check(r.epoch, r.t_s, at, 1)?;
    check_uav(r.uav, uavs, at, 2)?;
    check_finite(r.u_m, at, 3)?;
    check_range(r.std_m, at, 4)
}

/// The six finite numbers of a position and velocity, from documented column `first`.
pub(super) fn check_kinematic(k: &Kinematic, at: &At, first: usize) -> Result<(), DatasetError> {
    for (i, x) in k.pos.iter().chain(k.vel.iter()).enumerate() {
        check_finite(*x, at, first + i)?;
    }
    Ok(())
}

/// The rules of one `truth.csv` row.
pub(super) fn check_truth_row(
    r: &TruthRow,
    at: &At,
    uavs: usize,
    clock: &mut Clock,
    links: &mut Links,
) -> Result<(), DatasetError> {
    links.check(r.epoch, (r.uav, 0), at, 0, 2)?;
    clock.check(r.epoch, r.t_s, at, 1)?;
    check_uav(r.uav, uavs, at, 2)?;
    check_kinematic(&r.state, at, 3)
}

/// Which `dataset.toml` item a meta rule is about.
#[derive(Clone, Copy, Debug)]
pub(super) enum MetaKey {
    FormatVersion,
    RateHz,
    Uavs,
    Period(usize),
    PeriodUav(usize),
    PeriodEpochs(usize),
    /// `[[fault]]` number `i` (0-based), as a whole.
    Fault(usize),
    FaultUav(usize),
    FaultStation(usize),
    FaultPeer(usize),
    FaultEpochs(usize),
    /// A kind parameter of fault `i`, by its key name (e.g. `sigma_m`).
    FaultParam(usize, &'static str),
}

impl MetaKey {
    pub fn name(self) -> String {
        match self {
            MetaKey::FormatVersion => "format_version".into(),
            MetaKey::RateHz => "rate_hz".into(),
            MetaKey::Uavs => "uavs".into(),
            MetaKey::Period(i) => format!("period[{i}]"),
            MetaKey::PeriodUav(i) => format!("period[{i}].uav"),
            MetaKey::PeriodEpochs(i) => format!("period[{i}].epochs"),
            MetaKey::Fault(i) => format!("fault[{i}]"),
            MetaKey::FaultUav(i) => format!("fault[{i}].uav"),
            MetaKey::FaultStation(i) => format!("fault[{i}].station"),
            MetaKey::FaultPeer(i) => format!("fault[{i}].peer"),
            MetaKey::FaultEpochs(i) => format!("fault[{i}].epochs"),
            MetaKey::FaultParam(i, key) => format!("fault[{i}].{key}"),
        }
    }
}

/// The rules of `dataset.toml`; `locate` maps an item to its location.
pub(super) fn check_meta(
    meta: &Meta,
    locate: &dyn Fn(MetaKey) -> Location,
) -> Result<(), DatasetError> {
    if !FORMAT_VERSIONS.contains(&meta.format_version) {
        return Err(DatasetError::FormatVersion {
            loc: locate(MetaKey::FormatVersion).into(),
            found: meta.format_version.to_string(),
        });
    }
    if !(meta.rate_hz.is_finite() && meta.rate_hz > 0.0) {
        return Err(value_error(
            locate(MetaKey::RateHz),
            "a positive finite rate in Hz",
            meta.rate_hz,
        ));
    }
    if meta.uavs == 0 || meta.uavs > MAX_UAVS {
        return Err(value_error(
            locate(MetaKey::Uavs),
            &format!("a number of UAVs in 1..={MAX_UAVS}"),
            meta.uavs,
        ));
    }
    let mut names: HashMap<(&PeriodName, Option<usize>), usize> = HashMap::new();
    for (i, p) in meta.periods.iter().enumerate() {
        if let Some(uav) = p.uav
            && uav >= meta.uavs
        {
            return Err(DatasetError::UnknownUav {
                loc: locate(MetaKey::PeriodUav(i)).into(),
                id: uav,
                uavs: meta.uavs,
            });
        }
        for w in &p.epochs {
            if w[0] >= w[1] {
                return Err(value_error(
                    locate(MetaKey::PeriodEpochs(i)),
                    "non-empty half-open windows [start, end) with start < end",
                    format!("[{}, {}]", w[0], w[1]),
                ));
            }
        }
        if let Some(first) = names.insert((&p.name, p.uav), i) {
            return Err(invalid(
                locate(MetaKey::Period(i)),
                format!(
                    "expected one period per name and uav, found \"{}\" for {} again (first as period[{first}])",
                    p.name,
                    p.uav.map_or("all UAVs".to_owned(), |u| format!("uav {u}")),
                ),
            ));
        }
    }
    if !meta.faults.is_empty() && meta.format_version < FAULTS_FORMAT_VERSION {
        return Err(invalid(
            locate(MetaKey::Fault(0)),
            format!(
                "[[fault]] entries need format_version = {FAULTS_FORMAT_VERSION}, found format_version = {}",
                meta.format_version
            ),
        ));
    }
    for (i, f) in meta.faults.iter().enumerate() {
        check_fault(f, i, meta.uavs, locate)?;
    }
    Ok(())
}

/// The rules of one `[[fault]]` (except that its station is in the site:
/// [`check_fault_stations`]).
fn check_fault(
    f: &Fault,
    i: usize,
    uavs: usize,
    locate: &dyn Fn(MetaKey) -> Location,
) -> Result<(), DatasetError> {
    let uav = f.target.uav();
    if uav >= uavs {
        return Err(DatasetError::UnknownUav {
            loc: locate(MetaKey::FaultUav(i)).into(),
            id: uav,
            uavs,
        });
    }
    if let FaultTarget::Uu {
        peer: Some(peer), ..
    } = f.target
    {
        if peer >= uavs {
            return Err(DatasetError::UnknownUav {
                loc: locate(MetaKey::FaultPeer(i)).into(),
                id: peer,
                uavs,
            });
        }
        if peer == uav {
            return Err(value_error(
                locate(MetaKey::FaultPeer(i)),
                &format!("a peer other than the fault's uav {uav}"),
                peer,
            ));
        }
    }
    let windows_ok = !f.epochs.is_empty()
        && f.epochs.iter().all(|w| w[0] < w[1])
        && f.epochs.windows(2).all(|p| p[0][1] <= p[1][0]);
    if !windows_ok {
        let shown: Vec<String> = f
            .epochs
            .iter()
            .map(|w| format!("[{}, {}]", w[0], w[1]))
            .collect();
        return Err(value_error(
            locate(MetaKey::FaultEpochs(i)),
            "one or more non-empty half-open windows [start, end), ascending and not overlapping",
            format!("[{}]", shown.join(", ")),
        ));
    }
    let param = |key: &'static str, ok: bool, expected: &str, v: f64| {
        if ok {
            Ok(())
        } else {
            Err(value_error(
                locate(MetaKey::FaultParam(i, key)),
                expected,
                v,
            ))
        }
    };
    let finite = "a finite number (metres)";
    let prob = "a probability in [0, 1]";
    match &f.kind {
        FaultKind::Composite(c) => {
            param("bias_max_m", c.bias_max_m.is_finite(), finite, c.bias_max_m)?;
            param(
                "sigma_m",
                c.sigma_m.is_finite() && c.sigma_m >= 0.0,
                "a finite standard deviation >= 0 (metres)",
                c.sigma_m,
            )?;
            param(
                "outlier_prob",
                (0.0..=1.0).contains(&c.outlier_prob),
                prob,
                c.outlier_prob,
            )?;
            param("outlier_m", c.outlier_m.is_finite(), finite, c.outlier_m)?;
        }
        FaultKind::Step { offset_m } => param("offset_m", offset_m.is_finite(), finite, *offset_m)?,
        FaultKind::Nlos(n) => {
            param(
                "bias_min_m",
                n.bias_min_m.is_finite() && n.bias_min_m >= 0.0,
                "a finite bias >= 0 (metres)",
                n.bias_min_m,
            )?;
            param(
                "bias_max_m",
                n.bias_max_m.is_finite() && n.bias_max_m >= n.bias_min_m,
                "a finite bias >= bias_min_m (metres)",
                n.bias_max_m,
            )?;
            if n.periods_epochs.is_empty()
                || n.periods_epochs.len() > 8
                || n.periods_epochs.contains(&0)
            {
                return Err(value_error(
                    locate(MetaKey::FaultParam(i, "periods_epochs")),
                    "1 to 8 periods of at least 1 epoch",
                    format!("{:?}", n.periods_epochs),
                ));
            }
            param(
                "spike_prob",
                (0.0..=1.0).contains(&n.spike_prob),
                prob,
                n.spike_prob,
            )?;
            param("spike_m", n.spike_m.is_finite(), finite, n.spike_m)?;
        }
        FaultKind::Flaky(fl) => {
            param("prob", (0.0..=1.0).contains(&fl.prob), prob, fl.prob)?;
            param("error_m", fl.error_m.is_finite(), finite, fl.error_m)?;
            param(
                "burst_epochs",
                fl.burst_epochs >= 1,
                "a block length of at least 1 epoch",
                f64::from(fl.burst_epochs),
            )?;
        }
        FaultKind::Recorded => {}
    }
    Ok(())
}

/// Every U-B fault names a station of the site.
pub(super) fn check_fault_stations(
    meta: &Meta,
    stations: &StationIds,
    locate: &dyn Fn(MetaKey) -> Location,
) -> Result<(), DatasetError> {
    for (i, f) in meta.faults.iter().enumerate() {
        if let FaultTarget::Ub { station, .. } = f.target
            && !stations.0.contains(&station)
        {
            let known = stations
                .0
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ");
            return Err(DatasetError::UnknownStation {
                loc: locate(MetaKey::FaultStation(i)).into(),
                id: station,
                known,
            });
        }
    }
    Ok(())
}

/// The rules of an in-memory site.
fn check_site(site: &Site) -> Result<(), DatasetError> {
    let file = if site.geodetic_origin.is_some() {
        SITE_GEODETIC_CSV
    } else {
        SITE_CSV
    };
    // In memory the stations are ENU in both cases.
    let names = SITE_COLS;
    for (i, s) in site.stations.iter().enumerate() {
        let at = At::written(file, i, names);
        if i > 0 && site.stations[i - 1].id >= s.id {
            return Err(invalid(
                at.col(0),
                format!(
                    "stations must be sorted by ascending, unique id: expected an id > {}, found {}",
                    site.stations[i - 1].id,
                    s.id
                ),
            ));
        }
        for (k, x) in s.enu.iter().enumerate() {
            check_finite(*x, &at, 1 + k)?;
        }
    }
    let Some(index) = site.stations.iter().position(|s| s.id == site.reference) else {
        return Err(DatasetError::Reference {
            loc: Location::field(file, 1, 5, "reference").into(),
            message: format!(
                "expected exactly one reference station, found reference id {} that is not in the site",
                site.reference
            ),
        });
    };
    if let Some(origin) = site.geodetic_origin {
        let loc = Location::named(file, "geodetic_origin");
        if !origin.iter().all(|x| x.is_finite()) || origin[0].abs() > 90.0 {
            return Err(value_error(
                loc,
                "a finite WGS-84 origin [lat_deg in [-90, 90], lon_deg, h_m]",
                format!("{origin:?}"),
            ));
        }
        let enu = site.stations[index].enu;
        if enu.iter().any(|x| x.abs() > 1e-6) {
            return Err(invalid(
                loc,
                format!(
                    "with a geodetic origin the reference station is the ENU origin: expected (0, 0, 0), found {enu:?}"
                ),
            ));
        }
    }
    Ok(())
}

/// Rows sorted strictly by key (equal keys are caught as duplicates before).
fn check_sorted<K: PartialOrd + std::fmt::Debug>(
    prev: Option<K>,
    key: K,
    at: &At,
    what: &str,
) -> Result<(), DatasetError> {
    match prev {
        Some(p) if p > key => Err(invalid(
            at.line(),
            format!("rows must be sorted by ({what}): found {key:?} after {p:?}"),
        )),
        _ => Ok(()),
    }
}

impl Dataset {
    /// Checks every docs/formats.md rule and every invariant stated in `model.rs`
    /// (sorted rows, sorted site, `init` indexed by UAV id, time tags only
    /// in a version-3 dataset). Locations are
    /// those [`write_dataset`](super::write_dataset) would write: row `i` of
    /// `ub` is `ub.csv` line `i + 2`, columns in the documented order.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let locate = |key: MetaKey| Location::named(DATASET_TOML, &key.name());
        check_meta(&self.meta, &locate)?;
        check_site(&self.site)?;
        let uavs = self.meta.uavs;
        let stations = StationIds::of(&self.site);
        check_fault_stations(&self.meta, &stations, &locate)?;
        let mut clock = Clock::default();

        let limit = self.meta.t_meas_limit_s();
        if let Some(i) = self.ub.iter().position(|r| r.t_meas_s.is_some()) {
            let at = At::written(UB_CSV, i, UB_COLS);
            check_time_tags_version(&self.meta, at.col(T_MEAS_DOC))?;
        }
        if let Some(i) = self.uu.iter().position(|r| r.t_meas_s.is_some()) {
            let at = At::written(UU_CSV, i, UU_COLS);
            check_time_tags_version(&self.meta, at.col(T_MEAS_DOC))?;
        }

        let mut links = Links::new(KeyKind::Station);
        for (i, r) in self.ub.iter().enumerate() {
            let at = At::written(UB_CSV, i, UB_COLS);
            check_ub_row(r, &at, uavs, &stations, limit, &mut clock, &mut links)?;
            let prev = i.checked_sub(1).map(|j| {
                let p = &self.ub[j];
                (p.epoch, p.uav, p.station)
            });
            check_sorted(
                prev,
                (r.epoch, r.uav, r.station),
                &at,
                "epoch, uav, station",
            )?;
        }

        let mut links = Links::new(KeyKind::Peer);
        for (i, r) in self.uu.iter().enumerate() {
            let at = At::written(UU_CSV, i, UU_COLS);
            check_uu_row(r, &at, uavs, limit, &mut clock, &mut links)?;
            let prev = i.checked_sub(1).map(|j| {
                let p = &self.uu[j];
                (p.epoch, p.uav, p.peer)
            });
            check_sorted(prev, (r.epoch, r.uav, r.peer), &at, "epoch, uav, peer")?;
        }

        if let Some(init) = &self.init {
            if init.len() != uavs {
                return Err(invalid(
                    Location::file(INIT_CSV),
                    format!("expected one row per UAV ({uavs}), found {}", init.len()),
                ));
            }
            for (i, k) in init.iter().enumerate() {
                check_kinematic(k, &At::written(INIT_CSV, i, INIT_COLS), 1)?;
            }
        }

        if let Some(truth) = &self.truth {
            let mut links = Links::new(KeyKind::None);
            for (i, r) in truth.iter().enumerate() {
                let at = At::written(TRUTH_CSV, i, TRUTH_COLS);
                check_truth_row(r, &at, uavs, &mut clock, &mut links)?;
                let prev = i.checked_sub(1).map(|j| (truth[j].epoch, truth[j].uav));
                check_sorted(prev, (r.epoch, r.uav), &at, "epoch, uav")?;
            }
        }

        if let Some(alt) = &self.alt {
            let mut links = Links::new(KeyKind::None);
            for (i, r) in alt.iter().enumerate() {
                let at = At::written(ALT_CSV, i, ALT_COLS);
                check_alt_row(r, &at, uavs, &mut clock, &mut links)?;
                let prev = i.checked_sub(1).map(|j| (alt[j].epoch, alt[j].uav));
                check_sorted(prev, (r.epoch, r.uav), &at, "epoch, uav")?;
            }
        }
        Ok(())
    }
}
