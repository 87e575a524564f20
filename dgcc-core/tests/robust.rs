//! DGCC-Robust (spec §11 [design]): hand-derived cases for each mechanism.
//!
//! The scenario is the scripted three-UAV swarm of `common` with noise-free
//! ranges (so every residual comes from the prior error or the injected
//! fault and the expected weights are exact statements), converged over
//! 100 epochs, then one faulted epoch.

mod common;
use common::{Msg3, Node3, cast_ub, cast_uu, initial, observe, run_swarm, site, truth};
use dgcc_core::robust::igg3;
use dgcc_core::{Algorithm, Params, RobustParams, UbRange, UuRange};

/// Runs the swarm noise-free for `warm` epochs; returns the nodes (fused).
fn warm_swarm(algo: Algorithm, params: Params<f64>, warm: u32) -> Vec<Node3<f64>> {
    let mut rng = common::Rng::new(7);
    let init = initial::<f64>();
    let mut nodes: Vec<Node3<f64>> = (0..3)
        .map(|i| Node3::<f64>::new(i, algo, params, site::<f64>(), &init).unwrap())
        .collect();
    for k in 0..warm {
        let obs = observe(k, &mut rng, 0.0, 0.0, false);
        let mut msgs: Vec<Msg3<f64>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k, k as f64 * 0.1).unwrap();
            n.update(&obs.uu[i], &obs.ub[i]).unwrap();
            msgs.push(n.message().unwrap());
        }
        for n in nodes.iter_mut() {
            n.fuse(&msgs).unwrap();
        }
    }
    nodes
}

/// UAV 0's noise-free observations at epoch `k`, with `ub_fault[b]` metres
/// added to station b's range and `uu_fault[j]` to the U-U range to peer j.
fn faulted(
    k: u32,
    ub_fault: [f64; 6],
    uu_fault: [f64; 3],
) -> (Vec<UuRange<f64>>, Vec<UbRange<f64>>) {
    let mut rng = common::Rng::new(1);
    let obs = observe(k, &mut rng, 0.0, 0.0, false);
    let uu = obs.uu[0]
        .iter()
        .map(|o| UuRange::new(o.peer, o.range_m + uu_fault[o.peer]))
        .collect();
    let ub = obs.ub[0]
        .iter()
        .map(|o| UbRange::new(o.station, o.range_m + ub_fault[o.station]))
        .collect();
    (uu, ub)
}

fn pos_err(n: &Node3<f64>, k: u32) -> f64 {
    let t = truth(0, k as f64 * 0.1).pos;
    let e = n.estimate().state.pos;
    (0..3).map(|a| (e[a] - t[a]).powi(2)).sum::<f64>().sqrt()
}

/// One faulted update of UAV 0 after 100 clean epochs, for `algo`.
fn one_fault(
    algo: Algorithm,
    params: Params<f64>,
    ub_fault: [f64; 6],
    uu_fault: [f64; 3],
) -> (dgcc_core::UpdateReport<f64, 3, 6>, f64) {
    let mut nodes = warm_swarm(algo, params, 100);
    let n = &mut nodes[0];
    n.predict(100, 10.0).unwrap();
    let (uu, ub) = faulted(100, ub_fault, uu_fault);
    let rep = n.update(&uu, &ub).unwrap();
    let own = n.message().unwrap();
    n.fuse(&[own]).unwrap();
    (rep, pos_err(n, 100))
}

#[test]
fn igg3_weights_are_the_hand_values() {
    let (k0, k1, fl) = (2.0, 4.9, 1e-4);
    assert_eq!(igg3(0.0, k0, k1, fl), 1.0);
    assert_eq!(igg3(-2.0, k0, k1, fl), 1.0);
    // (k0 / t) ((k1 - t) / (k1 - k0))^2 at t = 3: (2/3) (1.9/2.9)^2.
    let w3 = igg3(3.0, k0, k1, fl);
    assert!((w3 - (2.0 / 3.0) * (1.9f64 / 2.9).powi(2)).abs() < 1e-15);
    assert_eq!(igg3(4.9, k0, k1, fl), fl);
    assert_eq!(igg3(1e9, k0, k1, fl), fl);
    assert_eq!(igg3(f64::NAN, k0, k1, fl), fl);
    // Monotone non-increasing in |t| and within [floor, 1].
    let mut last = 1.0;
    for i in 0..200 {
        let w = igg3(i as f64 * 0.05, k0, k1, fl);
        assert!(w <= last && (fl..=1.0).contains(&w));
        last = w;
    }
}

