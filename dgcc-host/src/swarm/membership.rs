//! Membership during a swarm run: UAVs that join mid-flight, fall silent or
//! restart ([`MemberEvent`], [`SwarmConfig::events`]).
//!
//! * **Join** at epoch `e`: before `e` the UAV is absent (it has no rows,
//!   sends nothing, nobody ranges to it, it reports no estimate); at `e` its
//!   node starts from a *coarse start*.
//! * **Leave** at epoch `e`: from `e` on the UAV is absent (it has left, or
//!   its radio and its ranging failed together). Its neighbours hear nothing
//!   more from it: in the global-state mode its block of their state is only
//!   predicted from then on and no message of it is fused ("with the
//!   messages that arrived", docs/algorithm.md §6a), which is the swarm's
//!   behaviour under loss; nobody has to decide that it is gone.
//! * **Restart** at epoch `e`: the node loses its memory (a power cycle) and
//!   starts again from a coarse start, with a new receiver and signer.
//!   With `persisted`, the node had written its replay state to
//!   non-volatile memory: its signer resumes at a counter above every one it
//!   used (the counter is written ahead in blocks of [`COUNTER_BLOCK`], so a
//!   write per block suffices) and its receiver's replay table is restored
//!   from the last written block ([`dgcc_core::wire::Receiver::set_counter_floor`]).
//!   Without it the signer starts again at counter 1 and the receivers
//!   refuse its frames as replays until its counter passes what they have
//!   seen: the failure that persisting the counter prevents.
//!
//! The coarse start of a node that joins or restarts at epoch `e` is the
//! truth at `e` plus N(0, `pos_std_m`^2) per position axis and
//! N(0, `vel_std_m_s`^2) per velocity axis (seeded; [`Coarse`]), for every
//! UAV of its state, with `sigma_p0`, `sigma_v0` set to those deviations:
//! a node that has just booted knows where the swarm was briefed to be, not
//! where it is. The dataset must carry `truth.csv`.

use std::collections::HashMap;

use dgcc_core::Kinematic;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{SwarmConfig, SwarmError};
use crate::dataset::Dataset;
use crate::engine::ProcessedEpoch;

/// Frames a node signs between two writes of its counter to non-volatile
/// memory: it writes `counter + COUNTER_BLOCK` ahead and resumes there.
pub const COUNTER_BLOCK: u64 = 64;

/// A change of the swarm's membership at a dataset epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemberEvent {
    /// `uav` is absent before `epoch` and starts coarse at it.
    Join {
        /// The UAV.
        uav: usize,
        /// Its first epoch.
        epoch: u32,
    },
    /// `uav` is absent from `epoch` on.
    Leave {
        /// The UAV.
        uav: usize,
        /// Its first absent epoch.
        epoch: u32,
    },
    /// `uav`'s node restarts coarse at `epoch`.
    Restart {
        /// The UAV.
        uav: usize,
        /// The epoch of the restart.
        epoch: u32,
        /// Whether its replay state survived the restart (module doc).
        persisted: bool,
    },
}

impl MemberEvent {
    /// The UAV the event is about.
    pub fn uav(&self) -> usize {
        match *self {
            MemberEvent::Join { uav, .. }
            | MemberEvent::Leave { uav, .. }
            | MemberEvent::Restart { uav, .. } => uav,
        }
    }

    /// Its epoch.
    pub fn epoch(&self) -> u32 {
        match *self {
            MemberEvent::Join { epoch, .. }
            | MemberEvent::Leave { epoch, .. }
            | MemberEvent::Restart { epoch, .. } => epoch,
        }
    }

