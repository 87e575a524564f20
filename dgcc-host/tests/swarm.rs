//! The framed swarm (`dgcc_host::swarm`): filters that talk only through
//! wire frames over a lossy link.

use dgcc_core::Algorithm;
use dgcc_host::dataset::Dataset;
use dgcc_host::sim::{Scenario, simulate};
use dgcc_host::swarm::{
    EstimateRow, LinkModel, NodeStats, SwarmConfig, SwarmError, SwarmOutput, rms3d_per_uav,
    run_in_memory, run_swarm,
};

fn exp1(epochs: u32) -> Dataset {
    simulate(Scenario::Exp1, 11, 0, epochs).unwrap()
}

/// Every field of every row, bit for bit.
fn bits(r: &EstimateRow) -> Vec<u64> {
    let mut v = vec![
        u64::from(r.epoch),
        r.t_s.to_bits(),
        r.uav as u64,
        r.pos_std_m.to_bits(),
    ];
    v.extend(
        r.state
            .pos
            .iter()
            .chain(&r.state.vel)
            .chain(&r.pos_cov_m2)
            .map(|x| x.to_bits()),
    );
    for o in [r.sigma_ub_m, r.sigma_uu_m, r.lambda_ub, r.lambda_uu] {
        v.push(o.map_or(u64::MAX, f64::to_bits));
    }
    v
}

fn assert_bit_identical(a: &SwarmOutput, b: &SwarmOutput) {
    assert_eq!(a.estimates.len(), b.estimates.len());
    for (x, y) in a.estimates.iter().zip(&b.estimates) {
        assert_eq!(bits(x), bits(y), "{x:?} vs {y:?}");
    }
}

/// accepted = fused + refused by fusion; delivered = accepted + refused on the wire.
fn assert_accounting(n: &NodeStats, uavs: usize) {
    let neighbour_epochs = (uavs as u32 - 1) * n.epochs;
    assert_eq!(n.link.delivered, n.accepted + n.wire.total(), "{n:?}");
    assert_eq!(
        n.accepted,
        neighbour_epochs - n.not_fused + n.fusion.total(),
        "{n:?}"
    );
    assert_eq!(n.fusion_fallback, 0, "{n:?}");
    assert_eq!(
        n.link.offered,
        n.link.lost + (n.link.delivered + n.link.in_flight_at_end - n.link.duplicated),
        "{n:?}"
    );
}

fn max_rms(out: &SwarmOutput, ds: &Dataset, from: u32) -> Vec<f64> {
    rms3d_per_uav(
        &out.estimates,
        ds.truth.as_ref().unwrap(),
        ds.meta.uavs,
        from,
    )
    .into_iter()
    .map(|r| r.unwrap())
    .collect()
}

#[test]
fn perfect_link_is_bit_identical_to_in_memory_fusion() {
    let ds = exp1(400);
    let cfg = SwarmConfig::default();
    let mem = run_in_memory::<f64>(&ds, &cfg).unwrap();
    let framed = run_swarm::<f64>(&ds, &cfg).unwrap();
    assert_eq!(framed.estimates.len(), 400 * 3);
    assert_bit_identical(&mem, &framed);
    // Signed frames change nothing in the numbers either.
    let signed = run_swarm::<f64>(
        &ds,
        &SwarmConfig {
            key: Some([7; 32]),
            ..SwarmConfig::default()
        },
    )
    .unwrap();
    assert_bit_identical(&mem, &signed);
    for out in [&framed, &signed] {
        for n in &out.nodes {
            assert_eq!(
                (n.epochs, n.sent, n.accepted, n.not_fused),
                (400, 400, 800, 0)
            );
            assert_eq!(n.wire.total() + n.fusion.total(), 0);
            assert_accounting(n, 3);
        }
        assert!(out.timing.iter().all(|t| t.samples.len() == 400));
    }
    // Another algorithm, and f32 (frames of f32 round-trip exactly too).
    let dekf = SwarmConfig {
        algorithm: Algorithm::DEkf,
        ..SwarmConfig::default()
    };
    assert_bit_identical(
        &run_in_memory::<f64>(&ds, &dekf).unwrap(),
        &run_swarm::<f64>(&ds, &dekf).unwrap(),
    );
    let f32_mem = run_in_memory::<f32>(&ds, &cfg).unwrap();
    let f32_framed = run_swarm::<f32>(&ds, &cfg).unwrap();
    assert_bit_identical(&f32_mem, &f32_framed);
    let rms = max_rms(&f32_framed, &ds, 100);
    assert!(rms.iter().all(|r| *r < 10.0), "{rms:?}");
}

#[test]
fn any_swarm_size_runs_over_the_wire() {
    let ds = exp1(200);
    for uavs in [1, 2] {
        let d = ds.first_uavs(uavs);
        let cfg = SwarmConfig::default();
        let framed = run_swarm::<f64>(&d, &cfg).unwrap();
        assert_eq!(framed.estimates.len(), 200 * uavs);
        assert_bit_identical(&run_in_memory::<f64>(&d, &cfg).unwrap(), &framed);
    }
}