/// The defaults with per-link noise adaptation on (off by default).
fn with_links() -> Params<f64> {
    let mut p = Params::<f64>::default();
    p.robust.links = true;
    p
}

/// With every switch off the robust filter is D-EKF, bit for bit; with only
/// `links` on, its first update uses `A diag(s0) A^T = s0 (I + 1 1^T)`, so
/// it equals D-EKF's first update bit for bit.
#[test]
fn all_off_is_d_ekf_and_equal_link_variances_give_the_structured_r() {
    let off = Params::<f64> {
        robust: RobustParams::all_off(),
        ..Default::default()
    };
    let a = run_swarm::<f64>(Algorithm::DgccRobust, off, 300, 42, true);
    let b = run_swarm::<f64>(Algorithm::DEkf, Params::default(), 300, 42, true);
    assert_eq!(a, b);

    let mut links = off;
    links.robust.links = true;
    let init = initial::<f64>();
    let mut rng = common::Rng::new(3);
    let obs = observe(0, &mut rng, 2.0, 1.5, false);
    let mut r = Node3::<f64>::new(0, Algorithm::DgccRobust, links, site(), &init).unwrap();
    let mut d = Node3::<f64>::new(0, Algorithm::DEkf, Params::default(), site(), &init).unwrap();
    for n in [&mut r, &mut d] {
        n.predict(0, 0.0).unwrap();
    }
    let rr = r.update(&obs.uu[0], &obs.ub[0]).unwrap();
    let rd = d.update(&obs.uu[0], &obs.ub[0]).unwrap();
    assert_eq!(r.state(), d.state());
    assert_eq!(r.covariance(), d.covariance());
    assert_eq!(rr.ub.unwrap().sigma_m, rd.ub.unwrap().sigma_m);
    assert_eq!(rr.ub.unwrap().sigma_m, 2.0);
    assert_eq!(rr.uu.unwrap().sigma_m, 1.5);
    // ... and the link variances then learn from the residuals.
    assert!(r.link_noise().station_seen.iter().all(|&s| s));
}

#[test]
fn a_reference_station_fault_is_attributed_to_the_reference() {
    let mut f = [0.0; 6];
    f[0] = 15.0; // BS0 is the designated reference
    let (rep, err) = one_fault(Algorithm::DgccRobust, Params::default(), f, [0.0; 3]);
    let rb = rep.robust.unwrap();
    assert!(rb.station_weight[0] < 0.01, "{:?}", rb.station_weight);
    for b in 1..6 {
        assert!(rb.station_weight[b] > 0.99, "{:?}", rb.station_weight);
    }
    // The single differences were re-formed against a healthy station.
    assert!(rb.rebased);
    assert_ne!(rep.links.reference, Some(0));
    let (_, err_dekf) = one_fault(Algorithm::DEkf, Params::default(), f, [0.0; 3]);
    let (_, err_dgcc) = one_fault(Algorithm::DgccAkf, Params::default(), f, [0.0; 3]);
    // (links off, the default: 0.46 m against D-EKF's 7.90 m and
    // DGCC-AKF's 1.52 m.)
    assert!(err < 0.5, "robust error {err} m");
    assert!(
        err_dekf > 10.0 * err && err_dgcc > 3.0 * err,
        "{err_dekf} {err_dgcc} {err}"
    );
}

