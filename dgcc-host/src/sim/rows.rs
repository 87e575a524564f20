//! The rows of a simulated dataset: U-B and U-U ranges with their noise,
//! loss, mask and faults, and the initial estimate (`init.csv`).
//!
//! * U-B: for every UAV and every station of the scenario's site, the true
//!   range plus N(0, `sigma_ub_m`^2) (2.0 m).
//! * U-U: for every ordered pair (i, j), i != j, UAV i's own row
//!   `uu(uav = i, peer = j)`: the true distance plus N(0, `sigma_uu_m`^2)
//!   (1.5 m), its own draw (spec §9 \[choice\]). With a link rule
//!   ([`SimConfig::uu_links`], the swarms') only the pairs it selects at
//!   the epoch, with the same draws (a row's noise does not depend on
//!   which other rows exist).
//!
//! * Time tags ([`SimConfig::jitter_ms`] `J` > 0): each row is measured at
//!   its own time `t_meas = t_s + J (2 v - 1)` ms, `v` uniform in [0, 1)
//!   from the row's jitter draw, and its true range is the distance between
//!   the true positions at `t_meas` ([`Track`], cubic Hermite between the
//!   epochs, error < 1e-6 m at 10 Hz); the row carries `t_meas_s`. Which
//!   rows exist (loss, the Exp. 4 mask, taken at the epoch), their noise and
//!   their faults do not depend on `J`; with `J` = 0 no jitter is drawn and
//!   the rows are the untagged ones, bit for bit.
//!
//! All draws come from [`super::rng`] with the Monte Carlo key `(seed, run)`:
//! the base noise of a row depends only on (seed, run, epoch, uav,
//! station|peer), never on the scenario or twin, so run `k` of every scenario
//! shares it; loss, every fault kind ([`super::fault`]), the jitter and the
//! initial error have their own streams.
//!
//! Every true range of the presets exceeds 1 km, so a simulated range is
//! positive; with absurd noise settings a range is clamped to 1 mm, keeping
//! the row set independent of the noise.

use crate::dataset::{Fault, Kinematic, Site, TruthRow, UbRow, UuRow};

use super::SimError;
use super::fault::{FaultDraws, Rows};
use super::rng::{Domain, Draws, MAX_ID, Stream};
use super::scenario::{Scenario, SimConfig, Twin};
use super::site::{distance, elevation};
use super::track::Track;
#[cfg(doc)]
use super::trajectory::generate;

/// Truth laid out as [`generate`] makes it: row `k * uavs + i` is epoch `k`
/// of UAV `i`. Returns (epochs, uavs).
pub(crate) fn truth_layout(truth: &[TruthRow]) -> Result<(u32, usize), SimError> {
    let uavs = truth.iter().take_while(|r| r.epoch == 0).count();
    if uavs == 0 || uavs > MAX_ID || !truth.len().is_multiple_of(uavs) {
        return Err(SimError::BadParameter(
            "truth must hold every UAV at every epoch from 0".into(),
        ));
    }
    for (n, r) in truth.iter().enumerate() {
        if r.epoch as usize != n / uavs || r.uav != n % uavs {
            return Err(SimError::BadParameter(format!(
                "truth row {n} is (epoch {}, uav {}), expected (epoch {}, uav {})",
                r.epoch,
                r.uav,
                n / uavs,
                n % uavs
            )));
        }
    }
    Ok(((truth.len() / uavs) as u32, uavs))
}

