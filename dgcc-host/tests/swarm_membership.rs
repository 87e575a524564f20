//! Membership in the framed swarm (`dgcc swarm --event ...`): a UAV that
//! joins mid-flight from a coarse start, one that leaves, and a node that
//! restarts with and without its persisted replay state. The global-state
//! mode throughout (docs/algorithm.md, "Membership").

use dgcc_core::Algorithm;
use dgcc_host::dataset::Dataset;
use dgcc_host::sim::{Scenario, simulate};
use dgcc_host::swarm::{
    MemberEvent, SwarmConfig, SwarmError, SwarmOutput, run_in_memory, run_swarm,
};

const MASTER: [u8; 32] = [0x5C; 32];
const EPOCHS: u32 = 2000;
/// The event's epoch (100 s in, at 10 Hz).
const AT: u32 = 1000;

fn exp1() -> Dataset {
    simulate(Scenario::Exp1, 3, 0, EPOCHS).unwrap()
}

fn config(algorithm: Algorithm, events: Vec<MemberEvent>) -> SwarmConfig {
    SwarmConfig {
        algorithm,
        key: Some(MASTER),
        events,
        ..SwarmConfig::default()
    }
}

/// Mean 3D error of `uavs` over epochs `[from, to)`, m.
fn mean_error(out: &SwarmOutput, ds: &Dataset, uavs: &[usize], from: u32, to: u32) -> f64 {
    let truth = ds.truth.as_ref().unwrap();
    let mut sum = 0.0;
    let mut n = 0usize;
    for e in &out.estimates {
        if !(uavs.contains(&e.uav) && (from..to).contains(&e.epoch)) {
            continue;
        }
        let t = truth
            .iter()
            .find(|r| r.epoch == e.epoch && r.uav == e.uav)
            .unwrap();
        let d2: f64 = (0..3)
            .map(|a| (e.state.pos[a] - t.state.pos[a]).powi(2))
            .sum();
        sum += d2.sqrt();
        n += 1;
    }
    assert!(n > 0, "no estimates of {uavs:?} in [{from}, {to})");
    sum / n as f64
}