#[test]
fn two_simultaneous_station_steps_are_both_down_weighted() {
    let mut f = [0.0; 6];
    f[1] = 15.0;
    f[3] = 15.0;
    let (rep, err) = one_fault(Algorithm::DgccRobust, Params::default(), f, [0.0; 3]);
    let rb = rep.robust.unwrap();
    for b in 0..6 {
        let w = rb.station_weight[b];
        if b == 1 || b == 3 {
            assert!(w < 0.01, "station {b}: {:?}", rb.station_weight);
        } else {
            assert!(w > 0.99, "station {b}: {:?}", rb.station_weight);
        }
    }
    assert!(!rb.rebased);
    let (_, err_dekf) = one_fault(Algorithm::DEkf, Params::default(), f, [0.0; 3]);
    // (0.56 m against D-EKF's 1.80 m.)
    assert!(
        err < 0.6 && err_dekf > 3.0 * err,
        "{err} vs D-EKF {err_dekf}"
    );
}

#[test]
fn a_u_u_outlier_is_down_weighted() {
    let (rep, _) = one_fault(
        Algorithm::DgccRobust,
        Params::default(),
        [0.0; 6],
        [0.0, 15.0, 0.0],
    );
    let rb = rep.robust.unwrap();
    assert!(rb.peer_weight[1] < 0.01, "{:?}", rb.peer_weight);
    assert!(rb.peer_weight[2] > 0.99, "{:?}", rb.peer_weight);
    assert!(rb.station_weight.iter().all(|&w| w > 0.99));
    assert_eq!(rb.inflation, 1.0);
}

#[test]
fn a_persistent_link_noise_is_learned_on_that_link_only() {
    // 300 epochs with station 2's range carrying +-8 m noise: its variance
    // grows, the others stay at their floor (noise-free) and the U-U
    // variances do not move.
    let mut nodes = warm_swarm(Algorithm::DgccRobust, with_links(), 100);
    let n = &mut nodes[0];
    let mut rng = common::Rng::new(11);
    for k in 100..400 {
        n.predict(k, k as f64 * 0.1).unwrap();
        let mut f = [0.0; 6];
        f[2] = 8.0 * rng.normal();
        let (uu, ub) = faulted(k, f, [0.0; 3]);
        n.update(&uu, &ub).unwrap();
        let own = n.message().unwrap();
        n.fuse(&[own]).unwrap();
    }
    let ln = n.link_noise();
    let floor = with_links().robust.link_floor * 4.0;
    assert!(ln.station_var[2] > 10.0 * floor, "{:?}", ln.station_var);
    for b in [0, 1, 3, 4, 5] {
        assert!(ln.station_var[b] < 1.5 * floor, "{:?}", ln.station_var);
    }
    assert!(ln.peer_var.iter().all(|&v| v <= 2.25), "{:?}", ln.peer_var);
}

#[test]
fn a_manoeuvre_inflates_the_process_noise_not_the_links() {
    // Every range of UAV 0 is consistent with a position 6 m off the prior
    // (as after an unmodelled acceleration): all rows grow together.
    // The manoeuvre test is off by default (docs/algorithm.md §11.1).
    let mut p = with_links();
    p.robust.manoeuvre = true;
    let mut nodes = warm_swarm(Algorithm::DgccRobust, p, 100);
    let n = &mut nodes[0];
    let before = *n.link_noise();
    n.predict(100, 10.0).unwrap();
    let mut rng = common::Rng::new(1);
    let obs = observe(100, &mut rng, 0.0, 0.0, false);
    let t = truth(0, 10.0).pos;
    let shifted = [t[0] + 6.0, t[1] - 4.0, t[2] + 3.0];
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let ub: Vec<UbRange<f64>> = common::SITE
        .iter()
        .enumerate()
        .map(|(b, s)| UbRange::new(b, d(shifted, *s)))
        .collect();
    let uu: Vec<UuRange<f64>> = obs.uu[0]
        .iter()
        .map(|o| UuRange::new(o.peer, d(shifted, truth(o.peer, 10.0).pos)))
        .collect();
    let rep = n.update(&uu, &ub).unwrap();
    let rb = rep.robust.unwrap();
    assert!(rb.inflation > 1.0, "inflation {}", rb.inflation);
    assert!(!rb.learned);
    assert_eq!(*n.link_noise(), before);
}

