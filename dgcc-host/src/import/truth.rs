//! The truth log, `t_s,uav,e_m,n_m,u_m`: reference positions of each UAV
//! (dataset UAV ids, in the site's ENU frame, metres) at their own times,
//! turned into `truth.csv` rows at the epoch times.
//!
//! * Samples are sorted by time per UAV; two samples of one UAV at the same
//!   time are an error (a velocity needs distinct times).
//! * A *gap* is a spacing between consecutive samples of one UAV longer
//!   than `gap_s`; the samples between gaps form *runs*.
//! * Velocity at a sample by differentiation within its run: the central
//!   difference `(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])` inside the run, the
//!   one-sided difference with the one neighbour at its two ends; a run of
//!   one sample has no velocity.
//! * At an epoch time `t_k` between two samples of one run (`t_i <= t_k <=
//!   t_{i+1}`), position and velocity are interpolated linearly between the
//!   two samples (a sample's own values when `t_k` is a sample time).
//!   Epochs before the first sample, after the last, inside a gap or at a
//!   one-sample run get no truth row: nothing is extrapolated.
//!
//! Exact for straight flight; for acceleration `a` and spacing `h` the
//! position interpolation errs by at most `a h^2 / 8`.

use crate::dataset::{Kinematic, Location, TruthRow};

use super::epochs::Epochs;
use super::error::{ImportError, value_error};
use super::table::Table;

const COLS: &[&str] = &["t_s", "uav", "e_m", "n_m", "u_m"];

/// One truth sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Sample {
    pub t: f64,
    pub pos: [f64; 3],
    pub line: usize,
}

/// Reads the truth log `text` (input `file`) of `uavs` UAVs: per UAV its
/// samples, sorted by time.
pub(super) fn parse_truth(
    file: &str,
    text: &str,
    uavs: usize,
) -> Result<Vec<Vec<Sample>>, ImportError> {
    let table = Table::parse(file, text, COLS)?;
    let mut per: Vec<Vec<Sample>> = vec![Vec::new(); uavs];
    table.each(|r| {
        let t = r.finite(0)?;
        let uav: usize = r.int(1, "a non-negative integer UAV id")?;
        if uav >= uavs {
            return Err(value_error(
                r.loc(1),
                &format!("a UAV id below {uavs} (the id map's UAVs)"),
                uav,
            ));
        }
        let pos = [r.finite(2)?, r.finite(3)?, r.finite(4)?];
        per[uav].push(Sample {
            t,
            pos,
            line: r.line,
        });
        Ok(())
    })?;
    for (uav, samples) in per.iter_mut().enumerate() {
        samples.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.line.cmp(&b.line)));
        if let Some(w) = samples.windows(2).find(|w| w[0].t == w[1].t) {
            return Err(ImportError::Duplicate {
                loc: Location::field(file, w[1].line, table.column(0), COLS[0]).into(),
                what: format!("truth sample of uav {uav} at t_s {}", w[1].t),
                first_line: w[0].line,
            });
        }
    }
    Ok(per)
}

/// How the truth covered one UAV's epochs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TruthCoverage {
    /// Samples of the UAV.
    pub samples: usize,
    /// Spacings longer than the gap limit.
    pub gaps: usize,
    /// Epochs with a truth row.
    pub epochs: usize,
    /// Epochs before the first sample.
    pub before: usize,
    /// Epochs after the last sample.
    pub after: usize,
    /// Epochs inside a gap (or at a one-sample run).
    pub in_gaps: usize,
}

/// The velocities at the samples (`None`: a one-sample run).
fn velocities(s: &[Sample], gap_s: f64) -> Vec<Option<[f64; 3]>> {
    let n = s.len();
    let joined = |i: usize| s[i + 1].t - s[i].t <= gap_s; // segment i -> i+1
    (0..n)
        .map(|i| {
            let prev = i > 0 && joined(i - 1);
            let next = i + 1 < n && joined(i);
            let (a, b) = match (prev, next) {
                (true, true) => (i - 1, i + 1),
                (false, true) => (i, i + 1),
                (true, false) => (i - 1, i),
                (false, false) => return None,
            };
            let dt = s[b].t - s[a].t;
            Some([0, 1, 2].map(|x| (s[b].pos[x] - s[a].pos[x]) / dt))
        })
        .collect()
}

/// The `truth.csv` rows at `epochs` from the samples `per` (per UAV, sorted
/// by time), sorted by (epoch, uav), with each UAV's coverage.
pub(super) fn truth_rows(
    per: &[Vec<Sample>],
    epochs: &Epochs,
    gap_s: f64,
) -> (Vec<TruthRow>, Vec<TruthCoverage>) {
    let mut rows = Vec::new();
    let mut cover = Vec::with_capacity(per.len());
    for (uav, s) in per.iter().enumerate() {
        let vel = velocities(s, gap_s);
        let mut c = TruthCoverage {
            samples: s.len(),
            gaps: s.windows(2).filter(|w| w[1].t - w[0].t > gap_s).count(),
            ..TruthCoverage::default()
        };
        let mut i = 0; // segment s[i] -> s[i + 1]
        for k in 0..epochs.count {
            let t = epochs.time(k);
            let state = if s.first().is_none_or(|f| t < f.t) {
                c.before += 1;
                None
            } else if s.last().is_some_and(|l| t > l.t) {
                c.after += 1;
                None
            } else {
                // s[0].t <= t <= s[n-1].t
                while i + 2 < s.len() && s[i + 1].t < t {
                    i += 1;
                }
                let at = |j: usize| {
                    vel[j].map(|v| Kinematic {
                        pos: s[j].pos,
                        vel: v,
                    })
                };
                let st = if t == s[i].t {
                    at(i)
                } else if s.len() > 1 && t == s[i + 1].t {
                    at(i + 1)
                } else if s[i + 1].t - s[i].t <= gap_s {
                    let w = (t - s[i].t) / (s[i + 1].t - s[i].t);
                    match (vel[i], vel[i + 1]) {
                        (Some(va), Some(vb)) => Some(Kinematic {
                            pos: [0, 1, 2]
                                .map(|x| s[i].pos[x] + w * (s[i + 1].pos[x] - s[i].pos[x])),
                            vel: [0, 1, 2].map(|x| va[x] + w * (vb[x] - va[x])),
                        }),
                        _ => None,
                    }
                } else {
                    None
                };
                if st.is_none() {
                    c.in_gaps += 1;
                }
                st
            };
            if let Some(state) = state {
                c.epochs += 1;
                rows.push(TruthRow {
                    epoch: k,
                    t_s: t,
                    uav,
                    state,
                });
            }
        }
        cover.push(c);
    }
    rows.sort_by_key(|r| (r.epoch, r.uav));
    (rows, cover)
}
