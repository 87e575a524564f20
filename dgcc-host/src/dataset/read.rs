//! Reading a dataset directory (docs/formats.md).
//!
//! CSV dialect: UTF-8 (a leading byte-order mark is skipped), comma separated,
//! no quoting; spaces around a field are ignored; blank lines and lines whose
//! first non-space character is `#` are skipped (also before the header) but
//! still counted in line numbers. The first other line is the header.
//!
//! Header \[choice\]: columns are matched **by name**, so any order is accepted
//! (the documented order is what the writer writes); every required column
//! must be present exactly once, an optional one (`t_meas_s` of `ub.csv` and
//! `uu.csv`) at most once, and no other column may appear. In an optional
//! column an empty field means "not given" (for `t_meas_s`: taken at `t_s`).
//!
//! Numbers: Rust's `f64` syntax (`12`, `-3.5`, `1e3`); `inf`/`nan` are
//! rejected as non-finite. Ids and epochs: non-negative decimal integers
//! (`2`, not `2.0` or `-1`).

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use serde::Deserialize;

use super::error::{DatasetError, Location};
use super::geodetic::geodetic_to_enu;
use super::model::{
    AltRow, CompositeFault, Dataset, FORMAT_VERSIONS, Fault, FaultKind, FaultStatus, FaultTarget,
    FlakyFault, Kinematic, Meta, NlosFault, Period, Site, Station, TruthRow, UbRow, UuRow,
};
use super::validate::*;

/// Reads the dataset in directory `dir`: `dataset.toml`, `site.csv` or
/// `site_geodetic.csv` (exactly one of them), `ub.csv`, and the optional
/// `uu.csv`, `init.csv`, `truth.csv`, `alt.csv`.
///
/// A geodetic site is converted to ENU metres about its reference station
/// (which becomes (0, 0, 0)), and [`Site::geodetic_origin`] is set; `init.csv`
/// and `truth.csv` are then taken to be in that ENU frame.
///
/// Rows are returned sorted by (epoch, uav, station|peer) (truth and alt: by
/// epoch, uav), `init` indexed by UAV id. Every rule of docs/formats.md "Bad input" is
/// checked; the first violation is returned with its file, line and column,
/// and nothing is returned half-loaded.
pub fn read_dataset(dir: &Path) -> Result<Dataset, DatasetError> {
    let meta_text = read_text(dir, DATASET_TOML, true)?.unwrap_or_default();
    let (meta, fault_station_locs) = parse_meta(&meta_text)?;

    let site_text = read_text(dir, SITE_CSV, false)?;
    let geo_text = read_text(dir, SITE_GEODETIC_CSV, false)?;
    let site = match (site_text, geo_text) {
        (Some(text), None) => parse_site(&text, false)?,
        (None, Some(text)) => parse_site(&text, true)?,
        (Some(_), Some(_)) => {
            return Err(invalid(
                Location::file(SITE_GEODETIC_CSV),
                "expected exactly one of site.csv and site_geodetic.csv, found both",
            ));
        }
        (None, None) => {
            return Err(DatasetError::MissingFile {
                dir: dir.to_path_buf(),
                file: SITE_CSV.to_owned(),
            });
        }
    };
    let stations = StationIds::of(&site);
    check_fault_stations(&meta, &stations, &|key| match key {
        MetaKey::FaultStation(i) if i < fault_station_locs.len() => fault_station_locs[i].clone(),
        other => Location::named(DATASET_TOML, &other.name()),
    })?;
    let uavs = meta.uavs;
    let mut clock = Clock::default();

    let ub_text = read_text(dir, UB_CSV, true)?.unwrap_or_default();
    let ub = parse_ub(&ub_text, &meta, &stations, &mut clock)?;
    let uu = match read_text(dir, UU_CSV, false)? {
        Some(text) => parse_uu(&text, &meta, &mut clock)?,
        None => Vec::new(),
    };
    let init = match read_text(dir, INIT_CSV, false)? {
        Some(text) => Some(parse_init(&text, uavs)?),
        None => None,
    };
    let truth = match read_text(dir, TRUTH_CSV, false)? {
        Some(text) => Some(parse_truth(&text, uavs, &mut clock)?),
        None => None,
    };
    let alt = match read_text(dir, ALT_CSV, false)? {
        Some(text) => Some(parse_alt(&text, uavs, &mut clock)?),
        None => None,
    };
    Ok(Dataset {
        alt,
        meta,
        site,
        ub,
        uu,
        init,
        truth,
    })
}

