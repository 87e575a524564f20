//! The fault families of spec §11 (and exp1-faults of spec §9): which UAV,
//! station or link each faults, in which named window, with which kind;
//! [`Scenario::fault_windows`] and [`Scenario::faults`]. The errors the
//! faults add are drawn by [`super::fault`].

use crate::dataset::{
    Fault, FaultKind, FaultStatus, FaultTarget, FlakyFault, NlosFault, PeriodName,
};

use super::scenario::{FaultModel, Scenario};

/// exp1-faults: the UAV (0-based; "UAV3" in the paper) whose observations the faults hit.
pub const FAULT_UAV: usize = 2;
/// exp1-faults: the station (BS1) whose range to [`FAULT_UAV`] the U-B fault hits.
pub const FAULT_STATION: usize = 1;
/// exp1-faults: U-U fault window (`uu-fault`), half-open epochs.
pub const UU_FAULT_WINDOW: [u32; 2] = [1000, 1500];
/// exp1-faults: U-B fault window (`ub-fault`), half-open epochs.
pub const UB_FAULT_WINDOW: [u32; 2] = [2000, 2500];
/// exp1-faults: concurrent (U-U and U-B) fault window (`concurrent`), half-open epochs.
pub const CONCURRENT_WINDOW: [u32; 2] = [3000, 3500];

/// faults-ref: the UAV whose range to the reference station is faulted.
/// UAV3 (uav 2) in [`REF_FAULT_WINDOW`] = exp1-faults' `ub-fault` UAV and
/// window, so that the two scenarios differ only in the station (BS1 there,
/// the reference here): what the fault costs because it enters every single
/// difference.
pub const REF_FAULT_UAV: usize = 2;
/// faults-ref: the reference station (BS0, id 0, the dataset's reference).
pub const REF_FAULT_STATION: usize = 0;
/// faults-ref: the window of the composite fault (`f-ref`), half-open epochs.
pub const REF_FAULT_WINDOW: [u32; 2] = [2000, 2500];

/// faults-multi: the UAV with steps on two stations at once (UAV1, uav 0).
pub const MULTI_STEP_UAV: usize = 0;
/// faults-multi: (station, step in metres) of the two-station fault: BS1
/// +12 m and BS2 +18 m (inside the issue's +10..+20 m; two non-reference
/// stations, so the two single differences they enter do not share the
/// fault; 6 and 9 sigma of the 2 m U-B noise).
pub const MULTI_STEPS: [(usize, f64); 2] = [(1, 12.0), (2, 18.0)];
/// faults-multi: window of the steps (`f-2st`), half-open epochs (50 s).
pub const MULTI_STEP_WINDOW: [u32; 2] = [1000, 1500];
/// faults-multi: the UAV whose own U-U rows carry the paper's composite
/// fault (UAV2, uav 1: another UAV than [`MULTI_STEP_UAV`] and than
/// exp1-faults' UAV3).
pub const MULTI_UU_UAV: usize = 1;
/// faults-multi: window of the U-U fault (`f-uu`), half-open epochs (50 s).
pub const MULTI_UU_WINDOW: [u32; 2] = [2500, 3000];

/// faults-nlos: the UAV with the NLOS episode (UAV2, uav 1).
pub const NLOS_UAV: usize = 1;
/// faults-nlos: the station of the NLOS episode: BS5 (33 km east of BS0),
/// a station no other family faults. On the paper route of spec §9
/// \[revised\] (search pattern inside the hull of BS0-BS3) it is the station
/// farthest from UAV2 in [`NLOS_WINDOW`] (about 47 km) and the lowest
/// (about 5.5 deg elevation), where NLOS and multipath are most plausible.
pub const NLOS_STATION: usize = 5;
/// faults-nlos: window of the NLOS episode (`f-nlos`), half-open epochs
/// (80 s: a long episode).
pub const NLOS_WINDOW: [u32; 2] = [1000, 1800];
/// faults-nlos: the two UAVs of the flaky link (UAV1 <-> UAV3); both copies,
/// uav 0 -> 2 and uav 2 -> 0, are faulted.
pub const FLAKY_LINK: [usize; 2] = [0, 2];
/// faults-nlos: window of the flaky link (`f-link`), half-open epochs (80 s).
pub const FLAKY_WINDOW: [u32; 2] = [2400, 3200];

/// faults-nlos: the NLOS episode's fault: a bias between 4 and 12 m varying
/// over periods of 1000, 450 and 200 epochs (100, 45 and 20 s; peak slope
/// 0.046 m per epoch, so slow against the 10 Hz filter), with a +25 m spike
/// at 3 % of the epochs (about 24 in the 800-epoch window).
pub fn nlos_fault() -> NlosFault {
    NlosFault {
        bias_min_m: 4.0,
        bias_max_m: 12.0,
        periods_epochs: vec![1000, 450, 200],
        spike_prob: 0.03,
        spike_m: 25.0,
    }
}

/// faults-nlos: the flaky link's fault: +25 m in bursts of 5 epochs (0.5 s),
/// each burst bad with probability 0.1 (10 % of the epochs, about 16 bursts
/// in the 800-epoch window); both copies go bad together.
pub const FLAKY: FlakyFault = FlakyFault {
    prob: 0.1,
    error_m: 25.0,
    burst_epochs: 5,
};

