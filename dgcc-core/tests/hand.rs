//! Hand-derived cases: a one-UAV update, Fast CI of two known covariances,
//! the structured prediction against the dense formula, message checks.

use dgcc_core::{
    Algorithm, FuseOutcome, Kinematic, LinkStatus, Message, Node, Params, Site, UbRange,
    UpdateOutcome,
};
use nalgebra::{SMatrix, SVector};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

/// One UAV at the origin, reference station 100 m west, station 1 100 m
/// south. Single difference z = (rho_ref - rho_1) - (rho0_ref - rho0_1) =
/// 2.08 m; H = u_ref - u_1 = (1, -1, 0); P0 = 100 I (positions).
/// S = g^T P g + 2 s0_ub = 200 + 8 = 208, K = 100 g / 208, dx = K z = g,
/// P+ = 100 I - (10^4 / 208) g g^T.
#[test]
fn one_uav_single_difference_update_by_hand() {
    let site = Site::<f64, 2>::new(&[[-100.0, 0.0, 0.0], [0.0, -100.0, 0.0]], 0).unwrap();
    let start = [Kinematic {
        pos: [0.0; 3],
        vel: [10.0, 0.0, 0.0],
    }];
    let mut n: Node<f64, 1, 6, 2, 1> =
        Node::new(0, Algorithm::DEkf, Params::default(), site, &start).unwrap();
    n.predict(0, 0.0).unwrap();
    let rep = n
        .update(&[], &[UbRange::new(0, 102.08), UbRange::new(1, 100.0)])
        .unwrap();
    assert_eq!(rep.outcome, UpdateOutcome::Updated);
    assert_eq!(rep.links.reference, Some(0));
    assert_eq!(
        rep.links.stations,
        [LinkStatus::Reference, LinkStatus::Used]
    );
    assert!(close(rep.ub.unwrap().sigma_m, 2.0, 1e-15));
    let x = n.state();
    let want_x = [1.0, -1.0, 0.0, 10.0, 0.0, 0.0];
    for i in 0..6 {
        assert!(close(x[i], want_x[i], 1e-13), "x[{i}] = {}", x[i]);
    }
    let c = 1e4 / 208.0;
    let g = [1.0, -1.0, 0.0];
    let p = n.covariance();
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { 100.0 } else { 0.0 } - c * g[i] * g[j];
            assert!(
                close(p[(i, j)], want, 1e-13),
                "P[{i},{j}] = {} want {want}",
                p[(i, j)]
            );
            assert!(close(
                p[(3 + i, 3 + j)],
                if i == j { 25.0 } else { 0.0 },
                1e-15
            ));
            assert_eq!(p[(i, 3 + j)], 0.0);
        }
    }
    let est = n.estimate();
    assert!(close(
        est.pos_std_m,
        (2.0 * (100.0 - c) + 100.0f64).sqrt(),
        1e-13
    ));
}

fn two_uav_node() -> Node<f64, 2, 12, 2, 2> {
    let site = Site::<f64, 2>::new(&[[0.0, 0.0, 0.0], [5000.0, 0.0, 0.0]], 0).unwrap();
    let start = [
        Kinematic {
            pos: [100.0, 200.0, 4500.0],
            vel: [90.0, 0.0, 0.0],
        },
        Kinematic {
            pos: [1100.0, 200.0, 4500.0],
            vel: [90.0, 1.0, 0.0],
        },
    ];
    let mut n = Node::new(0, Algorithm::DEkf, Params::default(), site, &start).unwrap();
    n.predict(3, 0.3).unwrap();
    let rep = n.update(&[], &[]).unwrap();
    assert!(matches!(rep.outcome, UpdateOutcome::Skipped(_)));
    n
}

/// P1 = blkdiag(100 I6, 25 I6) (tr 750), P2 = 25 I12 (tr 300):
/// w1 = 2/7, w2 = 5/7; positions: Y = 2/700 + 20/700 -> P = 700/22,
/// x = (2 x1 + 20 x2) / 22; velocities: Y = 1/25 -> P = 25, x = (2 x1 + 5 x2) / 7.
#[test]
fn fast_ci_of_two_known_covariances() {
    let mut n = two_uav_node();
    let own = n.message().unwrap();
    assert!(close(own.trace_p, 750.0, 1e-15));
    let x1 = *n.state();
    let mut x2 = x1;
    for i in 0..6 {
        x2[i] += 11.0;
        x2[6 + i] += 2.0;
    }
    let p2 = SMatrix::<f64, 12, 12>::identity() * 25.0;
    let other = Message::from_posterior(1, 3, &x2, &p2).unwrap();
    let rep = n.fuse(&[other, own]).unwrap();
    assert_eq!(rep.outcome, FuseOutcome::Fused);
    assert!(close(rep.weights[0], 2.0 / 7.0, 1e-15) && close(rep.weights[1], 5.0 / 7.0, 1e-15));
    let (x, p) = (n.state(), n.covariance());
    for i in 0..6 {
        assert!(close(x[i], x1[i] + 10.0, 1e-12), "pos {i}");
        assert!(close(x[6 + i], x1[6 + i] + 10.0 / 7.0, 1e-12), "vel {i}");
        assert!(close(p[(i, i)], 700.0 / 22.0, 1e-12));
        assert!(close(p[(6 + i, 6 + i)], 25.0, 1e-12));
    }
    for i in 0..12 {
        for j in 0..12 {
            if i != j {
                assert!(p[(i, j)].abs() < 1e-12);
            }
        }
    }
}

