//! Counter-based random numbers for the simulator: every draw is a pure
//! function of `(domain, seed, run, stream, epoch, uav, link)`.
//!
//! # Layout
//!
//! * The ChaCha8 key (32 bytes) is `seed` (u64, little endian), `run` (u32),
//!   the [`Domain`] tag (u32) and the constant ASCII tag `dgcc-sim-rng-v1\0`.
//! * The ChaCha stream (nonce, `set_stream`) is the [`Stream`] id: one stream
//!   per kind of randomness (U-B noise, U-U noise, loss, faults, initial
//!   error, barometer, time-tag jitter, ...), so that changing how one kind
//!   is used never shifts another, and switching one on never changes the
//!   draws of the others.
//! * Inside a stream, draw `(epoch, uav, link)` owns one 64-byte ChaCha block,
//!   block number `epoch << 32 | uav << 16 | link` (`link` = station id for
//!   U-B, peer id for U-U, axis for the initial error). Draws are made by
//!   seeking to that block (`set_word_pos`), so they do not depend on the
//!   order of generation, on which other rows exist (a lost row, a smaller
//!   site) or on the number of threads.
//!
//! Consequently Monte Carlo run `k` of two scenarios shares the noise of every
//! row the two have in common (common random numbers, spec §9).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Largest UAV id + 1 and station/peer id + 1 a draw can be addressed by.
pub const MAX_ID: usize = 1 << 16;

/// What a key is used for: Monte Carlo noise (seeded by run) or a fixed
/// "recording" (the replay's trajectories and U-B ranges).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    MonteCarlo = 0,
    Recording = 1,
}

/// The ChaCha stream ids. Values are part of the reproducibility contract:
/// never renumber, only append.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// U-B range noise, `link` = station id.
    UbNoise = 1,
    /// U-U range noise, `link` = peer id.
    UuNoise = 2,
    /// U-B row loss (Exp. 3), `link` = station id.
    UbLoss = 3,
    /// U-U row loss (Exp. 3), `link` = peer id.
    UuLoss = 4,
    /// Fault Gaussian noise on a U-B range, `link` = station id.
    UbFaultNoise = 5,
    /// Fault outlier decision on a U-B range, `link` = station id.
    UbFaultOutlier = 6,
    /// Fault Gaussian noise on a U-U range, `link` = peer id.
    UuFaultNoise = 7,
    /// Fault outlier decision on a U-U range, `link` = peer id.
    UuFaultOutlier = 8,
    /// Initial-state error, `epoch` 0, `link` = axis 0..6 (e, n, u, ve, vn, vu).
    InitError = 9,
    /// Replay: trajectory wobble parameters, `epoch` 0, `link` = parameter index.
    Wobble = 16,
    /// Replay: coverage-edge dropout process, `link` = station id.
    Coverage = 17,
    /// Replay: multipath anomaly parameters, `epoch` 0, `link` = station id.
    Anomaly = 18,
    /// NLOS fault bias phases on a U-B range, `epoch` = component index,
    /// `link` = station id.
    UbNlosPhase = 19,
    /// NLOS fault spike decision on a U-B range, `link` = station id.
    UbNlosSpike = 20,
    /// NLOS fault bias phases on a U-U range, `epoch` = component index,
    /// `link` = peer id.
    UuNlosPhase = 21,
    /// NLOS fault spike decision on a U-U range, `link` = peer id.
    UuNlosSpike = 22,
    /// Flaky fault block decision on a U-B range, `epoch` = the block's first
    /// epoch, `link` = station id.
    UbFlaky = 23,
    /// Flaky fault block decision on a U-U link, `epoch` = the block's first
    /// epoch, `uav` = the lower and `link` = the higher id of the link (both
    /// copies of a link share it).
    UuFlaky = 24,
    /// Barometer bias of a UAV: `link` 0 at `epoch` 0 the initial bias,
    /// `link` 1 at `epoch` k >= 1 the random-walk increment into epoch k.
    BaroBias = 25,
    /// Barometer white noise of a UAV's height row, `link` 0.
    BaroNoise = 26,
    /// Time-tag jitter of a U-B range, `link` = station id.
    UbJitter = 27,
    /// Time-tag jitter of a U-U range, `link` = peer id.
    UuJitter = 28,
}