/// The named fault windows of exp1-faults (spec §9).
static EXP1_FAULT_WINDOWS: [(PeriodName, [u32; 2]); 3] = [
    (PeriodName::UuFault, UU_FAULT_WINDOW),
    (PeriodName::UbFault, UB_FAULT_WINDOW),
    (PeriodName::Concurrent, CONCURRENT_WINDOW),
];
static REF_FAULT_WINDOWS: [(PeriodName, [u32; 2]); 1] = [(PeriodName::FRef, REF_FAULT_WINDOW)];
static MULTI_FAULT_WINDOWS: [(PeriodName, [u32; 2]); 2] = [
    (PeriodName::F2st, MULTI_STEP_WINDOW),
    (PeriodName::FUu, MULTI_UU_WINDOW),
];
static NLOS_FAULT_WINDOWS: [(PeriodName, [u32; 2]); 2] = [
    (PeriodName::FNlos, NLOS_WINDOW),
    (PeriodName::FLink, FLAKY_WINDOW),
];

impl Scenario {
    /// The named fault windows, half-open epochs, in time order: each is a
    /// period of the dataset (for every UAV) named for its fault; `normal`
    /// is their complement. Empty for a scenario without faults.
    pub fn fault_windows(self) -> &'static [(PeriodName, [u32; 2])] {
        match self {
            Scenario::Exp1Faults => &EXP1_FAULT_WINDOWS,
            Scenario::FaultsRef => &REF_FAULT_WINDOWS,
            Scenario::FaultsMulti => &MULTI_FAULT_WINDOWS,
            Scenario::FaultsNlos => &NLOS_FAULT_WINDOWS,
            _ => &[],
        }
    }

    /// The names of the fault periods ([`Scenario::fault_windows`]), e.g.
    /// `f-2st`, `f-uu` for faults-multi; each is one of
    /// [`PeriodName::FAULT_WINDOWS`].
    pub fn fault_periods(self) -> Vec<PeriodName> {
        self.fault_windows()
            .iter()
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// The injected faults, status `injected` (none for Exp. 1-4); `model`
    /// is the composite fault of exp1-faults, faults-ref and faults-multi's
    /// U-U fault. In declaration order (faults on one row add in this order):
    ///
    /// * exp1-faults: UAV3's own U-U rows (every peer) in [1000, 1500) and
    ///   [3000, 3500); UAV3-BS1 in [2000, 2500) and [3000, 3500); composite.
    /// * faults-ref: UAV3-BS0 (the reference) in [2000, 2500); composite.
    /// * faults-multi: UAV1-BS1 +12 m and UAV1-BS2 +18 m, steps, in
    ///   [1000, 1500); UAV2's own U-U rows (every peer) in [2500, 3000),
    ///   composite.
    /// * faults-nlos: UAV2-BS5 in [1000, 1800), [`nlos_fault`]; both copies
    ///   of the UAV1-UAV3 link (uav 0 -> 2, uav 2 -> 0) in [2400, 3200),
    ///   [`FLAKY`].
    pub fn faults(self, model: FaultModel) -> Vec<Fault> {
        let f = |target, epochs: &[[u32; 2]], kind| Fault {
            target,
            epochs: epochs.to_vec(),
            kind,
            status: FaultStatus::Injected,
        };
        let composite = FaultKind::Composite(model);
        match self {
            Scenario::Exp1Faults => vec![
                f(
                    FaultTarget::Uu {
                        uav: FAULT_UAV,
                        peer: None,
                    },
                    &[UU_FAULT_WINDOW, CONCURRENT_WINDOW],
                    composite.clone(),
                ),
                f(
                    FaultTarget::Ub {
                        uav: FAULT_UAV,
                        station: FAULT_STATION,
                    },
                    &[UB_FAULT_WINDOW, CONCURRENT_WINDOW],
                    composite,
                ),
            ],
            Scenario::FaultsRef => vec![f(
                FaultTarget::Ub {
                    uav: REF_FAULT_UAV,
                    station: REF_FAULT_STATION,
                },
                &[REF_FAULT_WINDOW],
                composite,
            )],
            Scenario::FaultsMulti => {
                let mut v: Vec<Fault> = MULTI_STEPS
                    .iter()
                    .map(|&(station, offset_m)| {
                        f(
                            FaultTarget::Ub {
                                uav: MULTI_STEP_UAV,
                                station,
                            },
                            &[MULTI_STEP_WINDOW],
                            FaultKind::Step { offset_m },
                        )
                    })
                    .collect();
                v.push(f(
                    FaultTarget::Uu {
                        uav: MULTI_UU_UAV,
                        peer: None,
                    },
                    &[MULTI_UU_WINDOW],
                    composite,
                ));
                v
            }
            Scenario::FaultsNlos => {
                let [a, b] = FLAKY_LINK;
                vec![
                    f(
                        FaultTarget::Ub {
                            uav: NLOS_UAV,
                            station: NLOS_STATION,
                        },
                        &[NLOS_WINDOW],
                        FaultKind::Nlos(nlos_fault()),
                    ),
                    f(
                        FaultTarget::Uu {
                            uav: a,
                            peer: Some(b),
                        },
                        &[FLAKY_WINDOW],
                        FaultKind::Flaky(FLAKY),
                    ),
                    f(
                        FaultTarget::Uu {
                            uav: b,
                            peer: Some(a),
                        },
                        &[FLAKY_WINDOW],
                        FaultKind::Flaky(FLAKY),
                    ),
                ]
            }
            Scenario::Exp1
            | Scenario::Exp2
            | Scenario::Exp3
            | Scenario::Exp4
            | Scenario::Lowalt => Vec::new(),
        }
    }
}
