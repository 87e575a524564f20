//! `dgcc import`: from a recorded, asynchronous range log to a
//! docs/formats.md dataset (docs/import.md is the user's page).
//!
//! A logger writes one range per line at the time it was measured
//! (`t_s,from,to,range_m`), between log ids that the id map resolves to
//! tags of UAVs (one or more per UAV) and stations. The import lays an epoch
//! grid over the log ([`Epochs`]: epoch `k` at `start_s + k / rate_hz`,
//! window `+-dt/2`), and keeps per epoch and link ONE row: the measurement
//! nearest the epoch time, or the mean of it and its same-time partners
//! from the UAV's other tags (within `same_time_s`), with `t_meas_s` its
//! (mean) measurement time. Everything else is dropped and counted by
//! reason ([`DropReason`], [`ImportReport`]).
//!
//! * [`ranges`]: the range log, what each line becomes, who holds a U-U row.
//! * [`select`](self): the nearest measurement and the same-time merge.
//! * [`idmap`]: the id map (TOML).
//! * [`truth`](self): truth interpolation and velocities (central
//!   differences).
//! * [`height`](self): the height log to `alt.csv` rows.
//! * [`report`]: the summary and `import_report.md`.
//!
//! Lever arms (a tag's offset from the UAV's reference point) are out of
//! scope: the state has no attitude, so every tag is taken to be at the
//! UAV's position. Units: seconds (in the log's own time base), metres.

mod epochs;
mod error;
mod height;
pub mod idmap;
pub mod ranges;
pub mod report;
mod select;
mod site;
mod table;
mod truth;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use epochs::{Epochs, MAX_EPOCHS};
pub use error::ImportError;
pub use idmap::{IdMap, Node};
pub use ranges::{DropReason, Link, UuRows};
pub use report::{HeightReport, ImportReport, InitSource, LinkStat, Offsets, REPORT_FILE};
pub use site::parse_site;
pub use truth::TruthCoverage;

use crate::dataset::{
    Dataset, Kinematic, Location, Meta, TIME_TAGS_FORMAT_VERSION, UbRow, UuRow, write_dataset,
};

use error::{invalid, option_error};
use ranges::{Candidate, Fate};

/// Default same-time tolerance, s: two tags' ranges of one link within
/// 2 ms are merged (a UAV at 90 m/s moves 0.18 m in 2 ms).
pub const DEFAULT_SAME_TIME_S: f64 = 0.002;
/// Default truth gap, s: consecutive truth samples further apart are not
/// interpolated across.
pub const DEFAULT_TRUTH_GAP_S: f64 = 2.0;
/// Highest `--rate-hz`.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// The choices of an import.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportOptions {
    /// The dataset's name (`dataset.toml` `name`).
    pub name: String,
    /// Epoch rate, Hz, in (0, [`MAX_RATE_HZ`]].
    pub rate_hz: f64,
    /// Time of epoch 0, s; `None`: the first time of the range log.
    pub start_s: Option<f64>,
    /// Time of the last epoch (its window's centre), s; `None`: the epoch of
    /// the last time of the range log.
    pub end_s: Option<f64>,
    /// Same-time tolerance, s, in [0, dt/2).
    pub same_time_s: f64,
    /// Who holds a tag-to-tag range's U-U row.
    pub uu_rows: UuRows,
    /// Truth gap limit, s (> 0).
    pub truth_gap_s: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            name: "imported".into(),
            rate_hz: 10.0,
            start_s: None,
            end_s: None,
            same_time_s: DEFAULT_SAME_TIME_S,
            uu_rows: UuRows::Initiator,
            truth_gap_s: DEFAULT_TRUTH_GAP_S,
        }
    }
}

/// One input: its name (as errors and the report give it) and its text.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// Name, e.g. the path as given.
    pub name: &'a str,
    /// The file's text.
    pub text: &'a str,
}

