//! The id map (TOML): which ids of the range log are the tags of which UAV,
//! and which are stations (docs/import.md "The id map").
//!
//! ```toml
//! [[uav]]
//! uav = 0             # dataset UAV id: 0, 1, ... each exactly once, no gaps
//! tags = [101, 102]   # the log ids of its tags, one or more
//!
//! [[station]]
//! station = 0         # the station's id in the site file
//! log_id = 10         # its id in the range log
//! ```
//!
//! Rules: at least one `[[uav]]`; UAV ids `0..n` each once (at most
//! [`MAX_UAVS`]); every log id (tag or station) non-negative and used once
//! over the whole map; station ids unique (that they are in the site is
//! checked against the site, [`IdMap::check_site`]); no other keys.

use std::collections::{BTreeMap, HashMap};

use serde::Deserialize;
use toml::Spanned;

use crate::dataset::{Location, MAX_UAVS, Site};

use super::error::{ImportError, invalid, value_error};

/// What a log id stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Node {
    /// A tag on UAV `uav` (dataset UAV id).
    Tag {
        /// The UAV carrying the tag.
        uav: usize,
    },
    /// Station `station` (its id in the site).
    Station {
        /// The station's site id.
        station: usize,
    },
}

/// A parsed, checked id map.
#[derive(Clone, Debug, PartialEq)]
pub struct IdMap {
    /// Number of UAVs (ids `0..uavs`).
    pub uavs: usize,
    /// Every log id of the map.
    pub ids: BTreeMap<u64, Node>,
    /// Each station of the map with the location of its `station` key (for
    /// [`IdMap::check_site`]).
    stations: Vec<(usize, Location)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    #[serde(default)]
    uav: Vec<Spanned<RawUav>>,
    #[serde(default)]
    station: Vec<Spanned<RawStation>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUav {
    uav: Spanned<i64>,
    tags: Spanned<Vec<Spanned<i64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStation {
    station: Spanned<i64>,
    log_id: Spanned<i64>,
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

/// Where byte span `span` of `text` (input `file`) is, naming key `name`.
fn toml_loc(
    file: &str,
    text: &str,
    span: Option<std::ops::Range<usize>>,
    name: Option<&str>,
) -> Location {
    let mut loc = Location::file(file);
    if let Some(span) = span {
        let (line, col) = line_col(text, span.start);
        loc.line = Some(line);
        loc.column = Some(col);
    }
    loc.name = name.map(str::to_owned);
    loc
}

impl IdMap {
    /// Parses and checks the id map `text` (input `file`).
    pub fn parse(file: &str, text: &str) -> Result<IdMap, ImportError> {
        let raw: RawMap = toml::from_str(text).map_err(|e| ImportError::Invalid {
            loc: toml_loc(file, text, e.span(), None).into(),
            message: e.message().trim().to_owned(),
        })?;
        let at =
            |sp: std::ops::Range<usize>, key: String| toml_loc(file, text, Some(sp), Some(&key));
        let line_of = |sp: std::ops::Range<usize>| line_col(text, sp.start).0;
        if raw.uav.is_empty() {
            return Err(invalid(
                toml_loc(file, text, None, Some("uav")),
                "expected at least one [[uav]] table (uav = <id>, tags = [<log id>, ...])",
            ));
        }
        let n = raw.uav.len();
        if n > MAX_UAVS {
            return Err(invalid(
                toml_loc(file, text, Some(raw.uav[MAX_UAVS].span()), Some("uav")),
                format!("expected at most {MAX_UAVS} [[uav]] tables, found {n}"),
            ));
        }
        let mut ids: BTreeMap<u64, Node> = BTreeMap::new();
        // log id -> line of its first use
        let mut first_use: HashMap<u64, usize> = HashMap::new();
        let mut use_id = |v: &Spanned<i64>, key: String, node: Node| -> Result<(), ImportError> {
            let id = u64::try_from(*v.get_ref()).map_err(|_| {
                value_error(
                    at(v.span(), key.clone()),
                    "a non-negative integer log id",
                    v.get_ref(),
                )
            })?;
            if let Some(&first_line) = first_use.get(&id) {
                return Err(ImportError::Duplicate {
                    loc: at(v.span(), key).into(),
                    what: format!("log id {id}"),
                    first_line,
                });
            }
            first_use.insert(id, line_of(v.span()));
            ids.insert(id, node);
            Ok(())
        };
        // uav id -> line of its table
        let mut uav_lines: Vec<Option<usize>> = vec![None; n];
        for (i, sp) in raw.uav.iter().enumerate() {
            let u = sp.get_ref();
            let key = |k: &str| format!("uav[{i}].{k}");
            let uav = usize::try_from(*u.uav.get_ref())
                .ok()
                .filter(|&id| id < n)
                .ok_or_else(|| {
                    value_error(
                        at(u.uav.span(), key("uav")),
                        &format!(
                            "a UAV id in 0..{n} (the map has {n} [[uav]] tables: ids 0 to {} each once)",
                            n - 1
                        ),
                        u.uav.get_ref(),
                    )
                })?;
            if let Some(first_line) = uav_lines[uav] {
                return Err(ImportError::Duplicate {
                    loc: at(u.uav.span(), key("uav")).into(),
                    what: format!("uav {uav}"),
                    first_line,
                });
            }
            uav_lines[uav] = Some(line_of(u.uav.span()));
            if u.tags.get_ref().is_empty() {
                return Err(invalid(
                    at(u.tags.span(), key("tags")),
                    format!("expected at least one tag id for uav {uav}, found []"),
                ));
            }
            for t in u.tags.get_ref() {
                use_id(t, key("tags"), Node::Tag { uav })?;
            }
        }
        let mut stations: Vec<(usize, Location)> = Vec::with_capacity(raw.station.len());
        let mut station_lines: HashMap<usize, usize> = HashMap::new();
        for (i, sp) in raw.station.iter().enumerate() {
            let s = sp.get_ref();
            let key = |k: &str| format!("station[{i}].{k}");
            let loc = at(s.station.span(), key("station"));
            let station = usize::try_from(*s.station.get_ref()).map_err(|_| {
                value_error(
                    loc.clone(),
                    "a non-negative integer station id",
                    s.station.get_ref(),
                )
            })?;
            if let Some(&first_line) = station_lines.get(&station) {
                return Err(ImportError::Duplicate {
                    loc: loc.into(),
                    what: format!("station {station}"),
                    first_line,
                });
            }
            station_lines.insert(station, line_of(s.station.span()));
            use_id(&s.log_id, key("log_id"), Node::Station { station })?;
            stations.push((station, loc));
        }
        Ok(IdMap {
            uavs: n,
            ids,
            stations,
        })
    }

    /// Checks that every station of the map is a station of `site`.
    pub fn check_site(&self, site: &Site) -> Result<(), ImportError> {
        for (station, loc) in &self.stations {
            if !site.stations.iter().any(|s| s.id == *station) {
                let known: Vec<String> = site.stations.iter().map(|s| s.id.to_string()).collect();
                return Err(value_error(
                    loc.clone(),
                    &format!("a station id listed in the site ({})", known.join(", ")),
                    station,
                ));
            }
        }
        Ok(())
    }

    /// What log id `id` stands for, if the map knows it.
    pub fn node(&self, id: u64) -> Option<Node> {
        self.ids.get(&id).copied()
    }

    /// The log ids of UAV `uav`'s tags, ascending.
    pub fn tags_of(&self, uav: usize) -> Vec<u64> {
        self.ids
            .iter()
            .filter(|(_, n)| **n == Node::Tag { uav })
            .map(|(&id, _)| id)
            .collect()
    }
}
