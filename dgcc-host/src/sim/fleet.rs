//! Swarms to simulate (beyond the paper): `L` fixed-wing UAVs, `L` in
//! `1..=`[`MAX_SWARM_UAVS`], flying a [`Pattern`] over the site, and the
//! U-U link rule of a swarm ([`UuLinks`]: a range limit and the K nearest).
//!
//! # Kinematics
//!
//! As the routes of [`super::trajectory`]: constant speed [`SPEED_MPS`]
//! (90 m/s), a heading schedule of coordinated turns with a raised-cosine
//! turn-rate ramp ([`RAMP_S`] roll-in and roll-out, so heading rate and
//! acceleration are continuous) and a peak rate `g tan(BANK_DEG) / speed`
//! (bank at most [`BANK_DEG`], 25 deg), east/north integrated from the exact
//! velocity with Simpson's rule on 20 ms substeps; the vertical is analytic.
//! The aircraft of one *layer* fly the same heading and speed and the same
//! altitude profile, each at a fixed offset from the layer's leader (parallel
//! turns): a layer keeps its shape exactly, so its aircraft never close on
//! each other, and every aircraft has the leader's turn rate and bank.
//!
//! # Patterns
//!
//! * [`Pattern::Formation`]: one layer, a hexagonal lattice of `L` aircraft
//!   ([`FORMATION_SPACING_M`], 400 m, between neighbours; rows of
//!   `ceil(sqrt L)` abreast, each row staggered by half a spacing), at
//!   4500 m (+- 15 m, common to the formation, plus a fixed offset of at most
//!   20 m per aircraft), flying a racetrack over the network: legs of 150 s
//!   (13.5 km) along 21 / 201 deg (the paper route's search headings) joined
//!   by 180 deg right turns, centred at (-10, 2) km, west of BS0 inside the
//!   network. Each aircraft's offset is
//!   perturbed by at most 30 m (a fixed low-discrepancy sequence), so no two
//!   distances are tied and the K nearest are well defined. The geometry is
//!   rigid: the neighbour sets do not change.
//! * [`Pattern::Search`]: two layers flying parallel lawnmower tracks over
//!   the same box from opposite corners. Layer A (even ids, `ceil(L/2)`
//!   aircraft) is a line abreast at [`SEARCH_PITCH_M`] (1 km), at 4400 m,
//!   starting at the south-west heading north; legs of 150 s joined by
//!   180 deg turns stepping east by a turn diameter (about 3.5 km), the sweep
//!   reversing after 3 turns. Layer B (odd ids, `floor(L/2)`) is layer A
//!   mirrored about the box's east-west centre line (the box is centred at
//!   (-5, 0) km), its line offset east by half a pitch, at 4600 m: it starts
//!   at the north-west heading south, turning left where A turns right. The
//!   two lines cross each other in the middle of every leg, so the K nearest
//!   of every aircraft change over the flight; the layers are 200 m apart
//!   vertically (at least 140 m with their +- 10 m profiles and +- 20 m offsets),
//!   the deconfliction of aircraft sharing a search area.
//!
//! Trajectories depend on neither seed nor run.

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use crate::dataset::{Kinematic, TruthRow};

use super::SimError;
use super::site::distance;
use super::trajectory::{G, MAX_EPOCHS, RATE_HZ, Turn};

/// Largest swarm the patterns fly.
pub const MAX_SWARM_UAVS: usize = 32;
/// Speed of every aircraft, m/s.
pub const SPEED_MPS: f64 = 90.0;
/// Peak bank of the turns, degrees.
pub const BANK_DEG: f64 = 25.0;
/// Roll-in and roll-out of a turn, seconds.
pub const RAMP_S: f64 = 5.0;
/// Distance between neighbours of the formation's lattice, metres.
pub const FORMATION_SPACING_M: f64 = 400.0;
/// Distance between neighbours of a search line, metres.
pub const SEARCH_PITCH_M: f64 = 1000.0;
/// Mean altitude of the formation, metres.
pub const FORMATION_ALT_M: f64 = 4500.0;
/// Mean altitudes of the search's layers A and B, metres.
pub const SEARCH_ALT_M: [f64; 2] = [4400.0, 4600.0];
/// Heading of the formation's first leg, degrees clockwise from north.
pub const FORMATION_HEADING_DEG: f64 = 21.0;
/// Straight legs of both patterns, seconds.
pub const LEG_S: f64 = 150.0;