/// The U-B rows of `scenario` on `site` (normally `scenario.site()`) for
/// truth laid out by [`generate`], sorted by (epoch, uav, station); the
/// faults of [`Scenario::faults`] as `cfg.twin` says.
pub fn ub_rows(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: &[TruthRow],
    site: &Site,
    seed: u64,
    run: u32,
) -> Result<Vec<UbRow>, SimError> {
    cfg.check()?;
    truth_layout(truth)?;
    if site.stations.iter().any(|s| s.id >= MAX_ID) {
        return Err(SimError::BadSite("station id too large".into()));
    }
    let faults = match cfg.twin {
        Twin::NoFaults => Vec::new(),
        Twin::Faulted | Twin::DropFaulty => scenario.faults(cfg.fault),
    };
    let drop = cfg.twin == Twin::DropFaulty;
    let mut noise = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbNoise);
    let mut loss = Draws::new(Domain::MonteCarlo, seed, run, Stream::UbLoss);
    let mut fault_draws = FaultDraws::new(Rows::Ub, seed, run);
    let mut jitter = Jitter::new(cfg, truth, Stream::UbJitter, seed, run);
    let mask = cfg.mask_deg.to_radians();
    let mut rows = Vec::with_capacity(truth.len() * site.stations.len());
    for r in truth {
        for st in &site.stations {
            let (k, i, b) = (r.epoch, r.uav, st.id);
            if scenario.has_mask() && elevation(&st.enu, &r.state.pos) < mask {
                continue;
            }
            if scenario.has_loss() && loss.uniform(k, i, b) < cfg.loss_prob {
                continue;
            }
            let (t_meas_s, pos) = match jitter.as_mut() {
                None => (None, r.state.pos),
                Some(j) => {
                    let t = j.time(r.t_s, k, i, b);
                    (Some(t), j.position(i, t, r.state.pos))
                }
            };
            let mut range = distance(&pos, &st.enu) + cfg.sigma_ub_m * noise.normal(k, i, b);
            if fault_draws.apply(&faults, k, i, b, &mut range) && drop {
                continue;
            }
            rows.push(UbRow {
                t_meas_s,
                epoch: k,
                t_s: r.t_s,
                uav: i,
                station: b,
                range_m: range.max(1e-3),
            });
        }
    }
    Ok(rows)
}

/// The time tags of [`SimConfig::jitter_ms`]: one draw per row from its own
/// stream, and the true positions at the tagged time.
#[derive(Debug)]
struct Jitter {
    half_width_s: f64,
    draws: Draws,
    track: Track,
}

impl Jitter {
    /// `None` when `cfg.jitter_ms` is 0 (no time tags).
    fn new(
        cfg: &SimConfig,
        truth: &[TruthRow],
        stream: Stream,
        seed: u64,
        run: u32,
    ) -> Option<Self> {
        (cfg.jitter_ms > 0.0).then(|| Self {
            half_width_s: cfg.jitter_ms / 1000.0,
            draws: Draws::new(Domain::MonteCarlo, seed, run, stream),
            track: Track::new(truth),
        })
    }

    /// The measurement time of the row (epoch, uav, link) of an epoch at `t_s`.
    fn time(&mut self, t_s: f64, epoch: u32, uav: usize, link: usize) -> f64 {
        t_s + self.half_width_s * (2.0 * self.draws.uniform(epoch, uav, link) - 1.0)
    }

    /// UAV `uav`'s true position at `t` (`fallback`: its epoch position, for
    /// a UAV the track lacks, which a checked truth layout excludes).
    fn position(&self, uav: usize, t: f64, fallback: [f64; 3]) -> [f64; 3] {
        self.track.position(uav, t).unwrap_or(fallback)
    }
}

/// The U-U noise and fault generator shared by [`uu_rows`] and the replay's
/// redraw: one row of UAV `uav` to `peer` at `epoch` over true distance `d`.
#[derive(Debug)]
pub(crate) struct UuNoise {
    sigma: f64,
    noise: Draws,
    faults: FaultDraws,
}

impl UuNoise {
    pub(crate) fn new(sigma: f64, seed: u64, run: u32) -> Self {
        Self {
            sigma,
            noise: Draws::new(Domain::MonteCarlo, seed, run, Stream::UuNoise),
            faults: FaultDraws::new(Rows::Uu, seed, run),
        }
    }

    /// The range (clamped to 1 mm) and whether a fault of `faults` made the
    /// row faulty. Precondition: `uav`, `peer` < [`MAX_ID`].
    pub(crate) fn range(
        &mut self,
        d: f64,
        epoch: u32,
        uav: usize,
        peer: usize,
        faults: &[Fault],
    ) -> (f64, bool) {
        let mut range = d + self.sigma * self.noise.normal(epoch, uav, peer);
        let faulty = self.faults.apply(faults, epoch, uav, peer, &mut range);
        (range.max(1e-3), faulty)
    }
}

