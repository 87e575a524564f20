//! Per-node compute times of a swarm run.

use std::time::Duration;

/// Per-epoch compute times of one node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timing {
    /// The node's UAV id.
    pub uav: usize,
    /// One per processed epoch.
    pub samples: Vec<Duration>,
}

/// Quantiles of a set of epoch times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimingSummary {
    /// Number of epoch times.
    pub samples: usize,
    /// Nearest-rank median.
    pub p50: Duration,
    /// Nearest-rank 99th percentile.
    pub p99: Duration,
    /// The longest.
    pub max: Duration,
    /// Epochs above the budget.
    pub over_budget: usize,
}

impl TimingSummary {
    /// Nearest-rank p50 / p99 and the maximum of `samples` (`None` if empty).
    pub fn of(samples: &[Duration], budget: Duration) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let mut s = samples.to_vec();
        s.sort_unstable();
        let rank = |q: f64| s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Some(TimingSummary {
            samples: s.len(),
            p50: rank(0.50),
            p99: rank(0.99),
            max: s[s.len() - 1],
            over_budget: s.iter().filter(|d| **d > budget).count(),
        })
    }
}