#[test]
fn bad_messages_are_counted_and_not_fused() {
    let mut reference = two_uav_node();
    let own = reference.message().unwrap();
    let x2 = *reference.state() + SVector::<f64, 12>::repeat(3.0);
    let p2 = SMatrix::<f64, 12, 12>::identity() * 25.0;
    let good = Message::from_posterior(1, 3, &x2, &p2).unwrap();
    reference.fuse(&[own, good]).unwrap();

    let mut n = two_uav_node();
    let mut stale = good;
    stale.epoch = 2;
    let mut future = good;
    future.epoch = 4;
    let mut unknown = good;
    unknown.sender = 7;
    let mut nan = good;
    nan.x[4] = f64::NAN;
    let mut not_pd = good;
    not_pd.info[(5, 5)] = -1.0;
    let mut zero_trace = good;
    zero_trace.trace_p = 0.0;
    // Content failures before the good message; the second good one is a
    // duplicate (a duplicate is found before its content is factorised).
    let rep = n
        .fuse(&[
            stale, future, own, unknown, nan, not_pd, zero_trace, good, good,
        ])
        .unwrap();
    let r = rep.rejected;
    assert_eq!(
        (
            r.stale,
            r.future,
            r.unknown_sender,
            r.non_finite,
            r.not_positive_definite,
            r.duplicate
        ),
        (1, 1, 1, 1, 2, 1)
    );
    assert_eq!(r.total(), 7);
    assert_eq!(n.state(), reference.state());
    assert_eq!(n.covariance(), reference.covariance());
}

#[test]
fn checked_messages_fuse_like_plain_ones() {
    let mut a = two_uav_node();
    let mut b = a.clone();
    let x2 = *a.state() + SVector::<f64, 12>::repeat(3.0);
    let good =
        Message::from_posterior(1, 3, &x2, &(SMatrix::<f64, 12, 12>::identity() * 25.0)).unwrap();
    let own = a.message().unwrap();
    a.fuse(&[own, good]).unwrap();
    let checked = [
        b.checked_message().unwrap(),
        dgcc_core::Checked::new(good).unwrap(),
    ];
    assert_eq!(
        b.fuse_checked(&checked).unwrap().outcome,
        FuseOutcome::Fused
    );
    assert_eq!((a.state(), a.covariance()), (b.state(), b.covariance()));
    let mut not_pd = good;
    not_pd.info[(5, 5)] = -1.0;
    assert_eq!(
        dgcc_core::Checked::new(not_pd).err(),
        Some(dgcc_core::Rejection::NotPositiveDefinite)
    );
}

#[test]
fn a_missing_own_message_is_formed_from_the_posterior() {
    let mut n = two_uav_node();
    let own = n.message().unwrap();
    let x2 = *n.state() + SVector::<f64, 12>::repeat(3.0);
    let good =
        Message::from_posterior(1, 3, &x2, &(SMatrix::<f64, 12, 12>::identity() * 25.0)).unwrap();
    let mut with_own = n.clone();
    with_own.fuse(&[own, good]).unwrap();
    assert_eq!(n.fuse(&[good]).unwrap().outcome, FuseOutcome::Fused);
    assert_eq!(n.state(), with_own.state());
    assert_eq!(n.covariance(), with_own.covariance());
}