/// The text of `dir/file`; `None` when it does not exist and is optional.
fn read_text(dir: &Path, file: &str, required: bool) -> Result<Option<String>, DatasetError> {
    let path = dir.join(file);
    let bytes = match fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return if required {
                Err(DatasetError::MissingFile {
                    dir: dir.to_path_buf(),
                    file: file.to_owned(),
                })
            } else {
                Ok(None)
            };
        }
        Err(source) => return Err(DatasetError::Io { path, source }),
    };
    match String::from_utf8(bytes) {
        Ok(s) => Ok(Some(s)),
        Err(e) => {
            let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
            Err(invalid(Location::line(file, line), "expected UTF-8 text"))
        }
    }
}

// ---------------------------------------------------------------- CSV layer

/// A CSV file split into header and data lines.
struct Csv<'a> {
    file: &'static str,
    names: &'static [&'static str],
    /// 1-based line of the header.
    header_line: usize,
    /// `map[doc]`: 0-based file column of documented column `doc`
    /// (`usize::MAX`: an optional column the file does not have).
    map: Vec<usize>,
    /// (1-based line, fields in file order).
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> Csv<'a> {
    /// Splits `text`; `names` are the documented columns, the first
    /// `required` of them required, the others optional.
    fn parse(
        file: &'static str,
        text: &'a str,
        names: &'static [&'static str],
        required: usize,
    ) -> Result<Self, DatasetError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .split('\n')
            .enumerate()
            .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
            .filter(|(_, l)| {
                let t = l.trim();
                !t.is_empty() && !t.starts_with('#')
            });
        let mut expected_header = names[..required].join(",");
        for n in &names[required..] {
            expected_header.push_str(&format!("[,{n}]"));
        }
        let Some((header_line, header)) = lines.next() else {
            return Err(DatasetError::Header {
                loc: Location::line(file, 1).into(),
                message: format!("expected the header {expected_header}, found no header line"),
            });
        };
        let header: Vec<&str> = header.split(',').map(str::trim).collect();
        let mut map = vec![usize::MAX; names.len()];
        for (i, h) in header.iter().enumerate() {
            let loc = Location::field(file, header_line, i + 1, h);
            match names.iter().position(|n| n == h) {
                None => {
                    return Err(DatasetError::Header {
                        loc: loc.into(),
                        message: format!(
                            "unexpected column \"{h}\": expected the columns {expected_header}"
                        ),
                    });
                }
                Some(doc) if map[doc] != usize::MAX => {
                    return Err(DatasetError::Header {
                        loc: loc.into(),
                        message: format!(
                            "column \"{h}\" given twice (first as column {}): expected the columns {expected_header}",
                            map[doc] + 1
                        ),
                    });
                }
                Some(doc) => map[doc] = i,
            }
        }
        if let Some(doc) = map[..required].iter().position(|&m| m == usize::MAX) {
            return Err(DatasetError::Header {
                loc: Location::field(file, header_line, doc + 1, names[doc]).into(),
                message: format!(
                    "missing column \"{}\": expected the columns {expected_header}, found {}",
                    names[doc],
                    header.join(",")
                ),
            });
        }
        let columns = header.len();
        let mut rows = Vec::new();
        for (line, l) in lines {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            if fields.len() != columns {
                let (column, name) = if fields.len() < columns {
                    (fields.len() + 1, Some(header[fields.len()].to_owned()))
                } else {
                    (columns + 1, None)
                };
                return Err(DatasetError::FieldCount {
                    loc: Box::new(Location {
                        file: file.to_owned(),
                        line: Some(line),
                        column: Some(column),
                        name,
                    }),
                    expected: columns,
                    found: fields.len(),
                    columns: header.join(","),
                });
            }
            rows.push((line, fields));
        }
        Ok(Csv {
            file,
            header_line,
            names,
            map,
            rows,
        })
    }

    /// Whether the file has documented column `doc`.
    fn has(&self, doc: usize) -> bool {
        self.map[doc] != usize::MAX
    }

    fn at(&self, line: usize) -> At<'_> {
        At {
            file: self.file,
            line,
            names: self.names,
            map: Some(&self.map),
        }
    }
}

/// One data row: its locator and fields.
struct Row<'c, 'a> {
    at: At<'c>,
    fields: &'c [&'a str],
    map: &'c [usize],
}

