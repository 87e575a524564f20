//! The local-state mode as a swarm over the wire (`dgcc swarm --mode
//! local`, docs/algorithm.md §13): the framed swarm against the in-memory
//! one and against `dgcc run --mode local`, swarms beyond the global
//! mode's eight UAVs, membership (a UAV that joins from a coarse start,
//! one that leaves, a restart), and the nearest-first decode (a node
//! decodes only the frames of the neighbours it uses, with the estimates
//! of a node that decodes every frame).

use dgcc_core::Algorithm;
use dgcc_core::wire::WireScalar;
use dgcc_host::dataset::Dataset;
use dgcc_host::dispatch::LOCAL_NEIGHBOURS;
use dgcc_host::engine::{self, Mode, Prepared, Start};
use dgcc_host::sim::{Pattern, Scenario, SimConfig, UuLinks, simulate, simulate_swarm};
use dgcc_host::swarm::{
    KeyMode, LinkModel, MemberEvent, SwarmConfig, SwarmOutput, run_in_memory, run_swarm,
};

const MASTER: [u8; 32] = [0x5C; 32];

fn local(algorithm: Algorithm, events: Vec<MemberEvent>) -> SwarmConfig {
    SwarmConfig {
        algorithm,
        mode: Mode::Local,
        events,
        ..SwarmConfig::default()
    }
}

fn search(uavs: usize, epochs: u32) -> Dataset {
    let cfg = SimConfig {
        uu_links: Some(UuLinks {
            range_m: UuLinks::DEFAULT_RANGE_M,
            nearest: UuLinks::DEFAULT_NEAREST,
        }),
        ..SimConfig::default()
    };
    simulate_swarm(&cfg, Scenario::Exp1, Pattern::Search, uavs, 1, 0, epochs).unwrap()
}

fn assert_bit_identical(a: &SwarmOutput, b: &SwarmOutput) {
    assert_eq!(a.estimates.len(), b.estimates.len());
    for (x, y) in a.estimates.iter().zip(&b.estimates) {
        assert_eq!((x.epoch, x.uav), (y.epoch, y.uav));
        for k in 0..3 {
            assert_eq!(x.state.pos[k].to_bits(), y.state.pos[k].to_bits());
            assert_eq!(x.state.vel[k].to_bits(), y.state.vel[k].to_bits());
        }
        assert_eq!(x.pos_std_m.to_bits(), y.pos_std_m.to_bits());
    }
}