#[test]
fn containment_rejects_an_inconsistent_message_and_accepts_a_consistent_one() {
    let mut nodes = warm_swarm(Algorithm::DgccRobust, Params::default(), 100);
    let mut rng = common::Rng::new(5);
    let obs = observe(100, &mut rng, 0.0, 0.0, false);
    let mut msgs: Vec<Msg3<f64>> = Vec::new();
    for (i, n) in nodes.iter_mut().enumerate() {
        n.predict(100, 10.0).unwrap();
        n.update(&obs.uu[i], &obs.ub[i]).unwrap();
        msgs.push(n.message().unwrap());
    }
    // A consistent neighbour (1) and a corrupted one (2: its estimate of
    // UAV 2 moved by 50 m, well outside P_own + P_2).
    let mut bad = msgs[2];
    bad.x[3 * 2] += 50.0;
    let rep = nodes[0].fuse(&[msgs[0], msgs[1], bad]).unwrap();
    let c = rep.containment.unwrap();
    assert_eq!(c[0], 1.0);
    assert_eq!(c[1], 1.0);
    assert!(c[2] < 0.05, "{c:?}");
    assert!(rep.weights[2] < 0.05 * rep.weights[1], "{:?}", rep.weights);
    // A UAV index not below L has no estimate (it is not clamped to another).
    assert!(nodes[0].estimate_of(3).is_none());
    assert_eq!(nodes[0].estimate_of(0), Some(nodes[0].estimate()));
    let e = nodes[0].estimate_of(2).unwrap().state.pos[0] - truth(2, 10.0).pos[0];
    assert!(e.abs() < 3.0, "fused UAV 2 east error {e} m");
    // Without containment the same message pulls the fused estimate.
    let mut p = Params::default();
    p.robust.containment = false;
    let mut plain = warm_swarm(Algorithm::DgccRobust, p, 100);
    let mut rng = common::Rng::new(5);
    let obs = observe(100, &mut rng, 0.0, 0.0, false);
    let mut m2: Vec<Msg3<f64>> = Vec::new();
    for (i, n) in plain.iter_mut().enumerate() {
        n.predict(100, 10.0).unwrap();
        n.update(&obs.uu[i], &obs.ub[i]).unwrap();
        m2.push(n.message().unwrap());
    }
    let mut bad = m2[2];
    bad.x[3 * 2] += 50.0;
    let rep = plain[0].fuse(&[m2[0], m2[1], bad]).unwrap();
    assert!(rep.containment.is_none());
    let e2 = plain[0].estimate_of(2).unwrap().state.pos[0] - truth(2, 10.0).pos[0];
    assert!(e2.abs() > 10.0, "uncontained error {e2} m");
}

