//! The radio link between the swarm's nodes: a seeded, deterministic model
//! of loss, latency, duplication and bit corruption.
//!
//! Every frame's fate is a pure function of `(seed, epoch, sender,
//! receiver, frame length)` ([`LinkModel::fate`]): the same run gives the
//! same drops on any machine and with any thread interleaving, and two
//! receivers of one broadcast see independent fates (each pair is its own
//! link).
//!
//! Per frame and receiver, in this order of draws:
//!
//! 1. lost with probability [`LinkModel::loss`] (nothing else happens);
//! 2. delayed with probability [`LinkModel::latency`], by `1 ..=`
//!    [`LinkModel::max_latency_epochs`] epochs (uniform): it misses its own
//!    epoch's deadline and arrives with a later epoch's frames;
//! 3. duplicated with probability [`LinkModel::duplicate`]: a second copy
//!    arrives together with the first;
//! 4. each copy is corrupted with probability [`LinkModel::corrupt`]:
//!    [`LinkModel::corrupt_bits`] bits at uniformly drawn positions of the
//!    frame (the delimiter included) are flipped.

/// Parameters of the link model; [`LinkModel::perfect`] loses nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkModel {
    /// Seed of every draw.
    pub seed: u64,
    /// Probability that a frame does not reach a receiver, in [0, 1].
    pub loss: f64,
    /// Probability that a frame arrives after its epoch's deadline, in [0, 1].
    pub latency: f64,
    /// Largest delay of a late frame, epochs (>= 1).
    pub max_latency_epochs: u32,
    /// Probability of a second copy, in [0, 1].
    pub duplicate: f64,
    /// Probability that a copy has flipped bits, in [0, 1].
    pub corrupt: f64,
    /// Bits flipped in a corrupted copy (>= 1).
    pub corrupt_bits: u32,
}

impl Default for LinkModel {
    fn default() -> Self {
        Self::perfect()
    }
}

/// What the link does to one frame on its way to one receiver.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fate {
    /// The frame never arrives.
    pub lost: bool,
    /// Epochs after its own epoch at which it arrives (0: in time).
    pub delay: u32,
    /// Per arriving copy (1 or 2), the bit positions to flip (empty: intact).
    pub copies: Vec<Vec<usize>>,
}

impl Fate {
    /// Applies the flips of copy `c` to `frame`.
    pub fn apply(&self, c: usize, frame: &[u8]) -> Vec<u8> {
        let mut out = frame.to_vec();
        for &bit in &self.copies[c] {
            if let Some(b) = out.get_mut(bit / 8) {
                *b ^= 1 << (bit % 8);
            }
        }
        out
    }
}

/// SplitMix64's finaliser.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A small counter-based generator keyed by one link and one epoch.
struct Draw {
    state: u64,
}

impl Draw {
    fn new(seed: u64, epoch: u32, sender: usize, receiver: usize) -> Self {
        let k = mix(seed ^ 0x6C69_6E6B_5F6D_6F64); // "link_mod"
        let k = mix(k ^ u64::from(epoch));
        let k = mix(k ^ sender as u64);
        let k = mix(k ^ ((receiver as u64) << 32));
        Draw { state: k }
    }

    fn next(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.state)
    }

    /// Uniform in [0, 1), 53 bits.
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `0..n` (`n >= 1`).
    fn below(&mut self, n: u64) -> u64 {
        // Multiply-shift: bias below 2^-64 n, irrelevant here.
        ((u128::from(self.next()) * u128::from(n)) >> 64) as u64
    }
}

impl LinkModel {
    /// A link that delivers every frame in time, once and intact.
    pub const fn perfect() -> Self {
        LinkModel {
            seed: 0,
            loss: 0.0,
            latency: 0.0,
            max_latency_epochs: 1,
            duplicate: 0.0,
            corrupt: 0.0,
            corrupt_bits: 1,
        }
    }

    /// A link that only loses frames, with probability `loss`.
    pub fn lossy(seed: u64, loss: f64) -> Self {
        LinkModel {
            seed,
            loss,
            ..Self::perfect()
        }
    }

    /// Checks the domains stated on the fields.
    pub fn validate(&self) -> Result<(), String> {
        let p = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(format!("link {name} probability {v} is outside [0, 1]"))
            }
        };
        p("loss", self.loss)?;
        p("latency", self.latency)?;
        p("duplicate", self.duplicate)?;
        p("corrupt", self.corrupt)?;
        if self.max_latency_epochs == 0 {
            return Err("max latency must be at least 1 epoch".into());
        }
        if self.corrupt_bits == 0 {
            return Err("a corrupted frame needs at least 1 flipped bit".into());
        }
        Ok(())
    }

    /// The fate of the frame of `len` bytes that `sender` broadcasts at
    /// `epoch`, on its way to `receiver`.
    pub fn fate(&self, epoch: u32, sender: usize, receiver: usize, len: usize) -> Fate {
        let mut d = Draw::new(self.seed, epoch, sender, receiver);
        if d.uniform() < self.loss {
            return Fate {
                lost: true,
                delay: 0,
                copies: Vec::new(),
            };
        }
        let late = d.uniform() < self.latency;
        let delay_draw = d.below(u64::from(self.max_latency_epochs.max(1)));
        let delay = if late { 1 + delay_draw as u32 } else { 0 };
        let n_copies = if d.uniform() < self.duplicate { 2 } else { 1 };
        let bits = (len as u64).saturating_mul(8).max(1);
        let copies = (0..n_copies)
            .map(|_| {
                if d.uniform() < self.corrupt {
                    (0..self.corrupt_bits.max(1))
                        .map(|_| d.below(bits) as usize)
                        .collect()
                } else {
                    Vec::new()
                }
            })
            .collect();
        Fate {
            lost: false,
            delay,
            copies,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fates_are_deterministic_and_match_their_rates() {
        let m = LinkModel {
            seed: 9,
            loss: 0.3,
            latency: 0.2,
            max_latency_epochs: 3,
            duplicate: 0.1,
            corrupt: 0.25,
            corrupt_bits: 2,
        };
        assert_eq!(m.fate(5, 0, 1, 700), m.fate(5, 0, 1, 700));
        assert_ne!(
            (0..50).map(|k| m.fate(k, 0, 1, 700)).collect::<Vec<_>>(),
            (0..50).map(|k| m.fate(k, 0, 2, 700)).collect::<Vec<_>>()
        );
        let n = 20_000u32;
        let (mut lost, mut late, mut dup, mut bad, mut copies) = (0, 0, 0, 0, 0);
        for k in 0..n {
            let f = m.fate(k, 1, 2, 700);
            if f.lost {
                lost += 1;
                continue;
            }
            assert!(f.delay <= 3);
            late += usize::from(f.delay > 0);
            dup += usize::from(f.copies.len() == 2);
            for c in &f.copies {
                copies += 1;
                if !c.is_empty() {
                    bad += 1;
                    assert_eq!(c.len(), 2);
                    assert!(c.iter().all(|&b| b < 5600));
                }
            }
        }
        let kept = f64::from(n) - f64::from(lost);
        let close = |x: f64, p: f64| (x - p).abs() < 0.02;
        assert!(close(f64::from(lost) / f64::from(n), 0.3));
        assert!(close(late as f64 / kept, 0.2));
        assert!(close(dup as f64 / kept, 0.1));
        assert!(close(bad as f64 / copies as f64, 0.25));
        assert!(LinkModel::perfect().fate(1, 0, 1, 10).copies == vec![Vec::<usize>::new()]);
    }
}
