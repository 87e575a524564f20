//! Turn epochs and straight legs (the manoeuvre evaluation of spec §11).
//!
//! A UAV's *turn epochs* are those within `margin_s` (10 s) of an epoch at
//! which its true heading rate exceeds `rate_deg_s` (1 deg/s); the others
//! are its *straight* epochs. The heading is `atan2(v_e, v_n)` of the true
//! horizontal velocity, and its rate at epoch `k` is the wrapped heading
//! change from epoch `k - 1` to `k` over their time difference (the first
//! epoch of a UAV takes the rate of the second). Epochs before `from_epoch`
//! (the end of convergence) are in neither set.
//!
//! The sets are per UAV (the formation turns with per-UAV delays), so they
//! are returned as dataset periods `turn` and `straight` with `uav` set.

use std::f64::consts::PI;
use std::fmt::Write as _;

use crate::dataset::{Period, PeriodName, TruthRow};
use crate::montecarlo::{Acc, Task};
use crate::stats::{self, StatsError};

/// Period name of the turn epochs (`turn`).
pub const TURN: PeriodName = PeriodName::Turn;
/// Period name of the straight-leg epochs (`straight`).
pub const STRAIGHT: PeriodName = PeriodName::Straight;
/// Heading-rate threshold of a turn, deg/s (spec §11).
pub const RATE_DEG_S: f64 = 1.0;
/// Margin around a turning epoch, s (spec §11).
pub const MARGIN_S: f64 = 10.0;

/// Wraps an angle difference to `(-pi, pi]`.
fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Per UAV, the sorted epochs of its truth and whether each is a turn epoch
/// (`rate_deg_s` and `margin_s` as in the module docs).
fn classify(truth: &[TruthRow], uav: usize, rate_deg_s: f64, margin_s: f64) -> Vec<(u32, bool)> {
    let mut rows: Vec<&TruthRow> = truth.iter().filter(|r| r.uav == uav).collect();
    rows.sort_by_key(|r| r.epoch);
    let heading = |r: &TruthRow| r.state.vel[0].atan2(r.state.vel[1]);
    let rate: Vec<f64> = (0..rows.len())
        .map(|k| {
            let (a, b) = match k {
                0 if rows.len() > 1 => (rows[0], rows[1]),
                0 => return 0.0,
                _ => (rows[k - 1], rows[k]),
            };
            let dt = b.t_s - a.t_s;
            if dt > 0.0 {
                wrap(heading(b) - heading(a)).abs() / dt
            } else {
                0.0
            }
        })
        .collect();
    let limit = rate_deg_s.to_radians();
    let turning: Vec<f64> = rows
        .iter()
        .zip(&rate)
        .filter(|(_, w)| **w > limit)
        .map(|(r, _)| r.t_s)
        .collect();
    // Two-pointer sweep: is there a turning time within margin_s of t?
    let mut j = 0usize;
    rows.iter()
        .map(|r| {
            while j < turning.len() && turning[j] < r.t_s - margin_s {
                j += 1;
            }
            let near = j < turning.len() && turning[j] <= r.t_s + margin_s;
            (r.epoch, near)
        })
        .collect()
}

/// Half-open epoch windows of the consecutive epochs with `flag`.
fn windows(marks: &[(u32, bool)], flag: bool, from_epoch: u32) -> Vec<[u32; 2]> {
    let mut out: Vec<[u32; 2]> = Vec::new();
    for &(e, f) in marks.iter().filter(|m| m.0 >= from_epoch) {
        if f != flag {
            continue;
        }
        match out.last_mut() {
            Some(w) if w[1] == e => w[1] = e + 1,
            _ => out.push([e, e + 1]),
        }
    }
    out
}

/// The `turn` and `straight` periods of every UAV of `truth` from
/// `from_epoch` on, with the spec's thresholds. A UAV without a turn has no
/// `turn` period (an empty period is left out).
pub fn turn_periods(truth: &[TruthRow], uavs: usize, from_epoch: u32) -> Vec<Period> {
    let mut out = Vec::new();
    for uav in 0..uavs {
        let marks = classify(truth, uav, RATE_DEG_S, MARGIN_S);
        for (name, flag) in [(TURN, true), (STRAIGHT, false)] {
            let epochs = windows(&marks, flag, from_epoch);
            if !epochs.is_empty() {
                out.push(Period {
                    name,
                    uav: Some(uav),
                    epochs,
                });
            }
        }
    }
    out
}