    /// `join:UAV@EPOCH`, `leave:UAV@EPOCH`, `restart:UAV@EPOCH` (replay
    /// state persisted) or `reboot:UAV@EPOCH` (lost), as `dgcc swarm
    /// --event` takes them.
    pub fn parse(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "{s:?}: expected join:UAV@EPOCH, leave:UAV@EPOCH, restart:UAV@EPOCH or reboot:UAV@EPOCH"
            )
        };
        let (kind, rest) = s.trim().split_once(':').ok_or_else(bad)?;
        let (uav, epoch) = rest.split_once('@').ok_or_else(bad)?;
        let uav: usize = uav.trim().parse().map_err(|_| bad())?;
        let epoch: u32 = epoch.trim().parse().map_err(|_| bad())?;
        Ok(match kind.trim() {
            "join" => MemberEvent::Join { uav, epoch },
            "leave" => MemberEvent::Leave { uav, epoch },
            "restart" => MemberEvent::Restart {
                uav,
                epoch,
                persisted: true,
            },
            "reboot" => MemberEvent::Restart {
                uav,
                epoch,
                persisted: false,
            },
            _ => return Err(bad()),
        })
    }
}

/// How coarse a joining or restarting node's start is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coarse {
    /// Standard deviation of the start's position error per axis, m.
    pub pos_std_m: f64,
    /// Standard deviation of the start's velocity error per axis, m/s.
    pub vel_std_m_s: f64,
    /// Seed of the start errors.
    pub seed: u64,
}

impl Default for Coarse {
    fn default() -> Self {
        Coarse {
            pos_std_m: 100.0,
            vel_std_m_s: 10.0,
            seed: 1,
        }
    }
}

/// A (re)start of one node at one slot of the plan.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Start {
    /// Everyone's state as the node believes it at the slot.
    pub states: Vec<Kinematic<f64>>,
    /// `Some(persisted)` for a restart, `None` for a join.
    pub restart: Option<bool>,
}

/// The events of a run cut to slots: who is present when, who (re)starts
/// where and from what.
#[derive(Clone, Debug, Default)]
pub(crate) struct Schedule {
    /// Per UAV, the first slot it is present (0 without a join).
    present_from: Vec<usize>,
    /// Per UAV, the first slot it is absent (past the end without a leave).
    present_until: Vec<usize>,
    /// Per (uav, slot), the node's coarse (re)start.
    starts: HashMap<(usize, usize), Start>,
    /// The coarse start's deviations.
    pub coarse: Coarse,
}

impl Schedule {
    /// The schedule of `cfg.events` over `epochs` of `ds` (`uavs` UAVs).
    /// An event at an epoch that is not processed acts at the next
    /// processed one.
    pub fn new(
        ds: &Dataset,
        cfg: &SwarmConfig,
        epochs: &[ProcessedEpoch],
    ) -> Result<Self, SwarmError> {
        let uavs = ds.meta.uavs;
        let n = epochs.len();
        let mut s = Schedule {
            present_from: vec![0; uavs],
            present_until: vec![n; uavs],
            starts: HashMap::new(),
            coarse: cfg.coarse,
        };
        if cfg.events.is_empty() {
            return Ok(s);
        }
        let c = cfg.coarse;
        if !(c.pos_std_m.is_finite()
            && c.pos_std_m > 0.0
            && c.vel_std_m_s.is_finite()
            && c.vel_std_m_s > 0.0)
        {
            return Err(SwarmError::Config(
                "the coarse start's deviations must be positive".into(),
            ));
        }
        let Some(truth) = &ds.truth else {
            return Err(SwarmError::Config(
                "membership events need truth.csv (the coarse start is drawn about it)".into(),
            ));
        };
        let truth: HashMap<(u32, usize), Kinematic<f64>> =
            truth.iter().map(|r| ((r.epoch, r.uav), r.state)).collect();
        let slot_of = |epoch: u32| epochs.partition_point(|e| e.epoch < epoch);
        for ev in &cfg.events {
            let uav = ev.uav();
            if uav >= uavs {
                return Err(SwarmError::Config(format!(
                    "membership event {ev:?}: uav {uav} is not a UAV of the dataset"
                )));
            }
            let slot = slot_of(ev.epoch());
            if slot == 0 || slot >= n {
                return Err(SwarmError::Config(format!(
                    "membership event {ev:?}: its epoch must fall after the first processed epoch and before the last"
                )));
            }
            let restart = match *ev {
                MemberEvent::Leave { .. } => {
                    s.present_until[uav] = s.present_until[uav].min(slot);
                    continue;
                }
                MemberEvent::Join { .. } => {
                    s.present_from[uav] = s.present_from[uav].max(slot);
                    None
                }
                MemberEvent::Restart { persisted, .. } => Some(persisted),
            };
            let epoch = epochs[slot].epoch;
            let mut rng = ChaCha8Rng::seed_from_u64(
                c.seed ^ ((uav as u64) << 40) ^ ((epoch as u64) << 8) ^ 0x6d656d62,
            );
            let mut draw = |std: f64| -> f64 {
                let z: f64 = StandardNormal.sample(&mut rng);
                std * z
            };
            let mut states = Vec::with_capacity(uavs);
            for u in 0..uavs {
                let t = truth.get(&(epoch, u)).ok_or_else(|| {
                    SwarmError::Config(format!(
                        "membership event {ev:?}: truth.csv has no row of uav {u} at epoch {epoch}"
                    ))
                })?;
                let pos = t.pos.map(|v| v + draw(c.pos_std_m));
                let vel = t.vel.map(|v| v + draw(c.vel_std_m_s));
                states.push(Kinematic { pos, vel });
            }
            s.starts.insert((uav, slot), Start { states, restart });
        }
        for u in 0..uavs {
            if s.present_from[u] >= s.present_until[u] {
                return Err(SwarmError::Config(format!(
                    "uav {u} would never be present (its join is not before its leave)"
                )));
            }
        }
        Ok(s)
    }

