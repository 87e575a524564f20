//! The station coordinates: a `site.csv` (ENU metres) or a
//! `site_geodetic.csv` (WGS-84) as in docs/formats.md, told apart by their
//! columns. A geodetic site is converted to ENU about its reference station
//! with the dataset module's [`geodetic_to_enu`], and the dataset keeps its
//! geodetic origin (so it is written back as `site_geodetic.csv`).

use std::collections::BTreeMap;

use crate::dataset::geodetic::geodetic_to_enu;
use crate::dataset::{Location, Site, Station};

use super::error::{ImportError, value_error};
use super::table::{Table, header_fields};

const ENU_COLS: &[&str] = &["station", "e_m", "n_m", "u_m", "reference"];
const GEODETIC_COLS: &[&str] = &["station", "lat_deg", "lon_deg", "h_m", "reference"];

/// Reads the site file `text` (input `file`): ENU when its header has
/// `e_m`, geodetic when it has `lat_deg` (then every column of that kind is
/// required, as in docs/formats.md).
pub fn parse_site(file: &str, text: &str) -> Result<Site, ImportError> {
    let geodetic = header_fields(text).contains(&"lat_deg");
    let table = Table::parse(file, text, if geodetic { GEODETIC_COLS } else { ENU_COLS })?;
    // id -> (coordinates, line)
    let mut rows: BTreeMap<usize, ([f64; 3], usize)> = BTreeMap::new();
    let mut reference: Option<(usize, usize)> = None;
    table.each(|r| {
        let id: usize = r.int(0, "a non-negative integer station id")?;
        let c = [r.finite(1)?, r.finite(2)?, r.finite(3)?];
        if geodetic {
            if c[0].abs() > 90.0 {
                return Err(value_error(r.loc(1), "a latitude in [-90, 90] degrees", r.text(1)));
            }
            if !(-180.0..=360.0).contains(&c[1]) {
                return Err(value_error(r.loc(2), "a longitude in [-180, 360] degrees", r.text(2)));
            }
        }
        let is_ref = r.flag(4)?;
        if let Some(&(_, first_line)) = rows.get(&id) {
            return Err(ImportError::Duplicate {
                loc: r.loc(0).into(),
                what: format!("station {id}"),
                first_line,
            });
        }
        if is_ref {
            if let Some((first, first_line)) = reference {
                return Err(ImportError::Invalid {
                    loc: r.loc(4).into(),
                    message: format!(
                        "expected exactly one station with reference = 1, found station {id} as well as station {first} (line {first_line})"
                    ),
                });
            }
            reference = Some((id, r.line));
        }
        rows.insert(id, (c, r.line));
        Ok(())
    })?;
    let Some((reference, _)) = reference else {
        return Err(ImportError::Invalid {
            loc: Location::named(file, "reference").into(),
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
