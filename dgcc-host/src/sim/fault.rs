//! Fault injection (spec §9, §11): the error a declared [`Fault`]
//! (`dataset::Fault`, the data a dataset carries in `[[fault]]`) adds to one
//! range row, drawn from the fault streams of [`super::rng`].
//!
//! The simulator ([`super::rows`]) and the replay's Monte Carlo redraw
//! ([`super::replay`]) both inject through `FaultDraws::error`, so a redraw
//! with a dataset's seed and run reproduces the simulator's faulted rows
//! bit for bit. Every kind has its own streams, apart from the nominal
//! noise streams; so adding a fault to a row never changes another row or
//! the row's nominal noise (common random numbers between a scenario, its
//! fault-free twin and its clairvoyant twin, spec §11).
//!
//! Per kind (`link` = station id for U-B, peer id for U-U):
//!
//! * composite: the paper's streams, `UbFaultNoise`/`UbFaultOutlier` (U-B)
//!   and `UuFaultNoise`/`UuFaultOutlier` (U-U), draw `(epoch, uav, link)`;
//! * step: no draw;
//! * nlos: phases from `UbNlosPhase`/`UuNlosPhase` at `(component, uav,
//!   link)` (one set per (seed, run) and row: the bias process is one
//!   realisation per run), spikes from `UbNlosSpike`/`UuNlosSpike` at
//!   `(epoch, uav, link)`;
//! * flaky: `UbFlaky` at `(block start, uav, station)`, `UuFlaky` at
//!   `(block start, min(uav, peer), max(uav, peer))`: both copies of a link
//!   share their bad blocks;
//! * recorded: no draw, no error (it is in the data already).

use std::f64::consts::TAU;

use crate::dataset::{CompositeFault, Fault, FaultKind, NlosFault};

use super::SimError;
use super::rng::{Domain, Draws, Stream};

/// Which rows a [`FaultDraws`] serves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Rows {
    Ub,
    Uu,
}

impl CompositeFault {
    /// The ramp bias at `epoch` inside `window` (0 outside it), metres.
    pub fn bias(&self, epoch: u32, window: [u32; 2]) -> f64 {
        if !in_window(epoch, window) {
            return 0.0;
        }
        let w = f64::from(epoch - window[0]);
        let half = f64::from(window[1] - window[0]) / 2.0;
        self.bias_max_m * (w / half).min(1.0)
    }

    /// The expected fault error at `epoch` inside `window`:
    /// bias + `outlier_prob * outlier_m`.
    pub fn mean_error(&self, epoch: u32, window: [u32; 2]) -> f64 {
        if in_window(epoch, window) {
            self.bias(epoch, window) + self.outlier_prob * self.outlier_m
        } else {
            0.0
        }
    }

    /// Checks every value's domain.
    pub(crate) fn check(&self) -> Result<(), SimError> {
        let ok = self.bias_max_m.is_finite()
            && self.sigma_m.is_finite()
            && self.sigma_m >= 0.0
            && (0.0..=1.0).contains(&self.outlier_prob)
            && self.outlier_m.is_finite();
        if ok {
            Ok(())
        } else {
            Err(SimError::BadParameter("fault model".into()))
        }
    }
}

impl NlosFault {
    /// The slowly varying bias at absolute epoch `epoch` for the phases
    /// `phases[j]` (radians) of the components, metres, in
    /// [`bias_min_m`, `bias_max_m`] (the process of [`NlosFault`]'s docs).
    pub fn bias(&self, epoch: u32, phases: &[f64]) -> f64 {
        let p0 = f64::from(self.periods_epochs.first().copied().unwrap_or(1).max(1));
        let (mut sum, mut weight) = (0.0, 0.0);
        for (&p, &phi) in self.periods_epochs.iter().zip(phases) {
            let p = f64::from(p.max(1));
            let a = p / p0;
            sum += a * (TAU * f64::from(epoch) / p + phi).sin();
            weight += a;
        }
        let s = if weight > 0.0 { sum / weight } else { 0.0 };
        let mid = 0.5 * (self.bias_min_m + self.bias_max_m);
        let half = 0.5 * (self.bias_max_m - self.bias_min_m);
        (mid + half * s).clamp(self.bias_min_m, self.bias_max_m)
    }
}

