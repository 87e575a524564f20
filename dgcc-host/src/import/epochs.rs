//! The epoch grid of an import: epochs `0..count` at `rate_hz` from
//! `start_s`, and the window of each epoch.
//!
//! Epoch `k` is at `t_k = start_s + k / rate_hz` (s, in the log's time
//! base). Its window is the half-open `[t_k - dt/2, t_k + dt/2)` with
//! `dt = 1 / rate_hz`, computed as `k = floor((t - start_s) * rate_hz + 0.5)`:
//! every time belongs to exactly one epoch (a time exactly half-way between
//! two epochs belongs to the later one), and `|t - t_k| <= dt/2`.

/// Most epochs one import may make (100 Hz for almost 28 hours): a guard
/// against a stray time stamp turning a log into an absurdly long dataset.
pub const MAX_EPOCHS: u32 = 10_000_000;

/// Epochs `0..count` at `rate_hz` from `start_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Epochs {
    /// Time of epoch 0, s.
    pub start_s: f64,
    /// Epoch rate, Hz (> 0).
    pub rate_hz: f64,
    /// Number of epochs (>= 1).
    pub count: u32,
}

impl Epochs {
    /// The epoch index whose window holds `t` (any integer, possibly
    /// outside `0..count`); `None` when it does not fit an `i64`.
    pub fn raw_index(start_s: f64, rate_hz: f64, t: f64) -> Option<i64> {
        let x = ((t - start_s) * rate_hz + 0.5).floor();
        // Both bounds are exactly representable; NaN fails the test.
        (-9.0e18..=9.0e18).contains(&x).then_some(x as i64)
    }

    /// The time of epoch `k`, s.
    pub fn time(&self, k: u32) -> f64 {
        self.start_s + f64::from(k) / self.rate_hz
    }

    /// The epoch whose window holds `t`, if it is one of `0..count`.
    pub fn index(&self, t: f64) -> Option<u32> {
        Self::raw_index(self.start_s, self.rate_hz, t)
            .and_then(|k| u32::try_from(k).ok())
            .filter(|&k| k < self.count)
    }

    /// The epoch period `1 / rate_hz`, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.rate_hz
    }
}
