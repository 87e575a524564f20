//! The one error type of `dgcc import`.
//!
//! Every error about the content of an input carries a
//! [`Location`](crate::dataset::Location) (the dataset reader's): the input's
//! name as given (for example `flight.csv`), the 1-based line as in the file
//! (blank and `#` lines count), and, when one field is at fault, its 1-based
//! column and its name. For the id map (TOML) the column is the 1-based
//! character column and the name the key path, e.g. `uav[1].tags`. Messages
//! read like `flight.csv:17:4 (range_m): expected a number, found "abc"`.

use std::path::PathBuf;

use crate::dataset::{DatasetError, Location};

/// Why a log could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The operating system refused to read an input (or write the report).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },

    /// A header problem: no header, a missing, unknown or repeated column.
    #[error("{loc}: {message}")]
    Header {
        /// Where.
        loc: Box<Location>,
        /// What was expected and found.
        message: String,
    },

    /// A data line with too few or too many fields.
    #[error("{loc}: expected {expected} fields ({columns}), found {found}")]
    FieldCount {
        /// Where (the first missing or extra field).
        loc: Box<Location>,
        /// Number of columns of the header.
        expected: usize,
        /// Number of fields of the line.
        found: usize,
        /// The header's columns.
        columns: String,
    },

    /// A value that is not what its column or key holds.
    #[error("{loc}: expected {expected}, found \"{found}\"")]
    Value {
        /// Where.
        loc: Box<Location>,
        /// What the column holds.
        expected: String,
        /// The text found.
        found: String,
    },

    /// Something given twice that must be unique (a UAV or station of the
    /// id map, a log id, a station of the site, a truth sample time).
    #[error("{loc}: duplicate {what} (first given at line {first_line})")]
    Duplicate {
        /// Where the second one is.
        loc: Box<Location>,
        /// What is duplicated.
        what: String,
        /// Line of the first one.
        first_line: usize,
    },

    /// Any other broken rule of an input: the id map's schema or TOML
    /// syntax, a site without exactly one reference station, a station of the
    /// id map missing from the site, a log spanning too many epochs, a log
    /// without a usable range.
    #[error("{loc}: {message}")]
    Invalid {
        /// Where.
        loc: Box<Location>,
        /// What was expected and found.
        message: String,
    },

    /// An option out of its range (`--rate-hz`, `--same-time-s`, ...).
    #[error("--{option}: {message}")]
    Option {
        /// The option's name, without the dashes.
        option: &'static str,
        /// What was expected and found.
        message: String,
    },

    /// The imported dataset could not be written (or, a bug, does not
    /// validate).
    #[error("the imported dataset: {0}")]
    Dataset(#[from] DatasetError),
}

impl ImportError {
    /// The location of the problem, when it is about an input's content.
    pub fn location(&self) -> Option<&Location> {
        match self {
            Self::Header { loc, .. }
            | Self::FieldCount { loc, .. }
            | Self::Value { loc, .. }
            | Self::Duplicate { loc, .. }
            | Self::Invalid { loc, .. } => Some(loc),
            Self::Io { .. } | Self::Option { .. } | Self::Dataset(_) => None,
        }
    }
}

pub(super) fn value_error(loc: Location, expected: &str, found: impl ToString) -> ImportError {
    ImportError::Value {
        loc: Box::new(loc),
        expected: expected.to_owned(),
        found: found.to_string(),
    }
}

pub(super) fn invalid(loc: Location, message: impl Into<String>) -> ImportError {
    ImportError::Invalid {
        loc: Box::new(loc),
        message: message.into(),
    }
}

pub(super) fn option_error(option: &'static str, message: impl Into<String>) -> ImportError {
    ImportError::Option {
        option,
        message: message.into(),
    }
}