pub(crate) fn in_window(epoch: u32, window: [u32; 2]) -> bool {
    epoch >= window[0] && epoch < window[1]
}

/// The fault streams of one kind of row under one Monte Carlo key.
#[derive(Clone, Debug)]
pub(crate) struct FaultDraws {
    rows: Rows,
    noise: Draws,
    outlier: Draws,
    nlos_phase: Draws,
    nlos_spike: Draws,
    flaky: Draws,
}

impl FaultDraws {
    /// The fault streams of `rows` under the Monte Carlo key `(seed, run)`.
    pub(crate) fn new(rows: Rows, seed: u64, run: u32) -> Self {
        let (noise, outlier, phase, spike, flaky) = match rows {
            Rows::Ub => (
                Stream::UbFaultNoise,
                Stream::UbFaultOutlier,
                Stream::UbNlosPhase,
                Stream::UbNlosSpike,
                Stream::UbFlaky,
            ),
            Rows::Uu => (
                Stream::UuFaultNoise,
                Stream::UuFaultOutlier,
                Stream::UuNlosPhase,
                Stream::UuNlosSpike,
                Stream::UuFlaky,
            ),
        };
        let d = |s| Draws::new(Domain::MonteCarlo, seed, run, s);
        Self {
            rows,
            noise: d(noise),
            outlier: d(outlier),
            nlos_phase: d(phase),
            nlos_spike: d(spike),
            flaky: d(flaky),
        }
    }

    /// The error fault `f` adds to the row `(epoch, uav, link)` of this
    /// kind (`link` = station id for U-B, peer id for U-U), metres; `None`
    /// when the row is not faulty: not one of `f`'s rows, outside its
    /// windows, or in a good block of a flaky fault. `f.status` is not looked
    /// at (the caller decides to add, ignore or drop). A recorded fault
    /// gives `Some(0.0)`: the row is faulty, its error is already in it.
    /// Precondition: `uav`, `link` < [`super::rng::MAX_ID`].
    pub(crate) fn error(&mut self, f: &Fault, epoch: u32, uav: usize, link: usize) -> Option<f64> {
        let targeted = match self.rows {
            Rows::Ub => f.target.hits_ub(uav, link),
            Rows::Uu => f.target.hits_uu(uav, link),
        };
        if !targeted {
            return None;
        }
        let window = f.window_at(epoch)?;
        match &f.kind {
            FaultKind::Composite(m) => {
                let mut e = m.bias(epoch, window) + m.sigma_m * self.noise.normal(epoch, uav, link);
                if self.outlier.uniform(epoch, uav, link) < m.outlier_prob {
                    e += m.outlier_m;
                }
                Some(e)
            }
            FaultKind::Step { offset_m } => Some(*offset_m),
            FaultKind::Nlos(n) => {
                let phases: Vec<f64> = (0..n.periods_epochs.len())
                    .map(|j| TAU * self.nlos_phase.uniform(j as u32, uav, link))
                    .collect();
                let mut e = n.bias(epoch, &phases);
                if self.nlos_spike.uniform(epoch, uav, link) < n.spike_prob {
                    e += n.spike_m;
                }
                Some(e)
            }
            FaultKind::Flaky(fl) => {
                let burst = fl.burst_epochs.max(1);
                let start = window[0] + (epoch - window[0]) / burst * burst;
                let (a, b) = match self.rows {
                    Rows::Ub => (uav, link),
                    Rows::Uu => (uav.min(link), uav.max(link)),
                };
                (self.flaky.uniform(start, a, b) < fl.prob).then_some(fl.error_m)
            }
            FaultKind::Recorded => Some(0.0),
        }
    }

