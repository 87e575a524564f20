//! Observation rows of one UAV at one epoch (spec §3): U-U ranges and U-B
//! single differences, the reference station, and the guards.
//!
//! Input is plain values (link ids and metres); output is the sparse H, the
//! residual z and a per-link account of what was used and what was dropped.

use crate::real::Real;
use crate::site::Site;
use nalgebra::SVector;

/// A two-way range this UAV holds for its link to `peer`, metres, taken
/// `dt_s` seconds after the epoch (docs/algorithm.md §3, time-tagged ranges).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UuRange<T> {
    /// The other UAV's index, `0..L`.
    pub peer: usize,
    /// Clock-corrected two-way range, m.
    pub range_m: T,
    /// The range's measurement time minus the epoch time, s (0 for a range
    /// taken at the epoch; negative when taken before it). Both UAVs'
    /// predicted positions are taken at this one time. A value that is not
    /// finite or whose magnitude exceeds `Params::max_time_offset_s` drops
    /// the link ([`DropReason::TimeOffset`]).
    pub dt_s: T,
}

impl<T: Real> UuRange<T> {
    /// A range taken at the epoch (`dt_s = 0`).
    pub fn new(peer: usize, range_m: T) -> Self {
        Self::at(peer, range_m, T::zero())
    }

    /// A range taken `dt_s` seconds after the epoch (before it if negative).
    pub fn at(peer: usize, range_m: T, dt_s: T) -> Self {
        UuRange {
            peer,
            range_m,
            dt_s,
        }
    }

    /// The same range in another precision (rounding to nearest for `f32`).
    pub fn cast<U: Real>(&self) -> UuRange<U> {
        UuRange::at(
            self.peer,
            U::lit(self.range_m.to_f64()),
            U::lit(self.dt_s.to_f64()),
        )
    }
}

/// A range from this UAV to station `station`, metres, taken `dt_s` seconds
/// after the epoch (docs/algorithm.md §3, time-tagged ranges).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UbRange<T> {
    /// The station id (index in the [`Site`]).
    pub station: usize,
    /// Clock- and troposphere-corrected range, m.
    pub range_m: T,
    /// The range's measurement time minus the epoch time, s (0 for a range
    /// taken at the epoch; negative when taken before it). Each station's
    /// range is predicted at its own time, also within a single difference.
    /// A value that is not finite or whose magnitude exceeds
    /// `Params::max_time_offset_s` drops the link ([`DropReason::TimeOffset`]).
    pub dt_s: T,
}

impl<T: Real> UbRange<T> {
    /// A range taken at the epoch (`dt_s = 0`).
    pub fn new(station: usize, range_m: T) -> Self {
        Self::at(station, range_m, T::zero())
    }

    /// A range taken `dt_s` seconds after the epoch (before it if negative).
    pub fn at(station: usize, range_m: T, dt_s: T) -> Self {
        UbRange {
            station,
            range_m,
            dt_s,
        }
    }

    /// The same range in another precision (rounding to nearest for `f32`).
    pub fn cast<U: Real>(&self) -> UbRange<U> {
        UbRange::at(
            self.station,
            U::lit(self.range_m.to_f64()),
            U::lit(self.dt_s.to_f64()),
        )
    }
}

/// Why a link's range did not become (part of) a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DropReason {
    /// The range is NaN or infinite.
    NonFinite,
    /// The range is zero or negative.
    NonPositive,
    /// The range exceeds `Params::max_range_m`.
    Implausible,
    /// The predicted range is below `Params::min_predicted_range_m` (coincident
    /// positions): the direction is undefined.
    TooClose,
    /// A U-U range to the UAV itself.
    SelfLink,
    /// A U-U range given to a non-cooperative filter (S-EKF).
    NotCooperative,
    /// The only visible station: a single difference needs two.
    LoneStation,
    /// The range's time offset `dt_s` is not finite, or its magnitude
    /// exceeds `Params::max_time_offset_s`: the tag is corrupt or belongs
    /// to another epoch.
    TimeOffset,
}

/// What became of one link at this epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum LinkStatus {
    /// No range was given for this link.
    #[default]
    Absent,
    /// The range made a row.
    Used,
    /// The station is the reference of the single differences.
    Reference,
    /// The range was dropped.
    Dropped(DropReason),
}

