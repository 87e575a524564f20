//! The six-station site of spec §9 (a stand-in for the GH-LPS testbed).
//!
//! Local ENU frame in metres, origin at the site datum below BS0; heights
//! are above the site datum. BS0 (id 0) is the master and designated
//! reference station. Pairwise distances are 10.0-54.5 km.

use crate::dataset::{Site, Station};

use super::SimError;

/// Id of the designated reference (master) station.
pub const REFERENCE: usize = 0;

/// Station positions of spec §9, indexed by id: east, north, up in metres.
pub const STATIONS_ENU: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

/// The full six-station site (Exp. 1, 3, 4, the replay), reference BS0.
pub fn paper_site() -> Site {
    Site {
        stations: STATIONS_ENU
            .iter()
            .enumerate()
            .map(|(id, &enu)| Station { id, enu })
            .collect(),
        reference: REFERENCE,
        geodetic_origin: None,
    }
}

/// The sub-site holding only the stations `ids` (any order, no duplicates),
/// keeping their ids and positions and the designated reference; e.g.
/// `subset(&paper_site(), &[0, 1, 2, 3])` is the site of Exp. 2.
///
/// Errors: an id not in `site`, a duplicate id, or a subset without the
/// reference station.
pub fn subset(site: &Site, ids: &[usize]) -> Result<Site, SimError> {
    let mut stations = Vec::with_capacity(ids.len());
    for (k, &id) in ids.iter().enumerate() {
        if ids[..k].contains(&id) {
            return Err(SimError::BadSite(format!("station {id} listed twice")));
        }
        let st = site
            .stations
            .iter()
            .find(|s| s.id == id)
            .ok_or_else(|| SimError::BadSite(format!("station {id} is not in the site")))?;
        stations.push(*st);
    }
    if !ids.contains(&site.reference) {
        return Err(SimError::BadSite(format!(
            "the subset lacks the reference station {}",
            site.reference
        )));
    }
    stations.sort_by_key(|s| s.id);
    Ok(Site {
        stations,
        reference: site.reference,
        geodetic_origin: site.geodetic_origin,
    })
}

/// Elevation in radians of `p` above the local horizon of `station`:
/// `atan2(du, hypot(de, dn))` of `p - station` in the site ENU frame.
pub fn elevation(station: &[f64; 3], p: &[f64; 3]) -> f64 {
    let d = [p[0] - station[0], p[1] - station[1], p[2] - station[2]];
    d[2].atan2(d[0].hypot(d[1]))
}

/// Euclidean distance in metres.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_matches_spec_table() {
        let s = paper_site();
        assert_eq!(s.stations.len(), 6);
        assert_eq!(s.reference, 0);
        assert_eq!(s.stations[3].enu, [-21000.0, -11000.0, 44.0]);
        let mut dmin = f64::MAX;
        let mut dmax = 0.0f64;
        for a in &s.stations {
            for b in &s.stations {
                if a.id < b.id {
                    let d = distance(&a.enu, &b.enu);
                    dmin = dmin.min(d);
                    dmax = dmax.max(d);
                }
            }
        }
        // Spec: pairwise distances 10-54.5 km.
        assert!((dmin - 10_000.0).abs() < 1.0, "{dmin}");
        assert!((dmax - 54_500.0).abs() < 100.0, "{dmax}");
    }

    #[test]
    fn subset_of_exp2() {
        let s = subset(&paper_site(), &[3, 0, 2, 1]).unwrap();
        let ids: Vec<usize> = s.stations.iter().map(|s| s.id).collect();
        assert_eq!(ids, vec![0, 1, 2, 3]);
        assert_eq!(s.reference, 0);
        assert_eq!(s.stations[2].enu, [-12000.0, 17000.0, 61.0]);
        assert!(subset(&paper_site(), &[1, 2]).is_err());
        assert!(subset(&paper_site(), &[0, 9]).is_err());
        assert!(subset(&paper_site(), &[0, 1, 1]).is_err());
    }

    #[test]
    fn elevation_is_above_horizon() {
        let st = [0.0, 0.0, 0.0];
        assert!(
            (elevation(&st, &[1000.0, 0.0, 1000.0]) - std::f64::consts::FRAC_PI_4).abs() < 1e-12
        );
        assert!(elevation(&st, &[0.0, 1000.0, -10.0]) < 0.0);
    }
}