/// `Phi P Phi^T + Q * gap/dt` formed densely, for the dense covariance two
/// updates leave, and a gap of three nominal epochs.
#[test]
fn structured_prediction_equals_the_dense_formula() {
    let site = Site::<f64, 2>::new(&[[0.0, 0.0, 0.0], [5000.0, 1000.0, 30.0]], 0).unwrap();
    let start = [
        Kinematic {
            pos: [1000.0, 2000.0, 4500.0],
            vel: [4.0, 5.0, 6.0],
        },
        Kinematic {
            pos: [3000.0, -2000.0, 4400.0],
            vel: [-4.0, 5.0, 1.0],
        },
    ];
    let mut n: Node<f64, 2, 12, 2, 2> =
        Node::new(1, Algorithm::DEkf, Params::default(), site, &start).unwrap();
    for k in 0..2u32 {
        n.predict(k, 0.1 * k as f64).unwrap();
        let rep = n
            .update(
                &[dgcc_core::UuRange::new(0, 4480.0 + k as f64)],
                &[UbRange::new(0, 5000.0), UbRange::new(1, 4600.0)],
            )
            .unwrap();
        assert_eq!(rep.outcome, UpdateOutcome::Updated);
        n.fuse(&[]).unwrap();
    }
    let p_before = *n.covariance();
    let x0 = *n.state();
    // Dense: the update coupled positions, velocities and both UAVs.
    assert!(p_before[(0, 3)].abs() > 1e-3 && p_before[(3, 9)].abs() > 1e-6);
    n.predict(4, 0.4).unwrap();
    let mut phi = SMatrix::<f64, 12, 12>::identity();
    for i in 0..6 {
        phi[(i, 6 + i)] = 0.3;
    }
    let mut q = SMatrix::<f64, 12, 12>::zeros();
    for i in 0..6 {
        q[(i, i)] = 1.0 * 3.0;
        q[(6 + i, 6 + i)] = 0.25 * 3.0;
    }
    let want = phi * p_before * phi.transpose() + q;
    assert!((n.covariance() - want).norm() < 1e-12 * want.norm());
    let want_x = phi * x0;
    assert!((n.state() - want_x).norm() < 1e-12 * want_x.norm());
}

#[test]
fn steps_out_of_order_are_refused_and_leave_the_state() {
    let mut n = two_uav_node();
    let before = (*n.state(), *n.covariance());
    assert_eq!(n.update(&[], &[]), Err(dgcc_core::Error::OutOfOrder));
    assert_eq!(n.predict(3, 0.3), Err(dgcc_core::Error::TimeNotIncreasing));
    assert_eq!(
        n.predict(4, f64::NAN),
        Err(dgcc_core::Error::TimeNotIncreasing)
    );
    assert_eq!((*n.state(), *n.covariance()), before);
    let own = n.message().unwrap();
    n.fuse(&[own]).unwrap();
    assert_eq!(n.fuse(&[own]), Err(dgcc_core::Error::OutOfOrder));
    assert_eq!(n.predict(2, 0.4), Err(dgcc_core::Error::TimeNotIncreasing));
    assert!(n.predict(4, 0.4).is_ok());
}

#[test]
fn construction_errors() {
    let site = Site::<f64, 2>::new(&[[0.0; 3], [1.0, 0.0, 0.0]], 0).unwrap();
    let start = [Kinematic::default(); 2];
    let p = Params::<f64>::default();
    let r = Node::<f64, 2, 12, 2, 2>::new(2, Algorithm::DEkf, p, site.clone(), &start);
    assert_eq!(r.err(), Some(dgcc_core::Error::UavOutOfRange));
    let r = Node::<f64, 2, 12, 2, 2>::new(0, Algorithm::SEkf, p, site.clone(), &start);
    assert_eq!(r.err(), Some(dgcc_core::Error::SEkfNeedsOneUav));
    let r = Node::<f64, 2, 12, 2, 2>::new(0, Algorithm::DEkf, p, site.clone(), &start[..1]);
    assert_eq!(r.err(), Some(dgcc_core::Error::InitialStateLength));
    let bad = Params { alpha: 0.0, ..p };
    let r = Node::<f64, 2, 12, 2, 2>::new(0, Algorithm::DEkf, bad, site.clone(), &start);
    assert_eq!(
        r.err(),
        Some(dgcc_core::Error::Config(dgcc_core::ConfigError::Alpha))
    );
    // Both error types say what is wrong in words (host users print them).
    assert_eq!(
        dgcc_core::Error::Config(dgcc_core::ConfigError::Alpha).to_string(),
        "parameter out of range: alpha must be in (0, 1]"
    );
    let nan_start = [
        Kinematic {
            pos: [f64::NAN, 0.0, 0.0],
            vel: [0.0; 3],
        },
        Kinematic::default(),
    ];
    let r = Node::<f64, 2, 12, 2, 2>::new(0, Algorithm::DEkf, p, site, &nan_start);
    assert_eq!(r.err(), Some(dgcc_core::Error::NonFiniteInput));
    assert_eq!(
        Site::<f64, 2>::new(&[[0.0; 3]; 3], 0).err(),
        Some(dgcc_core::Error::TooManyStations)
    );
    assert_eq!(
        Site::<f64, 2>::new(&[[0.0; 3]; 2], 2).err(),
        Some(dgcc_core::Error::BadReference)
    );
}
