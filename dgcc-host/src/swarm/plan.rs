//! A dataset cut into what each node needs: its own rows per processed
//! epoch, the site and everyone's start (spec §6a, §9).

use dgcc_core::{Kinematic, UbRange, UuRange};

use crate::dataset::{Dataset, least_squares_init};

use super::SwarmError;

/// One UAV's ranges of one processed epoch (f64, station ids as core indices).
#[derive(Clone, Debug, Default)]
pub(crate) struct EpochRows {
    pub uu: Vec<UuRange<f64>>,
    pub ub: Vec<UbRange<f64>>,
}

/// The swarm's schedule.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    pub uavs: usize,
    pub rate_hz: f64,
    /// Station positions in core index order (ascending dataset id).
    pub stations: Vec<[f64; 3]>,
    /// Core index of the reference station.
    pub reference: usize,
    /// Everyone's state at the first processed epoch.
    pub start: Vec<Kinematic<f64>>,
    /// Processed epochs (ascending) and their times.
    pub epochs: Vec<(u32, f64)>,
    /// `rows[uav][slot]`.
    pub rows: Vec<Vec<EpochRows>>,
}

impl Plan {
    /// The plan of `ds`: with `init.csv` the filters start at the first epoch
    /// having a row, without it at the least-squares start (spec §9). Epochs
    /// without any row are not processed (spec §6a).
    pub fn new(ds: &Dataset) -> Result<Self, SwarmError> {
        ds.validate()?;
        let uavs = ds.meta.uavs;
        let (start, first) = match &ds.init {
            Some(init) => (init.clone(), 0u32),
            None => {
                let fix = least_squares_init(ds).map_err(|e| SwarmError::Init(e.to_string()))?;
                (fix.states, fix.epoch)
            }
        };
        let ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
        let index = |id: usize| ids.binary_search(&id).ok();
        let reference = index(ds.site.reference)
            .ok_or_else(|| SwarmError::Init("reference station is not in the site".into()))?;
        let stations = ds.site.stations.iter().map(|s| s.enu).collect();

        let mut epochs: Vec<(u32, f64)> = Vec::new();
        let mut rows: Vec<Vec<EpochRows>> = vec![Vec::new(); uavs];
        let mut slot_of = |epoch: u32, t_s: f64, rows: &mut Vec<Vec<EpochRows>>| -> usize {
            if epochs.last().is_none_or(|&(e, _)| e < epoch) {
                epochs.push((epoch, t_s));
                for r in rows.iter_mut() {
                    r.push(EpochRows::default());
                }
            }
            // Rows of one file are sorted by epoch; the two files are merged below.
            epochs.len() - 1
        };
        // Merge ub and uu by epoch (both sorted by epoch).
        let (mut i, mut j) = (0, 0);
        let (ub, uu) = (&ds.ub, &ds.uu);
        while i < ub.len() || j < uu.len() {
            let take_ub = j >= uu.len() || (i < ub.len() && ub[i].epoch <= uu[j].epoch);
            if take_ub {
                let r = &ub[i];
                i += 1;
                if r.epoch < first {
                    continue;
                }
                let s = slot_of(r.epoch, r.t_s, &mut rows);
                let station = index(r.station)
                    .ok_or_else(|| SwarmError::Init(format!("unknown station {}", r.station)))?;
                rows[r.uav][s].ub.push(UbRange {
                    station,
                    range_m: r.range_m,
                });
            } else {
                let r = &uu[j];
                j += 1;
                if r.epoch < first {
                    continue;
                }
                let s = slot_of(r.epoch, r.t_s, &mut rows);
                rows[r.uav][s].uu.push(UuRange {
                    peer: r.peer,
                    range_m: r.range_m,
                });
            }
        }
        if epochs.is_empty() {
            return Err(SwarmError::Init(
                "the dataset has no rows to process".into(),
            ));
        }
        Ok(Plan {
            uavs,
            rate_hz: ds.meta.rate_hz,
            stations,
            reference,
            start,
            epochs,
            rows,
        })
    }
}
