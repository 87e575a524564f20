//! What a swarm run gives: the estimate rows, per-node counters and timing.

use dgcc_core::{Algorithm, Estimate, GroupReport, Kinematic, Real};

use super::{NodeStats, Timing};

/// One row of `estimates.csv` (docs/formats.md), widened to `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateRow {
    /// The algorithm of every node.
    pub algo: Algorithm,
    /// Monte Carlo run (always 0: a swarm run is one run).
    pub run: u32,
    /// The dataset's epoch counter.
    pub epoch: u32,
    /// Its time, s.
    pub t_s: f64,
    /// The node's UAV id.
    pub uav: usize,
    /// The node's estimate of itself after fusion: ENU position (m) and
    /// velocity (m/s).
    pub state: Kinematic<f64>,
    /// `sqrt(tr)` of the own 3x3 position block of P, m.
    pub pos_std_m: f64,
    /// U-B group sigma of the epoch's update, m (`None`: no U-B group).
    pub sigma_ub_m: Option<f64>,
    /// U-U group sigma of the epoch's update, m (`None`: no U-U group).
    pub sigma_uu_m: Option<f64>,
    /// U-B compensation factor lambda (`None`: not adapted).
    pub lambda_ub: Option<f64>,
    /// U-U compensation factor lambda (`None`: not adapted).
    pub lambda_uu: Option<f64>,
    /// The own 3x3 position block of P, `[ee, en, eu, nn, nu, uu]`, m^2.
    pub pos_cov_m2: [f64; 6],
}

/// The result of a swarm run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SwarmOutput {
    /// Sorted by (epoch, uav).
    pub estimates: Vec<EstimateRow>,
    /// Indexed by UAV.
    pub nodes: Vec<NodeStats>,
    /// Indexed by UAV.
    pub timing: Vec<Timing>,
}

/// The estimate row of UAV `uav` (algorithm `algo`) after its epoch: its
/// own estimate `e` and the epoch's U-B and U-U group reports.
pub(super) fn estimate_row<T: Real>(
    algo: Algorithm,
    uav: usize,
    epoch: u32,
    t_s: f64,
    e: &Estimate<T>,
    ub: Option<GroupReport<T>>,
    uu: Option<GroupReport<T>>,
) -> EstimateRow {
    let f = |v: T| v.to_f64();
    EstimateRow {
        algo,
        run: 0,
        epoch,
        t_s,
        uav,
        state: Kinematic {
            pos: e.state.pos.map(f),
            vel: e.state.vel.map(f),
        },
        pos_std_m: f(e.pos_std_m),
        sigma_ub_m: ub.map(|g| f(g.sigma_m)),
        sigma_uu_m: uu.map(|g| f(g.sigma_m)),
        lambda_ub: ub.and_then(|g| g.lambda).map(f),
        lambda_uu: uu.and_then(|g| g.lambda).map(f),
        pos_cov_m2: e.pos_cov_m2.map(f),
    }
}