/// One algorithm's errors on one epoch set (turn or straight), pooled over
/// the UAVs: the RMS over runs of each (epoch, UAV) in the set, then their
/// mean and 95th percentile.
#[derive(Clone, Debug, PartialEq)]
pub struct TurnRow {
    /// Candidate name.
    pub algo: String,
    /// [`TURN`] or [`STRAIGHT`].
    pub set: PeriodName,
    /// UAV-epochs in the set.
    pub uav_epochs: usize,
    /// Mean and P95 of the horizontal (east, north) RMS error, m.
    pub h_mean_m: f64,
    /// P95 of the horizontal RMS error, m.
    pub h_p95_m: f64,
    /// Mean of the 3D RMS error, m.
    pub mean_3d_m: f64,
    /// P95 of the 3D RMS error, m.
    pub p95_3d_m: f64,
}

/// The turn table of a task whose periods hold the per-UAV [`TURN`] and
/// [`STRAIGHT`] periods ([`turn_periods`]); empty when it has none.
pub fn turn_rows(task: &Task<'_>, accs: &[Acc]) -> Result<Vec<TurnRow>, StatsError> {
    let u = task.grid.uavs;
    let mut out = Vec::new();
    for (v, acc) in accs.iter().enumerate() {
        for set in [TURN, STRAIGHT] {
            let (mut h, mut d3) = (Vec::new(), Vec::new());
            for p in task.periods.iter().filter(|p| p.name == set) {
                let Some(i) = p.uav else { continue };
                for &t in &p.idx {
                    let n = acc.runs as f64;
                    h.push((acc.sum_sq_h[t * u + i] / n).sqrt());
                    d3.push((acc.sum_sq[t * u + i] / n).sqrt());
                }
            }
            if h.is_empty() {
                continue;
            }
            out.push(TurnRow {
                algo: task.variants[v].name.clone(),
                set,
                uav_epochs: h.len(),
                h_mean_m: stats::mean(&h)?,
                h_p95_m: stats::p95(&h)?,
                mean_3d_m: stats::mean(&d3)?,
                p95_3d_m: stats::p95(&d3)?,
            });
        }
    }
    Ok(out)
}