/// Mean 3D error of `uavs` over epochs `[from, to)`, m.
fn mean_error(out: &SwarmOutput, ds: &Dataset, uavs: &[usize], from: u32, to: u32) -> f64 {
    let truth: std::collections::HashMap<(u32, usize), [f64; 3]> = ds
        .truth
        .as_ref()
        .unwrap()
        .iter()
        .map(|r| ((r.epoch, r.uav), r.state.pos))
        .collect();
    let (mut sum, mut n) = (0.0, 0usize);
    for e in out
        .estimates
        .iter()
        .filter(|e| uavs.contains(&e.uav) && (from..to).contains(&e.epoch))
    {
        let t = truth[&(e.epoch, e.uav)];
        sum += (0..3)
            .map(|a| (e.state.pos[a] - t[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        n += 1;
    }
    assert!(n > 0);
    sum / n as f64
}

#[test]
fn the_local_swarm_in_memory_equals_dgcc_run_mode_local() {
    let ds = simulate(Scenario::Exp1, 11, 0, 200).unwrap();
    let prep = Prepared::new(&ds, None).unwrap();
    let start = Start::from_dataset(&ds, &prep).unwrap();
    let params = dgcc_core::Params::<f64> {
        rate_hz: ds.meta.rate_hz,
        ..Default::default()
    };
    for algorithm in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
        let mut want = Vec::new();
        engine::run_mode(&prep, algorithm, Mode::Local, &params, &start, &mut |o| {
            want.push((prep.epochs[o.index].epoch, o.uav, o.estimate));
        })
        .unwrap();
        let got = run_in_memory::<f64>(&ds, &local(algorithm, vec![])).unwrap();
        assert_eq!(got.estimates.len(), want.len());
        for (r, (epoch, uav, e)) in got.estimates.iter().zip(&want) {
            assert_eq!((r.epoch, r.uav), (*epoch, *uav));
            assert_eq!(r.state, e.state);
            assert_eq!(r.pos_std_m.to_bits(), e.pos_std_m.to_bits());
        }
        // ... and over a perfect link, signed, the framed swarm is the same.
        let signed = SwarmConfig {
            key: Some(MASTER),
            ..local(algorithm, vec![])
        };
        assert_bit_identical(&run_swarm::<f64>(&ds, &signed).unwrap(), &got);
    }
}

#[test]
fn swarms_beyond_eight_run_over_the_wire_in_local_mode_only() {
    let ds = search(16, 120);
    let global = run_swarm::<f32>(&ds, &SwarmConfig::default());
    assert!(global.is_err());
    let cfg = local(Algorithm::DgccAkf, vec![]);
    let framed = run_swarm::<f32>(&ds, &cfg).unwrap();
    let memory = run_in_memory::<f32>(&ds, &cfg).unwrap();
    assert_bit_identical(&framed, &memory);
    assert_eq!(framed.estimates.len(), 16 * 120);
    for n in &framed.nodes {
        // Every frame of the 15 others arrives (perfect link): the nearest
        // 8 are decoded and accepted, the other 7 skipped.
        assert_eq!((n.accepted, n.skipped), (8 * 120, 7 * 120), "{n:?}");
        assert_eq!(n.wire.total(), 0);
    }
    let err = mean_error(&framed, &ds, &(0..16).collect::<Vec<_>>(), 60, 120);
    assert!(err < 20.0, "{err}");
    // An algorithm without a local form is refused.
    assert!(run_swarm::<f32>(&ds, &local(Algorithm::Vbakf, vec![])).is_err());
}

#[test]
fn in_local_mode_a_joiner_converges_and_disturbs_nobody_and_a_leaver_costs_nothing() {
    const AT: u32 = 1000;
    const END: u32 = 2000;
    let ds = simulate(Scenario::Exp1, 3, 0, END).unwrap();
    for algorithm in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
        let steady = run_swarm::<f64>(&ds, &local(algorithm, vec![])).unwrap();
        let window = (AT + 600, AT + 700);
        let steady_err = mean_error(&steady, &ds, &[0, 1, 2], window.0, window.1);
        let joined = run_swarm::<f64>(
            &ds,
            &local(algorithm, vec![MemberEvent::Join { uav: 2, epoch: AT }]),
        )
        .unwrap();
        let err = mean_error(&joined, &ds, &[2], window.0, window.1);
        let others_then = mean_error(&joined, &ds, &[0, 1], AT, AT + 100);
        let others_steady = mean_error(&steady, &ds, &[0, 1], AT, AT + 100);
        println!(
            "{}: joiner {err:.3} m 60-70 s after its join (steady {steady_err:.3}); the others in the 10 s after it {others_then:.3} m (without a join {others_steady:.3})",
            algorithm.name()
        );
        assert!(err <= 2.0 * steady_err, "{err} vs {steady_err}");
        assert!(
            others_then <= 1.1 * others_steady,
            "{others_then} vs {others_steady}"
        );

        let left = run_swarm::<f64>(
            &ds,
            &local(algorithm, vec![MemberEvent::Leave { uav: 2, epoch: AT }]),
        )
        .unwrap();
        let a = mean_error(&left, &ds, &[0, 1], AT + 100, END);
        let b = mean_error(&steady, &ds, &[0, 1], AT + 100, END);
        println!(
            "{}: the others after a leave {a:.3} m (with it {b:.3})",
            algorithm.name()
        );
        assert!(a <= 1.1 * b, "{a} vs {b}");

        let restarted = run_swarm::<f64>(
            &ds,
            &SwarmConfig {
                key: Some(MASTER),
                ..local(
                    algorithm,
                    vec![MemberEvent::Restart {
                        uav: 1,
                        epoch: AT,
                        persisted: true,
                    }],
                )
            },
        )
        .unwrap();
        for peer in [0, 2] {
            assert_eq!(restarted.nodes[peer].wire.replayed, 0);
        }
        let r = mean_error(&restarted, &ds, &[1], window.0, window.1);
        assert!(r <= 2.0 * steady_err, "{r} vs {steady_err}");
    }
}

/// The swarm of `cfg` run twice, decoding only the nearest neighbours'
/// frames (the default) and decoding every frame: the same estimates bit
/// for bit and the same fusions; every delivered frame accepted, refused
/// or (only in the first) skipped.
fn nearest_against_all<T: WireScalar + Send>(
    ds: &Dataset,
    cfg: &SwarmConfig,
) -> (SwarmOutput, SwarmOutput) {
    let nearest = run_swarm::<T>(ds, cfg).unwrap();
    let all = run_swarm::<T>(
        ds,
        &SwarmConfig {
            decode_all: true,
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_bit_identical(&nearest, &all);
    for (a, b) in nearest.nodes.iter().zip(&all.nodes) {
        assert_eq!(
            (a.epochs, a.not_fused, a.fusion, a.update_skipped, a.link),
            (b.epochs, b.not_fused, b.fusion, b.update_skipped, b.link),
            "{cfg:?}"
        );
        assert_eq!(
            a.link.delivered,
            a.accepted + a.wire.total() + a.skipped,
            "{a:?}"
        );
        assert_eq!(b.link.delivered, b.accepted + b.wire.total(), "{b:?}");
        assert_eq!(b.skipped, 0);
        assert!(a.max_decoded <= b.max_decoded);
    }
    (nearest, all)
}

#[test]
fn local_nodes_decode_only_the_frames_of_the_neighbours_they_use() {
    // 16 UAVs of the search pattern, whose neighbours change as the lines
    // cross; perfect link, f32 and f64, unsigned and signed.
    fn check<T: WireScalar + Send>(ds: &Dataset) {
        for key in [None, Some(MASTER)] {
            let cfg = SwarmConfig {
                key,
                ..local(Algorithm::DgccAkf, vec![])
            };
            let (nearest, all) = nearest_against_all::<T>(ds, &cfg);
            for (a, b) in nearest.nodes.iter().zip(&all.nodes) {
                // At most K = 8 frames decoded per node and epoch (the 8
                // nearest of the 15 that arrive), all accepted; the
                // decode of every frame accepts all 15.
                assert!(a.max_decoded as usize <= LOCAL_NEIGHBOURS, "{a:?}");
                assert_eq!(
                    (a.accepted, a.skipped, a.wire.total()),
                    (8 * 150, 7 * 150, 0)
                );
                assert_eq!((b.accepted, b.max_decoded), (15 * 150, 15));
            }
        }
    }
    let ds = search(16, 150);
    check::<f32>(&ds);
    check::<f64>(&ds);
}

#[test]
fn over_a_lossy_link_the_nearest_first_decode_changes_no_estimate() {
    // Loss, late frames (up to 2 epochs), duplicates and flipped bits;
    // unsigned, one swarm key and per-sender keys; a restart with its
    // persisted counters.
    let ds = search(16, 150);
    let link = LinkModel {
        seed: 5,
        loss: 0.1,
        latency: 0.1,
        max_latency_epochs: 2,
        duplicate: 0.1,
        corrupt: 0.05,
        corrupt_bits: 2,
    };
    let restart = MemberEvent::Restart {
        uav: 3,
        epoch: 70,
        persisted: true,
    };
    for (key, keys) in [
        (None, KeyMode::Swarm),
        (Some(MASTER), KeyMode::Swarm),
        (Some(MASTER), KeyMode::PerSender),
    ] {
        let cfg = SwarmConfig {
            link,
            key,
            keys,
            ..local(Algorithm::DgccRobust, vec![restart])
        };
        let (nearest, all) = nearest_against_all::<f32>(&ds, &cfg);
        let skipped: u32 = nearest.nodes.iter().map(|n| n.skipped).sum();
        let decoded =
            |o: &SwarmOutput| -> u32 { o.nodes.iter().map(|n| n.accepted + n.wire.total()).sum() };
        // A good part of the frames is never decoded, and the refusals
        // the nearest-first decode still sees are a subset.
        assert!(skipped > decoded(&nearest) / 2, "{skipped}");
        assert!(decoded(&nearest) < decoded(&all));
    }
}
