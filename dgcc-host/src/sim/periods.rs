//! The evaluation periods a simulated dataset names in its meta.

use crate::dataset::{Period, PeriodName};

use super::scenario::Scenario;

/// First epoch of the `post-convergence` period (30 s).
pub const POST_CONVERGENCE_EPOCH: u32 = 300;

/// Clips `window` to `[0, epochs)`; `None` when nothing is left.
pub(crate) fn clip(window: [u32; 2], epochs: u32) -> Option<[u32; 2]> {
    let w = [window[0], window[1].min(epochs)];
    (w[0] < w[1]).then_some(w)
}

/// The evaluation periods written into the dataset's meta, clipped to
/// `[0, epochs)` (a period with no epoch left is omitted), all for every UAV
/// (`uav` absent: a fault on one UAV's rows reaches the others through
/// cooperation, so each is evaluated for all, as the paper's Table 7 does):
///
/// * a fault scenario: `normal`, every epoch outside its fault windows, then
///   one period per fault window named for its fault
///   ([`Scenario::fault_windows`]: exp1-faults `uu-fault` [1000, 1500),
///   `ub-fault` [2000, 2500), `concurrent` [3000, 3500); faults-ref `f-ref`;
///   faults-multi `f-2st`, `f-uu`; faults-nlos `f-nlos`, `f-link`);
///   `normal` is written too (a choice): an evaluator then needs no
///   knowledge of which names are fault windows, and a reader sees the
///   complement explicitly;
/// * every scenario: `post-convergence`, epochs >= 300.
///
/// `all` (every epoch) is left to the evaluator, as for any dataset.
pub fn periods(scenario: Scenario, epochs: u32) -> Vec<Period> {
    let mut out = Vec::new();
    let windows = scenario.fault_windows();
    if !windows.is_empty() {
        let mut normal = Vec::new();
        let mut start = 0;
        for (_, w) in windows {
            if let Some(c) = clip([start, w[0]], epochs) {
                normal.push(c);
            }
            start = w[1];
        }
        if let Some(c) = clip([start, epochs], epochs) {
            normal.push(c);
        }
        if !normal.is_empty() {
            out.push(Period {
                name: PeriodName::Normal,
                uav: None,
                epochs: normal,
            });
        }
        for (name, w) in windows {
            if let Some(c) = clip(*w, epochs) {
                out.push(Period {
                    name: name.clone(),
                    uav: None,
                    epochs: vec![c],
                });
            }
        }
    }
    if let Some(c) = clip([POST_CONVERGENCE_EPOCH, epochs], epochs) {
        out.push(Period {
            name: PeriodName::PostConvergence,
            uav: None,
            epochs: vec![c],
        });
    }
    out
}