#[test]
fn loss_degrades_accuracy_gracefully() {
    let ds = exp1(1500);
    let from = 300; // post-convergence (spec §9)
    let mut table = Vec::new();
    for loss in [0.0, 0.1, 0.3, 0.5] {
        let cfg = SwarmConfig {
            link: LinkModel::lossy(42, loss),
            ..SwarmConfig::default()
        };
        let out = run_swarm::<f64>(&ds, &cfg).unwrap();
        let rms = max_rms(&out, &ds, from);
        assert!(
            out.estimates
                .iter()
                .all(|e| e.state.pos.iter().all(|v| v.is_finite()))
        );
        let offered: u32 = out.nodes.iter().map(|n| n.link.offered).sum();
        let lost: u32 = out.nodes.iter().map(|n| n.link.lost).sum();
        let not_fused: u32 = out.nodes.iter().map(|n| n.not_fused).sum();
        for n in &out.nodes {
            assert_accounting(n, 3);
            // Only losses: what was not fused is exactly what was lost.
            assert_eq!(n.not_fused, n.link.lost);
            assert_eq!(n.wire.total() + n.fusion.total(), 0);
        }
        let frac = f64::from(lost) / f64::from(offered);
        assert!((frac - loss).abs() < 0.02, "{frac} vs {loss}");
        // Largest error after convergence: bounded, no divergence.
        let worst = out
            .estimates
            .iter()
            .filter(|e| e.epoch >= from)
            .map(|e| {
                let t = &ds.truth.as_ref().unwrap()[e.epoch as usize * 3 + e.uav];
                assert_eq!((t.epoch, t.uav), (e.epoch, e.uav));
                (0..3)
                    .map(|a| (e.state.pos[a] - t.state.pos[a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0f64, f64::max);
        table.push((loss, rms, lost, not_fused, worst));
    }
    println!(
        "loss | 3D RMS per UAV (epochs >= {from}), m | mean | link lost | not fused | worst 3D error, m"
    );
    for (loss, rms, lost, nf, worst) in &table {
        let mean = rms.iter().sum::<f64>() / rms.len() as f64;
        println!(
            "{:>3.0} % | {:.3} {:.3} {:.3} | {mean:.3} | {lost:>6} | {nf:>6} | {worst:.2}",
            loss * 100.0,
            rms[0],
            rms[1],
            rms[2]
        );
    }
    let mean = |i: usize| table[i].1.iter().sum::<f64>() / 3.0;
    let base = mean(0);
    for i in 1..table.len() {
        // Monotone-ish: never clearly better than with less loss ...
        assert!(mean(i) > mean(i - 1) * 0.97, "{table:?}");
        // ... and graceful: bounded well within a few times the lossless error.
        assert!(mean(i) < 3.0 * base, "{table:?}");
        assert!(table[i].4 < 30.0, "{table:?}");
    }
    assert!(mean(3) > base, "{table:?}");
}

#[test]
fn corruption_duplication_and_latency_are_counted() {
    let ds = exp1(600);
    let cfg = SwarmConfig {
        link: LinkModel {
            seed: 3,
            loss: 0.05,
            latency: 0.15,
            max_latency_epochs: 3,
            duplicate: 0.15,
            corrupt: 0.1,
            corrupt_bits: 1,
        },
        ..SwarmConfig::default()
    };
    let out = run_swarm::<f64>(&ds, &cfg).unwrap();
    for n in &out.nodes {
        assert_accounting(n, 3);
        let (l, w, f) = (&n.link, &n.wire, &n.fusion);
        assert!(
            l.lost > 0 && l.delayed > 0 && l.duplicated > 0 && l.corrupted > 0,
            "{n:?}"
        );
        // Every corrupted copy is refused on the wire (CRC-32 or framing).
        let integrity = w.bad_framing + w.bad_crc + w.wrong_format + w.wrong_dimension;
        assert_eq!(integrity, l.corrupted, "{n:?}");
        // Intact second copies are duplicates; late frames are stale, on the
        // wire (a newer message came first) or at fusion (they came first).
        assert!(w.duplicate > 0 && w.duplicate <= l.duplicated, "{n:?}");
        assert!(f.stale > 0, "{n:?}");
        assert!(w.stale + f.stale <= l.delayed + l.duplicated, "{n:?}");
        assert_eq!(w.bad_tag + w.replayed + w.unknown_sender, 0);
        assert!(n.not_fused >= l.lost);
    }
    print!("{}", dgcc_host::swarm::drops_table(&out.nodes));
    let rms = max_rms(&out, &ds, 300);
    assert!(rms.iter().all(|r| *r < 10.0), "{rms:?}");
    // Deterministic: the same seed gives the same drops and estimates.
    let again = run_swarm::<f64>(&ds, &cfg).unwrap();
    assert_eq!(again.nodes, out.nodes);
    assert_bit_identical(&again, &out);
}

#[test]
fn a_node_with_a_wrong_key_is_refused_and_runs_alone() {
    let ds = exp1(500);
    let cfg = SwarmConfig {
        key: Some([0x3C; 32]),
        wrong_key: vec![1],
        ..SwarmConfig::default()
    };
    let out = run_swarm::<f64>(&ds, &cfg).unwrap();
    let e = 500;
    let odd = &out.nodes[1];
    assert_eq!(odd.wire.bad_tag, 2 * e, "{odd:?}");
    assert_eq!((odd.accepted, odd.not_fused), (0, 2 * e));
    for u in [0, 2] {
        let n = &out.nodes[u];
        assert_eq!(n.wire.bad_tag, e, "{n:?}");
        assert_eq!((n.accepted, n.not_fused), (e, e), "{n:?}");
    }
    for n in &out.nodes {
        assert_accounting(n, 3);
        assert_eq!(n.sent, e);
    }
    // UAV 1 still runs on its own ranges and stays bounded.
    let rms = max_rms(&out, &ds, 300);
    assert!(rms.iter().all(|r| r.is_finite() && *r < 20.0), "{rms:?}");
    assert_eq!(
        out.estimates.iter().filter(|r| r.uav == 1).count(),
        e as usize
    );
}

#[test]
fn bad_configurations_are_refused() {
    let ds = exp1(20);
    let sekf = SwarmConfig {
        algorithm: Algorithm::SEkf,
        ..SwarmConfig::default()
    };
    assert!(matches!(
        run_swarm::<f64>(&ds, &sekf),
        Err(SwarmError::NotCooperative("s-ekf"))
    ));
    let no_key = SwarmConfig {
        wrong_key: vec![0],
        ..SwarmConfig::default()
    };
    assert!(matches!(
        run_swarm::<f64>(&ds, &no_key),
        Err(SwarmError::Config(_))
    ));
    let bad_link = SwarmConfig {
        link: LinkModel::lossy(1, 1.5),
        ..SwarmConfig::default()
    };
    assert!(matches!(
        run_swarm::<f32>(&ds, &bad_link),
        Err(SwarmError::Config(_))
    ));
}

#[test]
fn signed_frames_refuse_replays_of_duplicates_and_late_copies() {
    let ds = exp1(400);
    let cfg = SwarmConfig {
        key: Some([0x11; 32]),
        link: LinkModel {
            seed: 5,
            loss: 0.1,
            latency: 0.2,
            max_latency_epochs: 2,
            duplicate: 0.2,
            corrupt: 0.05,
            corrupt_bits: 1,
        },
        ..SwarmConfig::default()
    };
    let out = run_swarm::<f32>(&ds, &cfg).unwrap();
    for n in &out.nodes {
        assert_accounting(n, 3);
        let (l, w) = (&n.link, &n.wire);
        // The counter check comes before the epoch check: an intact second
        // copy, or a late frame after a newer one, is a replay.
        assert!(w.replayed > 0 && w.duplicate + w.stale == 0, "{n:?}");
        assert_eq!(w.bad_framing + w.bad_crc + w.bad_tag, l.corrupted, "{n:?}");
    }
    let rms = max_rms(&out, &ds, 300);
    assert!(rms.iter().all(|r| *r < 10.0), "{rms:?}");
}

/// The swarm's in-memory path and `dgcc run`'s engine share one
/// dataset-to-node pipeline (rows, station indices, start): with the same
/// parameters they give the same estimates, from `init.csv` and from the
/// least-squares start.
#[test]
fn in_memory_swarm_equals_the_engine() {
    use dgcc_host::engine::{self, Prepared, Start, StartSource};
    let with_init = exp1(120);
    let mut without_init = with_init.clone();
    without_init.init = None;
    for (ds, source) in [
        (&with_init, StartSource::InitCsv),
        (&without_init, StartSource::LeastSquares),
    ] {
        let prep = Prepared::new(ds, None).unwrap();
        let start = Start::from_dataset(ds, &prep).unwrap();
        assert_eq!(start.source, source);
        let params = dgcc_core::Params::<f64> {
            rate_hz: ds.meta.rate_hz,
            ..Default::default()
        };
        for algorithm in [Algorithm::DgccAkf, Algorithm::DEkf] {
            let mut want = Vec::new();
            engine::run(&prep, algorithm, &params, &start, &mut |o| {
                want.push((prep.epochs[o.index].epoch, o.uav, o.estimate));
            })
            .unwrap();
            let cfg = SwarmConfig {
                algorithm,
                ..SwarmConfig::default()
            };
            let got = run_in_memory::<f64>(ds, &cfg).unwrap();
            assert_eq!(got.estimates.len(), want.len());
            assert_eq!(got.estimates[0].epoch, start.epoch);
            for (r, (epoch, uav, e)) in got.estimates.iter().zip(&want) {
                assert_eq!((r.epoch, r.uav), (*epoch, *uav));
                assert_eq!(r.state, e.state);
                assert_eq!(r.pos_std_m.to_bits(), e.pos_std_m.to_bits());
                assert_eq!(r.pos_cov_m2, e.pos_cov_m2);
            }
        }
    }
}