/// Per-link account of one epoch's observations.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkReport<const L: usize, const B: usize> {
    /// By peer index.
    pub peers: [LinkStatus; L],
    /// By station id.
    pub stations: [LinkStatus; B],
    /// Ranges whose peer or station id is unknown (not below `L` / not in the site).
    pub unknown_ids: u16,
    /// Second and later ranges for a link already given this epoch (the
    /// first one decides the link's status; the others are ignored).
    pub duplicates: u16,
    /// The reference station of the single differences, if there is a U-B group.
    pub reference: Option<usize>,
    /// The reference differs from the one of the last epoch that had a U-B group.
    pub reference_changed: bool,
}

impl<const L: usize, const B: usize> Default for LinkReport<L, B> {
    fn default() -> Self {
        LinkReport {
            peers: [LinkStatus::Absent; L],
            stations: [LinkStatus::Absent; B],
            unknown_ids: 0,
            duplicates: 0,
            reference: None,
            reference_changed: false,
        }
    }
}

const NO_PEER: u8 = u8::MAX;

/// The epoch's rows: `m_uu` U-U rows (ascending peer) then `m - m_uu`
/// single differences (ascending station), spec §3 / paper eq. 26.
///
/// Row `r` of H is `g[r]` in the columns of the observing UAV's position
/// block and, for a U-U row, `-g[r]` in the peer's block. `z` is the residual
/// (observed minus predicted), which is the innovation (spec §1, closed loop).
#[derive(Clone, Copy, Debug)]
pub struct Rows<T, const M: usize> {
    pub(crate) m: usize,
    pub(crate) m_uu: usize,
    pub(crate) own: usize,
    pub(crate) g: [[T; 3]; M],
    peer: [u8; M],
    pub(crate) z: [T; M],
    /// Peer ids of U-U rows and station ids of single-difference rows.
    pub(crate) link: [u8; M],
    pub(crate) reference: Option<u8>,
}

impl<T: Real, const M: usize> Rows<T, M> {
    pub(crate) fn empty(own: usize) -> Self {
        Rows {
            m: 0,
            m_uu: 0,
            own,
            g: [[T::zero(); 3]; M],
            peer: [NO_PEER; M],
            z: [T::zero(); M],
            link: [0; M],
            reference: None,
        }
    }

    /// Rows with the given directions and peers (test support for the
    /// kernels' tests; residuals zero, no reference).
    #[cfg(test)]
    pub(crate) fn for_test(own: usize, rows: &[([T; 3], Option<u8>)]) -> Self {
        let mut out = Self::empty(own);
        for (i, (g, peer)) in rows.iter().take(M).enumerate() {
            out.g[i] = *g;
            out.peer[i] = peer.unwrap_or(NO_PEER);
            out.m = i + 1;
        }
        out.m_uu = rows.iter().take(M).filter(|r| r.1.is_some()).count();
        out
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.m
    }

    /// No rows at all.
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// Number of U-U rows (the first rows).
    pub fn uu_len(&self) -> usize {
        self.m_uu
    }

    /// Number of single-difference rows (after the U-U rows).
    pub fn ub_len(&self) -> usize {
        self.m - self.m_uu
    }

    /// The residual vector's first `len()` entries.
    pub fn residuals(&self) -> &[T] {
        &self.z[..self.m]
    }

    /// The peer block of row `r`, for a U-U row.
    #[inline(always)]
    pub(crate) fn peer_block(&self, r: usize) -> Option<usize> {
        let p = self.peer[r];
        (p != NO_PEER).then_some(p as usize)
    }

    /// Row `r` of H written densely into `out` (length `N`).
    pub fn h_row(&self, r: usize, out: &mut [T]) {
        out.iter_mut().for_each(|v| *v = T::zero());
        if r >= self.m {
            return;
        }
        for k in 0..3 {
            if let Some(v) = out.get_mut(3 * self.own + k) {
                *v = self.g[r][k];
            }
            if let Some(v) = self.peer_block(r).and_then(|pb| out.get_mut(3 * pb + k)) {
                *v = -self.g[r][k];
            }
        }
    }

