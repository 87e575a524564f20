//! The true positions between epochs, for ranges measured at their own time
//! (`t_meas_s`, [`SimConfig::jitter_ms`](super::SimConfig::jitter_ms)).
//!
//! The trajectory generator ([`super::trajectory::generate`]) samples the
//! truth at the epochs only (its east/north positions are integrated
//! numerically, so there is no closed form to evaluate in between), but
//! every [`TruthRow`] holds the exact velocity there. [`Track`]
//! interpolates each UAV's position with the cubic Hermite polynomial of
//! the two rows that bracket the time (positions and velocities at both
//! ends): fourth order, so its error is at most
//! `h^4 / 384 * max |p''''|` over an interval of length `h`.
//!
//! Bound at 90 m/s (the presets' 85-95 m/s, 10 Hz, `h` = 0.1 s): in a
//! coordinated turn with a raised-cosine turn-rate ramp (peak rate
//! `omega = g tan(27 deg) / 91 m/s` = 0.055 rad/s, ramp `r` = 5 s), the
//! fourth derivative of the horizontal position is dominated by
//! `s omega''` (`omega'' <= omega pi^2 / (2 r^2)` = 0.011 rad/s^3) plus
//! `3 s omega omega'` and `s omega^3`: at most 1.3 m/s^4 at 95 m/s (speed and
//! height sinusoids add < 1e-3 m/s^4). So the error is at most
//! `0.1^4 / 384 * 1.3` = 3.4e-7 m between two epochs. Outside the truth's
//! first or last epoch (a jittered range of the first or last epoch) the
//! cubic of the nearest interval is extrapolated, by at most one interval:
//! error at most `4 h^4 / 24 * 1.3` = 2.2e-5 m. A UAV with a single truth
//! row is moved along its velocity (error `|a| dt^2 / 2`).
//! `interpolation_error_is_fourth_order` checks the bound on the paper
//! route.

use crate::dataset::{Kinematic, TruthRow};

/// Each UAV's truth rows by time, for positions at any time.
#[derive(Clone, Debug, Default)]
pub struct Track {
    /// Per UAV id: (t_s, state), ascending in time.
    by_uav: Vec<Vec<(f64, Kinematic)>>,
}

