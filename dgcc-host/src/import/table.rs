//! The CSV dialect of the import's inputs: the dataset's (docs/formats.md
//! "Common rules"), read line by line so that a long log is not held twice.
//!
//! UTF-8, one header row, comma separated, no quoting; a leading byte-order
//! mark is skipped, spaces around a field are ignored; blank lines and lines
//! whose first non-space character is `#` are skipped (also before the
//! header) but counted in line numbers. Columns are matched by name: every
//! documented column exactly once, no other column.
//!
//! (The `csv` crate is not used here: its record positions count lines
//! differently around comment and blank lines, and every error must name the
//! line as an editor shows it.)

use crate::dataset::Location;

use super::error::{ImportError, value_error};

/// A CSV input split into its header and a cursor over its data lines.
#[derive(Debug)]
pub(super) struct Table<'a> {
    file: &'a str,
    names: &'static [&'static str],
    /// The header's fields in file order.
    header: Vec<&'a str>,
    /// `map[doc]`: 0-based file column of documented column `doc`.
    map: Vec<usize>,
    /// The text after the header line, and the 1-based line it starts at.
    body: &'a str,
    body_line: usize,
}

/// The lines of `text` that are neither blank nor comments, with their
/// 1-based line numbers (`first` is the number of the first line of `text`).
fn content_lines(text: &str, first: usize) -> impl Iterator<Item = (usize, &str)> {
    text.split('\n')
        .enumerate()
        .map(move |(i, l)| (first + i, l.strip_suffix('\r').unwrap_or(l)))
        .filter(|(_, l)| {
            let t = l.trim();
            !t.is_empty() && !t.starts_with('#')
        })
}

/// The header fields of `text` (the first content line), trimmed; empty
/// when there is none.
pub(super) fn header_fields(text: &str) -> Vec<&str> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    content_lines(text, 1)
        .next()
        .map(|(_, h)| h.split(',').map(str::trim).collect())
        .unwrap_or_default()
}

impl<'a> Table<'a> {
    /// Reads the header of `text` (input `file`) against the documented
    /// columns `names`.
    pub fn parse(
        file: &'a str,
        text: &'a str,
        names: &'static [&'static str],
    ) -> Result<Self, ImportError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let expected = names.join(",");
        // The header: the first content line; the body starts after it.
        let mut offset = 0;
        let mut header = None;
        for (i, l) in text.split_inclusive('\n').enumerate() {
            offset += l.len();
            let t = l.trim();
            if !t.is_empty() && !t.starts_with('#') {
                header = Some((i + 1, l.trim_end_matches(['\n', '\r'])));
                break;
            }
        }
        let Some((header_line, header)) = header else {
            return Err(ImportError::Header {
                loc: Location::line(file, 1).into(),
                message: format!("expected the header {expected}, found no header line"),
            });
        };
        let header: Vec<&str> = header.split(',').map(str::trim).collect();
        let mut map = vec![usize::MAX; names.len()];
        for (i, h) in header.iter().enumerate() {
            let loc = Location::field(file, header_line, i + 1, h);
            match names.iter().position(|n| n == h) {
                None => {
                    return Err(ImportError::Header {
                        loc: loc.into(),
                        message: format!(
                            "unexpected column \"{h}\": expected the columns {expected}"
                        ),
                    });
                }
                Some(doc) if map[doc] != usize::MAX => {
                    return Err(ImportError::Header {
                        loc: loc.into(),
                        message: format!(
                            "column \"{h}\" given twice (first as column {}): expected the columns {expected}",
                            map[doc] + 1
                        ),
                    });
                }
                Some(doc) => map[doc] = i,
            }
        }
        if let Some(doc) = map.iter().position(|&m| m == usize::MAX) {
            return Err(ImportError::Header {
                loc: Location::field(file, header_line, doc + 1, names[doc]).into(),
                message: format!(
                    "missing column \"{}\": expected the columns {expected}, found {}",
                    names[doc],
                    header.join(",")
                ),
            });
        }
        Ok(Table {
            file,
            names,
            header,
            map,
            body: &text[offset..],
            body_line: header_line + 1,
        })
    }

    /// The 1-based file column of documented column `doc`.
    pub fn column(&self, doc: usize) -> usize {
        self.map[doc] + 1
    }

    /// Calls `f` on every data line, in file order; stops at the first error
    /// (a line with the wrong number of fields, or `f`'s).
    pub fn each(
        &self,
        mut f: impl FnMut(&Row<'_>) -> Result<(), ImportError>,
    ) -> Result<(), ImportError> {
        let mut fields: Vec<&str> = Vec::with_capacity(self.names.len());
        for (line, l) in content_lines(self.body, self.body_line) {
            fields.clear();
            fields.extend(l.split(',').map(str::trim));
            if fields.len() != self.names.len() {
                let (column, name) = if fields.len() < self.names.len() {
                    (fields.len() + 1, Some(self.header[fields.len()].to_owned()))
                } else {
                    (self.names.len() + 1, None)
                };
                return Err(ImportError::FieldCount {
                    loc: Box::new(Location {
                        file: self.file.to_owned(),
                        line: Some(line),
                        column: Some(column),
                        name,
                    }),
                    expected: self.names.len(),
                    found: fields.len(),
                    columns: self.header.join(","),
                });
            }
            f(&Row {
                table: self,
                line,
                fields: &fields,
            })?;
        }
        Ok(())
    }
}

/// One data line of a [`Table`]: documented columns are addressed by their
/// index in the table's `names`.
#[derive(Debug)]
pub(super) struct Row<'t> {
    table: &'t Table<'t>,
    /// 1-based line in the file.
    pub line: usize,
    fields: &'t [&'t str],
}

impl Row<'_> {
    /// The location of documented column `doc`.
    pub fn loc(&self, doc: usize) -> Location {
        Location::field(
            self.table.file,
            self.line,
            self.table.map[doc] + 1,
            self.table.names[doc],
        )
    }

    /// The text of documented column `doc`.
    pub fn text(&self, doc: usize) -> &str {
        self.fields[self.table.map[doc]]
    }

    /// A number in Rust's `f64` syntax, finite or not (`nan`, `inf` parse).
    pub fn number(&self, doc: usize) -> Result<f64, ImportError> {
        let s = self.text(doc);
        s.parse::<f64>()
            .map_err(|_| value_error(self.loc(doc), "a number", s))
    }

    /// A finite number.
    pub fn finite(&self, doc: usize) -> Result<f64, ImportError> {
        let s = self.text(doc);
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(value_error(self.loc(doc), "a finite number", s)),
        }
    }

    /// A non-negative decimal integer that fits `T` (`2`, not `2.0`, `-1`
    /// or `+2`).
    pub fn int<T: std::str::FromStr>(&self, doc: usize, what: &str) -> Result<T, ImportError> {
        let s = self.text(doc);
        if !s.is_empty()
            && s.bytes().all(|b| b.is_ascii_digit())
            && let Ok(v) = s.parse::<T>()
        {
            return Ok(v);
        }
        Err(value_error(self.loc(doc), what, s))
    }

    /// `0` or `1`.
    pub fn flag(&self, doc: usize) -> Result<bool, ImportError> {
        match self.text(doc) {
            "0" => Ok(false),
            "1" => Ok(true),
            s => Err(value_error(self.loc(doc), "0 or 1", s)),
        }
    }
}