impl Row<'_, '_> {
    fn text(&self, doc: usize) -> &str {
        self.fields[self.map[doc]]
    }

    /// A finite number.
    fn num(&self, doc: usize) -> Result<f64, DatasetError> {
        let s = self.text(doc);
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(value_error(self.at.col(doc), "a finite number", s)),
        }
    }

    /// A finite number in an optional column: `None` when the file does not
    /// have the column or the field is empty.
    fn opt_num(&self, doc: usize) -> Result<Option<f64>, DatasetError> {
        if self.map[doc] == usize::MAX || self.text(doc).is_empty() {
            return Ok(None);
        }
        let s = self.text(doc);
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some(x)),
            _ => Err(value_error(
                self.at.col(doc),
                "a finite number, or an empty field",
                s,
            )),
        }
    }

    /// A positive finite number (a range).
    fn range(&self, doc: usize) -> Result<f64, DatasetError> {
        let s = self.text(doc);
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
            _ => Err(value_error(self.at.col(doc), "a positive finite number", s)),
        }
    }

    /// A non-negative decimal integer that fits `T`.
    fn int<T: std::str::FromStr>(&self, doc: usize, what: &str) -> Result<T, DatasetError> {
        let s = self.text(doc);
        if !s.is_empty()
            && s.bytes().all(|b| b.is_ascii_digit())
            && let Ok(v) = s.parse::<T>()
        {
            return Ok(v);
        }
        Err(value_error(self.at.col(doc), what, s))
    }

    fn id(&self, doc: usize) -> Result<usize, DatasetError> {
        self.int(doc, "a non-negative integer id")
    }

    fn epoch(&self, doc: usize) -> Result<u32, DatasetError> {
        self.int(doc, "a non-negative integer epoch (at most 4294967295)")
    }

    /// `0` or `1`.
    fn flag(&self, doc: usize) -> Result<bool, DatasetError> {
        match self.text(doc) {
            "0" => Ok(false),
            "1" => Ok(true),
            s => Err(value_error(self.at.col(doc), "0 or 1", s)),
        }
    }

    fn kinematic(&self, first: usize) -> Result<Kinematic, DatasetError> {
        Ok(Kinematic {
            pos: [self.num(first)?, self.num(first + 1)?, self.num(first + 2)?],
            vel: [
                self.num(first + 3)?,
                self.num(first + 4)?,
                self.num(first + 5)?,
            ],
        })
    }
}

