//! Errors of the dataset reader, writer and validator.
//!
//! Every error about the content of a dataset carries a [`Location`]: the file
//! name (as in docs/formats.md, e.g. `ub.csv`), the 1-based line as in the file
//! (the header is line 1 when nothing precedes it; blank and `#` lines count),
//! and, when one column is at fault, its 1-based index in the file and its
//! name. Messages read like
//! `ub.csv:17:5 (range_m): expected a positive finite number, found "-3"`.
//!
//! For an in-memory dataset ([`Dataset::validate`](super::Dataset::validate))
//! the line is the one the row would have in the file
//! [`write_dataset`](super::write_dataset) writes (row index + 2) and the
//! column is the documented one.

use std::fmt;
use std::path::PathBuf;

/// Where in a dataset a problem is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// File name inside the dataset directory, e.g. `ub.csv`.
    pub file: String,
    /// 1-based line number in the file (header = line 1 when first).
    pub line: Option<usize>,
    /// 1-based column (field) index in that line; for `dataset.toml`, the
    /// 1-based character column.
    pub column: Option<usize>,
    /// Column name (CSV header name, or TOML key path such as `period[1].uav`).
    pub name: Option<String>,
}

impl Location {
    /// A whole file.
    pub fn file(file: &str) -> Self {
        Self {
            file: file.to_owned(),
            line: None,
            column: None,
            name: None,
        }
    }

    /// A whole line of a file.
    pub fn line(file: &str, line: usize) -> Self {
        Self {
            line: Some(line),
            ..Self::file(file)
        }
    }

    /// One field of a line.
    pub fn field(file: &str, line: usize, column: usize, name: &str) -> Self {
        Self {
            file: file.to_owned(),
            line: Some(line),
            column: Some(column),
            name: Some(name.to_owned()),
        }
    }

    /// A named item (e.g. a TOML key) of a file, without a line.
    pub fn named(file: &str, name: &str) -> Self {
        Self {
            name: Some(name.to_owned()),
            ..Self::file(file)
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.column {
                write!(f, ":{col}")?;
            }
        }
        if let Some(name) = &self.name {
            write!(f, " ({name})")?;
        }
        Ok(())
    }
}

/// Why a dataset could not be read, written or validated.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A required file is not in the dataset directory.
    #[error("{file}: required file is missing from {}", dir.display())]
    MissingFile { dir: PathBuf, file: String },

    /// The operating system refused a read, write or directory creation.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A header problem: a missing, unknown or repeated column, or no header.
    #[error("{loc}: {message}")]
    Header { loc: Box<Location>, message: String },

    /// A data line with too few or too many fields.
    #[error("{loc}: expected {expected} fields ({columns}), found {found}")]
    FieldCount {
        loc: Box<Location>,
        expected: usize,
        found: usize,
        columns: String,
    },

    /// A value that is not what the column holds (not a number, not finite,
    /// not positive, not an integer id, not 0/1, out of range, ...).
    #[error("{loc}: expected {expected}, found \"{found}\"")]
    Value {
        loc: Box<Location>,
        expected: String,
        found: String,
    },

    /// A UAV id at or above `dataset.toml`'s `uavs`.
    #[error("{loc}: expected a UAV id below {uavs} (dataset.toml uavs), found {id}")]
    UnknownUav {
        loc: Box<Location>,
        id: usize,
        uavs: usize,
    },

    /// A station id that `site.csv` does not list.
    #[error("{loc}: expected a station id listed in the site ({known}), found {id}")]
    UnknownStation {
        loc: Box<Location>,
        id: usize,
        known: String,
    },

    /// An epoch below the one of an earlier row of the same file.
    #[error("{loc}: epochs must ascend: expected an epoch >= {previous}, found {found}")]
    EpochBackwards {
        loc: Box<Location>,
        previous: u32,
        found: u32,
    },

    /// A second row for the same link (or UAV, or station) in one epoch.
    #[error("{loc}: duplicate row for {what} (first given at line {first_line})")]
    Duplicate {
        loc: Box<Location>,
        what: String,
        first_line: usize,
    },

    /// A `t_s` that differs from the one given earlier for the same epoch, or
    /// that does not increase with the epoch; a `t_meas_s` too far from its
    /// row's `t_s`.
    #[error("{loc}: {message}")]
    Time { loc: Box<Location>, message: String },

    /// No, or more than one, designated reference station.
    #[error("{loc}: {message}")]
    Reference { loc: Box<Location>, message: String },

    /// A `format_version` this reader does not know.
    #[error("{loc}: expected format_version 1, 2 or 3, found {found}")]
    FormatVersion { loc: Box<Location>, found: String },

    /// `dataset.toml` is not valid TOML or does not have the expected keys.
    #[error("{loc}: {message}")]
    Toml { loc: Box<Location>, message: String },

    /// Any other broken rule (e.g. init.csv without a row for some UAV, an
    /// empty period window, an in-memory dataset whose rows are not sorted).
    #[error("{loc}: {message}")]
    Invalid { loc: Box<Location>, message: String },
}

impl DatasetError {
    /// The location of the problem, when it is about a dataset's content.
    pub fn location(&self) -> Option<&Location> {
        match self {
            Self::MissingFile { .. } | Self::Io { .. } => None,
            Self::Header { loc, .. }
            | Self::FieldCount { loc, .. }
            | Self::Value { loc, .. }
            | Self::UnknownUav { loc, .. }
            | Self::UnknownStation { loc, .. }
            | Self::EpochBackwards { loc, .. }
            | Self::Duplicate { loc, .. }
            | Self::Time { loc, .. }
            | Self::Reference { loc, .. }
            | Self::FormatVersion { loc, .. }
            | Self::Toml { loc, .. }
            | Self::Invalid { loc, .. } => Some(loc.as_ref()),
        }
    }
}
