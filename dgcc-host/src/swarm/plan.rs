//! A dataset cut into what each node needs: its own rows per processed
//! epoch, the site and everyone's start (spec §6a, §9).
//!
//! The cut is the engine's ([`Prepared`], [`Start`]): the swarm and
//! `dgcc run` map station ids, choose the start and bucket the rows the
//! same way, so a perfect-link swarm and [`crate::engine::run`] process the
//! same epochs with the same rows.

use dgcc_core::{Kinematic, Params, Real, Site, UbRange, UuRange};

use crate::dataset::Dataset;
use crate::dispatch::{HostNode, LocalHostNode, STATIONS};
use crate::engine::{EngineError, Prepared, ProcessedEpoch, Start};

use super::membership::Schedule;
use super::{SwarmConfig, SwarmError};

/// One node's rows in its own scalar type: per processed epoch of the plan,
/// its U-U and U-B ranges (metres; peers ascending, stations as ascending
/// site indices).
pub(crate) type Rows<T> = Vec<(Vec<UuRange<T>>, Vec<UbRange<T>>)>;

/// The swarm's schedule: the prepared dataset from its start on.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    /// The dataset's rows, bucketed per processed epoch and UAV.
    pub prep: Prepared,
    /// Everyone's state at the first processed epoch.
    pub start: Start,
    /// Index into `prep.epochs` of the first processed epoch (the start's).
    pub first: usize,
    /// The dataset's rate, Hz.
    pub rate_hz: f64,
}

impl Plan {
    /// The plan of `ds`, which must be valid (docs/formats.md): with
    /// `init.csv` the filters start at the first epoch having a row, without
    /// it at the least-squares start (spec §9) ([`Start::from_dataset`]).
    /// Epochs without any row are not processed (spec §6a).
    pub fn new(ds: &Dataset) -> Result<Self, SwarmError> {
        ds.validate()?;
        let prep = Prepared::new(ds, None)?;
        let start = Start::from_dataset(ds, &prep)?;
        let first = prep.first_at(start.epoch);
        if first == prep.epochs.len() {
            return Err(EngineError::Empty.into());
        }
        Ok(Plan {
            prep,
            start,
            first,
            rate_hz: ds.meta.rate_hz,
        })
    }

    /// UAV count `L`.
    pub fn uavs(&self) -> usize {
        self.prep.uavs
    }

    /// The processed epochs, ascending (never empty).
    pub fn epochs(&self) -> &[ProcessedEpoch] {
        &self.prep.epochs[self.first..]
    }

    /// UAV `uav`'s rows of every processed epoch, in scalar type `T`, as
    /// the membership `schedule` leaves them: none while `uav` is absent,
    /// and no U-U row to a peer that is absent.
    pub fn rows<T: Real>(&self, uav: usize, schedule: &Schedule) -> Rows<T> {
        (self.first..self.prep.epochs.len())
            .enumerate()
            .map(|(slot, e)| {
                if !schedule.present(uav, slot) {
                    return (Vec::new(), Vec::new());
                }
                (
                    self.prep
                        .uu(e, uav)
                        .iter()
                        .filter(|r| schedule.present(r.peer, slot))
                        .map(UuRange::cast)
                        .collect(),
                    self.prep.ub(e, uav).iter().map(UbRange::cast).collect(),
                )
            })
            .collect()
    }

    /// Node `id`'s global-state filter in scalar type `T`, (re)started at
    /// `slot` from `states` (everyone's; [`Plan::start`] at slot 0), the
    /// site and the default parameters at the dataset's rate, with the
    /// initial deviations `(sigma_p0 m, sigma_v0 m/s)` of `sigma` (the
    /// defaults when `None`).
    pub fn node_from<T: Real, const L: usize, const N: usize, const M: usize>(
        &self,
        id: usize,
        cfg: &SwarmConfig,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<HostNode<T, L, N, M>, SwarmError> {
        let (site, start, params) = self.parts(id, slot, states, sigma)?;
        HostNode::<T, L, N, M>::new(id, cfg.algorithm, params, site, &start)
            .map_err(|source| self.filter_error(id, slot, source))
    }

    /// Node `id`'s local-state filter (docs/algorithm.md §13), as
    /// [`Plan::node_from`]; `states[id]` is its start.
    pub fn local_node_from<T: Real>(
        &self,
        id: usize,
        cfg: &SwarmConfig,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<LocalHostNode<T>, SwarmError> {
        let (site, start, params) = self.parts(id, slot, states, sigma)?;
        let err = |source| self.filter_error(id, slot, source);
        let sender = u8::try_from(id).map_err(|_| err(dgcc_core::Error::UavOutOfRange))?;
        let own = *start
            .get(id)
            .ok_or_else(|| err(dgcc_core::Error::InitialStateLength))?;
        LocalHostNode::<T>::new(sender, cfg.algorithm, params, site, own).map_err(err)
    }

    fn filter_error(&self, id: usize, slot: usize, source: dgcc_core::Error) -> SwarmError {
        SwarmError::Filter {
            uav: id,
            epoch: self.epochs()[slot.min(self.epochs().len() - 1)].epoch,
            source,
        }
    }

    /// The site, the start and the parameters of node `id` at `slot`.
    #[allow(clippy::type_complexity)]
    fn parts<T: Real>(
        &self,
        id: usize,
        slot: usize,
        states: &[Kinematic<f64>],
        sigma: Option<(f64, f64)>,
    ) -> Result<(Site<T, STATIONS>, Vec<Kinematic<T>>, Params<T>), SwarmError> {
        let err = |source| self.filter_error(id, slot, source);
        let stations: Vec<[T; 3]> = self
            .prep
            .site
            .positions()
            .iter()
            .map(|p| p.map(T::lit))
            .collect();
        let site = Site::<T, STATIONS>::new(&stations, self.prep.site.reference()).map_err(err)?;
        let start: Vec<Kinematic<T>> = states
            .iter()
            .map(|k| Kinematic {
                pos: k.pos.map(T::lit),
                vel: k.vel.map(T::lit),
            })
            .collect();
        let mut params = Params::<T> {
            rate_hz: T::lit(self.rate_hz),
            ..Params::default()
        };
        if let Some((p0, v0)) = sigma {
            params.sigma_p0 = T::lit(p0);
            params.sigma_v0 = T::lit(v0);
        }
        Ok((site, start, params))
    }
}
