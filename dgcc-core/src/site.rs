//! The ground stations (pseudolites) a filter ranges to, in the local ENU frame.

use crate::error::Error;
use crate::real::Real;
use heapless::Vec;

/// The stand-in site of spec §9 (ENU metres, heights above the site datum;
/// BS0, id 0, is the master and reference): the six stations the
/// simulations, examples, tests and benchmarks use. Pairwise distances
/// 10-54.5 km.
pub const SPEC_SITE_ENU: [[f64; 3]; 6] = [
    [0.0, 0.0, 52.0],
    [8000.0, 6000.0, 47.0],
    [-12000.0, 17000.0, 61.0],
    [-21000.0, -11000.0, 44.0],
    [8000.0, -19000.0, 58.0],
    [33000.0, -4000.0, 39.0],
];

/// Surveyed station positions, ENU metres, indexed by station id `0..len`,
/// with one designated reference (master) station (spec §3).
///
/// Invariant: `1 <= len <= B`, every coordinate finite, `reference < len`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Site<T, const B: usize> {
    positions: Vec<[T; 3], B>,
    reference: usize,
}

impl<T: Real, const B: usize> Site<T, B> {
    /// Builds a site from station positions (id = index) and the reference id.
    pub fn new(positions: &[[T; 3]], reference: usize) -> Result<Self, Error> {
        if positions.len() > B {
            return Err(Error::TooManyStations);
        }
        if reference >= positions.len() {
            return Err(Error::BadReference);
        }
        if positions.iter().flatten().any(|v| !v.finite()) {
            return Err(Error::NonFiniteInput);
        }
        let mut v = Vec::new();
        for p in positions {
            // Cannot fail: the length was checked above.
            if v.push(*p).is_err() {
                return Err(Error::TooManyStations);
            }
        }
        Ok(Site {
            positions: v,
            reference,
        })
    }

    /// Number of stations.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Never true for a constructed site.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The designated reference station's id.
    pub fn reference(&self) -> usize {
        self.reference
    }

    /// Station `id`'s position, or `None` for an unknown id.
    pub fn position(&self, id: usize) -> Option<[T; 3]> {
        self.positions.get(id).copied()
    }

    /// All positions, by id.
    pub fn positions(&self) -> &[[T; 3]] {
        &self.positions
    }

    /// The same site in another precision.
    pub fn cast<U: Real>(&self) -> Site<U, B> {
        let mut v = Vec::new();
        for p in &self.positions {
            let _ = v.push([
                U::lit(p[0].to_f64()),
                U::lit(p[1].to_f64()),
                U::lit(p[2].to_f64()),
            ]);
        }
        Site {
            positions: v,
            reference: self.reference,
        }
    }
}