/// Substeps per epoch of the position quadrature.
const SUBSTEPS: usize = 5;
/// Largest perturbation of a lattice offset, metres (horizontal).
const JITTER_M: f64 = 30.0;
/// Largest fixed altitude offset of an aircraft, metres.
const ALT_OFFSET_M: f64 = 20.0;

/// What a swarm flies (`dgcc simulate --pattern`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Pattern {
    /// A rigid hexagonal formation flying a racetrack over the network.
    #[default]
    Formation,
    /// Two lines abreast sweeping one box in lawnmower tracks from opposite
    /// corners: neighbour sets change.
    Search,
}

impl Pattern {
    /// Every pattern.
    pub const ALL: [Pattern; 2] = [Pattern::Formation, Pattern::Search];

    /// The name: `formation` or `search`.
    pub fn name(self) -> &'static str {
        match self {
            Pattern::Formation => "formation",
            Pattern::Search => "search",
        }
    }

    /// The pattern of a name (case-insensitive).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Pattern::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| SimError::UnknownPattern(name.into()))
    }
}

impl fmt::Display for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Pattern {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Pattern::from_name(s)
    }
}

/// The U-U link rule of a swarm (`dgcc simulate --uu-range-m`,
/// `--uu-nearest`), on the true positions at the epoch: UAV `i` holds a
/// row to peer `j` (`uu.csv` row `uav = i, peer = j`) when `j` is within
/// `range_m` of `i` and among `i`'s `nearest` nearest peers within it
/// (ties by the lower id). The rule is directed **\[choice\]**: every UAV
/// has at most `nearest` U-U rows per epoch (the fixed neighbour capacity
/// a filter needs), and `j` holds the copy `j -> i` only if `i` is among
/// its own K nearest, so a link may have one copy or two.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UuLinks {
    /// Range limit, metres (> 0; may be infinite).
    pub range_m: f64,
    /// K: peers per UAV (>= 1).
    pub nearest: usize,
}

impl UuLinks {
    /// The default range limit, metres.
    pub const DEFAULT_RANGE_M: f64 = 10_000.0;
    /// The default K.
    pub const DEFAULT_NEAREST: usize = 6;

    /// Checks the values' domains.
    pub fn check(&self) -> Result<(), SimError> {
        if self.range_m.is_nan() || self.range_m <= 0.0 || self.nearest == 0 {
            return Err(SimError::BadParameter(
                "U-U links need a range limit > 0 and K >= 1".into(),
            ));
        }
        Ok(())
    }

    /// The peers of every UAV at one epoch: `out[i]`, ascending ids, are
    /// the peers UAV `i` (at `pos[i]`) holds a row to.
    pub fn neighbours(&self, pos: &[[f64; 3]]) -> Vec<Vec<usize>> {
        let mut cand: Vec<(f64, usize)> = Vec::with_capacity(pos.len());
        (0..pos.len())
            .map(|i| {
                cand.clear();
                cand.extend(
                    (0..pos.len())
                        .filter(|&j| j != i)
                        .map(|j| (distance(&pos[i], &pos[j]), j))
                        .filter(|&(d, _)| d <= self.range_m),
                );
                cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let mut js: Vec<usize> = cand.iter().take(self.nearest).map(|c| c.1).collect();
                js.sort_unstable();
                js
            })
            .collect()
    }
}

impl Default for UuLinks {
    fn default() -> Self {
        Self {
            range_m: Self::DEFAULT_RANGE_M,
            nearest: Self::DEFAULT_NEAREST,
        }
    }
}