    /// Whether `uav` is in the swarm at `slot`.
    pub fn present(&self, uav: usize, slot: usize) -> bool {
        match (self.present_from.get(uav), self.present_until.get(uav)) {
            (Some(&a), Some(&b)) => a <= slot && slot < b,
            // No schedule (no events): everyone, always.
            _ => true,
        }
    }

    /// The (re)start of `uav` at `slot`, if any.
    pub fn start(&self, uav: usize, slot: usize) -> Option<&Start> {
        self.starts.get(&(uav, slot))
    }

    /// The counter a node resumes at after a restart with persisted replay
    /// state, when its next counter was `next`: the block written ahead.
    pub fn resume_counter(next: u64) -> u64 {
        (next / COUNTER_BLOCK + 1) * COUNTER_BLOCK
    }

    /// The replay floor a restarted node's receiver restores for a sender
    /// whose last accepted counter was `last`: the last block written,
    /// which is at or below it.
    pub fn restored_floor(last: u64) -> u64 {
        last / COUNTER_BLOCK * COUNTER_BLOCK
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_parse() {
        assert_eq!(
            MemberEvent::parse("join:2@100"),
            Ok(MemberEvent::Join { uav: 2, epoch: 100 })
        );
        assert_eq!(
            MemberEvent::parse(" leave: 1 @ 7"),
            Ok(MemberEvent::Leave { uav: 1, epoch: 7 })
        );
        assert_eq!(
            MemberEvent::parse("restart:0@5"),
            Ok(MemberEvent::Restart {
                uav: 0,
                epoch: 5,
                persisted: true
            })
        );
        assert_eq!(
            MemberEvent::parse("reboot:0@5"),
            Ok(MemberEvent::Restart {
                uav: 0,
                epoch: 5,
                persisted: false
            })
        );
        for bad in ["join:2", "join@2:3", "fly:1@2", "join:x@2", "join:1@-2", ""] {
            assert!(MemberEvent::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn counters_resume_above_and_floors_restore_below() {
        assert_eq!(Schedule::resume_counter(1), 64);
        assert_eq!(Schedule::resume_counter(63), 64);
        assert_eq!(Schedule::resume_counter(64), 128);
        assert_eq!(Schedule::restored_floor(63), 0);
        assert_eq!(Schedule::restored_floor(64), 64);
        assert_eq!(Schedule::restored_floor(200), 192);
        for next in 0..300 {
            assert!(Schedule::resume_counter(next) >= next);
            assert!(Schedule::restored_floor(next) <= next);
        }
    }
}