/// The turn table as Markdown: per algorithm, horizontal and 3D mean and
/// P95 on turn epochs and on straight legs, and the turn/straight ratio of
/// the horizontal mean.
pub fn turns_md(scenario: &str, rows: &[TurnRow], runs: usize) -> String {
    let mut s = format!(
        "#### {scenario}: turn epochs and straight legs ({runs} MC runs)\n\n\
         Turn epochs: within {MARGIN_S} s of an epoch whose true heading rate exceeds \
         {RATE_DEG_S} deg/s, per UAV, from epoch 300 on; the RMS over runs of each UAV-epoch, \
         pooled over the UAVs.\n\n\
         | algorithm | turn: horiz. mean | horiz. P95 | 3D mean | 3D P95 | straight: horiz. mean | horiz. P95 | 3D mean | 3D P95 | turn / straight (horiz.) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut algos: Vec<&str> = Vec::new();
    for r in rows {
        if !algos.contains(&r.algo.as_str()) {
            algos.push(&r.algo);
        }
    }
    for a in algos {
        let get = |set| rows.iter().find(|r| r.algo == a && r.set == set);
        let (t, st) = (get(TURN), get(STRAIGHT));
        let cells = |r: Option<&TurnRow>| match r {
            Some(r) => format!(
                "{:.2} | {:.2} | {:.2} | {:.2}",
                r.h_mean_m, r.h_p95_m, r.mean_3d_m, r.p95_3d_m
            ),
            None => "- | - | - | -".into(),
        };
        let ratio = match (t, st) {
            (Some(t), Some(st)) => format!("{:.2}", t.h_mean_m / st.h_mean_m),
            _ => "-".into(),
        };
        let _ = writeln!(s, "| {a} | {} | {} | {ratio} |", cells(t), cells(st));
    }
    let n = |set| {
        rows.iter()
            .find(|r| r.set == set)
            .map_or(0, |r| r.uav_epochs)
    };
    let _ = writeln!(
        s,
        "\n{} turn and {} straight UAV-epochs; errors in metres.",
        n(TURN),
        n(STRAIGHT)
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Kinematic;

    /// A UAV at 90 m/s heading north, turning at 3 deg/s over epochs
    /// [400, 460) of a 10 Hz track.
    fn track() -> Vec<TruthRow> {
        let mut psi: f64 = 0.0;
        (0..1000u32)
            .map(|k| {
                if (400..460).contains(&k) {
                    psi += 0.3f64.to_radians();
                }
                TruthRow {
                    epoch: k,
                    t_s: f64::from(k) / 10.0,
                    uav: 0,
                    state: Kinematic {
                        pos: [0.0; 3],
                        vel: [90.0 * psi.sin(), 90.0 * psi.cos(), 0.0],
                    },
                }
            })
            .collect()
    }

    #[test]
    fn a_turn_and_its_ten_second_margin() {
        let p = turn_periods(&track(), 1, 300);
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].name, TURN);
        // Rates above 1 deg/s at epochs 400..=459; 10 s = 100 epochs around.
        assert_eq!(p[0].epochs, vec![[300, 560]]);
        assert_eq!(p[1].name, STRAIGHT);
        assert_eq!(p[1].epochs, vec![[560, 1000]]);
        let late = turn_periods(&track(), 1, 0);
        assert_eq!(late[1].epochs, vec![[0, 300], [560, 1000]]);
    }

    /// Two UAVs, four epochs, two runs: UAV 0 turns at epochs 0-1, UAV 1 at
    /// 2-3; the pooled turn set is {(0,0), (1,0), (2,1), (3,1)}.
    #[test]
    fn turn_table_pools_the_per_uav_sets_by_hand() {
        use crate::montecarlo::{Acc, Candidate, Grid, PeriodDef, Task, cells};
        let grid = Grid {
            uavs: 2,
            epochs: vec![0, 1, 2, 3],
            truth: vec![[0.0; 3]; 8],
        };
        let periods = vec![
            PeriodDef {
                name: TURN,
                uav: Some(0),
                idx: vec![0, 1],
            },
            PeriodDef {
                name: STRAIGHT,
                uav: Some(0),
                idx: vec![2, 3],
            },
            PeriodDef {
                name: TURN,
                uav: Some(1),
                idx: vec![2, 3],
            },
            PeriodDef {
                name: STRAIGHT,
                uav: Some(1),
                idx: vec![0, 1],
            },
        ];
        let cs = cells(&periods, 2);
        let task = Task {
            name: "t".into(),
            grid: grid.clone(),
            periods,
            cells: cs.clone(),
            variants: vec![Candidate {
                name: "a".into(),
                algo: dgcc_core::Algorithm::DEkf,
                params: dgcc_core::Params::default(),
                mode: Default::default(),
            }],
            make: Box::new(
                |_: u32| -> Result<(crate::engine::Prepared, crate::engine::Start), crate::Error> {
                    Err("unused".into())
                },
            ),
        };
        let mut acc = Acc::new(&grid, &cs);
        acc.runs = 2;
        // Summed over 2 runs: horizontal RMS per (t, uav) = sqrt(h / 2),
        // 3D = sqrt(v / 2). Turn set: h = 2, 8, 18, 32 -> 1, 2, 3, 4 m.
        acc.sum_sq_h = vec![2.0, 50.0, 8.0, 50.0, 50.0, 18.0, 50.0, 32.0];
        acc.sum_sq = acc.sum_sq_h.iter().map(|h| h * 4.0).collect();
        let rows = turn_rows(&task, &[acc]).unwrap();
        assert_eq!(rows.len(), 2);
        let t = &rows[0];
        assert_eq!((&t.set, t.uav_epochs), (&TURN, 4));
        assert!((t.h_mean_m - 2.5).abs() < 1e-12);
        // NumPy's linear P95 of [1, 2, 3, 4]: 3 + 0.85 = 3.85.
        assert!((t.h_p95_m - 3.85).abs() < 1e-12);
        assert!((t.mean_3d_m - 5.0).abs() < 1e-12 && (t.p95_3d_m - 7.7).abs() < 1e-12);
        let st = &rows[1];
        assert_eq!((&st.set, st.uav_epochs), (&STRAIGHT, 4));
        assert!((st.h_mean_m - 5.0).abs() < 1e-12);
        let md = turns_md("t", &rows, 2);
        assert!(
            md.contains("| a | 2.50 | 3.85 | 5.00 | 7.70 | 5.00 | 5.00 | 10.00 | 10.00 | 0.50 |"),
            "{md}"
        );
    }

    #[test]
    fn heading_wraps_through_north() {
        assert!((wrap(2.0 * PI - 0.01) + 0.01).abs() < 1e-12);
        assert!((wrap(-2.0 * PI + 0.01) - 0.01).abs() < 1e-12);
        // A slow drift through 360 deg is no turn.
        let rows: Vec<TruthRow> = (0..200u32)
            .map(|k| {
                let psi = (-0.5 + 0.005 * f64::from(k)).to_radians();
                TruthRow {
                    epoch: k,
                    t_s: f64::from(k) / 10.0,
                    uav: 0,
                    state: Kinematic {
                        pos: [0.0; 3],
                        vel: [psi.sin(), psi.cos(), 0.0],
                    },
                }
            })
            .collect();
        let p = turn_periods(&rows, 1, 0);
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].name, STRAIGHT);
    }
}