/// Peak turn rate of the patterns, rad/s.
pub fn peak_turn_rate() -> f64 {
    G * BANK_DEG.to_radians().tan() / SPEED_MPS
}

/// Nominal diameter of a 180 deg turn (`2 speed / peak rate`), metres.
pub fn turn_diameter_m() -> f64 {
    2.0 * SPEED_MPS / peak_turn_rate()
}

/// The heading schedule of a layer's leader: straight legs of [`LEG_S`]
/// joined by 180 deg turns, the first turn's side `first_sign` (+1 right),
/// the sweep reversing after `strips` turns (1: a racetrack).
struct Schedule {
    heading0: f64,
    turns: Vec<Turn>,
}

impl Schedule {
    fn new(heading0_deg: f64, first_sign: f64, strips: u64, t_end: f64) -> Self {
        let peak = peak_turn_rate();
        let mut turns: Vec<Turn> = Vec::new();
        let mut j: u64 = 0;
        loop {
            let start = turns.last().map_or(0.0, Turn::end) + LEG_S;
            if start > t_end {
                break;
            }
            let flips = j - j / strips;
            let sign = first_sign * if flips.is_multiple_of(2) { 1.0 } else { -1.0 };
            turns.push(Turn::new(start, sign * PI, peak, RAMP_S));
            j += 1;
        }
        Self {
            heading0: heading0_deg.to_radians(),
            turns,
        }
    }

    fn velocity(&self, t: f64) -> [f64; 2] {
        let mut psi = self.heading0;
        for turn in &self.turns {
            if turn.start >= t {
                break;
            }
            psi += turn.heading(t);
        }
        [SPEED_MPS * psi.sin(), SPEED_MPS * psi.cos()]
    }

    /// The leader's (east, north) displacement from its start and its
    /// velocity at every epoch.
    fn track(&self, epochs: u32) -> Vec<([f64; 2], [f64; 2])> {
        let h = 1.0 / RATE_HZ / SUBSTEPS as f64;
        let mut en = [0.0f64; 2];
        let mut out = Vec::with_capacity(epochs as usize);
        for epoch in 0..epochs {
            let t = f64::from(epoch) / RATE_HZ;
            if epoch > 0 {
                let t0 = f64::from(epoch - 1) / RATE_HZ;
                for s in 0..SUBSTEPS {
                    let a = t0 + s as f64 * h;
                    let (v0, vm, v1) = (
                        self.velocity(a),
                        self.velocity(a + 0.5 * h),
                        self.velocity(a + h),
                    );
                    for ax in 0..2 {
                        en[ax] += h / 6.0 * (v0[ax] + 4.0 * vm[ax] + v1[ax]);
                    }
                }
            }
            out.push((en, self.velocity(t)));
        }
        out
    }
}

/// A value in [-1, 1) of a fixed low-discrepancy sequence (index `i`,
/// dimension `dim`): the perturbation of lattice offsets.
fn jitter(i: usize, dim: usize) -> f64 {
    const ALPHA: [f64; 3] = [
        0.618_033_988_749_895,
        0.754_877_666_246_693,
        0.569_840_290_998_053,
    ];
    2.0 * ((i as f64 + 1.0) * ALPHA[dim]).fract() - 1.0
}

/// Altitude and vertical speed of a sinusoidal profile at `t`.
fn vertical(mean: f64, amp: f64, period_s: f64, phase: f64, t: f64) -> (f64, f64) {
    let w = 2.0 * PI / period_s;
    let arg = w * t + phase;
    (mean + amp * arg.sin(), amp * w * arg.cos())
}