/// The U-U rows of `scenario` for truth laid out by [`generate`]:
/// every ordered pair, or those [`SimConfig::uu_links`] selects at each
/// epoch (from the true positions at the epoch, before loss), sorted by
/// (epoch, uav, peer); the faults of [`Scenario::faults`] as `cfg.twin` says.
pub fn uu_rows(
    cfg: &SimConfig,
    scenario: Scenario,
    truth: &[TruthRow],
    seed: u64,
    run: u32,
) -> Result<Vec<UuRow>, SimError> {
    cfg.check()?;
    let (_, uavs) = truth_layout(truth)?;
    let faults = match cfg.twin {
        Twin::NoFaults => Vec::new(),
        Twin::Faulted | Twin::DropFaulty => scenario.faults(cfg.fault),
    };
    let drop = cfg.twin == Twin::DropFaulty;
    let mut uu_gen = UuNoise::new(cfg.sigma_uu_m, seed, run);
    let mut loss = Draws::new(Domain::MonteCarlo, seed, run, Stream::UuLoss);
    let mut jitter = Jitter::new(cfg, truth, Stream::UuJitter, seed, run);
    let mut rows = Vec::with_capacity(truth.len() * uavs.saturating_sub(1));
    let mut linked = vec![false; uavs * uavs];
    for epoch_rows in truth.chunks(uavs) {
        if let Some(links) = &cfg.uu_links {
            let pos: Vec<[f64; 3]> = epoch_rows.iter().map(|r| r.state.pos).collect();
            linked.fill(false);
            for (i, js) in links.neighbours(&pos).into_iter().enumerate() {
                for j in js {
                    linked[i * uavs + j] = true;
                }
            }
        }
        for a in epoch_rows {
            for b in epoch_rows {
                let (k, i, j) = (a.epoch, a.uav, b.uav);
                if i == j || (cfg.uu_links.is_some() && !linked[i * uavs + j]) {
                    continue;
                }
                if scenario.has_loss() && loss.uniform(k, i, j) < cfg.loss_prob {
                    continue;
                }
                let (t_meas_s, d) = match jitter.as_mut() {
                    None => (None, distance(&a.state.pos, &b.state.pos)),
                    Some(jit) => {
                        let t = jit.time(a.t_s, k, i, j);
                        let (pa, pb) = (
                            jit.position(i, t, a.state.pos),
                            jit.position(j, t, b.state.pos),
                        );
                        (Some(t), distance(&pa, &pb))
                    }
                };
                let (range_m, faulty) = uu_gen.range(d, k, i, j, &faults);
                if faulty && drop {
                    continue;
                }
                rows.push(UuRow {
                    t_meas_s,
                    epoch: k,
                    t_s: a.t_s,
                    uav: i,
                    peer: j,
                    range_m,
                });
            }
        }
    }
    Ok(rows)
}

/// The initial estimate (`init.csv`): each UAV's truth at epoch 0 plus
/// N(0, `sigma_p0_m`^2) per position axis and N(0, `sigma_v0_mps`^2) per
/// velocity axis, from the initial-error stream of `(seed, run)`.
/// `truth0[i]` is UAV `i`'s truth (at most [`MAX_ID`] UAVs).
pub fn initial_estimate(
    cfg: &SimConfig,
    truth0: &[Kinematic],
    seed: u64,
    run: u32,
) -> Vec<Kinematic> {
    let mut d = Draws::new(Domain::MonteCarlo, seed, run, Stream::InitError);
    truth0
        .iter()
        .enumerate()
        .map(|(i, s)| Kinematic {
            pos: std::array::from_fn(|ax| s.pos[ax] + cfg.sigma_p0_m * d.normal(0, i, ax)),
            vel: std::array::from_fn(|ax| s.vel[ax] + cfg.sigma_v0_mps * d.normal(0, i, 3 + ax)),
        })
        .collect()
}
