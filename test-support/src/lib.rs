//! What dgcc's tests, benches and data generators share (dev-only, not
//! published): one deterministic random stream and the scripted swarm's
//! truth, so that the core's tests, its benches, the wire tests and the
//! firmware slice generator (`tests/fw_slice`) draw the same numbers from
//! one definition.
//!
//! Everything here is platform independent: the stream is SplitMix64
//! (`rand_xoshiro`), the transcendental functions come from `libm`, so the
//! same seed gives the same bits on every host (the firmware slice relies
//! on it).
#![no_std]

use rand_xoshiro::SplitMix64;
use rand_xoshiro::rand_core::{Rng as _, SeedableRng};

/// A deterministic stream: SplitMix64 seeded with `seed`, uniforms from its
/// top 53 (or 52) bits, standard normals by Box-Muller.
#[derive(Clone, Debug)]
pub struct Rng(SplitMix64);

impl Rng {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::seed_from_u64(seed))
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1): the top 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1): the top 53 bits over 2^52, minus 1.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Standard normal by Box-Muller (two uniforms, the first kept above
    /// 1e-300 so that its logarithm is finite; one normal per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
    }
}

/// Position (m, ENU) and velocity (m/s) of one UAV.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// East, north, up, m.
    pub pos: [f64; 3],
    /// Their rates, m/s.
    pub vel: [f64; 3],
}

/// The scripted swarm's truth: UAV `u` at time `t` (s) on a circle of
/// radius 6 km at 90 m/s around (-2000 + 1500 u, 1000) m, phase 0.5 u rad,
/// at 4500 + 20 u m with a 10 m, 628 s vertical oscillation.
pub fn truth(u: usize, t: f64) -> State {
    let r = 6000.0;
    let w = 90.0 / r;
    let phase = u as f64 * 0.5;
    let (cx, cy) = (-2000.0 + 1500.0 * u as f64, 1000.0);
    let a = w * t + phase;
    let z = 4500.0 + 20.0 * u as f64 + 10.0 * libm::sin(0.01 * t);
    State {
        pos: [cx + r * libm::cos(a), cy + r * libm::sin(a), z],
        vel: [
            -r * w * libm::sin(a),
            r * w * libm::cos(a),
            0.1 * libm::cos(0.01 * t),
        ],
    }
}

/// Euclidean distance, m.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64's reference stream from seed 0 (Vigna's `splitmix64.c`:
    /// 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f), and the
    /// uniforms taken from it.
    #[test]
    fn the_stream_is_splitmix64() {
        let mut r = Rng::new(0);
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(r.next_u64(), 0x06c4_5d18_8009_454f);
        let mut r = Rng::new(0);
        assert_eq!(
            r.uniform(),
            (0xe220_a839_7b1d_cdafu64 >> 11) as f64 / 9007199254740992.0
        );
        assert_eq!(
            r.unit(),
            (0x6e78_9e6a_a1b9_65f4u64 >> 11) as f64 / 4503599627370496.0 - 1.0
        );
    }

    /// The truth's velocity is the derivative of its position (central
    /// difference), and its radius is 6 km.
    #[test]
    fn truth_is_a_circle_with_its_derivative() {
        for u in 0..3 {
            let t = 37.0;
            let (a, b, c) = (truth(u, t - 1e-3), truth(u, t), truth(u, t + 1e-3));
            for i in 0..3 {
                let d = (c.pos[i] - a.pos[i]) / 2e-3;
                assert!((d - b.vel[i]).abs() < 1e-4, "{u} {i}: {d} vs {}", b.vel[i]);
            }
            let centre = [-2000.0 + 1500.0 * u as f64, 1000.0, b.pos[2]];
            assert!((dist(b.pos, centre) - 6000.0).abs() < 1e-6);
        }
    }
}