/// The inputs of an import.
#[derive(Clone, Copy, Debug)]
pub struct Sources<'a> {
    /// The range log, `t_s,from,to,range_m`.
    pub ranges: Input<'a>,
    /// The id map (TOML).
    pub ids: Input<'a>,
    /// `site.csv` or `site_geodetic.csv` columns.
    pub site: Input<'a>,
    /// The truth log, `t_s,uav,e_m,n_m,u_m`.
    pub truth: Option<Input<'a>>,
    /// The height log, `t_s,uav,u_m,std_m`.
    pub height: Option<Input<'a>>,
}

/// The input files of an import.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportPaths {
    /// The range log.
    pub ranges: PathBuf,
    /// The id map.
    pub ids: PathBuf,
    /// The site file.
    pub site: PathBuf,
    /// The truth log.
    pub truth: Option<PathBuf>,
    /// The height log.
    pub height: Option<PathBuf>,
}

/// An imported dataset and its report.
#[derive(Clone, Debug, PartialEq)]
pub struct Imported {
    /// The dataset (validated).
    pub dataset: Dataset,
    /// What the import did.
    pub report: ImportReport,
}

fn check_options(o: &ImportOptions) -> Result<(), ImportError> {
    if !(o.rate_hz.is_finite() && o.rate_hz > 0.0 && o.rate_hz <= MAX_RATE_HZ) {
        return Err(option_error(
            "rate-hz",
            format!(
                "expected a rate in (0, {MAX_RATE_HZ}] Hz, found {}",
                o.rate_hz
            ),
        ));
    }
    let half = 0.5 / o.rate_hz;
    if !(o.same_time_s.is_finite() && o.same_time_s >= 0.0 && o.same_time_s < half) {
        return Err(option_error(
            "same-time-s",
            format!(
                "expected a tolerance in [0, {half}) s (below half an epoch period at {} Hz), found {}",
                o.rate_hz, o.same_time_s
            ),
        ));
    }
    for (option, v) in [("start-s", o.start_s), ("end-s", o.end_s)] {
        if let Some(v) = v
            && !v.is_finite()
        {
            return Err(option_error(
                option,
                format!("expected a finite time, found {v}"),
            ));
        }
    }
    if let (Some(a), Some(b)) = (o.start_s, o.end_s)
        && b < a
    {
        return Err(option_error(
            "end-s",
            format!("expected a time >= --start-s {a}, found {b}"),
        ));
    }
    if !(o.truth_gap_s.is_finite() && o.truth_gap_s > 0.0) {
        return Err(option_error(
            "truth-gap-s",
            format!("expected a positive finite time, found {}", o.truth_gap_s),
        ));
    }
    Ok(())
}

/// The epoch grid of the log `ms` under `o`.
fn epoch_grid(
    file: &str,
    ms: &[ranges::Measurement],
    o: &ImportOptions,
) -> Result<Epochs, ImportError> {
    let first = ms.iter().min_by(|a, b| a.t.total_cmp(&b.t));
    let last = ms.iter().max_by(|a, b| a.t.total_cmp(&b.t));
    let (Some(first), Some(last)) = (first, last) else {
        return Err(invalid(
            Location::file(file),
            "expected at least one range line after the header, found none",
        ));
    };
    let start_s = o.start_s.unwrap_or(first.t);
    let end_s = o.end_s.unwrap_or(last.t);
    let raw = Epochs::raw_index(start_s, o.rate_hz, end_s);
    let Some(last_epoch) = raw.filter(|&k| k >= 0) else {
        return Err(option_error(
            "start-s",
            format!(
                "expected a start at or before the log's last time {} s, found {start_s}",
                last.t
            ),
        ));
    };
    if last_epoch >= i64::from(MAX_EPOCHS) {
        let message = format!(
            "the epochs from t_s {start_s} to {end_s} at {} Hz would be more than {MAX_EPOCHS} \
             (the log's times run from {} at line {} to {} at line {}): a stray time? \
             --start-s and --end-s cut the log",
            o.rate_hz, first.t, first.line, last.t, last.line
        );
        return Err(match o.end_s {
            Some(_) => option_error("end-s", message),
            None => invalid(Location::line(file, last.line), message),
        });
    }
    Ok(Epochs {
        start_s,
        rate_hz: o.rate_hz,
        count: last_epoch as u32 + 1,
    })
}

