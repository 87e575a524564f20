//! Observation rows of one UAV at one epoch (spec §3): U-U ranges and U-B
//! single differences, the reference station, and the guards.
//!
//! Input is plain values (link ids and metres); output is the sparse H, the
//! residual z and a per-link account of what was used and what was dropped.

use crate::real::Real;
use crate::site::Site;
use nalgebra::SVector;

/// A two-way range this UAV holds for its link to `peer`, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UuRange<T> {
    /// The other UAV's index, `0..L`.
    pub peer: usize,
    /// Clock-corrected two-way range, m.
    pub range_m: T,
}

/// A range from this UAV to station `station`, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UbRange<T> {
    /// The station id (index in the [`Site`]).
    pub station: usize,
    /// Clock- and troposphere-corrected range, m.
    pub range_m: T,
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
    fn empty(own: usize) -> Self {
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

/// Guard thresholds of §3.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Guards<T> {
    pub min_predicted: T,
    pub max_range: T,
}

fn check_range<T: Real>(range: T, guards: &Guards<T>) -> Result<(), DropReason> {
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

/// Builds the rows of UAV `own` from its prior `x` (spec §3).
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
    let mut uu_range = [T::zero(); L];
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
            check_range(o.range_m, guards).and_then(|()| {
                let rho0 = norm3(sub3(p_own, position(x, o.peer)));
                if rho0.finite() && rho0 >= guards.min_predicted {
                    Ok(())
                } else {
                    Err(DropReason::TooClose)
                }
            })
        };
        match verdict {
            Ok(()) => {
                uu_range[o.peer] = o.range_m;
                *status = LinkStatus::Used;
            }
            Err(r) => *status = LinkStatus::Dropped(r),
        }
    }
    for j in 0..L {
        if rep.peers[j] == LinkStatus::Used {
            let d = sub3(p_own, position(x, j));
            let rho0 = norm3(d);
            rows.push(
                scale3(d, T::one() / rho0),
                j as u8,
                uu_range[j] - rho0,
                j as u8,
            );
        }
    }
    rows.m_uu = rows.m;

    // U-B: validate, choose the reference, emit single differences.
    let mut ub_range = [T::zero(); B];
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
        let verdict = check_range(o.range_m, guards).and_then(|()| {
            let r0 = norm3(sub3(p_own, p_b));
            if r0.finite() && r0 >= guards.min_predicted {
                Ok(r0)
            } else {
                Err(DropReason::TooClose)
            }
        });
        match verdict {
            Ok(r0) => {
                ub_range[o.station] = o.range_m;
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
        let p_ref = site.position(reference).unwrap_or(p_own);
        let u_ref = scale3(sub3(p_own, p_ref), T::one() / rho0[reference]);
        for b in 0..B {
            if b == reference || rep.stations[b] != LinkStatus::Used {
                continue;
            }
            let Some(p_b) = site.position(b) else {
                continue;
            };
            let u_b = scale3(sub3(p_own, p_b), T::one() / rho0[b]);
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