/// dgcc-robust checks a plain message's positive definiteness with its
/// containment test's factorisation (not a second one): `fuse`, `fuse_refs`
/// and `fuse_checked` give the same bits, and a message whose information
/// is not positive definite is refused as such, counted once, in each.
#[test]
fn the_containment_factorisation_is_the_content_check() {
    use dgcc_core::{Checked, FuseOutcome, Rejection};
    let mut obs_rng = common::Rng::new(5);
    let obs = observe(100, &mut obs_rng, 0.0, 0.0, false);
    let fresh = || {
        let mut nodes = warm_swarm(Algorithm::DgccRobust, Params::default(), 100);
        let mut msgs: Vec<Msg3<f64>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(100, 10.0).unwrap();
            n.update(&obs.uu[i], &obs.ub[i]).unwrap();
            msgs.push(n.message().unwrap());
        }
        (nodes, msgs)
    };
    // A neighbour whose information matrix is not positive definite.
    let (_, msgs) = fresh();
    let mut npd = msgs[2];
    npd.info[(5, 5)] = -1.0;
    assert_eq!(npd.check_content(), Err(Rejection::NotPositiveDefinite));
    for bad in [false, true] {
        let third = if bad { npd } else { msgs[2] };
        let (mut a, _) = fresh();
        let (mut b, _) = fresh();
        let (mut c, _) = fresh();
        let ra = a[0].fuse(&[msgs[0], msgs[1], third]).unwrap();
        let rb = b[0].fuse_refs(&[&msgs[0], &msgs[1], &third]).unwrap();
        let mut checked = vec![
            Checked::new(msgs[0]).unwrap(),
            Checked::new(msgs[1]).unwrap(),
        ];
        if !bad {
            checked.push(Checked::new(third).unwrap());
        }
        let rc = c[0].fuse_checked(&checked).unwrap();
        assert_eq!(ra, rb);
        assert_eq!(ra.outcome, FuseOutcome::Fused);
        assert_eq!(ra.rejected.not_positive_definite, u32::from(bad));
        assert_eq!(rc.rejected.not_positive_definite, 0);
        assert_eq!(ra.weights, rc.weights);
        // The refused sender reads 0 (refused) where the checked path, which
        // never saw its message, reads 1 (not tested); the others agree.
        let (ca, cc) = (ra.containment.unwrap(), rc.containment.unwrap());
        assert_eq!(ca[..2], cc[..2]);
        assert_eq!(ca[2], if bad { 0.0 } else { cc[2] });
        for (x, y) in [(&a[0], &b[0]), (&a[0], &c[0])] {
            assert_eq!(x.state().as_slice(), y.state().as_slice());
            assert_eq!(x.covariance().as_slice(), y.covariance().as_slice());
        }
        // The refused message had no weight; the good one was fused.
        assert_eq!(ra.weights[2] == 0.0, bad, "{:?}", ra.weights);
    }
    // A refused copy does not take its sender's place: a valid copy after
    // it is fused, as when the content check refused the first.
    let (mut a, _) = fresh();
    let (mut c, _) = fresh();
    let ra = a[0].fuse(&[msgs[0], msgs[1], npd, msgs[2]]).unwrap();
    let rc = c[0].fuse(&[msgs[0], msgs[1], msgs[2]]).unwrap();
    assert_eq!(ra.rejected.not_positive_definite, 1);
    assert_eq!(ra.rejected.duplicate, 0);
    assert_eq!(ra.weights, rc.weights);
    assert!(ra.weights[2] > 0.0);
    assert_eq!(a[0].state().as_slice(), c[0].state().as_slice());
}