/// Imports `src` under `o`: the dataset (validated) and the report.
pub fn import(src: &Sources<'_>, o: &ImportOptions) -> Result<Imported, ImportError> {
    check_options(o)?;
    let ids = IdMap::parse(src.ids.name, src.ids.text)?;
    let site = parse_site(src.site.name, src.site.text)?;
    ids.check_site(&site)?;
    let ms = ranges::parse_log(src.ranges.name, src.ranges.text)?;
    let epochs = epoch_grid(src.ranges.name, &ms, o)?;

    let mut dropped: std::collections::BTreeMap<DropReason, usize> =
        DropReason::ALL.iter().map(|&r| (r, 0)).collect();
    let mut unknown_ids = std::collections::BTreeMap::new();
    let mut cands: Vec<Candidate> = Vec::with_capacity(ms.len());
    for m in &ms {
        match ranges::classify(m, &ids, &epochs, o.uu_rows) {
            Fate::Dropped(r) => {
                *dropped.entry(r).or_default() += 1;
                if r == DropReason::UnknownId {
                    for id in [m.from, m.to] {
                        if ids.node(id).is_none() {
                            *unknown_ids.entry(id).or_default() += 1;
                        }
                    }
                }
            }
            Fate::Candidates(a, b) => {
                cands.push(a);
                cands.extend(b);
            }
        }
    }
    let candidates = cands.len();
    let (chosen, superseded) = select::select(&mut cands, &epochs, o.same_time_s);
    dropped.insert(DropReason::Superseded, superseded);
    if chosen.is_empty() {
        let reasons: Vec<String> = DropReason::ALL
            .iter()
            .filter(|r| dropped[r] > 0)
            .map(|r| format!("{} {}", dropped[r], r.describe()))
            .collect();
        return Err(invalid(
            Location::file(src.ranges.name),
            format!(
                "expected at least one usable range, found none of {} lines ({})",
                ms.len(),
                reasons.join(", ")
            ),
        ));
    }

    let (mut ub, mut uu) = (Vec::new(), Vec::new());
    let mut offsets = Vec::with_capacity(chosen.len());
    let mut links: std::collections::BTreeMap<Link, LinkStat> = Default::default();
    let (mut merged_rows, mut merged_measurements, mut used) = (0, 0, 0);
    for c in &chosen {
        let t_s = epochs.time(c.epoch);
        let off = (c.t_meas - t_s).abs();
        offsets.push(off);
        used += c.merged;
        if c.merged > 1 {
            merged_rows += 1;
            merged_measurements += c.merged;
        }
        let st = links.entry(c.link).or_insert(LinkStat {
            link: c.link,
            rows: 0,
            merged_rows: 0,
            max_offset_s: 0.0,
        });
        st.rows += 1;
        st.merged_rows += usize::from(c.merged > 1);
        st.max_offset_s = st.max_offset_s.max(off);
        match c.link {
            Link::Ub { uav, station } => ub.push(UbRow {
                epoch: c.epoch,
                t_s,
                uav,
                station,
                range_m: c.range,
                t_meas_s: Some(c.t_meas),
            }),
            Link::Uu { uav, peer } => uu.push(UuRow {
                epoch: c.epoch,
                t_s,
                uav,
                peer,
                range_m: c.range,
                t_meas_s: Some(c.t_meas),
            }),
        }
    }
    let first_epoch = chosen[0].epoch;

    let (truth, coverage) = match src.truth {
        Some(t) => {
            let per = truth::parse_truth(t.name, t.text, ids.uavs)?;
            let (rows, cover) = truth::truth_rows(&per, &epochs, o.truth_gap_s);
            (Some(rows), Some(cover))
        }
        None => (None, None),
    };
    let (alt, height) = match src.height {
        Some(h) => {
            let (rows, rep) = height::height_rows(h.name, h.text, ids.uavs, &epochs)?;
            (Some(rows), Some(rep))
        }
        None => (None, None),
    };
    let (init, init_source) = initial_state(truth.as_deref(), first_epoch, ids.uavs);

    let frame = match site.geodetic_origin {
        None => "the site file's ENU frame, metres".to_owned(),
        Some([lat, lon, h]) => format!(
            "local ENU, metres, origin at the reference station {} (WGS-84 {lat} deg, {lon} deg, {h} m)",
            site.reference
        ),
    };
    let dataset = Dataset {
        meta: Meta {
            format_version: TIME_TAGS_FORMAT_VERSION,
            name: o.name.clone(),
            rate_hz: o.rate_hz,
            uavs: ids.uavs,
            frame,
            replay: false,
            periods: Vec::new(),
            faults: Vec::new(),
        },
        site,
        ub,
        uu,
        init,
        truth,
        alt,
    };
    dataset.validate()?;
    let mut inputs = vec![
        ("range log", src.ranges.name.to_owned()),
        ("id map", src.ids.name.to_owned()),
        ("site", src.site.name.to_owned()),
    ];
    if let Some(t) = src.truth {
        inputs.push(("truth", t.name.to_owned()));
    }
    if let Some(h) = src.height {
        inputs.push(("heights", h.name.to_owned()));
    }
    let report = ImportReport {
        name: o.name.clone(),
        inputs,
        epochs,
        same_time_s: o.same_time_s,
        uu_holder: o.uu_rows,
        log_lines: ms.len(),
        dropped,
        unknown_ids,
        candidates,
        used,
        ub_rows: dataset.ub.len(),
        uu_rows: dataset.uu.len(),
        merged_rows,
        merged_measurements,
        offsets: Offsets::of(&mut offsets, epochs.dt()),
        links: links.into_values().collect(),
        truth: coverage,
        init: init_source,
        height,
    };
    Ok(Imported { dataset, report })
}