    /// Re-forms the single differences against `station` (one of the
    /// single-difference stations; spec §11 [design]): with `z_b = e_ref -
    /// e_b` and `g_b = u_ref - u_b`, the rows against `c` are `z_b - z_c`,
    /// `g_b - g_c`, and the old reference's row is `-z_c`, `-g_c`. The rows
    /// stay in ascending station order. `false` (rows unchanged) if
    /// `station` has no single difference.
    pub(crate) fn rebase(&mut self, station: u8) -> bool {
        let Some(old) = self.reference else {
            return false;
        };
        let Some(ic) = (self.m_uu..self.m).find(|&i| self.link[i] == station) else {
            return false;
        };
        let (zc, gc) = (self.z[ic], self.g[ic]);
        for i in self.m_uu..self.m {
            if i == ic {
                self.z[i] = -zc;
                self.g[i] = [-gc[0], -gc[1], -gc[2]];
                self.link[i] = old;
            } else {
                self.z[i] -= zc;
                self.g[i] = sub3(self.g[i], gc);
            }
        }
        // Insertion sort of the single differences by station id (they all
        // have no peer block, so g, z and link move together).
        for i in (self.m_uu + 1)..self.m {
            let mut j = i;
            while j > self.m_uu && self.link[j - 1] > self.link[j] {
                self.link.swap(j - 1, j);
                self.z.swap(j - 1, j);
                self.g.swap(j - 1, j);
                j -= 1;
            }
        }
        self.reference = Some(station);
        true
    }

    /// The local-state mode's U-U row ([`crate::local`]): `g` in the own
    /// position block only (the neighbour's position is not in the state;
    /// its uncertainty goes into the row's noise). Counted as a U-U row;
    /// `false` (nothing added) when the rows are full.
    pub(crate) fn push_own_only(&mut self, g: [T; 3], z: T, link: u8) -> bool {
        let before = self.m;
        self.push(g, NO_PEER, z, link);
        self.m_uu = self.m;
        self.m > before
    }

    fn push(&mut self, g: [T; 3], peer: u8, z: T, link: u8) {
        // Capacity is M = (L - 1) + (B - 1) and the builder emits at most
        // one row per peer and per non-reference station, so this never
        // overflows; the guard keeps it panic-free regardless.
        if self.m < M {
            self.g[self.m] = g;
            self.peer[self.m] = peer;
            self.z[self.m] = z;
            self.link[self.m] = link;
            self.m += 1;
        }
    }
}