impl Track {
    /// The track of `truth` (any order; times of one UAV distinct).
    pub fn new(truth: &[TruthRow]) -> Self {
        let uavs = truth.iter().map(|r| r.uav + 1).max().unwrap_or(0);
        let mut by_uav: Vec<Vec<(f64, Kinematic)>> = vec![Vec::new(); uavs];
        for r in truth {
            by_uav[r.uav].push((r.t_s, r.state));
        }
        for rows in &mut by_uav {
            rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        Self { by_uav }
    }

    /// UAV `uav`'s position at time `t` (seconds), metres; `None` when the
    /// track has no row of that UAV.
    pub fn position(&self, uav: usize, t: f64) -> Option<[f64; 3]> {
        let rows = self.by_uav.get(uav)?;
        match rows.len() {
            0 => None,
            1 => {
                let (t0, k) = &rows[0];
                let dt = t - t0;
                Some(std::array::from_fn(|a| k.pos[a] + k.vel[a] * dt))
            }
            n => {
                // The interval [i, i + 1] holding t, or the nearest one.
                let i = rows.partition_point(|r| r.0 <= t).clamp(1, n - 1) - 1;
                let ((t0, a), (t1, b)) = (&rows[i], &rows[i + 1]);
                Some(hermite(*t0, a, *t1, b, t))
            }
        }
    }
}

/// The cubic Hermite interpolant of positions and velocities `a` at `t0`
/// and `b` at `t1`, at `t`.
fn hermite(t0: f64, a: &Kinematic, t1: f64, b: &Kinematic, t: f64) -> [f64; 3] {
    let h = t1 - t0;
    let s = (t - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    std::array::from_fn(|x| {
        h00 * a.pos[x] + h10 * h * a.vel[x] + h01 * b.pos[x] + h11 * h * b.vel[x]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::trajectory::{DEFAULT_EPOCHS, RoutePlan, UAVS, generate};

    fn row(epoch: u32, t_s: f64, uav: usize, pos: [f64; 3], vel: [f64; 3]) -> TruthRow {
        TruthRow {
            epoch,
            t_s,
            uav,
            state: Kinematic { pos, vel },
        }
    }

    /// A cubic is reproduced exactly (to rounding): p(t) = t^3 on every
    /// axis, rows at t = 0, 1, 2; inside and outside the rows.
    #[test]
    fn cubics_are_exact() {
        let p = |t: f64| t * t * t;
        let v = |t: f64| 3.0 * t * t;
        let truth: Vec<TruthRow> = (0..3)
            .map(|k| {
                let t = f64::from(k);
                row(
                    k,
                    t,
                    0,
                    [p(t), 2.0 * p(t), -p(t)],
                    [v(t), 2.0 * v(t), -v(t)],
                )
            })
            .collect();
        let track = Track::new(&truth);
        for t in [0.0, 0.25, 0.5, 1.0, 1.7, 2.0, -0.5, 2.5] {
            let q = track.position(0, t).expect("uav 0");
            assert!((q[0] - p(t)).abs() < 1e-12, "t {t}: {q:?}");
            assert!((q[1] - 2.0 * p(t)).abs() < 1e-12, "t {t}: {q:?}");
            assert!((q[2] + p(t)).abs() < 1e-12, "t {t}: {q:?}");
        }
        // At a row's own time, its position exactly.
        assert_eq!(track.position(0, 1.0), Some([1.0, 2.0, -1.0]));
        assert_eq!(track.position(1, 0.0), None);
    }

    #[test]
    fn a_single_row_moves_along_its_velocity() {
        let track = Track::new(&[row(0, 5.0, 1, [1.0, 2.0, 3.0], [10.0, 0.0, -2.0])]);
        assert_eq!(track.position(1, 5.5), Some([6.0, 2.0, 2.0]));
        assert_eq!(track.position(0, 5.5), None);
    }

    /// On the paper route (turns included), interpolating between every
    /// second epoch (`h` = 0.2 s) at the epochs left out is within the
    /// module's bound for `h` = 0.2 s (16 x 3.4e-7 m = 5.4e-6 m); so at
    /// 10 Hz the error is 16 times smaller. Extrapolating half an interval
    /// beyond the last row stays within `(3h/2)^2 (h/2)^2 / 24 * 1.3` m =
    /// 4.9e-5 m for `h` = 0.2 s.
    #[test]
    fn interpolation_error_is_fourth_order() {
        let truth = generate(&RoutePlan::paper(), DEFAULT_EPOCHS).unwrap();
        let even: Vec<TruthRow> = truth.iter().filter(|r| r.epoch % 2 == 0).copied().collect();
        let track = Track::new(&even);
        let mut worst = 0.0f64;
        let last_epoch = DEFAULT_EPOCHS - 1;
        for r in truth
            .iter()
            .filter(|r| r.epoch % 2 == 1 && r.epoch < last_epoch)
        {
            let q = track.position(r.uav, r.t_s).unwrap();
            for a in 0..3 {
                worst = worst.max((q[a] - r.state.pos[a]).abs());
            }
        }
        eprintln!("hermite over 0.2 s on the paper route: worst error {worst:.3e} m");
        assert!(worst < 5.4e-6, "{worst}");
        // The last row of `truth` is odd: one interval past `even`'s end.
        let last = truth.last().unwrap();
        assert_eq!(last.epoch % 2, 1);
        let q = track.position(last.uav, last.t_s).unwrap();
        let err = (0..3)
            .map(|a| (q[a] - last.state.pos[a]).abs())
            .fold(0.0, f64::max);
        eprintln!("hermite half an interval past the end: error {err:.3e} m");
        assert!(err < 4.9e-5, "{err}");
        assert_eq!(truth.len(), DEFAULT_EPOCHS as usize * UAVS);
    }
}