/// The truth of a swarm of `uavs` UAVs flying `pattern` for epochs
/// `0..epochs` at [`RATE_HZ`], laid out as [`super::trajectory::generate`]
/// lays out its routes: row `epoch * uavs + uav`, `t_s = epoch / RATE_HZ`.
///
/// Errors: `uavs` outside `1..=MAX_SWARM_UAVS`, `epochs` 0 or above
/// [`MAX_EPOCHS`].
pub fn generate(pattern: Pattern, uavs: usize, epochs: u32) -> Result<Vec<TruthRow>, SimError> {
    if epochs == 0 || epochs > MAX_EPOCHS {
        return Err(SimError::BadEpochs(epochs));
    }
    if uavs == 0 || uavs > MAX_SWARM_UAVS {
        return Err(SimError::BadParameter(format!(
            "a swarm of {uavs} UAVs (expected 1..={MAX_SWARM_UAVS})"
        )));
    }
    let t_end = f64::from(epochs) / RATE_HZ;
    let leg_m = LEG_S * SPEED_MPS;
    let d = turn_diameter_m();
    // Per UAV: the start of its horizontal track, the signs of the leader's
    // east and north displacement it follows (north -1: the mirrored
    // layer), its altitude profile (mean, amplitude, period, phase).
    struct Craft {
        start: [f64; 2],
        sign: [f64; 2],
        alt: [f64; 4],
    }
    let (schedule, crafts) = match pattern {
        Pattern::Formation => {
            let h0 = FORMATION_HEADING_DEG.to_radians();
            let (along, right) = ([h0.sin(), h0.cos()], [h0.cos(), -h0.sin()]);
            let centre = [-10000.0, 2000.0];
            let lead: [f64; 2] =
                std::array::from_fn(|a| centre[a] - 0.5 * leg_m * along[a] - 0.5 * d * right[a]);
            let cols = (uavs as f64).sqrt().ceil() as usize;
            let s = FORMATION_SPACING_M;
            let crafts = (0..uavs)
                .map(|i| {
                    let (row, col) = (i / cols, i % cols);
                    let x = (col as f64 - 0.5 * (cols as f64 - 1.0) + 0.5 * (row % 2) as f64) * s
                        + JITTER_M * jitter(i, 0);
                    let y = -(row as f64) * s * 0.75f64.sqrt() + JITTER_M * jitter(i, 1);
                    Craft {
                        start: std::array::from_fn(|a| lead[a] + y * along[a] + x * right[a]),
                        sign: [1.0; 2],
                        alt: [
                            FORMATION_ALT_M + ALT_OFFSET_M * jitter(i, 2),
                            15.0,
                            120.0,
                            0.0,
                        ],
                    }
                })
                .collect::<Vec<_>>();
            (Schedule::new(FORMATION_HEADING_DEG, 1.0, 1, t_end), crafts)
        }
        Pattern::Search => {
            const STRIPS: u64 = 3;
            let p = SEARCH_PITCH_M;
            let n_a = uavs.div_ceil(2);
            let width = STRIPS as f64 * d + (n_a as f64 - 1.0) * p;
            let centre = [-5000.0, 0.0];
            let lead = [centre[0] - 0.5 * width, centre[1] - 0.5 * leg_m];
            let crafts = (0..uavs)
                .map(|i| {
                    let (layer, m) = (i % 2, i / 2);
                    let a = [
                        lead[0] + m as f64 * p + 0.5 * p * layer as f64 + JITTER_M * jitter(i, 0),
                        lead[1] + JITTER_M * jitter(i, 1),
                    ];
                    let (start, sign) = if layer == 0 {
                        (a, [1.0, 1.0])
                    } else {
                        ([a[0], 2.0 * centre[1] - a[1]], [1.0, -1.0])
                    };
                    let (period, phase) = if layer == 0 {
                        (110.0, 0.0)
                    } else {
                        (130.0, 1.0)
                    };
                    Craft {
                        start,
                        sign,
                        alt: [
                            SEARCH_ALT_M[layer] + ALT_OFFSET_M * jitter(i, 2),
                            10.0,
                            period,
                            phase,
                        ],
                    }
                })
                .collect::<Vec<_>>();
            (Schedule::new(0.0, 1.0, STRIPS, t_end), crafts)
        }
    };
    let track = schedule.track(epochs);
    let mut rows = Vec::with_capacity(epochs as usize * uavs);
    for (epoch, (en, v)) in (0u32..).zip(&track) {
        let t = f64::from(epoch) / RATE_HZ;
        for (uav, c) in crafts.iter().enumerate() {
            let (u, vu) = vertical(c.alt[0], c.alt[1], c.alt[2], c.alt[3], t);
            rows.push(TruthRow {
                epoch,
                t_s: t,
                uav,
                state: Kinematic {
                    pos: [
                        c.start[0] + c.sign[0] * en[0],
                        c.start[1] + c.sign[1] * en[1],
                        u,
                    ],
                    vel: [c.sign[0] * v[0], c.sign[1] * v[1], vu],
                },
            });
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};

    use super::*;
    use crate::dataset::{Dataset, UuRow, read_dataset, write_dataset};
    use crate::sim::{Scenario, SimConfig, Twin, simulate_swarm, uu_rows};

    fn cfg(links: UuLinks) -> SimConfig {
        SimConfig {
            uu_links: Some(links),
            ..SimConfig::default()
        }
    }

    fn swarm(pattern: Pattern, uavs: usize, epochs: u32) -> Dataset {
        simulate_swarm(
            &cfg(UuLinks::default()),
            Scenario::Exp1,
            pattern,
            uavs,
            7,
            0,
            epochs,
        )
        .unwrap()
    }

    /// Per (epoch, uav): the peers of its U-U rows.
    fn peers(uu: &[UuRow]) -> BTreeMap<(u32, usize), BTreeSet<usize>> {
        let mut m: BTreeMap<(u32, usize), BTreeSet<usize>> = BTreeMap::new();
        for r in uu {
            assert!(m.entry((r.epoch, r.uav)).or_default().insert(r.peer));
        }
        m
    }

    /// Datasets of 8, 16 and 32 UAVs pass the validator, in memory and
    /// written and read back (the reader accepts them).
    #[test]
    fn swarms_validate_and_round_trip() {
        for (pattern, uavs) in [
            (Pattern::Formation, 8),
            (Pattern::Search, 16),
            (Pattern::Search, 32),
            (Pattern::Formation, 32),
        ] {
            let ds = swarm(pattern, uavs, 200);
            ds.validate().unwrap();
            assert_eq!(ds.meta.uavs, uavs);
            assert_eq!(ds.meta.name, format!("exp1-{pattern}-{uavs}"));
            assert_eq!(ds.ub.len(), 200 * uavs * 6);
            assert_eq!(ds.truth.as_ref().map(Vec::len), Some(200 * uavs));
            let dir = std::env::temp_dir().join(format!(
                "dgcc-fleet-{}-{pattern}-{uavs}",
                std::process::id()
            ));
            write_dataset(&ds, &dir).unwrap();
            let back = read_dataset(&dir).unwrap();
            let _ = std::fs::remove_dir_all(&dir);
            assert_eq!(back.meta.uavs, uavs);
            assert_eq!(back.uu.len(), ds.uu.len());
            assert_eq!(back.truth, ds.truth);
        }
    }

    /// Every U-U row is within the range limit, no UAV has more than K per
    /// epoch, and no peer it lacks is nearer than one it has (from the
    /// truth, independently of `UuLinks::neighbours`); with K = 3 and a
    /// 2.5 km limit some UAV-epochs have fewer than K.
    #[test]
    fn uu_rows_follow_the_range_and_k_nearest_rule() {
        for (pattern, links) in [
            (Pattern::Search, UuLinks::default()),
            (
                Pattern::Search,
                UuLinks {
                    range_m: 2500.0,
                    nearest: 3,
                },
            ),
            (
                Pattern::Formation,
                UuLinks {
                    range_m: 1000.0,
                    nearest: 4,
                },
            ),
        ] {
            let uavs = 16;
            let ds =
                simulate_swarm(&cfg(links), Scenario::Exp1, pattern, uavs, 3, 1, 3000).unwrap();
            let truth = ds.truth.as_ref().unwrap();
            let m = peers(&ds.uu);
            let mut short = 0usize;
            for k in 0..3000u32 {
                let pos: Vec<[f64; 3]> = truth[k as usize * uavs..(k as usize + 1) * uavs]
                    .iter()
                    .map(|r| r.state.pos)
                    .collect();
                for i in 0..uavs {
                    let empty = BTreeSet::new();
                    let js = m.get(&(k, i)).unwrap_or(&empty);
                    assert!(js.len() <= links.nearest);
                    let d = |j: usize| distance(&pos[i], &pos[j]);
                    let far = js.iter().map(|&j| d(j)).fold(0.0, f64::max);
                    assert!(far <= links.range_m, "epoch {k} uav {i}: {far}");
                    let within = (0..uavs)
                        .filter(|&j| j != i && d(j) <= links.range_m)
                        .count();
                    assert_eq!(js.len(), within.min(links.nearest), "epoch {k} uav {i}");
                    for j in (0..uavs).filter(|j| *j != i && !js.contains(j)) {
                        assert!(d(j) >= far, "epoch {k} uav {i}: {j} nearer than a peer");
                    }
                    short += usize::from(js.len() < links.nearest);
                }
            }
            if links.nearest == 3 {
                assert!(short > 0);
            }
            // The rows' ranges are the true distances plus the U-U noise.
            for r in ds.uu.iter().take(5000) {
                let (a, b) = (
                    truth[r.epoch as usize * uavs + r.uav].state.pos,
                    truth[r.epoch as usize * uavs + r.peer].state.pos,
                );
                assert!((r.range_m - distance(&a, &b)).abs() < 10.0, "{r:?}");
            }
        }
    }

    /// With K = L - 1 and no range limit the rule keeps every ordered pair:
    /// the rows are those of the paper's rule, bit for bit (the same draws).
    #[test]
    fn unlimited_links_are_every_pair() {
        let truth = generate(Pattern::Search, 9, 300).unwrap();
        let all = uu_rows(&SimConfig::default(), Scenario::Exp3, &truth, 5, 2).unwrap();
        let links = UuLinks {
            range_m: f64::INFINITY,
            nearest: 8,
        };
        let linked = uu_rows(&cfg(links), Scenario::Exp3, &truth, 5, 2).unwrap();
        assert_eq!(all, linked);
        // A subset rule keeps a subset of those rows, each unchanged.
        let k2 = UuLinks {
            range_m: 5000.0,
            nearest: 2,
        };
        let some = uu_rows(&cfg(k2), Scenario::Exp3, &truth, 5, 2).unwrap();
        assert!(!some.is_empty() && some.len() < all.len());
        assert!(some.iter().all(|r| all.contains(r)));
    }

    /// In the search pattern the neighbour sets change over the flight (many
    /// distinct sets per UAV, and changes at many epochs); the rigid
    /// formation keeps one set per UAV.
    #[test]
    fn search_neighbours_change_formation_ones_do_not() {
        let epochs = 4200;
        for (pattern, uavs) in [(Pattern::Search, 16), (Pattern::Formation, 16)] {
            let ds = swarm(pattern, uavs, epochs);
            let m = peers(&ds.uu);
            let mut distinct = vec![BTreeSet::new(); uavs];
            let mut changes = 0usize;
            for ((k, i), js) in &m {
                distinct[*i].insert(js.clone());
                if *k > 0 && m.get(&(k - 1, *i)) != Some(js) {
                    changes += 1;
                }
            }
            let counts: Vec<usize> = distinct.iter().map(BTreeSet::len).collect();
            eprintln!(
                "{pattern} {uavs}: distinct neighbour sets per UAV {counts:?}, {changes} changes"
            );
            match pattern {
                Pattern::Search => {
                    assert!(counts.iter().all(|&c| c >= 3), "{counts:?}");
                    assert!(changes >= 150, "{changes}");
                }
                Pattern::Formation => {
                    assert!(counts.iter().all(|&c| c == 1), "{counts:?}");
                    assert_eq!(changes, 0);
                }
            }
        }
    }

    /// Same seed and run: the same dataset; another seed: the same truth and
    /// row set, other noise.
    #[test]
    fn deterministic_per_seed() {
        let c = cfg(UuLinks::default());
        let a = simulate_swarm(&c, Scenario::Exp1, Pattern::Search, 12, 4, 1, 400).unwrap();
        let b = simulate_swarm(&c, Scenario::Exp1, Pattern::Search, 12, 4, 1, 400).unwrap();
        assert_eq!(a, b);
        let o = simulate_swarm(&c, Scenario::Exp1, Pattern::Search, 12, 5, 1, 400).unwrap();
        assert_eq!(a.truth, o.truth);
        assert_eq!(a.uu.len(), o.uu.len());
        assert!(
            a.uu.iter()
                .zip(&o.uu)
                .all(|(x, y)| (x.epoch, x.uav, x.peer) == (y.epoch, y.uav, y.peer))
        );
        assert_ne!(a.uu, o.uu);
        assert_ne!(a.ub, o.ub);
        assert_eq!(
            generate(Pattern::Formation, 5, 100).unwrap(),
            generate(Pattern::Formation, 5, 100).unwrap()
        );
    }

    /// Fixed-wing kinematics from the truth's differences: speed 90 m/s,
    /// turn rate at most the peak (bank <= 25 deg), continuous acceleration
    /// (bounded jerk), velocity the derivative of position, altitudes about
    /// 4500 m, and the aircraft never close on each other.
    #[test]
    fn trajectories_are_smooth_and_separated() {
        let dt = 1.0 / RATE_HZ;
        for (pattern, uavs, min_sep) in [
            (Pattern::Formation, 32, 300.0),
            (Pattern::Search, 32, 400.0),
        ] {
            let epochs = 6000usize;
            let rows = generate(pattern, uavs, epochs as u32).unwrap();
            let at = |k: usize, i: usize| &rows[k * uavs + i].state;
            let (mut rate_max, mut acc_max, mut jerk_max, mut fd_max) =
                (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            let (mut sep, mut alt) = (f64::MAX, [f64::MAX, 0.0f64]);
            let mut turning = 0usize;
            for k in 1..epochs - 1 {
                for i in 0..uavs {
                    let (p, c, n) = (at(k - 1, i), at(k, i), at(k + 1, i));
                    let sp = c.vel[0].hypot(c.vel[1]);
                    assert!((sp - SPEED_MPS).abs() < 1e-9, "{sp}");
                    let psi = |s: &Kinematic| s.vel[0].atan2(s.vel[1]);
                    let dpsi = (psi(n) - psi(p) + PI).rem_euclid(2.0 * PI) - PI;
                    let rate = dpsi.abs() / (2.0 * dt);
                    rate_max = rate_max.max(rate);
                    turning += usize::from(rate > 0.5 * peak_turn_rate());
                    let acc = |a: &Kinematic, b: &Kinematic| -> [f64; 3] {
                        std::array::from_fn(|ax| (b.vel[ax] - a.vel[ax]) / dt)
                    };
                    let (a0, a1) = (acc(p, c), acc(c, n));
                    acc_max = acc_max.max(a1[0].hypot(a1[1]));
                    let j: f64 = (0..3)
                        .map(|ax| (a1[ax] - a0[ax]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                        / dt;
                    jerk_max = jerk_max.max(j);
                    for ax in 0..3 {
                        let fd = (n.pos[ax] - p.pos[ax]) / (2.0 * dt);
                        fd_max = fd_max.max((fd - c.vel[ax]).abs());
                    }
                    alt = [alt[0].min(c.pos[2]), alt[1].max(c.pos[2])];
                    for q in i + 1..uavs {
                        sep = sep.min(distance(&c.pos, &at(k, q).pos));
                    }
                }
            }
            let bank = (acc_max / G).atan().to_degrees();
            eprintln!(
                "{pattern} {uavs}: turn rate <= {rate_max:.4} rad/s (peak {:.4}), bank {bank:.2} deg, \
                 jerk <= {jerk_max:.3} m/s^3, fd error {fd_max:.2e} m/s, altitudes {alt:?}, separation >= {sep:.0} m, \
                 {turning} turning UAV-epochs",
                peak_turn_rate()
            );
            assert!(rate_max <= peak_turn_rate() * 1.001, "{rate_max}");
            assert!(bank <= BANK_DEG + 0.1 && bank > 20.0, "{bank}");
            // The raised-cosine roll-in: at most speed * peak rate * pi / (2 ramp).
            let jerk_bound = SPEED_MPS * peak_turn_rate() * PI / (2.0 * RAMP_S);
            assert!(jerk_max < 1.05 * jerk_bound, "{jerk_max} {jerk_bound}");
            assert!(fd_max < 0.005, "{fd_max}");
            assert!(alt[0] > 4350.0 && alt[1] < 4650.0, "{alt:?}");
            assert!(sep >= min_sep, "{sep}");
            assert!(turning > 0);
        }
    }

    /// The fault machinery applies to the rows that exist: exp1-faults'
    /// U-U fault hits UAV3's own rows (the links the rule selects) in its
    /// windows, its fault-free twin is Exp. 1's rows, its clairvoyant twin
    /// drops exactly the faulty rows.
    #[test]
    fn faults_apply_to_the_selected_links() {
        let c = cfg(UuLinks::default());
        let run = |sc, twin| {
            simulate_swarm(&SimConfig { twin, ..c }, sc, Pattern::Search, 8, 2, 0, 1600).unwrap()
        };
        let plain = run(Scenario::Exp1, Twin::Faulted);
        let faulted = run(Scenario::Exp1Faults, Twin::Faulted);
        let clean = run(Scenario::Exp1Faults, Twin::NoFaults);
        let dropped = run(Scenario::Exp1Faults, Twin::DropFaulty);
        assert_eq!(clean.uu, plain.uu);
        assert_eq!(faulted.uu.len(), plain.uu.len());
        let hit = |r: &UuRow| r.uav == 2 && (1000..1500).contains(&r.epoch);
        let mut changed = 0;
        for (f, p) in faulted.uu.iter().zip(&plain.uu) {
            if hit(p) {
                changed += usize::from(f.range_m != p.range_m);
            } else {
                assert_eq!(f, p);
            }
        }
        let n_hit = plain.uu.iter().filter(|r| hit(r)).count();
        assert!(n_hit > 0 && changed == n_hit, "{changed} {n_hit}");
        assert_eq!(dropped.uu.len(), plain.uu.len() - n_hit);
        faulted.validate().unwrap();
    }

    #[test]
    fn names_and_bad_arguments() {
        for p in Pattern::ALL {
            assert_eq!(p.name().parse::<Pattern>(), Ok(p));
        }
        assert_eq!("SEARCH".parse::<Pattern>(), Ok(Pattern::Search));
        assert!(matches!(
            "vee".parse::<Pattern>(),
            Err(SimError::UnknownPattern(_))
        ));
        assert!(generate(Pattern::Search, 0, 10).is_err());
        assert!(generate(Pattern::Search, MAX_SWARM_UAVS + 1, 10).is_err());
        assert!(generate(Pattern::Search, 4, 0).is_err());
        let bad = UuLinks {
            range_m: 0.0,
            nearest: 3,
        };
        assert!(simulate_swarm(&cfg(bad), Scenario::Exp1, Pattern::Search, 4, 1, 0, 10).is_err());
        let bad = UuLinks {
            range_m: 1e4,
            nearest: 0,
        };
        assert!(bad.check().is_err());
        assert!(
            UuLinks {
                range_m: f64::NAN,
                nearest: 1
            }
            .check()
            .is_err()
        );
        // A longer flight is the shorter one continued.
        let short = generate(Pattern::Search, 6, 700).unwrap();
        let long = generate(Pattern::Search, 6, 1400).unwrap();
        assert_eq!(short[..], long[..short.len()]);
    }
}
