//! One row per epoch and link: the nearest measurement, merged with its
//! same-time partners from the UAV's other tags.
//!
//! Among the candidates of one link in one epoch window (all within half an
//! epoch period of the epoch time `t_k`):
//!
//! 1. the *nearest*, `m*`, minimises `|t - t_k|` (ties: the earlier time,
//!    then the earlier line);
//! 2. for every other tag pair of the link (another tag of the UAV, or of
//!    the peer, see [`Candidate::pair`]), the candidate of that pair nearest
//!    to `t(m*)` (ties: the earlier) is a *same-time partner* when
//!    `|t - t(m*)| <= same_time_s`; partners must lie in the same epoch
//!    window;
//! 3. the row's range is the mean of the ranges of `m*` and its partners,
//!    its `t_meas_s` the mean of their times (so it stays in the window);
//! 4. every other candidate of the group is superseded.

use super::epochs::Epochs;
use super::ranges::{Candidate, Link};

/// The row chosen for one epoch and link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Chosen {
    pub epoch: u32,
    pub link: Link,
    /// Measurement time (mean time when merged), s.
    pub t_meas: f64,
    /// Range (mean range when merged), m.
    pub range: f64,
    /// Number of measurements in the row (1: not merged).
    pub merged: usize,
}

/// Chooses the rows of `cands` (reordered); returns them in (epoch, link)
/// order with the number of superseded candidates.
pub(super) fn select(
    cands: &mut [Candidate],
    epochs: &Epochs,
    same_time_s: f64,
) -> (Vec<Chosen>, usize) {
    cands.sort_by(|a, b| {
        (a.epoch, a.link)
            .cmp(&(b.epoch, b.link))
            .then(a.t.total_cmp(&b.t))
            .then(a.line.cmp(&b.line))
    });
    let mut out = Vec::new();
    let mut superseded = 0;
    let mut pairs: Vec<(u64, u64)> = Vec::new();
    for group in cands.chunk_by(|a, b| (a.epoch, a.link) == (b.epoch, b.link)) {
        let tk = epochs.time(group[0].epoch);
        // Sorted by time then line: the first strict minimum is the tie-break.
        let nearest = argmin(group.iter().map(|c| (c.t - tk).abs()));
        let best = &group[nearest];
        let (mut sum_t, mut sum_r, mut n) = (best.t, best.range, 1usize);
        pairs.clear();
        pairs.extend(group.iter().map(|c| c.pair).filter(|&p| p != best.pair));
        pairs.sort_unstable();
        pairs.dedup();
        for &p in &pairs {
            let of_pair: Vec<&Candidate> = group.iter().filter(|c| c.pair == p).collect();
            let k = argmin(of_pair.iter().map(|c| (c.t - best.t).abs()));
            let c = of_pair[k];
            if (c.t - best.t).abs() <= same_time_s {
                sum_t += c.t;
                sum_r += c.range;
                n += 1;
            }
        }
        superseded += group.len() - n;
        out.push(Chosen {
            epoch: best.epoch,
            link: best.link,
            t_meas: sum_t / n as f64,
            range: sum_r / n as f64,
            merged: n,
        });
    }
    (out, superseded)
}

/// Index of the first smallest value (0 for an empty iterator).
fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, v) in values.enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    best.0
}