    /// Adds the errors of `faults` on the row to `range`, one after the
    /// other in the order given; whether any fault makes the row faulty.
    pub(crate) fn apply(
        &mut self,
        faults: &[Fault],
        epoch: u32,
        uav: usize,
        link: usize,
        range: &mut f64,
    ) -> bool {
        let mut faulty = false;
        for f in faults {
            if let Some(e) = self.error(f, epoch, uav, link) {
                *range += e;
                faulty = true;
            }
        }
        faulty
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{FaultStatus, FaultTarget, FlakyFault};

    fn fault(target: FaultTarget, epochs: Vec<[u32; 2]>, kind: FaultKind) -> Fault {
        Fault {
            target,
            epochs,
            kind,
            status: FaultStatus::Injected,
        }
    }

    #[test]
    fn targets_and_windows() {
        let f = fault(
            FaultTarget::Uu { uav: 1, peer: None },
            vec![[10, 20], [30, 40]],
            FaultKind::Step { offset_m: 3.5 },
        );
        let mut d = FaultDraws::new(Rows::Uu, 1, 0);
        assert_eq!(d.error(&f, 10, 1, 0), Some(3.5));
        assert_eq!(d.error(&f, 19, 1, 2), Some(3.5));
        assert_eq!(d.error(&f, 20, 1, 2), None);
        assert_eq!(d.error(&f, 35, 1, 2), Some(3.5));
        assert_eq!(d.error(&f, 15, 0, 1), None, "the peer's copy is not hit");
        // The same target on U-B rows is not hit.
        let mut b = FaultDraws::new(Rows::Ub, 1, 0);
        assert_eq!(b.error(&f, 15, 1, 0), None);
        let g = fault(
            FaultTarget::Ub { uav: 1, station: 0 },
            vec![[10, 20]],
            FaultKind::Recorded,
        );
        assert_eq!(b.error(&g, 15, 1, 0), Some(0.0));
        assert_eq!(b.error(&g, 15, 1, 1), None);
        // Faults on one row add up; none: None.
        let h = fault(
            FaultTarget::Uu {
                uav: 1,
                peer: Some(2),
            },
            vec![[0, 100]],
            FaultKind::Step { offset_m: 1.0 },
        );
        let both = [f.clone(), h];
        let mut r = 100.0;
        assert!(d.apply(&both, 15, 1, 2, &mut r));
        assert_eq!(r, 104.5);
        let mut r = 100.0;
        assert!(d.apply(&both, 15, 1, 0, &mut r));
        assert_eq!(r, 103.5);
        let mut r = 100.0;
        assert!(!d.apply(&both, 50, 1, 0, &mut r));
        assert_eq!(r, 100.0);
    }

    #[test]
    fn nlos_bias_stays_in_its_band() {
        let n = NlosFault {
            bias_min_m: 4.0,
            bias_max_m: 12.0,
            periods_epochs: vec![1000, 450, 200],
            spike_prob: 0.0,
            spike_m: 25.0,
        };
        // All components at their crest: the maximum.
        let crest = [TAU / 4.0; 3];
        assert!((n.bias(0, &crest) - 12.0).abs() < 1e-12);
        let trough = [-TAU / 4.0; 3];
        assert!((n.bias(0, &trough) - 4.0).abs() < 1e-12);
        assert!((n.bias(0, &[0.0; 3]) - 8.0).abs() < 1e-12);
        let phases = [1.0, 2.0, 3.0];
        let b: Vec<f64> = (0..5000).map(|k| n.bias(k, &phases)).collect();
        assert!(b.iter().all(|x| (4.0..=12.0).contains(x)));
        // Slow: at most 2 pi * 4 m * 3 / 1000 / (1 + 0.45 + 0.2) per epoch.
        let slope = b
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(slope < 0.046 && slope > 0.005, "{slope}");
    }

    #[test]
    fn flaky_copies_share_blocks() {
        let fl = FaultKind::Flaky(FlakyFault {
            prob: 0.3,
            error_m: 25.0,
            burst_epochs: 4,
        });
        let ij = fault(
            FaultTarget::Uu {
                uav: 0,
                peer: Some(2),
            },
            vec![[102, 2102]],
            fl.clone(),
        );
        let ji = fault(
            FaultTarget::Uu {
                uav: 2,
                peer: Some(0),
            },
            vec![[102, 2102]],
            fl,
        );
        let mut d = FaultDraws::new(Rows::Uu, 3, 1);
        let mut bad = 0;
        for k in 102..2102 {
            let a = d.error(&ij, k, 0, 2);
            assert_eq!(a, d.error(&ji, k, 2, 0));
            // Constant within a block counted from the window start.
            assert_eq!(a, d.error(&ij, 102 + (k - 102) / 4 * 4, 0, 2));
            assert!(a.is_none() || a == Some(25.0));
            bad += usize::from(a.is_some());
        }
        // 500 blocks, p = 0.3: std of the fraction 0.02.
        let frac = bad as f64 / 2000.0;
        assert!((frac - 0.3).abs() < 0.08, "{frac}");
    }
}