#[test]
fn robust_f32_agrees_with_f64_over_300_epochs() {
    let a = run_swarm::<f64>(Algorithm::DgccRobust, Params::default(), 300, 42, true);
    let b = run_swarm::<f32>(Algorithm::DgccRobust, Params::default(), 300, 42, true);
    let mut worst: f64 = 0.0;
    let mut worst_err: f64 = 0.0;
    for k in 0..300 {
        for u in 0..3 {
            let d = (0..3)
                .map(|c| (a[k][u][c] - b[k][u][c]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(d);
            if k >= 50 {
                worst_err = worst_err.max(common::err(&a, k, u));
            }
        }
    }
    println!("dgcc-robust worst |f32 - f64| = {worst:.4} m, worst f64 error {worst_err:.2} m");
    assert!(worst < 0.01, "{worst} m");
    assert!(worst_err < 15.0, "{worst_err} m");
}

#[test]
fn names_and_lists() {
    assert_eq!(Algorithm::DgccRobust.name(), "dgcc-robust");
    assert_eq!(Algorithm::DgccRobust.label(), "DGCC-Robust");
    assert!(!Algorithm::ALL.contains(&Algorithm::DgccRobust));
    assert_eq!(Algorithm::EXTENDED.len(), 9);
    assert_eq!(
        Algorithm::from_name("DGCC-Robust"),
        Some(Algorithm::DgccRobust)
    );
    let mut bad = Params::<f64>::default();
    bad.robust.k1 = 1.0;
    assert!(bad.validate().is_err());
    let _ = (cast_uu::<f32>(&[]), cast_ub::<f32>(&[]));
}

/// UAV 0 alone (own message only) for epochs `from..to`, with `bias[b]`
/// metres on station b's range; returns the last update's station weights.
fn biased_run(n: &mut Node3<f64>, from: u32, to: u32, bias: [f64; 6]) -> [f64; 6] {
    let mut w = [1.0; 6];
    for k in from..to {
        n.predict(k, k as f64 * 0.1).unwrap();
        let (uu, ub) = faulted(k, bias, [0.0; 3]);
        let rep = n.update(&uu, &ub).unwrap();
        w = rep.robust.unwrap().station_weight;
        let own = n.message().unwrap();
        n.fuse(&[own]).unwrap();
    }
    w
}

#[test]
fn the_persistent_test_keeps_healthy_links_and_forgets_a_removed_bias() {
    // Noise-free and healthy for 300 epochs: no link is set aside and each
    // link's mean statistic stays inside its winsorisation bound.
    // The persistent test alone: the fault chain (markov, on by default)
    // caps a healthy link at 0.9989, not 1, and is tested below.
    let mut p = Params::default();
    p.robust.markov = false;
    let mut on = warm_swarm(Algorithm::DgccRobust, p, 100);
    let k1 = Params::<f64>::default().robust.k1;
    let w = biased_run(&mut on[0], 100, 400, [0.0; 6]);
    assert!(w.iter().all(|&v| v == 1.0), "healthy: {w:?}");
    let ln = *on[0].link_noise();
    assert!(
        ln.station_bias.iter().all(|b| b.abs() < 0.5),
        "{:?}",
        ln.station_bias
    );
    // A +15 m step on station 2 for 50 epochs feeds the means (at most k1
    // per epoch, so none leaves [-k1, k1]); 40 epochs after it ends every
    // link is back at full weight.
    let mut step = [0.0; 6];
    step[2] = 15.0;
    let w = biased_run(&mut on[0], 400, 450, step);
    assert!(w[2] < 0.01, "during the step: {w:?}");
    let ln = *on[0].link_noise();
    assert!(
        ln.station_bias.iter().all(|b| b.abs() <= k1),
        "{:?}",
        ln.station_bias
    );
    assert!(ln.station_bias[2].abs() > 1.0, "{:?}", ln.station_bias);
    let w = biased_run(&mut on[0], 450, 490, [0.0; 6]);
    assert!(w.iter().all(|&v| v > 0.99), "released: {w:?}");
    assert!(pos_err(&on[0], 489) < 0.5, "{}", pos_err(&on[0], 489));
}

/// `markov`: a bias of a few sigma, which each epoch's w-test alone
/// down-weights only partly (IGG-III's band), stays out for as long as it
/// lasts because the fault probability carries over; without it part of
/// the bias enters every epoch and the estimate drifts. After the bias
/// ends the probability decays and the link returns.
#[test]
fn a_persistent_moderate_bias_stays_out_with_the_markov_chain() {
    let run = |markov: bool| {
        let mut p = Params::default();
        p.robust.markov = markov;
        let mut nodes = warm_swarm(Algorithm::DgccRobust, p, 100);
        let mut bias = [0.0; 6];
        bias[3] = 9.0;
        let mut worst_w = 0.0f64;
        let mut worst_e = 0.0f64;
        for k in 100..300 {
            let w = biased_run(&mut nodes[0], k, k + 1, bias);
            if k >= 105 {
                worst_w = worst_w.max(w[3]);
            }
            worst_e = worst_e.max(pos_err(&nodes[0], k));
        }
        let ln = *nodes[0].link_noise();
        let w = biased_run(&mut nodes[0], 300, 360, [0.0; 6]);
        (
            worst_w,
            worst_e,
            ln.station_fault[3],
            w[3],
            pos_err(&nodes[0], 359),
        )
    };
    let on = run(true);
    let off = run(false);
    println!("markov on (worst weight, worst error m, p, weight after, error after) {on:?}");
    println!("markov off {off:?}");
    assert!(on.0 < 0.02, "{on:?}");
    assert!(on.2 > 0.99, "{on:?}");
    assert!(on.3 > 0.99 && on.4 < 0.5, "released: {on:?}");
    // Without the chain this bias passes the epoch-by-epoch test at nearly
    // full weight and costs more than twice the error.
    assert!(off.0 > 0.5, "{off:?}");
    assert!(on.1 < 0.5 * off.1, "{on:?} vs {off:?}");
}

/// `markov_gate`: the fault chain learns from a link's w-test only while
/// the other links alone fix the own position (three single differences at
/// full weight besides it). UAV 0 with four stations (three single
/// differences) and a +15 m step on station 3: the epoch-by-epoch test
/// sets it aside, but the chain, which could not tell the link's fault from
/// a state error along the one direction only that link checks, keeps its
/// probability at the chain's prediction and does not hold the link out
/// after the step. With six stations the same step drives it to
/// certainty; with the gate off, four stations do as well. A healthy link
/// sits at the chain's floor, a weight of 0.9989.
#[test]
fn the_fault_chain_learns_only_where_the_other_links_fix_the_position() {
    let run = |gate: bool, keep: usize| {
        let mut p = Params::default();
        p.robust.markov_gate = gate;
        let mut nodes = warm_swarm(Algorithm::DgccRobust, p, 100);
        let n = &mut nodes[0];
        let mut bias = [0.0; 6];
        bias[3] = 15.0;
        let mut w = [1.0; 6];
        for k in 100..130 {
            n.predict(k, k as f64 * 0.1).unwrap();
            let (uu, ub) = faulted(k, bias, [0.0; 3]);
            let ub: Vec<_> = ub.into_iter().filter(|o| o.station < keep).collect();
            let rep = n.update(&uu, &ub).unwrap();
            w = rep.robust.unwrap().station_weight;
            let own = n.message().unwrap();
            n.fuse(&[own]).unwrap();
        }
        (n.link_noise().station_fault, w)
    };
    let (p6, w6) = run(true, 6);
    let (p4, w4) = run(true, 4);
    let (p4_open, _) = run(false, 4);
    println!("six stations {p6:?} {w6:?}\nfour {p4:?} {w4:?}\nfour, no gate {p4_open:?}");
    assert!(p6[3] > 0.99, "{p6:?}");
    assert!(w6[3] < 0.02, "{w6:?}");
    assert!(p4_open[3] > 0.95, "{p4_open:?}");
    // Without evidence every link's probability follows the chain's
    // prediction from its healthy value towards the stationary 0.09: after
    // 30 epochs 0.0258 (hand value: p_k = 0.0909 - (0.0909 - p_0) 0.989^k).
    assert!(p4[3] < 0.05, "{p4:?}");
    assert!((p4[3] - p4[1]).abs() < 1e-4, "{p4:?}");
    // Every healthy non-reference station: the chain's floor.
    for b in [1, 2, 4, 5] {
        assert!(
            p6[b] < 2e-3 && w6[b] > 0.998 && w6[b] < 1.0,
            "{b}: {p6:?} {w6:?}"
        );
    }
}

/// `ici` is a compile-time option: without the crate's `ici` feature the
/// switch is refused by validation (and so by `Node::new`), with it the
/// defaults plus `ici` validate.
#[test]
fn ici_needs_its_feature() {
    let rp = RobustParams::<f64> {
        ici: true,
        ..RobustParams::default()
    };
    let got = rp.validate();
    if cfg!(feature = "ici") {
        assert_eq!(got, Ok(()));
    } else {
        assert_eq!(got, Err(dgcc_core::ConfigError::IciNotCompiled));
    }
    let off = RobustParams::<f64> {
        ici: true,
        ici_steps: 1,
        ..RobustParams::default()
    };
    assert_eq!(off.validate(), Err(dgcc_core::ConfigError::Robust));
}

/// `sticky_reference`: a +15 m step on BS0, the dataset's reference, for
/// 60 epochs. Each epoch the node moves the reference away from it; with
/// the sticky reference the next epoch starts from the moved one, so BS0
/// is an ordinary tested link, its fault chain learns the step (probability
/// near certainty) and it stays out at the chain's floor. Without, every
/// epoch starts from BS0 as the reference, whose chain is left alone: its
/// probability stays at the healthy floor and the epoch-by-epoch test must
/// catch it again each epoch.
#[test]
fn a_sticky_reference_lets_the_chain_learn_a_reference_fault() {
    let run = |sticky: bool| {
        let mut p = Params::default();
        p.robust.sticky_reference = sticky;
        let mut nodes = warm_swarm(Algorithm::DgccRobust, p, 100);
        let n = &mut nodes[0];
        let mut bias = [0.0; 6];
        bias[0] = 15.0;
        let mut worst_w = 0.0f64;
        let mut reference = None;
        for k in 100..160 {
            n.predict(k, k as f64 * 0.1).unwrap();
            let (uu, ub) = faulted(k, bias, [0.0; 3]);
            let rep = n.update(&uu, &ub).unwrap();
            if k >= 110 {
                worst_w = worst_w.max(rep.robust.unwrap().station_weight[0]);
            }
            reference = rep.links.reference;
            let own = n.message().unwrap();
            n.fuse(&[own]).unwrap();
        }
        (n.link_noise().station_fault[0], worst_w, reference)
    };
    let on = run(true);
    let off = run(false);
    println!("sticky (p BS0, worst weight, reference) {on:?}; not sticky {off:?}");
    assert!(on.0 > 0.99, "{on:?}");
    assert!(on.1 < 0.02, "{on:?}");
    assert_ne!(on.2, Some(0));
    // Not sticky: BS0 is the reference at the start of every epoch, its
    // chain frozen at the healthy floor.
    assert!(off.0 < 2e-3, "{off:?}");
}

/// `markov_bias`: a bias of about one and a half sigma of its joint w-test
/// per epoch on station 3. The contaminated normal alone (`N(0, c^2)` as
/// the faulty state) reads such a w as healthy (its likelihood ratio
/// favours `N(0, 1)` below `|w| = 2.1`), so the chain lets the bias back
/// in; with the mean-shift term the faulty state explains a w that repeats
/// its own mean, the probability goes to near certainty and the link stays
/// at the floor. After the bias ends the mean decays and the link returns.
/// It applies only with the input estimation (`RobustParams::markov_bias`).
#[test]
fn a_bias_of_one_or_two_sigma_is_held_by_the_mean_shift_chain() {
    let run_with = |shift: bool, input: bool, b: f64| {
        let mut p = Params::default();
        p.robust.markov_bias = shift;
        p.robust.input = input;
        let mut nodes = warm_swarm(Algorithm::DgccRobust, p, 100);
        let mut bias = [0.0; 6];
        bias[3] = b;
        let mut sum_e = 0.0f64;
        let mut last_w = 1.0;
        for k in 100..400 {
            let w = biased_run(&mut nodes[0], k, k + 1, bias);
            sum_e += pos_err(&nodes[0], k);
            last_w = w[3];
        }
        let ln = *nodes[0].link_noise();
        let w = biased_run(&mut nodes[0], 400, 460, [0.0; 6]);
        (
            ln.station_fault[3],
            ln.station_wmean[3],
            last_w,
            sum_e / 300.0,
            w[3],
            pos_err(&nodes[0], 459),
        )
    };
    let run = |shift: bool, b: f64| run_with(shift, true, b);
    // Without the input estimation the mean shift does not apply (the
    // chain steps as the contaminated normal's, to the last bit).
    assert_eq!(run_with(true, false, 5.0), run_with(false, false, 5.0));
    // A +5 m bias on station 3 (the healthy link's joint w has std 1; this
    // bias's mean w is -1.5 without the mean shift, the estimate having
    // absorbed part of it, and -2.0 with it).
    let (on, off) = (run(true, 5.0), run(false, 5.0));
    println!(
        "mean shift on (p, mean w, last weight, mean error m, weight after, error after) {on:?}"
    );
    println!("mean shift off {off:?}");
    assert!(on.0 > 0.99 && on.2 < 0.01, "{on:?}");
    assert!(off.0 < 0.01 && off.2 > 0.99, "{off:?}");
    assert!(
        on.1 < -1.8 && off.1 < -1.3 && off.1 > -1.8,
        "{on:?} {off:?}"
    );
    // Held out, the bias costs a tenth of what it costs let in (0.26 m
    // against 2.80 m over the 300 epochs).
    assert!(on.3 < 0.5 && on.3 < 0.2 * off.3, "{on:?} vs {off:?}");
    // Released 60 epochs after the bias ends, back on the truth.
    assert!(on.4 > 0.99 && on.5 < 0.1, "released: {on:?}");
    assert!(off.4 > 0.99 && off.5 < 0.1, "released: {off:?}");
}
