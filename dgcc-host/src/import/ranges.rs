//! The range log, `t_s,from,to,range_m`: one range per line, at the time it
//! was measured, between two log ids of the id map (a tag and a station, or
//! two tags), and what each line becomes.
//!
//! Bad text is an error (a located [`ImportError`]): a `t_s` that is not a
//! finite number, an id that is not a non-negative integer, a `range_m` that
//! is not a number. A well-formed line that cannot be used is *dropped* and
//! counted under the first reason that applies, in this order
//! ([`DropReason`]): an id the map does not know; a self-range (`from ==
//! to`, or two tags of one UAV); a range between two stations; a range that
//! is not finite or not positive (`nan`, `inf`, `0`, `-3`); a time outside
//! every epoch window.
//!
//! A usable line is a *candidate* for one row, or two (below):
//!
//! * tag of UAV `i` and station `s`, either way round: the U-B row
//!   (`i`, `s`);
//! * tag of UAV `i` (`from`, the initiator) and tag of UAV `j` (`to`): the
//!   U-U row `uav = i, peer = j`, the copy the initiator holds (two-way
//!   ranging computes the range at the initiator); with
//!   [`UuRows::Both`] also the row `uav = j, peer = i` (the same
//!   measurement, so the two copies are not independent: see
//!   docs/import.md).

use super::epochs::Epochs;
use super::error::ImportError;
use super::idmap::{IdMap, Node};
use super::table::Table;

const COLS: &[&str] = &["t_s", "from", "to", "range_m"];

/// Which UAV holds the U-U row of a tag-to-tag range.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum UuRows {
    /// The initiator (`from`) only: `uav = from's UAV, peer = to's UAV`.
    #[default]
    Initiator,
    /// Both ends, as two rows `i -> j` and `j -> i` of the same measurement.
    Both,
}

impl UuRows {
    /// The name of the `--uu-rows` value.
    pub fn name(self) -> &'static str {
        match self {
            UuRows::Initiator => "initiator",
            UuRows::Both => "both",
        }
    }
}

impl std::fmt::Display for UuRows {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for UuRows {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "initiator" => Ok(UuRows::Initiator),
            "both" => Ok(UuRows::Both),
            _ => Err(format!("expected initiator or both, found {s:?}")),
        }
    }
}

/// Why a log line (or a candidate) did not become a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// `from` or `to` is no id of the id map.
    UnknownId,
    /// `from == to`, or both are tags of one UAV.
    SelfRange,
    /// Both ids are stations.
    StationToStation,
    /// `range_m` is not finite or not positive.
    BadRange,
    /// The time is in no epoch window (before the first, after the last).
    OutsideEpochs,
    /// Another measurement of the same link was nearer its epoch's time.
    Superseded,
}

impl DropReason {
    /// Every reason, in the order they are tested.
    pub const ALL: [DropReason; 6] = [
        DropReason::UnknownId,
        DropReason::SelfRange,
        DropReason::StationToStation,
        DropReason::BadRange,
        DropReason::OutsideEpochs,
        DropReason::Superseded,
    ];

    /// A short description for the report.
    pub fn describe(self) -> &'static str {
        match self {
            DropReason::UnknownId => "unknown id (not in the id map)",
            DropReason::SelfRange => "self-range (from = to, or two tags of one UAV)",
            DropReason::StationToStation => "station-to-station range",
            DropReason::BadRange => "non-positive or non-finite range",
            DropReason::OutsideEpochs => "outside every epoch window",
            DropReason::Superseded => "superseded by a nearer measurement",
        }
    }
}

/// One parsed line of the range log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Measurement {
    /// 1-based line in the log.
    pub line: usize,
    /// Measurement time, s (finite).
    pub t: f64,
    pub from: u64,
    pub to: u64,
    /// Range, m (any number; checked by [`classify`]).
    pub range: f64,
}

/// Reads the range log `text` (input `file`).
pub(super) fn parse_log(file: &str, text: &str) -> Result<Vec<Measurement>, ImportError> {
    let table = Table::parse(file, text, COLS)?;
    let mut out = Vec::new();
    table.each(|r| {
        out.push(Measurement {
            line: r.line,
            t: r.finite(0)?,
            from: r.int(1, "a non-negative integer log id")?,
            to: r.int(2, "a non-negative integer log id")?,
            range: r.number(3)?,
        });
        Ok(())
    })?;
    Ok(out)
}

/// The row a candidate is for; the order is that of the dataset (U-B rows
/// by UAV and station, U-U rows by UAV and peer).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Link {
    /// `ub.csv` row `uav`, `station`.
    Ub {
        /// The UAV.
        uav: usize,
        /// The station's site id.
        station: usize,
    },
    /// `uu.csv` row `uav`, `peer`: the copy `uav` holds.
    Uu {
        /// The UAV holding the row.
        uav: usize,
        /// The other UAV.
        peer: usize,
    },
}

/// A measurement offered to one row of one epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Candidate {
    pub epoch: u32,
    pub link: Link,
    pub t: f64,
    pub range: f64,
    /// The log ids of the two ends, the row holder's end first: two
    /// candidates of one link with different pairs come from different tags.
    pub pair: (u64, u64),
    pub line: usize,
}

/// What [`classify`] makes of a log line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Fate {
    Dropped(DropReason),
    /// One candidate, or two (U-U with [`UuRows::Both`]).
    Candidates(Candidate, Option<Candidate>),
}

/// The fate of measurement `m`: dropped (the first reason that applies, in
/// the order of [`DropReason::ALL`]) or its candidates.
pub(super) fn classify(m: &Measurement, ids: &IdMap, epochs: &Epochs, uu_rows: UuRows) -> Fate {
    let (Some(a), Some(b)) = (ids.node(m.from), ids.node(m.to)) else {
        return Fate::Dropped(DropReason::UnknownId);
    };
    let link = match (a, b) {
        _ if m.from == m.to => return Fate::Dropped(DropReason::SelfRange),
        (Node::Tag { uav: i }, Node::Tag { uav: j }) if i == j => {
            return Fate::Dropped(DropReason::SelfRange);
        }
        (Node::Station { .. }, Node::Station { .. }) => {
            return Fate::Dropped(DropReason::StationToStation);
        }
        (Node::Tag { uav }, Node::Station { station })
        | (Node::Station { station }, Node::Tag { uav }) => Link::Ub { uav, station },
        (Node::Tag { uav }, Node::Tag { uav: peer }) => Link::Uu { uav, peer },
    };
    if !(m.range.is_finite() && m.range > 0.0) {
        return Fate::Dropped(DropReason::BadRange);
    }
    let Some(epoch) = epochs.index(m.t) else {
        return Fate::Dropped(DropReason::OutsideEpochs);
    };
    let tag_first = match (a, link) {
        (Node::Station { .. }, _) => (m.to, m.from),
        _ => (m.from, m.to),
    };
    let first = Candidate {
        epoch,
        link,
        t: m.t,
        range: m.range,
        pair: tag_first,
        line: m.line,
    };
    let second = match (link, uu_rows) {
        (Link::Uu { uav, peer }, UuRows::Both) => Some(Candidate {
            link: Link::Uu {
                uav: peer,
                peer: uav,
            },
            pair: (m.to, m.from),
            ..first
        }),
        _ => None,
    };
    Fate::Candidates(first, second)
}