fn sub3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm3<T: Real>(a: [T; 3]) -> T {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn scale3<T: Real>(a: [T; 3], s: T) -> [T; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Position block `u` of a state vector.
pub(crate) fn position<T: Real, const N: usize>(x: &SVector<T, N>, u: usize) -> [T; 3] {
    [x[3 * u], x[3 * u + 1], x[3 * u + 2]]
}

/// Velocity block `u` of a state vector (`x = [p; v]`, spec §1).
fn velocity<T: Real, const N: usize>(x: &SVector<T, N>, u: usize) -> [T; 3] {
    let v = 3 * u + N / 2;
    [x[v], x[v + 1], x[v + 2]]
}

/// The line-of-sight vector `p_own - p_b` from station position `p_b`,
/// `dt` seconds after the epoch: `(p_own + v_own dt) - p_b`, formed as
/// `(p_own - p_b) + v_own dt`. Exactly `p_own - p_b` when `dt == 0`: no
/// `v * 0` is added (nor the velocity read), so a range taken at the epoch
/// runs the arithmetic of an untagged one bit for bit.
#[inline(always)]
fn to_station<T: Real, const N: usize>(
    p_own: [T; 3],
    p_b: [T; 3],
    x: &SVector<T, N>,
    own: usize,
    dt: T,
) -> [T; 3] {
    let d = sub3(p_own, p_b);
    if dt == T::zero() {
        return d;
    }
    let v = velocity(x, own);
    [d[0] + v[0] * dt, d[1] + v[1] * dt, d[2] + v[2] * dt]
}

/// The vector `p_own - p_j` to peer `j`, both `dt` seconds after the epoch:
/// `(p_own - p_j) + (v_own - v_j) dt`; exactly `p_own - p_j` when `dt == 0`
/// (see [`to_station`]).
#[inline(always)]
fn to_peer<T: Real, const N: usize>(
    p_own: [T; 3],
    x: &SVector<T, N>,
    own: usize,
    j: usize,
    dt: T,
) -> [T; 3] {
    let d = sub3(p_own, position(x, j));
    if dt == T::zero() {
        return d;
    }
    let w = sub3(velocity(x, own), velocity(x, j));
    [d[0] + w[0] * dt, d[1] + w[1] * dt, d[2] + w[2] * dt]
}

/// Guard thresholds of §3.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Guards<T> {
    pub min_predicted: T,
    pub max_range: T,
    /// Largest accepted `|dt_s|`, s (`Params::max_time_offset_s`).
    pub max_time_offset: T,
}

pub(crate) fn check_range<T: Real>(range: T, guards: &Guards<T>) -> Result<(), DropReason> {
    if !range.finite() {
        Err(DropReason::NonFinite)
    } else if range <= T::zero() {
        Err(DropReason::NonPositive)
    } else if range > guards.max_range {
        Err(DropReason::Implausible)
    } else {
        Ok(())
    }
}

pub(crate) fn check_time<T: Real>(dt: T, guards: &Guards<T>) -> Result<(), DropReason> {
    // `max_time_offset` is finite (`Params::validate`), so this one
    // comparison also refuses NaN (compares false) and infinities.
    if dt.abs() <= guards.max_time_offset {
        Ok(())
    } else {
        Err(DropReason::TimeOffset)
    }
}

/// Builds the rows of UAV `own` from its prior `x` (spec §3).
///
/// **Time-tagged ranges** (docs/algorithm.md §3). A range is predicted at
/// its own measurement time, `dt_s` seconds after the epoch, from the
/// prior's constant velocity: the own position is `p + v dt`, for a U-U row
/// the peer's is `p_j + v_j dt` (the same `dt`: a two-way range is one
/// measurement at one time), a station stays where it is; the direction `g`
/// is taken at that time too, and each range of a single difference uses
/// its own station's `dt`. `dt == 0` skips the velocity term, so an
/// untagged range gives bit for bit the rows it gave before tags existed.
///
/// H keeps only its position columns. Exactly, `d rho / d v = dt g` (own
/// block; `-dt g` in the peer's, `dt_ref u_ref - dt_b u_b` for a single
/// difference): per row at most `|dt|` times the position columns, with
/// `|dt| <= max_time_offset_s` (0.5 s) and about half an epoch (0.05 s at
/// 10 Hz) for real loggers. Dropping them neglects the term `dt g . dv` of
/// the linearised range, whose std is `|dt| sqrt(g^T P_vv g)`: 0.025 m for
/// `dt` = 0.05 s and a 0.5 m/s velocity std, 0.25 m at the 0.5 s bound,
/// against range noises of 1.5-2 m; it also forgoes the (as small)
/// velocity information of the tag. Keeping them is not cheap with the
/// sparse kernels (`kernels`): a row stores one 3-vector `g` and the peer,
/// and every product with H would need a second 3-vector per row in the
/// velocity blocks (twice the non-zeros, each kernel rewritten).
///
/// `previous_reference` is the reference of the last epoch with a U-B group,
/// for the change report. Never panics: every bad value becomes a
/// [`DropReason`] or an unknown-id count.
pub(crate) fn build<T: Real, const L: usize, const N: usize, const B: usize, const M: usize>(
    own: usize,
    x: &SVector<T, N>,
    site: &Site<T, B>,
    uu: &[UuRange<T>],
    ub: &[UbRange<T>],
    cooperative: bool,
    guards: &Guards<T>,
    previous_reference: Option<usize>,
) -> (Rows<T, M>, LinkReport<L, B>) {
    let mut rows = Rows::empty(own);
    let mut rep = LinkReport::<L, B>::default();
    let p_own = position(x, own);

    // U-U: validate in input order (first of duplicates wins), emit by ascending peer.
    // Per used peer: range, line of sight p_own - p_j at the range's time
    // and its length (computed once, emitted below).
    let mut uu_range = [T::zero(); L];
    let mut uu_los = [[T::zero(); 3]; L];
    let mut uu_rho0 = [T::zero(); L];
    for o in uu {
        let Some(status) = rep.peers.get_mut(o.peer) else {
            rep.unknown_ids = rep.unknown_ids.saturating_add(1);
            continue;
        };
        if *status != LinkStatus::Absent {
            rep.duplicates = rep.duplicates.saturating_add(1);
            continue;
        }
        let verdict = if o.peer == own {
            Err(DropReason::SelfLink)
        } else if !cooperative {
            Err(DropReason::NotCooperative)
        } else {
            check_range(o.range_m, guards)
                .and_then(|()| check_time(o.dt_s, guards))
                .and_then(|()| {
                    let d = to_peer(p_own, x, own, o.peer, o.dt_s);
                    let rho0 = norm3(d);
                    if rho0.finite() && rho0 >= guards.min_predicted {
                        Ok((d, rho0))
                    } else {
                        Err(DropReason::TooClose)
                    }
                })
        };
        match verdict {
            Ok((d, rho0)) => {
                uu_range[o.peer] = o.range_m;
                uu_los[o.peer] = d;
                uu_rho0[o.peer] = rho0;
                *status = LinkStatus::Used;
            }
            Err(r) => *status = LinkStatus::Dropped(r),
        }
    }
    for j in 0..L {
        if rep.peers[j] == LinkStatus::Used {
            let rho0 = uu_rho0[j];
            rows.push(
                scale3(uu_los[j], T::one() / rho0),
                j as u8,
                uu_range[j] - rho0,
                j as u8,
            );
        }
    }
    rows.m_uu = rows.m;

    // U-B: validate, choose the reference, emit single differences.
    // Per used station: range, line of sight p_own - p_b at the range's
    // time and its length.
    let mut ub_range = [T::zero(); B];
    let mut ub_los = [[T::zero(); 3]; B];
    let mut rho0 = [T::zero(); B];
    let mut visible = 0usize;
    for o in ub {
        let Some(p_b) = site.position(o.station) else {
            rep.unknown_ids = rep.unknown_ids.saturating_add(1);
            continue;
        };
        let Some(status) = rep.stations.get_mut(o.station) else {
            rep.unknown_ids = rep.unknown_ids.saturating_add(1);
            continue;
        };
        if *status != LinkStatus::Absent {
            rep.duplicates = rep.duplicates.saturating_add(1);
            continue;
        }
        let verdict = check_range(o.range_m, guards)
            .and_then(|()| check_time(o.dt_s, guards))
            .and_then(|()| {
                let d = to_station(p_own, p_b, x, own, o.dt_s);
                let r0 = norm3(d);
                if r0.finite() && r0 >= guards.min_predicted {
                    Ok((d, r0))
                } else {
                    Err(DropReason::TooClose)
                }
            });
        match verdict {
            Ok((d, r0)) => {
                ub_range[o.station] = o.range_m;
                ub_los[o.station] = d;
                rho0[o.station] = r0;
                *status = LinkStatus::Used;
                visible += 1;
            }
            Err(r) => *status = LinkStatus::Dropped(r),
        }
    }
    if visible == 1 {
        for s in rep.stations.iter_mut() {
            if *s == LinkStatus::Used {
                *s = LinkStatus::Dropped(DropReason::LoneStation);
            }
        }
    } else if visible >= 2 {
        let designated = site.reference();
        let reference = if rep.stations.get(designated) == Some(&LinkStatus::Used) {
            designated
        } else {
            // Highest elevation of p_own - p_b above the station's horizon;
            // ties go to the lowest id (strict comparison in ascending order).
            // A choice of geometry: made at the epoch's prior position, not
            // at the ranges' times (it does not depend on the time tags).
            let mut best: Option<(usize, T)> = None;
            for b in 0..B {
                if rep.stations[b] != LinkStatus::Used {
                    continue;
                }
                let Some(p_b) = site.position(b) else {
                    continue;
                };
                let d = sub3(p_own, p_b);
                let el = d[2].atan2((d[0] * d[0] + d[1] * d[1]).sqrt());
                match best {
                    Some((_, e)) if el <= e => {}
                    _ => best = Some((b, el)),
                }
            }
            best.map_or(designated, |(b, _)| b)
        };
        let u_ref = scale3(ub_los[reference], T::one() / rho0[reference]);
        for b in 0..B {
            if b == reference || rep.stations[b] != LinkStatus::Used {
                continue;
            }
            let u_b = scale3(ub_los[b], T::one() / rho0[b]);
            let z = (ub_range[reference] - ub_range[b]) - (rho0[reference] - rho0[b]);
            rows.push(sub3(u_ref, u_b), NO_PEER, z, b as u8);
        }
        rep.stations[reference] = LinkStatus::Reference;
        rep.reference = Some(reference);
        rep.reference_changed = previous_reference.is_some_and(|p| p != reference);
        rows.reference = Some(reference as u8);
    }
    (rows, rep)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    fn guards() -> Guards<f64> {
        Guards {
            min_predicted: 1e-3,
            max_range: 1e6,
            max_time_offset: 0.5,
        }
    }

    /// One UAV (`x = [p; v]`, N = 6) at the origin flying 90 m/s east;
    /// station 0 (the reference) 1000 m due east, station 1 1000 m north.
    fn east() -> (SVector<f64, 6>, Site<f64, 2>) {
        let x = SVector::<f64, 6>::from([0.0, 0.0, 0.0, 90.0, 0.0, 0.0]);
        let site = Site::new(&[[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0]], 0).unwrap();
        (x, site)
    }

    fn build1(x: &SVector<f64, 6>, site: &Site<f64, 2>, ub: &[UbRange<f64>]) -> Rows<f64, 1> {
        build::<f64, 1, 6, 2, 1>(0, x, site, &[], ub, true, &guards(), None).0
    }

    /// The range to the east station taken 50 ms late is 4.5 m shorter
    /// (90 m/s * 0.05 s): 995.5 m. With its tag the predicted range is the
    /// same 995.5 m, so the single difference is 0 and the direction is
    /// still due east; without it, the residual is the full -4.5 m.
    #[test]
    fn a_late_range_to_an_east_station_by_hand() {
        let (x, site) = east();
        let tagged = build1(
            &x,
            &site,
            &[UbRange::at(0, 995.5, 0.05), UbRange::new(1, 1000.0)],
        );
        assert_eq!(tagged.len(), 1);
        // z = (995.5 - 1000) - (995.5 - 1000), every term exact in f64.
        assert_eq!(tagged.residuals(), &[0.0]);
        // u_ref = (4.5 - 1000, 0, 0) / 995.5 = (-1, 0, 0), u_1 = (0, -1, 0).
        assert_eq!(tagged.g[0], [-1.0, 1.0, 0.0]);
        let untagged = build1(
            &x,
            &site,
            &[UbRange::new(0, 995.5), UbRange::new(1, 1000.0)],
        );
        assert_eq!(untagged.residuals(), &[-4.5]);
        assert_eq!(untagged.g[0], [-1.0, 1.0, 0.0]);
    }

    /// Each range of a single difference is predicted at its own station's
    /// time: the reference 50 ms late, station 1 100 ms early, with the
    /// UAV now also climbing. Ranges from the truth at those times give
    /// residuals of zero (to rounding); the directions are those at the
    /// two times.
    #[test]
    fn single_difference_with_a_time_per_station() {
        let x = SVector::<f64, 6>::from([100.0, -50.0, 4500.0, 90.0, 10.0, 3.0]);
        let site = Site::new(&[[8000.0, 6000.0, 47.0], [-12000.0, 17000.0, 61.0]], 0).unwrap();
        let at = |dt: f64| [100.0 + 90.0 * dt, -50.0 + 10.0 * dt, 4500.0 + 3.0 * dt];
        let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let n = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let (d0, d1) = (
            d(at(0.05), [8000.0, 6000.0, 47.0]),
            d(at(-0.1), [-12000.0, 17000.0, 61.0]),
        );
        let (r0, r1) = (n(d0), n(d1));
        let rows = build1(
            &x,
            &site,
            &[UbRange::at(0, r0, 0.05), UbRange::at(1, r1, -0.1)],
        );
        assert_eq!(rows.len(), 1);
        assert!(rows.residuals()[0].abs() < 1e-9, "{:?}", rows.residuals());
        for k in 0..3 {
            let want = d0[k] / r0 - d1[k] / r1;
            assert!((rows.g[0][k] - want).abs() < 1e-15, "g[{k}]");
        }
        // Untagged, the same ranges leave the motion in the residual: to
        // first order 0.05 s times the reference's range rate v . u_0
        // (-69.545 m/s) minus -0.1 s times station 1's (+43.597 m/s), i.e.
        // -3.477 m + 4.360 m = +0.88 m.
        let e = build1(&x, &site, &[UbRange::new(0, r0), UbRange::new(1, r1)]);
        let z = e.residuals()[0];
        let x0 = [100.0, -50.0, 4500.0];
        let (e0, e1) = (
            d(x0, [8000.0, 6000.0, 47.0]),
            d(x0, [-12000.0, 17000.0, 61.0]),
        );
        let rate = |u: [f64; 3]| (90.0 * u[0] + 10.0 * u[1] + 3.0 * u[2]) / n(u);
        assert!((rate(e0) + 69.545).abs() < 1e-3 && (rate(e1) - 43.597).abs() < 1e-3);
        let first_order = 0.05 * rate(e0) + 0.1 * rate(e1);
        assert!((z - first_order).abs() < 0.01, "{z} vs {first_order}");
        assert!((z - 0.88).abs() < 0.01, "{z}");
    }

    /// U-U with both UAVs moving: UAV 0 at the origin flying 90 m/s east,
    /// UAV 1 1000 m east of it flying 90 m/s north. 50 ms late they are at
    /// (4.5, 0, 0) and (1000, 4.5, 0): the range is sqrt(995.5^2 + 4.5^2).
    /// Both UAVs' positions are taken at that one time.
    #[test]
    fn u_u_range_with_both_uavs_moving() {
        // x = [p0; p1; v0; v1] (N = 12).
        let x = SVector::<f64, 12>::from([
            0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 90.0, 0.0,
        ]);
        let site = Site::<f64, 2>::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 0).unwrap();
        let rho = (995.5f64 * 995.5 + 4.5 * 4.5).sqrt();
        let run = |uu: UuRange<f64>| {
            build::<f64, 2, 12, 2, 2>(0, &x, &site, &[uu], &[], true, &guards(), None).0
        };
        let tagged = run(UuRange::at(1, rho, 0.05));
        assert_eq!((tagged.len(), tagged.uu_len()), (1, 1));
        assert_eq!(tagged.residuals(), &[0.0]);
        let g = tagged.g[0];
        let want = [-995.5 / rho, -4.5 / rho, 0.0];
        assert!((0..3).all(|k| (g[k] - want[k]).abs() < 1e-15), "{g:?}");
        // H: +g in UAV 0's position block, -g in UAV 1's, nothing in the
        // velocity blocks (docs/algorithm.md §3, time-tagged ranges).
        let mut h = [0.0; 12];
        tagged.h_row(0, &mut h);
        assert_eq!(&h[..6], &[g[0], g[1], g[2], -g[0], -g[1], -g[2]]);
        assert_eq!(&h[6..], &[0.0; 6]);
        // Untagged: the 4.49 m the pair closed in 50 ms is left in z.
        let untagged = run(UuRange::new(1, rho));
        assert_eq!(untagged.residuals(), &[rho - 1000.0]);
        assert!((rho - 1000.0 + 4.4898).abs() < 1e-4);
        assert_eq!(untagged.g[0], [-1.0, 0.0, 0.0]);
    }

    /// A tag that is not finite or beyond `max_time_offset` (0.5 s) drops
    /// its link (both kinds); 0.5 s itself is accepted. The range guards
    /// come first, the geometry after.
    #[test]
    fn bad_time_offsets_drop_the_link() {
        let x = SVector::<f64, 12>::from([
            0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 90.0, 0.0,
        ]);
        let site = Site::<f64, 3>::new(
            &[[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, -1000.0, 0.0]],
            0,
        )
        .unwrap();
        let drop = LinkStatus::Dropped(DropReason::TimeOffset);
        for bad in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.5000001,
            -0.6,
            1e300,
        ] {
            let (rows, rep) = build::<f64, 2, 12, 3, 3>(
                0,
                &x,
                &site,
                &[UuRange::at(1, 1000.0, bad)],
                &[
                    UbRange::at(0, 1000.0, bad),
                    UbRange::new(1, 1000.0),
                    UbRange::at(2, 1000.0, -0.5),
                ],
                true,
                &guards(),
                None,
            );
            assert_eq!(rep.peers, [LinkStatus::Absent, drop], "{bad}");
            // Station 0 gone: the highest-elevation tie goes to station 1.
            assert_eq!(
                rep.stations,
                [drop, LinkStatus::Reference, LinkStatus::Used],
                "{bad}"
            );
            assert_eq!((rows.len(), rows.uu_len()), (1, 0));
            assert!(rows.residuals()[0].is_finite());
        }
        // A bad range is reported as such whatever its tag.
        let (_, rep) = build::<f64, 2, 12, 3, 3>(
            0,
            &x,
            &site,
            &[UuRange::at(1, f64::NAN, f64::NAN)],
            &[UbRange::at(0, -1.0, 9.0)],
            true,
            &guards(),
            None,
        );
        assert_eq!(rep.peers[1], LinkStatus::Dropped(DropReason::NonFinite));
        assert_eq!(
            rep.stations[0],
            LinkStatus::Dropped(DropReason::NonPositive)
        );
    }

    /// A tag that moves a UAV onto the other ends the link as too close:
    /// the guard is evaluated at the measurement time.
    #[test]
    fn too_close_is_judged_at_the_measurement_time() {
        // UAV 0 at the origin flying 100 m/s east, UAV 1 at rest 40 m east.
        let x = SVector::<f64, 12>::from([
            0.0, 0.0, 0.0, 40.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ]);
        let site = Site::<f64, 1>::new(&[[40.0, 0.0, 0.0]], 0).unwrap();
        let (rows, rep) = build::<f64, 2, 12, 1, 1>(
            0,
            &x,
            &site,
            &[UuRange::at(1, 1.0, 0.4)],
            &[UbRange::at(0, 1.0, 0.4)],
            true,
            &guards(),
            None,
        );
        assert!(rows.is_empty());
        assert_eq!(rep.peers[1], LinkStatus::Dropped(DropReason::TooClose));
        assert_eq!(rep.stations[0], LinkStatus::Dropped(DropReason::TooClose));
    }

    /// `dt = 0` (and `-0`) is today's arithmetic bit for bit: the rows equal
    /// the formulas of spec §3 at the epoch's positions, written out here
    /// as the builder had them before tags, and a zero tag on one link
    /// leaves its row bit-identical when another link is tagged.
    #[test]
    fn a_zero_tag_is_bit_identical_to_the_untagged_path() {
        let x = SVector::<f64, 18>::from([
            1234.5, -2345.25, 4501.125, 3000.1, 2000.2, 4499.9, -1000.3, 5000.7, 4600.1, 88.1,
            -12.3, 1.7, 90.5, 3.3, -0.4, -7.5, 89.9, 0.9,
        ]);
        let sites = crate::site::SPEC_SITE_ENU;
        let site = Site::<f64, 6>::new(&sites, 0).unwrap();
        let ranges = [4975.1, 8630.2, 22170.3, 24000.4, 20100.5, 32000.6];
        let (uu_r, zero) = ([2000.4, 6100.3], [0.0, -0.0]);
        let run = |dts: [f64; 2], ub_dt: f64| {
            let uu = [
                UuRange::at(1, uu_r[0], dts[0]),
                UuRange::at(2, uu_r[1], dts[1]),
            ];
            let ub: [UbRange<f64>; 6] = core::array::from_fn(|b| {
                UbRange::at(b, ranges[b], if b == 0 { ub_dt } else { 0.0 })
            });
            build::<f64, 3, 18, 6, 7>(0, &x, &site, &uu, &ub, true, &guards(), Some(0)).0
        };
        let new = {
            let uu = [UuRange::new(1, uu_r[0]), UuRange::new(2, uu_r[1])];
            let ub: [UbRange<f64>; 6] = core::array::from_fn(|b| UbRange::new(b, ranges[b]));
            build::<f64, 3, 18, 6, 7>(0, &x, &site, &uu, &ub, true, &guards(), Some(0)).0
        };
        // The formulas at the epoch, spelled out (spec §3).
        let p = [x[0], x[1], x[2]];
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let nrm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let sc = |a: [f64; 3], s: f64| [a[0] * s, a[1] * s, a[2] * s];
        let mut g = Vec::<[f64; 3]>::new();
        let mut z = Vec::<f64>::new();
        for (j, r) in [(1, uu_r[0]), (2, uu_r[1])] {
            let d = sub(p, [x[3 * j], x[3 * j + 1], x[3 * j + 2]]);
            let rho = nrm(d);
            g.push(sc(d, 1.0 / rho));
            z.push(r - rho);
        }
        let rho_ref = nrm(sub(p, sites[0]));
        let u_ref = sc(sub(p, sites[0]), 1.0 / rho_ref);
        for b in 1..6 {
            let rho_b = nrm(sub(p, sites[b]));
            g.push(sub(u_ref, sc(sub(p, sites[b]), 1.0 / rho_b)));
            z.push((ranges[0] - ranges[b]) - (rho_ref - rho_b));
        }
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        for rows in [new, run(zero, 0.0), run([-0.0, 0.0], -0.0)] {
            assert_eq!(rows.len(), 7);
            assert_eq!(bits(rows.residuals()), bits(&z));
            for r in 0..7 {
                assert_eq!(bits(&rows.g[r]), bits(&g[r]), "row {r}");
            }
        }
        // Peer 1 tagged: peer 2's row and the single differences unchanged.
        let one = run([0.03, 0.0], 0.0);
        assert_ne!(one.z[0].to_bits(), z[0].to_bits());
        assert_eq!(bits(&one.residuals()[1..]), bits(&z[1..]));
        // The reference tagged: every single difference moves, U-U does not.
        let r = run(zero, 0.03);
        assert_eq!(bits(&r.residuals()[..2]), bits(&z[..2]));
        assert!((2..7).all(|i| r.z[i].to_bits() != z[i].to_bits()));
    }

    #[test]
    fn cast_keeps_the_fields() {
        let a = UbRange::at(3, 4975.25, -0.0625).cast::<f32>();
        assert_eq!((a.station, a.range_m, a.dt_s), (3, 4975.25f32, -0.0625f32));
        let b = UuRange::at(2, 2000.5f32, 0.125).cast::<f64>();
        assert_eq!((b.peer, b.range_m, b.dt_s), (2, 2000.5, 0.125));
        assert_eq!(UbRange::new(1, 7.0f64).dt_s.to_bits(), 0);
    }
}