impl Csv<'_> {
    fn each(
        &self,
        mut f: impl FnMut(&Row<'_, '_>) -> Result<(), DatasetError>,
    ) -> Result<(), DatasetError> {
        for (line, fields) in &self.rows {
            let row = Row {
                at: self.at(*line),
                fields,
                map: &self.map,
            };
            f(&row)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- files

fn parse_site(text: &str, geodetic: bool) -> Result<Site, DatasetError> {
    let (file, names) = if geodetic {
        (SITE_GEODETIC_CSV, SITE_GEODETIC_COLS)
    } else {
        (SITE_CSV, SITE_COLS)
    };
    let csv = Csv::parse(file, text, names, names.len())?;
    // id -> (coordinates, line)
    let mut rows: BTreeMap<usize, ([f64; 3], usize)> = BTreeMap::new();
    let mut reference: Option<(usize, usize)> = None;
    csv.each(|r| {
        let id = r.id(0)?;
        let c = [r.num(1)?, r.num(2)?, r.num(3)?];
        if geodetic {
            if c[0].abs() > 90.0 {
                return Err(value_error(r.at.col(1), "a latitude in [-90, 90] degrees", r.text(1)));
            }
            if !(-180.0..=360.0).contains(&c[1]) {
                return Err(value_error(r.at.col(2), "a longitude in [-180, 360] degrees", r.text(2)));
            }
        }
        let is_ref = r.flag(4)?;
        if let Some(&(_, first_line)) = rows.get(&id) {
            return Err(DatasetError::Duplicate {
                loc: r.at.col(0).into(),
                what: format!("station {id}"),
                first_line,
            });
        }
        if is_ref {
            if let Some((first, first_line)) = reference {
                return Err(DatasetError::Reference {
                    loc: r.at.col(4).into(),
                    message: format!(
                        "expected exactly one station with reference = 1, found station {id} as well as station {first} (line {first_line})"
                    ),
                });
            }
            reference = Some((id, r.at.line));
        }
        rows.insert(id, (c, r.at.line));
        Ok(())
    })?;
    let Some((reference, _)) = reference else {
        return Err(DatasetError::Reference {
            loc: Location::field(file, csv.header_line, csv.map[4] + 1, "reference").into(),
            message: format!(
                "expected exactly one station with reference = 1, found none among {} stations",
                rows.len()
            ),
        });
    };
    let origin = rows.get(&reference).map(|(c, _)| *c);
    let stations = rows
        .iter()
        .map(|(&id, &(c, _))| Station {
            id,
            enu: match (geodetic, origin) {
                (true, Some(o)) => geodetic_to_enu(c, o),
                _ => c,
            },
        })
        .collect();
    Ok(Site {
        stations,
        reference,
        geodetic_origin: if geodetic { origin } else { None },
    })
}

/// A file with the `t_meas_s` column needs format version 3 (the header
/// decides, whatever the fields hold).
fn check_t_meas_column(csv: &Csv<'_>, meta: &Meta) -> Result<(), DatasetError> {
    if !csv.has(T_MEAS_DOC) {
        return Ok(());
    }
    let loc = Location::field(
        csv.file,
        csv.header_line,
        csv.map[T_MEAS_DOC] + 1,
        csv.names[T_MEAS_DOC],
    );
    check_time_tags_version(meta, loc)
}

fn parse_ub(
    text: &str,
    meta: &Meta,
    stations: &StationIds,
    clock: &mut Clock,
) -> Result<Vec<UbRow>, DatasetError> {
    let csv = Csv::parse(UB_CSV, text, UB_COLS, RANGE_REQUIRED)?;
    check_t_meas_column(&csv, meta)?;
    let (uavs, limit) = (meta.uavs, meta.t_meas_limit_s());
    let mut links = Links::new(KeyKind::Station);
    let mut out = Vec::with_capacity(csv.rows.len());
    csv.each(|r| {
        let row = UbRow {
            epoch: r.epoch(0)?,
            t_s: r.num(1)?,
            uav: r.id(2)?,
            station: r.id(3)?,
            range_m: r.range(4)?,
            t_meas_s: r.opt_num(T_MEAS_DOC)?,
        };
        check_ub_row(&row, &r.at, uavs, stations, limit, clock, &mut links)?;
        out.push(row);
        Ok(())
    })?;
    out.sort_by_key(|r| (r.epoch, r.uav, r.station));
    Ok(out)
}

fn parse_uu(text: &str, meta: &Meta, clock: &mut Clock) -> Result<Vec<UuRow>, DatasetError> {
    let csv = Csv::parse(UU_CSV, text, UU_COLS, RANGE_REQUIRED)?;
    check_t_meas_column(&csv, meta)?;
    let (uavs, limit) = (meta.uavs, meta.t_meas_limit_s());
    let mut links = Links::new(KeyKind::Peer);
    let mut out = Vec::with_capacity(csv.rows.len());
    csv.each(|r| {
        let row = UuRow {
            epoch: r.epoch(0)?,
            t_s: r.num(1)?,
            uav: r.id(2)?,
            peer: r.id(3)?,
            range_m: r.range(4)?,
            t_meas_s: r.opt_num(T_MEAS_DOC)?,
        };
        check_uu_row(&row, &r.at, uavs, limit, clock, &mut links)?;
        out.push(row);
        Ok(())
    })?;
    out.sort_by_key(|r| (r.epoch, r.uav, r.peer));
    Ok(out)
}

fn parse_init(text: &str, uavs: usize) -> Result<Vec<Kinematic>, DatasetError> {
    let csv = Csv::parse(INIT_CSV, text, INIT_COLS, INIT_COLS.len())?;
    let mut rows: Vec<Option<(Kinematic, usize)>> = vec![None; uavs];
    csv.each(|r| {
        let uav = r.id(0)?;
        check_uav(uav, uavs, &r.at, 0)?;
        let k = r.kinematic(1)?;
        if let Some((_, first_line)) = rows[uav] {
            return Err(DatasetError::Duplicate {
                loc: r.at.col(0).into(),
                what: format!("uav {uav}"),
                first_line,
            });
        }
        rows[uav] = Some((k, r.at.line));
        Ok(())
    })?;
    rows.iter()
        .enumerate()
        .map(|(uav, k)| {
            k.map(|(k, _)| k).ok_or_else(|| {
                invalid(
                    Location::named(INIT_CSV, "uav"),
                    format!("expected one row for every UAV 0..{uavs}, found none for uav {uav}"),
                )
            })
        })
        .collect()
}

fn parse_truth(text: &str, uavs: usize, clock: &mut Clock) -> Result<Vec<TruthRow>, DatasetError> {
    let csv = Csv::parse(TRUTH_CSV, text, TRUTH_COLS, TRUTH_COLS.len())?;
    let mut links = Links::new(KeyKind::None);
    let mut out = Vec::with_capacity(csv.rows.len());
    csv.each(|r| {
        let row = TruthRow {
            epoch: r.epoch(0)?,
            t_s: r.num(1)?,
            uav: r.id(2)?,
            state: r.kinematic(3)?,
        };
        check_truth_row(&row, &r.at, uavs, clock, &mut links)?;
        out.push(row);
        Ok(())
    })?;
    out.sort_by_key(|r| (r.epoch, r.uav));
    Ok(out)
}

fn parse_alt(text: &str, uavs: usize, clock: &mut Clock) -> Result<Vec<AltRow>, DatasetError> {
    let csv = Csv::parse(ALT_CSV, text, ALT_COLS, ALT_COLS.len())?;
    let mut links = Links::new(KeyKind::None);
    let mut out = Vec::with_capacity(csv.rows.len());
    csv.each(|r| {
        let row = AltRow {
            epoch: r.epoch(0)?,
            t_s: r.num(1)?,
            uav: r.id(2)?,
            u_m: r.num(3)?,
            std_m: r.range(4)?,
        };
        check_alt_row(&row, &r.at, uavs, clock, &mut links)?;
        out.push(row);
        Ok(())
    })?;
    out.sort_by_key(|r| (r.epoch, r.uav));
    Ok(out)
}

// ---------------------------------------------------------------- dataset.toml

#[derive(Deserialize)]
struct VersionOnly {
    format_version: Option<toml::Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeta {
    format_version: i64,
    name: String,
    rate_hz: toml::Spanned<f64>,
    uavs: toml::Spanned<i64>,
    #[serde(default)]
    frame: String,
    #[serde(default)]
    replay: Option<bool>,
    #[serde(default)]
    period: Vec<toml::Spanned<RawPeriod>>,
    #[serde(default)]
    fault: Vec<toml::Spanned<RawFault>>,
}

type Sp<T> = Option<toml::Spanned<T>>;

/// One `[[fault]]` as written; [`fault_of`] checks which keys its kind needs.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    rows: toml::Spanned<String>,
    uav: toml::Spanned<i64>,
    #[serde(default)]
    station: Sp<i64>,
    #[serde(default)]
    peer: Sp<i64>,
    epochs: toml::Spanned<Vec<[i64; 2]>>,
    kind: toml::Spanned<String>,
    #[serde(default)]
    status: Sp<String>,
    #[serde(default)]
    bias_max_m: Sp<f64>,
    #[serde(default)]
    sigma_m: Sp<f64>,
    #[serde(default)]
    outlier_prob: Sp<f64>,
    #[serde(default)]
    outlier_m: Sp<f64>,
    #[serde(default)]
    offset_m: Sp<f64>,
    #[serde(default)]
    bias_min_m: Sp<f64>,
    #[serde(default)]
    periods_epochs: Sp<Vec<i64>>,
    #[serde(default)]
    spike_prob: Sp<f64>,
    #[serde(default)]
    spike_m: Sp<f64>,
    #[serde(default)]
    prob: Sp<f64>,
    #[serde(default)]
    error_m: Sp<f64>,
    #[serde(default)]
    burst_epochs: Sp<i64>,
}

/// The kind parameters of `dataset.toml`, per kind.
const KIND_KEYS: [(&str, &[&str]); 5] = [
    (
        "composite",
        &["bias_max_m", "sigma_m", "outlier_prob", "outlier_m"],
    ),
    ("step", &["offset_m"]),
    (
        "nlos",
        &[
            "bias_min_m",
            "bias_max_m",
            "periods_epochs",
            "spike_prob",
            "spike_m",
        ],
    ),
    ("flaky", &["prob", "error_m", "burst_epochs"]),
    ("recorded", &[]),
];

/// Every kind parameter key.
const PARAM_KEYS: [&str; 12] = [
    "bias_max_m",
    "sigma_m",
    "outlier_prob",
    "outlier_m",
    "offset_m",
    "bias_min_m",
    "periods_epochs",
    "spike_prob",
    "spike_m",
    "prob",
    "error_m",
    "burst_epochs",
];

impl RawFault {
    /// The span of kind parameter `key`, when given.
    fn param_span(&self, key: &str) -> Option<std::ops::Range<usize>> {
        let f = |x: &Sp<f64>| x.as_ref().map(toml::Spanned::span);
        match key {
            "bias_max_m" => f(&self.bias_max_m),
            "sigma_m" => f(&self.sigma_m),
            "outlier_prob" => f(&self.outlier_prob),
            "outlier_m" => f(&self.outlier_m),
            "offset_m" => f(&self.offset_m),
            "bias_min_m" => f(&self.bias_min_m),
            "periods_epochs" => self.periods_epochs.as_ref().map(toml::Spanned::span),
            "spike_prob" => f(&self.spike_prob),
            "spike_m" => f(&self.spike_m),
            "prob" => f(&self.prob),
            "error_m" => f(&self.error_m),
            "burst_epochs" => self.burst_epochs.as_ref().map(toml::Spanned::span),
            _ => None,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPeriod {
    name: String,
    #[serde(default)]
    uav: Option<toml::Spanned<i64>>,
    epochs: toml::Spanned<Vec<[i64; 2]>>,
}

/// Line and character column (both 1-based) of byte offset `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let at = (0..=at)
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

fn toml_loc(text: &str, span: Option<std::ops::Range<usize>>, name: Option<&str>) -> Location {
    let mut loc = Location::file(DATASET_TOML);
    if let Some(span) = span {
        let (line, col) = line_col(text, span.start);
        loc.line = Some(line);
        loc.column = Some(col);
    }
    loc.name = name.map(str::to_owned);
    loc
}

fn toml_error(text: &str, e: &toml::de::Error) -> DatasetError {
    DatasetError::Toml {
        loc: toml_loc(text, e.span(), None).into(),
        message: e.message().trim().to_owned(),
    }
}

/// A non-negative id (UAV, station, peer) of `[[fault]]` number `i`.
fn fault_id(text: &str, v: &toml::Spanned<i64>, name: &str) -> Result<usize, DatasetError> {
    usize::try_from(*v.get_ref()).map_err(|_| {
        value_error(
            toml_loc(text, Some(v.span()), Some(name)),
            "a non-negative integer id",
            v.get_ref(),
        )
    })
}

/// `[[fault]]` number `i`: its rows, target, windows, kind and parameters
/// (value ranges are [`check_meta`]'s).
fn fault_of(text: &str, i: usize, sp: &toml::Spanned<RawFault>) -> Result<Fault, DatasetError> {
    let raw = sp.get_ref();
    let key = |k: &str| format!("fault[{i}].{k}");
    let at = |span: std::ops::Range<usize>, k: &str| toml_loc(text, Some(span), Some(&key(k)));
    let uav = fault_id(text, &raw.uav, &key("uav"))?;
    let target = match raw.rows.get_ref().as_str() {
        "ub" => {
            if let Some(p) = &raw.peer {
                return Err(invalid(
                    at(p.span(), "peer"),
                    "a U-B fault (rows = \"ub\") names a station, not a peer",
                ));
            }
            let Some(st) = &raw.station else {
                return Err(invalid(
                    at(raw.rows.span(), "station"),
                    "missing key: a U-B fault (rows = \"ub\") needs station = <id>",
                ));
            };
            FaultTarget::Ub {
                uav,
                station: fault_id(text, st, &key("station"))?,
            }
        }
        "uu" => {
            if let Some(st) = &raw.station {
                return Err(invalid(
                    at(st.span(), "station"),
                    "a U-U fault (rows = \"uu\") names a peer (or none: every peer), not a station",
                ));
            }
            let peer = match &raw.peer {
                None => None,
                Some(p) => Some(fault_id(text, p, &key("peer"))?),
            };
            FaultTarget::Uu { uav, peer }
        }
        other => {
            return Err(value_error(
                at(raw.rows.span(), "rows"),
                "rows = \"ub\" or \"uu\"",
                other,
            ));
        }
    };
    let mut epochs = Vec::with_capacity(raw.epochs.get_ref().len());
    for w in raw.epochs.get_ref() {
        match (u32::try_from(w[0]), u32::try_from(w[1])) {
            (Ok(a), Ok(b)) => epochs.push([a, b]),
            _ => {
                return Err(value_error(
                    at(raw.epochs.span(), "epochs"),
                    "epoch windows [start, end] of non-negative integer epochs",
                    format!("[{}, {}]", w[0], w[1]),
                ));
            }
        }
    }
    let kind_name = raw.kind.get_ref().as_str();
    let Some((_, needed)) = KIND_KEYS.iter().find(|(k, _)| *k == kind_name) else {
        return Err(value_error(
            at(raw.kind.span(), "kind"),
            "kind = \"composite\", \"step\", \"nlos\", \"flaky\" or \"recorded\"",
            kind_name,
        ));
    };
    for k in PARAM_KEYS {
        let given = raw.param_span(k);
        match (needed.contains(&k), given) {
            (false, Some(span)) => {
                return Err(invalid(
                    at(span, k),
                    format!(
                        "unexpected key {k} for kind = \"{kind_name}\" (expected {})",
                        if needed.is_empty() {
                            "no parameters".to_owned()
                        } else {
                            needed.join(", ")
                        }
                    ),
                ));
            }
            (true, None) => {
                return Err(invalid(
                    at(raw.kind.span(), k),
                    format!(
                        "missing key {k}: kind = \"{kind_name}\" needs {}",
                        needed.join(", ")
                    ),
                ));
            }
            _ => {}
        }
    }
    // Every needed key is present from here on.
    let num = |x: &Sp<f64>| x.as_ref().map_or(f64::NAN, |v| *v.get_ref());
    let count = |x: &toml::Spanned<i64>, k: &str, what: &str| {
        u32::try_from(*x.get_ref()).map_err(|_| value_error(at(x.span(), k), what, x.get_ref()))
    };
    let kind = match kind_name {
        "composite" => FaultKind::Composite(CompositeFault {
            bias_max_m: num(&raw.bias_max_m),
            sigma_m: num(&raw.sigma_m),
            outlier_prob: num(&raw.outlier_prob),
            outlier_m: num(&raw.outlier_m),
        }),
        "step" => FaultKind::Step {
            offset_m: num(&raw.offset_m),
        },
        "nlos" => {
            let mut periods_epochs = Vec::new();
            if let Some(ps) = &raw.periods_epochs {
                for p in ps.get_ref() {
                    periods_epochs.push(u32::try_from(*p).map_err(|_| {
                        value_error(
                            at(ps.span(), "periods_epochs"),
                            "1 to 8 periods of at least 1 epoch",
                            p,
                        )
                    })?);
                }
            }
            FaultKind::Nlos(NlosFault {
                bias_min_m: num(&raw.bias_min_m),
                bias_max_m: num(&raw.bias_max_m),
                periods_epochs,
                spike_prob: num(&raw.spike_prob),
                spike_m: num(&raw.spike_m),
            })
        }
        "flaky" => FaultKind::Flaky(FlakyFault {
            prob: num(&raw.prob),
            error_m: num(&raw.error_m),
            burst_epochs: match &raw.burst_epochs {
                Some(b) => count(b, "burst_epochs", "a block length of at least 1 epoch")?,
                None => 0,
            },
        }),
        _ => FaultKind::Recorded,
    };
    let status = match raw
        .status
        .as_ref()
        .map(|s| (s.get_ref().as_str(), s.span()))
    {
        None | Some(("injected", _)) => FaultStatus::Injected,
        Some(("absent", _)) => FaultStatus::Absent,
        Some(("dropped", _)) => FaultStatus::Dropped,
        Some((other, span)) => {
            return Err(value_error(
                at(span, "status"),
                "status = \"injected\", \"absent\" or \"dropped\"",
                other,
            ));
        }
    };
    Ok(Fault {
        target,
        epochs,
        kind,
        status,
    })
}

/// `dataset.toml`, and the location of each fault's `station` key (checked
/// against the site once it is read).
fn parse_meta(text: &str) -> Result<(Meta, Vec<Location>), DatasetError> {
    let version: VersionOnly = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
    match version.format_version {
        None => {
            return Err(DatasetError::Toml {
                loc: toml_loc(text, None, Some("format_version")).into(),
                message: "missing key: expected format_version = 1, 2 or 3".into(),
            });
        }
        Some(v)
            if !matches!(v.get_ref(), toml::Value::Integer(i)
                if u32::try_from(*i).is_ok_and(|i| FORMAT_VERSIONS.contains(&i))) =>
        {
            return Err(DatasetError::FormatVersion {
                loc: toml_loc(text, Some(v.span()), Some("format_version")).into(),
                found: v.get_ref().to_string(),
            });
        }
        Some(_) => {}
    }
    let raw: RawMeta = toml::from_str(text).map_err(|e| toml_error(text, &e))?;

    let uavs_loc = || toml_loc(text, Some(raw.uavs.span()), Some("uavs"));
    let uavs = usize::try_from(*raw.uavs.get_ref()).map_err(|_| {
        value_error(
            uavs_loc(),
            &format!("a number of UAVs in 1..={MAX_UAVS}"),
            raw.uavs.get_ref(),
        )
    })?;
    let mut periods = Vec::with_capacity(raw.period.len());
    for (i, p) in raw.period.iter().enumerate() {
        let p_ref = p.get_ref();
        let uav = match &p_ref.uav {
            None => None,
            Some(u) => Some(usize::try_from(*u.get_ref()).map_err(|_| {
                value_error(
                    toml_loc(text, Some(u.span()), Some(&format!("period[{i}].uav"))),
                    "a non-negative UAV id",
                    u.get_ref(),
                )
            })?),
        };
        let mut epochs = Vec::with_capacity(p_ref.epochs.get_ref().len());
        for w in p_ref.epochs.get_ref() {
            let conv = |x: i64| u32::try_from(x).ok();
            match (conv(w[0]), conv(w[1])) {
                (Some(a), Some(b)) => epochs.push([a, b]),
                _ => {
                    return Err(value_error(
                        toml_loc(
                            text,
                            Some(p_ref.epochs.span()),
                            Some(&format!("period[{i}].epochs")),
                        ),
                        "epoch windows [start, end] of non-negative integer epochs",
                        format!("[{}, {}]", w[0], w[1]),
                    ));
                }
            }
        }
        periods.push(Period {
            name: p_ref.name.as_str().into(),
            uav,
            epochs,
        });
    }
    let faults = raw
        .fault
        .iter()
        .enumerate()
        .map(|(i, f)| fault_of(text, i, f))
        .collect::<Result<Vec<Fault>, DatasetError>>()?;
    let meta = Meta {
        format_version: u32::try_from(raw.format_version).unwrap_or(0),
        name: raw.name,
        rate_hz: *raw.rate_hz.get_ref(),
        uavs,
        frame: raw.frame,
        replay: raw
            .replay
            .unwrap_or_else(|| Meta::replay_by_default(&periods)),
        periods,
        faults,
    };
    let locate = |key: MetaKey| {
        let span = match key {
            MetaKey::FormatVersion => None,
            MetaKey::RateHz => Some(raw.rate_hz.span()),
            MetaKey::Uavs => Some(raw.uavs.span()),
            MetaKey::Period(i) => raw.period.get(i).map(|p| p.span()),
            MetaKey::PeriodUav(i) => raw
                .period
                .get(i)
                .and_then(|p| p.get_ref().uav.as_ref().map(|u| u.span())),
            MetaKey::PeriodEpochs(i) => raw.period.get(i).map(|p| p.get_ref().epochs.span()),
            MetaKey::Fault(i) => raw.fault.get(i).map(|f| f.span()),
            MetaKey::FaultUav(i) => raw.fault.get(i).map(|f| f.get_ref().uav.span()),
            MetaKey::FaultStation(i) => raw
                .fault
                .get(i)
                .and_then(|f| f.get_ref().station.as_ref().map(|s| s.span())),
            MetaKey::FaultPeer(i) => raw
                .fault
                .get(i)
                .and_then(|f| f.get_ref().peer.as_ref().map(|p| p.span())),
            MetaKey::FaultEpochs(i) => raw.fault.get(i).map(|f| f.get_ref().epochs.span()),
            MetaKey::FaultParam(i, k) => raw.fault.get(i).and_then(|f| f.get_ref().param_span(k)),
        };
        toml_loc(text, span, Some(&key.name()))
    };
    check_meta(&meta, &locate)?;
    let stations = (0..meta.faults.len())
        .map(|i| locate(MetaKey::FaultStation(i)))
        .collect();
    Ok((meta, stations))
}