/// `init.csv` from the truth rows at `epoch`, when they cover every UAV.
fn initial_state(
    truth: Option<&[crate::dataset::TruthRow]>,
    epoch: u32,
    uavs: usize,
) -> (Option<Vec<Kinematic>>, InitSource) {
    let Some(truth) = truth else {
        return (
            None,
            InitSource::LeastSquares {
                reason: "no truth log".into(),
            },
        );
    };
    let mut states: Vec<Option<Kinematic>> = vec![None; uavs];
    for r in truth.iter().filter(|r| r.epoch == epoch) {
        states[r.uav] = Some(r.state);
    }
    match states.iter().position(Option::is_none) {
        Some(uav) => (
            None,
            InitSource::LeastSquares {
                reason: format!(
                    "the truth does not cover uav {uav} at epoch {epoch}, the first with a row"
                ),
            },
        ),
        None => (
            Some(states.into_iter().flatten().collect()),
            InitSource::Truth { epoch },
        ),
    }
}

fn input((name, text): &(String, String)) -> Input<'_> {
    Input { name, text }
}

fn read(path: &Path) -> Result<String, ImportError> {
    std::fs::read_to_string(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the files of `paths` and imports them ([`import`]); inputs are
/// named by their paths as given.
pub fn import_files(paths: &ImportPaths, o: &ImportOptions) -> Result<Imported, ImportError> {
    let named = |p: &Path| -> Result<(String, String), ImportError> {
        Ok((p.display().to_string(), read(p)?))
    };
    let ranges = named(&paths.ranges)?;
    let ids = named(&paths.ids)?;
    let site = named(&paths.site)?;
    let truth = paths.truth.as_deref().map(named).transpose()?;
    let height = paths.height.as_deref().map(named).transpose()?;
    import(
        &Sources {
            ranges: input(&ranges),
            ids: input(&ids),
            site: input(&site),
            truth: truth.as_ref().map(input),
            height: height.as_ref().map(input),
        },
        o,
    )
}

/// Writes `imported` into directory `dir`: the dataset
/// ([`write_dataset`]) and [`REPORT_FILE`].
pub fn write_imported(imported: &Imported, dir: &Path) -> Result<(), ImportError> {
    write_dataset(&imported.dataset, dir)?;
    let path = dir.join(REPORT_FILE);
    std::fs::write(&path, imported.report.markdown())
        .map_err(|source| ImportError::Io { path, source })
}