/// Largest 3D error of `uav` at epochs `>= from`, m.
fn max_error(out: &SwarmOutput, ds: &Dataset, uav: usize, from: u32) -> f64 {
    let truth = ds.truth.as_ref().unwrap();
    out.estimates
        .iter()
        .filter(|e| e.uav == uav && e.epoch >= from)
        .map(|e| {
            let t = truth
                .iter()
                .find(|r| r.epoch == e.epoch && r.uav == e.uav)
                .unwrap();
            (0..3)
                .map(|a| (e.state.pos[a] - t.state.pos[a]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_framed_swarm_with_events_equals_the_in_memory_one() {
    let ds = exp1();
    let events = vec![
        MemberEvent::Join { uav: 2, epoch: 400 },
        MemberEvent::Restart {
            uav: 1,
            epoch: 800,
            persisted: true,
        },
        MemberEvent::Leave {
            uav: 0,
            epoch: 1500,
        },
    ];
    let cfg = config(Algorithm::DEkf, events);
    let framed = run_swarm::<f64>(&ds, &cfg).unwrap();
    let memory = run_in_memory::<f64>(&ds, &cfg).unwrap();
    assert_eq!(framed.estimates.len(), memory.estimates.len());
    // UAV 2 absent for 400 epochs (the dataset starts at epoch 0), UAV 0 for 500.
    assert_eq!(framed.estimates.len(), 3 * EPOCHS as usize - 400 - 500);
    for (a, b) in framed.estimates.iter().zip(&memory.estimates) {
        assert_eq!((a.epoch, a.uav), (b.epoch, b.uav));
        for k in 0..3 {
            assert_eq!(a.state.pos[k].to_bits(), b.state.pos[k].to_bits());
        }
    }
    assert!(!framed.estimates.iter().any(|e| e.uav == 2 && e.epoch < 400));
    assert!(
        !framed
            .estimates
            .iter()
            .any(|e| e.uav == 0 && e.epoch >= 1500)
    );
    assert_eq!(framed.nodes[2].epochs, EPOCHS - 400);
    assert_eq!(framed.nodes[0].epochs, 1500);
}

#[test]
fn a_joining_uav_reaches_twice_the_steady_error_in_60_s() {
    let ds = exp1();
    let window = (AT + 600, AT + 700);
    for algorithm in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
        let steady = run_swarm::<f64>(&ds, &config(algorithm, vec![])).unwrap();
        let steady_err = mean_error(&steady, &ds, &[0, 1, 2], window.0, window.1);
        let joined = run_swarm::<f64>(
            &ds,
            &config(algorithm, vec![MemberEvent::Join { uav: 2, epoch: AT }]),
        )
        .unwrap();
        let start_err = mean_error(&joined, &ds, &[2], AT, AT + 1);
        let err = mean_error(&joined, &ds, &[2], window.0, window.1);
        let others_peak = max_error(&joined, &ds, 0, AT).max(max_error(&joined, &ds, 1, AT));
        println!(
            "{}: joiner's error {start_err:.1} m after the join epoch, {err:.3} m 60-70 s later; swarm's steady {steady_err:.3} m; the others' worst error from the join on {others_peak:.1} m",
            algorithm.name()
        );
        // The coarse start is about 100 m off per axis (170 m in 3D); the
        // join epoch's own update already takes most of it out.
        assert!(start_err > 5.0, "{start_err}");
        assert!(err <= 2.0 * steady_err, "{err} vs {steady_err}");
    }
}

#[test]
fn a_uav_that_leaves_costs_the_others_under_10_percent_and_nobody_diverges() {
    let ds = exp1();
    let without = ds.first_uavs(2);
    for algorithm in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
        let left = run_swarm::<f64>(
            &ds,
            &config(algorithm, vec![MemberEvent::Leave { uav: 2, epoch: AT }]),
        )
        .unwrap();
        let alone = run_swarm::<f64>(&without, &config(algorithm, vec![])).unwrap();
        let from = AT + 100;
        let a = mean_error(&left, &ds, &[0, 1], from, EPOCHS);
        let b = mean_error(&alone, &without, &[0, 1], from, EPOCHS);
        let worst = max_error(&left, &ds, 0, AT).max(max_error(&left, &ds, 1, AT));
        println!(
            "{}: the others' error after the leave {a:.3} m, without the leaver from the start {b:.3} m, worst {worst:.1} m",
            algorithm.name()
        );
        assert!(a <= 1.1 * b, "{a} vs {b}");
        assert!(worst < 30.0, "{worst}");
        assert!(!left.estimates.iter().any(|e| e.uav == 2 && e.epoch >= AT));
    }
}

#[test]
fn a_restart_with_persisted_counters_is_accepted_and_without_them_refused_as_replays() {
    let ds = exp1();
    let restart = |persisted| {
        let ev = MemberEvent::Restart {
            uav: 1,
            epoch: AT,
            persisted,
        };
        run_swarm::<f64>(&ds, &config(Algorithm::DEkf, vec![ev])).unwrap()
    };
    let kept = restart(true);
    let lost = restart(false);
    let steady = run_swarm::<f64>(&ds, &config(Algorithm::DEkf, vec![])).unwrap();
    for out in [&kept, &lost] {
        // The restarted node runs every epoch; it refuses nothing itself
        // (persisted floors are at or below what its peers send next).
        assert_eq!(out.nodes[1].epochs, EPOCHS);
        assert_eq!(out.nodes[1].wire.replayed, 0);
    }
    for peer in [0, 2] {
        assert_eq!(kept.nodes[peer].wire.replayed, 0, "{:?}", kept.nodes[peer]);
        // Without the persisted counter the node counts again from 1: its
        // peers have seen counters up to AT, so every frame it sends until
        // the end of the run is a replay to them.
        assert_eq!(
            lost.nodes[peer].wire.replayed,
            EPOCHS - AT,
            "{:?}",
            lost.nodes[peer]
        );
    }
    let window = (AT + 600, AT + 700);
    let steady_err = mean_error(&steady, &ds, &[0, 1, 2], window.0, window.1);
    let err = mean_error(&kept, &ds, &[1], window.0, window.1);
    assert!(err <= 2.0 * steady_err, "{err} vs {steady_err}");
}

#[test]
fn bad_events_are_refused() {
    let ds = exp1();
    let run = |events| run_swarm::<f64>(&ds, &config(Algorithm::DEkf, events));
    for events in [
        vec![MemberEvent::Join { uav: 3, epoch: 10 }],
        vec![MemberEvent::Leave { uav: 0, epoch: 0 }],
        vec![MemberEvent::Join {
            uav: 1,
            epoch: EPOCHS + 5,
        }],
        vec![
            MemberEvent::Join { uav: 1, epoch: 900 },
            MemberEvent::Leave { uav: 1, epoch: 800 },
        ],
    ] {
        assert!(
            matches!(run(events.clone()), Err(SwarmError::Config(_))),
            "{events:?}"
        );
    }
    let mut no_truth = ds.clone();
    no_truth.truth = None;
    let cfg = config(
        Algorithm::DEkf,
        vec![MemberEvent::Join { uav: 1, epoch: 10 }],
    );
    assert!(matches!(
        run_swarm::<f64>(&no_truth, &cfg),
        Err(SwarmError::Config(_))
    ));
}
