//! The swarm's accuracy against the truth.

use super::EstimateRow;

/// Per UAV, the 3D position RMS against `truth` over the estimates at
/// epochs `>= from_epoch` (`None` for a UAV without matched epochs).
pub fn rms3d_per_uav(
    estimates: &[EstimateRow],
    truth: &[crate::dataset::TruthRow],
    uavs: usize,
    from_epoch: u32,
) -> Vec<Option<f64>> {
    let t: std::collections::HashMap<(u32, usize), [f64; 3]> = truth
        .iter()
        .map(|r| ((r.epoch, r.uav), r.state.pos))
        .collect();
    let mut sum = vec![(0.0f64, 0usize); uavs];
    for e in estimates.iter().filter(|e| e.epoch >= from_epoch) {
        if let (Some(p), Some(acc)) = (t.get(&(e.epoch, e.uav)), sum.get_mut(e.uav)) {
            let d2: f64 = (0..3).map(|a| (e.state.pos[a] - p[a]).powi(2)).sum();
            acc.0 += d2;
            acc.1 += 1;
        }
    }
    sum.into_iter()
        .map(|(s, n)| (n > 0).then(|| (s / n as f64).sqrt()))
        .collect()
}