/// A source of addressed draws for one `(domain, seed, run)` key and one stream.
#[derive(Clone, Debug)]
pub struct Draws {
    rng: ChaCha8Rng,
}

impl Draws {
    /// The generator of `stream` under the key `(domain, seed, run)`.
    pub fn new(domain: Domain, seed: u64, run: u32, stream: Stream) -> Self {
        let mut key = [0u8; 32];
        key[0..8].copy_from_slice(&seed.to_le_bytes());
        key[8..12].copy_from_slice(&run.to_le_bytes());
        key[12..16].copy_from_slice(&(domain as u32).to_le_bytes());
        key[16..32].copy_from_slice(b"dgcc-sim-rng-v1\0");
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(stream as u64);
        Self { rng }
    }

    fn seek(&mut self, epoch: u32, uav: usize, link: usize) {
        debug_assert!(
            uav < MAX_ID && link < MAX_ID,
            "id out of the addressable range"
        );
        let block = (u128::from(epoch) << 32) | ((uav as u128) << 16) | (link as u128);
        self.rng.set_word_pos(block * 16);
    }

    /// A standard normal draw (mean 0, std 1) owned by `(epoch, uav, link)`.
    /// Precondition: `uav`, `link` < [`MAX_ID`].
    pub fn normal(&mut self, epoch: u32, uav: usize, link: usize) -> f64 {
        self.seek(epoch, uav, link);
        self.rng.sample(StandardNormal)
    }

    /// A uniform draw in `[0, 1)` owned by `(epoch, uav, link)`.
    /// Precondition: `uav`, `link` < [`MAX_ID`].
    pub fn uniform(&mut self, epoch: u32, uav: usize, link: usize) -> f64 {
        self.seek(epoch, uav, link);
        self.rng.random::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_addressed_not_sequential() {
        let mut a = Draws::new(Domain::MonteCarlo, 7, 3, Stream::UbNoise);
        let mut b = Draws::new(Domain::MonteCarlo, 7, 3, Stream::UbNoise);
        let x = a.normal(10, 1, 2);
        let _ = b.normal(11, 0, 0);
        let _ = b.uniform(4, 2, 5);
        assert_eq!(x, b.normal(10, 1, 2));
        assert_eq!(x, a.normal(10, 1, 2));
    }

    #[test]
    fn keys_and_streams_differ() {
        let base = Draws::new(Domain::MonteCarlo, 7, 3, Stream::UbNoise).normal(5, 1, 1);
        let other_run = Draws::new(Domain::MonteCarlo, 7, 4, Stream::UbNoise).normal(5, 1, 1);
        let other_seed = Draws::new(Domain::MonteCarlo, 8, 3, Stream::UbNoise).normal(5, 1, 1);
        let other_stream = Draws::new(Domain::MonteCarlo, 7, 3, Stream::UuNoise).normal(5, 1, 1);
        let other_domain = Draws::new(Domain::Recording, 7, 3, Stream::UbNoise).normal(5, 1, 1);
        for v in [other_run, other_seed, other_stream, other_domain] {
            assert_ne!(base, v);
        }
    }

    #[test]
    fn uniform_is_uniform() {
        let mut d = Draws::new(Domain::MonteCarlo, 1, 0, Stream::UbLoss);
        let n = 20_000;
        let below: usize = (0..n).filter(|&k| d.uniform(k, 0, 0) < 0.2).count();
        let frac = below as f64 / f64::from(n);
        // Binomial std sqrt(0.2*0.8/20000) = 0.0028.
        assert!((frac - 0.2).abs() < 0.012, "fraction {frac}");
    }
}
